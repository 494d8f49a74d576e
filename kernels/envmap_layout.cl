// Environment-map layouts: texel -> (direction, exact solid angle). docs/conventions.md.
//
// ENV_LAYOUT (a -D define) picks one: 0 dual-paraboloid (2 x N^2), 1 cube (6 x N^2),
// 2 equirect (2N x N). Texel t is flat in the order [side or face][row j][column i], row 0 at
// the top. Host twin: gi/envmap/layout.py (float64), which the tests hold this file to.
//
// Solid angles are integrals of the layout's Jacobian over the texel, evaluated without the
// cancellation that corner formulas suffer in float32 (a 512^2 texel is ~1e-5 of the corner
// terms, so their differences would lose 2-3 digits):
// - cube and paraboloid whole texels: for N >= ENV_MIDPOINT_MIN_N the midpoint rule with its
//   h^2/24 Laplacian correction (error ~0.2 h^4 relative: < 1e-8 there); below it 3x3
//   Gauss-Legendre (error O(h^6), sub-squares for tiny maps, see gl_split). Both exact to
//   float32 rounding;
// - paraboloid rim texels: Green's theorem over (texel ∩ unit disk), closed form per edge;
// - equirect rows: (sin b0 - sin b1) da written as 2 cos(b) sin(db/2) da.
// Rim texels keep ~eps/h relative accuracy (1e-5 at N = 512), where the terms are O(h).

#ifndef ENV_LAYOUT
#define ENV_LAYOUT 0
#endif

#define ENV_PI 3.14159265358979323846f

// 3-point Gauss-Legendre on [-1/2, 1/2]: nodes 0, +-sqrt(3/5)/2; weights 8/18, 5/18.
__constant float GL3_X[3] = {-0.38729833462074170f, 0.0f, 0.38729833462074170f};
__constant float GL3_W[3] = {0.27777777777777778f, 0.44444444444444444f, 0.27777777777777778f};

#define ENV_MIDPOINT_MIN_N 128u

// Each texel is integrated as gl_split(n)^2 sub-squares of 3x3 Gauss-Legendre points: one for
// n >= 16, more for tiny maps, whose big texels would otherwise see the O(h^6) error term.
inline int gl_split(uint n)
{
    return n >= 16u ? 1 : (int)((16u + n - 1u) / n);
}

