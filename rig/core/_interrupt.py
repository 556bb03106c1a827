"""Stopping on SIGINT and SIGTERM: promptly, cleanly, with one line, and resumable.

:func:`stop_handlers` (the ``rig`` command runs every subcommand inside it) takes over both signals, also
when the process was started with them ignored (a job put in the background by a script ignores
SIGINT, and Python keeps that, so ``kill -INT`` did nothing).  On the first signal:

* the main thread gets :class:`Interrupted` (a ``KeyboardInterrupt``, so no ``except Exception``
  swallows it) as soon as it runs Python code again: the item in flight is abandoned, its
  temporaries go with it (:func:`rig.core.atomic_path`), finished items stay on disk, and the
  ``finally`` blocks on the way out shut down what the command started;
* a watchdog thread, woken by the signal itself (``signal.set_wakeup_fd``, so also while the main
  thread is inside native code: a Mitsuba render, a blocking wait), passes the signal on to the
  main thread (the kernel may have delivered it to another thread, leaving the main thread asleep
  in a wait, such as for a Dask result, that a signal to it ends) and makes sure the process is gone
  :data:`STOP_GRACE_S` seconds after the signal: if it is still there it prints the stop line
  (unless that was printed), ends the worker processes this process started, removes the
  temporaries still open and exits at once with the signal's exit code.

The exit code is 128 + the signal's number: 130 for SIGINT, 143 for SIGTERM.  A second signal
while stopping changes nothing (the watchdog bounds the stop anyway).

What was complete is told from the progress bars of the run (:func:`rig.core.progress_bar`
registers each one here): :func:`work_done` gives ``render dp15 37/160 views``.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager, suppress
from pathlib import Path

import psutil

__all__ = [
    "STOP_GRACE_S",
    "Interrupted",
    "exit_code",
    "stop_handlers",
    "stop_signal",
    "raise_if_stopped",
    "work_done",
    "announce_stop",
    "end_child_processes",
    "leave",
]

STOP_GRACE_S = 1.5  # seconds from the signal until the watchdog ends the process itself

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """The run was asked to stop by a signal (``signum``: SIGINT or SIGTERM).

    Examples
    --------
    >>> import signal
    >>> from rig.core import Interrupted, exit_code
    >>> exc = Interrupted(signal.SIGTERM)
    >>> isinstance(exc, KeyboardInterrupt), exc.signal_name, exit_code(exc.signum)
    (True, 'SIGTERM', 143)
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name


class _State:
    signum: int | None = None  # the first stop signal received
    armed = False  # the handlers are in place: a signal raises Interrupted (before, it is only noted)
    raised = False  # Interrupted was raised: later signals change nothing
    describe: Callable[[int], str] | None = None  # signal number -> the stop line
    announced = False
    lock = threading.Lock()
    bars: list = []  # (description, unit, bar) of every progress bar of the run, in order
    temporaries: set[str] = set()  # atomic_path's temporaries now open


def exit_code(signum: int) -> int:
    """The exit status of a run stopped by signal ``signum``: 128 + its number (SIGINT 130, SIGTERM 143).

    Examples
    --------
    >>> import signal
    >>> from rig.core import exit_code
    >>> exit_code(signal.SIGINT), exit_code(signal.SIGTERM)
    (130, 143)
    """
    return 128 + int(signum)


def stop_signal() -> int | None:
    """The stop signal this process has received (SIGINT or SIGTERM), or None."""
    return _State.signum


def raise_if_stopped() -> None:
    """Raise :class:`Interrupted` if a stop signal has arrived (for code that catches broad
    exceptions around work, such as a retry loop, so that it never retries through a stop)."""
    if _State.signum is not None:
        raise Interrupted(_State.signum)


def track_progress(description: str, unit: str, bar) -> None:
    """Register a progress bar of the run (``bar.n`` of ``bar.total`` units done) for :func:`work_done`
    (inside :func:`stop_handlers` only: a run's bars are forgotten when it ends)."""
    if _State.describe is not None:
        _State.bars.append((description, unit, bar))


def track_temporary(path: str | os.PathLike, open_: bool) -> None:
    """Register (``open_``) or drop a temporary that the watchdog removes should it end the process."""
    (_State.temporaries.add if open_ else _State.temporaries.discard)(str(path))


def work_done() -> str:
    """What the run's progress bars counted as done, ``render dp15 37/160 views``, comma-separated;
    empty when the run had no bar.

    Examples
    --------
    >>> from rig.core import progress_bar, stop_handlers, work_done
    >>> with stop_handlers(lambda signum: "stopped"):
    ...     with progress_bar(160, "render dp15", unit="view", enabled=False) as bar:
    ...         bar.update(37)
    ...     work_done()
    'render dp15 37/160 views'
    """
    parts = []
    for description, unit, bar in _State.bars:
        total = f"/{bar.total}" if bar.total is not None else ""
        parts.append(f"{description} {bar.n}{total} {unit}{'' if bar.n == 1 and not total else 's'}")
    return ", ".join(parts)


