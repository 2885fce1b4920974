"""granchan.cli.progress: a bar with steps/s and ETA on a terminal, nothing elsewhere."""

import io

from rich.console import Console

import granchan.cli.progress as progress_module
from granchan.cli.progress import step_progress


def test_no_bar_when_stderr_is_not_a_terminal_or_quiet(monkeypatch):
    monkeypatch.setattr(progress_module, "console", Console(file=io.StringIO()))
    with step_progress("run", True) as progress:
        assert progress is None
    monkeypatch.setattr(progress_module, "console",
                        Console(file=io.StringIO(), force_terminal=True))
    with step_progress("run", False) as progress:
        assert progress is None


def test_a_bar_on_a_terminal_shows_rate_and_eta(monkeypatch):
    stream = io.StringIO()
    monkeypatch.setattr(progress_module, "console",
                        Console(file=stream, force_terminal=True, width=120))
    with step_progress("hex", True) as progress:
        for step in range(0, 1001, 100):
            progress(step, 1000)
    text = stream.getvalue()
    assert "steps/s" in text and "ETA" in text and "1000/1000" in text
