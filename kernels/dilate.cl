// Gutter dilation: each empty texel next to filled ones takes the mean of its filled
// 8-neighbours, so bilinear taps at chart edges never read an empty texel. One step grows the
// filled region by one texel; the host repeats it `padding` times. Host twin: gi/atlas/dilate.py.

__kernel void dilate_step(__global const float4 *src, __global const int *src_mask,
                          __global float4 *dst, __global int *dst_mask, const int width,
                          const int height)
{
    const int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height)
        return;
    const int t = y * width + x;
    if (src_mask[t]) {
        dst[t] = src[t];
        dst_mask[t] = 1;
        return;
    }
    float4 sum = (float4)(0.0f);
    int count = 0;
    for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
            const int u = x + dx, v = y + dy;
            if ((dx || dy) && u >= 0 && v >= 0 && u < width && v < height && src_mask[v * width + u]) {
                sum += src[v * width + u];
                ++count;
            }
        }
    dst[t] = count ? sum / (float)count : (float4)(0.0f);
    dst_mask[t] = count > 0;
}
