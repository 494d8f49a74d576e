"""`gi-bake sh` (SH coefficients of an environment map, paper §4-5) and `gi-bake devices`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gi.cli.console import info, warn
from gi.core.errors import SettingError
from gi.core.runtime import device_label, get_runtime, list_devices, select_device
from gi.envmap.load import EnvMap, load_envmap
from gi.sh.basis import check_lmax
from gi.sh.environment import compute_sh, write_sh_outputs


def cmd_devices(args: argparse.Namespace) -> int:
    devices = list_devices()
    chosen = select_device(args.device)
    for i, d in enumerate(devices):
        mark = "*" if d.int_ptr == chosen.int_ptr else " "
        kind = "GPU" if d.type & 4 else "CPU" if d.type & 2 else "other"
        print(f"{mark} {i}: {device_label(d)} [{kind}, {d.max_compute_units} compute units, "
              f"{d.global_mem_size / 2**30:.1f} GiB, {d.version.strip()}]")
    print(f"using {device_label(chosen)} (override with --device or GI_DEVICE: index or name)")
    return 0


def run_sh(env: EnvMap, args: argparse.Namespace, out_dir: Path | None) -> int:
    if env.repaired:
        warn(f"{env.repaired} texels were NaN, Inf or negative and were set to 0")
    rt = get_runtime(args.device)
    result = compute_sh(rt, env, args.lmax, args.window, args.method)
    if out_dir is not None:
        files = write_sh_outputs(rt, result, out_dir, args.alm_size, args.alm)
        info(f"wrote {', '.join(str(f) for f in files)}", args.json)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        info(f"{env.layout.kind} {env.layout.n}, lmax {result.lmax}, window {result.window_name},"
             f" projected in {1e3 * result.timings['projection_s']:.1f} ms on {rt.label}")
    return 0


def cmd_sh(args: argparse.Namespace) -> int:
    check_lmax(args.lmax)
    if not 2 <= args.alm_size <= 4096:
        raise SettingError("alm_size", args.alm_size, "out of range: use 2..4096")
    env = load_envmap(args.envmap, args.layout)
    out_dir = Path(args.output) if args.output else None  # files only where asked for
    code = run_sh(env, args, out_dir)
    if out_dir is None and not args.json:
        info("no -o given: nothing written (-o DIR writes sh.json, the A_lm table, the "
             "irradiance map and previews; --json prints the coefficients)")
    return code


def add_sh_options(p: argparse.ArgumentParser, lmax: int, window: str) -> None:
    p.add_argument("--lmax", type=int, default=lmax, help="SH band limit, 0..8")
    p.add_argument("--window", default=window, choices=["none", "hann", "lanczos", "auto"],
                   help="deringing window (auto: the mildest that keeps E >= 0)")
    p.add_argument("--method", default="onthefly", choices=["onthefly", "table"],
                   help="evaluate Y_lm per texel, or read the paper's Y_lm dw table")
    p.add_argument("--alm", default="analytic", choices=["analytic", "numeric"],
                   help="A_lm table: Ahat_l Y_lm(n), or the paper's eq. 9 sum")
    p.add_argument("--alm-size", type=int, default=64, help="A_lm normal-map side M")
    p.add_argument("--json", action="store_true",
                   help="print sh.json to stdout (and nothing else there)")


def add_commands(sub) -> None:
    p = sub.add_parser("devices", help="list OpenCL devices and the one gi uses")
    p.set_defaults(func=cmd_devices)

    p = sub.add_parser("sh", help="SH coefficients and irradiance of an environment map")
    p.add_argument("envmap", help=".exr or .hdr: equirect 2N x N, paraboloid N x 2N, cube strip")
    p.add_argument("--layout", default="auto",
                   choices=["auto", "equirect", "cube", "paraboloid"],
                   help="the map's layout (auto: from the image's shape)")
    p.add_argument("-o", "--output", default=None,
                   help="output folder (default: none: files are written only with -o)")
    add_sh_options(p, lmax=2, window="none")
    p.set_defaults(func=cmd_sh)
