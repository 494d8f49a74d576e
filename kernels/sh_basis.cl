// Real spherical harmonics Y_lm (docs/conventions.md), orthonormal on the sphere.
//
// Index k = l(l+1)+m, band limit SH_LMAX (a -D define), SH_K = (SH_LMAX+1)^2 coefficients.
// With z the polar axis and no Condon-Shortley phase:
//   Y_l0  = K_l0 P_l(z)
//   Y_lm  = sqrt(2) K_lm P_l^m(z) cos(m phi),  Y_l-m = sqrt(2) K_lm P_l^m(z) sin(m phi)   (m > 0)
// For lmax = 2 this is three.js SphericalHarmonics3 term for term.
//
// Stability: P_l^m carries the factor sin^m(theta), and sin^m(theta) (cos, sin)(m phi) is
// exactly (Re, Im)(x + iy)^m. So we recur on Q_l^m = K_lm P_l^m / sin^m(theta), a polynomial
// in z with normalised coefficients (no factorials, no atan2, nothing singular at the poles):
//   Q_00 = 1/sqrt(4 pi)
//   Q_mm = sqrt((2m+1)/(2m)) Q_{m-1,m-1}
//   Q_{m+1,m} = sqrt(2m+3) z Q_mm
//   Q_lm = a_lm (z Q_{l-1,m} - b_lm Q_{l-2,m}),
//     a_lm = sqrt((4l^2-1)/(l^2-m^2)),  b_lm = sqrt(((l-1)^2-m^2)/(4(l-1)^2-1))
// Every Q_lm stays below sqrt((2l+1)/4pi) in size, so float32 keeps ~1e-7 relative accuracy.
// The loops have constant trip counts and are unrolled, so every sqrt above is folded at
// compile time. The same code is instantiated for float and for float8 (8 directions at once:
// PoCL does not vectorise across work-items, so SIMD is written out).

#ifndef SH_LMAX
#error "SH_LMAX must be defined"
#endif
#define SH_K ((SH_LMAX + 1) * (SH_LMAX + 1))

#define DEFINE_SH_EVAL(T, NAME)                                                              \
    inline void NAME(const T x, const T y, const T z, T *out)                                \
    {                                                                                        \
        T cm = (T)(1.0f), sm = (T)(0.0f); /* Re, Im of (x + iy)^m */                         \
        T qmm = (T)(0.28209479177387814f); /* Q_mm, from Q_00 = 1/sqrt(4 pi) */              \
        _Pragma("unroll") for (int m = 0; m <= SH_LMAX; ++m)                                 \
        {                                                                                    \
            if (m > 0) {                                                                     \
                const T c = cm * x - sm * y;                                                 \
                sm = sm * x + cm * y;                                                        \
                cm = c;                                                                      \
                qmm *= sqrt((2.0f * m + 1.0f) / (2.0f * m));                                 \
            }                                                                                \
            const T wc = (m == 0) ? (T)(1.0f) : 1.41421356237309515f * cm;                   \
            const T ws = 1.41421356237309515f * sm;                                          \
            T q2 = (T)(0.0f), q1 = qmm; /* Q_{l-2,m}, Q_{l-1,m} */                           \
            _Pragma("unroll") for (int l = m; l <= SH_LMAX; ++l)                             \
            {                                                                                \
                T q;                                                                         \
                if (l == m) {                                                                \
                    q = qmm;                                                                 \
                } else if (l == m + 1) {                                                     \
                    q = sqrt(2.0f * m + 3.0f) * z * qmm;                                     \
                } else {                                                                     \
                    const float l2 = (float)(l * l), m2 = (float)(m * m);                    \
                    const float lp = (float)((l - 1) * (l - 1));                             \
                    const float a = sqrt((4.0f * l2 - 1.0f) / (l2 - m2));                    \
                    const float b = sqrt((lp - m2) / (4.0f * lp - 1.0f));                    \
                    q = a * (z * q1 - b * q2);                                               \
                }                                                                            \
                if (l > m) {                                                                 \
                    q2 = q1;                                                                 \
                    q1 = q;                                                                  \
                }                                                                            \
                out[l * (l + 1) + m] = q * wc;                                               \
                if (m > 0)                                                                   \
                    out[l * (l + 1) - m] = q * ws;                                           \
            }                                                                                \
        }                                                                                    \
    }

DEFINE_SH_EVAL(float, sh_eval_xyz)
DEFINE_SH_EVAL(float8, sh_eval8)

// y[k] = Y_k(d) for a unit direction d.
inline void sh_eval(const float3 d, float *y)
{
    sh_eval_xyz(d.x, d.y, d.z, y);
}

// Files that #include this one for sh_eval define SH_BASIS_NO_KERNELS first.
#ifndef SH_BASIS_NO_KERNELS
// out[i*SH_K + k] = Y_k(dirs[i] / |dirs[i]|). The host refuses zero or non-finite directions.
__kernel void sh_basis_eval(__global const float *dirs, const uint n, __global float *out)
{
    const uint i = get_global_id(0);
    if (i >= n)
        return;
    const float3 d = normalize(vload3(i, dirs));
    float y[SH_K];
    sh_eval(d, y);
    for (int k = 0; k < SH_K; ++k)
        out[(size_t)i * SH_K + k] = y[k];
}
#endif
