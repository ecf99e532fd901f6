"""Progress over the stages of a completion (core/progress.py)."""

import io

import pytest

from o3d_cpun import ConfigError
from o3d_cpun.core.progress import STAGES, StageBar, announce, as_progress


def test_as_progress_resolves_true_a_callable_and_nothing():
    bar, owned = as_progress(True)
    assert isinstance(bar, StageBar) and owned is bar
    bar.close()
    assert as_progress(None) == (None, None) and as_progress(False) == (None, None)

    def f(epoch, epochs, loss):
        pass

    assert as_progress(f) == (f, None)
    with pytest.raises(ConfigError, match="progress must be .* not int"):
        as_progress(3)


def test_announce_tells_only_what_listens_for_stages():
    heard = []

    class Listener:
        def stage(self, name):
            heard.append(name)

        def __call__(self, *a):
            pass

    announce(Listener(), "fit")
    announce(lambda *a: None, "fit")                  # a plain callable: nothing to tell
    announce(None, "fit")
    assert heard == ["fit"]


def test_the_bar_names_the_stage_and_restarts_for_a_new_fit():
    out = io.StringIO()
    bar = StageBar(file=out)
    bar.stage("fit")
    bar(10, 40, 0.5)
    bar(40, 40, 0.1)
    assert bar._bar.n == 40 and bar._bar.total == 40
    bar(10, 60, 0.4)                                  # another fit: the bar starts again
    assert bar._bar.n == 10 and bar._bar.total == 60
    bar.close()
    assert "fit" in out.getvalue()
    assert STAGES == ("pose", "detect", "fit", "generate", "confidence", "merge")
