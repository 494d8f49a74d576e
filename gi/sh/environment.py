"""The SH irradiance environment map of one environment (paper §4-5), end to end.

environment map -> L_lm (eq. 6, gi.sh.project) -> window -> E(n) = sum L_lm A_lm(n) (eq. 8)
This is what `gi-bake sh` runs; it only strings the stages together and writes their outputs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gi.core.runtime import Runtime
from gi.envmap.layout import Layout, texels_to_image
from gi.envmap.load import EnvMap
from gi.envmap.preview import exposure_for, panorama, panorama_directions, tonemap
from gi.sh.basis import band_of, coeff_count
from gi.sh.folder import CONVENTION, ShFolder
from gi.sh.irradiance import (alm_table_analytic, alm_table_numeric, filament_prescaled,
                              irradiance, pack_rgba)
from gi.sh.project import Projector
from gi.sh.tables import ylm_dw_table
from gi.sh.window import window_weights


@dataclass
class SHResult:
    env: EnvMap
    lmax: int
    coeffs: np.ndarray  # (K, 3) L_lm, unwindowed
    window: np.ndarray  # (lmax + 1,) w_l
    window_name: str
    method: str
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def windowed(self) -> np.ndarray:

        return self.coeffs * self.window[band_of(self.lmax)][:, None]

    def to_json(self) -> dict:
        return {
            "lmax": self.lmax,
            "convention": CONVENTION,
            "coefficients": [[float(c) for c in row] for row in self.windowed],
            "window": self.window_name,
            "window_weights": [float(w) for w in self.window],
            "layout": {"kind": self.env.layout.kind, "n": self.env.layout.n},
            # Filament's IndirectLight.irradiance(sh) form (E / pi, bare polynomials)
            "filament_prescaled": [[float(c) for c in row] for row in
                                   filament_prescaled(self.windowed)] if self.lmax >= 2
            else None,
        }


def compute_sh(rt: Runtime, env: EnvMap, lmax: int, window: str = "none",
               method: str = "onthefly") -> SHResult:
    t0 = time.perf_counter()
    coeffs = Projector(rt, env.layout, lmax, method).project(env.texels)
    t1 = time.perf_counter()
    w, name = window_weights(window, lmax, coeffs)
    return SHResult(env, lmax, coeffs, w, name, method,
                    {"projection_s": t1 - t0, "window_s": time.perf_counter() - t1})


def write_sh_outputs(rt: Runtime, result: SHResult, out_dir: str | Path, alm_size: int = 64,
                     alm_method: str = "analytic") -> list[Path]:
    """Every file of an SH folder (gi.sh.folder.ShFolder lists them)."""
    out = ShFolder(out_dir)
    lmax, k = result.lmax, coeff_count(result.lmax)
    names = [f"Y{i}" for i in range(k)]
    written = [out.write_sh(result.to_json())]
    layout = result.env.layout
    table = ylm_dw_table(rt, layout, lmax).ylm_dw  # (K, T)
    written.append(out.write_ylm_dw(texels_to_image(table.T, layout), names))
    if alm_method == "numeric":
        alm = alm_table_numeric(rt, alm_size, lmax, layout)
    else:
        alm = alm_table_analytic(rt, alm_size, lmax)
    written.append(out.write_alm(texels_to_image(alm.T, Layout("paraboloid", alm_size)), names))
    written.append(out.write_alm_rgba(pack_rgba(alm, alm_size)))
    written.append(out.write_preview(preview_image(rt, result)))
    return written


def preview_image(rt: Runtime, result: SHResult, height: int = 128) -> np.ndarray:
    """The environment and its irradiance (shown as E/pi, a white diffuse surface's radiance)
    side by side, as equirect panoramas with one exposure."""
    env = panorama(result.env.layout, result.env.texels, height)
    e = irradiance(rt, result.coeffs, result.lmax, panorama_directions(height), result.window)
    e = e.reshape(height, 2 * height, 3) / np.pi
    exposure = exposure_for(e)  # the bake preview's rule, on the irradiance half
    gap = np.full((height, 4, 3), 255, np.uint8)
    return np.concatenate([tonemap(env, exposure), gap, tonemap(e, exposure)], axis=1)
