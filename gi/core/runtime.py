"""OpenCL runtime: device choice, the context cache and kernel programs.

Device choice, in order: the `device` argument (`--device`), the `GI_DEVICE` environment
variable, else the first GPU found, else the first CPU device (PoCL here). A choice is an index
into `list_devices()` or a case-insensitive substring of "platform: device". PoCL on an x86 CPU
newer than its LLVM (PoCL 3.0's LLVM 14 and AMD's Zen 5) names the CPU "generic" and fails
every build: the default passes it over for any other device (scripts/setup.sh installs Intel's
CPU runtime there).

Programs are built once per process and device (the only global state in gi), and their
binaries are cached on disk keyed by a hash of the full source (after `#include` expansion),
the build options and the device/driver identity. `GI_CACHE_DIR` moves the cache.

Builds of one program are serialised across processes by a lock file beside its binary: PoCL
3.0 (the wheel on PyPI) rewrites its own cache's files non-atomically, so two processes that
build or load the same program at once can fail with an empty log (pocl/pocl#1480, fixed only
in PoCL 6). Two cold bakes started together (CI, a batch farm, Dask workers) met it.
"""

from __future__ import annotations

import hashlib
import os
import re
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Iterator

try:
    import fcntl
except ImportError:  # Windows: no flock; its runtimes do not share PoCL's cache
    fcntl = None

os.environ.setdefault("PYOPENCL_NO_CACHE", "1")  # gi keeps its own binary cache, below

import pyopencl as cl  # noqa: E402

from gi.core.errors import GiError  # noqa: E402
from gi.core.fileio import write_bytes_atomic  # noqa: E402

DEVICE_ENV = "GI_DEVICE"
CACHE_ENV = "GI_CACHE_DIR"

_NO_PLATFORM = (
    "no OpenCL platform found: `pip install pocl-binary-distribution` gives a CPU device, "
    "or install your GPU vendor's OpenCL driver"
)


@dataclass(frozen=True)
class Runtime:
    """A device with its context and in-order queue."""

    device: cl.Device
    context: cl.Context
    queue: cl.CommandQueue

    @property
    def label(self) -> str:
        return device_label(self.device)

    @property
    def is_cpu(self) -> bool:
        return bool(self.device.type & cl.device_type.CPU)


def device_label(device: cl.Device) -> str:
    return f"{device.platform.name.strip()}: {device.name.strip()}"


def list_devices() -> list[cl.Device]:
    """Every OpenCL device of every platform, in platform order."""
    try:
        platforms = cl.get_platforms()
    except cl.Error:
        raise GiError(_NO_PLATFORM) from None
    devices: list[cl.Device] = []
    for platform in platforms:
        try:
            devices.extend(platform.get_devices())
        except cl.Error:
            continue  # a platform with no usable device is skipped, not fatal
    if not devices:
        raise GiError(_NO_PLATFORM)
    return devices


def cannot_compile(device: cl.Device) -> bool:
    """Whether `device` is PoCL on an x86 CPU its LLVM does not know: it reports the target
    "generic", which that LLVM refuses ("unknown target CPU 'generic'") in every build."""
    version = device.version.strip()
    return "PoCL" in version and "x86_64" in version and version.endswith("-generic")


_UNKNOWN_CPU = ("PoCL's LLVM does not know this CPU and cannot compile for it: install another "
                "CPU OpenCL runtime (`bash scripts/intel_opencl.sh`, then `. "
                ".venv/intel-opencl.env`; scripts/setup.sh does it) or choose a device with "
                "--device / GI_DEVICE (`gi-bake devices`)")


def select_device(spec: str | None = None) -> cl.Device:
    """The device named by `spec` (or `$GI_DEVICE`), else a GPU, else a CPU."""
    devices = list_devices()
    spec = spec if spec not in (None, "") else os.environ.get(DEVICE_ENV, "")
    if spec:
        if spec.isdigit():
            index = int(spec)
            if index >= len(devices):
                raise GiError(
                    f"device {index} does not exist: there are {len(devices)} "
                    "(see `gi-bake devices`)"
                )
            return devices[index]
        matches = [d for d in devices if spec.lower() in device_label(d).lower()]
        if not matches:
            raise GiError(f"no OpenCL device matches {spec!r} (see `gi-bake devices`)")
        return matches[0]
    for kind in (cl.device_type.GPU, cl.device_type.CPU):
        for device in devices:
            if device.type & kind and not cannot_compile(device):
                return device
    return devices[0]  # get_program says why where it cannot compile


class Kernels:
    """A built program whose kernels are made once and reused (`prg.name(queue, ...)`)."""

    def __init__(self, program: cl.Program):
        self.program = program
        self._kernels: dict[str, cl.Kernel] = {}

    def __getattr__(self, name: str) -> cl.Kernel:
        if name.startswith("_"):
            raise AttributeError(name)
        if name not in self._kernels:
            self._kernels[name] = cl.Kernel(self.program, name)
        return self._kernels[name]


_runtimes: dict[str, Runtime] = {}
_programs: dict[tuple[int, str, str], Kernels] = {}


def get_runtime(spec: str | None = None) -> Runtime:
    """The cached runtime of the selected device (one context per device per process)."""
    device = select_device(spec)
    key = device_label(device) + f"#{device.int_ptr}"
    if key not in _runtimes:
        context = cl.Context([device])
        _runtimes[key] = Runtime(device, context, cl.CommandQueue(context))
    return _runtimes[key]


def kernel_dir() -> Path:
    """Where the .cl sources are: inside the installed package (the wheel ships them)."""
    return Path(str(resources.files("gi.kernels")))


