// Ray casting (paper §6.3, by rays instead of depth peeling): traversal of the 8-wide BVH
// that gi/trace/bvh.py builds (kernels/bvh.cl) and collapses, with a watertight ray-triangle
// test. Host twin: gi/trace/bvh.py.
//
// Intersection: Woop, Benthin and Wald 2013, "Watertight ray/triangle intersection": the ray is
// sheared so it runs along +z and edge functions are evaluated in that frame; an edge shared by
// two triangles gets the same edge function in both with opposite signs, so no ray slips
// between them.

// Watertightness needs a shared edge's function to come out as exact negatives in its two
// triangles: no fused multiply-adds, which would round the two differently.
#pragma OPENCL FP_CONTRACT OFF

#define LEAF_BIT 0x80000000u
#define BLOCK_BIT 0x40000000u // a slot holding a block of up to eight triangles

// Operators and unions rather than builtins (inline_math.cl says why); no NaN reaches VMIN
// and VMAX here: boxes and 1/d are finite or inf, never inf - inf.
#include "inline_math.cl"

typedef union { float8 v; float s[8]; } Float8Lanes;
typedef union { int8 v; int s[8]; } Int8Lanes;
typedef union { uint8 v; uint s[8]; } Uint8Lanes;

// any() of an int8 mask, as an OR of its halves.
inline int any8(int8 m)
{
    const int4 q = m.lo | m.hi;
    const int2 h = q.lo | q.hi;
    return (h.x | h.y) < 0;
}
#define TRACE_INF 3.0e38f

// A kernel that traces rays: vec_type_hint (OpenCL C 1.2 §6.7.2) says it is vector code
// already (trace_ray tests a node's eight boxes as float8s), so a runtime that vectorises
// across work-items leaves it alone. Intel's CPU runtime did otherwise, on an AMD EPYC:
// 0.94 against 9.7 Mrays/s with the hint, and wrong shadow rays in direct_light (26% of
// builtin:room's texels lit through their occluders; right with its vectoriser off).
// PoCL ignores the hint.
#define RAY_KERNEL __kernel __attribute__((vec_type_hint(float8)))

// --- 8-wide nodes ---------------------------------------------------------------------------
// The host collapses the binary tree (gi/trace/bvh.py): each node holds up to eight children
// (the greedy collapse: the largest inner child opened while a slot is free), with their boxes
// in SoA float8s so one visit tests eight boxes with vector arithmetic (PoCL does not vectorise
// across work-items, so SIMD is written out: one AVX register a component). A slot holds a
// single triangle (tested with the node's other single triangles from the node's own block,
// lane = slot), a block of up to eight (a subtree that small: queued like a node and tested
// whole in its turn, as embree's leaves are), a node, or nothing (WIDE_EMPTY). A block
// is 10 float8: corner k's axis a at 3k + a, a lane a triangle, then the lanes' triangle
// indices (LEAF_BIT | t, or WIDE_EMPTY).

#define WIDE_EMPTY 0xFFFFFFFFu

typedef struct {
    float8 lo_x, lo_y, lo_z, hi_x, hi_y, hi_z;
    uint8 child;  // LEAF_BIT | triangle, BLOCK_BIT | a block's float8 offset in this buffer,
                  // a node index, or WIDE_EMPTY
    uint block;   // float8 offset of the node's own block (its single triangles), or WIDE_EMPTY
    uint pad[7];
} WideNode;

// --- traversal ----------------------------------------------------------------------------

typedef struct {
    float3 org, inv_dir, org_inv; // org_inv = org * inv_dir, for one multiply-subtract a slab
    uint kx, ky, kz;              // the axes in the sheared frame
    float sx, sy, sz;
} Ray;

// Component k (0, 1, 2) of eight vectors given by their x, y and z.
inline float8 axis8(float8 x, float8 y, float8 z, uint k)
{
    return k == 0u ? x : (k == 1u ? y : z);
}

