// Operators in place of OpenCL builtins on the per-ray paths (trace.cl, gather.cl, capture.cl,
// gather_record.cl, sampling.cl's directions) and in the BVH build (bvh.cl).
//
// Why: this PoCL build (3.0, LLVM 14) calls its builtins out of line (fmin, dot, cross,
// floor, clamp, vload2, shuffle, ...: read in the disassembly of gather_trace and trace_rays),
// and every call spills the live vector registers around it. Written with operators the same
// arithmetic is a few instructions; the traversal alone ran 2.4x faster on the Cornell box's
// rays. Each helper does what its builtin does where its comment says; sqrt and sincos stay
// builtins (one instruction or a real algorithm, called once a ray).

#define VMIN(a, b) ((a) < (b) ? (a) : (b)) // fmin where no argument is NaN
#define VMAX(a, b) ((a) > (b) ? (a) : (b)) // fmax where no argument is NaN

inline float dot3(float3 a, float3 b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

inline float3 cross3(float3 a, float3 b)
{
    return (float3)(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

// clamp((int)floor(x), 0, n - 1): truncation equals floor for x >= 0, and both clamp to 0
// below.
inline int texel_index(float x, int n)
{
    const int i = (int)x;
    return x < 0.0f ? 0 : (i > n - 1 ? n - 1 : i);
}

// Component k (0, 1, 2) of v (a vector's component by a run-time index, without shuffle).
inline float axis3(float3 v, uint k)
{
    return k == 0u ? v.x : (k == 1u ? v.y : v.z);
}

inline float3 load3(__global const float *p, size_t i)
{
    return (float3)(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
}

inline float2 load2(__global const float *p, size_t i)
{
    return (float2)(p[2 * i], p[2 * i + 1]);
}
