// Irradiance from SH: the A_lm table over normals (paper eq. 9) and E(n) (paper eq. 8).
//
// The A_lm table lives on a dual-paraboloid normal map, 2 sides x M x M texels (the layout of
// envmap_layout.cl), planar: alm[k * 2M^2 + texel]. Two ways to fill it:
// - alm_numeric, the paper's eq. 9: A_lm(N) = sum_i Y_lm(i) max(N . omega(i), 0) d omega(i), a
//   sum over every texel of an environment layout, reading its Y_lm d omega table;
// - alm_analytic, Funk-Hecke: A_lm(N) = Ahat_l Y_lm(N), Ahat_l the clamped-cosine coefficients.
// The first converges to the second as the environment resolution grows (a test shows it).

#define SH_BASIS_NO_KERNELS
#include "sh_basis.cl"
#include "envmap_layout.cl"

#ifndef ALM_BLOCK
#define ALM_BLOCK 32
#endif

inline float3 normal_map_texel(uint texel, uint m)
{
    const uint side = texel / (m * m), r = texel % (m * m);
    return paraboloid_direction(r % m, r / m, side, m);
}

__kernel void alm_numeric(const uint m, __global const float *table, __global const float *dirs,
                          const uint count, __global float *alm)
{
    const uint texel = get_global_id(0), n_texels = 2u * m * m;
    if (texel >= n_texels)
        return;
    const float3 normal = normal_map_texel(texel, m);
    float sum[SH_K], block[SH_K];
    for (int k = 0; k < SH_K; ++k)
        sum[k] = block[k] = 0.0f;
    for (uint t = 0; t < count; ++t) {
        const float c = fmax(dot(normal, vload3(t, dirs)), 0.0f);
        if (c > 0.0f)
            for (int k = 0; k < SH_K; ++k)
                block[k] += table[(size_t)k * count + t] * c;
        if ((t + 1) % ALM_BLOCK == 0)
            for (int k = 0; k < SH_K; ++k) {
                sum[k] += block[k]; // blocked (two-level) summation: error ~ (B + T/B) eps
                block[k] = 0.0f;
            }
    }
    for (int k = 0; k < SH_K; ++k)
        alm[(size_t)k * n_texels + texel] = sum[k] + block[k];
}

// ahat_k[k] = Ahat_l for k in band l.
__kernel void alm_analytic(const uint m, __constant float *ahat_k, __global float *alm)
{
    const uint texel = get_global_id(0), n_texels = 2u * m * m;
    if (texel >= n_texels)
        return;
    float y[SH_K];
    sh_eval(normal_map_texel(texel, m), y);
    for (int k = 0; k < SH_K; ++k)
        alm[(size_t)k * n_texels + texel] = ahat_k[k] * y[k];
}

// Paper eq. 8 with the analytic A_lm: E(n) = sum_k e_k Y_k(n), where e_k = w_l Ahat_l L_k
// (the window w_l and Ahat_l are folded into e_k by the host). e: [k][rgb], out: [i][rgb].
// vec_type_hint: Intel's CPU runtime vectorised this kernel 16 work-items wide and got every
// lane but the first wrong at SH_LMAX = 8 (NaN or off by units; right at SH_LMAX <= 7 and in
// its scalar remainder); the hint (OpenCL C 1.2 §6.7.2) keeps it to one work-item's float3.
__kernel __attribute__((vec_type_hint(float3)))
void irradiance_eval(__global const float *normals, const uint n, __constant float *e,
                     __global float *out)
{
    const uint i = get_global_id(0);
    if (i >= n)
        return;
    float y[SH_K];
    sh_eval(normalize(vload3(i, normals)), y);
    float3 acc = (float3)(0.0f);
    for (int k = 0; k < SH_K; ++k)
        acc += y[k] * (float3)(e[3 * k], e[3 * k + 1], e[3 * k + 2]);
    vstore3(acc, i, out);
}
