"""preview.png: a bake folder rendered by gi-view, headless, in a child process.

A child process because OpenGL's software renderer (Mesa llvmpipe) and PoCL each bring their
own LLVM, and the two in one process can crash. The child is started before the bake's work
(`PreviewRender(folder, png)`): its imports and its GL start-up, most of what it costs, run
beside the bake; `tell()` once the files it reads are written starts the drawing beside the
writing of the rest (the glTF files), and `render()` waits for it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SIZE = (640, 480)
TIMEOUT_S = 300


def view_command(folder: Path, png: Path, size: tuple[int, int], *flags: str) -> list[str]:
    """The command of a gi-view child that renders `folder` headless into `png`."""
    return [sys.executable, "-c", "import gi_entry; gi_entry.view()", str(folder),
            "--screenshot", str(png), "--size", f"{size[0]},{size[1]}", *flags]


class PreviewRender:
    """gi-view in a child process, waiting to render `folder` into `png`."""

    def __init__(self, folder: Path, png: Path, size: tuple[int, int] = SIZE):
        cmd = view_command(folder, png, size, "--when-told")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        self.told = False

    def tell(self) -> None:
        """What the viewer reads is written: start rendering (and return at once), while the
        caller writes the rest."""
        if self.told:
            return
        self.told = True
        try:
            self.proc.stdin.write("render\n")
            self.proc.stdin.close()
        except BrokenPipeError:  # it has exited: render() reports why
            pass
        self.proc.stdin = None  # closed: communicate() only reads from here on

    def render(self) -> None:
        """Render (told now, unless `tell` was) and wait for it; a failure raises
        RuntimeError with gi-view's last line."""
        self.tell()
        try:
            _, err = self.proc.communicate(timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.cancel()
            raise RuntimeError("gi-view did not render (TimeoutExpired)") from None
        if self.proc.returncode != 0:
            lines = (err or "").strip().splitlines()
            raise RuntimeError(lines[-1] if lines else f"exit status {self.proc.returncode}")

    def cancel(self) -> None:
        """No preview after all (the bake failed): the child sees its input end and exits
        (or, told already, is waited for; killed if it does not end)."""
        if self.proc.poll() is None:
            try:
                self.proc.communicate("" if self.proc.stdin else None, timeout=10)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
