"""`gi-bake web DIR -o SITE`: a bake folder as a static web page (three.js), docs/consume.md.

SITE holds everything the page loads, nothing from a CDN:

    index.html, gi-web.js     the page (gi/output/site/)
    gi-site.json              the camera, exposure and direct-light textures gi-view uses
    baked.glb, probes.json    the bake's own files, as gi-bake bake wrote them
    direct.png                the direct-only lightmap, RGBM like baked.glb's (the "direct" mode);
                              direct_1.png, ... for an atlas of several pages
    three/                    the three.js modules the page imports (carried by gi's package)
                              (npm, pinned in web/package.json; scripts/setup.sh installs it)

The page is a second face on the same files, not a second bake: it computes no lighting.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import re
import shutil
import socketserver
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import write_bytes_atomic, write_json_atomic
from gi.output.folder import BAKED_GLB, PROBES, BakeFolder
from gi.output.staging import writing_folder
from gi.scene.gltf_export import YFOV_DEG
from gi.scene.rgbm import lightmap_texture

PAGE = Path(__file__).with_name("site")
PAGE_FILES = ("index.html", "gi-web.js")
SITE_FILES = {*PAGE_FILES, "gi-site.json", BAKED_GLB, PROBES, "three"}


def direct_png(page: int) -> str:
    return "direct.png" if page == 0 else f"direct_{page}.png"
# the modules gi-web.js imports; what they import in turn is followed from their source
THREE_ENTRY = ("build/three.module.js", "examples/jsm/loaders/GLTFLoader.js",
               "examples/jsm/controls/OrbitControls.js")
# three.js as gi ships it: the page's modules, its licence and package.json (its version)
VENDORED_THREE = PAGE / "three"
_RELATIVE_IMPORT = re.compile(r"""(?:import|export)[^'"]*?from\s*['"](\.{1,2}/[^'"]+)['"]""")


def three_dir() -> Path:
    """Where three.js is: $GI_THREE (a `three` package folder), else the modules gi carries
    as package data (VENDORED_THREE, from scripts/vendor_three.py)."""
    given = os.environ.get("GI_THREE")
    path = Path(given) if given else VENDORED_THREE
    if not (path / "build" / "three.module.js").is_file():
        raise GiError(f"three.js is not at {path}: " + (
            "GI_THREE must name a `three` package folder" if given else
            "this gi install lacks its package data (reinstall gi-toolkit)"))
    return path


def three_files(root: Path) -> list[str]:
    """The three.js files the page needs: the entry modules and every relative import."""
    todo, seen = list(THREE_ENTRY), set()
    while todo:
        rel = todo.pop()
        if rel in seen:
            continue
        seen.add(rel)
        text = (root / rel).read_text(encoding="utf-8")
        for ref in _RELATIVE_IMPORT.findall(text):
            todo.append(os.path.normpath(os.path.join(os.path.dirname(rel), ref)))
    return sorted(seen) + ["LICENSE"]


def export_site(bake: str | Path, site: str | Path) -> Path:
    """Write the static site of a bake folder; returns the site folder."""
    folder = BakeFolder(bake).require()
    glb = folder.baked_glb()
    three = three_dir()
    eye, target, exposure = folder.camera()
    report = folder.report()
    direct = [lightmap_texture(p, exposure)
              for p in np.split(folder.image("direct"), folder.texels().pages)]
    pages = {direct_png(k) for k in range(len(direct))}  # and an older site's, if more
    pages |= {p.name for p in Path(site).glob("direct_*.png")}
    with writing_folder(site, {"gi-site.json"}, SITE_FILES | pages, "site") as out:
        for name in PAGE_FILES:
            shutil.copyfile(PAGE / name, out / name)
        for rel in three_files(three):
            (out / "three" / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(three / rel, out / "three" / rel)
        shutil.copyfile(glb, out / BAKED_GLB)  # the page reads the bake's files by their names
        if folder.has_probes():
            shutil.copyfile(folder.probes_file(), out / PROBES)
        for k, page in enumerate(direct):
            write_bytes_atomic(out / direct_png(k), page.png)
        write_json_atomic(out / "gi-site.json", {
            "scene": report.get("scene", folder.path.name), "glb": BAKED_GLB,
            "camera": {"eye": eye.tolist(), "target": target.tolist(), "fov": YFOV_DEG},
            "exposure": exposure,
            "direct": [{"png": direct_png(k), "range": p.range} for k, p in enumerate(direct)],
            "three": json.loads((three / "package.json").read_text())["version"]})
    return Path(site)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map,
                      ".js": "text/javascript", ".glb": "model/gltf-binary"}

    def log_message(self, *args) -> None:  # the command prints the URL; no line per request
        pass


def serve(site: str | Path, port: int = 8000, host: str = "127.0.0.1",
          ready=None) -> None:
    """Serve a site folder over HTTP until interrupted; `ready(url)` hears where."""
    handler = functools.partial(_QuietHandler, directory=str(site))
    try:
        server = socketserver.ThreadingTCPServer((host, port), handler)
    except OSError as err:
        raise GiError(f"cannot serve on {host}:{port} ({err.strerror}): give another --port")
    with server:
        if ready:
            ready(f"http://{host}:{server.server_address[1]}/")
        server.serve_forever()
