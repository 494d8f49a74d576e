"""Gutter dilation of atlas images (kernels/dilate.cl): fill `steps` texels around charts."""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from gi.core.runtime import Runtime, device_buffer, get_program, to_device


def dilate(rt: Runtime, image: np.ndarray, mask: np.ndarray, steps: int) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
    """(image, mask) with empty texels within `steps` of a filled one filled by neighbours.

    `image` is (H, W, C); filled texels keep their values exactly. The kernel fills 4
    channels at a time (every group the same way, so the channels stay one texel's).
    """
    h, w, c = image.shape
    if c > 4:
        groups = [dilate(rt, image[..., k:k + 4], mask, steps) for k in range(0, c, 4)]
        return np.concatenate([g[0] for g in groups], axis=-1), groups[0][1]
    rgba = np.zeros((h, w, 4), np.float32)
    rgba[..., :c] = image
    m = np.ascontiguousarray(mask, np.int32)
    if steps <= 0 or m.all() or not m.any():
        return image.astype(np.float32), mask.astype(bool)
    prg = get_program(rt, "dilate.cl")
    bufs = [to_device(rt, rgba, writable=True), device_buffer(rt, rgba.nbytes)]
    masks = [to_device(rt, m, writable=True), device_buffer(rt, m.nbytes)]
    for i in range(steps):
        a, b = i % 2, (i + 1) % 2
        prg.dilate_step(rt.queue, (w, h), None, bufs[a], masks[a], bufs[b], masks[b],
                        np.int32(w), np.int32(h))
    last = steps % 2
    cl.enqueue_copy(rt.queue, rgba, bufs[last])
    cl.enqueue_copy(rt.queue, m, masks[last])
    return rgba[..., :c], m.astype(bool)