def announce_stop(signum: int) -> None:
    """Print the stop line on stderr once (the main thread or the watchdog, whichever comes first)."""
    with _State.lock:
        if _State.announced:
            return
        _State.announced = True
    text = _State.describe(signum) if _State.describe else f"rig: stopped by {signal.Signals(signum).name}"
    try:
        sys.stderr.write(text + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed stderr: the exit code still says it
        pass


def end_child_processes(wait_s: float = 0.3) -> list[int]:
    """End every process this one started (worker processes, and theirs): SIGTERM, then SIGKILL
    for those still there after ``wait_s`` seconds.  Returns their process ids.

    Python's multiprocessing resource tracker is left alone: it holds no work, ignores SIGTERM and
    ends by itself with this process."""

    try:
        children = psutil.Process().children(recursive=True)  # all of them before any dies
    except psutil.Error:
        return []
    tracker = _resource_tracker_pid()
    children = [c for c in children if c.pid != tracker]
    for child in children:
        with suppress(psutil.Error):
            child.terminate()
    _, alive = psutil.wait_procs(children, timeout=wait_s)
    for child in alive:
        with suppress(psutil.Error):
            child.kill()
    psutil.wait_procs(alive, timeout=wait_s)
    return [c.pid for c in children]


def _resource_tracker_pid() -> int | None:
    tracker = sys.modules.get("multiprocessing.resource_tracker")
    return getattr(getattr(tracker, "_resource_tracker", None), "_pid", None)


def _on_signal(signum, frame) -> None:
    if _State.signum is None:
        _State.signum = signum
    # while stop_handlers puts them in place an exception would escape its ``with`` line, outside
    # the command's handling of it: the signal is noted and the watchdog delivers it again
    if _State.armed and not _State.raised:
        _State.raised = True
        raise Interrupted(_State.signum)


def _watchdog(sock: socket.socket, released: threading.Event) -> None:
    while True:
        try:
            data = sock.recv(64)
        except OSError:
            return
        if not data or released.is_set():
            return
        signals = [s for s in data if s in _SIGNALS]
        if signals:
            break
    # the kernel may have handed the signal to another thread, leaving the main thread asleep in a
    # wait that only ends when its result comes; the same signal to it ends the wait (EINTR).  It is
    # sent again until the main thread has raised it (a signal that came while the handlers were
    # being put in place was only noted)
    deadline = time.monotonic() + STOP_GRACE_S
    while not _State.raised and time.monotonic() < deadline:
        with suppress(OSError, ValueError):
            signal.pthread_kill(threading.main_thread().ident, _State.signum or signals[0])
        if released.wait(0.05):
            return
    if released.wait(max(deadline - time.monotonic(), 0.0)):
        return  # the run ended in time (a call of the library within a longer process)
    # still here: the main thread is stuck (native code, a hung shutdown); end it from here
    signum = _State.signum or signals[0]
    announce_stop(signum)
    end_child_processes(wait_s=0.1)
    for tmp in list(_State.temporaries):
        with suppress(OSError):
            Path(tmp).unlink(missing_ok=True)
    leave(exit_code(signum))


def leave(code: int) -> None:
    """Exit the process at once with ``code`` (``os._exit``: no library's exit hook can hold a stop
    up), after flushing stdout and stderr and releasing what multiprocessing holds (its exit
    function, which a normal exit runs: the semaphores of a process pool's queues, which its
    resource tracker would otherwise report as leaked)."""
    util = sys.modules.get("multiprocessing.util")
    if util is not None:
        with suppress(Exception):
            util._exit_function()
    for stream in (sys.stdout, sys.stderr):
        with suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)


@contextmanager
def stop_handlers(describe: Callable[[int], str]):
    """Take over SIGINT and SIGTERM for the block (a context manager, entered in the main thread).

    The previous handlers (and wakeup descriptor) are restored when the block ends; a process that
    ends on a stop should leave from inside the block (``os._exit`` after the stop line), so
    that the watchdog still bounds its way out.  In any other thread it does nothing.

    Parameters
    ----------
    describe : callable
        ``describe(signum)`` -> the one line printed on stderr when a signal stops the run (what
        was complete, how to resume).

    Examples
    --------
    The ``rig`` command runs every subcommand inside it; the tests stop real ``rig`` processes
    (tests/rig/cli/test_interrupts.py):

    >>> import signal
    >>> from rig.core import stop_handlers, work_done
    >>> with stop_handlers(lambda signum: f"rig: stopped after {work_done() or 'nothing'}"):
    ...     signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
    True
    >>> signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored
    True
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _State.signum, _State.describe, _State.announced = None, describe, False
    _State.armed = _State.raised = False
    _State.bars.clear()
    previous = {s: signal.getsignal(s) for s in _SIGNALS}
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    released = threading.Event()
    for s in _SIGNALS:
        signal.signal(s, _on_signal)
    previous_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    watchdog = threading.Thread(target=_watchdog, args=(reader, released), name="rig-stop-watchdog", daemon=True)
    watchdog.start()
    try:
        _State.armed = True
        if _State.signum is not None and not _State.raised:  # came while setting up: wake the watchdog
            with suppress(OSError):
                writer.send(bytes([_State.signum]))
        yield
    finally:
        _State.armed = False
        released.set()
        signal.set_wakeup_fd(previous_fd)
        for s, handler in previous.items():
            signal.signal(s, handler)
        writer.close()  # the watchdog's recv ends
        watchdog.join()
        reader.close()
        _State.describe = None
        _State.bars.clear()
