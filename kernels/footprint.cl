// Texel footprints: a texel's square of the atlas mapped onto its triangle (affine, one row of
// FRAME_FLOATS per triangle). Host twin: gi/bake/footprint.py. Read by the direct light's
// shadow rays (direct.cl) and the lit-surface samples' targets (gather.cl).

#include "inline_math.cl"

#define FRAME_FLOATS 16   // gi.bake.footprint.FRAME_FLOATS
#define FOOTPRINT_INSET 1e-3f // least barycentric of a footprint point, as the raster's inset

// The point of triangle row F's plane (gi/bake/footprint.py) at footprint offset o (texels
// about the texel's centre), in *p; whether it lies on the triangle itself.
inline int footprint_point(__global const float *F, float2 centre, float2 o, float3 *p)
{
    const float2 d = centre + o - (float2)(F[0], F[1]);
    const float l1 = F[2] * d.x + F[3] * d.y, l2 = F[4] * d.x + F[5] * d.y;
    *p = (float3)(F[6], F[7], F[8]) + l1 * (float3)(F[9], F[10], F[11]) +
         l2 * (float3)(F[12], F[13], F[14]);
    return l1 >= FOOTPRINT_INSET && l2 >= FOOTPRINT_INSET && 1.0f - l1 - l2 >= FOOTPRINT_INSET;
}
