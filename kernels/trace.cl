// Ray casting (paper §6.3, by rays instead of depth peeling): an LBVH built on the device and
// its traversal, with a watertight ray-triangle test. Host twin: gi/trace.py.
//
// Build (Karras 2012, "Maximizing parallelism in the construction of BVHs"): triangles sorted by
// the 30-bit Morton code of their centroid (the host sorts); bvh_internal makes internal node i
// of the n-1 from the codes alone (a work-item each); bvh_bounds walks up from each leaf and the
// second child to arrive at a node writes its box (atomic counters), so the build is O(n) work
// in parallel. Node i stores the boxes of both children; the host then collapses the binary
// tree into 8-wide nodes for traversal (WideNode below).
//
// Intersection: Woop, Benthin and Wald 2013, "Watertight ray/triangle intersection": the ray is
// sheared so it runs along +z and edge functions are evaluated in that frame; an edge shared by
// two triangles gets the same edge function in both with opposite signs, so no ray slips
// between them.

// Watertightness needs a shared edge's function to come out as exact negatives in its two
// triangles: no fused multiply-adds, which would round the two differently.
#pragma OPENCL FP_CONTRACT OFF

#define LEAF_BIT 0x80000000u

// any() of an int8 mask as an OR of its lanes: PoCL's any() measured 6-7% slower on the whole
// trace (its lanes are tested one by one).
inline int any8(int8 m)
{
    return ((m.s0 | m.s1 | m.s2 | m.s3) | (m.s4 | m.s5 | m.s6 | m.s7)) < 0;
}
#define TRACE_INF 3.0e38f

typedef struct {
    float lo_l[3], hi_l[3], lo_r[3], hi_r[3];
    uint left, right; // child index, LEAF_BIT set for a leaf (then: a sorted triangle index)
    uint pad[2];
} BVHNode;

// --- build --------------------------------------------------------------------------------

inline int bvh_delta(__global const uint *codes, int n, int i, int j)
{
    if (j < 0 || j >= n)
        return -1;
    const uint a = codes[i], b = codes[j];
    return a != b ? (int)clz(a ^ b) : 32 + (int)clz((uint)i ^ (uint)j);
}

__kernel void bvh_internal(__global const uint *codes, const int n, __global BVHNode *nodes,
                           __global uint *parent /* n-1 internal, then n leaves */)
{
    const int i = get_global_id(0);
    if (i >= n - 1)
        return;
    const int d = (bvh_delta(codes, n, i, i + 1) - bvh_delta(codes, n, i, i - 1)) >= 0 ? 1 : -1;
    const int delta_min = bvh_delta(codes, n, i, i - d);
    int l_max = 2;
    while (bvh_delta(codes, n, i, i + l_max * d) > delta_min)
        l_max *= 2;
    int l = 0;
    for (int t = l_max / 2; t >= 1; t /= 2)
        if (bvh_delta(codes, n, i, i + (l + t) * d) > delta_min)
            l += t;
    const int j = i + l * d;
    const int delta_node = bvh_delta(codes, n, i, j);
    int s = 0;
    for (int t = (l + 1) / 2;; t = (t + 1) / 2) {
        if (bvh_delta(codes, n, i, i + (s + t) * d) > delta_node)
            s += t;
        if (t == 1)
            break;
    }
    const int gamma = i + s * d + min(d, 0);
    const int lo = min(i, j), hi = max(i, j);
    const uint left = (lo == gamma) ? (LEAF_BIT | (uint)gamma) : (uint)gamma;
    const uint right = (hi == gamma + 1) ? (LEAF_BIT | (uint)(gamma + 1)) : (uint)(gamma + 1);
    nodes[i].left = left;
    nodes[i].right = right;
    parent[(left & LEAF_BIT) ? (n - 1) + (left & ~LEAF_BIT) : left] = (uint)i;
    parent[(right & LEAF_BIT) ? (n - 1) + (right & ~LEAF_BIT) : right] = (uint)i;
}

