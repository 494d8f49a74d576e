"""What the CLI says on stderr: warnings, information and progress (stdout stays for the
output that scripts read)."""

from __future__ import annotations

import sys
import time


def warn(msg: str) -> None:
    print(f"gi-bake: warning: {msg}", file=sys.stderr)


def info(msg: str, quiet: bool = False) -> None:
    if not quiet:
        print(msg, file=sys.stderr)


class Progress:
    """A one-line progress bar on stderr for passes that take more than a moment."""

    def __init__(self, quiet: bool):
        self.quiet, self.start, self.last = quiet or not sys.stderr.isatty(), time.time(), ""

    def __call__(self, what: str, done: int, total: int) -> None:
        if self.quiet:
            return
        width = 30
        filled = int(width * done / max(total, 1))
        line = f"\r{what:7s} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}"
        if line != self.last:
            sys.stderr.write(line + ("\n" if done >= total and what != "bounce" else ""))
            sys.stderr.flush()
            self.last = line
