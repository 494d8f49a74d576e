"""OpenCL runtime: device choice, build errors, the binary cache, no platform."""

import os

import pyopencl as cl
import pytest

import gi.core.runtime as runtime
from gi.core.errors import GiError


def test_lists_and_selects_a_device():
    devices = runtime.list_devices()
    assert devices
    chosen = runtime.select_device(None)
    assert chosen.int_ptr in [d.int_ptr for d in devices]


def test_device_by_index_name_and_environment(monkeypatch):
    first = runtime.list_devices()[0]
    assert runtime.select_device("0").int_ptr == first.int_ptr
    word = first.name.split()[0]
    assert runtime.select_device(word.lower()).int_ptr == first.int_ptr
    monkeypatch.setenv(runtime.DEVICE_ENV, "0")
    assert runtime.select_device(None).int_ptr == first.int_ptr


@pytest.mark.parametrize("spec", ["99", "no-such-device-anywhere"])
def test_bad_device_choice_is_one_line(spec):
    with pytest.raises(GiError) as err:
        runtime.select_device(spec)
    assert "\n" not in str(err.value) and "gi-bake devices" in str(err.value)


def test_no_platform_says_how_to_install_pocl(monkeypatch):
    def no_platforms():
        raise cl.LogicError("clGetPlatformIDs failed: PLATFORM_NOT_FOUND_KHR")

    monkeypatch.setattr(cl, "get_platforms", no_platforms)
    with pytest.raises(GiError, match="pocl-binary-distribution") as err:
        runtime.list_devices()
    assert "\n" not in str(err.value)


class FakeDevice:
    """What select_device reads of a device: its type, platform and version strings."""

    def __init__(self, kind: int, version: str):
        self.type, self.version, self.int_ptr, self.name = kind, version, id(self), "fake"


# PoCL's version string names the LLVM target it builds for after "HSTR:"; "generic" is what
# PoCL 3.0 (LLVM 14) reports on an AMD Zen 5 (family 26), where every build then fails
POCL_ZEN5 = "OpenCL 3.0 PoCL HSTR: pthread-x86_64-unknown-linux-gnu-generic"
POCL_ZEN3 = "OpenCL 3.0 PoCL HSTR: pthread-x86_64-unknown-linux-gnu-znver3"
POCL_ARM = "OpenCL 3.0 PoCL HSTR: pthread-aarch64-unknown-linux-gnu-generic"


def test_pocl_that_cannot_name_the_cpu_is_passed_over(monkeypatch):
    cpu = cl.device_type.CPU
    unusable, other = FakeDevice(cpu, POCL_ZEN5), FakeDevice(cpu, "OpenCL 3.1 (Build 0)")
    assert runtime.cannot_compile(unusable)
    assert not runtime.cannot_compile(FakeDevice(cpu, POCL_ZEN3))
    assert not runtime.cannot_compile(FakeDevice(cpu, POCL_ARM))  # aarch64 knows "generic"
    monkeypatch.delenv(runtime.DEVICE_ENV, raising=False)
    monkeypatch.setattr(runtime, "list_devices", lambda: [unusable, other])
    assert runtime.select_device(None) is other
    assert runtime.select_device("0") is unusable  # a device named is the user's choice
    monkeypatch.setattr(runtime, "list_devices", lambda: [unusable])
    assert runtime.select_device(None) is unusable  # then get_program says why, in one line


def test_build_failure_shows_compiler_log(rt, tmp_path, monkeypatch):
    (tmp_path / "broken.cl").write_text("__kernel void k(__global float *x) { x[0] = y; }\n")
    monkeypatch.setattr(runtime, "kernel_dir", lambda: tmp_path)
    with pytest.raises(GiError) as err:
        runtime.get_program(rt, "broken.cl")
    text = str(err.value)
    assert "broken.cl" in text and "undeclared identifier" in text  # the compiler's own words


