"""The gather record (kernels/gather_record.cl): where each (texel, direction) sample lands,
4 bytes a sample, made once by rays (gi.bake.gather) or depth separation (gi.bake.peel) and
read by every bounce."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Record:
    """A gather record and what it cost. `data` is wherever the record lives: a device buffer
    (gi.bake.passes.DevicePasses), or futures on a cluster (gi.bake.distributed)."""

    data: object
    rays: int  # rays cast to make it: 0 for depth separation or a record from the stage cache
    overflow: int = 0  # depth separation: layer fragments dropped (raise peel_layers)
    geom: object = None  # d^2 / cos at each hit, where emitters are weighted by MIS
    # lit-surface samples (gi.bake.lit): their targets (None: none drawn), and the samples'
    # targets seen and their weights, where the record's owner keeps them
    lit: object = None
    lit_index: object = None
    lit_weight: object = None


def record_bytes(texels: int, directions: int, geometry: bool = False) -> int:
    """Device bytes of a gather record: 4 a sample, and 4 more for d^2 / cos at each hit where
    emitters are weighted by MIS (gi.bake.mis) or lit-surface samples drawn (gi.bake.lit;
    those samples' own 8 bytes each not counted)."""
    return 4 * texels * directions * (2 if geometry else 1)


def landing_valid(layout, valid: np.ndarray | None) -> np.ndarray:
    """The record kernels' landing mask: `valid`, or every texel valid."""
    if valid is None:
        return np.ones(layout.width * layout.height, np.uint8)
    return np.ascontiguousarray(valid, np.uint8)
