// Cut-outs (glTF alphaMode MASK and BLEND, OBJ's d and map_d): holes in every visibility test.
// Host twin: gi/trace/cutout.py.
//
// A ray that hits a cut-out triangle looks its alpha up at the hit (the triangle's texture
// coordinates, the material's alpha texture nearest-texel with wrap-around, times its
// factor); where the surface is a hole it is traced on from there, up to CUT_LAYERS holes.
// MASK: a hole where alpha < the material's alphaCutoff. BLEND: a hole with probability
// 1 - alpha, decided by a hash of the ray and the triangle, so that light through a
// half-transparent surface is 1 - alpha of it on average (and the same ray always decides
// alike). A scene without cut-outs (n_cut = 0) traces as before, bit for bit.

#include "sampling.cl"

#define CUT_MASK 1
#define CUT_BLEND 2
#define CUT_LAYERS 16

// cut_tri: per triangle its cut-out texture, -1 where opaque; cut_uv: its corners' texture
// coordinates (6 floats); cut_texels: every cut-out texture's alphas, one after another;
// cut_info: per texture (first texel, width, height, CUT_MASK or CUT_BLEND); cut_cutoff: per
// texture MASK's alphaCutoff; n_cut: how many triangles are cut-outs.
#define CUTOUT_PARAMS                                                                       \
    __global const int *cut_tri, __global const float *cut_uv,                             \
        __global const float *cut_texels, __global const int4 *cut_info,                   \
        __global const float *cut_cutoff, const int n_cut
#define CUTOUT_ARGS cut_tri, cut_uv, cut_texels, cut_info, cut_cutoff, n_cut

// Whether the ray (org, dir) goes through triangle t where it hits it (barycentrics u, v of
// corners 1 and 2, as Hit has them).
inline int cut_through(CUTOUT_PARAMS, int t, float u, float v, float3 org, float3 dir)
{
    const int k = cut_tri[t];
    if (k < 0)
        return 0;
    const float w = 1.0f - u - v;
    const float s = w * cut_uv[6 * t] + u * cut_uv[6 * t + 2] + v * cut_uv[6 * t + 4];
    const float r = w * cut_uv[6 * t + 1] + u * cut_uv[6 * t + 3] + v * cut_uv[6 * t + 5];
    const int4 info = cut_info[k];
    const float fs = s - floor(s), fr = r - floor(r); // wrap-around (glTF's REPEAT)
    const int x = texel_index(fs * (float)info.y, info.y);
    const int y = texel_index(fr * (float)info.z, info.z);
    const float alpha = cut_texels[info.x + y * info.y + x];
    if (info.w == CUT_MASK)
        return alpha < cut_cutoff[k];
    const uint h = hash3(as_uint(org.x) ^ as_uint(dir.z), as_uint(org.y) ^ as_uint(dir.x),
                         as_uint(org.z) ^ as_uint(dir.y) ^ (uint)t);
    return to_unit(h) >= alpha;
}
