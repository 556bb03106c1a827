"""Command-line layer: parsing arguments and printing results, nothing else.

Each subcommand is a thin layer over the library; :func:`main` catches :class:`rig.core.RigError`
once and prints it as one line, exit 2.  A stop signal (SIGINT, SIGTERM) ends a command within
two seconds with one line and exit 130 or 143 (:func:`rig.core.stop_handlers`); run as the
command (the ``rig`` script or ``python -m rig.cli``), that holds from the first line here, before
the seconds of imports below, also when the process was started with the signals ignored, and the
``rig`` script's worker processes leave a Ctrl-C to it.
"""

import os
import signal
import sys


def _stopped_while_starting(signum, frame) -> None:
    os.write(2, f"rig: stopped by {signal.Signals(signum).name} while starting; nothing was done\n".encode())
    os._exit(128 + signum)


def _run_as_command() -> bool:
    """Whether this process is the rig command (or its worker), not a library import: the ``rig``
    script, or ``python -m rig.cli``, which imports this package while ``sys.argv[0]`` is ``-m``
    (the module's name is the word of ``sys.orig_argv`` before the command's own arguments)."""
    if os.path.basename(sys.argv[0]) == "rig":
        return True
    if sys.argv[0] != "-m":
        return False
    word = sys.orig_argv[-len(sys.argv)]  # "rig.cli", or "-mrig.cli" with the option joined
    return (word.split("m", 1)[1] if word.startswith("-") else word) in ("rig.cli", "rig.cli.__main__")


if _run_as_command():
    if "__mp_main__" in sys.modules:
        # a worker process of the command (multiprocessing's spawn runs the command's script as
        # __mp_main__): a terminal's Ctrl-C reaches the whole process group, and the command, which
        # gets it too, ends its workers; each dying on its own would print its own traceback
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    else:
        for _s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(_s, _stopped_while_starting)

from ._main import main  # noqa: E402 - after the handlers: importing takes seconds

__all__ = ["main"]
