"""Rotations as glTF nodes state them: unit quaternions (x, y, z, w)."""

from __future__ import annotations

import math

import numpy as np


def look_rotation(forward: np.ndarray, up=(0.0, 1.0, 0.0)) -> list[float]:
    """The unit quaternion (x, y, z, w) that turns a node's -Z onto `forward`."""
    return matrix_quaternion(look_frame(forward, up).tolist())


def look_frame(forward: np.ndarray, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(3, 3) the rotation whose columns are a node's x, y and z looking along `forward`."""
    f = forward / np.linalg.norm(forward)
    up = np.asarray(up, float)
    if abs(f @ up) > 0.999:
        up = np.array([1.0, 0.0, 0.0])
    x = np.cross(up, -f)
    x /= np.linalg.norm(x)
    y = np.cross(-f, x)
    return np.column_stack([x, y, -f])


def matrix_quaternion(m: list[list[float]]) -> list[float]:
    """The unit quaternion (x, y, z, w) of a rotation matrix: Markley's method (2008), from
    the largest of the trace and the diagonal, so no component is found as a small difference
    of large ones. The same operations in the same order as scipy's Rotation.from_matrix, so
    the same bits (tests/core/test_rotation.py), without importing scipy.spatial (0.07 s of
    every bake's outputs, whose glTF files name their lights' and camera's rotations)."""
    d = [m[0][0], m[1][1], m[2][2], m[0][0] + m[1][1] + m[2][2]]
    c = max(range(4), key=lambda i: (d[i], -i))  # the first of equals, as argmax
    if c == 3:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1 + d[3]]
    else:
        i, j, k = c, (c + 1) % 3, (c + 2) % 3
        q = [0.0] * 4
        q[i] = 1 - d[3] + 2 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return [v / n for v in q]
