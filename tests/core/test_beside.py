"""gi.core.beside: work on a thread beside the caller's."""

import threading

import pytest

from gi.core.beside import beside


def test_the_result_and_the_exception_come_back_to_the_caller():
    started = threading.Event()
    release = threading.Event()

    def work(x):
        started.set()
        release.wait(10)
        return 2 * x

    result = beside(work, 21)
    started.wait(10)
    # the caller goes on while it runs; an interrupted bake must not wait for it at exit
    worker = next(t for t in threading.enumerate() if t.name == "gi-beside")
    assert worker.daemon and worker.is_alive()
    release.set()
    assert result() == 42

    def fails():
        raise KeyError("the device went away")

    with pytest.raises(KeyError, match="the device went away"):
        beside(fails)()
