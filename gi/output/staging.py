"""A folder of gi's written whole: filled in a hidden sibling, locked against a second writer,
swapped in by two renames when complete (gi.output.folder.writing_bake says what a reader sees;
gi.output.web writes its site the same way)."""

from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gi.core.errors import GiError
from gi.core.fileio import umask


@contextmanager
def writing_folder(out: str | Path, markers: set[str], owned: set[str],
                   what: str) -> Iterator[Path]:
    """A folder of gi's written whole (see writing_bake): `markers` are the files that say an
    existing folder is one of this kind (any other non-empty folder is refused), `owned` the
    names the new one replaces; every other file of the old folder moves over."""
    out = Path(out).absolute()
    _check_target(out, markers, what)
    with _locked(out):
        for stale in [*out.parent.glob(f".{out.name}.new-*"),
                      *out.parent.glob(f".{out.name}.old-*")]:  # left by a killed writer
            shutil.rmtree(stale, ignore_errors=True)
        try:
            staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
        except OSError as err:
            raise GiError(f"{out}: cannot write there ({err.strerror})") from None
        try:
            os.chmod(staging, 0o777 & ~umask())  # mkdtemp makes 0700
            yield staging
            _swap_in(staging, out, owned)
        finally:
            shutil.rmtree(staging, ignore_errors=True)


def _check_target(out: Path, markers: set[str], what: str) -> None:
    if out.exists() and not out.is_dir():
        raise GiError(f"{out}: exists and is not a folder: give a folder for the {what}")
    if out.is_dir():
        try:
            names = {p.name for p in out.iterdir() if not p.name.startswith(".")}
        except OSError as err:
            raise GiError(f"{out}: cannot read it ({err.strerror})") from None
        if names and not (markers & names):
            raise GiError(f"{out}: a folder that holds other files than a {what}'s: give a new "
                          f"or empty folder, or an earlier {what}'s")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise GiError(f"{out.parent}: cannot make the folder ({err.strerror})") from None


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    lock = out.parent / f".{out.name}.gi-lock"
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise GiError(f"{out}: cannot write there ({err.strerror})") from None
    busy = GiError(f"{out}: another gi-bake is writing this folder now; wait for it or give "
                   "another -o")
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise busy from None
        try:  # the lock is the file at this path now, not one its last holder removed
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            raise busy
        try:
            yield
        finally:
            lock.unlink(missing_ok=True)  # while held: a later writer makes a new one
    finally:
        os.close(fd)


def _swap_in(staging: Path, out: Path, owned: set[str]) -> None:
    if not out.is_dir():
        os.replace(staging, out)
        return
    made = {p.name for p in staging.iterdir()}
    for p in out.iterdir():  # what the new one does not make: a bake's cache, the user's files
        if p.name not in made and p.name not in owned:
            os.replace(p, staging / p.name)
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.replace(out, old / "previous")
    os.replace(staging, out)
    shutil.rmtree(old, ignore_errors=True)
