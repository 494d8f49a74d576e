"""`gi-bake sample` answers for the surface a point lies on, never from the other side of a
wall (gi.output.sample)."""

import numpy as np

from gi.output.folder import BakeFolder
from gi.output.sample import sample_points

from gi_cli import run_gi


def test_points_beside_a_thin_wall_read_their_own_side(tmp_path):
    # two rooms split by a 2 cm wall that the one floor runs under; no light reaches the dark
    # room (x > 2), so any light read there came through the wall from the lit one
    out = tmp_path / "b"
    r = run_gi("bake", "builtin:two-rooms?wall=0.02", "-o", out, "--resolution", "64",
               "--directions", "32", "--quiet")
    assert r.returncode == 0, r.stderr
    pts = tmp_path / "p.csv"
    pts.write_text("x,y,z\n2.013,0,1.0\n2.03,0,1.0\n2.011,0.5,1.0\n1.987,0,1.0\n1.5,0,1.0\n")
    e = sample_points(BakeFolder(out), pts)[0][:, 3:]
    assert np.all(e[:3] == 0), e[:3]  # the dark side: floor beside the wall, the wall itself
    assert np.all(e[3:] > 0), e[3:]  # the lit side