def test_includes_are_inlined_once(tmp_path, monkeypatch):
    (tmp_path / "a.cl").write_text('#include "b.cl"\n#include "b.cl"\nA\n')
    (tmp_path / "b.cl").write_text("B\n")
    monkeypatch.setattr(runtime, "kernel_dir", lambda: tmp_path)
    assert runtime.expand_source("a.cl").split() == ["B", "A"]


def _spy_on_program(monkeypatch, note) -> None:
    """cl.Program as it is, `note(args)` called before each one is made."""
    real_program = cl.Program

    def spy(*args):
        note(args)
        return real_program(*args)

    monkeypatch.setattr(cl, "Program", spy)


def test_binaries_are_cached_on_disk(rt, tmp_path, monkeypatch):
    monkeypatch.setenv(runtime.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(runtime, "_programs", {})
    runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 3})
    binaries = list((tmp_path / "kernels").glob("*.bin"))
    assert len(binaries) == 1
    # A new process (simulated by an empty in-memory cache) loads the binary, not the source.
    monkeypatch.setattr(runtime, "_programs", {})
    built = []
    _spy_on_program(monkeypatch, lambda args: built.append(len(args)))
    runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 3})
    assert built == [3]  # Program(context, devices, binaries): from the binary
    # Other defines are another program with another key.
    runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 4})
    assert len(list((tmp_path / "kernels").glob("*.bin"))) == 2


def _locked_elsewhere(path) -> bool:
    """Whether another open file of `path` cannot take its lock now: flock(2) treats each open
    file description on its own, as it treats another process's."""
    fcntl = pytest.importorskip("fcntl")
    fd = os.open(path, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def test_builds_and_loads_hold_the_programs_lock(rt, tmp_path, monkeypatch):
    """PoCL 3.0 fails a build, empty log, when two processes build or load one program at once
    (pocl#1480; CI met it): while cl.Program is made and built, its key's lock is held."""
    monkeypatch.setenv(runtime.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(runtime, "_programs", {})
    runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 3})
    (lock,) = (tmp_path / "kernels").glob("*.lock")
    assert lock.with_suffix(".bin").is_file()
    assert not _locked_elsewhere(lock)  # released once built
    held = []
    _spy_on_program(monkeypatch, lambda args: held.append(_locked_elsewhere(lock)))
    monkeypatch.setattr(runtime, "_programs", {})
    runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 3})  # from the binary
    lock.with_suffix(".bin").write_bytes(b"not a binary")
    monkeypatch.setattr(runtime, "_programs", {})
    runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 3})  # a bad binary, then the source
    assert held == [True, True, True]
    assert not _locked_elsewhere(lock)


def test_programs_are_built_once_per_process(rt):
    a = runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 2})
    assert runtime.get_program(rt, "sh_basis.cl", {"SH_LMAX": 2}) is a
    assert a.sh_basis_eval is a.sh_basis_eval  # kernels are made once too


def test_allocation_refused_before_it_happens(rt):
    with pytest.raises(GiError, match="lower lmax"):
        runtime.check_allocation(rt, 1 << 62, "lmax")


def test_launches_are_short_and_cover_every_item():
    """Each launch holds at most LAUNCH_WORK rays (so Ctrl-C is answered within one), and the
    pieces cover the work-items once, in order."""
    from gi.core.runtime import LAUNCH_WORK, launch_ranges

    for count, work, pieces in [(171825, 256, 32), (171825, 65536, 1), (10, 4, 32), (1, 1, 1),
                                (5_000_000, 1, 1)]:
        ranges = launch_ranges(count, work, pieces)
        assert ranges[0][0] == 0 and sum(n for _, n in ranges) == count
        assert all(a + n == b for (a, n), (b, _) in zip(ranges, ranges[1:]))
        assert all(n * work <= max(LAUNCH_WORK, 64 * work) for _, n in ranges)
        assert len(ranges) >= min(pieces, -(-count // 1024))
