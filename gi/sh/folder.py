"""`ShFolder`: the one reader and writer of an SH output folder (`gi-bake sh -o DIR`, and a
demo's `sh/`), as `gi.output.folder.BakeFolder` is of a bake's:

    sh.json        L_lm (windowed), the convention, the window; Filament's prescaled form
    ylm_dw.exr     the Y_lm dw table of the input's layout (paper eq. 6), a channel per k
    alm.exr        the A_lm table over a paraboloid normal map (paper eq. 9), a channel per k
    alm_rgba.exr   the same packed four coefficients to an RGBA texel (docs/conventions.md)
    preview.png    the environment and its irradiance side by side

Each file is written atomically (gi.core.fileio).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import read_image_channels, write_exr, write_json_atomic, write_png

SH_JSON, YLM_DW, ALM, ALM_RGBA, PREVIEW = ("sh.json", "ylm_dw.exr", "alm.exr", "alm_rgba.exr",
                                           "preview.png")

# how every SH file gi writes (sh.json, probes.json) states its coefficients
CONVENTION = (
    "real orthonormal SH, index k = l(l+1)+m, z polar axis (cos theta = z, phi = atan2(y, x)), "
    "no Condon-Shortley phase, evaluated on glTF world directions (+Y up); coefficients are "
    "radiance L_lm = integral of L(w) Y_lm(w) dw; irradiance E(n) = sum_lm Ahat_l L_lm Y_lm(n); "
    "lmax 2 equals three.js SphericalHarmonics3 / LightProbe order and scale"
)


class ShFolder:
    """An SH output folder: `path` and its files, read and written by name."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"ShFolder({str(self.path)!r})"

    def file(self, name: str) -> Path:
        return self.path / name

    # --- reading ----------------------------------------------------------------------------

    def looks_like_sh(self) -> bool:
        return self.file(SH_JSON).is_file()

    def coefficients(self) -> tuple[np.ndarray, int]:
        """((K, 3) L_lm as written, windowed; lmax), or a one-line error."""
        path = self.need(SH_JSON)
        try:
            data = json.loads(path.read_text())
            coeffs = np.asarray(data["coefficients"], float).reshape(-1, 3)
            lmax = int(data["lmax"])
        except (ValueError, KeyError, TypeError) as err:
            raise GiError(f"{path}: not an sh.json file ({err})") from None
        if len(coeffs) != (lmax + 1) ** 2 or not np.all(np.isfinite(coeffs)):
            raise GiError(f"{path}: expected {(lmax + 1) ** 2} finite coefficients")
        return coeffs, lmax

    def alm_rgba(self, coefficients: int) -> np.ndarray:
        """(G*M, 2M, 4) the packed A_lm texture, checked to hold `coefficients` of them."""
        path = self.need(ALM_RGBA)
        tex = read_image_channels(path, 4)
        groups = -(-coefficients // 4)
        m = tex.shape[1] // 2
        if tex.shape[0] != groups * m or tex.shape[1] != 2 * m:
            raise GiError(f"{path}: a {tex.shape[1]}x{tex.shape[0]} texture does not hold "
                          f"{coefficients} coefficients")
        return tex

    def need(self, name: str) -> Path:
        """The path of file `name`, or a one-line error where it is missing."""
        path = self.file(name)
        if not path.is_file():
            raise GiError(f"{self.path}: no {name} (nor a bake's radiance.exr) here: give a "
                          "folder written by `gi-bake bake`, `demo` or `sh`")
        return path

    # --- writing ----------------------------------------------------------------------------

    def write_sh(self, document: dict) -> Path:
        write_json_atomic(self.file(SH_JSON), document)
        return self.file(SH_JSON)

    def write_ylm_dw(self, image: np.ndarray, channels: list[str]) -> Path:
        write_exr(self.file(YLM_DW), image, channels)
        return self.file(YLM_DW)

    def write_alm(self, image: np.ndarray, channels: list[str]) -> Path:
        write_exr(self.file(ALM), image, channels)
        return self.file(ALM)

    def write_alm_rgba(self, image: np.ndarray) -> Path:
        write_exr(self.file(ALM_RGBA), image)
        return self.file(ALM_RGBA)

    def write_preview(self, rgb8: np.ndarray) -> Path:
        write_png(self.file(PREVIEW), rgb8)
        return self.file(PREVIEW)
