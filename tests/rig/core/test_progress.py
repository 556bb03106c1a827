"""The one progress mechanism: a tqdm bar on the stderr of the moment, silent when disabled or off a terminal."""

import io
import sys

from rig.core import LOG_INTERVAL_S, progress_bar


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_writes_to_the_stderr_of_the_moment(monkeypatch):
    """Not to the stream that was sys.stderr when rig.core was imported or when the bar was made."""
    first, second = _Terminal(), _Terminal()
    monkeypatch.setattr(sys, "stderr", first)
    with progress_bar(10, "work", unit="view") as bar:
        monkeypatch.setattr(sys, "stderr", second)
        bar.set_postfix_str("cells 1/2")
    assert "work" in second.getvalue() and "view/s" in second.getvalue() and "cells 1/2" in second.getvalue()


def test_count_rate_and_eta_are_tqdm_s(monkeypatch):
    stream = _Terminal()
    monkeypatch.setattr(sys, "stderr", stream)
    with progress_bar(4, "work", initial=1) as bar:
        bar.update(2)
        bar.refresh()
    text = stream.getvalue()
    assert "3/4" in text and "trial/s" in text and "<" in text  # elapsed<left


def test_silent_when_disabled(monkeypatch):
    for stream in (_Terminal(), io.StringIO()):
        monkeypatch.setattr(sys, "stderr", stream)
        with progress_bar(3, "work", enabled=False) as bar:
            bar.update(3)
            bar.set_postfix_str("done")
        assert stream.getvalue() == ""


def test_a_log_gets_plain_lines_only_of_long_work(monkeypatch):
    """Off a terminal: nothing for work shorter than the interval; for long work one line per
    interval and one at the end, each a whole line without carriage returns."""
    clock = {"now": 1000.0}
    monkeypatch.setattr("tqdm.std.time", lambda: clock["now"])
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    with progress_bar(10, "short") as bar:
        bar.update(10)
    assert log.getvalue() == ""
    with progress_bar(10, "long", unit="view") as bar:
        for _ in range(10):
            clock["now"] += LOG_INTERVAL_S / 2
            bar.update(1)
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and 4 <= len(lines) <= 6, lines
    assert all(line.startswith("long:") for line in lines)
    assert "10/10" in lines[-1] and "s/view" in lines[-1]
