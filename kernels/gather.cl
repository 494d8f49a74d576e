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
// Lit-surface samples (gi/bake/lit.py): besides its directions, a texel may draw m points of
// the directly lit surfaces, by power (lit_trace), and see each along a shadow ray. Both
// strategies estimate the same integral of B cos over the surfaces, so each sample counts with
// its power-heuristic weight against the other (Veach 1997): w_l for a lit sample, w_b for a
// direction that lands where lit samples go. A target t is a texel: a point uniform over its
// footprint on its triangle (footprint.cl; none where the point falls off the triangle), so
//   E = pi/N sum w_b,j B_j + 1/m sum_k w_l,k cos_k / p_l,k B_k,
//   p_l = P_t / A_t x d^2 / cos_y  (P_t: t's share of the lit power, A_t: the world area of its
//   whole square on that triangle's plane).
// The record keeps d^2 / cos of each direction's hit where a lit sample could have drawn the
// point (on the triangle its texel's footprint lies on, off the edges' inset), so that w_b is
// found in the bounce and the record does not depend on the lights: a bake with a moved light
// reuses it and draws only the lit samples anew (lit_trace keeps w_l cos / p_l).
// The record's geom: d^2 / cos at such hits, and at emitters' hits (negated where the point is
// an emitter's only, not one a lit sample could draw); 0 elsewhere.
// A target may also be a cell of the sky's openings (gi/bake/openings.py, the Openings struct):
// a point uniform over that cell of the scene box's face, B the sky's radiance that way, cos_y
// the face's; a miss weighs itself against them by the cell it leaves through (opening_pdf).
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
#include "footprint.cl"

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
                             __global const float *tri_emit, __global float *geom,
                             __global const int *winner, const int want_lit)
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
                // d^2 / cos at the hit: turns an area pdf into a solid-angle one
                const int emitter = want_geom && tri_emit[h.tri] > 0.0f;
                // where a lit sample could have put this point: its own texel, on the
                // triangle that texel's footprint lies on (winner), off its edges' inset
                const int lit = want_lit && out < GATHER_BLACK && winner[out] == h.tri &&
                                h.u >= FOOTPRINT_INSET && h.v >= FOOTPRINT_INSET &&
                                1.0f - h.u - h.v >= FOOTPRINT_INSET &&
                                out == hit_texel((uint)h.tri, (float2)(h.u, h.v), tri_uv,
                                                 width, height);
                if (emitter || lit) {
                    const float cos_y = fabs(dot(normalize(face), w));
                    const float d2c = cos_y > 0.0f ? h.t * h.t / cos_y : 0.0f;
                    g = lit ? d2c : -d2c;
                }
            }
        }
        const size_t slot = (size_t)(i - rec_first) * j_count + (j - j_first);
        record[slot] = out;
        if (g != 0.0f) // the host zeroed the rest
            geom[slot] = g;
    }
}

// First index of cdf[0 .. n-1] (non-decreasing, cdf[n-1] = 1) above u: a target drawn with
// probability cdf[t] - cdf[t-1].
inline uint cdf_search(__global const float *cdf, uint n, float u)
{
    uint lo = 0u, hi = n - 1u;
    while (lo < hi) {
        const uint mid = (lo + hi) >> 1;
        if (cdf[mid] <= u)
            lo = mid + 1u;
        else
            hi = mid;
    }
    return lo;
}

// The sky's openings (gi/bake/openings.py): cells of the scene box's faces, g x g a face, through
// which the survey's rays left for the sky. Face f = 2 axis + (1 at the upper bound); its cell
// (a, b) runs along the face's two other axes, in increasing order. Targets n_tex and up of a
// lit-surface sample are cells: target t is cell cell_of[t - n_tex], of area pdf cell_pdf.
typedef struct {
    float3 lo, hi;
    uint g, n_tex;
    __global const uint *cell_of;
    __global const float *cell_pdf; // P / A of each cell (g x g a face), 0: never drawn
} Openings;

