"""glTF tangents (gi.scene.tangents) against the surfaces' analytic dP/du and handedness."""

import numpy as np
import pytest

from gi.scene.tangents import corner_tangents, needs_tangents


def _grid_plane(u_of, v_of, n=4):
    """An n x n grid of the z = 0 plane, unindexed corners, with (u, v) = (u_of, v_of)(x, y)."""
    corners = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = (i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)
            corners += [a, b, c, a, c, d]
    xy = np.array(corners, float) / n
    pos = np.column_stack([xy, np.zeros(len(xy))])
    uv = np.column_stack([u_of(*xy.T), v_of(*xy.T)])
    return pos, np.tile([0.0, 0.0, 1.0], (len(pos), 1)), uv


def test_an_affine_mapping_gives_its_dp_du_and_a_mirror_flips_w():
    # u = 2x + 0.5y, v = -(x - 3y) (glTF's v down the image): dP/du is the first column of
    # the inverse map, and cross(N, T) against -dP/dv gives w
    m = np.array([[2.0, 0.5], [-1.0, 3.0]])
    dp = np.linalg.inv(m)  # columns: dP/du, dP/dv in the plane
    for sign in (1.0, -1.0):  # sign -1: u mirrored
        pos, nrm, uv = _grid_plane(lambda x, y, s=sign: s * (2 * x + 0.5 * y),
                                   lambda x, y: -x + 3 * y)
        t = corner_tangents(pos, nrm, uv)
        dp_du = np.append(sign * dp[:, 0], 0.0)
        dp_dv = np.append(dp[:, 1], 0.0)
        np.testing.assert_allclose(t[:, :3], np.tile(dp_du / np.linalg.norm(dp_du), (len(t), 1)),
                                   atol=1e-12)
        expect_w = np.sign(np.cross([0, 0, 1.0], dp_du) @ -dp_dv)
        assert (t[:, 3] == expect_w).all()
    # the unmirrored "u right, v down" texture of an upward face is w = +1
    pos, nrm, uv = _grid_plane(lambda x, y: x, lambda x, y: -y)
    assert (corner_tangents(pos, nrm, uv)[:, 3] == 1).all()


def _cylinder(segments=12):
    """A cylinder of radius 1, u = theta / 2 pi around it, v = -y; smooth normals; the seam's
    vertices are apart in u (u = 1 against u = 0), as an unwrap leaves them."""
    corners, normals, uvs = [], [], []
    for k in range(segments):
        for (a, ya), (b, yb), (c, yc) in ((((k, 0), (k + 1, 1), (k + 1, 0))),
                                          (((k, 0), (k, 1), (k + 1, 1)))):
            for s, y in ((a, ya), (b, yb), (c, yc)):
                th = 2 * np.pi * s / segments
                corners.append([np.cos(th), y, -np.sin(th)])
                normals.append([np.cos(th), 0, -np.sin(th)])
                uvs.append([s / segments, -y])
    return np.array(corners), np.array(normals), np.array(uvs)


def test_a_smooth_cylinder_gets_the_circumferential_direction_at_each_vertex():
    # each facet's dP/du is a chord of the circle; in the plane of a vertex's normal, a chord
    # from that vertex is the circle's tangent there, so every corner gets dP/dtheta exactly
    pos, nrm, uv = _cylinder()
    t = corner_tangents(pos, nrm, uv)
    th = np.arctan2(-pos[:, 2], pos[:, 0])
    exact = np.column_stack([-np.sin(th), np.zeros(len(th)), -np.cos(th)])
    np.testing.assert_allclose(t[:, :3], exact, atol=1e-12)
    # cross(N, T) = +y = -dP/dv: unmirrored
    assert (t[:, 3] == 1).all()


def test_a_vertex_shared_by_mirrored_halves_gets_a_tangent_for_each_handedness():
    # u = |x|: the left half mirrors the right; the middle column's vertices take the sign
    # of each side (MikkTSpace splits by handedness), not a zero-length average
    pos, nrm, uv = _grid_plane(lambda x, y: np.abs(x - 0.5), lambda x, y: -y)
    t = corner_tangents(pos, nrm, uv)
    face_x = np.repeat(pos.reshape(-1, 3, 3)[:, :, 0].mean(axis=1), 3)
    right = face_x > 0.5
    np.testing.assert_allclose(t[right, :3], [[1, 0, 0]] * right.sum(), atol=1e-12)
    np.testing.assert_allclose(t[~right, :3], [[-1, 0, 0]] * (~right).sum(), atol=1e-12)
    assert (t[right, 3] == 1).all() and (t[~right, 3] == -1).all()


def test_no_uv_area_still_gives_a_unit_tangent_in_the_surface():
    pos, nrm, _ = _grid_plane(lambda x, y: x, lambda x, y: y)
    t = corner_tangents(pos, nrm, np.zeros((len(pos), 2)))
    assert np.isfinite(t).all()
    np.testing.assert_allclose(np.linalg.norm(t[:, :3], axis=1), 1, atol=1e-12)
    np.testing.assert_allclose(t[:, :3] @ [0, 0, 1.0], 0, atol=1e-12)
    assert set(np.abs(t[:, 3])) == {1.0}


@pytest.mark.parametrize("material, needs", [
    ({"normalTexture": {"index": 0}}, True),
    ({"extensions": {"KHR_materials_clearcoat": {"clearcoatNormalTexture": {"index": 0}}}}, True),
    ({"extensions": {"KHR_materials_anisotropy": {"anisotropyTexture": {"index": 1}}}}, True),
    ({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}, False),
    ({}, False),
])
def test_which_materials_read_tangent_space(material, needs):
    assert needs_tangents(material) is needs
