"""What the CLI says on stderr: warnings, information and progress (stdout stays for the
output that scripts read)."""

from __future__ import annotations

import json
import sys
import threading
import time
from typing import Callable

from tqdm import tqdm

LINE_EVERY_S = 10.0  # off a terminal: a progress line at least this often, as Blender's log
QUARTERS = (0.25, 0.5, 0.75)  # and one as a pass passes each...
QUIET_FOR_S = 2.0  # ...once it has run this long: a quick pass says only its end


def warn(msg: str, log: str = "text") -> None:
    """A warning on stderr; `log="json"`: as {"warning": msg}, a line."""
    print(json.dumps({"warning": msg}) if log == "json" else f"gi-bake: warning: {msg}",
          file=sys.stderr)


def info(msg: str, quiet: bool = False, log: str = "text") -> None:
    """A note on stderr; `log="json"`: as {"info": msg}, a line."""
    if not quiet:
        print(json.dumps({"info": msg}) if log == "json" else msg, file=sys.stderr)


class Console:
    """The CLI's stderr: progress of the passes that take more than a moment (a callable
    gi.bake.passes.Progress), and the bake's warnings and notes.

    On a terminal, a tqdm bar a pass (done/total, elapsed, rate, tqdm's ETA, and the planned
    time of a pass that has one, `expect`). Anywhere else (a log, CI, nohup) a line when a
    pass that has run a few seconds passes 25, 50 and 75% of its units, at least every
    LINE_EVERY_S while it runs (a heartbeat thread says so for a pass whose units are slow,
    or that is one unit), and one when it ends: done/total, elapsed, rate and ETA.
    `log="json"`: the same lines as JSON objects (pass,
    done, total, elapsed_s, rate_per_s, eta_s), warnings and notes as {"warning": ...} and
    {"info": ...}. The ETA starts from the plan's time and moves to the measured rate (`eta`).
    Passes run one after another: a new pass name ends the one before. `clock` and
    `heartbeat` are for tests, which drive `tick` with a clock of their own."""

    def __init__(self, quiet: bool, log: str = "text",
                 clock: Callable[[], float] | None = None, heartbeat: bool = True):
        self.quiet, self.log = quiet, log
        self.clock = clock or (lambda: time.perf_counter())
        self.tty = sys.stderr.isatty() and log == "text"
        self.heartbeat = heartbeat and not self.tty
        self.current: str | None = None
        self.bar = None
        self.started = self.last_line = 0.0
        self.quarter = 0  # quarters passed and said
        self.done = self.total = 0
        self.expected: dict[str, float] = {}  # seconds a pass is planned to take
        self.said: set[str] = set()  # the warnings said so far
        self._lock = threading.RLock()  # the heartbeat and the passes print one at a time
        self._beating: threading.Thread | None = None

    def expect(self, what: str, seconds: float) -> None:
        """The plan's time for a pass (before it starts): the ETA until its first units are
        done, blended into the measured rate as they finish."""
        self.expected[what] = float(seconds)

    def __call__(self, what: str, done: int, total: int) -> None:
        if self.quiet:
            return
        with self._lock:
            if what != self.current:
                self.close()
                self._begin(what, total)
            self.done, self.total = done, max(total, done)
            if self.bar is not None:
                self.bar.total = self.total
                self.bar.n = done
                self.bar.refresh()
                return
            if self.done >= self.total:
                return  # its end line says it (close)
            now = self.clock()
            quarter = sum(self.done >= q * self.total for q in QUARTERS)
            if (quarter > self.quarter and now - self.started >= QUIET_FOR_S) or \
                    now - self.last_line >= LINE_EVERY_S:
                self.quarter = quarter
                self._line()

    def _begin(self, what: str, total: int) -> None:
        self.current, self.started = what, self.clock()
        self.last_line, self.quarter = self.started, 0
        if self.tty:
            self.bar = tqdm(total=total, desc=f"{what:7s}", file=sys.stderr, leave=True,
                            dynamic_ncols=True, mininterval=0.2)
            if what in self.expected:
                self.bar.set_postfix_str(f"planned {self.expected[what]:.1f} s")
        elif self.heartbeat and (self._beating is None or not self._beating.is_alive()):
            self._beating = threading.Thread(target=self._beat, daemon=True,
                                             name="gi-progress")
            self._beating.start()

    def _beat(self) -> None:
        """Tick once a second while a pass runs; end when none does."""
        while True:
            time.sleep(1.0)
            with self._lock:
                if self.current is None:
                    self._beating = None
                    return
                self.tick()

    def tick(self) -> None:
        """A line for the pass in progress if none was said for LINE_EVERY_S."""
        with self._lock:
            if self.current is not None and self.bar is None and \
                    self.clock() - self.last_line >= LINE_EVERY_S:
                self._line()

    def warn(self, msg: str) -> None:
        """A warning, said once however many stages report it."""
        with self._lock:
            if msg in self.said:
                return
            self.said.add(msg)
            self.close()
            warn(msg, log=self.log)

    def info(self, msg: str) -> None:
        with self._lock:
            self.close()
            info(msg, log=self.log)

    def eta(self) -> float | None:
        """Seconds left: the plan's time less what has passed, moving to the measured rate
        in proportion to the work done."""
        elapsed = self.clock() - self.started
        measured = elapsed * (self.total - self.done) / self.done if self.done else None
        planned = self.expected.get(self.current)
        if planned is None:
            return measured
        planned = max(planned - elapsed, 0.0)
        if measured is None:
            return planned
        w = self.done / max(self.total, 1)
        return w * measured + (1 - w) * planned

    def _line(self, end: bool = False) -> None:
        """One progress line: text, or a JSON object."""
        now = self.clock()
        self.last_line = now
        elapsed = now - self.started
        rate = self.done / elapsed if elapsed > 0 else None
        eta = 0.0 if end else self.eta()
        if self.log == "json":
            print(json.dumps({"pass": self.current, "done": self.done, "total": self.total,
                              "elapsed_s": round(elapsed, 3),
                              "rate_per_s": None if rate is None else round(rate, 3),
                              "eta_s": None if eta is None else round(eta, 3)}),
                  file=sys.stderr)
            return
        planned = self.expected.get(self.current)
        plan = f" (planned {planned:.1f} s)" if planned is not None else ""
        if end:
            print(f"{self.current}: {self.done}/{self.total} in {elapsed:.1f} s{plan}",
                  file=sys.stderr)
            return
        share = f" ({100 * self.done / self.total:.0f}%)" if self.total else ""
        speed = f", {rate:.3g}/s" if rate else ""
        left = f", ETA {eta:.0f} s" if eta is not None else ""
        print(f"{self.current}: {self.done}/{self.total}{share}, {elapsed:.0f} s{speed}"
              f"{left}{plan}", file=sys.stderr)

    def close(self) -> None:
        """End the pass in progress (its bar, or its last line off a terminal)."""
        with self._lock:
            if self.current is None:
                return
            if self.bar is not None:
                self.bar.close()
            else:
                self._line(end=True)
            self.current, self.bar = None, None
