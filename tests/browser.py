"""A real browser for the tests: Debian's Chromium, headless, driven by Playwright for Python
(its own browser download is not available here), WebGL 2 through SwiftShader; the page served
by gi's own static server on a free localhost port."""

import shutil
import threading
from contextlib import contextmanager
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
# as the machine notes have it: no background connections to a closed network, software WebGL
ARGS = ["--no-sandbox", "--disable-gpu-sandbox", "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"]


def chromium() -> str:
    path = shutil.which("chromium") or (CHROMIUM if Path(CHROMIUM).is_file() else None)
    if path is None:
        pytest.fail("Chromium is not installed: run scripts/setup.sh (apt-get install chromium)")
    return path


@contextmanager
def served(site: Path):
    """The site on http://127.0.0.1:PORT/ for the duration."""
    from gi.output.web import serve

    url, up = [], threading.Event()
    threading.Thread(target=serve, args=(site, 0), daemon=True,
                     kwargs={"ready": lambda u: (url.append(u), up.set())}).start()
    assert up.wait(10), "the site's server did not start"
    yield url[0]


@contextmanager
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium(), args=ARGS)
        try:
            yield b
        finally:
            b.close()


def open_page(b, url: str, size: tuple[int, int]):
    """(page, log): the page loaded and its first frame drawn; log gathers console errors,
    page errors and every request that left the site's own server."""
    page = b.new_page(viewport={"width": size[0], "height": size[1]})
    log = {"errors": [], "foreign": []}
    page.on("console", lambda m: m.type == "error" and log["errors"].append(m.text))
    page.on("pageerror", lambda e: log["errors"].append(str(e)))
    own = (url, f"blob:{url.rstrip('/')}", "data:")  # blob: the glb's images, made in page
    page.on("request", lambda r: r.url.startswith(own) or log["foreign"].append(r.url))
    page.goto(f"{url}?w={size[0]}&h={size[1]}&ui=0")
    page.evaluate("async () => { await window.gi.ready; }")
    return page, log


def frame(page, mode: str):
    """The canvas's pixels (H, W, 3) uint8 in one of the page's modes."""
    import io

    import numpy as np
    from PIL import Image

    page.evaluate(f"() => window.gi.setMode({mode!r})")
    png = page.locator("canvas").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
