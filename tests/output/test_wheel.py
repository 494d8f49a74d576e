"""gi as a user installs it: a wheel, in a fresh virtual environment outside the source tree,
runs `gi-bake demo`, `gi-bake web` and `gi-view --screenshot` with nothing from the checkout
(three.js is package data: gi/output/site/three, scripts/vendor_three.py)."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from gi.output.web import VENDORED_THREE, three_files

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.xdist_group("wheel")


def test_the_vendored_three_js_is_the_pinned_one_and_whole():
    pinned = json.loads((ROOT / "web" / "package.json").read_text())["dependencies"]["three"]
    assert json.loads((VENDORED_THREE / "package.json").read_text())["version"] == pinned
    needed = three_files(VENDORED_THREE)  # every module the page's modules import, and LICENSE
    assert all((VENDORED_THREE / rel).is_file() for rel in needed)
    npm = ROOT / "web" / "node_modules" / "three"
    if npm.is_dir():  # the copy is the npm package's, byte for byte
        for rel in needed:
            assert (VENDORED_THREE / rel).read_bytes() == (npm / rel).read_bytes(), rel


def _run(cmd, cwd, env, timeout=600):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, (cmd, r.stderr[-2000:])
    return r


def test_a_wheel_installed_outside_the_source_tree_runs_demo_web_and_view(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("GI_THREE", "PYTHONPATH")}
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", tmp_path / "dist",
          ROOT], tmp_path, env)
    wheel = next((tmp_path / "dist").glob("gi_toolkit-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"gi/output/site/index.html", "gi/output/site/three/build/three.module.js",
            "gi/output/site/three/LICENSE", "gi/kernels/gather.cl"} <= names

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", venv], tmp_path, env)
    python = venv / "bin" / "python"
    _run([python, "-m", "pip", "install", "--no-deps", "--quiet", wheel], tmp_path, env)
    # the dependencies from the test's own environment, as a plain path: its site-packages'
    # .pth files (the checkout's editable install among them) are not run from there
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     tmp_path, env).stdout.strip())
    deps = next(p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir())
    (site / "zz-gi-test-dependencies.pth").write_text(deps + "\n")
    where = _run([python, "-c", "import gi, gi_entry; print(gi.__file__, gi_entry.__file__)"],
                 tmp_path, env).stdout.split()
    assert all(Path(p).is_relative_to(site) for p in where), where

    bin_ = venv / "bin"
    demo = _run([bin_ / "gi-bake", "demo", "-o", tmp_path / "demo", "--resolution", "32",
                 "--directions", "8", "--quiet"], tmp_path, env)
    assert "no OpenGL for the preview" not in demo.stderr  # the wheel's gi-view rendered it
    _run([bin_ / "gi-bake", "web", tmp_path / "demo", "-o", tmp_path / "site"], tmp_path, env)
    assert (tmp_path / "site" / "three" / "build" / "three.module.js").is_file()
    _run([bin_ / "gi-view", tmp_path / "demo", "--screenshot", tmp_path / "shot.png"],
         tmp_path, env)
    assert (tmp_path / "shot.png").stat().st_size > 0
