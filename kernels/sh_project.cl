// L_lm projection of an environment map (paper eq. 6): L_lm = sum_i L(i) Y_lm(i) d omega(i).
//
// PROJECT_FROM_TABLE = 1 reads the precomputed Y_lm d omega table (paper §5.2.3: (3 + K) * 4
// bytes a texel); 0 evaluates Y_lm and d omega from the texel index (12 bytes a texel and some
// arithmetic). Both call the same layout code, so they give the same sums.
//
// The sum is compensated in two levels so float32 matches float64 to ~1e-6 relative even when
// one texel is 1e6 times the rest: each work-item adds texels plainly in blocks of
// PROJECT_BLOCK, then folds each block into a Kahan sum; work-items write one partial each
// (or, with PROJECT_WG_REDUCE, reduce pairwise in local memory first), and sh_project_finish
// adds the partials with Kahan summation. Out/partial layout: [k][channel], 3 * SH_K floats.

#define SH_BASIS_NO_KERNELS
#include "sh_basis.cl"
#include "envmap_layout.cl"

#ifndef PROJECT_BLOCK
#define PROJECT_BLOCK 16
#endif
#define SH_V (3 * SH_K)

inline void kahan_add(float *sum, float *comp, float x)
{
    const float y = x - *comp;
    const float t = *sum + y;
    *comp = (t - *sum) - y;
    *sum = t;
}

__kernel void sh_project(__global const float *rgb, const uint n,
#if PROJECT_FROM_TABLE
                         __global const float *table,
#endif
#if PROJECT_WG_REDUCE
                         __local float *scratch,
#endif
                         __global float *partial)
{
    const uint gid = get_global_id(0), gsize = get_global_size(0);
    const uint count = env_texel_count(n);
    float sum[SH_V], comp[SH_V], block[SH_V];
    for (int v = 0; v < SH_V; ++v)
        sum[v] = comp[v] = block[v] = 0.0f;
    int in_block = 0;
    for (uint t = gid; t < count; t += gsize) {
        const float3 radiance = vload3(t, rgb);
        float y[SH_K];
#if PROJECT_FROM_TABLE
        for (int k = 0; k < SH_K; ++k)
            y[k] = table[(size_t)k * count + t];
#else
        float dw;
        sh_eval(env_texel(t, n, &dw), y);
        for (int k = 0; k < SH_K; ++k)
            y[k] *= dw;
#endif
        for (int k = 0; k < SH_K; ++k) {
            block[3 * k + 0] += radiance.x * y[k];
            block[3 * k + 1] += radiance.y * y[k];
            block[3 * k + 2] += radiance.z * y[k];
        }
        if (++in_block == PROJECT_BLOCK) {
            for (int v = 0; v < SH_V; ++v) {
                kahan_add(&sum[v], &comp[v], block[v]);
                block[v] = 0.0f;
            }
            in_block = 0;
        }
    }
    for (int v = 0; v < SH_V; ++v)
        kahan_add(&sum[v], &comp[v], block[v]);

#if PROJECT_WG_REDUCE
    const uint lid = get_local_id(0), lsize = get_local_size(0); // lsize: a power of two
    for (int v = 0; v < SH_V; ++v) {
        scratch[lid] = sum[v] - comp[v];
        barrier(CLK_LOCAL_MEM_FENCE);
        for (uint half = lsize >> 1; half > 0; half >>= 1) {
            if (lid < half)
                scratch[lid] += scratch[lid + half];
            barrier(CLK_LOCAL_MEM_FENCE);
        }
        if (lid == 0)
            partial[(size_t)get_group_id(0) * SH_V + v] = scratch[0];
        barrier(CLK_LOCAL_MEM_FENCE);
    }
#else
    for (int v = 0; v < SH_V; ++v)
        partial[(size_t)gid * SH_V + v] = sum[v] - comp[v];
#endif
}

// out[v] = sum over the partials p of partial[p][v], compensated.
__kernel void sh_project_finish(__global const float *partial, const uint n_partials,
                                __global float *out)
{
    const uint v = get_global_id(0);
    if (v >= SH_V)
        return;
    float sum = 0.0f, comp = 0.0f;
    for (uint p = 0; p < n_partials; ++p)
        kahan_add(&sum, &comp, partial[(size_t)p * SH_V + v]);
    out[v] = sum - comp;
}
