#!/usr/bin/env python
"""The documentation's pictures, made anew from the code as it is:

- docs/images/demo-direct.png, demo-full.png (the README): `gi-bake demo`'s bake as gi-view
  renders it, direct light only and full GI (the paper's fig. 3);
- docs/images/room-flip.png (docs/bench-flip.md): `gi-bake bake builtin:room --resolution 512
  --bounces 3` at its defaults beside a converged bake (two of 4096 directions at every texel
  averaged, as scripts/bench_flip.py makes it) from the same camera and exposure, and NVIDIA
  FLIP's error map between the two (black: the same; gi.output.perceptual);
- with `--before FOLDER`, docs/images/room-before-after.png (docs/bench-flip.md): the same
  command's bake by an earlier gi (FOLDER, e.g. made in a `git worktree` of that commit), today's
  and the reference, from the reference's camera and exposure, with FLIP's map of each of the
  two against the reference below it.

    .venv/bin/python scripts/readme_images.py [--before FOLDER]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import GI_BAKE, REFERENCE_DIRECTIONS, converged_reference  # noqa: E402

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


def room_flip(tmp: Path, before: Path | None, home: Path | None) -> None:
    gi_bake(*ROOM, "-o", str(tmp / "room"))
    reference_folder = converged_reference(
        lambda out, flags: gi_bake(*ROOM, *flags, "-o", str(out)), home or tmp,
        REFERENCE_DIRECTIONS)
    eye, target, exposure = BakeFolder(reference_folder).camera()

    def shot(folder: Path) -> np.ndarray:
        from PIL import Image

        png = render(folder, tmp / f"{folder.name}.png", eye, target, exposure)
        return np.asarray(Image.open(png).convert("RGB"))

    def error_map(test: np.ndarray, name: str) -> np.ndarray:
        error, mean = flip_map(reference, test)
        print(f"{name}: mean FLIP {mean:.4f} (this one view)", file=sys.stderr)
        return np.clip(error * 255.0 + 0.5, 0, 255).astype(np.uint8)

    reference, room = shot(reference_folder), shot(tmp / "room")
    room_error = error_map(room, "today's (room-flip.png, room-before-after.png)")
    write_png(IMAGES / "room-flip.png", side_by_side([room, reference, room_error]))
    if before is not None:
        old = shot(before)
        top = side_by_side([old, room, reference])
        bottom = side_by_side([error_map(old, "before"), room_error, np.full_like(room, 255)])
        gap = np.full((8, top.shape[1], 3), 255, np.uint8)
        write_png(IMAGES / "room-before-after.png", np.concatenate([top, gap, bottom]))


def side_by_side(images: list[np.ndarray]) -> np.ndarray:
    gap = np.full((images[0].shape[0], 8, 3), 255, np.uint8)
    return np.concatenate([part for image in images for part in (image, gap)][:-1], axis=1)


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", type=Path, default=None,
                   help="a builtin:room bake folder made by an earlier gi")
    p.add_argument("--reference", type=Path, default=None,
                   help="a folder to keep the converged reference in (bench_flip.py's of "
                        "builtin:room 512², 3 bounces, its default: the same), or take it from")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        demo_images(Path(tmp))
        room_flip(Path(tmp), args.before, args.reference)


if __name__ == "__main__":
    main(sys.argv[1:])
