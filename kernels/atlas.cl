// Atlas rasterisation (paper §6.1): position, normal, albedo, emission, triangle id and
// coverage of every lightmap texel, in UV space. Host twin: gi/atlas/raster.py.
//
// Pass 1, atlas_cover (a work-item per triangle): every texel whose square the triangle
// touches, slivers included, gets the triangle's exact clipped area (triangle ∩ texel, by
// Sutherland-Hodgman) as coverage. Texels shared by several triangles are resolved
// deterministically whatever the order work-items run in: atomic_max of the key
// (share in 8 bits << 24 | (id ^ texel_hash)) keeps the largest share. The share is the clipped
// area over the triangle's largest clipped area in any texel, so every triangle bids the most
// for its best texels: slivers and small triangles keep texels of their own where "most area
// wins" would give them all to big neighbours. Ties go by id ^ texel_hash, a pseudo-random but
// fixed order per texel, so two thin triangles sharing a row of texels split it between them
// instead of the lower id taking all; the hash is undone when the key is read.
// Coverage sums in 1/65536 fixed point with atomic_add (integer: order-independent).
//
// Pass 2, atlas_resolve (a work-item per texel): the sample point is the texel centre if it
// lies on the winning triangle, else the closest point of that triangle to it, moved a hair
// inside (SAMPLE_INSET), so every sample is on its triangle and none on an edge; position and
// shading normal interpolated there, the normal normalised.

#define KEY_ID_MASK 0xFFFFFFu
#define SAMPLE_INSET 2e-3f
#define COVER_ONE 65536.0f

inline uint texel_hash(int x, int y)
{
    uint h = (uint)x * 0x9E3779B1u ^ (uint)y * 0x85EBCA77u;
    h ^= h >> 15;
    h *= 0x2C1B3C6Du;
    h ^= h >> 12;
    return h & KEY_ID_MASK;
}

// Area of triangle (a, b, c) clipped to the unit square [0, 1]^2. The caller moves the
// triangle to the texel's corner first: the shoelace sum in atlas coordinates (~1e3) would
// cancel away most of float32's digits.
inline float clipped_area(float2 a, float2 b, float2 c)
{
    float2 poly[10], next[10];
    int n = 3;
    poly[0] = a;
    poly[1] = b;
    poly[2] = c;
    for (int edge = 0; edge < 4 && n > 0; ++edge) {
        // keep the side where  s * (p[axis] - bound) >= 0
        const int axis = edge & 1;
        const float bound = (edge < 2) ? 0.0f : 1.0f;
        const float s = (edge < 2) ? 1.0f : -1.0f;
        int m = 0;
        for (int i = 0; i < n; ++i) {
            const float2 p = poly[i], q = poly[(i + 1) % n];
            const float dp = s * ((axis ? p.y : p.x) - bound);
            const float dq = s * ((axis ? q.y : q.x) - bound);
            if (dp >= 0.0f)
                next[m++] = p;
            if ((dp >= 0.0f) != (dq >= 0.0f))
                next[m++] = p + (q - p) * (dp / (dp - dq));
        }
        n = m;
        for (int i = 0; i < n; ++i)
            poly[i] = next[i];
    }
    float area2 = 0.0f;
    for (int i = 0; i < n; ++i) {
        const float2 p = poly[i], q = poly[(i + 1) % n];
        area2 += p.x * q.y - p.y * q.x;
    }
    return 0.5f * fabs(area2);
}

__kernel void atlas_cover(__global const float *uv, const uint n_tris, const int width,
                          const int height, volatile __global uint *key,
                          volatile __global int *cover)
{
    const uint tri = get_global_id(0);
    if (tri >= n_tris)
        return;
    const float2 a = vload2(3 * tri, uv), b = vload2(3 * tri + 1, uv), c = vload2(3 * tri + 2, uv);
    const float2 lo = fmin(a, fmin(b, c)), hi = fmax(a, fmax(b, c));
    const int x0 = max((int)floor(lo.x), 0), x1 = min((int)floor(hi.x), width - 1);
    const int y0 = max((int)floor(lo.y), 0), y1 = min((int)floor(hi.y), height - 1);
    const float2 e1 = b - a, e2 = c - a;
    if (fabs(e1.x * e2.y - e1.y * e2.x) < 1e-12f) {
        // zero area in UV: still gets the texel its centroid is in (conservative), lowest bid
        const float2 g = (a + b + c) / 3.0f;
        const int gx = clamp((int)floor(g.x), 0, width - 1), gy = clamp((int)floor(g.y), 0, height - 1);
        atomic_max(&key[gy * width + gx], (1u << 24) | (tri ^ texel_hash(gx, gy)));
        return;
    }
    float best = 0.0f;
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
            const float2 corner = (float2)((float)x, (float)y);
            best = fmax(best, clipped_area(a - corner, b - corner, c - corner));
        }
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
            const float2 corner = (float2)((float)x, (float)y);
            const float area = clipped_area(a - corner, b - corner, c - corner);
            if (area <= 0.0f)
                continue; // the bounding box reaches this texel, the triangle does not
            const uint q = 1u + (uint)min(254.0f, area / best * 254.0f + 0.5f); // 0: empty
            atomic_max(&key[y * width + x], (q << 24) | (tri ^ texel_hash(x, y)));
            atomic_add(&cover[y * width + x], (int)(area * COVER_ONE + 0.5f));
        }
}

