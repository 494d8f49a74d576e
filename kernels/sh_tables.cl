// Y_lm(i) * d omega(i) tables of an environment-map layout (paper eq. 6, §5.2.1).
//
// table[k * T + t] = Y_k(omega(t)) d omega(t): planar, one plane per coefficient, so that
// neighbouring work-items read neighbouring floats on any device. dw[t] = d omega(t).

#define SH_BASIS_NO_KERNELS
#include "sh_basis.cl"
#include "envmap_layout.cl"

__kernel void ylm_dw_table(const uint n, __global float *table, __global float *dw_out)
{
    const uint t = get_global_id(0);
    const uint count = env_texel_count(n);
    if (t >= count)
        return;
    float dw;
    const float3 d = env_texel(t, n, &dw);
    float y[SH_K];
    sh_eval(d, y);
    for (int k = 0; k < SH_K; ++k)
        table[(size_t)k * count + t] = y[k] * dw;
    dw_out[t] = dw;
}

// Directions of every texel (for captures, previews and host-side references).
__kernel void texel_directions(const uint n, __global float *dirs)
{
    const uint t = get_global_id(0);
    if (t >= env_texel_count(n))
        return;
    float dw;
    vstore3(env_texel(t, n, &dw), t, dirs);
}