inline Openings openings_unpack(__global const float *box, uint n_tex,
                                __global const uint *cell_of, __global const float *cell_pdf)
{
    Openings op = {load3(box, 0), load3(box, 1), (uint)box[6], n_tex, cell_of, cell_pdf};
    return op;
}

// The two axes a face of normal axis k runs along.
inline uint face_axis_a(uint k) { return k == 0u ? 1u : 0u; }
inline uint face_axis_b(uint k) { return k == 2u ? 1u : 2u; }

// The point of cell c at u in [0, 1)^2 of it.
inline float3 cell_point(const Openings *op, uint c, float2 u)
{
    const uint gg = op->g * op->g, f = c / gg, k = f >> 1, ia = (c % gg) / op->g;
    const uint ib = c % op->g, ka = face_axis_a(k), kb = face_axis_b(k);
    const float fa = ((float)ia + u.x) / (float)op->g, fb = ((float)ib + u.y) / (float)op->g;
    float q[3];
    q[k] = (f & 1u) ? axis3(op->hi, k) : axis3(op->lo, k);
    q[ka] = axis3(op->lo, ka) + fa * (axis3(op->hi, ka) - axis3(op->lo, ka));
    q[kb] = axis3(op->lo, kb) + fb * (axis3(op->hi, kb) - axis3(op->lo, kb));
    return (float3)(q[0], q[1], q[2]);
}

// Where a ray from o inside the box along w leaves it: the distance, the cell in *c and the
// cosine with that face's normal in *cos_f (0: it does not leave, o outside the box).
inline float box_exit(const Openings *op, float3 o, float3 w, uint *c, float *cos_f)
{
    float t = MAXFLOAT;
    uint k = 0u, upper = 0u;
    for (uint j = 0u; j < 3u; ++j) {
        const float wj = axis3(w, j);
        if (wj == 0.0f)
            continue;
        const float tj = ((wj > 0.0f ? axis3(op->hi, j) : axis3(op->lo, j)) - axis3(o, j)) / wj;
        if (tj < t) {
            t = tj;
            k = j;
            upper = wj > 0.0f ? 1u : 0u;
        }
    }
    *cos_f = 0.0f;
    if (!(t > 0.0f) || t == MAXFLOAT)
        return 0.0f;
    const float3 q = o + t * w;
    const uint ka = face_axis_a(k), kb = face_axis_b(k);
    const float fa = (axis3(q, ka) - axis3(op->lo, ka)) / (axis3(op->hi, ka) - axis3(op->lo, ka));
    const float fb = (axis3(q, kb) - axis3(op->lo, kb)) / (axis3(op->hi, kb) - axis3(op->lo, kb));
    const uint ia = (uint)clamp((int)(fa * (float)op->g), 0, (int)op->g - 1);
    const uint ib = (uint)clamp((int)(fb * (float)op->g), 0, (int)op->g - 1);
    *c = ((2u * k + upper) * op->g + ia) * op->g + ib;
    const float wk = axis3(w, k);
    *cos_f = wk < 0.0f ? -wk : wk;
    return t;
}

// The solid-angle pdf with which lit-surface samples draw direction w from o through the
// openings (0 where they do not).
inline float opening_pdf(const Openings *op, float3 o, float3 w)
{
    if (op->g == 0u)
        return 0.0f;
    uint c;
    float cos_f;
    const float t = box_exit(op, o, w, &c, &cos_f);
    return cos_f > 0.0f ? op->cell_pdf[c] * t * t / cos_f : 0.0f;
}

