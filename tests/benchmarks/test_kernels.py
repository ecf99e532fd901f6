"""benchmarks/kernels.py with one call per measure."""

import json
from types import SimpleNamespace

import pytest
import torch

from benchmarks import kernels

MEASURES = ("epoch_mflop", "epoch_ms", "sgemm_same_work_ms", "epoch_over_sgemm",
            "loss_and_grad_ms", "exponents_bmm_torch_ms", "exponents_matmul_numpy_ms",
            "sin_torch_ms", "sin_numpy_ms", "exp_torch_ms", "exp_numpy_ms", "exp_real_ms",
            "exp_complex64_ms", "polar_ms", "spline_eval_ms", "spline_eval_scipy_ms",
            "sh_basis_ms", "sh_basis_reference_ms",
            "first_torch_optim_adam_s")


@pytest.fixture
def torch_threads():
    """kernels.main sets torch's thread count; the other tests keep theirs."""
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def test_kernels_print_a_positive_time_for_every_measure(tmp_path, capsys, torch_threads):
    path = tmp_path / "kernels.json"
    out = kernels.main(["--threads", "1", "--calls", "1", "--repeats", "1",
                        "--json", str(path)])
    assert json.loads(path.read_text()) == out
    assert out["threads"] == 1 and torch.get_num_threads() == 1
    assert all(out[k] > 0 for k in MEASURES)
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed] == ["threads", *MEASURES]


def test_best_ms_keeps_the_fastest_repeats_mean_call(monkeypatch):
    clock = iter([0.0, 10.0, 20.0, 22.0, 30.0, 36.0])    # repeats of 10, 2 and 6 s
    monkeypatch.setattr(kernels, "time", SimpleNamespace(perf_counter=lambda: next(clock)))
    calls = []
    assert kernels.best_ms(lambda: calls.append(1), calls=2, repeats=3) == 1e3
    assert len(calls) == 3 + 2 * 3                         # three warm-up calls first


def test_the_epochs_work_is_the_documented_count():
    """134 MFLOP at the default sizes without the stencil, 213 with its 640 points."""
    assert kernels.epoch_flop(1080) / 1e6 == pytest.approx(133.8, abs=0.1)
    assert kernels.epoch_flop(1080 + kernels.STENCIL) / 1e6 == pytest.approx(213.1, abs=0.1)
