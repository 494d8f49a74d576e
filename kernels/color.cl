// Colour conventions (docs/conventions.md; the host's gi/core/color.py): linear Rec. 709 RGB.

#include "inline_math.cl"

// The luminance weights of linear Rec. 709 RGB (ITU-R BT.709), gi.core.color.LUMINANCE's
// (a test holds the two equal): how a colour is reduced to one number for variances.
#define LUMINANCE_W ((float3)(0.2126f, 0.7152f, 0.0722f))

inline float luminance(float3 c)
{
    return dot3(c, LUMINANCE_W);
}
