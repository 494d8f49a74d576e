"""Nothing lost: an interrupted bake (SIGINT, SIGTERM) leaves the previous outputs intact."""

import hashlib
import signal
import subprocess
import sys
import time

import pytest


def _digests(folder):
    """The bake's outputs (not its stage cache, which a new bake may refresh)."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()
            if p.is_file()}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_bake_keeps_the_previous_outputs(tmp_path, sig):
    out = tmp_path / "bake"
    base = [sys.executable, "-m", "gi", "bake", "builtin:cornell", "-o", str(out), "--quiet"]
    first = subprocess.run(base + ["--resolution", "64", "--directions", "16"],
                           capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    before = _digests(out)
    # a bake long enough to be stopped in the middle of its trace
    slow = subprocess.Popen(base + ["--resolution", "512", "--directions", "2048",
                                    "--light-samples", "2048"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    slow.send_signal(sig)
    _, err = slow.communicate(timeout=300)
    assert slow.returncode == 128 + sig, err  # 130 for SIGINT, 143 for SIGTERM
    assert "interrupted" in err and err.count("\n") == 1
    assert _digests(out) == before  # every earlier output intact, nothing half-written
    # no temporary files left (they start with a dot; the stage cache is a folder), and no
    # half-made bake folder beside it (gi.output.folder.writing_bake)
    assert not [p for p in out.rglob("*") if p.is_file() and p.name.startswith(".")]
    assert not list(tmp_path.glob(".bake.new-*"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_while_starting_is_one_line(tmp_path, sig):
    """Ctrl-C in the first second, while numpy and OpenCL still load: one line, 130/143.
    A signal that lands before Python has run gi's entry point at all (a loaded machine can
    take 0.3 s to get there) kills the interpreter by its default action, -sig, before any of
    gi runs: then it is sent again, later."""
    for delay in (0.3, 0.6, 1.2):
        slow = subprocess.Popen([sys.executable, "-m", "gi", "bake", "builtin:cornell", "-o",
                                 str(tmp_path / "bake"), "--quiet"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        slow.send_signal(sig)
        _, err = slow.communicate(timeout=300)
        if slow.returncode != -sig:
            break
    assert slow.returncode == 128 + sig, err
    assert "interrupted" in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "bake").exists()
