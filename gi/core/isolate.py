"""Run a crash-prone native call in a forked child process, and again if it crashes.

A library that dies of a signal (SIGSEGV inside C++) would take the whole bake with it; in a
child it costs one attempt. The child returns its result (or the exception it raised) pickled
through a pipe. Where there is no fork (Windows) the call runs in this process.

A fork while another thread imports a module hands the child that module's lock, held by a
thread the child does not have: the child hangs if it imports that module. A call whose
`imports` are named is safe from that (they are imported here first, and the child imports
nothing), and says so to whoever waits for such threads before a fork (`fork_imports_nothing`).
"""

from __future__ import annotations

import faulthandler
import importlib
import os
import pickle
import signal
import threading

from gi.core.errors import GiError

ATTEMPTS = 4
_OUTLIVING: list = []  # native objects whose destructors a child must never run
_in_child = False
_forking = threading.local()  # .bare: this thread's fork is of a call that imports nothing


def outlive(obj) -> None:
    """In run_isolated's child, keep `obj` alive until the child leaves by os._exit, which
    runs no destructors: xatlas's Atlas destructor joins its task threads and was seen to hang
    there for good (a child that had its result and never sent it). Elsewhere a no-op."""
    if _in_child:
        _OUTLIVING.append(obj)


def fork_imports_nothing() -> bool:
    """Whether the fork this thread is making is run_isolated's of a call whose `imports` are
    all done: its child cannot hang on a module lock another thread held (an os.register_at_fork
    `before` hook asks, in the forking thread)."""
    return getattr(_forking, "bare", False)


def run_isolated(fn, *args, what: str = "a native library", attempts: int = ATTEMPTS,
                 imports: tuple[str, ...] | None = None):
    """fn(*args), computed in a child process; a child killed by a signal is run again.
    `imports`: every module fn imports (that may not be loaded yet), imported here first, so
    the child imports nothing (fork_imports_nothing); None: fn may import anything."""
    if not hasattr(os, "fork"):
        return fn(*args)
    for name in imports or ():
        importlib.import_module(name)
    deaths = []
    for _ in range(attempts):
        read, write = os.pipe()
        _forking.bare = imports is not None
        try:
            pid = os.fork()
        finally:
            _forking.bare = False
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
