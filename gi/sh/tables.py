"""Y_lm * d omega tables of environment-map layouts (paper eq. 6, §5.2.1), made by a kernel.

`ylm_dw_table(rt, layout, lmax)` is the (K, T) float32 table the paper stores as textures:
row k holds Y_k(omega(t)) d omega(t) for every texel t. Tables are cached on disk keyed by the
layout, its size, lmax and the kernel source, so each is computed once per machine.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyopencl as cl

from gi.core.fileio import atomic_path
from gi.core.runtime import (Runtime, cache_root, check_allocation, device_buffer, expand_source,
                             get_program)
from gi.envmap.layout import Layout
from gi.sh.basis import check_lmax, coeff_count


@dataclass(frozen=True)
class LayoutTables:
    """Per-texel data of one layout: Y_k d omega (K, T), d omega (T,), directions (T, 3)."""

    layout: Layout
    lmax: int
    ylm_dw: np.ndarray
    dw: np.ndarray
    dirs: np.ndarray


def layout_defines(layout: Layout, lmax: int) -> dict[str, int]:
    return {"SH_LMAX": lmax, "ENV_LAYOUT": layout.code}


def _table_cache_path(layout: Layout, lmax: int) -> Path:
    src = expand_source("sh_tables.cl")
    key = hashlib.sha256(f"{layout.kind}:{layout.n}:{lmax}\n{src}".encode()).hexdigest()[:24]
    return cache_root() / "tables" / f"ylm_dw_{layout.kind}_{layout.n}_l{lmax}_{key}.npz"


def ylm_dw_table(rt: Runtime, layout: Layout, lmax: int, cache: bool = True) -> LayoutTables:
    """The Y_lm d omega table of `layout` at band limit lmax (from the disk cache if there)."""
    lmax = check_lmax(lmax)
    path = _table_cache_path(layout, lmax)
    if cache and path.is_file():
        try:
            with np.load(path) as z:
                return LayoutTables(layout, lmax, z["ylm_dw"], z["dw"], z["dirs"])
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache entry is recomputed
    count, k = layout.texel_count, coeff_count(lmax)
    check_allocation(rt, 4 * k * count, "the map resolution or lmax")
    prg = get_program(rt, "sh_tables.cl", layout_defines(layout, lmax))
    table_buf = device_buffer(rt, 4 * k * count)
    dw_buf = device_buffer(rt, 4 * count)
    dir_buf = device_buffer(rt, 12 * count)
    n = np.uint32(layout.n)
    prg.ylm_dw_table(rt.queue, (count,), None, n, table_buf, dw_buf)
    prg.texel_directions(rt.queue, (count,), None, n, dir_buf)
    table = np.empty((k, count), np.float32)
    dw = np.empty(count, np.float32)
    dirs = np.empty((count, 3), np.float32)
    cl.enqueue_copy(rt.queue, table, table_buf)
    cl.enqueue_copy(rt.queue, dw, dw_buf)
    cl.enqueue_copy(rt.queue, dirs, dir_buf)
    tables = LayoutTables(layout, lmax, table, dw, dirs)
    if cache:
        try:
            with atomic_path(path) as tmp:
                with open(tmp, "wb") as f:
                    np.savez(f, ylm_dw=table, dw=dw, dirs=dirs)
        except OSError:
            pass  # no cache is slower, not wrong
    return tables
