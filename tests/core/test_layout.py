"""The code's shape holds: no import cycles, no lazy import of gi's own modules, every flag in
the CLI's table names a real setting, and library errors reach the user in flag terms."""

import ast
import re
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from gi.atlas.uv import UVSettings
from gi.bake.distributed import DaskPasses
from gi.bake.passes import DevicePasses, PeelPasses
from gi.bake.peel import PeelSettings
from gi.bake.pipeline import device_passes, sparse_stage
from gi.bake.settings import BakeSettings
from gi.bake.sparse import InterpolatedPasses
from gi.bake.surveys import survey_stage
from gi.cli.options import BAKE_FLAGS, FLAGS, in_flags
from gi.core.errors import GiError, SettingError
from gi.scene.file import BAKE_KEYS
from gi.trace.shadow_map import ShadowMapSettings

from gi_cli import run_gi
from passes_contract import check_passes, protocol_members, signature_mismatches, sphere_job

REPO = Path(__file__).resolve().parents[2]
MAX_LINES = 400
ARCHITECTURE = REPO / "docs" / "architecture.md"

# gi's packages in the order data flows through them: each imports only packages above it.
# docs/architecture.md's picture is made from this table (python tests/core/test_layout.py
# --write, with PYTHONPATH=tests), and a test holds the two equal.
FLOW = [
    ("gi.core", "errors, the OpenCL runtime, files, limits, colour: under every stage"),
    ("gi.scene", "scene files in (glTF, OBJ, PLY, TOML, builtin:); the baked glTF out"),
    ("gi.envmap", "environment maps: layouts, loading, a scene's environment for the kernels"),
    ("gi.sh", "paper §4-5: Y_lm dω tables (eq. 6), L_lm, A_lm (eq. 9), E (eq. 8); `gi-bake sh`"),
    ("gi.atlas", "paper §6.1: lightmap UVs, the position/normal atlases, gutters, seams"),
    ("gi.trace", "visibility: the BVH and its traversal, shadow maps (§6.2)"),
    ("gi.bake", "paper §6: plan, direct light, the gather (§6.4), bounces, post-process"),
    ("gi.probes", "SH probes for dynamic meshes, captured from the baked scene (§5.2.2)"),
    ("gi.output", "the bake folder (BakeFolder): writing, sampling, inspecting, sweeps, web"),
    ("gi.viewer", "gi-view: reads a bake or SH folder, computes no lighting"),
    ("gi.cli", "gi-bake: each command a thin call into the packages above"),
]
FLOW_BEGIN = ("<!-- the flow: made by `PYTHONPATH=tests python tests/core/test_layout.py "
              "--write` -->")
FLOW_END = "<!-- end of the flow -->"


def flow_picture() -> str:
    """docs/architecture.md's picture of FLOW."""
    width = max(len(name) for name, _ in FLOW) + 2
    rows = []
    for i, (name, role) in enumerate(FLOW):
        rows.append(f"{name:<{width}}{role}")
        if i + 1 < len(FLOW):
            rows.append("   |")
    return "\n".join([FLOW_BEGIN, "```", *rows, "```", FLOW_END])


