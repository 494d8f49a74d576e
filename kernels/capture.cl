// Probe capture (paper §5.2.2): a dual-paraboloid environment map seen from a point, by ray
// casting the static scene. A hit returns the baked outgoing radiance Le + rho E / pi there
// (the bake's radiance atlas, nearest texel); a miss the environment; the back of a one-sided
// surface returns black and is counted, so probes inside geometry can be told apart.
// Host twin: gi/probes/capture.py. Texel order and directions: envmap_layout.cl, ENV_LAYOUT 0.

#define TRACE_NO_KERNELS
#include "trace.cl"
#include "geometry.cl"
#include "environment.cl"
#include "envmap_layout.cl"

// out: (2 n^2, 3) radiance per texel; backfaces[0] += texels that saw a back face.
RAY_KERNEL void capture_probe(__global const WideNode *nodes, __global const float4 *tris,
                              const int n_tris, CUTOUT_PARAMS, __global const float *tri_uv,
                              __global const uchar *two_sided,
                              __global const float *radiance, const int width, const int height,
                              __global const float *env_params, __global const float *env_map,
                              const float px, const float py, const float pz, const uint n,
                              __global float *out, volatile __global int *backfaces)
{
    const uint t = get_global_id(0);
    if (t >= 2u * n * n)
        return;
    float dw;
    const float3 d = env_texel(t, n, &dw);
    const Hit h = trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, (float3)(px, py, pz), d, 0.0f,
                                TRACE_INF, 0);
    float3 value;
    if (h.tri < 0) {
        const EnvParams env = env_unpack(env_params);
        value = environment_radiance(&env, env_map, d);
    } else {
        const float4 a = tris[3 * h.tri], b = tris[3 * h.tri + 1], c = tris[3 * h.tri + 2];
        const uint tri = (uint)h.tri;
        if (dot3(face_normal(a.xyz, b.xyz, c.xyz), d) < 0.0f || two_sided[tri]) {
            const float2 uv = load2(tri_uv, 3 * tri) * (1.0f - h.u - h.v) +
                              load2(tri_uv, 3 * tri + 1) * h.u + load2(tri_uv, 3 * tri + 2) * h.v;
            const int x = texel_index(uv.x, width), y = texel_index(uv.y, height);
            value = load3(radiance, (size_t)(y * width + x));
        } else {
            value = (float3)(0.0f);
            if (dw > 0.0f)
                atomic_inc(backfaces);
        }
    }
    out[3 * t] = value.x;
    out[3 * t + 1] = value.y;
    out[3 * t + 2] = value.z;
}