// Lit-surface sample s of texel i: its target t, drawn from cdf (stratified: u in [s, s+1) /
// lit_m, jittered), and a point uniform over t's footprint (frames: footprint.cl's
// rows, target_tri: t's triangle, target_texel: its atlas texel), eps off its surface along
// target_n, in *y; whether that point lies on the triangle. A cell's (t >= op->n_tex): a point
// uniform over it.
inline int lit_point(uint seed, uint i, uint s, uint lit_m, __global const float *cdf,
                     uint n_targets, __global const float *frames,
                     __global const int *target_tri, __global const uint *target_texel,
                     __global const float *target_n, int width, float eps,
                     const Openings *op, uint *t, float3 *y)
{
    // jittered within the stratum, each its own: one shift for all would draw the same place
    // of every stratum, and where the cdf's order repeats in space (an opening's rows of
    // cells) all of a texel's samples could fall where none is seen
    const float jitter = to_unit(hash3(seed, i, 0x7F4A7C15u + s));
    *t = cdf_search(cdf, n_targets, ((float)s + jitter) / (float)lit_m);
    const float2 o = (float2)(to_unit(hash3(seed, i, 0x3C6EF372u + 2u * s)),
                              to_unit(hash3(seed, i, 0x3C6EF373u + 2u * s))) - 0.5f;
    if (*t >= op->n_tex) {
        *y = cell_point(op, op->cell_of[*t - op->n_tex], o + 0.5f);
        return 1;
    }
    const uint texel = target_texel[*t];
    const float2 centre = (float2)((float)(texel % (uint)width) + 0.5f,
                                   (float)(texel / (uint)width) + 0.5f);
    const int on = footprint_point(frames + FRAME_FLOATS * target_tri[*t], centre, o, y);
    *y += load3(target_n, *t) * eps;
    return on;
}

// Lit-surface samples (file comment) of texels first .. first + count - 1, lit_m each
// (lit_point), each target's point seen along a shadow ray: row i - rec_first of lit_index
// holds the targets seen (GATHER_BLACK: occluded, facing away or off the triangle) and
// lit_weight their w_l cos / p_l; target_pdf[t] = P_t / A_t, target_sided[t]: seen from both
// sides.
RAY_KERNEL void lit_trace(__global const WideNode *nodes, __global const float4 *tris,
                          const int n_tris, CUTOUT_PARAMS, __global const float *pos,
                          __global const float *geo_n, __global const float *shade_n,
                          const uint first, const uint count, const uint rec_first,
                          const float eps, const uint n_dirs, const int sampling,
                          const uint seed, __global const float *cdf, const uint n_targets,
                          __global const float *frames, __global const int *target_tri,
                          __global const uint *target_texel, __global const float *target_n,
                          __global const uchar *target_sided, __global const float *target_pdf,
                          const int width, __global const float *box, const uint n_tex,
                          __global const uint *cell_of, __global const float *cell_pdf,
                          const uint lit_m, __global uint *lit_index, __global float *lit_weight)
{
    const uint i = first + get_global_id(0);
    if (i >= first + count)
        return;
    const Openings op = openings_unpack(box, n_tex, cell_of, cell_pdf);
    const size_t row = (size_t)(i - rec_first) * lit_m;
    const float3 p = load3(pos, i), ng = load3(geo_n, i), n = load3(shade_n, i);
    const float3 org = ray_origin(p, ng, eps);
    for (uint s = 0u; s < lit_m; ++s) {
        uint t;
        float3 y;
        const int on = lit_point(seed, i, s, lit_m, cdf, n_targets, frames, target_tri,
                                 target_texel, target_n, width, eps, &op, &t, &y);
        const float3 d = y - org;
        const float dist2 = dot3(d, d), dist = sqrt(dist2);
        const float3 w = d / dist;
        const float cos_x = shading_cosine(n, ng, w);
        const int sky = t >= op.n_tex;
        float cos_y;
        if (sky) { // the cell's face: the ray leaves the box there
            const uint k = (op.cell_of[t - op.n_tex] / (op.g * op.g)) >> 1;
            cos_y = axis3(w, k) < 0.0f ? -axis3(w, k) : axis3(w, k);
        } else {
            cos_y = -dot3(w, load3(target_n, t));
            cos_y = target_sided[t] ? fabs(cos_y) : cos_y;
        }
        uint out = GATHER_BLACK;
        float wt = 0.0f;
        if (on && cos_x > 0.0f && cos_y > 0.0f && dist > 0.0f &&
            // a surface: up to half the offset before the point (its own surface lies at
            // least eps / cos_y beyond it, a wall between it and the texel within a hair of
            // it); an opening: nothing at all in the way, to the sky
            trace_visible(nodes, tris, n_tris, CUTOUT_ARGS, org, w, 0.0f,
                          sky ? TRACE_INF : dist - 0.5f * eps, 1).tri < 0) {
            const float p_l = target_pdf[t] * dist2 / cos_y;
            wt = power_heuristic((float)lit_m, p_l, (float)n_dirs,
                                 gather_pdf(n, ng, w, sampling)) * cos_x / p_l;
            out = t;
        }
        lit_index[row + s] = out;
        lit_weight[row + s] = wt;
    }
}

