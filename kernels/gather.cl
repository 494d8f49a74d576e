// The Monte Carlo gather (paper §6.4, eq. 11), traced once and bounced many times.
// Host twin: gi/bake/gather.py.
//
// gather_trace: for each texel, n directions over the hemisphere (cosine-weighted, or uniform
// over the sphere as the paper's eq. 11 has it), stratified (a Hammersley set) and decorrelated
// between texels (a per-texel shift from a hash of the seed); each ray's landing place is
// recorded: the atlas texel it hits, GATHER_MISS (the environment) or GATHER_BLACK (the back of
// a one-sided surface, or a direction below the horizon, which carries nothing).
// gather_bounce: E(x) = E_direct(x) + estimate over the record of the radiance each ray brings:
//   cosine:  E = pi/N sum L_j                      (pdf cos/pi)
//   uniform: E = 4 pi/N sum L_j max(n . w_j, 0)   (eq. 11: pdf 1/4pi)
//   global:  E = 2 pi/N sum L_j max(n . w_j, 0)   (peel.cl's global directions d_j, w_j = +-d_j
//            on the surface's side: uniform over its hemisphere, pdf 1/2pi)
// where L_j is the environment for a miss and B = rho E_prev / pi at the hit texel, plus the
// hit's own emission Le weighted by multiple importance sampling against direct.cl's light
// samples of the emitters (the power heuristic; the record keeps d^2 / cos at each hit so that
// the weight needs no new ray), or none where the direct pass alone counts emitters.
// Directional lightmaps (want_vec) also get the irradiance vector V = integral L w dw (Arvo's,
// world axes, per colour), which gi.sh.lightmap turns into the L1 SH of the incident radiance:
//   cosine:  V = pi/N sum L_j (n + tbar_j t_j)   (t_j: w_j's unit part across n; tbar_j: the
//            mean tan(theta) of w_j's stratum, sampling.cl's cosine_stratum_tan: the plain
//            tan(theta_j) weight has infinite variance at the horizon)
//   uniform: V = 4 pi/N sum L_j w_j,  global: V = 2 pi/N sum L_j w_j  (n . w_j > 0)
// Its component along n is E's gather itself, sample by sample.
// Directions are regenerated from (seed, texel, j), so the record holds 4 bytes a ray.
// A direction in the shading normal's hemisphere that dips below the triangle's own plane
// (interpolated normals on a faceted mesh) would run into the surface it starts on; it is
// mirrored about that plane (keeping its weight) instead of coming back black.

#define TRACE_NO_KERNELS
#include "trace.cl"
#include "sampling.cl"
#include "geometry.cl"
#include "color.cl"
#include "environment.cl"
#include "gather_record.cl"

// What a texel's directions share: its Hammersley shift and its tangent frame.
typedef struct {
    float2 shift;
    float3 t, b, n;
} TexelFrame;

inline TexelFrame texel_frame(uint seed, uint i, float3 n)
{
    TexelFrame f;
    f.shift = texel_shift(seed, i, 0xA5115EEDu, 0x0B5E55EDu);
    f.n = n;
    onb(n, &f.t, &f.b);
    return f;
}

// Cosine direction j's weight for V, per unit of its weight for E: n + tbar t (file comment).
inline float3 cosine_vector_weight(const TexelFrame *f, uint j, uint n_dirs)
{
    const float2 u = hammersley(j, n_dirs, f->shift);
    float c;
    const float s = sincos_turn(u.y, &c);
    return f->n + cosine_stratum_tan(u.x, n_dirs) * (c * f->t + s * f->b);
}

// Direction j of n_dirs (SAMPLING_COSINE or SAMPLING_UNIFORM).
inline float3 gather_direction(const TexelFrame *f, uint j, uint n_dirs, int sampling)
{
    const float2 u = hammersley(j, n_dirs, f->shift);
    return sampling == SAMPLING_UNIFORM ? sphere_direction(u)
                                        : cosine_direction(u, f->t, f->b, f->n);
}

// The direction a ray actually takes: w, mirrored above the triangle's plane (normal ng).
inline float3 ray_direction(float3 w, float3 ng)
{
    const float d = dot3(w, ng);
    return d < 0.0f ? w - 2.0f * d * ng : w;
}

