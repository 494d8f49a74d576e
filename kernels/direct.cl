// Direct light per texel (paper §6.2, by shadow rays or a shadow map): the sun and other
// directional lights, point and spot lights (inverse square, the KHR_lights_punctual spot
// falloff), and emissive triangles as area lights sampled by power (next-event estimation),
// stratified, and weighted against the gather's samples by multiple importance sampling.
// Host twin: gi/bake/direct.py.
// The environment's direct light comes through the gather's misses (gather.cl). With
// shadows = 0 (the plan proved nothing can occlude) no shadow ray is cast. A directional light
// with a shadow map (sm_index[l] >= 0; shadow_map.cl) looks it up instead of casting a ray, at
// sm_pos: the texel's sample point drawn a little into its own triangle (gi.trace.shadow_map),
// and with shadow_samples > 1 over the texel's footprint and the disc as the rays (map_fraction).
//
// A punctual light's shadow is the fraction of `shadow_samples` rays that reach it, each from
// its own point of the texel's footprint (gi/bake/footprint.py: the texel's square of the atlas
// mapped onto its triangle) and, for a directional light with a disc, toward its own point of
// the disc: a box-filtered edge and the disc's penumbra. Five probes decide first whether the
// texel needs them (visible_fraction; Bakery's and Unity's texel supersampling, made adaptive).
// The light's cos and falloff are those at the texel's sample point: the footprint filters
// visibility only, so that an unshadowed texel keeps its closed form.
//
// Units (docs/conventions.md): directional E = I cos(theta); point/spot E = I cos(theta) / d^2
// (times the spot's angular attenuation); an area light of radiance Le gives
// E = integral Le cos(theta_x) cos(theta_y) / d^2 dA.

#define TRACE_NO_KERNELS
#include "trace.cl"
#include "sampling.cl"
#include "geometry.cl"
#include "color.cl"
#define SHADOW_MAP_NO_KERNELS
#include "shadow_map.cl"
#include "footprint.cl"

#define SHADOW_PROBES 5u // gi.bake.direct.SHADOW_PROBES: the footprint's corners and p
#define MIN_PROBE_COSINE 0.05f // a grazing light's penumbra reach, over at most 20x

// Whether a shadow ray from surface point ps reaches the light: along ws (a directional
// light), else toward its position lp; *rays counts the ray where one is cast.
inline int reaches(__global const WideNode *nodes, __global const float4 *tris, const int n_tris,
                   CUTOUT_PARAMS, float3 ps, float3 ng, float eps, int kind, float3 ws, float3 lp,
                   uint *rays)
{
    const float3 os = ray_origin(ps, ng, eps);
    float reach = TRACE_INF;
    if (kind != 0) {
        const float3 to = lp - os;
        reach = length(to);
        if (!(reach > 0.0f))
            return 0;
        ws = to / reach;
        reach *= 1.0f - 1e-5f;
    }
    if (!(dot3(ws, ng) > 0.0f))
        return 0;
    ++*rays;
    return trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, os, ws, 0.0f, reach, 1).tri < 0;
}

