// L_lm projection of an environment map (paper eq. 6): L_lm = sum_i L(i) Y_lm(i) d omega(i).
//
// PROJECT_FROM_TABLE = 1 reads the precomputed Y_lm d omega table (paper §5.2.3: (3 + K) * 4
// bytes a texel); 0 evaluates Y_lm and d omega from the texel index (12 bytes a texel and some
// arithmetic). Both call the same layout code, so they give the same sums.
//
// PROJECT_SIMD = 1 (CPUs, when a row holds a multiple of 8 texels) takes 8 texels a step in
// float8 with each work-item on a contiguous run; 0 takes one texel a work-item step, strided
// across the grid (GPUs, where neighbouring work-items then read neighbouring texels).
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

inline float hsum8(const float8 v)
{
    const float4 a = v.lo + v.hi;
    const float2 b = a.lo + a.hi;
    return b.x + b.y;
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
    float sum[SH_V], comp[SH_V];
    for (int v = 0; v < SH_V; ++v)
        sum[v] = comp[v] = 0.0f;
    int in_block = 0;
#if PROJECT_SIMD
    float8 block[SH_V];
    for (int v = 0; v < SH_V; ++v)
        block[v] = 0.0f;
    const uint chunks = count / 8u, per = (chunks + gsize - 1u) / gsize;
    const uint c_end = min(chunks, (gid + 1u) * per);
    for (uint c = gid * per; c < c_end; ++c) {
        float8 y[SH_K];
#if PROJECT_FROM_TABLE
#pragma unroll
        for (int k = 0; k < SH_K; ++k)
            y[k] = vload8(c, table + (size_t)k * count);
#else
        float8 x, yy, z, dw;
        const int kind = env_chunk8(c, n, &x, &yy, &z, &dw);
        if (kind == 0)
            continue; // no solid angle: adds nothing
        if (kind == 2) { // cut by the paraboloid rim: texel by texel, same code as the table
            float lx[8], ly[8], lz[8], ldw[8];
            for (int lane = 0; lane < 8; ++lane) {
                const float3 d = env_texel(8u * c + lane, n, &ldw[lane]);
                lx[lane] = d.x;
                ly[lane] = d.y;
                lz[lane] = d.z;
            }
            x = vload8(0, lx);
            yy = vload8(0, ly);
            z = vload8(0, lz);
            dw = vload8(0, ldw);
        }
        sh_eval8(x, yy, z, y);
#pragma unroll
        for (int k = 0; k < SH_K; ++k)
            y[k] *= dw;
#endif
        // deinterleave 8 RGB texels
        const float8 p = vload8(3u * c, rgb), q = vload8(3u * c + 1u, rgb);
        const float8 o = vload8(3u * c + 2u, rgb);
        const float8 r = (float8)(p.s0, p.s3, p.s6, q.s1, q.s4, q.s7, o.s2, o.s5);
        const float8 g = (float8)(p.s1, p.s4, p.s7, q.s2, q.s5, o.s0, o.s3, o.s6);
        const float8 b = (float8)(p.s2, p.s5, q.s0, q.s3, q.s6, o.s1, o.s4, o.s7);
#pragma unroll
        for (int k = 0; k < SH_K; ++k) {
            block[3 * k + 0] += r * y[k];
            block[3 * k + 1] += g * y[k];
            block[3 * k + 2] += b * y[k];
        }
        if (++in_block == PROJECT_BLOCK) {
            for (int v = 0; v < SH_V; ++v) {
                kahan_add(&sum[v], &comp[v], hsum8(block[v]));
                block[v] = 0.0f;
            }
            in_block = 0;
        }
    }
    for (int v = 0; v < SH_V; ++v)
        kahan_add(&sum[v], &comp[v], hsum8(block[v]));
#else
    float block[SH_V];
    for (int v = 0; v < SH_V; ++v)
        block[v] = 0.0f;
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
#endif

#if PROJECT_WG_REDUCE
    const uint lid = get_local_id(0), lsize = get_local_size(0); // lsize: a power of two
    for (int v = 0; v < SH_V; ++v) {
        scratch[lid] = sum[v] - comp[v];
        barrier(CLK_LOCAL_MEM_FENCE);
        for (uint stride = lsize >> 1; stride > 0; stride >>= 1) {
            if (lid < stride)
                scratch[lid] += scratch[lid + stride];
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
