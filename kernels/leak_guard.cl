// The leak guard's hemisphere survey (as lightmapper.h and Godot's lightmapper do): the fraction of a
// texel's hemisphere that shows the back of a surface. A sample point inside a wall or under
// an object sees backs nearly everywhere; one in open space sees them only where one-sided
// surfaces turn away. The same rays give the harmonic mean distance to what the texel sees
// (Ward, Rubinstein and Clear 1988: the scale over which its irradiance can change), which
// gi/bake/sparse.py reads. Host twin: gi/bake/leak_guard.py.

#define TRACE_NO_KERNELS
#include "trace.cl"
#include "sampling.cl"
#include "geometry.cl"

// Texels index[0 .. count) (or 0 .. count when use_index is 0): `rays` cosine-weighted rays
// each, a Hammersley set shifted by a hash of (seed, texel); out: how many hit a back face,
// and the sum of 1 / t over those that hit (a miss adds 0, t being infinite).
RAY_KERNEL void backface_fraction(__global const WideNode *nodes, __global const float4 *tris,
                                  const int n_tris, CUTOUT_PARAMS, __global const float *pos,
                                  __global const float *geo_n, const uint count, const float eps,
                                  const uint rays, const uint seed, const int use_index,
                                  __global const uint *index, __global float *back_out,
                                  __global float *inv_out)
{
    const uint k = get_global_id(0);
    if (k >= count)
        return;
    const uint i = use_index ? index[k] : k;
    const float3 p = load3(pos, i), ng = load3(geo_n, i), org = ray_origin(p, ng, eps);
    float3 t, b;
    onb(ng, &t, &b);
    const float2 shift = texel_shift(seed, i, 0x1EA4u, 0x6A4Du);
    uint back = 0;
    float inv_sum = 0.0f;
    for (uint j = 0; j < rays; ++j) {
        const float3 w = cosine_direction(hammersley(j, rays, shift), t, b, ng);
        const Hit h = trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, org, w, 0.0f, TRACE_INF,
                                    0);
        if (h.tri >= 0) {
            const float4 a = tris[3 * h.tri], c1 = tris[3 * h.tri + 1], c2 = tris[3 * h.tri + 2];
            back += dot3(face_normal(a.xyz, c1.xyz, c2.xyz), w) > 0.0f;
            inv_sum += 1.0f / VMAX(h.t, eps);
        }
    }
    back_out[k] = (float)back;
    inv_out[k] = inv_sum;
}