// Whole-texel solid angles, for T = float and float8 (SIMD written out, see sh_basis.cl).
//   paraboloid (inverse stereographic) Jacobian f = 4 / q^2,     q = 1 + s^2 + t^2,
//     Laplacian f = 32 (2 r^2 - 1) / q^4        -> mean over the texel = f (1 + h^2 (2r^2-1) / (3q^2))
//   cube face Jacobian g = q^(-3/2),             q = 1 + x^2 + y^2,
//     Laplacian g = (9 r^2 - 6) q^(-7/2)        -> mean over the texel = g (1 + h^2 (3r^2-2) / (8q^2))
#define DEFINE_WHOLE_TEXEL(T, S)                                                             \
    inline T paraboloid_jacobian##S(const T s, const T t)                                    \
    {                                                                                        \
        const T q = 1.0f + s * s + t * t;                                                    \
        return 4.0f / (q * q);                                                               \
    }                                                                                        \
    inline T cube_jacobian##S(const T x, const T y)                                          \
    {                                                                                        \
        const T q = 1.0f + x * x + y * y;                                                    \
        return rsqrt(q * q * q);                                                             \
    }                                                                                        \
    inline T paraboloid_whole_dw##S(const T s, const T t, const float h, const uint n)       \
    {                                                                                        \
        if (n >= ENV_MIDPOINT_MIN_N) {                                                       \
            const T r2 = s * s + t * t;                                                      \
            const T iq2 = 1.0f / ((1.0f + r2) * (1.0f + r2));                                \
            return (4.0f * h * h) * iq2 * (1.0f + (h * h / 3.0f) * (2.0f * r2 - 1.0f) * iq2); \
        }                                                                                    \
        GL3_SQUARE(T, paraboloid_jacobian##S, s, t, h, n);                                   \
    }                                                                                        \
    inline T cube_whole_dw##S(const T x, const T y, const float h, const uint n)             \
    {                                                                                        \
        if (n >= ENV_MIDPOINT_MIN_N) {                                                       \
            const T r2 = x * x + y * y;                                                      \
            const T q = 1.0f + r2;                                                           \
            return (h * h) * rsqrt(q * q * q) *                                              \
                   (1.0f + (h * h / 8.0f) * (3.0f * r2 - 2.0f) / (q * q));                    \
        }                                                                                    \
        GL3_SQUARE(T, cube_jacobian##S, x, y, h, n);                                         \
    }

// Returns the integral of f over the square of side h centred on (sc, tc).
#define GL3_SQUARE(T, f, sc, tc, h, n)                                                       \
    do {                                                                                     \
        const int split_ = gl_split(n);                                                      \
        const float sub_ = (h) / (float)split_;                                              \
        T acc_ = 0.0f;                                                                       \
        for (int u_ = 0; u_ < split_; ++u_)                                                  \
            for (int v_ = 0; v_ < split_; ++v_) {                                            \
                const T cs_ = (sc) - 0.5f * (h) + sub_ * (u_ + 0.5f);                        \
                const T ct_ = (tc) - 0.5f * (h) + sub_ * (v_ + 0.5f);                        \
                for (int a_ = 0; a_ < 3; ++a_)                                               \
                    for (int b_ = 0; b_ < 3; ++b_)                                           \
                        acc_ += GL3_W[a_] * GL3_W[b_] *                                      \
                                f(cs_ + sub_ * GL3_X[a_], ct_ + sub_ * GL3_X[b_]);           \
            }                                                                                \
        return acc_ * sub_ * sub_;                                                           \
    } while (0)

DEFINE_WHOLE_TEXEL(float, )
DEFINE_WHOLE_TEXEL(float8, 8)

// Green's theorem term of edge p0 -> p1 for the paraboloid measure:
//   integral over the edge of 2 (x dy - y dx) / (1 + |p|^2)
// (the potential of 4/(1+r^2)^2 is Phi(r) = 2r^2/(1+r^2), and Phi/r^2 = 2/(1+r^2)).
inline float paraboloid_edge(float2 p0, float2 p1)
{
    // Written in p0 and e = p1 - p0 (exact for nearby points) so no term cancels: each is
    // accurate to float32 rounding relative to the edge's own size.
    const float2 e = p1 - p0;
    const float cr = p0.x * e.y - p0.y * e.x; // = p0 x p1
    const float a = dot(e, e);
    const float b = 2.0f * dot(p0, e);
    const float sq = 2.0f * sqrt(a + cr * cr); // sqrt(4a(1+|p0|^2) - b^2), without cancellation
    const float x0 = b / sq, x1 = (2.0f * a + b) / sq;
    return 2.0f * cr * (2.0f / sq) * atan2(2.0f * a / sq, 1.0f + x0 * x1); // atan x1 - atan x0
}

// Angle of the rim arc from point p to point q (both on the unit circle, less than pi apart),
// from p x (q - p), which does not cancel for nearby points as p x q would.
inline float rim_arc(float2 p, float2 q)
{
    const float2 d = q - p;
    return fmax(atan2(p.x * d.y - p.y * d.x, dot(p, q)), 0.0f);
}

// Solid angle of (square [s0,s1] x [t0,t1]) ∩ unit disk, for a square cut by the rim.
// Walk the boundary counter-clockwise: straight pieces inside the disk add their edge term,
// each arc of the rim from an exit point to the next entry point adds its angle (Phi(1) = 1).
inline float paraboloid_rim_solid_angle(float s0, float s1, float t0, float t1)
{
    const float2 c[4] = {(float2)(s0, t0), (float2)(s1, t0), (float2)(s1, t1), (float2)(s0, t1)};
    float total = 0.0f;
    float2 exit_pt = (float2)(0.0f);
    float2 first_entry = (float2)(0.0f);
    int have_exit = 0, have_first_entry = 0;
    for (int k = 0; k < 4; ++k) {
        const float2 p0 = c[k], p1 = c[(k + 1) & 3];
        const float2 e = p1 - p0;
        const float a = dot(e, e), b = 2.0f * dot(p0, e), cc = dot(p0, p0) - 1.0f;
        const float disc = b * b - 4.0f * a * cc;
        if (disc <= 0.0f)
            continue;
        const float qr = -0.5f * (b + copysign(sqrt(disc), b));
        float u0 = qr / a, u1 = (qr != 0.0f) ? cc / qr : u0;
        if (u0 > u1) {
            const float tmp = u0;
            u0 = u1;
            u1 = tmp;
        }
        u0 = fmax(u0, 0.0f);
        u1 = fmin(u1, 1.0f);
        if (u1 <= u0)
            continue;
        const float2 q0 = p0 + u0 * e, q1 = p0 + u1 * e;
        total += paraboloid_edge(q0, q1);
        const int enters_on_rim = (u0 > 0.0f) || (dot(p0, p0) >= 1.0f);
        const int leaves_on_rim = (u1 < 1.0f) || (dot(p1, p1) >= 1.0f);
        if (enters_on_rim) {
            if (have_exit) {
                total += rim_arc(exit_pt, q0);
                have_exit = 0;
            } else if (!have_first_entry) {
                first_entry = q0;
                have_first_entry = 1;
            }
        }
        if (leaves_on_rim) {
            exit_pt = q1;
            have_exit = 1;
        }
    }
    if (have_exit && have_first_entry) // the arc that closes the loop
        total += rim_arc(exit_pt, first_entry);
    return total;
}

// Direction of texel (i, j) of one N x N paraboloid side (paper §5.2.2: side 0 looks down +Z and
// holds z >= 0, side 1 looks down -Z; s, t follow x, y on both sides, neither mirrored):
// s = 2(i+1/2)/N - 1, t = 1 - 2(j+1/2)/N, d = (2s, 2t, +-(1 - s^2 - t^2)) / (1 + s^2 + t^2).
// A rim texel whose centre is outside the disk looks along the rim point nearest to it.
inline float3 paraboloid_direction(uint i, uint j, uint side, uint n)
{
    const float h = 2.0f / (float)n;
    float s = h * (i + 0.5f) - 1.0f, t = 1.0f - h * (j + 0.5f);
    const float r2 = s * s + t * t;
    if (r2 > 1.0f) {
        const float k = rsqrt(r2);
        s *= k;
        t *= k;
    }
    const float q = 1.0f + s * s + t * t;
    const float z = fmax(1.0f - s * s - t * t, 0.0f);
    return (float3)(2.0f * s, 2.0f * t, side == 0 ? z : -z) / q;
}

// Exact solid angle of texel (i, j) of an N x N paraboloid side (N >= 2).
inline float paraboloid_solid_angle(uint i, uint j, uint n)
{
    const float h = 2.0f / (float)n;
    const float s0 = h * i - 1.0f, t1 = 1.0f - h * j; // texel corners (t1 is the top edge)
    const float s1 = s0 + h, t0 = t1 - h;
    const float far_s = fmax(fabs(s0), fabs(s1)), far_t = fmax(fabs(t0), fabs(t1));
    const float near_s = (s0 < 0.0f && s1 > 0.0f) ? 0.0f : fmin(fabs(s0), fabs(s1));
    const float near_t = (t0 < 0.0f && t1 > 0.0f) ? 0.0f : fmin(fabs(t0), fabs(t1));
    if (near_s * near_s + near_t * near_t >= 1.0f)
        return 0.0f; // wholly outside the disk
    if (far_s * far_s + far_t * far_t > 1.0f)
        return paraboloid_rim_solid_angle(s0, s1, t0, t1);
    return paraboloid_whole_dw(h * (i + 0.5f) - 1.0f, 1.0f - h * (j + 0.5f), h, n);
}

// env_texel(t, n, &dw): direction and solid angle of texel t.
// env_chunk8(c, n, &x, &y, &z, &dw): the same for texels 8c .. 8c+7, which lie in one row when
// the row width is a multiple of 8. Returns 1 when done, 0 when the chunk has no solid angle
// (outside the paraboloid disk), 2 when it is cut by the rim: then use env_texel per texel.
#define ENV_LANES ((float8)(0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f, 7.0f))

#if ENV_LAYOUT == 0
inline float3 env_texel(uint t, uint n, float *dw)
{
    const uint side = t / (n * n), r = t % (n * n);
    *dw = paraboloid_solid_angle(r % n, r / n, n);
    return paraboloid_direction(r % n, r / n, side, n);
}

inline int env_chunk8(uint c, uint n, float8 *x, float8 *y, float8 *z, float8 *dw)
{
    const uint t0 = 8u * c, side = t0 / (n * n), r = t0 % (n * n);
    const uint j = r / n, i0 = r % n;
    const float h = 2.0f / (float)n;
    const float s_lo = h * i0 - 1.0f, s_hi = h * (i0 + 8u) - 1.0f;
    const float t_hi = 1.0f - h * j, t_lo = t_hi - h;
    const float far_s = fmax(fabs(s_lo), fabs(s_hi)), far_t = fmax(fabs(t_lo), fabs(t_hi));
    const float near_s = (s_lo < 0.0f && s_hi > 0.0f) ? 0.0f : fmin(fabs(s_lo), fabs(s_hi));
    const float near_t = (t_lo < 0.0f && t_hi > 0.0f) ? 0.0f : fmin(fabs(t_lo), fabs(t_hi));
    if (near_s * near_s + near_t * near_t >= 1.0f)
        return 0;
    if (far_s * far_s + far_t * far_t > 1.0f)
        return 2;
    // Every texel whole: the same expressions as paraboloid_direction/_solid_angle, 8 at once.
    const float8 s = h * ((float)i0 + ENV_LANES + 0.5f) - 1.0f;
    const float t = 1.0f - h * (j + 0.5f);
    *dw = paraboloid_whole_dw8(s, (float8)(t), h, n);
    const float8 q = 1.0f + s * s + t * t;
    const float8 zz = fmax(1.0f - s * s - t * t, 0.0f);
    *x = 2.0f * s / q;
    *y = 2.0f * t / q;
    *z = (side == 0 ? zz : -zz) / q;
    return 1;
}
#elif ENV_LAYOUT == 1
// The unit direction of face coordinates (sc, tc) of `face`, scalar or float8.
#define CUBE_DIRECTION(T, face, sc, tc, x, y, z)                                              \
    do {                                                                                     \
        switch (face) {                                                                      \
        case 0: x = 1.0f; y = -(tc); z = -(sc); break;                                       \
        case 1: x = -1.0f; y = -(tc); z = (sc); break;                                       \
        case 2: x = (sc); y = 1.0f; z = (tc); break;                                         \
        case 3: x = (sc); y = -1.0f; z = -(tc); break;                                       \
        case 4: x = (sc); y = -(tc); z = 1.0f; break;                                        \
        default: x = -(sc); y = -(tc); z = -1.0f; break;                                     \
        }                                                                                    \
        const T k_ = rsqrt(x * x + y * y + z * z);                                           \
        x *= k_;                                                                             \
        y *= k_;                                                                             \
        z *= k_;                                                                             \
    } while (0)

// Cube, OpenGL/KTX face order +X, -X, +Y, -Y, +Z, -Z with the OpenGL face orientation:
// sc = 2(i+1/2)/N - 1, tc = 2(j+1/2)/N - 1 (row 0 is t = 0).
inline float3 env_texel(uint t, uint n, float *dw)
{
    const uint face = t / (n * n), r = t % (n * n);
    const uint j = r / n, i = r % n;
    const float h = 2.0f / (float)n;
    const float sc = h * (i + 0.5f) - 1.0f, tc = h * (j + 0.5f) - 1.0f;
    *dw = cube_whole_dw(sc, tc, h, n);
    float x, y, z;
    CUBE_DIRECTION(float, face, sc, tc, x, y, z);
    return (float3)(x, y, z);
}

inline int env_chunk8(uint c, uint n, float8 *x, float8 *y, float8 *z, float8 *dw)
{
    const uint t0 = 8u * c, face = t0 / (n * n), r = t0 % (n * n);
    const uint j = r / n, i0 = r % n;
    const float h = 2.0f / (float)n;
    const float8 sc = h * ((float)i0 + ENV_LANES + 0.5f) - 1.0f;
    const float tc = h * (j + 0.5f) - 1.0f;
    *dw = cube_whole_dw8(sc, (float8)(tc), h, n);
    CUBE_DIRECTION(float8, face, sc, tc, *x, *y, *z);
    return 1;
}
#elif ENV_LAYOUT == 2
// Equirect W = 2N by H = N, as three.js reads it: u = (i+1/2)/W, v = (j+1/2)/H,
// latitude b = pi(1/2 - v), azimuth a = 2 pi (u - 1/2), d = (cos b cos a, sin b, cos b sin a).
inline float3 env_texel(uint t, uint n, float *dw)
{
    const uint w = 2u * n;
    const uint j = t / w, i = t % w;
    // cos b = sin(pi v), sin b = cos(pi v), alpha / pi = 2u - 1: sinpi/cospi keep full relative
    // precision near the poles, where cos(b) of a rounded b would not.
    const float v = (j + 0.5f) / (float)n;
    const float two_u = (2.0f * i + 1.0f) / (float)w - 1.0f; // 2u - 1 = alpha / pi
    const float cb = sinpi(fmin(v, 1.0f - v));
    *dw = 2.0f * cb * sinpi(0.5f / (float)n) * (2.0f * ENV_PI / (float)w);
    return (float3)(cb * cospi(two_u), cospi(v), cb * sinpi(two_u));
}

inline int env_chunk8(uint c, uint n, float8 *x, float8 *y, float8 *z, float8 *dw)
{
    const uint w = 2u * n, t0 = 8u * c;
    const uint j = t0 / w, i0 = t0 % w;
    const float v = (j + 0.5f) / (float)n;
    const float8 two_u = (2.0f * ((float)i0 + ENV_LANES) + 1.0f) / (float)w - 1.0f;
    const float cb = sinpi(fmin(v, 1.0f - v));
    *dw = (float8)(2.0f * cb * sinpi(0.5f / (float)n) * (2.0f * ENV_PI / (float)w));
    *x = cb * cospi(two_u);
    *y = (float8)(cospi(v));
    *z = cb * sinpi(two_u);
    return 1;
}
#else
#error "ENV_LAYOUT must be 0, 1 or 2"
#endif

inline uint env_texel_count(uint n)
{
#if ENV_LAYOUT == 1
    return 6u * n * n;
#else
    return 2u * n * n;
#endif
}
