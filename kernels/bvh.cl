// The ray-casting BVH's build: a binary tree by binned SAH, top down, one level of the tree a
// launch and one node a work-item (host: gi/trace/bvh.py, which numbers the nodes and
// collapses the tree into trace.cl's 8-wide nodes).
//
// The surface area heuristic (MacDonald and Booth 1990; Wald 2007, "On fast construction of
// SAH-based bounding volume hierarchies", for the binning): a node's triangles are split
// where SA(left) N(left) + SA(right) N(right) is least, over SAH_BINS bins of their
// centroids along each of the three axes (pbrt-v4's BVHAggregate bins one; all three find
// better splits of long thin rooms). A node whose centroids all coincide is halved. Leaves
// hold one triangle: the 8-wide collapse regroups them.
//
// The node's triangles are elems[begin, end): lo.xyz, the triangle's index (as float bits),
// hi.xyz, unused; a launch partitions each node's range in place, left side first.

#pragma OPENCL FP_CONTRACT OFF // the binning and the partition must put a centroid in one bin

#define SAH_BINS 16

// VMIN and VMAX: operators, not out-of-line builtins
#include "inline_math.cl"

inline float half_area(float3 lo, float3 hi)
{
    const float3 d = VMAX(hi - lo, (float3)(0.0f));
    return d.x * d.y + d.y * d.z + d.z * d.x;
}

inline float3 centroid(float8 e)
{
    return (e.s012 + e.s456) * 0.5f;
}

// The bin of centroid coordinate c on an axis whose centroids span [lo, lo + SAH_BINS / scale].
inline int bin_of(float c, float lo, float scale)
{
    return min((int)((c - lo) * scale), SAH_BINS - 1);
}

// segs: (begin, end) of each node of this level, end - begin >= 2. Writes, per node, the
// boxes of its two sides (lo_l, hi_l, lo_r, hi_r: 12 floats) and (mid, the triangle at
// begin, the triangle at mid, 0): the left side is [begin, mid).
__kernel void sah_split(__global float8 *elems, __global const uint2 *segs, const uint count,
                        __global float *box_out, __global uint4 *split_out)
{
    const uint s = get_global_id(0);
    if (s >= count)
        return;
    const uint begin = segs[s].x, end = segs[s].y;
    float3 clo = (float3)(INFINITY), chi = (float3)(-INFINITY);
    for (uint i = begin; i < end; ++i) {
        const float3 c = centroid(elems[i]);
        clo = VMIN(clo, c);
        chi = VMAX(chi, c);
    }
    float3 blo[3 * SAH_BINS], bhi[3 * SAH_BINS];
    uint cnt[3 * SAH_BINS];
    for (int b = 0; b < 3 * SAH_BINS; ++b) {
        blo[b] = (float3)(INFINITY);
        bhi[b] = (float3)(-INFINITY);
        cnt[b] = 0u;
    }
    const float3 span = chi - clo;
    const float3 scale = (float3)(SAH_BINS) / VMAX(span, (float3)(1e-30f));
    for (uint i = begin; i < end; ++i) {
        const float8 e = elems[i];
        const float3 c = centroid(e);
        for (int a = 0; a < 3; ++a) {
            const int b = a * SAH_BINS + bin_of(axis3(c, a), axis3(clo, a), axis3(scale, a));
            blo[b] = VMIN(blo[b], e.s012);
            bhi[b] = VMAX(bhi[b], e.s456);
            ++cnt[b];
        }
    }
    // the cheapest split: bins 0..k on the left (lowest k, then lowest axis, on a tie)
    float best = INFINITY;
    int best_axis = -1, best_k = 0;
    float3 box[4];
    for (int a = 0; a < 3; ++a) {
        if (!(axis3(span, a) > 0.0f))
            continue;
        float right_area[SAH_BINS];
        uint right_count[SAH_BINS];
        float3 rlo = (float3)(INFINITY), rhi = (float3)(-INFINITY);
        uint rc = 0u;
        for (int k = SAH_BINS - 1; k > 0; --k) {
            rlo = VMIN(rlo, blo[a * SAH_BINS + k]);
            rhi = VMAX(rhi, bhi[a * SAH_BINS + k]);
            rc += cnt[a * SAH_BINS + k];
            right_area[k] = half_area(rlo, rhi);
            right_count[k] = rc;
        }
        float3 llo = (float3)(INFINITY), lhi = (float3)(-INFINITY);
        uint lc = 0u;
        for (int k = 0; k < SAH_BINS - 1; ++k) {
            llo = VMIN(llo, blo[a * SAH_BINS + k]);
            lhi = VMAX(lhi, bhi[a * SAH_BINS + k]);
            lc += cnt[a * SAH_BINS + k];
            if (lc == 0u || right_count[k + 1] == 0u)
                continue;
            const float cost = half_area(llo, lhi) * (float)lc +
                               right_area[k + 1] * (float)right_count[k + 1];
            if (cost < best) {
                best = cost;
                best_axis = a;
                best_k = k;
            }
        }
    }
    uint mid;
    if (best_axis >= 0) { // partition in place: the left side's triangles first
        uint i = begin, j = end;
        const float lo_a = axis3(clo, best_axis), scale_a = axis3(scale, best_axis);
        while (i < j) {
            const float8 e = elems[i];
            if (bin_of(axis3(centroid(e), best_axis), lo_a, scale_a) <= best_k) {
                ++i;
            } else {
                --j;
                elems[i] = elems[j];
                elems[j] = e;
            }
        }
        mid = i;
    } else { // every centroid the same point: halve
        mid = begin + (end - begin) / 2u;
    }
    box[0] = box[2] = (float3)(INFINITY);
    box[1] = box[3] = (float3)(-INFINITY);
    for (uint i = begin; i < end; ++i) {
        const float8 e = elems[i];
        const int side = i < mid ? 0 : 2;
        box[side] = VMIN(box[side], e.s012);
        box[side + 1] = VMAX(box[side + 1], e.s456);
    }
    for (int k = 0; k < 4; ++k)
        vstore3(box[k], 4 * s + k, box_out);
    split_out[s] = (uint4)(mid, as_uint(elems[begin].s3), as_uint(elems[mid].s3), 0u);
}
