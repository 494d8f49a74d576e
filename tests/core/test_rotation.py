"""Rotations as glTF nodes state them (gi.core.rotation): a light's or camera's quaternion."""

import numpy as np
from scipy.spatial.transform import Rotation

from gi.core.rotation import look_frame, look_rotation, matrix_quaternion


def _random_rotations(count: int, seed: int) -> np.ndarray:
    return Rotation.random(count, random_state=seed).as_matrix()


def test_the_quaternion_of_a_matrix_has_scipys_bits():
    """The GLB's bytes are digested (tests/bake_digests.py): the quaternion must be scipy's,
    bit for bit, over random rotations and the frames a look rotation builds (near the poles,
    on the axes, where the trace or one diagonal entry wins)."""
    rng = np.random.default_rng(7)
    frames = [m for m in _random_rotations(4000, 3)]
    axes = [np.array(v, float) for v in np.ndindex(3, 3, 3) if any(c != 1 for c in v)]
    forwards = [rng.normal(size=3) for _ in range(2000)] + [a - 1 for a in axes] + \
        [np.array([0.0, -1.0, 0.0]) + 1e-3 * rng.normal(size=3) for _ in range(500)]
    for f in forwards:
        frames.append(look_frame(f))
    for m in frames:
        assert matrix_quaternion(m.tolist()) == Rotation.from_matrix(m).as_quat().tolist()


def test_a_look_rotation_turns_minus_z_onto_the_direction():
    rng = np.random.default_rng(11)
    for f in [rng.normal(size=3) for _ in range(200)] + [np.array([0.0, -1.0, 0.0])]:
        x, y, z, w = look_rotation(f)
        v = np.array([0.0, 0.0, -1.0])  # rotated by the quaternion, in closed form
        u = np.array([x, y, z])
        turned = v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))
        assert np.allclose(turned, f / np.linalg.norm(f), atol=1e-12)
