// Depth separation along global directions (paper §6.3, after Hachisuka 2005): visibility for
// the gather without rays. Host twin: gi/bake/peel.py.
//
// For each global direction w the scene is rasterised orthographically (ortho.cl) into depth
// layers: every pixel keeps the triangles whose surface crosses it, up to `layers` of them (a
// k-buffer: all layers in one pass, unsorted). Consecutive layers along w are mutually
// visible, so a texel at depth z sees, along w, the layer just beyond z: peel_visible finds it
// among the layers around its pixel by their exact depth at the texel, and writes the gather record
// entry gather.cl would have written for a ray (the landing texel, GATHER_MISS, GATHER_BLACK).
// Each texel uses w or -w, the one on its surface's side, so N directions give N samples.

#include "ortho.cl"
#include "geometry.cl"
#include "gather_record.cl"

// Work-items (triangle, band of rows): its index goes into every pixel it touches at all
// (conservative rasterisation: each edge function pushed out by the pixel's half extent along
// the edge's normal), so a triangle seen nearly edge-on, a sliver thinner than a pixel, is
// still listed wherever a texel's line can cross it.
__kernel void peel_rasterize(__global const float *tris, const int n_tris,
                             __global const float *frame, const int layers,
                             volatile __global uint *count, __global uint *slot,
                             volatile __global uint *overflow)
{
    const int i = get_global_id(0);
    if (i >= n_tris)
        return;
    const OrthoFrame f = ortho_unpack(frame);
    float3 a = ortho_project(&f, vload3(3 * i, tris));
    float3 b = ortho_project(&f, vload3(3 * i + 1, tris));
    const float3 c = ortho_project(&f, vload3(3 * i + 2, tris));
    const float area = ortho_edge(a.xy, b.xy, c.xy);
    if (!(fabs(area) > 0.0f))
        return;
    if (area < 0.0f) { // counter-clockwise, so inside is where all three edges are >= 0
        const float3 t = a;
        a = b;
        b = t;
    }
    // half a pixel's extent along each edge's normal: (|dx| + |dy|) / 2
    const float2 ab = b.xy - a.xy, bc = c.xy - b.xy, ca = a.xy - c.xy;
    const float ha = 0.5f * (fabs(bc.x) + fabs(bc.y)), hb = 0.5f * (fabs(ca.x) + fabs(ca.y));
    const float hc = 0.5f * (fabs(ab.x) + fabs(ab.y));
    const int4 box = ortho_bounds(a, b, c, f.res);
    // rows shared among the get_global_size(1) work-items of this triangle
    const int band = get_global_id(1), bands = get_global_size(1);
    for (int y = box.y + band; y <= box.w; y += bands)
        for (int x = box.x; x <= box.z; ++x) {
            const float2 q = (float2)((float)x + 0.5f, (float)y + 0.5f);
            if (ortho_edge(b.xy, c.xy, q) + ha < 0.0f || ortho_edge(c.xy, a.xy, q) + hb < 0.0f ||
                ortho_edge(a.xy, b.xy, q) + hc < 0.0f)
                continue;
            const uint p = (uint)(y * f.res + x), k = atomic_inc(&count[p]);
            if (k < (uint)layers)
                slot[(size_t)p * layers + k] = (uint)i;
            else
                atomic_inc(overflow);
        }
}

// Distance (pixels) from q to segment ab, and the parameter of the nearest point.
inline float segment_distance(float2 q, float2 a, float2 b, float *s)
{
    const float2 ab = b - a;
    const float len2 = dot(ab, ab);
    *s = len2 > 0.0f ? clamp(dot(q - a, ab) / len2, 0.0f, 1.0f) : 0.0f;
    return length(q - (a + ab * *s));
}

