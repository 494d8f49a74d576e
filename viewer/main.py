"""`gi-view DIR | FILE.glb`: show what gi computed, computing no lighting itself.

- a bake folder (`gi-bake bake`/`demo`): static meshes as albedo × E/π + emission from the
  lightmap, dynamic meshes lit by the probe grid through the A_lm texture (viewer/bake_view.py);
- a `baked.glb`: its static meshes and lightmap;
- an SH folder (`gi-bake sh`, the demo's `sh/`): a sphere lit by E(n) = Σ L_lm A_lm(n).

`--screenshot out.png` renders headless through EGL and exits. In a window (GLFW):
drag to orbit, scroll to zoom, Tab for a fly camera (WASD, Q/E down/up, drag to look);
1 full GI, 2 direct only, 3 lightmap only, 4 SH only; G texel grid; B chart borders;
+/- exposure; Esc quits.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import load_codecs, write_png
from gi.output.folder import BakeFolder
from gi.sh.folder import ShFolder

from .bake_view import MODES, BakeRenderer, load_bake, load_glb
from .camera import Camera, gl_matrix, parse_camera
from .sh_sphere import SHSphereRenderer, load_sh_scene


def load_view(source, exposure: float | None, mode: str = "full", grid: bool = False,
              charts: bool = False):
    """(make_renderer(ctx), default camera) for a bake folder, a baked .glb or an SH folder."""

    path = Path(source)
    if path.suffix.lower() == ".glb":
        if not path.is_file():
            raise GiError(f"{path}: no such file")
        scene = load_glb(path)
    elif BakeFolder(path).looks_like_bake():
        scene = load_bake(path)
    elif ShFolder(path).looks_like_sh():
        sh = load_sh_scene(path)
        return (lambda ctx: SHSphereRenderer(ctx, sh, exposure)), Camera()
    else:
        raise GiError(f"{path}: no lightmap.exr (a bake) nor sh.json (SH) here: give a folder "
                      "written by `gi-bake bake`, `demo` or `sh`, or a baked .glb")
    if mode == "sh" and scene.alm_rgba is None:
        raise GiError(f"{path}: no probes to show SH with (the bake had no dynamic meshes or "
                      "probe positions)")
    eye, target = scene.camera
    return ((lambda ctx: BakeRenderer(ctx, scene, exposure, mode, grid, charts)),
            Camera(tuple(eye), tuple(target), (0.0, 1.0, 0.0), 50.0))


def _projection(cam: Camera, aspect: float) -> np.ndarray:
    d = float(np.linalg.norm(np.subtract(cam.eye, cam.target))) or 1.0
    return cam.projection(aspect, near=0.01 * d, far=1000.0 * d)


def headless_context():
    """A standalone OpenGL context through EGL, or a one-line error."""
    import moderngl

    try:
        return moderngl.create_standalone_context(backend="egl")
    except Exception as err:  # no EGL / no GPU driver at all
        raise GiError(f"cannot create a headless OpenGL context through EGL ({err}): install "
                      "Mesa's EGL (libegl1) or a GPU driver") from None


def render_offscreen(source, size=(640, 480), camera: Camera | None = None,
                     exposure: float | None = None, mode: str = "full", grid: bool = False,
                     charts: bool = False, frames: int = 1, ctx=None) -> np.ndarray:
    """(H, W, 3) uint8 sRGB image, rendered headless (EGL; `ctx`: a headless_context made
    earlier, released here). `frames` > 1 draws that many times (for the frame-rate
    benchmark) and returns the last."""
    import moderngl

    try:
        make_renderer, default_camera = load_view(source, exposure, mode, grid, charts)
    except BaseException:
        if ctx is not None:
            ctx.release()
        raise
    ctx = ctx or headless_context()
    try:
        w, h = size
        fbo = ctx.framebuffer(ctx.renderbuffer((w, h)), ctx.depth_renderbuffer((w, h)))
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        renderer = make_renderer(ctx)
        cam = camera or default_camera
        mvp = gl_matrix(_projection(cam, w / h) @ cam.view())
        for _ in range(max(frames, 1)):
            fbo.clear(0.0, 0.0, 0.0, 1.0)
            renderer.draw(mvp)
        pixels = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)
        return pixels[::-1].copy()  # GL rows run bottom to top
    finally:
        ctx.release()


class _Controls:
    """Orbit (default) and fly cameras driven by GLFW input."""

    def __init__(self, cam: Camera):
        self.cam = cam
        offset = np.asarray(cam.eye, float) - np.asarray(cam.target, float)
        self.radius = float(np.linalg.norm(offset)) or 1.0
        self.yaw = float(np.arctan2(offset[0], offset[2]))
        self.pitch = float(np.arcsin(np.clip(offset[1] / self.radius, -1, 1)))
        self.fly = False
        self.eye = np.asarray(cam.eye, float)
        self.drag = None

    def look(self, dx: float, dy: float) -> None:
        self.yaw -= 0.01 * dx
        self.pitch = float(np.clip(self.pitch + (-0.01 if self.fly else 0.01) * dy, -1.5, 1.5))

    def forward(self) -> np.ndarray:
        return -np.array([np.cos(self.pitch) * np.sin(self.yaw), np.sin(self.pitch),
                          np.cos(self.pitch) * np.cos(self.yaw)])

    def camera(self) -> Camera:
        if self.fly:
            return Camera(tuple(self.eye), tuple(self.eye + self.forward()), self.cam.up,
                          self.cam.fov_y_deg)
        eye = np.asarray(self.cam.target) - self.radius * self.forward()
        return Camera(tuple(eye), self.cam.target, self.cam.up, self.cam.fov_y_deg)

    def toggle_fly(self) -> None:
        self.eye = np.asarray(self.camera().eye, float)
        self.fly = not self.fly


def run_window(source, size, camera: Camera | None, exposure: float | None, mode: str,
               grid: bool, charts: bool) -> None:
    import glfw
    import moderngl

    make_renderer, default_camera = load_view(source, exposure, mode, grid, charts)
    if not glfw.init():
        raise GiError("cannot open a window (no display?): use --screenshot out.png headless")
    try:
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        window = glfw.create_window(size[0], size[1], f"gi-view {source}", None, None)
        if not window:
            raise GiError("cannot open a window (no display?): use --screenshot out.png")
        glfw.make_context_current(window)
        ctx = moderngl.create_context()
        renderer = make_renderer(ctx)
        controls = _Controls(camera or default_camera)
        has_modes = hasattr(renderer, "mode")

        def on_scroll(_w, _dx, dy):
            controls.radius = float(np.clip(controls.radius * 0.9 ** dy, 1e-3, 1e6))

        def on_key(_w, key, _sc, action, _mods):
            if action != glfw.PRESS:
                return
            if key == glfw.KEY_ESCAPE:
                glfw.set_window_should_close(window, True)
            elif key in (glfw.KEY_EQUAL, glfw.KEY_KP_ADD):
                renderer.exposure *= 1.5
            elif key in (glfw.KEY_MINUS, glfw.KEY_KP_SUBTRACT):
                renderer.exposure /= 1.5
            elif key == glfw.KEY_TAB:
                controls.toggle_fly()
            elif has_modes and glfw.KEY_1 <= key <= glfw.KEY_5:
                wanted = MODES[key - glfw.KEY_1]
                if wanted != "sh" or renderer.scene.alm_rgba is not None:
                    renderer.mode = wanted
            elif has_modes and key == glfw.KEY_G:
                renderer.grid = not renderer.grid
            elif has_modes and key == glfw.KEY_B:
                renderer.charts = not renderer.charts

        glfw.set_scroll_callback(window, on_scroll)
        glfw.set_key_callback(window, on_key)
        speed = 0.02 * controls.radius
        while not glfw.window_should_close(window):
            x, y = glfw.get_cursor_pos(window)
            if glfw.get_mouse_button(window, glfw.MOUSE_BUTTON_LEFT) == glfw.PRESS:
                if controls.drag is not None:
                    controls.look(x - controls.drag[0], y - controls.drag[1])
                controls.drag = (x, y)
            else:
                controls.drag = None
            if controls.fly:
                f = controls.forward()
                right = np.cross(f, controls.cam.up)
                right /= np.linalg.norm(right)
                for key, step in ((glfw.KEY_W, f), (glfw.KEY_S, -f), (glfw.KEY_D, right),
                                  (glfw.KEY_A, -right), (glfw.KEY_E, np.array([0, 1.0, 0])),
                                  (glfw.KEY_Q, np.array([0, -1.0, 0]))):
                    if glfw.get_key(window, key) == glfw.PRESS:
                        controls.eye = controls.eye + speed * step
            w, h = glfw.get_framebuffer_size(window)
            ctx.viewport = (0, 0, w, h)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.clear(0.0, 0.0, 0.0, 1.0)
            cam = controls.camera()
            renderer.draw(gl_matrix(_projection(cam, w / max(h, 1)) @ cam.view()))
            glfw.swap_buffers(window)
            glfw.poll_events()
    finally:
        glfw.terminate()


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError("--size is W,H") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise argparse.ArgumentTypeError("--size must be 1..16384 on each side")
    return w, h


def _camera(text: str) -> Camera:
    try:
        return parse_camera(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="gi-view", description=__doc__.splitlines()[0])
    p.add_argument("source", help="a folder of `gi-bake bake`, `demo` or `sh`, or a baked .glb")
    p.add_argument("--screenshot", help="render headless (EGL) to this PNG and exit")
    p.add_argument("--size", type=_size, default=(640, 480), help="W,H (default 640,480)")
    p.add_argument("--camera", type=_camera, default=None, help="eye,target,up: nine numbers")
    p.add_argument("--exposure", type=float, default=None,
                   help="display exposure (default: from the bake)")
    p.add_argument("--mode", choices=list(MODES), default="full",
                   help="full GI, direct light only, the lightmap alone, or SH probes only")
    p.add_argument("--grid", action="store_true", help="draw the lightmap's texel grid")
    p.add_argument("--charts", action="store_true", help="draw the chart borders")
    # gi-bake's preview: started before the bake ends, it waits for a line on stdin (the
    # folder is written), or exits at once on an empty input (no preview after all)
    p.add_argument("--when-told", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    try:
        ctx = None
        if args.when_told:  # OpenGL and the codecs brought up while the bake runs
            ctx = headless_context()
            load_codecs()
            if not sys.stdin.readline().strip():
                ctx.release()
                return 0
        if args.screenshot:
            write_png(args.screenshot, render_offscreen(args.source, args.size, args.camera,
                                                        args.exposure, args.mode, args.grid,
                                                        args.charts, ctx=ctx))
            print(f"wrote {args.screenshot}", file=sys.stderr)
        else:
            run_window(args.source, args.size, args.camera, args.exposure, args.mode,
                       args.grid, args.charts)
        return 0
    except GiError as err:
        print(f"gi-view: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception as err:
        if os.environ.get("GI_DEBUG"):
            raise
        print(f"gi-view: internal error: {type(err).__name__}: {err} "
              "(set GI_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return 70
