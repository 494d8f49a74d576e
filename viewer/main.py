"""`gi-view DIR`: show what gi computed, computing no lighting itself. A bake's folder
(`gi-bake bake`/`demo`) shows the static scene with its outgoing radiance Le + rho E / pi
sampled through the lightmap UVs; an SH folder (`gi-bake sh`, `DIR/sh` of the demo) shows a
sphere lit by E(n) = sum L_lm A_lm(n) from the A_lm texture (paper §5.2.4).

`--screenshot out.png` renders headless through EGL and exits; without it a window opens
(GLFW): drag to orbit, scroll to zoom, +/- for exposure, Esc to quit.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from gi.errors import GiError

from .camera import Camera, gl_matrix, parse_camera
from .sh_sphere import SHSphereRenderer, load_sh_scene


def load_view(folder, exposure: float | None):
    """(make_renderer(ctx), default camera) for a bake folder or an SH folder."""
    from pathlib import Path

    folder = Path(folder)
    if (folder / "radiance.exr").is_file() and (folder / "texels.npz").is_file():
        return _bake_view(folder, exposure)
    scene = load_sh_scene(folder)
    return (lambda ctx: SHSphereRenderer(ctx, scene, exposure)), Camera()


def _bake_view(folder, exposure: float | None):
    import json

    from gi.fileio import read_image

    from .lightmap_mesh import LightmapMeshRenderer

    radiance = read_image(folder / "radiance.exr")
    try:
        with np.load(folder / "texels.npz") as z:
            tri_pos, tri_uv = z["tri_pos"], z["tri_uv"]
            w, h = int(z["width"]), int(z["height"])
        report = json.loads((folder / "report.json").read_text())
    except (OSError, KeyError, ValueError) as err:
        raise GiError(f"{folder}: the bake's files are broken ({err}): bake it again") from None
    cam = report.get("camera", {})
    camera = Camera(tuple(cam.get("eye", (0, 0, 3))), tuple(cam.get("target", (0, 0, 0))),
                    (0.0, 1.0, 0.0), 50.0)
    positions = tri_pos.reshape(-1, 3)
    uv = (tri_uv / [w, h]).reshape(-1, 2)
    exp = exposure if exposure is not None else float(cam.get("exposure", 1.0))
    return (lambda ctx: LightmapMeshRenderer(ctx, positions, uv, radiance, exp)), camera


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


def render_offscreen(folder, size=(640, 480), camera: Camera | None = None,
                     exposure: float | None = None) -> np.ndarray:
    """(H, W, 3) uint8 sRGB image of the folder's SH sphere, rendered headless (EGL)."""
    import moderngl

    make_renderer, default_camera = load_view(folder, exposure)
    try:
        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as err:  # no EGL / no GPU driver at all
        raise GiError(f"cannot create a headless OpenGL context through EGL ({err}): install "
                      "Mesa's EGL (libegl1) or a GPU driver") from None
    try:
        w, h = size
        fbo = ctx.framebuffer(ctx.renderbuffer((w, h)), ctx.depth_renderbuffer((w, h)))
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        renderer = make_renderer(ctx)
        cam = camera or default_camera
        renderer.draw(gl_matrix(_projection(cam, w / h) @ cam.view()))
        pixels = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)
        return pixels[::-1].copy()  # GL rows run bottom to top
    finally:
        ctx.release()


def _projection(cam: Camera, aspect: float) -> np.ndarray:
    d = float(np.linalg.norm(np.subtract(cam.eye, cam.target))) or 1.0
    return cam.projection(aspect, near=0.01 * d, far=1000.0 * d)


def run_window(folder, size, camera: Camera | None, exposure: float | None) -> None:
    import glfw
    import moderngl

    make_renderer, default_camera = load_view(folder, exposure)
    if not glfw.init():
        raise GiError("cannot open a window (no display?): use --screenshot out.png headless")
    try:
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        window = glfw.create_window(size[0], size[1], f"gi-view {folder}", None, None)
        if not window:
            raise GiError("cannot open a window (no display?): use --screenshot out.png")
        glfw.make_context_current(window)
        ctx = moderngl.create_context()
        renderer = make_renderer(ctx)
        cam = camera or default_camera
        offset = np.asarray(cam.eye, float) - np.asarray(cam.target, float)
        radius = float(np.linalg.norm(offset))
        yaw, pitch = np.arctan2(offset[0], offset[2]), np.arcsin(offset[1] / radius)
        state = {"drag": None, "yaw": yaw, "pitch": pitch, "radius": radius}

        def on_scroll(_w, _dx, dy):
            state["radius"] = float(np.clip(state["radius"] * 0.9 ** dy, 1e-3, 1e6))

        def on_key(_w, key, _sc, action, _mods):
            if action != glfw.PRESS:
                return
            if key == glfw.KEY_ESCAPE:
                glfw.set_window_should_close(window, True)
            elif key in (glfw.KEY_EQUAL, glfw.KEY_KP_ADD):
                renderer.exposure *= 1.5
            elif key in (glfw.KEY_MINUS, glfw.KEY_KP_SUBTRACT):
                renderer.exposure /= 1.5

        glfw.set_scroll_callback(window, on_scroll)
        glfw.set_key_callback(window, on_key)
        while not glfw.window_should_close(window):
            x, y = glfw.get_cursor_pos(window)
            if glfw.get_mouse_button(window, glfw.MOUSE_BUTTON_LEFT) == glfw.PRESS:
                if state["drag"] is not None:
                    state["yaw"] -= 0.01 * (x - state["drag"][0])
                    state["pitch"] = float(np.clip(state["pitch"] + 0.01 * (y - state["drag"][1]),
                                                   -1.5, 1.5))
                state["drag"] = (x, y)
            else:
                state["drag"] = None
            r, yw, pt = state["radius"], state["yaw"], state["pitch"]
            eye = np.asarray(cam.target) + (r * np.cos(pt) * np.sin(yw), r * np.sin(pt),
                                            r * np.cos(pt) * np.cos(yw))
            view_cam = Camera(tuple(eye), cam.target, cam.up, cam.fov_y_deg)
            w, h = glfw.get_framebuffer_size(window)
            ctx.viewport = (0, 0, w, h)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.clear(0.0, 0.0, 0.0, 1.0)
            renderer.draw(gl_matrix(_projection(view_cam, w / max(h, 1)) @ view_cam.view()))
            glfw.swap_buffers(window)
            glfw.poll_events()
    finally:
        glfw.terminate()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="gi-view", description=__doc__.splitlines()[0])
    p.add_argument("folder", help="output folder of `gi-bake bake`, `demo` or `sh`")
    p.add_argument("--screenshot", help="render headless (EGL) to this PNG and exit")
    p.add_argument("--size", type=_size, default=(640, 480), help="W,H (default 640,480)")
    p.add_argument("--camera", type=_camera, default=None, help="eye,target,up: nine numbers")
    p.add_argument("--exposure", type=float, default=None,
                   help="display exposure (default: 1 / mean outgoing radiance)")
    args = p.parse_args(argv)
    try:
        if args.screenshot:
            from gi.fileio import write_png

            write_png(args.screenshot, render_offscreen(args.folder, args.size, args.camera,
                                                        args.exposure))
            print(f"wrote {args.screenshot}", file=sys.stderr)
        else:
            run_window(args.folder, args.size, args.camera, args.exposure)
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
