"""Writing files so that nothing is lost: atomically, and as a set (strict JSON: wbc.base.jsonio).

Every file wbc writes goes to a temporary name in its folder and is renamed into place once
it is complete and synced, so a crash, a full disk or a signal never leaves half a file and a
failed write leaves the old file as it was; an error names the file it was writing.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import InputError


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()


def _named(exc: OSError, path: Path) -> OSError:
    """The OSError of writing `path`, naming it (a full disk says which file it stopped)."""
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def _write_synced(fd: int, write) -> None:
    with os.fdopen(fd, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write(path: Path, write: Callable) -> None:
    """Call write(file) on a temporary file beside `path`, then rename it onto `path`
    (with the permissions a plain open() would give), so a crash never leaves half a file
    and a failed write leaves the old file as it was. An OSError names `path`."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as exc:
        raise _named(exc, path) from None
    os.fchmod(fd, FILE_MODE)
    try:
        _write_synced(fd, write)
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise _named(exc, path) from None
        raise


RUN_FILES = ("run.npz", "summary.json", "fig4.png", "sway.html")   # the outputs of one `wbc sway`


def write_set(out: Path, writers: dict[str, Callable], family: tuple[str, ...] = RUN_FILES,
              optional: tuple[str, ...] = (), hurried: Callable[[], bool] = lambda: False) -> dict[str, Path]:
    """Write the files of one run as a set: each `writers[name](file)` into a temporary folder
    inside `out`, and only when all are written, every file of `family` that is not in the set
    is removed (a stopped run leaves no figure of the previous run beside its log) and the new
    ones are renamed into place. A writer named in `optional` is skipped once `hurried()` (a
    signal asks the command to end). A failure leaves `out` as it was; an OSError names the file."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".wbc-", dir=out))
    writers = dict(writers)
    try:
        for name, write in list(writers.items()):
            if name in optional and hurried():
                del writers[name]
                continue
            try:
                fd = os.open(tmp / name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, FILE_MODE)
                os.fchmod(fd, FILE_MODE)
                _write_synced(fd, write)
            except OSError as exc:
                raise _named(exc, out / name) from None
        for name in family:
            if name not in writers:
                (out / name).unlink(missing_ok=True)
        for name in writers:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {name: out / name for name in writers}


def check_output_folder(out: Path, flag: str = "--out") -> None:
    """Before any work: `out` is (or can be made) a folder this process can write into."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{flag} {out}: not a folder: expected a folder for the run's files")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise InputError(f"{flag} {out}: cannot write there ({exc.strerror or exc})") from None
