#!/usr/bin/env python
"""The documentation's pictures, made anew from the code as it is:

- docs/images/demo-direct.png, demo-full.png (the README): `gi-bake demo`'s bake as gi-view
  renders it, direct light only and full GI (the paper's fig. 3);
- docs/images/room-flip.png (docs/bench-flip.md): `gi-bake bake builtin:room --resolution 512
  --bounces 3` at its defaults beside a converged bake (1024 directions at every texel, another
  seed) from the same camera and exposure, and NVIDIA FLIP's error map between the two (black:
  the same; gi.output.perceptual).

    .venv/bin/python scripts/readme_images.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import GI_BAKE  # noqa: E402

from gi.core.fileio import write_png  # noqa: E402
from gi.output.folder import BakeFolder  # noqa: E402
from gi.output.perceptual import VIEW_SIZE, flip_map, render  # noqa: E402
from gi.output.preview import view_command  # noqa: E402

IMAGES = ROOT / "docs" / "images"
ROOM = ["bake", "builtin:room", "--resolution", "512", "--bounces", "3", "--no-preview",
        "--quiet"]


def gi_bake(*args: str) -> None:
    subprocess.run([*GI_BAKE, *args], check=True, capture_output=True)


def demo_images(tmp: Path) -> None:
    gi_bake("demo", "-o", str(tmp / "demo"), "--quiet")
    for mode, name in (("full", "demo-full.png"), ("direct", "demo-direct.png")):
        subprocess.run(view_command(tmp / "demo", IMAGES / name, VIEW_SIZE, "--mode", mode),
                       check=True, capture_output=True)


def room_flip(tmp: Path) -> None:
    from PIL import Image

    gi_bake(*ROOM, "-o", str(tmp / "room"))
    gi_bake(*ROOM, "--directions", "1024", "--indirect-spacing", "1", "--seed", "99",
            "-o", str(tmp / "reference"))
    eye, target, exposure = BakeFolder(tmp / "reference").camera()
    shots = [np.asarray(Image.open(render(tmp / name, tmp / f"{name}.png", eye, target,
                                          exposure)).convert("RGB"))
             for name in ("room", "reference")]
    error, mean = flip_map(*shots[::-1])
    flip8 = np.clip(error * 255.0 + 0.5, 0, 255).astype(np.uint8)
    gap = np.full((shots[0].shape[0], 8, 3), 255, np.uint8)
    write_png(IMAGES / "room-flip.png", np.concatenate([shots[0], gap, shots[1], gap, flip8],
                                                       axis=1))
    print(f"room-flip.png: mean FLIP {mean:.4f} (this one view)", file=sys.stderr)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        demo_images(Path(tmp))
        room_flip(Path(tmp))


if __name__ == "__main__":
    main()
