"""Console entry points, outside the `gi` package on purpose.

PyGObject also installs a top-level module named `gi`. If it shadows this project's `gi`,
`from gi.cli import main` would fail with a confusing ImportError; this module checks first and
says what happened in one line.
"""

import atexit
import os
import signal
import sys
import threading


def _stopped_while_starting(signum, _frame):
    """Ctrl-C or SIGTERM before the command has started (the imports take seconds): nothing
    was written yet, so say so in one line, with the status the command itself would give."""
    print("gi: interrupted while starting; nothing was written", file=sys.stderr, flush=True)
    # os._exit, not sys.exit: the signal lands inside whatever import is running, and a
    # library's `except BaseException` there swallowed SystemExit once (the bake then ran on)
    os._exit(128 + signum)


def _check_gi() -> None:
    """Ctrl-C answered in one line while starting; the `gi` package checked to be gi's."""
    for sig in (signal.SIGINT, signal.SIGTERM):  # the command's own handlers replace these
        signal.signal(sig, _stopped_while_starting)
    try:
        import gi
    except ImportError as err:
        sys.exit(f"gi: cannot import the gi package ({err}): reinstall gi-toolkit")
    if not getattr(gi, "__gi_toolkit__", False):
        sys.exit(
            f"gi: the module 'gi' at {getattr(gi, '__file__', '?')} is not gi-toolkit "
            "(PyGObject also installs 'gi'): install gi-toolkit in its own virtual environment"
        )


def _started() -> None:
    signal.signal(signal.SIGINT, signal.default_int_handler)  # KeyboardInterrupt again
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # gi-bake's main installs its own


def _load_cli():
    _check_gi()
    from gi.cli import main as cli

    _started()
    return cli


def _leave(code: int | None) -> None:
    """Exit with `code` as soon as the command is done: the atexit handlers run and stdout and
    stderr are flushed, then the process ends without the interpreter's teardown of its ~800
    modules and the OpenCL and OpenGL libraries' destructors (0.1 s of every bake, after every
    file was written and closed). Where a thread that is not a daemon still runs (none of gi's
    own), the ordinary exit waits for it."""
    if any(t.is_alive() and not t.daemon for t in threading.enumerate()
           if t is not threading.main_thread()):
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: what was left cannot be said
            pass
    os._exit(0 if code is None else int(code))


def bake() -> None:
    _leave(_load_cli().main())


def view() -> None:
    _check_gi()  # the viewer imports gi too, but not the bake's command line
    from gi.viewer.main import main

    _started()
    _leave(main())
