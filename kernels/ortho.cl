// Orthographic projection along a direction d, shared by the shadow map (shadow_map.cl, paper
// §6.2) and depth separation (peel.cl, §6.3). Host twin: gi/trace/ortho.py.
//
// A frame is 16 floats: origin o, axes t, b (pixels) and d (depth), the pixel size s and the
// resolution r. A point p lands at pixel ((p - o).t / s, (p - o).b / s) with depth (p - o).d,
// which is >= 0 for the whole scene (o sits a bounding radius behind its centre).

typedef struct {
    float3 o, t, b, d;
    float s;
    int res;
} OrthoFrame;

inline OrthoFrame ortho_unpack(__global const float *f)
{
    OrthoFrame r;
    r.o = (float3)(f[0], f[1], f[2]);
    r.t = (float3)(f[3], f[4], f[5]);
    r.b = (float3)(f[6], f[7], f[8]);
    r.d = (float3)(f[9], f[10], f[11]);
    r.s = f[12];
    r.res = (int)f[13];
    return r;
}

// (x, y) in pixels and depth along d
inline float3 ortho_project(const OrthoFrame *f, float3 p)
{
    const float3 q = p - f->o;
    return (float3)(dot(q, f->t) / f->s, dot(q, f->b) / f->s, dot(q, f->d));
}

// Edge function of (a, b) at c: twice the signed area, > 0 on the left.
inline float ortho_edge(float2 a, float2 b, float2 c)
{
    return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

// The pixel box a projected triangle can cover, clamped to the map: (x0, y0, x1, y1) inclusive.
inline int4 ortho_bounds(float3 a, float3 b, float3 c, int res)
{
    const float2 lo = fmin(fmin(a.xy, b.xy), c.xy), hi = fmax(fmax(a.xy, b.xy), c.xy);
    return (int4)(max((int)floor(lo.x), 0), max((int)floor(lo.y), 0),
                  min((int)floor(hi.x), res - 1), min((int)floor(hi.y), res - 1));
}
