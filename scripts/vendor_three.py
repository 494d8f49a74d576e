#!/usr/bin/env python
"""Copy the three.js modules that `gi-bake web`'s page imports, with three.js's licence and
package.json, from web/node_modules/three (npm ci --prefix web, pinned by web/package-lock.json)
into gi/output/site/three/, the package data every install carries (as Bokeh and Plotly ship
their JavaScript in their wheels). Run it after changing the pinned three.js version:

    .venv/bin/python scripts/vendor_three.py
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gi.output.web import VENDORED_THREE, three_files  # noqa: E402


def main() -> None:
    source = ROOT / "web" / "node_modules" / "three"
    if not (source / "package.json").is_file():
        sys.exit(f"no three.js at {source}: run `npm ci --prefix web` first")
    if VENDORED_THREE.exists():
        shutil.rmtree(VENDORED_THREE)
    files = three_files(source) + ["package.json"]
    for rel in files:
        (VENDORED_THREE / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source / rel, VENDORED_THREE / rel)
    print(f"{len(files)} files of three.js into {VENDORED_THREE}")


if __name__ == "__main__":
    main()