// 1 / d, with a zero component made +-1e-20 (its sign kept) rather than +-0: with 1/0 = inf
// the slab test's lo * inv - org * inv would make inf - inf = NaN and lose axis-aligned rays.
inline float safe_inverse(float d)
{
    const float tiny = as_float((as_uint(d) & 0x80000000u) | as_uint(1e-20f));
    return 1.0f / ((d > 1e-20f || d < -1e-20f) ? d : tiny);
}

inline Ray make_ray(float3 org, float3 dir)
{
    Ray r;
    r.org = org;
    r.inv_dir = (float3)(safe_inverse(dir.x), safe_inverse(dir.y), safe_inverse(dir.z));
    r.org_inv = org * r.inv_dir;
    const float3 ad = as_float3(as_uint3(dir) & (uint3)(0x7FFFFFFFu)); // |dir|
    r.kz = (ad.x > ad.y) ? (ad.x > ad.z ? 0u : 2u) : (ad.y > ad.z ? 1u : 2u);
    r.kx = r.kz == 2u ? 0u : r.kz + 1u;
    r.ky = r.kx == 2u ? 0u : r.kx + 1u;
    const float dz = axis3(dir, r.kz);
    if (dz < 0.0f) { // keep the winding: swap kx and ky
        const uint t = r.kx;
        r.kx = r.ky;
        r.ky = t;
    }
    r.sx = axis3(dir, r.kx) / dz;
    r.sy = axis3(dir, r.ky) / dz;
    r.sz = 1.0f / dz;
    return r;
}

// Woop et al. 2013. Returns t in (t_min, t_max) or -1; barycentrics of corners 1 and 2 in *bu, *bv.
inline float intersect_triangle(const Ray *r, float3 v0, float3 v1, float3 v2, float t_min,
                                float t_max, float *bu, float *bv)
{
    const float3 pa = v0 - r->org, pb = v1 - r->org, pc = v2 - r->org;
    const float az = axis3(pa, r->kz), bz = axis3(pb, r->kz), cz = axis3(pc, r->kz);
    const float ax = axis3(pa, r->kx) - r->sx * az, ay = axis3(pa, r->ky) - r->sy * az;
    const float bx = axis3(pb, r->kx) - r->sx * bz, by = axis3(pb, r->ky) - r->sy * bz;
    const float cx = axis3(pc, r->kx) - r->sx * cz, cy = axis3(pc, r->ky) - r->sy * cz;
    const float u = cx * by - cy * bx;
    const float v = ax * cy - ay * cx;
    const float w = bx * ay - by * ax;
    if ((u < 0.0f || v < 0.0f || w < 0.0f) && (u > 0.0f || v > 0.0f || w > 0.0f))
        return -1.0f;
    const float det = u + v + w;
    if (det == 0.0f)
        return -1.0f;
    const float t = (u * az + v * bz + w * cz) * r->sz / det;
    if (!(t > t_min && t < t_max))
        return -1.0f;
    *bu = v / det;
    *bv = w / det;
    return t;
}

typedef struct {
    float t;   // TRACE_INF for a miss
    int tri;   // the triangle's index, -1 for a miss
    float u, v;
} Hit;

