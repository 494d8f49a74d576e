// What one gather sample records (gather.cl's rays, peel.cl's depth layers): 4 bytes, the
// atlas texel it lands on or one of two markers. Host twin: gi/bake/record.py.

#include "inline_math.cl"

#define GATHER_MISS 0xFFFFFFFFu  // nothing hit: the environment
#define GATHER_BLACK 0xFFFFFFFEu // the back of a one-sided surface, or below the horizon

// The record entry of a sample travelling along w that lands on layout triangle t (face: its
// unnormalised geometric normal) at barycentrics uv of corners 1 and 2. tri_uv: the layout's
// triangles' lightmap UVs in texels (6 floats each); two_sided: 1 where double-sided; valid: 0
// at texels the leak guard rejected (leak_guard.cl: their sample lies inside geometry, so
// their value says nothing of this side of it): a sample landing there takes the valid
// 8-neighbour whose centre is nearest the landing point, the texel on the landing point's
// side of the wall that straddles it.
// The atlas point (in texels) of layout triangle t at barycentrics uv of corners 1 and 2.
inline float2 atlas_point(uint t, float2 uv, __global const float *tri_uv)
{
    const float2 u0 = load2(tri_uv, 3 * t), u1 = load2(tri_uv, 3 * t + 1);
    const float2 u2 = load2(tri_uv, 3 * t + 2);
    return u0 * (1.0f - uv.x - uv.y) + u1 * uv.x + u2 * uv.y;
}

// The texel whose square holds that point.
inline uint hit_texel(uint t, float2 uv, __global const float *tri_uv, int width, int height)
{
    const float2 st = atlas_point(t, uv, tri_uv);
    return (uint)(texel_index(st.y, height) * width + texel_index(st.x, width));
}

inline uint landing_texel(float3 face, uint t, float2 uv, float3 w, __global const float *tri_uv,
                          __global const uchar *two_sided, __global const uchar *valid,
                          int width, int height)
{
    if (!(dot3(face, w) < 0.0f || two_sided[t]))
        return GATHER_BLACK;
    const float2 st = atlas_point(t, uv, tri_uv);
    const int x = texel_index(st.x, width), y = texel_index(st.y, height);
    uint out = (uint)(y * width + x);
    if (!valid[out]) {
        float best = MAXFLOAT;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                const int u = x + dx, v = y + dy;
                if (u < 0 || v < 0 || u >= width || v >= height || !valid[v * width + u])
                    continue;
                const float2 c = (float2)((float)u + 0.5f, (float)v + 0.5f) - st;
                if (dot(c, c) < best) {
                    best = dot(c, c);
                    out = (uint)(v * width + u);
                }
            }
    }
    return out;
}
