"""The contract every implementation of gi.bake.passes.Passes keeps, called member by member
on a job of the integrating sphere (builtin:sphere-interior: closed, so every gather ray lands
on a surface), where one gather has a closed form: over a radiosity atlas B = c at every texel,
the cosine estimator's samples each bring pi c (its 1/pdf times cos is pi), so
E = pi c with no variance, to float32 rounding of N equal terms."""

import inspect
from dataclasses import replace

import numpy as np

from gi.bake.direct import SHADOW_PROBES
from gi.bake.passes import Gathered, Passes
from gi.bake.pipeline import atlas_stage, geometry_stage, make_job
from gi.bake.plan import make_plan
from gi.bake.record import Record
from gi.bake.settings import BakeSettings
from gi.scene.builtin import load_builtin

C = 0.25  # the constant radiosity the closed-form gather reads


def protocol_members() -> set[str]:
    """Every member of the Passes protocol: its methods and its attributes."""
    methods = {n for n, v in vars(Passes).items() if callable(v) and not n.startswith("_")}
    return methods | set(Passes.__annotations__)


def signature_mismatches(impl: type) -> list[str]:
    """The protocol methods `impl` lacks or takes other parameters for."""
    out = []
    for name in protocol_members() - set(Passes.__annotations__):
        mine = getattr(impl, name, None)
        if not callable(mine):
            out.append(f"{name}: missing")
            continue
        want = list(inspect.signature(getattr(Passes, name)).parameters)
        got = list(inspect.signature(mine).parameters)
        if got != want:
            out.append(f"{name}{tuple(got)} is not {name}{tuple(want)}")
    return out


def sphere_job(rt, **changes):
    """(job, geometry, atlas, settings, plan) of the integrating sphere, built by the bake's
    own stages."""
    scene = load_builtin("builtin:sphere-interior?subdivisions=2")
    settings = replace(BakeSettings(resolution=64, directions=16, bounces=1), **changes).check()
    plan = make_plan(scene, settings)
    atlas, _, _ = atlas_stage(rt, scene, settings, None)
    geo = geometry_stage(rt, scene, atlas)
    return make_job(rt, scene, settings, plan, atlas, geo, None, None), geo, atlas, settings, plan


def check_vector(job, vector, e, identity: bool = True) -> None:
    """A directional job's irradiance vector V (T, 3 axes, 3 colours) for the E it came with:
    each sample's weight for V has component 1 along n (kernels/gather.cl, direct.cl), so
    n . V = E, to float32 rounding of the N sums: each sample's terms are at most |vw| times
    its part of E, |vw| <= sqrt(1 + 4N) (the cosine estimator's stratum mean of tan(theta) is
    at most 2 sqrt(N): sampling.cl), over N + 8 roundings of 2^-24. A flat job: no vector."""
    if not job.directional:
        assert vector is None
        return
    assert vector.shape == (job.texels, 3, 3) and np.isfinite(vector).all()
    if identity:
        n_dot_v = np.einsum("ta,tac->tc", job.normal.astype(np.float64), vector)
        n = max(job.directions, job.light_samples, 1)
        tol = (n + 8) * 2.0 ** -24 * (1 + 3 * np.sqrt(1 + 4 * n)) * np.abs(e) + 1e-7
        assert np.all(np.abs(n_dot_v - e) <= tol), np.abs(n_dot_v - e).max()


def check_passes(passes: Passes, atlas_texels: int, exact: bool) -> None:
    """Call every member of `passes` and check what it returns; `exact`: its gather is the
    cosine estimator over every texel, which the closed form holds to rounding."""
    job = passes.job
    t = job.texels
    e, var, vec, rays = passes.direct()
    assert e.shape == (t, 3) and var.shape == (t,)
    assert np.isfinite(e).all() and (var >= 0).all()
    # at most every light's probes and shadow samples, and the area-light samples
    lights = len(job.lights) * (SHADOW_PROBES + job.shadow_samples)
    assert isinstance(rays, int) and 0 <= rays <= t * (lights + job.light_samples)
    check_vector(job, vec, e)
    seen = []
    record = passes.record(lambda what, done, total: seen.append((what, done, total)))
    assert isinstance(record, Record)
    b = np.full((atlas_texels, 3), C, np.float32)
    zero = np.zeros((t, 3), np.float32)
    g = passes.bounce(record, b, zero, sources=False)
    assert isinstance(g, Gathered) and g.irradiance.shape == (t, 3) and g.variance.shape == (t,)
    assert g.vector is None  # of B alone: a pass of the error estimate, never a lightmap's
    if exact:
        # N float32 additions of pi c and a division (N + 2 roundings of 2^-24), and where
        # the gather is blended (gi.bake.sparse) its four products and sums and the cast
        rtol = (job.directions + 8) * 2.0 ** -24
        np.testing.assert_allclose(g.irradiance, np.pi * C, rtol=rtol)
        assert np.all(g.variance == 0)
    else:
        assert np.isfinite(g.irradiance).all() and (g.irradiance >= 0).all()
    lit = passes.bounce(record, b, e)  # the sources too: the emitters by MIS, no environment
    assert lit.vector is None  # asked for on a directional job's last bounce only
    lit = passes.bounce(record, b, e, vector=True)
    assert np.isfinite(lit.irradiance).all()
    assert np.all(lit.irradiance >= e + g.irradiance * (1 - 1e-5) - 1e-6)
    # a blended gather's vector is interpolated across texels whose normals differ, so n . V
    # is E only where every texel gathered
    check_vector(job, lit.vector, lit.irradiance - e, identity=lit.at_points is None)
    host = passes.record_to_host(record)
    if host is not None:
        back = passes.record_from_host(host)
        if back is not None:
            again = passes.bounce(back, b, zero, sources=False)
            assert np.array_equal(again.irradiance, g.irradiance)
            passes.release(back)
    passes.release(record)