// intersect_triangle on the eight triangles of a block at once: the same operations lane by
// lane (so the same results, watertight alike), lanes `live` only. The nearest hit in
// (t_min, hit->t) replaces *hit, its triangle from the block's index lane; on equal t the
// lowest lane wins, as testing them in turn would.
inline void intersect_block(const Ray *r, __global const float8 *blk, int8 live, float t_min,
                            Hit *hit)
{
    const float8 ox = (float8)(r->org.x), oy = (float8)(r->org.y), oz = (float8)(r->org.z);
    float8 ex[3], ey[3], ez[3];
    for (int k = 0; k < 3; ++k) {
        const float8 px = blk[3 * k] - ox, py = blk[3 * k + 1] - oy, pz = blk[3 * k + 2] - oz;
        ez[k] = axis8(px, py, pz, r->kz);
        ex[k] = axis8(px, py, pz, r->kx) - r->sx * ez[k];
        ey[k] = axis8(px, py, pz, r->ky) - r->sy * ez[k];
    }
    const float8 u = ex[2] * ey[1] - ey[2] * ex[1];
    const float8 v = ex[0] * ey[2] - ey[0] * ex[2];
    const float8 w = ex[1] * ey[0] - ey[1] * ex[0];
    const float8 zero = (float8)(0.0f);
    const int8 mixed = ((u < zero) | (v < zero) | (w < zero)) &
                       ((u > zero) | (v > zero) | (w > zero));
    Float8Lanes det, t, vs, ws;
    det.v = u + v + w;
    t.v = (u * ez[0] + v * ez[1] + w * ez[2]) * r->sz / det.v;
    Int8Lanes ok;
    ok.v = live & ~mixed & (det.v != zero) & (t.v > (float8)(t_min)) & (t.v < (float8)(hit->t));
    if (!any8(ok.v))
        return;
    int best = -1;
    float best_t = hit->t;
    for (int q = 0; q < 8; ++q)
        if (ok.s[q] && t.s[q] < best_t) {
            best = q;
            best_t = t.s[q];
        }
    if (best < 0)
        return;
    Uint8Lanes c;
    c.v = as_uint8(blk[9]);
    vs.v = v;
    ws.v = w;
    hit->t = best_t;
    hit->tri = (int)(c.s[best] & ~LEAF_BIT);
    hit->u = vs.s[best] / det.s[best];
    hit->v = ws.s[best] / det.s[best];
}

#define TRACE_STACK 96

inline void test_leaf(const Ray *r, __global const float4 *tris, uint t, float t_min, Hit *hit)
{
    float bu, bv;
    const float d = intersect_triangle(r, tris[3 * t].xyz, tris[3 * t + 1].xyz,
                                       tris[3 * t + 2].xyz, t_min, hit->t, &bu, &bv);
    if (d >= 0.0f) {
        hit->t = d;
        hit->tri = (int)t;
        hit->u = bu;
        hit->v = bv;
    }
}

