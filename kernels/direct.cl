// Direct light per texel (paper §6.2, by shadow rays or a shadow map): the sun and other
// directional lights, point and spot lights (inverse square, the KHR_lights_punctual spot
// falloff), and emissive triangles as area lights sampled by power (next-event estimation),
// stratified, and weighted against the gather's samples by multiple importance sampling.
// Host twin: gi/bake/direct.py.
// The environment's direct light comes through the gather's misses (gather.cl). With
// shadows = 0 (the plan proved nothing can occlude) no shadow ray is cast. A directional light
// with a shadow map (sm_index[l] >= 0; shadow_map.cl) looks it up instead of casting a ray, at
// sm_pos: the texel's sample point drawn a little into its own triangle (gi.trace.shadow_map).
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

// lights: 16 floats each: kind (0 directional, 1 point, 2 spot), rgb = colour x intensity,
// position, direction (the way light travels), cos inner, cos outer, range (<= 0: none).
// emitters: 16 floats each: v0, v1, v2, Le rgb, area, two-sided flag, area pdf of a light
// sample (luminance x sides / total power); cdf: their power CDF.
// Per texel out: E (rgb) and the variance of its area-light estimate (luminance), at k = i - first
// (a work unit computes texels first .. first + count - 1; random numbers hash the texel's i).
__kernel void direct_light(__global const WideNode *nodes, __global const float4 *tris,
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
                           const int mis_sampling,
                           const uint seed, __global float *e_out, __global float *var_out)
{
    const uint k = get_global_id(0), i = first + k; // texels first .. first + count - 1
    if (k >= count)
        return;
    const float3 p = vload3(i, pos), ng = vload3(i, geo_n), n = vload3(i, shade_n);
    const float3 org = ray_origin(p, ng, eps);
    float3 e = (float3)(0.0f);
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
        if (shadows && m >= 0)
            e += rgb * (cos_x * falloff *
                        shadow_lookup(sm_frames + 16 * m, sm_depth + (size_t)m * sm_res * sm_res,
                                      vload3(i, sm_pos), ng, sm_bias, sm_pcf));
        else if (!shadows || trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, org, w, 0.0f,
                                           kind == 0 ? TRACE_INF : dist * (1.0f - 1e-5f),
                                           1).tri < 0)
            e += rgb * (cos_x * falloff);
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
            lum[h] = luminance(sample);
        }
        pair_add(&sums, present, lum[0], lum[1]);
    }
    if (samples > 0 && n_emitters > 0)
        e += acc / (float)samples;
    vstore3(e, k, e_out);
    var_out[k] = n_emitters > 0 ? pair_variance(sums.d2, sums.pairs, (uint)samples) : 0.0f;
}