inline void write_box(__global BVHNode *node, int right_side, float3 lo, float3 hi)
{
    __global float *l = right_side ? node->lo_r : node->lo_l;
    __global float *h = right_side ? node->hi_r : node->hi_l;
    l[0] = lo.x, l[1] = lo.y, l[2] = lo.z;
    h[0] = hi.x, h[1] = hi.y, h[2] = hi.z;
}

// tris: sorted triangles, 3 float4 corners each (w unused).
__kernel void bvh_bounds(__global const float4 *tris, const int n, __global BVHNode *nodes,
                         __global const uint *parent, volatile __global int *visits)
{
    const int leaf = get_global_id(0);
    if (leaf >= n)
        return;
    const float4 a = tris[3 * leaf], b = tris[3 * leaf + 1], c = tris[3 * leaf + 2];
    float3 lo = fmin(a.xyz, fmin(b.xyz, c.xyz)), hi = fmax(a.xyz, fmax(b.xyz, c.xyz));
    uint child = LEAF_BIT | (uint)leaf;
    if (n == 1)
        return;
    uint node = parent[(n - 1) + leaf];
    for (;;) {
        __global BVHNode *p = &nodes[node];
        write_box(p, p->right == child, lo, hi);
        mem_fence(CLK_GLOBAL_MEM_FENCE);
        if (atomic_inc(&visits[node]) == 0)
            return; // the sibling's box is not there yet: its work-item carries on
        mem_fence(CLK_GLOBAL_MEM_FENCE);
        const volatile __global float *q = (const volatile __global float *)p;
        lo = fmin((float3)(q[0], q[1], q[2]), (float3)(q[6], q[7], q[8]));
        hi = fmax((float3)(q[3], q[4], q[5]), (float3)(q[9], q[10], q[11]));
        if (node == 0)
            return;
        child = node;
        node = parent[node];
    }
}

// --- 8-wide nodes for traversal -----------------------------------------------------------
// The host collapses the binary tree (gi/trace/bvh.py): each node holds up to eight children
// (the greedy collapse: the largest inner child opened while a slot is free), with their boxes
// in SoA float8s so one visit tests eight boxes with vector arithmetic (PoCL does not vectorise
// across work-items, so SIMD is written out: one AVX register a component), and its leaf
// children's triangles in SoA too, so one visit tests them all at once. An empty slot has an
// inverted box and child WIDE_EMPTY.

#define WIDE_EMPTY 0xFFFFFFFFu

typedef struct {
    float8 lo_x, lo_y, lo_z, hi_x, hi_y, hi_z;
    uint8 child;  // LEAF_BIT | sorted triangle, a node index, or WIDE_EMPTY
    uint block;   // float8 offset in this buffer of the leaf children's corner block, or
                  // WIDE_EMPTY; the block is 9 float8, corner k's axis a at 3k + a, a lane a slot
    uint pad[7];
} WideNode;

// --- traversal ----------------------------------------------------------------------------

typedef struct {
    float3 org, inv_dir, org_inv; // org_inv = org * inv_dir, for one fma per slab
    uint4 perm;                   // (kx, ky, kz, 3): the axes in the sheared frame
    float sx, sy, sz;
} Ray;

// Component k (0, 1, 2) of eight vectors given by their x, y and z.
inline float8 axis8(float8 x, float8 y, float8 z, uint k)
{
    return k == 0u ? x : (k == 1u ? y : z);
}

inline Ray make_ray(float3 org, float3 dir)
{
    Ray r;
    r.org = org;
    // Zero components become +-1e-20, not +-0: with 1/0 = inf the fma form of the slab test
    // (lo * inv - org * inv) makes inf - inf = NaN and loses axis-aligned rays.
    const float3 safe = select(copysign((float3)(1e-20f), dir), dir, fabs(dir) > (float3)(1e-20f));
    r.inv_dir = (float3)(1.0f) / safe;
    r.org_inv = org * r.inv_dir;
    const float3 ad = fabs(dir);
    const uint kz = (ad.x > ad.y) ? (ad.x > ad.z ? 0u : 2u) : (ad.y > ad.z ? 1u : 2u);
    uint kx = (kz + 1u) % 3u, ky = (kx + 1u) % 3u;
    const float4 d4 = (float4)(dir, 0.0f);
    if (shuffle(d4, (uint4)(kz)).x < 0.0f) { // keep the winding: swap kx and ky
        const uint t = kx;
        kx = ky;
        ky = t;
    }
    r.perm = (uint4)(kx, ky, kz, 3u);
    const float4 pd = shuffle(d4, r.perm);
    r.sx = pd.x / pd.z;
    r.sy = pd.y / pd.z;
    r.sz = 1.0f / pd.z;
    return r;
}

