"""Look-at camera and perspective projection (column-major float32 for OpenGL)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    eye: tuple[float, float, float] = (0.0, 0.0, 3.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_y_deg: float = 45.0

    def view(self) -> np.ndarray:
        eye, target, up = (np.asarray(v, float) for v in (self.eye, self.target, self.up))
        f = target - eye
        f /= np.linalg.norm(f)
        s = np.cross(f, up)
        s /= np.linalg.norm(s)
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def projection(self, aspect: float, near: float = 0.05, far: float = 100.0) -> np.ndarray:
        t = 1.0 / np.tan(np.radians(self.fov_y_deg) / 2)
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = t / aspect, t
        m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
        m[3, 2] = -1.0
        return m

    def rays(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """(origin, unit directions (H, W, 3)) through pixel centres, row 0 at the top."""
        inv = np.linalg.inv(self.projection(width / height) @ self.view())
        x = (np.arange(width) + 0.5) / width * 2 - 1
        y = 1 - (np.arange(height) + 0.5) / height * 2
        xx, yy = np.meshgrid(x, y)
        clip = np.stack([xx, yy, np.ones_like(xx), np.ones_like(xx)], axis=-1)
        world = clip @ inv.T
        world = world[..., :3] / world[..., 3:]
        d = world - np.asarray(self.eye)
        return np.asarray(self.eye, float), d / np.linalg.norm(d, axis=-1, keepdims=True)


def gl_matrix(m: np.ndarray) -> bytes:
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()  # OpenGL is column-major


def parse_camera(text: str) -> Camera:
    """'ex,ey,ez,tx,ty,tz,ux,uy,uz' -> Camera."""
    values = [float(v) for v in text.split(",")]
    if len(values) != 9:
        raise ValueError("a camera is eye,target,up: nine numbers")
    return Camera(tuple(values[:3]), tuple(values[3:6]), tuple(values[6:]))