// One gather sample's contribution to E: the radiance the record says direction j brings,
// divided by its pdf. Emitted light at the landing texel counts with its MIS weight against
// the direct pass's light samples (mis_lights of them against mis_dirs directions: the counts
// of the bake that set the weights; mis_lights < 0: emitters are left to the light samples).
// vw (0: not wanted): the sample's weight for the irradiance vector per unit of its E. lit_m
// lit-surface samples a texel, of area pdf lit_pdf over the atlas: B at the landing texel takes
// its MIS weight against them where *g > 0 (the file comment), and a miss its weight against
// their samples of the sky's openings (op; org: where the texel's rays leave from).
inline float3 gather_sample(uint r, uint j, const TexelFrame *frame, float3 n, float3 ng,
                            uint n_dirs, int sampling, __global const float *dirs,
                            const EnvParams *env, __global const float *env_map,
                            __global const float *radiosity, int mis_lights, int mis_dirs,
                            __global const float *g,
                            __global const float *emission, __global const float *emit_pdf,
                            uint lit_m, __global const float *lit_pdf, const Openings *op,
                            float3 org, float3 *vw)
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
    const int lit = lit_m > 0u && r != GATHER_MISS && *g > 0.0f && lit_pdf[r] > 0.0f;
    const int uniform = sampling == SAMPLING_UNIFORM;
    if (vw && !uniform)
        *vw = cosine_vector_weight(frame, j, n_dirs);
    if (!uniform && r != GATHER_MISS && !emits && !lit) // a hit needs no direction back
        return load3(radiosity, r) * M_PI_F;
    const float3 w = gather_direction(frame, j, n_dirs, sampling);
    const float cos_x = VMAX(dot3(n, w), 0.0f);
    const float scale = uniform ? 4.0f * M_PI_F * cos_x : M_PI_F; // 1 / pdf, times cos
    if (vw && uniform)
        *vw = cos_x > 0.0f ? w / cos_x : (float3)(0.0f);
    // the direction the ray took, and its pdf, as direct.cl and lit_trace weigh it
    const float3 wr = ray_direction(w, ng);
    const float pdf_b = gather_pdf(n, ng, wr, sampling);
    if (r == GATHER_MISS) {
        const float p_open = lit_m > 0u ? opening_pdf(op, org, wr) : 0.0f;
        return environment_radiance(env, env_map, wr) *
               (scale * (p_open > 0.0f ? power_heuristic((float)n_dirs, pdf_b, (float)lit_m,
                                                         p_open)
                                       : 1.0f));
    }
    float3 radiance = load3(radiosity, r);
    if (lit)
        radiance *= power_heuristic((float)n_dirs, pdf_b, (float)lit_m, lit_pdf[r] * *g);
    if (emits)
        radiance += load3(emission, r) * power_heuristic((float)mis_dirs, pdf_b,
                                                         (float)mis_lights,
                                                         emit_pdf[r] * fabs(*g));
    return radiance * scale;
}

