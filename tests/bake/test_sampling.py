"""kernels/sampling.cl's direction sampling against float64 numpy."""

import numpy as np
import pyopencl as cl

from gi.core.runtime import expand_source

_KERNELS = """
__kernel void eval_turns(__global const float *u, __global float *s, __global float *c,
                         __global float *dirs)
{
    const uint i = get_global_id(0);
    float ci;
    s[i] = sincos_turn(u[i], &ci);
    c[i] = ci;
    const float3 d = cosine_direction((float2)(u[i], u[(i * 7919u) % get_global_size(0)]),
                                      (float3)(1, 0, 0), (float3)(0, 1, 0), (float3)(0, 0, 1));
    vstore3(d, i, dirs);
}
"""


def test_sincos_turn_and_cosine_directions_match_float64(rt):
    # every u of a fine grid over [0, 1] plus the quarter-turn boundaries and their neighbours
    u = np.concatenate([np.linspace(0, 1, 200_001),
                        np.nextafter(np.float32([0.125, 0.375, 0.625, 0.875]), 0),
                        np.float32([0.125, 0.375, 0.625, 0.875, 1.0])]).astype(np.float32)
    prg = cl.Program(rt.context, expand_source("sampling.cl") + _KERNELS).build()
    mf = cl.mem_flags
    u_buf = cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=u)
    s, c, d = np.empty_like(u), np.empty_like(u), np.empty((len(u), 3), np.float32)
    bufs = [cl.Buffer(rt.context, mf.WRITE_ONLY, a.nbytes) for a in (s, c, d)]
    prg.eval_turns(rt.queue, (len(u),), None, u_buf, *bufs)
    for a, b in zip((s, c, d), bufs):
        cl.enqueue_copy(rt.queue, a, b)
    phi = 2 * np.pi * u.astype(np.float64)
    # float32 rounding of x = 2 pi (u - k/4) (2 x 2^-24 x pi/4) and of the two Horner chains
    # (~ 2^-23): 3e-7, well above the series' own truncation (1.8e-9)
    assert np.abs(s - np.sin(phi)).max() < 3e-7
    assert np.abs(c - np.cos(phi)).max() < 3e-7
    # the cosine-weighted directions: unit, and as the float64 formula places them
    v = u[(np.arange(len(u)) * 7919) % len(u)].astype(np.float64)
    r, p = np.sqrt(u.astype(np.float64)), 2 * np.pi * v
    want = np.stack([r * np.cos(p), r * np.sin(p), np.sqrt(np.maximum(1 - u, 0))], axis=1)
    assert np.abs(np.linalg.norm(d, axis=1) - 1).max() < 1e-6
    assert np.abs(d - want).max() < 1e-6