// Woop et al. 2013. Returns t in (t_min, t_max) or -1; barycentrics of corners 1 and 2 in *bu, *bv.
inline float intersect_triangle(const Ray *r, float3 v0, float3 v1, float3 v2, float t_min,
                                float t_max, float *bu, float *bv)
{
    const float4 a = shuffle((float4)(v0 - r->org, 0.0f), r->perm);
    const float4 b = shuffle((float4)(v1 - r->org, 0.0f), r->perm);
    const float4 c = shuffle((float4)(v2 - r->org, 0.0f), r->perm);
    const float ax = a.x - r->sx * a.z, ay = a.y - r->sy * a.z;
    const float bx = b.x - r->sx * b.z, by = b.y - r->sy * b.z;
    const float cx = c.x - r->sx * c.z, cy = c.y - r->sy * c.z;
    const float u = cx * by - cy * bx;
    const float v = ax * cy - ay * cx;
    const float w = bx * ay - by * ax;
    if ((u < 0.0f || v < 0.0f || w < 0.0f) && (u > 0.0f || v > 0.0f || w > 0.0f))
        return -1.0f;
    const float det = u + v + w;
    if (det == 0.0f)
        return -1.0f;
    const float t = (u * a.z + v * b.z + w * c.z) * r->sz / det;
    if (!(t > t_min && t < t_max))
        return -1.0f;
    *bu = v / det;
    *bv = w / det;
    return t;
}

typedef struct {
    float t;   // TRACE_INF for a miss
    int tri;   // sorted triangle index, -1 for a miss
    float u, v;
} Hit;