// Barycentrics of the point of triangle (a, b, c) closest to p (Ericson, Real-Time Collision
// Detection, 5.1.5), in 2D.
inline float3 closest_barycentric(float2 p, float2 a, float2 b, float2 c)
{
    const float2 ab = b - a, ac = c - a, ap = p - a;
    const float d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0.0f && d2 <= 0.0f)
        return (float3)(1.0f, 0.0f, 0.0f);
    const float2 bp = p - b;
    const float d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0.0f && d4 <= d3)
        return (float3)(0.0f, 1.0f, 0.0f);
    const float vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) {
        const float v = d1 / (d1 - d3);
        return (float3)(1.0f - v, v, 0.0f);
    }
    const float2 cp = p - c;
    const float d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0.0f && d5 <= d6)
        return (float3)(0.0f, 0.0f, 1.0f);
    const float vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) {
        const float w = d2 / (d2 - d6);
        return (float3)(1.0f - w, 0.0f, w);
    }
    const float va = d3 * d6 - d5 * d4;
    if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f) {
        const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (float3)(0.0f, 1.0f - w, w);
    }
    const float denom = 1.0f / (va + vb + vc);
    const float v = vb * denom, w = vc * denom;
    return (float3)(1.0f - v - w, v, w);
}

__kernel void atlas_resolve(__global const uint *key, __global const int *cover,
                            __global const float *uv, __global const float *pos,
                            __global const float *nrm, __global const int *material,
                            __global const float *materials, const int width, const int height,
                            __global int *tri_out, __global float *bary_out,
                            __global float *pos_out, __global float *nrm_out,
                            __global float *albedo_out, __global float *emission_out,
                            __global float *coverage_out)
{
    const int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height)
        return;
    const int t = y * width + x;
    const uint k = key[t];
    coverage_out[t] = cover[t] / COVER_ONE;
    if (k == 0u) {
        tri_out[t] = -1;
        vstore3((float3)(0.0f), t, bary_out);
        vstore3((float3)(0.0f), t, pos_out);
        vstore3((float3)(0.0f), t, nrm_out);
        vstore3((float3)(0.0f), t, albedo_out);
        vstore3((float3)(0.0f), t, emission_out);
        return;
    }
    const int tri = (int)((k & KEY_ID_MASK) ^ texel_hash(x, y));
    const float2 a = vload2(3 * tri, uv), b = vload2(3 * tri + 1, uv), c = vload2(3 * tri + 2, uv);
    const float2 e1 = b - a, e2 = c - a;
    float3 w;
    if (fabs(e1.x * e2.y - e1.y * e2.x) < 1e-12f)
        w = (float3)(1.0f / 3.0f);
    else
        w = closest_barycentric((float2)(x + 0.5f, y + 0.5f), a, b, c);
    // Pull the sample 0.2% of the way to the centroid: a point exactly on an edge where two
    // walls meet starts its rays in the other wall's plane, and they slip out of the corner.
    w = w * (1.0f - SAMPLE_INSET) + SAMPLE_INSET / 3.0f;
    const float3 p0 = vload3(3 * tri, pos), p1 = vload3(3 * tri + 1, pos), p2 = vload3(3 * tri + 2, pos);
    const float3 n0 = vload3(3 * tri, nrm), n1 = vload3(3 * tri + 1, nrm), n2 = vload3(3 * tri + 2, nrm);
    float3 n = w.x * n0 + w.y * n1 + w.z * n2;
    const float len = length(n);
    if (!(len > 1e-20f)) {
        n = cross(p1 - p0, p2 - p0); // opposite shading normals cancel: use the face's
        const float g = length(n);
        n = g > 0.0f ? n / g : (float3)(0.0f, 1.0f, 0.0f);
    } else {
        n /= len;
    }
    const int mat = material[tri];
    tri_out[t] = tri;
    vstore3(w, t, bary_out);
    vstore3(w.x * p0 + w.y * p1 + w.z * p2, t, pos_out);
    vstore3(n, t, nrm_out);
    vstore3(vload3(2 * mat, materials), t, albedo_out);
    vstore3(vload3(2 * mat + 1, materials), t, emission_out);
}
