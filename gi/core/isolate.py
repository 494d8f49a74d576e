"""Run a crash-prone native call in a forked child process, and again if it crashes.

A library that dies of a signal (SIGSEGV inside C++) would take the whole bake with it; in a
child it costs one attempt. The child returns its result (or the exception it raised) pickled
through a pipe. Where there is no fork (Windows) the call runs in this process.
"""

from __future__ import annotations

import faulthandler
import os
import pickle
import signal

from gi.core.errors import GiError

ATTEMPTS = 4
_OUTLIVING: list = []  # native objects whose destructors a child must never run
_in_child = False


def outlive(obj) -> None:
    """In run_isolated's child, keep `obj` alive until the child leaves by os._exit, which
    runs no destructors: xatlas's Atlas destructor joins its task threads and was seen to hang
    there for good (a child that had its result and never sent it). Elsewhere a no-op."""
    if _in_child:
        _OUTLIVING.append(obj)


def run_isolated(fn, *args, what: str = "a native library", attempts: int = ATTEMPTS):
    """fn(*args), computed in a child process; a child killed by a signal is run again."""
    if not hasattr(os, "fork"):
        return fn(*args)
    deaths = []
    for _ in range(attempts):
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: compute, send, leave without running the parent's cleanup
            global _in_child
            _in_child = True
            os.close(read)
            faulthandler.disable()  # a crash here is retried, not a report for the user
            try:
                payload = pickle.dumps((True, fn(*args)))
            except BaseException as err:  # noqa: BLE001 - handed to the parent to raise
                payload = pickle.dumps((False, err))
            with os.fdopen(write, "wb") as out:
                out.write(payload)
            os._exit(0)
        os.close(write)
        try:
            with os.fdopen(read, "rb") as inp:
                payload = inp.read()
        except BaseException:  # interrupted (Ctrl-C, SIGTERM): the child goes too
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            raise
        _, status = os.waitpid(pid, 0)
        if os.WIFEXITED(status) and payload:
            ok, value = pickle.loads(payload)
            if ok:
                return value
            raise value
        deaths.append(signal.Signals(os.WTERMSIG(status)).name if os.WIFSIGNALED(status)
                      else f"exit {os.WEXITSTATUS(status)}")
    raise GiError(f"{what} crashed {attempts} times in a row ({', '.join(deaths)}): "
                  "try other --resolution or --texel-density settings")