_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)


def expand_source(name: str, seen: set[str] | None = None) -> str:
    """The kernel file `name` with its `#include "x.cl"` lines inlined once each.

    Inlining (instead of `-I`) makes the cache key cover every line that is compiled.
    """
    seen = set() if seen is None else seen
    if name in seen:
        return ""
    seen.add(name)
    path = kernel_dir() / name
    try:
        text = path.read_text()
    except OSError:
        raise GiError(f"kernel source {path} is missing: reinstall gi") from None
    return _INCLUDE.sub(lambda m: expand_source(m.group(1), seen), text)


def cache_root() -> Path:
    """gi's on-disk cache (kernel binaries, SH tables): `GI_CACHE_DIR`, else the XDG cache."""
    return Path(os.environ.get(CACHE_ENV) or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "gi"))


def _binary_key(device: cl.Device, source: str, options: str) -> str:
    identity = "\n".join(
        [
            device.platform.name,
            device.platform.version,
            device.name,
            device.driver_version,
            cl.VERSION_TEXT,
            options,
            source,
        ]
    )
    return hashlib.sha256(identity.encode()).hexdigest()


@contextmanager
def build_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on `path` (created if need be) across processes; without a
    writable cache folder, or flock, go unlocked (a rebuild, as before, at worst a race)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        fd = None
    try:
        if fd is not None and fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX)  # released by close, or by the process's death
        yield
    finally:
        if fd is not None:
            os.close(fd)


def build_options(defines: dict[str, int | float | str]) -> str:
    # Fixed order so that equal settings give equal cache keys.
    return " ".join(f"-D{k}={v}" for k, v in sorted(defines.items()))


def get_program(
    rt: Runtime, name: str, defines: dict[str, int | float | str] | None = None
) -> Kernels:
    """The built program of kernel file `name` with `-D` defines, from memory, disk or source."""
    options = build_options(defines or {})
    memo = (id(rt.context), name, options)
    if memo in _programs:
        return _programs[memo]
    source = expand_source(name)
    key = _binary_key(rt.device, source, options)
    path = cache_root() / "kernels" / f"{key}.bin"
    program = None
    with build_lock(path.with_suffix(".lock")), warnings.catch_warnings():
        # a compiler's notes on a build that succeeded (Intel's runtime writes some for every
        # kernel) are not the user's business: pyopencl's warning would break a one-line error
        warnings.simplefilter("ignore", cl.CompilerWarning)
        if path.is_file():
            try:
                program = cl.Program(rt.context, [rt.device], [path.read_bytes()]).build(options)
            except cl.Error:
                program = None  # stale or foreign binary: rebuild from source
        if program is None:
            try:
                program = cl.Program(rt.context, source).build(options, devices=[rt.device])
            except cl.RuntimeError as err:
                if "unknown target CPU" in str(err):
                    raise GiError(f"{rt.label}: {_UNKNOWN_CPU}") from None
                raise GiError(f"OpenCL build of kernels/{name} failed on {rt.label}:\n{err}") \
                    from None
        try:
            write_bytes_atomic(path, program.get_info(cl.program_info.BINARIES)[0])
        except OSError:
            pass  # a read-only cache costs a rebuild next time, nothing more
    _programs[memo] = Kernels(program)
    return _programs[memo]


def check_allocation(rt: Runtime, nbytes: int, setting: str) -> None:
    """Refuse, before allocating, a buffer the device cannot hold, naming what to lower."""
    limit = min(rt.device.max_mem_alloc_size, rt.device.global_mem_size // 2)
    if nbytes > limit:
        raise GiError(
            f"needs a {nbytes / 2**20:.0f} MiB buffer but {rt.label} allows "
            f"{limit / 2**20:.0f} MiB: lower {setting}"
        )


def to_device(rt: Runtime, array, writable: bool = False) -> cl.Buffer:
    mf = cl.mem_flags
    flags = (mf.READ_WRITE if writable else mf.READ_ONLY) | mf.COPY_HOST_PTR
    if getattr(array, "nbytes", 1) == 0:  # OpenCL has no empty buffer; the kernel reads none
        return cl.Buffer(rt.context, flags & ~mf.COPY_HOST_PTR, 16)
    return cl.Buffer(rt.context, flags, hostbuf=array)


def device_buffer(rt: Runtime, nbytes: int) -> cl.Buffer:
    return cl.Buffer(rt.context, cl.mem_flags.READ_WRITE, max(int(nbytes), 4))


LAUNCH_WORK = 1 << 23  # rays per kernel launch: ~2 s on 2 CPU cores, far less on a GPU
MIN_LAUNCH = 1024  # work-items: smaller launches cost more in overhead than they show


def launch_ranges(count: int, work_per_item: int, pieces: int = 1) -> list[tuple[int, int]]:
    """(start, n) pieces of `count` work-items, at least `pieces` of them (for progress) and
    each of at most LAUNCH_WORK rays: the host waits for each launch, so Ctrl-C and SIGTERM
    are answered within a launch, never after one giant kernel."""
    per = max(64, LAUNCH_WORK // max(1, work_per_item))
    step = max(1, min(per, max(MIN_LAUNCH, -(-count // max(1, pieces)))))
    return [(s, min(step, count - s)) for s in range(0, count, step)]


def spread(n: int, group: int = 8) -> tuple[tuple[int], tuple[int]]:
    """(global, local) sizes for n work-items in small groups. Left to itself PoCL may put a
    launch of an odd size into a few big groups and leave cores idle (measured: 2x slower)."""
    return (-(-max(n, 1) // group) * group,), (group,)
