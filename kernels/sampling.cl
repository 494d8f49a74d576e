// Random numbers and directions for the bake, all deterministic functions of (seed, texel,
// sample) so the same settings give the same lightmap bit for bit on a device.

#include "inline_math.cl"

// PCG hash (Jarzynski and Olano 2020, "Hash functions for GPU rendering").
inline uint pcg_hash(uint v)
{
    const uint state = v * 747796405u + 2891336453u;
    const uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

inline uint hash3(uint a, uint b, uint c)
{
    return pcg_hash(a ^ pcg_hash(b ^ pcg_hash(c)));
}

// uniform float in [0, 1) from the top 24 bits
inline float to_unit(uint h)
{
    return (float)(h >> 8) * (1.0f / 16777216.0f);
}

inline uint reverse_bits(uint i)
{
    i = (i << 16) | (i >> 16);
    i = ((i & 0x55555555u) << 1) | ((i & 0xAAAAAAAAu) >> 1);
    i = ((i & 0x33333333u) << 2) | ((i & 0xCCCCCCCCu) >> 2);
    i = ((i & 0x0F0F0F0Fu) << 4) | ((i & 0xF0F0F0F0u) >> 4);
    return ((i & 0x00FF00FFu) << 8) | ((i & 0xFF00FF00u) >> 8);
}

inline float radical_inverse2(uint i)
{
    return to_unit(reverse_bits(i));
}

// Point j of the (0,2)-sequence in base 2: van der Corput's radical inverse and Sobol's second
// dimension. Every first 2^k points (every aligned block of them) fall one to each elementary
// interval of area 2^-k, so that a prefix of 4 is already a 2 x 2 stratification, 16 a 4 x 4.
// `scramble`: random digit scrambling (an XOR of the bits), which keeps that, per texel.
inline float2 sobol02(uint j, uint2 scramble)
{
    uint s = 0u;
    for (uint v = 0x80000000u, i = j; i; i >>= 1u, v ^= v >> 1u)
        if (i & 1u)
            s ^= v;
    return (float2)(to_unit(reverse_bits(j) ^ scramble.x), to_unit(s ^ scramble.y));
}

// Point j of Roberts' R2 sequence (the plastic number's Kronecker lattice), shifted: low
// discrepancy for every prefix, and built unlike sobol02, so that a sample's two pairs of
// numbers drawn from the two are not aligned with each other.
inline float2 r2_point(uint j, float2 shift)
{
    const float2 p = shift + (float)j * (float2)(0.75487766625f, 0.56984029100f);
    return p - floor(p);
}

// The gather's sampling modes (gi/bake/gather.py's ESTIMATORS and GLOBAL_DIRECTIONS):
// cosine-weighted over the hemisphere, uniform over the sphere (the paper's eq. 11), or the
// global directions that depth separation shares between all texels (peel.cl).
#define SAMPLING_COSINE 0
#define SAMPLING_UNIFORM 1
#define SAMPLING_GLOBAL 2

// A texel's Cranley-Patterson shift of its Hammersley set: two hashes of (seed, texel), one per
// salt; each pass has salts of its own, so that its samples are decorrelated from the others'.
inline float2 texel_shift(uint seed, uint i, uint salt_x, uint salt_y)
{
    return (float2)(to_unit(hash3(seed, i, salt_x)), to_unit(hash3(seed, i, salt_y)));
}

// Point j of an n-point Hammersley set, shifted by a per-texel offset (Cranley-Patterson
// rotation): stratified within a texel, decorrelated between texels.
inline float2 hammersley(uint j, uint n, float2 shift)
{
    const float2 p = (float2)(((float)j + 0.5f) / (float)n, radical_inverse2(j)) + shift;
    return p - (float2)(p.x >= 1.0f ? 1.0f : 0.0f, p.y >= 1.0f ? 1.0f : 0.0f); // p in [0, 2)
}

// Orthonormal basis around unit n (Duff et al. 2017, "Building an orthonormal basis, revisited").
inline void onb(float3 n, float3 *t, float3 *b)
{
    const float s = copysign(1.0f, n.z);
    const float a = -1.0f / (s + n.z);
    const float c = n.x * n.y * a;
    *t = (float3)(1.0f + s * n.x * n.x * a, s * c, -s * n.x);
    *b = (float3)(c, s + n.y * n.y * a, -n.y);
}

// sin(2 pi u), and cos(2 pi u) in *c, for u in [0, 1]: reduced to the nearest quarter turn k
// (u - k/4 is exact) and x = 2 pi (u - k/4) in [-pi/4, pi/4], where the Taylor series to x^9
// and x^10 leave at most 1.8e-9 and 1.1e-10: the error is float32 rounding, a few ulp.
// PoCL's sincos (its argument reduction for any angle) cost as much as a ray's whole trace.
inline float sincos_turn(float u, float *c)
{
    const int k = (int)(u * 4.0f + 0.5f);
    const float x = (u - (float)k * 0.25f) * (2.0f * M_PI_F), x2 = x * x;
    const float s = x * (1.0f + x2 * (-1.66666667e-1f + x2 * (8.33333333e-3f +
                    x2 * (-1.98412698e-4f + x2 * 2.75573192e-6f))));
    const float co = 1.0f + x2 * (-0.5f + x2 * (4.16666667e-2f + x2 * (-1.38888889e-3f +
                     x2 * (2.48015873e-5f + x2 * -2.75573192e-7f))));
    // sin and cos of k pi/2 + x, without a branch
    *c = ((k & 1) ? s : co) * (((k + 1) & 2) ? -1.0f : 1.0f);
    return ((k & 1) ? co : s) * ((k & 2) ? -1.0f : 1.0f);
}

// Cosine-weighted hemisphere direction around n, with (t, b, n) an orthonormal basis
// (pdf cos/pi). The result is unit to float32 rounding: no normalize needed.
inline float3 cosine_direction(float2 u, float3 t, float3 b, float3 n)
{
    const float r = sqrt(u.x);
    const float z = sqrt(VMAX(1.0f - u.x, 0.0f));
    float c;
    const float sn = sincos_turn(u.y, &c);
    return (r * c) * t + (r * sn) * b + z * n;
}

// The mean of tan(theta) over the stratum of cosine_direction's u.x that holds u (n strata of
// width 1/n, one sample each): sin^2 theta = u, so tan theta = sqrt(u / (1 - u)), whose integral
// is F(u) = asin(sqrt u) - sqrt(u (1 - u)); the stratum [a, b] averages n (F(b) - F(a)), both
// differences written without cancellation. A cosine-weighted sample's weight for a tangential
// quantity is tan(theta), unbounded at the horizon (infinite variance): the stratum's mean is
// bounded (2 sqrt n at most) and exact wherever the radiance is constant over the stratum.
inline float cosine_stratum_tan(float u, uint n)
{
    const float fn = (float)n;
    const float k = VMIN(floor(u * fn), fn - 1.0f);
    const float a = k / fn, b = (k + 1.0f) / fn, ra = sqrt(a * (1.0f - a));
    const float rb = sqrt(VMAX(b * (1.0f - b), 0.0f));
    const float arc = asin(VMIN(sqrt(b) * sqrt(1.0f - a) - sqrt(a) * sqrt(VMAX(1.0f - b, 0.0f)),
                                1.0f));
    const float chord = ra + rb > 0.0f ? (b - a) * (1.0f - a - b) / (ra + rb) : 0.0f;
    return fn * (arc - chord);
}

// Direction toward a disc light, uniform in solid angle over the cone of half-angle a about
// unit c (pbrt-v4's SampleUniformCone). 1 - cos(theta) = 2 sin^2(theta / 2) is uniform in
// [0, 1 - cos a], so s = sin(theta / 2) = sin(a / 2) sqrt(u.x) (`sin_half` = sin(a / 2)): the
// sun's 0.27 degree cone, where cos(theta) is 1 - 1e-5, keeps its float32 precision.
inline float3 cone_direction(float2 u, float3 c, float sin_half)
{
    const float s = sin_half * sqrt(u.x), s2 = s * s;
    const float cos_t = 1.0f - 2.0f * s2, sin_t = 2.0f * s * sqrt(VMAX(1.0f - s2, 0.0f));
    float co;
    const float sn = sincos_turn(u.y, &co);
    float3 t, b;
    onb(c, &t, &b);
    return cos_t * c + sin_t * (co * t + sn * b);
}

// Uniform sphere direction (pdf 1/4pi): the paper's eq. 11 sampling.
inline float3 sphere_direction(float2 u)
{
    const float z = 1.0f - 2.0f * u.x, r = sqrt(VMAX(1.0f - z * z, 0.0f));
    float c;
    const float sn = sincos_turn(u.y, &c);
    return (float3)(r * c, r * sn, z);
}

// Variance of a stratified mean. The n points (j + 1/2)/n, RI(j) of a Hammersley set fall one
// to each elementary interval of area 1/n; points j and j ^ (1 << b), with b = pair_bit(n),
// share a near-square one of area 2/n. So the mean is also a stratified estimate with n/2
// strata of 2 points each, whose variance, (1/n^2) x the sum over pairs of (y_j - y_partner)^2,
// estimates without bias an upper bound of the error: exact for independent samples, above the
// finer net the set really is (by 1.5-3x in sigma on the Cornell box; gi.bake.calibrate
// measures that ratio). Loops visit the points by pairs: pair p's first index is p with a 0
// inserted at bit b; its partner (bit b set) may lie past n, and then the point is alone and
// counts only in the mean.
inline uint pair_bit(uint n)
{
    const uint m = n > 1u ? 31u - clz(n) : 0u; // floor(log2 n)
    return m >= 1u ? (m - 1u) / 2u : 0u;
}

inline uint pair_first(uint p, uint b)
{
    return ((p >> b) << (b + 1u)) | (p & ((1u << b) - 1u));
}

// Pair q of n points: its first index in *j0, and how many of its two points exist (0: q is
// past the last pair, which ends the loop over pairs).
inline uint pair_members(uint q, uint b, uint n, uint *j0)
{
    *j0 = pair_first(q, b);
    if (*j0 >= n)
        return 0u;
    return *j0 + (1u << b) < n ? 2u : 1u;
}

// The squared differences of the pairs seen so far (a point alone adds nothing).
typedef struct {
    float d2;
    uint pairs;
} PairSums;

inline void pair_add(PairSums *s, uint present, float l0, float l1)
{
    if (present == 2u) {
        s->d2 += (l0 - l1) * (l0 - l1);
        ++s->pairs;
    }
}

// Var(mean of n samples) from the sum d2 of squared pair differences over `pairs` pairs,
// scaled from the pairs seen to all n points.
inline float pair_variance(float d2, uint pairs, uint n)
{
    return pairs > 0u ? d2 / (2.0f * (float)pairs) / (float)n : 0.0f;
}

// Light arriving along w (unit, leaving the surface) at a point of shading normal n on a
// triangle of normal ng is weighted by the cosine with n, plus that of w's mirror image below
// the triangle's plane: a gather direction there is folded onto w (gather.cl, ray_direction),
// so with interpolated normals on a faceted mesh both count w. Directions below the plane see
// the surface's own back: 0. On a flat surface (n = ng) it is plain max(n . w, 0). Light
// samples and the gather weight by this one function, so that both estimate the same
// integral and their MIS weights sum to one (docs/conventions.md).
inline float shading_cosine(float3 n, float3 ng, float3 w)
{
    const float d = dot3(w, ng);
    if (!(d > 0.0f))
        return 0.0f;
    return VMAX(dot3(n, w), 0.0f) + VMAX(dot3(n, w - 2.0f * d * ng), 0.0f);
}

// The irradiance vector's twin of shading_cosine: light arriving along w counts as coming
// from w and from its mirror image w', each where it lies in n's hemisphere, so that its
// component along n is shading_cosine (directional lightmaps: gather.cl, direct.cl).
inline float3 shading_vector(float3 n, float3 ng, float3 w)
{
    const float d = dot3(w, ng);
    if (!(d > 0.0f))
        return (float3)(0.0f);
    const float3 m = w - 2.0f * d * ng;
    return (dot3(n, w) > 0.0f ? w : (float3)(0.0f)) + (dot3(n, m) > 0.0f ? m : (float3)(0.0f));
}

// Per colour, the x, y and z components of an irradiance vector V (directional lightmaps).
typedef struct {
    float3 x, y, z;
} IrradianceVector;

// V += rgb along d.
inline void vector_add(IrradianceVector *v, float3 rgb, float3 d)
{
    v->x += rgb * d.x;
    v->y += rgb * d.y;
    v->z += rgb * d.z;
}

// scale V into row k of out (9 floats a row: x, y, z, each rgb).
inline void vector_store(const IrradianceVector *v, float scale, uint k, __global float *out)
{
    vstore3(v->x * scale, 3 * k, out);
    vstore3(v->y * scale, 3 * k + 1, out);
    vstore3(v->z * scale, 3 * k + 2, out);
}

// The gather's pdf of sending a ray along w (after the fold): cosine-weighted, shading_cosine
// / pi; uniform over the sphere (SAMPLING_UNIFORM), 1 / 4 pi for each of w and its mirror
// image that lies in n's hemisphere.
inline float gather_pdf(float3 n, float3 ng, float3 w, int sampling)
{
    if (sampling == SAMPLING_COSINE)
        return shading_cosine(n, ng, w) * M_1_PI_F;
    const float d = dot3(w, ng);
    if (!(d > 0.0f))
        return 0.0f;
    const float count = (dot3(n, w) > 0.0f ? 1.0f : 0.0f) +
                        (dot3(n, w - 2.0f * d * ng) > 0.0f ? 1.0f : 0.0f);
    return count * 0.25f * M_1_PI_F;
}

// Multiple importance sampling (Veach 1997), the power heuristic (beta = 2): the weight of a
// sample drawn by a strategy of pdf pa with na samples against one of pdf pb with nb samples.
inline float power_heuristic(float na, float pa, float nb, float pb)
{
    const float a = na * pa, b = nb * pb;
    return a > 0.0f ? a * a / (a * a + b * b) : 0.0f;
}
