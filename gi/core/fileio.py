"""Atomic writes and image files (EXR, HDR, PNG).

Every output is written to a temporary file in the target folder and renamed over the final
name, so a crash or Ctrl-C leaves either the old file or the new one, never half of one.
Image formats go through OpenImageIO (a maintained reader: no hand-written RGBE or EXR code).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from gi.core.errors import GiError


def umask() -> int:
    """The process's file-mode mask (reading it means setting it: it is set straight back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success rename it to `path`."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    except OSError as err:  # -o at a file, /proc, a read-only folder, a full disk
        raise GiError(f"{path.parent}: cannot write there ({err.strerror or err})") from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask())  # mkstemp makes 0600; outputs get the usual mode
        os.replace(tmp, path)
    except OSError as err:  # a full disk while writing: the old file stays
        raise GiError(f"{path}: cannot write it ({err.strerror or err})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def referenced_path(folder: Path, ref: str, what: str, allow_outside: bool = False) -> Path:
    """The file a scene refers to (an MTL library, a mesh, an environment map), relative to
    the scene's folder. References that leave it (an absolute path, `..`, a `file:` URI, a link
    out) are refused unless `allow_outside`: scenes from others must not read /etc/passwd."""
    folder = Path(folder)
    uri = ref.lower().startswith("file:")
    given = Path(ref[5:] if uri else ref)
    target = folder / given  # an absolute path replaces the folder
    if not allow_outside and (uri or given.is_absolute()
                              or not target.resolve().is_relative_to(folder.resolve())):
        raise GiError(f"{what} {ref!r} leaves the scene's folder {folder}: refused "
                      "(--allow-outside-files reads it)")
    return target


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    write_bytes_atomic(path, text.encode())


def write_json_atomic(path: str | os.PathLike, obj) -> None:
    """JSON as the standard has it: NaN and Infinity are not JSON, and are never written."""
    try:
        text = json.dumps(obj, indent=2, allow_nan=False)
    except ValueError:
        raise GiError(f"{path}: not written: it would hold NaN or Infinity (inputs are checked "
                      "for that, so this is a bug in gi: please report it)") from None
    write_text_atomic(path, text + "\n")


def _oiio():
    import OpenImageIO as oiio

    return oiio


def load_codecs() -> None:
    """Import the image codecs now (OpenImageIO; Pillow and the plugins its first save loads),
    not at the first image: the preview's child does this while it waits to be told."""
    from PIL import Image

    _oiio()
    Image.preinit()


def _read_pixels(path: Path) -> np.ndarray:
    """H×W×C float32 pixels of an image file, or a one-line GiError."""
    return _read_buffer(path)[0]


def _read_buffer(path: Path) -> tuple[np.ndarray, tuple[str, ...]]:
    """(H×W×C float32 pixels, their channel names) of an image file, or a one-line GiError."""
    if not path.is_file():
        raise GiError(f"{path}: no such file")
    oiio = _oiio()
    try:
        buf = oiio.ImageBuf(str(path))
        pixels = None if buf.has_error else buf.get_pixels(oiio.FLOAT)
        problem = _error_text(buf) if buf.has_error or pixels is None else ""
        names = () if problem else tuple(buf.spec().channelnames)
    except Exception as err:  # the reader's own failure on a mangled file
        problem = f"{type(err).__name__}"
        pixels = None
    if problem or pixels is None or getattr(pixels, "ndim", 0) != 3:
        raise GiError(f"{path}: cannot read image ({problem or 'no pixels'})")
    return pixels, names


def _error_text(buf) -> str:
    try:
        return _first_line(buf.geterror())
    except Exception:  # a message that is not even text (seen on corrupted EXR headers)
        return "unreadable error message"


def read_image(path: str | os.PathLike) -> np.ndarray:
    """A float32 H×W×3 linear RGB array from an .exr or .hdr file."""
    path = Path(path)
    if path.suffix.lower() not in (".exr", ".hdr"):
        raise GiError(f"{path}: unsupported image type {path.suffix!r}: give an .exr or .hdr file")
    if not path.is_file():
        raise GiError(f"{path}: no such file")
    with open(path, "rb") as f:
        head = f.read(4)
    if not (head.startswith(b"\x76\x2f\x31\x01") or head.startswith(b"#?")):  # EXR, RGBE
        raise GiError(f"{path}: not an OpenEXR or Radiance HDR file inside (whatever its name "
                      "says): give an .exr or .hdr file")
    pixels = _read_pixels(path)
    channels = pixels.shape[2]
    if channels == 1:
        pixels = np.repeat(pixels, 3, axis=2)
    elif channels >= 3:
        pixels = pixels[:, :, :3]
    else:
        raise GiError(f"{path}: {channels} channels: an environment map needs 1, 3 or 4")
    return np.ascontiguousarray(pixels, dtype=np.float32)


def read_image_channels(path: str | os.PathLike, channels: int) -> np.ndarray:
    """A float32 H×W×channels array from a file that must have exactly that many channels."""
    path = Path(path)
    pixels = _read_pixels(path)
    if pixels.shape[2] != channels:
        raise GiError(f"{path}: {pixels.shape[2]} channels where {channels} were expected")
    return np.ascontiguousarray(pixels, dtype=np.float32)


def read_named_channels(path: str | os.PathLike, *layouts: tuple[str, ...]
                        ) -> tuple[np.ndarray, int]:
    """(a float32 H×W×C array of an EXR's channels in the order of the first of `layouts` whose
    names it has, which layout that was). EXR keeps channels sorted by name, and readers may
    give them in another order: they are taken by name."""
    path = Path(path)
    pixels, have = _read_buffer(path)
    for k, names in enumerate(layouts):
        if set(names) <= set(have):
            picked = pixels[..., [have.index(n) for n in names]]
            return np.ascontiguousarray(picked, dtype=np.float32), k
    raise GiError(f"{path}: not the channels expected (it has {', '.join(have) or 'none'})")


# the largest finite half float: where a value passes it, an EXR asked for in half is written
# in float instead (a sun in lux gives E ~ 1e5)
HALF_MAX = 65504.0


def fits_half(pixels: np.ndarray) -> bool:
    """Whether every value is a finite half float (write_exr's half=True writes them so)."""
    return float(np.abs(pixels).max(initial=0.0)) <= HALF_MAX


def write_exr(path: str | os.PathLike, pixels: np.ndarray,
              channel_names: list[str] | None = None, finite: bool = True,
              metadata: dict[str, str] | None = None, half: bool = False) -> bool:
    """Write an H×W×C float32 array as a float EXR, atomically. `finite`: refuse NaN and Inf
    (every output of gi; only a test that makes bad input on purpose says False). `metadata`:
    string attributes of the header (what the pixels are, in which units). `half`: 16-bit
    floats where every value fits them (HALF_MAX). Returns whether it wrote half floats."""
    oiio = _oiio()
    pixels = np.ascontiguousarray(pixels, dtype=np.float32)
    if finite and not np.isfinite(pixels).all():
        raise GiError(f"{path}: not written: {int((~np.isfinite(pixels)).sum())} values are NaN "
                      "or infinite (inputs are checked for that, so this is a bug in gi: please "
                      "report it)")
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    h, w, c = pixels.shape
    half = half and fits_half(pixels)
    spec = oiio.ImageSpec(w, h, c, oiio.HALF if half else oiio.FLOAT)
    if channel_names is not None:
        spec.channelnames = tuple(channel_names)
    for key, value in (metadata or {}).items():
        spec.attribute(key, str(value))
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            raise GiError(f"{path}: cannot write EXR ({_first_line(oiio.geterror())})")
        ok = out.write_image(pixels)
        out.close()
        if not ok:
            raise GiError(f"{path}: cannot write EXR ({_first_line(oiio.geterror())})")
    return half


def png_bytes(pixels: np.ndarray) -> bytes:
    """An 8-bit PNG of (H, W, 3|4) uint8 pixels (RGB or RGBA)."""
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(pixels, dtype=np.uint8)).save(out, format="PNG")
    return out.getvalue()


def write_png(path: str | os.PathLike, rgb8: np.ndarray) -> None:
    """Write an H×W×3 uint8 array as PNG, atomically."""
    write_bytes_atomic(path, png_bytes(rgb8))


def _first_line(text: str) -> str:
    text = (text or "").strip()
    return text.splitlines()[0] if text else ""
