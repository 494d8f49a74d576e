"""The Khronos glTF Validator (web/node_modules, from scripts/setup.sh), run with node."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VALIDATOR = ROOT / "web" / "validate.mjs"


def validate_all(paths: list[Path]) -> dict[str, dict]:
    """The validator's issues for each file, by its path as given, in one node process."""
    node = shutil.which("node")
    if node is None or not (ROOT / "web" / "node_modules" / "gltf-validator").is_dir():
        pytest.fail("the glTF validator is not installed: run scripts/setup.sh (needs node, npm)")
    r = subprocess.run([node, str(VALIDATOR), *map(str, paths)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return {rep["path"]: rep["issues"] for rep in map(json.loads, r.stdout.splitlines())}


def validate(path: Path) -> dict:
    """The validator's issues for one file."""
    return validate_all([path])[str(path)]
