"""Every maintained benchmark is a module of the benchmarks package, run as
``python -m benchmarks.NAME``, documented so in its docstring, with a working --help."""

import importlib
from pathlib import Path

import pytest

import benchmarks

MAINTAINED = ("table1", "figures", "real_scans", "bottle_completion", "speed", "kernels",
              "scale", "rotation", "confidence", "throughput", "mesh_surface", "presets",
              "single_view", "startup", "extrapolation", "install_size", "hole_surfaces")
#: Modules beside the scripts: the shared helpers, and the file readers' fuzzing harness.
OTHERS = {"__init__", "common", "fuzz_readers"}


def test_benchmarks_folder_holds_the_maintained_scripts_only():
    here = {p.stem for p in Path(benchmarks.__file__).parent.glob("*.py")}
    assert here - OTHERS == set(MAINTAINED)


@pytest.mark.parametrize("name", MAINTAINED)
def test_each_benchmark_documents_its_command_and_answers_help(name, capsys):
    mod = importlib.import_module(f"benchmarks.{name}")
    assert f"python -m benchmarks.{name}" in mod.__doc__
    with pytest.raises(SystemExit) as e:
        mod.main(["--help"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: python -m benchmarks.{name}")
