"""The code's shape holds: no import cycles, no lazy import of gi's own modules, every flag in
the CLI's table names a real setting, and library errors reach the user in flag terms."""

import ast
from dataclasses import fields
from pathlib import Path

import pytest

from gi.atlas.uv import UVSettings
from gi.bake.distributed import DaskPasses
from gi.bake.passes import DevicePasses, Passes, PeelPasses
from gi.bake.peel import PeelSettings
from gi.bake.settings import BakeSettings
from gi.cli.options import BAKE_FLAGS, FLAGS, in_flags
from gi.core.errors import GiError, SettingError
from gi.scene.file import BAKE_KEYS
from gi.trace.shadow_map import ShadowMapSettings

from gi_cli import run_gi

REPO = Path(__file__).resolve().parents[2]
MAX_LINES = 400


def _modules() -> dict[str, Path]:
    out = {}
    for p in (REPO / "gi").rglob("*.py"):
        parts = p.relative_to(REPO).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    for p in (REPO / "viewer").glob("*.py"):
        out["gi.viewer" + ("" if p.stem == "__init__" else "." + p.stem)] = p
    return out


def _imports(name: str, tree: ast.Module, top_level: bool) -> set[str]:
    nodes = tree.body if top_level else [n for f in ast.walk(tree)
                                         if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                                         for n in ast.walk(f)]
    found = set()
    for n in nodes:
        if isinstance(n, ast.ImportFrom):
            mod = n.module or ""
            if n.level:  # the viewer's relative imports
                mod = name.rsplit(".", n.level)[0] + ("." + mod if mod else "")
            found.add(mod)
        elif isinstance(n, ast.Import):
            found.update(a.name for a in n.names)
    return {m for m in found if m == "gi" or m.startswith("gi.")}


def test_no_import_cycles():
    mods = _modules()
    graph = {m: _imports(m, ast.parse(p.read_text()), True) & set(mods) for m, p in mods.items()}
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for n in graph[m]:
            assert state.get(n) != 1, f"import cycle: {' -> '.join(path + [n])}"
            if n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])


def test_gi_modules_are_imported_at_the_top():
    # lazy imports are for heavy optional dependencies only; one of gi's own could hide a cycle
    lazy = {m: sorted(_imports(m, ast.parse(p.read_text()), False))
            for m, p in _modules().items()}
    assert not {m: v for m, v in lazy.items() if v}


def test_modules_stay_small():
    long = {m: n for m, p in _modules().items()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"over {MAX_LINES} lines (split them, or say why at their top): {long}"


def test_every_flag_names_a_real_setting():
    owners = {"BakeSettings": BakeSettings, "UVSettings": UVSettings,
              "PeelSettings": PeelSettings, "ShadowMapSettings": ShadowMapSettings}
    for qualified in FLAGS:
        if "." in qualified:
            owner, name = qualified.split(".")
            assert name in {f.name for f in fields(owners[owner])}, qualified
    assert {f.field for f in BAKE_FLAGS} <= {f.name for f in fields(BakeSettings)}


def test_every_scene_file_bake_key_is_a_setting():
    """A TOML [bake] key names a BakeSettings field (or `atlas`, UVSettings.per_object, or an
    adaptive bake's target), so the scene file, the flags and the library speak one set of
    names; and the bake's scene.toml writes every field it can."""
    from gi.output.recipe import SETTING_KEYS

    names = {f.name for f in fields(BakeSettings)}
    assert set(BAKE_KEYS) - {"atlas", "target_error", "time_budget"} <= names
    assert set(SETTING_KEYS) == names - {"tolerance", "max_bounces"}
    assert set(SETTING_KEYS) <= set(BAKE_KEYS)
    assert {f.field for f in BAKE_FLAGS} <= set(BAKE_KEYS)  # every flag has its TOML key


def test_every_way_of_running_a_bake_implements_passes():
    members = [n for n in vars(Passes) if not n.startswith("_") and callable(vars(Passes)[n])]
    assert {"direct", "record", "bounce", "record_to_host", "record_from_host"} <= set(members)
    for impl in (DevicePasses, PeelPasses, DaskPasses):
        missing = [n for n in members if not callable(getattr(impl, n, None))]
        assert not missing, f"{impl.__name__} lacks {missing}"


def test_library_errors_name_settings_and_the_cli_names_flags(tmp_path):
    with pytest.raises(SettingError, match=r"BakeSettings\.directions = 0"):
        BakeSettings(directions=0).check()
    err = SettingError("BakeSettings.directions", 0, "at least 1 gather direction")
    assert in_flags(err) == "--directions 0: at least 1 gather direction"
    assert in_flags(GiError("lower UVSettings.texel_density or BakeSettings.resolution")) == \
        "lower --texel-density or --resolution"
    assert in_flags(GiError("BakeSettings.tolerance = 2: no flag")) == \
        "BakeSettings.tolerance = 2: no flag"  # a field without a flag keeps its name
    r = run_gi("bake", "builtin:cornell", "--directions", "0", "-o", tmp_path / "x",
               timeout=120)
    assert r.returncode == 1 and "--directions 0: at least 1" in r.stderr, r.stderr
