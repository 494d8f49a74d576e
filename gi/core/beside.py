"""Work on a thread beside the caller's, for a stage that reads nothing the caller is making
(gi.bake.pipeline: this device's direct light while the host finds the sparse gather's
points)."""

from __future__ import annotations

import threading
from typing import Callable, TypeVar

T = TypeVar("T")


def beside(fn: Callable[..., T], *args) -> Callable[[], T]:
    """fn(*args) on a thread of its own, and what waits for its result (its exception raised
    there). A daemon thread: an interrupted bake leaves at once, not when the thread ends."""
    out: list = []

    def run() -> None:
        try:
            out.append((True, fn(*args)))
        except BaseException as err:  # noqa: BLE001 - raised again by the waiter
            out.append((False, err))

    thread = threading.Thread(target=run, name="gi-beside", daemon=True)
    thread.start()

    def result() -> T:
        thread.join()
        ok, value = out[0]
        if not ok:
            raise value
        return value
    return result