// intersect_triangle on the eight triangles of a node's leaf block at once: the same
// operations lane by lane (so the same results, watertight alike), lanes `live` only. The
// nearest hit in (t_min, hit->t) replaces *hit; on equal t the lowest slot wins, as testing
// them in turn would.
inline void intersect_block(const Ray *r, __global const float8 *blk, int8 live,
                            uint8 child, float t_min, Hit *hit)
{
    const float8 ox = (float8)(r->org.x), oy = (float8)(r->org.y), oz = (float8)(r->org.z);
    const uint kx = r->perm.x, ky = r->perm.y, kz = r->perm.z;
    float8 ex[3], ey[3], ez[3];
    for (int k = 0; k < 3; ++k) {
        const float8 px = blk[3 * k] - ox, py = blk[3 * k + 1] - oy, pz = blk[3 * k + 2] - oz;
        ez[k] = axis8(px, py, pz, kz);
        ex[k] = axis8(px, py, pz, kx) - r->sx * ez[k];
        ey[k] = axis8(px, py, pz, ky) - r->sy * ez[k];
    }
    const float8 u = ex[2] * ey[1] - ey[2] * ex[1];
    const float8 v = ex[0] * ey[2] - ey[0] * ex[2];
    const float8 w = ex[1] * ey[0] - ey[1] * ex[0];
    const float8 zero = (float8)(0.0f);
    const int8 mixed = (isless(u, zero) | isless(v, zero) | isless(w, zero)) &
                       (isgreater(u, zero) | isgreater(v, zero) | isgreater(w, zero));
    const float8 det = u + v + w;
    const float8 t = (u * ez[0] + v * ez[1] + w * ez[2]) * r->sz / det;
    const int8 ok = live & ~mixed & isnotequal(det, zero) & isgreater(t, (float8)(t_min)) &
                    isless(t, (float8)(hit->t));
    if (!any8(ok))
        return;
    float ts[8], dets[8], vs[8], ws[8];
    int oks[8];
    uint cs[8];
    vstore8(t, 0, ts);
    vstore8(det, 0, dets);
    vstore8(v, 0, vs);
    vstore8(w, 0, ws);
    vstore8(ok, 0, oks);
    vstore8(child, 0, cs);
    int best = -1;
    float best_t = hit->t;
    for (int q = 0; q < 8; ++q)
        if (oks[q] && ts[q] < best_t) {
            best = q;
            best_t = ts[q];
        }
    if (best < 0)
        return;
    hit->t = best_t;
    hit->tri = (int)(cs[best] & ~LEAF_BIT);
    hit->u = vs[best] / dets[best];
    hit->v = ws[best] / dets[best];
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
        __global const WideNode *node = &nodes[current];
        const float8 ax = node->lo_x * ix - ox, bx = node->hi_x * ix - ox;
        const float8 ay = node->lo_y * iy - oy, by = node->hi_y * iy - oy;
        const float8 az = node->lo_z * iz - oz, bz = node->hi_z * iz - oz;
        const float8 enter = fmax(fmax(fmin(ax, bx), fmin(ay, by)), fmax(fmin(az, bz), (float8)(0.0f)));
        const float8 leave = fmin(fmin(fmax(ax, bx), fmax(ay, by)),
                                  fmin(fmax(az, bz), (float8)(hit.t)));
        const int8 ok = isless(enter, leave * 1.00000024f) | isequal(enter, leave * 1.00000024f);
        const uint8 child = node->child;
        // an empty slot's inverted box passes the slab test (-inf..inf on every axis)
        const int8 full = child != (uint8)(WIDE_EMPTY);
        const int8 leaf = ((child & (uint8)(LEAF_BIT)) != (uint8)(0u)) & full;
        // the leaves at once, eight triangles in one test
        if (any8(ok & leaf)) {
            intersect_block(&r, (__global const float8 *)nodes + node->block, ok & leaf, child,
                            t_min, &hit);
            if (any_hit && hit.tri >= 0)
                return hit;
        }
        // queue inner children, the nearest last (popped first)
        const int8 go = ok & full & ~leaf;
        if (!any8(go)) {
            if (top == 0)
                break;
            current = stack[--top];
            continue;
        }
        float e[8];
        uint c[8];
        int k[8];
        vstore8(enter, 0, e);
        vstore8(child, 0, c);
        vstore8(go, 0, k);
        uint next = WIDE_EMPTY;
        float next_t = TRACE_INF;
        for (int q = 0; q < 8; ++q) {
            if (!k[q])
                continue;
            if (e[q] < next_t) {
                if (next != WIDE_EMPTY && top < TRACE_STACK)
                    stack[top++] = next;
                next = c[q];
                next_t = e[q];
            } else if (top < TRACE_STACK) {
                stack[top++] = c[q];
            }
        }
        current = next;
    }
    if (hit.tri < 0)
        hit.t = TRACE_INF;
    return hit;
}

#ifndef TRACE_NO_KERNELS
// One ray per work-item: origins and directions (3 floats each) in, hits out (for tests and
// the benchmark). t_max < 0 means unbounded; any_hit != 0 asks only whether something is hit.
__kernel void trace_rays(__global const WideNode *nodes, __global const float4 *tris,
                         const int n, __global const float *org, __global const float *dir,
                         const uint count, const float t_min, const float t_max,
                         const int any_hit, __global float *t_out, __global int *tri_out,
                         __global float *uv_out)
{
    const uint i = get_global_id(0);
    if (i >= count)
        return;
    const Hit h = trace_ray(nodes, tris, n, vload3(i, org), vload3(i, dir), t_min,
                            t_max < 0.0f ? TRACE_INF : t_max, any_hit);
    t_out[i] = h.t;
    tri_out[i] = h.tri;
    vstore2((float2)(h.u, h.v), i, uv_out);
}
#endif