// radiosity: B = rho E / pi over the whole atlas (W x H x 3, gutters dilated); sampling: a
// SAMPLING_ mode (sampling.cl); SAMPLING_GLOBAL reads its directions from dirs (3 floats
// each; unused otherwise).
// mis_lights >= 0: geom (d^2 / cos at each hit, from gather_trace), emission (Le, W x H x 3)
// and emit_pdf (a light sample's area pdf there, W x H) give the emitted light its MIS weight.
// lit_m > 0: lit_m lit-surface samples a texel (lit_index, lit_weight: lit_trace's), their
// targets at target_texel (atlas), of area pdf lit_pdf over the atlas; for the vector their
// points again (lit_point: cdf, frames, target_tri, target_n, eps).
// Variance: of the stratified mean, by pairs of samples (sampling.cl), the two strategies'
// added (independent). want_vec: also the gather's irradiance vector (file comment), 9 floats
// a texel (x, y, z, each rgb) in vec_out; pos: the texels' points (for lit samples' w).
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
                   __global float *vec_out, __global const float *pos,
                   __global const float *lit_pdf, const uint lit_m,
                   __global const uint *lit_index, __global const float *lit_weight,
                   __global const uint *target_texel, __global const float *cdf,
                   const uint n_targets, __global const float *frames,
                   __global const int *target_tri, __global const float *target_n,
                   const int width, const float eps, __global const float *box,
                   const uint n_tex, __global const uint *cell_of,
                   __global const float *cell_pdf)
{
    const uint k = get_global_id(0), i = first + k; // record, e_direct and outputs at row k
    if (k >= count)
        return;
    const EnvParams env = env_unpack(env_params);
    const float3 n = load3(shade_n, i), ng = load3(geo_n, i);
    const TexelFrame frame = texel_frame(seed, i, n);
    const Openings op = openings_unpack(box, n_tex, cell_of, cell_pdf);
    const float3 org = lit_m > 0u ? ray_origin(load3(pos, i), ng, eps) : (float3)(0.0f);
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
                                           emission, emit_pdf, lit_m, lit_pdf, &op, org,
                                           want_vec ? &vw : 0);
            acc += y;
            if (want_vec)
                vector_add(&v, y, vw);
            l[h] = luminance(y);
        }
        pair_add(&sums, present, l[0], l[1]);
    }
    // the lit-surface samples: strata k and k + 1 (adjacent in the power cdf) as pairs
    float3 acc_l = (float3)(0.0f);
    IrradianceVector v_l = {(float3)(0.0f), (float3)(0.0f), (float3)(0.0f)};
    PairSums sums_l = {0.0f, 0u};
    for (uint s0 = 0u; s0 < lit_m; s0 += 2u) {
        const uint present = lit_m - s0 >= 2u ? 2u : 1u;
        float l[2] = {0.0f, 0.0f};
        for (uint h = 0u; h < present; ++h) {
            const size_t slot = (size_t)k * lit_m + s0 + h;
            const uint t = lit_index[slot];
            if (t == GATHER_BLACK || (t >= n_tex && env.kind == 0))
                continue;
            // the point again where its direction matters: the sky's radiance, and V
            float3 w = (float3)(0.0f);
            if (t >= n_tex || want_vec) {
                uint t2;
                float3 y_t;
                lit_point(seed, i, s0 + h, lit_m, cdf, n_targets, frames, target_tri,
                          target_texel, target_n, width, eps, &op, &t2, &y_t);
                w = normalize(y_t - org);
            }
            const float3 y = (t >= n_tex ? environment_radiance(&env, env_map, w)
                                         : load3(radiosity, target_texel[t])) *
                             lit_weight[slot];
            acc_l += y;
            l[h] = luminance(y);
            if (want_vec) { // E's weight is shading_cosine: V's, shading_vector (sampling.cl)
                const float c = shading_cosine(n, ng, w);
                if (c > 0.0f)
                    vector_add(&v_l, y, shading_vector(n, ng, w) / c);
            }
        }
        pair_add(&sums_l, present, l[0], l[1]);
    }
    const float m = lit_m > 0u ? (float)lit_m : 1.0f;
    vstore3(vload3(k, e_direct) + acc / (float)n_dirs + acc_l / m, k, e_out);
    var_out[k] = pair_variance(sums.d2, sums.pairs, n_dirs) +
                 pair_variance(sums_l.d2, sums_l.pairs, lit_m);
    if (want_vec) {
        const float a = 1.0f / (float)n_dirs, b = 1.0f / m;
        const IrradianceVector both = {v.x * a + v_l.x * b, v.y * a + v_l.y * b,
                                       v.z * a + v_l.z * b};
        vector_store(&both, 1.0f, k, vec_out);
    }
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
