"""What the CLI says on stderr: warnings, information and progress (stdout stays for the
output that scripts read)."""

from __future__ import annotations

import json
import sys
import time

from tqdm import tqdm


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
    time of a pass that has one, `expect`); on anything else one line when a pass ends (with
    its planned time); `log="json"`: one JSON object a line (pass, done, total, elapsed and ETA
    in seconds, the ETA starting from the plan and moving to the rate, `eta`) for scripts and
    CI, at most two a second a pass and the last; warnings and notes as {"warning": ...} and
    {"info": ...}. Passes run one after another: a new pass name ends the one before."""

    def __init__(self, quiet: bool, log: str = "text"):
        self.quiet, self.log = quiet, log
        self.tty = sys.stderr.isatty()
        self.current: str | None = None
        self.bar = None
        self.started = 0.0
        self.last_json = 0.0
        self.done = self.total = 0
        self.expected: dict[str, float] = {}  # seconds a pass is planned to take
        self.said: set[str] = set()  # the warnings said so far

    def expect(self, what: str, seconds: float) -> None:
        """The plan's time for a pass (before it starts): the ETA until its first units are
        done, blended into the measured rate as they finish."""
        self.expected[what] = float(seconds)

    def __call__(self, what: str, done: int, total: int) -> None:
        if self.quiet:
            return
        if what != self.current:
            self.close()
            self.current, self.started = what, time.perf_counter()
            self.last_json = self.started  # the first line half a second in
            if self.tty and self.log == "text":
                self.bar = tqdm(total=total, desc=f"{what:7s}", file=sys.stderr, leave=True,
                                dynamic_ncols=True, mininterval=0.2)
                if what in self.expected:
                    self.bar.set_postfix_str(f"planned {self.expected[what]:.1f} s")
        self.done, self.total = done, max(total, done)
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.n = done
            self.bar.refresh()
        elif self.log == "json":
            now = time.perf_counter()
            if now - self.last_json >= 0.5:  # and the last, when the pass ends (close)
                self.last_json = now
                self._json()

    def warn(self, msg: str) -> None:
        """A warning, said once however many stages report it."""
        if msg in self.said:
            return
        self.said.add(msg)
        self.close()
        warn(msg, log=self.log)

    def info(self, msg: str) -> None:
        self.close()
        info(msg, log=self.log)

    def eta(self) -> float | None:
        """Seconds left: the plan's time less what has passed, moving to the measured rate
        in proportion to the work done."""
        elapsed = time.perf_counter() - self.started
        measured = elapsed * (self.total - self.done) / self.done if self.done else None
        planned = self.expected.get(self.current)
        if planned is None:
            return measured
        planned = max(planned - elapsed, 0.0)
        if measured is None:
            return planned
        w = self.done / max(self.total, 1)
        return w * measured + (1 - w) * planned

    def _json(self) -> None:
        elapsed = time.perf_counter() - self.started
        eta = self.eta()
        print(json.dumps({"pass": self.current, "done": self.done, "total": self.total,
                          "elapsed_s": round(elapsed, 3),
                          "eta_s": None if eta is None else round(eta, 3)}), file=sys.stderr)

    def close(self) -> None:
        """End the pass in progress (its bar, or its one line off a terminal)."""
        if self.current is None:
            return
        if self.bar is not None:
            self.bar.close()
        elif self.log == "json":
            self._json()
        else:
            elapsed = time.perf_counter() - self.started
            planned = self.expected.get(self.current)
            print(f"{self.current}: {self.done}/{self.total} in {elapsed:.1f} s"
                  + (f" (planned {planned:.1f} s)" if planned is not None else ""),
                  file=sys.stderr)
        self.current, self.bar = None, None