// The fraction of a punctual light that reaches the texel (file comment above). Probes first:
// rays toward the light's centre from the corners of the footprint, widened on the surface by
// `margin` (the farthest a disc's penumbra reaches past the hard shadow's edge), and from the
// sample point p. A straight edge of the hard shadow that misses the widened square leaves the
// texel wholly lit or wholly dark, and the probes then agree: the answer is exact, and
// *cast = 0. The corners alone are not enough where they fall on the scene's edges (a chart's
// border along a wall, a skylight's rim over a texel), where a ray grazes the edge: four
// corners of a floor texel in a box lit through a hole between them (or dark on its rim)
// agreed against the texel's inside. Else *cast of
// n rays, over the footprint (a (0,2)-sequence, on the triangle only) and the disc (R2), give
// the fraction; -1 if none of them fell on the triangle. F = 0: no footprint (UVs without
// area), the sample point p alone. *rays counts every ray cast, the probes' too.
inline float visible_fraction(__global const WideNode *nodes, __global const float4 *tris,
                              const int n_tris, CUTOUT_PARAMS, float3 p, float3 ng, float eps,
                              int kind, float3 w, float3 lp, float sin_half, float margin,
                              __global const float *F, float2 centre, uint n, uint sx, uint sy,
                              float2 shift, uint *cast, uint *rays)
{
    *cast = 0u;
    if (F) {
        // the surface's steps for one texel along x and y: (P1 - P0, P2 - P0) M^-1
        const float3 e1 = (float3)(F[9], F[10], F[11]), e2 = (float3)(F[12], F[13], F[14]);
        const float3 jx = F[2] * e1 + F[4] * e2, jy = F[3] * e1 + F[5] * e2;
        const float2 span = 0.5f + margin / fmax((float2)(length(jx), length(jy)), 1e-30f);
        uint lit = 0u;
        for (uint c = 0u; c < 4u; ++c) {
            float3 pc;
            footprint_point(F, centre, (float2)(c & 1u ? span.x : -span.x,
                                                c & 2u ? span.y : -span.y), &pc);
            lit += reaches(nodes, tris, n_tris, CUTOUT_ARGS, pc, ng, eps, kind, w, lp, rays);
        }
        lit += reaches(nodes, tris, n_tris, CUTOUT_ARGS, p, ng, eps, kind, w, lp, rays);
        if (lit == 0u || lit == SHADOW_PROBES)
            return (float)lit / (float)SHADOW_PROBES;
    }
    uint reached = 0u;
    for (uint j = 0u; j < n; ++j) {
        float3 ps = p;
        if (F && !footprint_point(F, centre, sobol02(j, (uint2)(sx, sy)) - 0.5f, &ps))
            continue;
        const float3 ws = kind == 0 && sin_half > 0.0f
                          ? cone_direction(r2_point(j, shift), w, sin_half) : w;
        ++*cast;
        reached += reaches(nodes, tris, n_tris, CUTOUT_ARGS, ps, ng, eps, kind, ws, lp, rays);
    }
    return *cast > 0u ? (float)reached / (float)*cast : -1.0f;
}

// A directional light's lit fraction through its shadow map (shadow_map.cl), filtered as
// visible_fraction's rays are: n taps, tap j at its own point of the texel's footprint (the
// same (0,2)-sequence, on the triangle only) and toward its own point of the disc (the same
// R2 points, uniform over it). A tap tests the map where the ray from its footprint point
// toward its disc point crosses the blockers' depth: dz tan(angle) from the point's own pixel
// for a blocker dz nearer the light (dz: blocker_search's mean around the texel, one depth for
// the texel, percentage-closer soft shadows' assumption, Fernando 2005), at least `pcf` map
// pixels out (the map's own aliasing). Footprint points are moved as the texel's lookup point
// `at` was moved from its sample point p (gi.trace.shadow_map.lookup_points: a point on the
// seam of two surfaces cannot be told in front from behind). F = 0: the lookup point alone.
// *cast: the taps that had a say (0 where the probes decided).
inline float map_fraction(__global const float *frame, __global const uint *depth, float3 at,
                          float3 p, float3 ng, float bias, int pcf, float tan_a, float reach,
                          __global const float *F, float2 centre, uint n, uint sx, uint sy,
                          float2 shift, uint *cast)
{
    *cast = 0u;
    const OrthoFrame f = ortho_unpack(frame);
    const float2 slope = receiver_slope(&f, ng);
    const float3 q = ortho_project(&f, at);
    float width = 0.0f; // the footprint's reach from its centre, in map pixels at most
    if (F) {
        const float3 e1 = (float3)(F[9], F[10], F[11]), e2 = (float3)(F[12], F[13], F[14]);
        width = 0.5f * (length(F[2] * e1 + F[4] * e2) + length(F[3] * e1 + F[5] * e2)) / f.s;
    }
    // probes first, as visible_fraction's: the map at the texel's point and at the corners of
    // a square about it, in map pixels, wide enough to hold the footprint, the penumbra's
    // reach and the taps' spread; where they agree, a straight edge misses the texel
    const float span = width + (tan_a > 0.0f ? reach / f.s : 0.0f) + (float)pcf + 1.0f;
    float occluder;
    int said = 0, lit = 0;
    for (uint c = 0u; c < SHADOW_PROBES; ++c) {
        const float2 o = c < 4u ? q.xy + span * (float2)(c & 1u ? 1.0f : -1.0f,
                                                          c & 2u ? 1.0f : -1.0f) : q.xy;
        const int t = map_tap(&f, depth, q, slope, bias * f.s, (int)floor(o.x),
                              (int)floor(o.y), &occluder);
        said += t >= 0;
        lit += t > 0;
    }
    if (said > 0 && (lit == 0 || lit == said))
        return lit ? 1.0f : 0.0f;
    float radius = (float)pcf, near;
    if (tan_a > 0.0f && blocker_search(&f, depth, q, slope, bias * f.s,
                                       fmax(reach / f.s, 1.0f) + width, &near) > 0.0f)
        radius = fmax(radius, fmax(q.z - near, 0.0f) * tan_a / f.s);
    const float3 moved = at - p;
    int taps = 0;
    lit = 0;
    for (uint j = 0u; j < n; ++j) {
        float3 ps = at;
        if (F) {
            if (!footprint_point(F, centre, sobol02(j, (uint2)(sx, sy)) - 0.5f, &ps))
                continue;
            ps += moved;
        }
        const float3 qs = ortho_project(&f, ps);
        const float2 u = r2_point(j, shift);
        const float r = radius * sqrt(u.x), phi = 6.2831853f * u.y;
        const float2 o = qs.xy + (float2)(r * cos(phi), r * sin(phi));
        const int t = map_tap(&f, depth, qs, slope, bias * f.s, (int)floor(o.x),
                              (int)floor(o.y), &occluder);
        taps += t >= 0;
        lit += t > 0;
    }
    *cast = (uint)taps;
    return taps ? (float)lit / (float)taps : 1.0f; // nothing there at all: lit
}

