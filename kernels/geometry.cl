// Geometry rules every kernel that casts or lands rays shares, each written once.

#include "inline_math.cl"

// A triangle's face normal, unnormalised (twice its area long), on the side its corners
// a, b, c wind counter-clockwise (glTF's front face): what tells a front hit from a back one.
inline float3 face_normal(float3 a, float3 b, float3 c)
{
    return cross3(b - a, c - a);
}

// Where a ray from surface point p (geometric normal ng) starts: eps off the surface on the
// side the texel faces. The gather's record (gather.cl), depth separation's (peel.cl), the
// shadow rays (direct.cl) and the survey (leak_guard.cl) leave from this one point, so that a
// record and the bounce that reads it see the same surface.
inline float3 ray_origin(float3 p, float3 ng, float eps)
{
    return p + ng * eps;
}
