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

// The lit fraction at p (geometric normal ng) of a map made with frame f: paper §6.2's depth
// test, filtered by percentage-closer filtering over (2 pcf + 1)^2 map pixels. Each tap compares
// the map's depth at its pixel centre with the receiver's own plane there (receiver-plane depth
// bias), so a flat receiver never shadows itself through slope alone; `bias` (world units)
// covers the rest: rounding, curvature, the neighbouring triangles. Taps outside the map or on
// empty pixels do not count; a receiver with no tap on any surface is lit.
inline float shadow_lookup(__global const float *frame, __global const uint *depth, float3 p,
                           float3 ng, float bias, int pcf)
{
    const OrthoFrame f = ortho_unpack(frame);
    const float3 q = ortho_project(&f, p);
    // depth change per pixel step along t and b on the plane through p with normal ng
    float nd = dot(ng, f.d);
    nd = copysign(fmax(fabs(nd), 0.1f), nd); // near edge-on the receiver gets cos ~ 0 anyway
    const float2 slope = (float2)(dot(ng, f.t), dot(ng, f.b)) * (-f.s / nd);
    const int x = (int)floor(q.x), y = (int)floor(q.y);
    int lit = 0, taps = 0;
    for (int dy = -pcf; dy <= pcf; ++dy)
        for (int dx = -pcf; dx <= pcf; ++dx) {
            const int u = x + dx, v = y + dy;
            if (u < 0 || v < 0 || u >= f.res || v >= f.res)
                continue;
            const float occluder = as_float(depth[v * f.res + u]);
            // an empty pixel (no surface at all along it) says nothing of this receiver: its
            // plane, extrapolated there, has left the geometry. Counted lit, such taps leaked
            // a sun behind a wall into the texels on the scene's silhouette (Cornell box).
            if (isinf(occluder))
                continue;
            ++taps;
            const float2 off = (float2)((float)u + 0.5f - q.x, (float)v + 0.5f - q.y);
            const float z = q.z + dot(slope, off);
            lit += (z - bias * f.s <= occluder);
        }
    return taps ? (float)lit / (float)taps : 1.0f; // nothing there at all: lit
}
