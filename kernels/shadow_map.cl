// Depth-buffer shadow map of a directional light (paper §6.2): the scene rasterised
// orthographically along the light's direction; a point is lit where nothing in the map lies
// nearer the light than itself (less a bias). Host twin: gi/trace/shadow_map.py.
//
// Depths are >= 0 (ortho.cl), so their float bits compare as unsigned integers and one
// atomic_min per covered pixel keeps the nearest (OpenCL 1.2 core atomics, no extension).

#include "ortho.cl"

#ifndef SHADOW_MAP_NO_KERNELS
// Work-items (triangle, band of rows): every pixel centre the projected triangle covers (both
// windings: a shadow caster has no front) takes the triangle's depth there.
__kernel void shadow_rasterize(__global const float *tris, const int n_tris,
                               __global const float *frame, volatile __global uint *depth)
{
    const int i = get_global_id(0);
    if (i >= n_tris)
        return;
    const OrthoFrame f = ortho_unpack(frame);
    const float3 a = ortho_project(&f, vload3(3 * i, tris));
    const float3 b = ortho_project(&f, vload3(3 * i + 1, tris));
    const float3 c = ortho_project(&f, vload3(3 * i + 2, tris));
    const float area = ortho_edge(a.xy, b.xy, c.xy);
    if (!(fabs(area) > 0.0f))
        return; // edge-on to the light: covers no pixel centre
    const int4 box = ortho_bounds(a, b, c, f.res);
    // rows shared among the get_global_size(1) work-items of this triangle, so a few large
    // triangles still fill the device
    const int band = get_global_id(1), bands = get_global_size(1);
    for (int y = box.y + band; y <= box.w; y += bands)
        for (int x = box.x; x <= box.z; ++x) {
            const float2 q = (float2)((float)x + 0.5f, (float)y + 0.5f);
            const float wa = ortho_edge(b.xy, c.xy, q) / area;
            const float wb = ortho_edge(c.xy, a.xy, q) / area;
            const float wc = 1.0f - wa - wb;
            if (wa < 0.0f || wb < 0.0f || wc < 0.0f)
                continue;
            const float z = fmax(wa * a.z + wb * b.z + wc * c.z, 0.0f);
            atomic_min(&depth[y * f.res + x], as_uint(z));
        }
}
#endif

// Map pixel (u, v)'s verdict on a receiver at q (pixels, depth) whose plane changes depth by
// `slope` a pixel: 1 lit, 0 shadowed, -1 no say (outside the map, or an empty pixel: no
// surface at all along it, where the receiver's plane, extrapolated, has left the geometry;
// counted lit, such taps leaked a sun behind a wall into the texels on the scene's silhouette
// of the Cornell box). *occluder: the depth the map holds there. The tap compares the map's
// depth at its pixel centre with the receiver's own plane there (receiver-plane depth bias),
// so a flat receiver never shadows itself through slope alone; `bias` (world units) covers
// the rest: rounding, curvature, the neighbouring triangles.
inline int map_tap(const OrthoFrame *f, __global const uint *depth, float3 q, float2 slope,
                   float bias, int u, int v, float *occluder)
{
    if (u < 0 || v < 0 || u >= f->res || v >= f->res)
        return -1;
    *occluder = as_float(depth[v * f->res + u]);
    if (isinf(*occluder))
        return -1;
    const float2 off = (float2)((float)u + 0.5f - q.x, (float)v + 0.5f - q.y);
    return q.z + dot(slope, off) - bias <= *occluder;
}

// Depth change per map pixel along t and b on the plane through a receiver with geometric
// normal ng: the receiver-plane depth bias's slope.
inline float2 receiver_slope(const OrthoFrame *f, float3 ng)
{
    float nd = dot(ng, f->d);
    nd = copysign(fmax(fabs(nd), 0.1f), nd); // near edge-on the receiver gets cos ~ 0 anyway
    return (float2)(dot(ng, f->t), dot(ng, f->b)) * (-f->s / nd);
}

// The lit fraction at p (geometric normal ng) of a map made with frame f: paper §6.2's depth
// test (map_tap; bias in map pixels), filtered by percentage-closer filtering over
// (2 pcf + 1)^2 map pixels. Taps that have no say do not count; a receiver with no tap on any
// surface is lit.
inline float shadow_lookup(__global const float *frame, __global const uint *depth, float3 p,
                           float3 ng, float bias, int pcf)
{
    const OrthoFrame f = ortho_unpack(frame);
    const float3 q = ortho_project(&f, p);
    const float2 slope = receiver_slope(&f, ng);
    const int x = (int)floor(q.x), y = (int)floor(q.y);
    int lit = 0, taps = 0;
    float occluder;
    for (int dy = -pcf; dy <= pcf; ++dy)
        for (int dx = -pcf; dx <= pcf; ++dx) {
            const int t = map_tap(&f, depth, q, slope, bias * f.s, x + dx, y + dy, &occluder);
            taps += t >= 0;
            lit += t > 0;
        }
    return taps ? (float)lit / (float)taps : 1.0f; // nothing there at all: lit
}

// Tap k of n of Vogel's spiral over the unit disc (uniform in area, the golden angle apart).
#define GOLDEN_ANGLE 2.39996323f
inline float2 vogel_point(uint k, uint n)
{
    const float r = sqrt(((float)k + 0.5f) / (float)n), a = (float)k * GOLDEN_ANGLE;
    return (float2)(r * cos(a), r * sin(a));
}

#define BLOCKER_SEARCH_TAPS 32u

// A disc sun's blockers around q (PCSS's blocker search, Fernando 2005): over
// BLOCKER_SEARCH_TAPS of Vogel's spiral within `search` map pixels, and q's own pixel, the
// mean depth of the taps that shadow q (*near); how many did (0: nothing in reach blocks).
inline float blocker_search(const OrthoFrame *f, __global const uint *depth, float3 q,
                            float2 slope, float bias, float search, float *near)
{
    float blockers = 0.0f, occluder;
    *near = 0.0f;
    for (uint k = 0u; k <= BLOCKER_SEARCH_TAPS; ++k) { // the last: q's own pixel
        const float2 o = k < BLOCKER_SEARCH_TAPS
                         ? q.xy + search * vogel_point(k, BLOCKER_SEARCH_TAPS) : q.xy;
        if (map_tap(f, depth, q, slope, bias, (int)floor(o.x), (int)floor(o.y),
                    &occluder) == 0) {
            blockers += 1.0f;
            *near += occluder;
        }
    }
    if (blockers > 0.0f)
        *near /= blockers;
    return blockers;
}