// lights: 16 floats each: kind (0 directional, 1 point, 2 spot), rgb = colour x intensity,
// position, direction (the way light travels), cos inner, cos outer, range (<= 0: none),
// sin(a / 2) of a directional light's disc of angular radius a (0: a hard sun), and how far
// its penumbra reaches past a hard shadow's edge at most (the scene's size x tan a).
// frames: gi/bake/footprint.py's rows, a triangle each; texel_tri, texel_centre: each texel's
// triangle and centre in the atlas (n_frames = 0: no footprints, every ray leaves from pos).
// emitters: 16 floats each: v0, v1, v2, Le rgb, area, two-sided flag, area pdf of a light
// sample (luminance x sides / total power); cdf: their power CDF.
// Per texel out: E (rgb) and the variance of its area-light estimate (luminance), at k = i - first
// (a work unit computes texels first .. first + count - 1; random numbers hash the texel's i);
// want_vec: also the irradiance vector V = integral L w dw (gather.cl), each light's or light
// sample's E on its direction (shading_vector / shading_cosine: w, and its mirror image where
// interpolated normals fold it), 9 floats a texel (x, y, z, each rgb) in vec_out.
// rays_out: the shadow rays each texel cast (probes, the rays near an edge, area-light samples').
RAY_KERNEL void direct_light(__global const WideNode *nodes, __global const float4 *tris,
                             const int n_tris, CUTOUT_PARAMS, __global const float *pos,
                             __global const float *geo_n,
                             __global const float *shade_n, const uint first, const uint count,
                             const float eps,
                             __global const float *lights, const int n_lights,
                             __global const float *emitters, __global const float *cdf,
                             const int n_emitters, const int samples, const int shadows,
                             __global const int *sm_index, __global const float *sm_frames,
                             __global const uint *sm_depth, __global const float *sm_pos,
                             const int sm_res, const float sm_bias,
                             const int sm_pcf, const int mis_lights, const int mis_dirs,
                             const int mis_sampling, const int shadow_samples,
                             __global const float *frames, const int n_frames,
                             __global const int *texel_tri, __global const float *texel_centre,
                             const uint seed, __global float *e_out, __global float *var_out,
                             const int want_vec, __global float *vec_out,
                             __global uint *rays_out)
{
    const uint k = get_global_id(0), i = first + k; // texels first .. first + count - 1
    if (k >= count)
        return;
    const float3 p = vload3(i, pos), ng = vload3(i, geo_n), n = vload3(i, shade_n);
    const float3 org = ray_origin(p, ng, eps);
    const int tri = n_frames > 0 ? texel_tri[i] : -1;
    __global const float *frame = frames + FRAME_FLOATS * max(tri, 0);
    const int footprint = tri >= 0 && frame[15] < 0.5f; // 0: UVs without area
    const float2 centre = footprint ? vload2(i, texel_centre) : (float2)(0.0f);
    float3 e = (float3)(0.0f);
    IrradianceVector v = {(float3)(0.0f), (float3)(0.0f), (float3)(0.0f)};
    float var_shadow = 0.0f; // of the visible fractions' estimates (luminance)
    uint rays = 0u; // shadow rays cast (rays_out: the report's count)
    for (int l = 0; l < n_lights; ++l) {
        __global const float *L = lights + 16 * l;
        const int kind = (int)L[0];
        const float3 rgb = (float3)(L[1], L[2], L[3]);
        const float3 lp = (float3)(L[4], L[5], L[6]), ld = (float3)(L[7], L[8], L[9]);
        float3 w; // towards the light
        float dist = TRACE_INF, falloff = 1.0f;
        if (kind == 0) {
            w = -ld;
        } else {
            const float3 to = lp - org;
            dist = length(to);
            if (!(dist > 0.0f))
                continue;
            w = to / dist;
            falloff = 1.0f / (dist * dist);
            if (L[12] > 0.0f && dist > L[12])
                continue; // past the light's range
            if (kind == 2) { // KHR_lights_punctual's angular attenuation
                const float scale = 1.0f / fmax(0.001f, L[10] - L[11]);
                const float a = clamp(dot(ld, -w) * scale - L[11] * scale, 0.0f, 1.0f);
                falloff *= a * a;
            }
        }
        const float cos_x = shading_cosine(n, ng, w);
        if (cos_x <= 0.0f || falloff <= 0.0f)
            continue;
        const int m = sm_index[l];
        const float sin_half = kind == 0 ? L[13] : 0.0f;
        // the light's own scrambles of the footprint's (0,2)-sequence and of the disc's points
        const uint sx = hash3(seed, i, 0x2C1B3C6Du + (uint)l);
        const uint sy = hash3(seed, i, 0x297A2D39u + (uint)l);
        const float2 shift = texel_shift(seed, i, 0x6A09E667u + (uint)l, 0x3C6EF372u + (uint)l);
        __global const float *F = footprint ? frame : 0;
        float visible = 1.0f;
        uint cast = 0u;
        if (shadows && m >= 0) {
            __global const float *sm_frame = sm_frames + 16 * m;
            __global const uint *sm_map = sm_depth + (size_t)m * sm_res * sm_res;
            if (shadow_samples > 1) // the disc's angular radius a from sin(a / 2)
                visible = map_fraction(sm_frame, sm_map, vload3(i, sm_pos), p, ng, sm_bias,
                                       sm_pcf, sin_half > 0.0f ? tan(2.0f * asin(sin_half))
                                       : 0.0f, L[14], F, centre, (uint)shadow_samples, sx,
                                       sy, shift, &cast);
            else
                visible = shadow_lookup(sm_frame, sm_map, vload3(i, sm_pos), ng, sm_bias,
                                        sm_pcf);
        } else if (shadows) {
            visible = shadow_samples > 1 && (footprint || sin_half > 0.0f)
                ? visible_fraction(nodes, tris, n_tris, CUTOUT_ARGS, p, ng, eps, kind, w, lp,
                                   sin_half, L[14] / fmax(cos_x, MIN_PROBE_COSINE), F, centre,
                                   (uint)shadow_samples, sx, sy, shift, &cast, &rays)
                : -1.0f;
            // one ray from the sample point: the light's only one, or where no point of the
            // footprint lies on its triangle
            if (visible < 0.0f) {
                ++rays;
                visible = trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, org, w, 0.0f,
                                        kind == 0 ? TRACE_INF : dist * (1.0f - 1e-5f),
                                        1).tri < 0 ? 1.0f : 0.0f;
            }
        }
        if (cast > 0u) { // a binomial fraction's variance: above the stratified one's
            const float y = luminance(rgb) * cos_x * falloff;
            var_shadow += y * y * visible * (1.0f - visible) / (float)cast;
        }
        if (visible > 0.0f) {
            const float3 y = rgb * (cos_x * falloff * visible);
            e += y;
            if (want_vec)
                vector_add(&v, y, shading_vector(n, ng, w) / cos_x);
        }
    }
    // Area lights: `samples` points of a Hammersley set over (which emitter by power, where on
    // it), shifted per texel, so that they stratify over the emitters and over each one's area;
    // each weighted against the gather's own samples of the emitters (the power heuristic for
    // mis_lights light samples against mis_dirs gather directions of the `mis_sampling`
    // estimator: the counts of the bake that set the weights, whatever this pass's own;
    // mis_dirs = 0: no MIS, the gather leaves emitters to these samples).
    const float2 shift = texel_shift(seed, i, 0x11C4751Du, 0x5A3B1E77u);
    const uint bit = pair_bit((uint)samples);
    float3 acc = (float3)(0.0f);
    IrradianceVector v_area = {(float3)(0.0f), (float3)(0.0f), (float3)(0.0f)};
    PairSums sums = {0.0f, 0u};
    for (uint q = 0u; n_emitters > 0 && samples > 0; ++q) {
        uint s0;
        const uint present = pair_members(q, bit, (uint)samples, &s0);
        if (!present)
            break;
        float lum[2] = {0.0f, 0.0f};
        for (uint h = 0u; h < present; ++h) {
            const uint s = s0 + (h << bit);
            const float2 u = hammersley(s, (uint)samples, shift);
            int lo = 0, hi = n_emitters - 1; // the emitter: binary search of the power CDF
            while (lo < hi) {
                const int mid = (lo + hi) / 2;
                if (cdf[mid] > u.x)
                    hi = mid;
                else
                    lo = mid + 1;
            }
            __global const float *E = emitters + 16 * lo;
            const float c0 = lo > 0 ? cdf[lo - 1] : 0.0f, p_pick = cdf[lo] - c0;
            if (!(p_pick > 0.0f))
                continue;
            // u.x's place inside the emitter's CDF interval: a second stratified number
            const float r1 = sqrt(VMIN(VMAX((u.x - c0) / p_pick, 0.0f), 1.0f)), r2 = u.y;
            const float3 a = (float3)(E[0], E[1], E[2]), b = (float3)(E[3], E[4], E[5]);
            const float3 c = (float3)(E[6], E[7], E[8]);
            const float3 y = a * (1.0f - r1) + b * (r1 * (1.0f - r2)) + c * (r1 * r2);
            const float3 face = face_normal(a, b, c), ny = face / sqrt(dot3(face, face));
            // The geometry term is taken from the surface point itself, not the offset ray
            // origin: from the origin, points on the texel's own plane would see
            // cos_x = eps/d > 0 and a 1/d^4 spike; from p they rightly give 0.
            const float3 to = y - p;
            const float d2 = dot3(to, to), d = sqrt(d2);
            if (!(d > 0.0f))
                continue;
            const float3 w = to / d;
            const float cos_x = shading_cosine(n, ng, w);
            float cos_y = -dot3(ny, w);
            if (E[13] > 0.5f)
                cos_y = cos_y < 0.0f ? -cos_y : cos_y;
            if (!(cos_x > 0.0f && cos_y > 0.0f))
                continue;
            const float3 so = y - org;
            const float sd = sqrt(dot3(so, so));
            rays += shadows ? 1u : 0u;
            if (shadows && trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, org, so / sd, 0.0f,
                                         sd * (1.0f - 1e-4f), 1).tri >= 0)
                continue;
            // pdf: p_pick / area on the emitter; E[14] = the same as a function of the point
            // alone (luminance x sides / total power), which the gather uses for its weights
            const float weight = mis_dirs > 0
                ? power_heuristic((float)mis_lights, E[14] * d2 / cos_y, (float)mis_dirs,
                                  gather_pdf(n, ng, w, mis_sampling))
                : 1.0f;
            const float3 sample = (float3)(E[9], E[10], E[11]) *
                                  (weight * cos_x * cos_y / d2 * E[12] / p_pick);
            acc += sample;
            if (want_vec)
                vector_add(&v_area, sample, shading_vector(n, ng, w) / cos_x);
            lum[h] = luminance(sample);
        }
        pair_add(&sums, present, lum[0], lum[1]);
    }
    if (samples > 0 && n_emitters > 0) {
        e += acc / (float)samples;
        v.x += v_area.x / (float)samples;
        v.y += v_area.y / (float)samples;
        v.z += v_area.z / (float)samples;
    }
    vstore3(e, k, e_out);
    if (want_vec)
        vector_store(&v, 1.0f, k, vec_out);
    var_out[k] = var_shadow +
                 (n_emitters > 0 ? pair_variance(sums.d2, sums.pairs, (uint)samples) : 0.0f);
    rays_out[k] = rays;
}
