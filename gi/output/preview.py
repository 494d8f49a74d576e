"""preview.png: a bake folder rendered by gi-view, headless, in a child process.

A child process because OpenGL's software renderer (Mesa llvmpipe) and PoCL each bring their
own LLVM, and the two in one process can crash. The child is started before the bake's work
(`PreviewRender(folder, png)`): its imports and its GL start-up, most of what it costs, run
beside the bake, and `render()` once the folder is written leaves only the drawing to wait for.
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

    def render(self) -> None:
        """The folder is written: render it; a failure raises RuntimeError with gi-view's
        last line."""
        try:
            _, err = self.proc.communicate("render\n", timeout=TIMEOUT_S)
        except (BrokenPipeError, subprocess.TimeoutExpired) as exc:
            self.cancel()
            raise RuntimeError(f"gi-view did not render ({type(exc).__name__})") from None
        if self.proc.returncode != 0:
            lines = (err or "").strip().splitlines()
            raise RuntimeError(lines[-1] if lines else f"exit status {self.proc.returncode}")

    def cancel(self) -> None:
        """No preview after all (the bake failed): the child sees its input end and exits."""
        if self.proc.poll() is None:
            try:
                self.proc.communicate("", timeout=10)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


def render_preview(folder: Path, png: Path, size: tuple[int, int] = SIZE) -> None:
    """Render a written bake folder now (start the child and wait for it)."""
    PreviewRender(folder, png, size).render()