// tri_uv: the layout's triangles' lightmap UVs in texels (6 floats each; the BVH numbers the
// triangles as the layout does); two_sided: 1 where the material is double-sided.
// Texels first .. first + count - 1, directions j_first .. j_first + j_count - 1 of n_dirs (a
// work unit: atlas tile x direction batch); record row i - rec_first holds j_count entries.
RAY_KERNEL void gather_trace(__global const WideNode *nodes, __global const float4 *tris,
                             const int n_tris, CUTOUT_PARAMS, __global const float *tri_uv,
                             __global const uchar *two_sided,
                             __global const float *pos, __global const float *geo_n,
                             __global const float *shade_n, const uint first, const uint count,
                             const uint rec_first, const uint j_first, const uint j_count,
                             const float eps, const uint n_dirs, const int sampling,
                             const uint seed, __global const uchar *valid, const int width,
                             const int height, __global uint *record, const int want_geom,
                             __global const float *tri_emit, __global float *geom)
{
    const uint i = first + get_global_id(0);
    if (i >= first + count)
        return;
    const float3 p = load3(pos, i), ng = load3(geo_n, i), n = load3(shade_n, i);
    const float3 org = ray_origin(p, ng, eps);
    const TexelFrame frame = texel_frame(seed, i, n);
    for (uint j = j_first; j < j_first + j_count; ++j) {
        const float3 ws = gather_direction(&frame, j, n_dirs, sampling);
        const float3 w = ray_direction(ws, ng);
        uint out = GATHER_BLACK;
        float g = 0.0f;
        if (dot3(ws, n) > 0.0f) {
            const Hit h = trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, org, w, 0.0f,
                                        TRACE_INF, 0);
            if (h.tri < 0) {
                out = GATHER_MISS;
            } else {
                const float4 a = tris[3 * h.tri], b = tris[3 * h.tri + 1], c = tris[3 * h.tri + 2];
                const float3 face = face_normal(a.xyz, b.xyz, c.xyz);
                out = landing_texel(face, (uint)h.tri, (float2)(h.u, h.v), w, tri_uv,
                                    two_sided, valid, width, height);
                // d^2 / cos at an emitter's hit: turns its area pdf into a solid-angle one
                if (want_geom && tri_emit[h.tri] > 0.0f) {
                    const float cos_y = fabs(dot(normalize(face), w));
                    g = cos_y > 0.0f ? h.t * h.t / cos_y : 0.0f;
                }
            }
        }
        const size_t slot = (size_t)(i - rec_first) * j_count + (j - j_first);
        record[slot] = out;
        if (g > 0.0f) // the host zeroed the rest: only emitters' entries matter
            geom[slot] = g;
    }
}

// One gather sample's contribution to E: the radiance the record says direction j brings,
// divided by its pdf. Emitted light at the landing texel counts with its MIS weight against
// the direct pass's light samples (mis_lights of them against mis_dirs directions: the counts
// of the bake that set the weights; mis_lights < 0: emitters are left to the light samples).
// vw (0: not wanted): the sample's weight for the irradiance vector per unit of its E.
inline float3 gather_sample(uint r, uint j, const TexelFrame *frame, float3 n, float3 ng,
                            uint n_dirs, int sampling, __global const float *dirs,
                            const EnvParams *env, __global const float *env_map,
                            __global const float *radiosity, int mis_lights, int mis_dirs,
                            __global const float *g,
                            __global const float *emission, __global const float *emit_pdf,
                            float3 *vw)
{
    if (sampling == SAMPLING_GLOBAL) {
        const float3 d = load3(dirs, j), w = dot3(ng, d) >= 0.0f ? d : -d;
        const float3 radiance = (r == GATHER_MISS) ? environment_radiance(env, env_map, w)
                                                   : load3(radiosity, r);
        const float cos_x = VMAX(dot3(n, w), 0.0f);
        if (vw)
            *vw = cos_x > 0.0f ? w / cos_x : (float3)(0.0f);
        return radiance * (2.0f * M_PI_F * cos_x);
    }
    if (r == GATHER_MISS && env->kind == 0) // no environment: a miss brings nothing
        return (float3)(0.0f);
    const int emits = mis_lights >= 0 && r != GATHER_MISS && emit_pdf[r] > 0.0f;
    const int uniform = sampling == SAMPLING_UNIFORM;
    if (vw && !uniform)
        *vw = cosine_vector_weight(frame, j, n_dirs);
    if (!uniform && r != GATHER_MISS && !emits) // a hit needs no direction back
        return load3(radiosity, r) * M_PI_F;
    const float3 w = gather_direction(frame, j, n_dirs, sampling);
    const float cos_x = VMAX(dot3(n, w), 0.0f);
    const float scale = uniform ? 4.0f * M_PI_F * cos_x : M_PI_F; // 1 / pdf, times cos
    if (vw && uniform)
        *vw = cos_x > 0.0f ? w / cos_x : (float3)(0.0f);
    if (r == GATHER_MISS)
        return environment_radiance(env, env_map, ray_direction(w, ng)) * scale;
    float3 radiance = load3(radiosity, r);
    if (emits) { // the pdf of the direction the ray took, as direct.cl weighs it
        const float pdf_b = gather_pdf(n, ng, ray_direction(w, ng), sampling);
        radiance += load3(emission, r) *
                    power_heuristic((float)mis_dirs, pdf_b, (float)mis_lights, emit_pdf[r] * *g);
    }
    return radiance * scale;
}