def _package(module: str) -> str | None:
    """gi.bake of gi.bake.pipeline; None for gi's own top (gi, gi.__main__: the entry)."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 and not parts[1].startswith("__") else None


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


def test_packages_import_along_the_data_flow():
    order = {name: i for i, (name, _) in enumerate(FLOW)}
    mods = _modules()
    assert {_package(m) for m in mods} - {None} == set(order), "a package FLOW does not list"
    against = []
    for m, p in mods.items():
        here = _package(m)
        for dep in _imports(m, ast.parse(p.read_text()), True) | _imports(
                m, ast.parse(p.read_text()), False):
            there = _package(dep)
            if here and there and there != here and order[there] > order[here]:
                against.append(f"{m} imports {dep}")
    assert not against, f"imports against the flow of docs/architecture.md: {against}"


def test_the_architecture_picture_is_the_flow_table():
    text = ARCHITECTURE.read_text()
    assert flow_picture() in text, "docs/architecture.md is stale: PYTHONPATH=tests python " \
        "tests/core/test_layout.py --write"


def test_gi_modules_are_imported_at_the_top():
    # lazy imports are for heavy optional dependencies only; one of gi's own could hide a cycle
    lazy = {m: sorted(_imports(m, ast.parse(p.read_text()), False))
            for m, p in _modules().items()}
    assert not {m: v for m, v in lazy.items() if v}


# third-party modules slow to import that one path needs: imported inside its function
# (docs/architecture.md); importlib: gi/__init__.py's top-level names, loaded when first used
LAZY = {"scipy", "PIL", "matplotlib", "distributed", "pyoidn", "moderngl", "glfw", "pyvista",
        "DracoPy", "flip_evaluator",
        "trimesh", "xatlas", "OpenImageIO", "importlib"}


def test_only_heavy_optional_modules_are_imported_lazily():
    found = set()
    for p in _modules().values():
        tree = ast.parse(p.read_text())
        for f in ast.walk(tree):
            if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for n in ast.walk(f):
                    if isinstance(n, ast.Import):
                        found |= {a.name.split(".")[0] for a in n.names}
                    elif isinstance(n, ast.ImportFrom) and n.module and not n.level:
                        found.add(n.module.split(".")[0])
    assert found - {"gi"} <= LAZY, f"imported inside a function: {found - LAZY - {'gi'}}"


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


IMPLEMENTATIONS = {"DevicePasses": DevicePasses, "PeelPasses": PeelPasses,
                   "InterpolatedPasses": InterpolatedPasses, "DaskPasses": DaskPasses}


def test_every_way_of_running_a_bake_implements_all_of_passes():
    """Every class of gi.bake that runs passes is here, and each has every member of the
    protocol with the protocol's parameters (inherited or its own); each is called member by
    member below (DaskPasses in tests/bake/test_distributed.py, on a cluster)."""
    assert {"direct", "record", "bounce", "record_to_host", "record_from_host", "release",
            "job"} <= protocol_members()
    found = {name for p in (REPO / "gi" / "bake").glob("*.py")
             for name in re.findall(r"^class (\w+Passes)\b", p.read_text(), re.M)}
    assert found == set(IMPLEMENTATIONS), "a Passes implementation this test does not know"
    for impl in IMPLEMENTATIONS.values():
        assert not signature_mismatches(impl), (impl.__name__, signature_mismatches(impl))


@pytest.mark.parametrize("directional", ["none", "sh"])
def test_device_passes_keep_the_contract(rt, directional):
    job, geo, atlas, _, _ = sphere_job(rt, directional=directional)
    check_passes(DevicePasses(rt, job, geo.bvh, geo.samples), atlas.mask.size, exact=True)
    check_passes(DevicePasses(rt, job.subset(np.arange(0, job.texels, 3)), geo.bvh, None),
                 atlas.mask.size, exact=True)


def test_peel_passes_keep_the_contract(rt):
    job, geo, atlas, settings, _ = sphere_job(rt, visibility="peel", peel_resolution=64,
                                              peel_layers=8)
    make = device_passes(settings, geo)
    check_passes(make(rt, job, geo.bvh, geo.samples), atlas.mask.size, exact=False)


@pytest.mark.parametrize("directional", ["none", "sh"])
def test_interpolated_passes_keep_the_contract(rt, directional):
    job, geo, atlas, settings, plan = sphere_job(rt, directional=directional)
    _, harmonic, _ = survey_stage(rt, geo, settings.seed, plan.leak_guard)
    passes, interp = sparse_stage(rt, DevicePasses, DevicePasses(rt, job, geo.bvh, geo.samples),
                                  job, atlas, geo, harmonic, 4)
    assert len(interp.points) < job.texels  # it does blend
    check_passes(passes, atlas.mask.size, exact=True)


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


def _resolves(dotted: str) -> bool:
    """Whether gi.a.b(.name) names a module of gi (and, past it, attributes of that module)."""
    import importlib

    parts = dotted.split(".")
    for i in range(len(parts), 1, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


def test_kernel_comments_name_modules_that_exist():
    """Every host module a kernel's comments name ("Host twin: gi/bake/gather.py",
    "gi.trace.shadow_map") is there: comments move with the code."""
    stale = []
    for cl in sorted((REPO / "kernels").glob("*.cl")):
        text = cl.read_text()
        stale += [f"{cl.name}: {p}" for p in re.findall(r"\bgi/[\w/]+\.py", text)
                  if not (REPO / p).is_file()]
        stale += [f"{cl.name}: {d}" for d in re.findall(r"\bgi(?:\.\w+)+", text)
                  if not _resolves(d.rstrip("."))]
    assert not stale, f"kernel comments name code that is not there: {stale}"


def test_kernels_weigh_luminance_as_the_host_does():
    from gi.core.color import LUMINANCE

    text = (REPO / "kernels" / "color.cl").read_text()
    weights = re.search(r"#define LUMINANCE_W \(\(float3\)\(([^)]*)\)\)", text).group(1)
    assert np.array_equal(np.float32([float(w.rstrip("f")) for w in weights.split(",")]),
                          np.float32(LUMINANCE))
    literal = re.compile(r"0\.2126f?\s*\*|\*\s*0\.2126|0\.7152")
    elsewhere = [p.name for p in (REPO / "kernels").glob("*.cl")
                 if p.name != "color.cl" and literal.search(p.read_text())]
    assert not elsewhere, f"luminance weights spelled again in {elsewhere}: use luminance()"


def _code_strings(tree: ast.Module) -> list[str]:
    """The string constants of a module's code, docstrings left out."""
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)}
    return [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
            and isinstance(n.value, str) and id(n) not in docs]


def test_only_the_folders_spell_their_file_names():
    """A bake folder's and an SH folder's file names are spelled by BakeFolder's module and
    ShFolder's alone (a name inside a message to the user is text, not a path, and stays)."""
    from gi.output import folder as bake_folder
    from gi.sh import folder as sh_folder

    names = set(bake_folder.OWNED) | {bake_folder.CACHE} | {
        getattr(sh_folder, n) for n in ("SH_JSON", "YLM_DW", "ALM", "ALM_RGBA", "PREVIEW")}
    owners = {Path(bake_folder.__file__).resolve(), Path(sh_folder.__file__).resolve()}
    stray = []
    for p in [*(REPO / "gi").rglob("*.py"), *(REPO / "viewer").glob("*.py"),
              *(REPO / "scripts").glob("*.py")]:
        if p.resolve() in owners:
            continue
        stray += [f"{p.relative_to(REPO)}: {v!r}" for v in _code_strings(ast.parse(p.read_text()))
                  if v in names]
    assert not stray, f"file names spelled outside their folder's owner: {stray}"


def write_architecture() -> None:
    """Put flow_picture() into docs/architecture.md, between its markers."""
    text = ARCHITECTURE.read_text()
    start, end = text.index(FLOW_BEGIN), text.index(FLOW_END) + len(FLOW_END)
    ARCHITECTURE.write_text(text[:start] + flow_picture() + text[end:])


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--write"]:
        sys.exit("python tests/core/test_layout.py --write   # regenerate the docs' flow")
    write_architecture()
