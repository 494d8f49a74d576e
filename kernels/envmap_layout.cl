// Environment-map layouts: texel -> (direction, exact solid angle). docs/conventions.md.
//
// ENV_LAYOUT (a -D define) picks one: 0 dual-paraboloid (2 x N^2), 1 cube (6 x N^2),
// 2 equirect (2N x N). Texel t is flat in the order [side or face][row j][column i], row 0 at
// the top. Host twin: gi/envmap_layout.py (float64), which the tests hold this file to.
//
// Solid angles are integrals of the layout's Jacobian over the texel, evaluated without the
// cancellation that corner formulas suffer in float32 (a 512^2 texel is ~1e-5 of the corner
// terms, so their differences would lose 2-3 digits):
// - cube and paraboloid interior texels: Gauss-Legendre of the smooth Jacobian, exact to
//   float32 rounding (see gl_split);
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

// Each texel is integrated as GL_SPLIT(n)^2 sub-squares of 3x3 Gauss-Legendre points: one for
// n >= 16, more for tiny maps, whose big texels would otherwise see the O(h^6) error term.
inline int gl_split(uint n)
{
    return n >= 16u ? 1 : (int)((16u + n - 1u) / n);
}

// Integral of f over the square of side h centred on (sc, tc), f a Jacobian below.
#define GL3_SQUARE(f, sc, tc, h, n, result)                                                  \
    do {                                                                                     \
        const int split_ = gl_split(n);                                                      \
        const float sub_ = (h) / (float)split_;                                              \
        float acc_ = 0.0f;                                                                   \
        for (int u_ = 0; u_ < split_; ++u_)                                                  \
            for (int v_ = 0; v_ < split_; ++v_) {                                            \
                const float cs_ = (sc) - 0.5f * (h) + sub_ * (u_ + 0.5f);                    \
                const float ct_ = (tc) - 0.5f * (h) + sub_ * (v_ + 0.5f);                    \
                for (int a_ = 0; a_ < 3; ++a_)                                               \
                    for (int b_ = 0; b_ < 3; ++b_)                                           \
                        acc_ += GL3_W[a_] * GL3_W[b_] *                                      \
                                f(cs_ + sub_ * GL3_X[a_], ct_ + sub_ * GL3_X[b_]);           \
            }                                                                                \
        (result) = acc_ * sub_ * sub_;                                                       \
    } while (0)

// Paraboloid (inverse stereographic) Jacobian: d omega = 4 / (1 + s^2 + t^2)^2 ds dt.
inline float paraboloid_jacobian(float s, float t)
{
    const float q = 1.0f + s * s + t * t;
    return 4.0f / (q * q);
}

// Cube face at distance 1: d omega = (1 + x^2 + y^2)^(-3/2) dx dy.
inline float cube_jacobian(float x, float y)
{
    const float q = 1.0f + x * x + y * y;
    return rsqrt(q * q * q);
}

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
    float dw;
    GL3_SQUARE(paraboloid_jacobian, s0 + 0.5f * h, t0 + 0.5f * h, h, n, dw);
    return dw;
}

#if ENV_LAYOUT == 0
inline float3 env_texel(uint t, uint n, float *dw)
{
    const uint side = t / (n * n), r = t % (n * n);
    *dw = paraboloid_solid_angle(r % n, r / n, n);
    return paraboloid_direction(r % n, r / n, side, n);
}
#elif ENV_LAYOUT == 1
// Cube, OpenGL/KTX face order +X, -X, +Y, -Y, +Z, -Z with the OpenGL face orientation:
// sc = 2(i+1/2)/N - 1, tc = 2(j+1/2)/N - 1 (row 0 is t = 0).
inline float3 env_texel(uint t, uint n, float *dw)
{
    const uint face = t / (n * n), r = t % (n * n);
    const uint j = r / n, i = r % n;
    const float h = 2.0f / (float)n;
    const float sc = h * (i + 0.5f) - 1.0f, tc = h * (j + 0.5f) - 1.0f;
    GL3_SQUARE(cube_jacobian, sc, tc, h, n, *dw);
    float3 d;
    switch (face) {
    case 0: d = (float3)(1.0f, -tc, -sc); break;
    case 1: d = (float3)(-1.0f, -tc, sc); break;
    case 2: d = (float3)(sc, 1.0f, tc); break;
    case 3: d = (float3)(sc, -1.0f, -tc); break;
    case 4: d = (float3)(sc, -tc, 1.0f); break;
    default: d = (float3)(-sc, -tc, -1.0f); break;
    }
    return normalize(d);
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