// radiosity: B = rho E / pi over the whole atlas (W x H x 3, gutters dilated); sampling: a
// SAMPLING_ mode (sampling.cl); SAMPLING_GLOBAL reads its directions from dirs (3 floats
// each; unused otherwise).
// mis_lights >= 0: geom (d^2 / cos at each hit, from gather_trace), emission (Le, W x H x 3)
// and emit_pdf (a light sample's area pdf there, W x H) give the emitted light its MIS weight.
// Variance: of the stratified mean, by pairs of samples (sampling.cl). want_vec: also the
// gather's irradiance vector (file comment), 9 floats a texel (x, y, z, each rgb) in vec_out.
// vec_type_hint, as RAY_KERNEL (trace.cl): vectorised across work-items by Intel's CPU
// runtime, its loads from the record made it 2-3x slower than one work-item's float3s.
__kernel __attribute__((vec_type_hint(float3)))
void gather_bounce(__global const uint *record, __global const float *shade_n,
                   __global const float *geo_n, const uint first,
                   const uint count, const uint n_dirs, const int sampling,
                   const uint seed, __global const float *dirs,
                   __global const float *env_params,
                   __global const float *env_map, __global const float *radiosity,
                   __global const float *e_direct, const int mis_lights,
                   const int mis_dirs,
                   __global const float *geom, __global const float *emission,
                   __global const float *emit_pdf, __global float *e_out,
                   __global float *var_out, const int want_vec,
                   __global float *vec_out)
{
    const uint k = get_global_id(0), i = first + k; // record, e_direct and outputs at row k
    if (k >= count)
        return;
    const EnvParams env = env_unpack(env_params);
    const float3 n = load3(shade_n, i), ng = load3(geo_n, i);
    const TexelFrame frame = texel_frame(seed, i, n);
    const uint bit = pair_bit(n_dirs);
    float3 acc = (float3)(0.0f);
    IrradianceVector v = {(float3)(0.0f), (float3)(0.0f), (float3)(0.0f)};
    float3 vw = (float3)(0.0f);
    PairSums sums = {0.0f, 0u};
    for (uint q = 0u;; ++q) {
        uint j0;
        const uint present = pair_members(q, bit, n_dirs, &j0);
        if (!present)
            break;
        float l[2] = {0.0f, 0.0f};
        for (uint h = 0u; h < present; ++h) {
            const uint j = j0 + (h << bit);
            const size_t slot = (size_t)k * n_dirs + j;
            const uint r = record[slot];
            if (r == GATHER_BLACK)
                continue;
            const float3 y = gather_sample(r, j, &frame, n, ng, n_dirs, sampling, dirs, &env,
                                           env_map, radiosity, mis_lights, mis_dirs, geom + slot,
                                           emission, emit_pdf, want_vec ? &vw : 0);
            acc += y;
            if (want_vec)
                vector_add(&v, y, vw);
            l[h] = luminance(y);
        }
        pair_add(&sums, present, l[0], l[1]);
    }
    vstore3(vload3(k, e_direct) + acc / (float)n_dirs, k, e_out);
    var_out[k] = pair_variance(sums.d2, sums.pairs, n_dirs);
    if (want_vec)
        vector_store(&v, 1.0f / (float)n_dirs, k, vec_out);
}

// The rays gather_trace casts for every `stride`-th texel (origins and directions, n_dirs
// each), for benchmarks that trace the very same rays with another ray tracer.
__kernel void gather_rays(__global const float *pos, __global const float *geo_n,
                          __global const float *shade_n, const uint stride, const float eps,
                          const uint n_dirs, const int sampling, const uint seed,
                          const uint total, __global float *org_out, __global float *dir_out)
{
    const uint k = get_global_id(0), i = (k / n_dirs) * stride, j = k % n_dirs;
    if (k >= total)
        return;
    const float3 ng = vload3(i, geo_n), n = vload3(i, shade_n);
    vstore3(ray_origin(vload3(i, pos), ng, eps), k, org_out);
    const TexelFrame frame = texel_frame(seed, i, n);
    vstore3(ray_direction(gather_direction(&frame, j, n_dirs, sampling), ng), k, dir_out);
}