// Barycentrics (of corners 1, 2) of the point of projected triangle abc nearest q, and the
// distance (pixels) from q to it: 0 inside.
inline float nearest_on_triangle(float2 q, float2 a, float2 b, float2 c, float2 *uv)
{
    const float area = ortho_edge(a, b, c);
    const float wa = ortho_edge(b, c, q) / area, wb = ortho_edge(c, a, q) / area;
    const float wc = 1.0f - wa - wb;
    if (wa >= 0.0f && wb >= 0.0f && wc >= 0.0f) {
        *uv = (float2)(wb, wc);
        return 0.0f;
    }
    float s;
    float best = segment_distance(q, a, b, &s);
    *uv = (float2)(s, 0.0f);
    float d = segment_distance(q, b, c, &s);
    if (d < best) {
        best = d;
        *uv = (float2)(1.0f - s, s);
    }
    d = segment_distance(q, c, a, &s);
    if (d < best) {
        best = d;
        *uv = (float2)(0.0f, 1.0f - s);
    }
    return best;
}

// Texels first .. first + count - 1, direction j (of the record's n_dirs), frame along dirs[j].
// The layers of the texel's pixel are its candidates (every triangle whose projection holds
// the texel touches that pixel); one counts where the texel's projection lies on it, to
// PEEL_EDGE pixels (points on a shared edge belong to both triangles).
#define PEEL_EDGE 1e-3f
__kernel void peel_visible(__global const float *frame, __global const float *dirs,
                           const uint j, const uint n_dirs, __global const float *tris,
                           __global const float *tri_uv, __global const uchar *two_sided,
                           __global const float *pos, __global const float *geo_n,
                           __global const float *shade_n, const uint first, const uint count,
                           const float eps, const int layers, __global const uint *layer_count,
                           __global const uint *slot, __global const uchar *valid,
                           const int width, const int height, __global uint *record)
{
    const uint k = get_global_id(0), i = first + k;
    if (k >= count)
        return;
    const OrthoFrame f = ortho_unpack(frame);
    const float3 p = vload3(i, pos), ng = vload3(i, geo_n), n = vload3(i, shade_n);
    const float3 d = vload3(j, dirs);
    const float side = dot(ng, d) >= 0.0f ? 1.0f : -1.0f; // the texel looks along side * d
    uint out = GATHER_BLACK;
    if (dot(n, d) * side > 0.0f) {
        const float3 q = ortho_project(&f, ray_origin(p, ng, eps));
        const int x = (int)floor(q.x), y = (int)floor(q.y);
        float best = MAXFLOAT;
        int hit = -1;
        float2 hit_uv = (float2)(0.0f);
        if (x >= 0 && y >= 0 && x < f.res && y < f.res) {
            const uint pix = (uint)(y * f.res + x);
            const int m = min((int)layer_count[pix], layers);
            for (int l = 0; l < m; ++l) {
                const uint t = slot[(size_t)pix * layers + l];
                const float3 a = ortho_project(&f, vload3(3 * t, tris));
                const float3 b = ortho_project(&f, vload3(3 * t + 1, tris));
                const float3 c = ortho_project(&f, vload3(3 * t + 2, tris));
                float2 uv;
                if (nearest_on_triangle(q.xy, a.xy, b.xy, c.xy, &uv) > PEEL_EDGE)
                    continue;
                // the layer's depth at the texel, along the way the texel looks
                const float z = (a.z + (b.z - a.z) * uv.x + (c.z - a.z) * uv.y - q.z) * side;
                if (z > 0.0f && z < best) {
                    best = z;
                    hit = (int)t;
                    hit_uv = uv;
                }
            }
        }
        out = GATHER_MISS;
        if (hit >= 0) {
            const float3 v0 = vload3(3 * hit, tris), v1 = vload3(3 * hit + 1, tris);
            const float3 v2 = vload3(3 * hit + 2, tris);
            out = landing_texel(face_normal(v0, v1, v2), (uint)hit, hit_uv, side * d, tri_uv,
                                two_sided, valid, width, height);
        }
    }
    record[(size_t)k * n_dirs + j] = out;
}
