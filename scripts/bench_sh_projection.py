#!/usr/bin/env python
"""Benchmark: L_lm projection of 2 x N^2 paraboloid maps (paper eq. 6), and the A_lm table.

Every time is a ratio against baselines measured in this same run (the machine is shared and
noisy, so absolute times mean little):
- numpy float64 with the Y_lm dw table precomputed (one BLAS matmul: what a numpy user would
  write), and numpy float64 from scratch (basis + solid angles + matmul);
- the memory-bandwidth bound: bytes the kernel must read / copy bandwidth measured now.
Kernel times are medians over repeats with the map already on the device.

    .venv/bin/python scripts/bench_sh_projection.py --write docs/bench-sh-projection.md
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchlib import command_line, median_time, publish  # noqa: E402

from gi.core.runtime import get_runtime, to_device  # noqa: E402
from gi.envmap.layout import Layout, directions, solid_angles  # noqa: E402
from gi.sh.basis import basis_f64, coeff_count  # noqa: E402
from gi.sh.irradiance import alm_table_analytic, alm_table_numeric  # noqa: E402
from gi.sh.project import Projector, project_f64  # noqa: E402


def copy_bandwidth(rt, nbytes: int = 256 << 20) -> float:
    """Bytes/s of the faster of a numpy copy and a device buffer copy (read + write counted)."""
    import pyopencl as cl

    a = np.ones(nbytes // 4, np.float32)
    b = np.empty_like(a)
    host = 2 * nbytes / min(median_time(lambda: np.copyto(b, a), 5) for _ in range(2))
    src, dst = to_device(rt, a), to_device(rt, b, writable=True)
    dev = 2 * nbytes / median_time(lambda: cl.enqueue_copy(rt.queue, dst, src).wait(), 5)
    return max(host, dev)


def bench(sizes, lmaxes, repeat):
    rt = get_runtime()
    bw = copy_bandwidth(rt)
    rows = []
    for n in sizes:
        layout = Layout("paraboloid", n)
        t_count = layout.texel_count
        texels = np.random.default_rng(0).random((t_count, 3)).astype(np.float32)
        buf = to_device(rt, texels)
        tex64 = texels.astype(np.float64)
        for lmax in lmaxes:
            k = coeff_count(lmax)
            table64 = basis_f64(directions(layout), lmax).T * solid_angles(layout)
            t_np = median_time(lambda: table64 @ tex64, repeat)
            t_np_full = median_time(lambda: project_f64(texels, layout, lmax), 2)
            row = {"n": n, "lmax": lmax, "numpy_table": t_np, "numpy_full": t_np_full}
            for method in ("onthefly", "table"):
                proj = Projector(rt, layout, lmax, method)
                row[method] = median_time(lambda: proj.enqueue(buf).wait(), repeat)
                nbytes = t_count * (12 if method == "onthefly" else (3 + k) * 4)
                row[method + "_bound"] = nbytes / bw
            rows.append(row)
            print(f"N={n} lmax={lmax}: numpy {1e3 * t_np:.2f} ms, onthefly "
                  f"{1e3 * row['onthefly']:.2f} ms, table {1e3 * row['table']:.2f} ms",
                  file=sys.stderr)
    # The paper's A_lm (eq. 9, a sum over every environment texel) against Â_l Y_lm.
    m, env_n = 32, 64
    t_num = median_time(lambda: alm_table_numeric(rt, m, 2, Layout("paraboloid", env_n)), 3)
    t_ana = median_time(lambda: alm_table_analytic(rt, m, 2), repeat)
    return rt, bw, rows, (m, env_n, t_num, t_ana)


def report(rt, bw, rows, alm, command: str) -> str:
    out = [
        "# Benchmark: SH projection (paper eq. 6) and the A_lm table (eq. 9)",
        "",
        f"Made by `{command}` on {platform.node() or 'this machine'} "
        f"({rt.label}, {platform.processor() or platform.machine()}).",
        f"Copy bandwidth measured in the same run: {bw / 1e9:.1f} GB/s. Maps: 2 x N^2 "
        "dual-paraboloid, float32 RGB, already on the device; medians over repeats.",
        "",
        "Speed-up = numpy time / kernel time (numpy float64, Y_lm dw table precomputed, one "
        "matmul). x bound = kernel time / (bytes read / copy bandwidth): 1.0 is the memory "
        "limit. onthefly reads 12 B a texel; table reads (3 + K) x 4 B.",
        "",
        "| N | lmax | numpy table ms | numpy from scratch ms | onthefly ms | speed-up | x bound "
        "| table ms | speed-up | x bound | winner |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        win = "onthefly" if r["onthefly"] < r["table"] else "table"
        out.append(
            f"| {r['n']} | {r['lmax']} | {1e3 * r['numpy_table']:.2f} | "
            f"{1e3 * r['numpy_full']:.0f} | {1e3 * r['onthefly']:.2f} | "
            f"{r['numpy_table'] / r['onthefly']:.1f} | {r['onthefly'] / r['onthefly_bound']:.1f} "
            f"| {1e3 * r['table']:.2f} | {r['numpy_table'] / r['table']:.1f} | "
            f"{r['table'] / r['table_bound']:.1f} | {win} |"
        )
    m, env_n, t_num, t_ana = alm
    out += [
        "",
        f"A_lm table on a 2 x {m}^2 normal map, lmax 2: the paper's numerical eq. 9 over a "
        f"2 x {env_n}^2 environment took {1e3 * t_num:.1f} ms, the analytic Â_l Y_lm "
        f"{1e3 * t_ana:.2f} ms: the paper's way costs {t_num / t_ana:.0f}x (and converges to "
        "the analytic table only as the environment grows, see tests/test_sh_irradiance.py).",
        "",
    ]
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="128,256,512")
    p.add_argument("--lmax", default="2,3,4,8")
    p.add_argument("--repeat", type=int, default=15)
    p.add_argument("--write", help="also write the markdown table to this file")
    args = p.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    lmaxes = [int(s) for s in args.lmax.split(",")]
    rt, bw, rows, alm = bench(sizes, lmaxes, args.repeat)
    command = command_line("bench_sh_projection.py", sys.argv[1:])
    text = report(rt, bw, rows, alm, command)
    publish(text, args.write)


if __name__ == "__main__":
    main()