// Closest hit in (t_min, t_max), or any hit when any_hit is set (shadow rays).
inline Hit trace_ray(__global const WideNode *nodes, __global const float4 *tris, int n,
                     float3 org, float3 dir, float t_min, float t_max, int any_hit)
{
    Ray r = make_ray(org, dir);
    Hit hit;
    hit.t = t_max;
    hit.tri = -1;
    hit.u = hit.v = 0.0f;
    if (n == 1) {
        test_leaf(&r, tris, 0u, t_min, &hit);
        if (hit.tri < 0)
            hit.t = TRACE_INF;
        return hit;
    }
    const float8 ix = (float8)(r.inv_dir.x), iy = (float8)(r.inv_dir.y), iz = (float8)(r.inv_dir.z);
    const float8 ox = (float8)(r.org_inv.x), oy = (float8)(r.org_inv.y), oz = (float8)(r.org_inv.z);
    uint stack[TRACE_STACK];
    int top = 0;
    uint current = 0u;
    for (;;) {
        if (current & BLOCK_BIT) { // a block's triangles at once, in its turn among the nodes
            __global const float8 *blk = (__global const float8 *)nodes + (current & ~BLOCK_BIT);
            intersect_block(&r, blk, as_uint8(blk[9]) != (uint8)(WIDE_EMPTY), t_min, &hit);
            if (any_hit && hit.tri >= 0)
                return hit;
            if (top == 0)
                break;
            current = stack[--top];
            continue;
        }
        __global const WideNode *node = &nodes[current];
        const float8 ax = node->lo_x * ix - ox, bx = node->hi_x * ix - ox;
        const float8 ay = node->lo_y * iy - oy, by = node->hi_y * iy - oy;
        const float8 az = node->lo_z * iz - oz, bz = node->hi_z * iz - oz;
        Float8Lanes enter;
        enter.v = VMAX(VMAX(VMIN(ax, bx), VMIN(ay, by)), VMAX(VMIN(az, bz), (float8)(0.0f)));
        const float8 leave = VMIN(VMIN(VMAX(ax, bx), VMAX(ay, by)),
                                  VMIN(VMAX(az, bz), (float8)(hit.t)));
        const int8 ok = enter.v <= leave * 1.00000024f;
        Uint8Lanes child;
        child.v = node->child;
        // an empty slot's inverted box passes the slab test (-inf..inf on every axis)
        const int8 full = child.v != (uint8)(WIDE_EMPTY);
        const int8 leaf = ((child.v & (uint8)(LEAF_BIT)) != (uint8)(0u)) & full;
        // the single triangles at once, eight in one test from the node's own block
        if (any8(ok & leaf)) {
            intersect_block(&r, (__global const float8 *)nodes + node->block, ok & leaf, t_min,
                            &hit);
            if (any_hit && hit.tri >= 0)
                return hit;
        }
        // queue inner children and blocks, the nearest last (popped first)
        Int8Lanes go;
        go.v = ok & full & ~leaf;
        if (!any8(go.v)) {
            if (top == 0)
                break;
            current = stack[--top];
            continue;
        }
        uint next = WIDE_EMPTY;
        float next_t = TRACE_INF;
        for (int q = 0; q < 8; ++q) {
            if (!go.s[q])
                continue;
            if (enter.s[q] < next_t) {
                if (next != WIDE_EMPTY && top < TRACE_STACK)
                    stack[top++] = next;
                next = child.s[q];
                next_t = enter.s[q];
            } else if (top < TRACE_STACK) {
                stack[top++] = child.s[q];
            }
        }
        current = next;
    }
    if (hit.tri < 0)
        hit.t = TRACE_INF;
    return hit;
}

#include "cutout.cl"

// trace_ray through the holes of cut-out triangles (cutout.cl): the nearest hit that is not
// a hole. Shadow rays (any_hit) take the nearest too where there are cut-outs, as the first
// hit found may be a hole with an opaque surface before it.
inline Hit trace_visible(__global const WideNode *nodes, __global const float4 *tris, int n,
                         CUTOUT_PARAMS, float3 org, float3 dir, float t_min, float t_max,
                         int any_hit)
{
    if (n_cut == 0)
        return trace_ray(nodes, tris, n, org, dir, t_min, t_max, any_hit);
    Hit h;
    for (int layer = 0; layer < CUT_LAYERS; ++layer) {
        h = trace_ray(nodes, tris, n, org, dir, t_min, t_max, 0);
        if (h.tri < 0 || !cut_through(CUTOUT_ARGS, h.tri, h.u, h.v, org, dir))
            return h;
        t_min = h.t; // on past the hole
    }
    return h; // past CUT_LAYERS holes: the last taken as a surface
}

#ifndef TRACE_NO_KERNELS
// One ray per work-item: origins and directions (3 floats each) in, hits out (for tests and
// the benchmark). t_max < 0 means unbounded; any_hit != 0 asks only whether something is hit.
RAY_KERNEL void trace_rays(__global const WideNode *nodes, __global const float4 *tris,
                           const int n, CUTOUT_PARAMS, __global const float *org,
                           __global const float *dir,
                           const uint count, const float t_min, const float t_max,
                           const int any_hit, __global float *t_out, __global int *tri_out,
                           __global float *uv_out)
{
    const uint i = get_global_id(0);
    if (i >= count)
        return;
    const Hit h = trace_visible(nodes, tris, n, CUTOUT_ARGS, vload3(i, org), vload3(i, dir),
                                t_min, t_max < 0.0f ? TRACE_INF : t_max, any_hit);
    t_out[i] = h.t;
    tri_out[i] = h.tri;
    vstore2((float2)(h.u, h.v), i, uv_out);
}
#endif
