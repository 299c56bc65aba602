"""Progress bars appear only for steps over a second, and only then are made (in a notebook, ipywidgets)."""

from __future__ import annotations

from typing import ClassVar

import tqdm.auto

from sline_widget import progress as progress_module
from sline_widget.progress import progress


class Recorder:
    made: ClassVar[list] = []

    def __init__(self, **kwargs):
        self.kwargs, self.n, self.closed = kwargs, kwargs.get("initial", 0), False
        Recorder.made.append(self)

    def update(self, n=1):
        self.n += n

    def close(self):
        self.closed = True


def test_a_quick_step_makes_no_bar(monkeypatch):
    monkeypatch.setattr(tqdm.auto, "tqdm", Recorder)
    Recorder.made = []
    assert list(progress(range(50), desc="quick", total=50)) == list(range(50))
    assert Recorder.made == []


def test_a_slow_step_gets_a_bar_that_counts_every_item(monkeypatch):
    monkeypatch.setattr(tqdm.auto, "tqdm", Recorder)
    monkeypatch.setattr(progress_module, "DELAY_S", 0.0)
    Recorder.made = []
    assert list(progress(range(7), desc="slow", total=7)) == list(range(7))
    (bar,) = Recorder.made
    assert bar.n == 7 and bar.closed and bar.kwargs["desc"] == "slow" and bar.kwargs["total"] == 7


def test_no_bar_when_not_shown(monkeypatch):
    monkeypatch.setattr(tqdm.auto, "tqdm", Recorder)
    monkeypatch.setattr(progress_module, "DELAY_S", 0.0)
    Recorder.made = []
    assert list(progress(iter("abc"), desc="off", show=False)) == ["a", "b", "c"]
    assert Recorder.made == []
