"""Reading a user's files (rig files, scenarios, sweeps) safely: regular files of bounded size,
TOML parsed, never evaluated, nested to a bounded depth. What the tables may hold is the one
schema's (wbc.base.schema): a typo in a file is a one-line :class:`~wbc.base.errors.InputError`
naming the key, the file and what was expected, instead of a silently ignored setting.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from .errors import InputError


MAX_CONFIG_BYTES = 1 << 20   # a scenario or rig file: 1 MiB (the shipped ones are ~2 KiB)
MAX_CONFIG_DEPTH = 16        # tables and arrays nested (the schema needs 4)


def regular_file(path: Path, what: str = "file") -> os.stat_result:
    """The status of `path`, a regular file; devices, FIFOs and folders are refused before they
    are opened (a FIFO would block, /dev/zero never ends), in one line naming `what` was expected."""
    try:
        info = path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file: expected a {what}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{path}: not a regular file: expected a {what}")
    return info


def read_regular_file(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of a regular file (regular_file) of at most `limit` bytes."""
    path = Path(path)
    info = regular_file(path, what)
    if info.st_size > limit:
        raise InputError(f"{path}: {info.st_size} bytes: expected a {what} of at most {limit} bytes")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    if len(data) > limit:   # it grew since stat
        raise InputError(f"{path}: more than {limit} bytes: expected a {what} of at most {limit} bytes")
    return data


def _depth(value, limit: int) -> int:
    """Nesting depth of parsed TOML (tables and arrays), counted without recursion up to `limit` + 1."""
    deepest, todo = 0, [(value, 0)]
    while todo:
        node, d = todo.pop()
        deepest = max(deepest, d)
        if deepest > limit:
            break
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        todo.extend((c, d + 1) for c in children if isinstance(c, (dict, list)))
    return deepest


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file (a regular file of at most MAX_CONFIG_BYTES, nested at most
    MAX_CONFIG_DEPTH deep); a missing, unreadable, oversized or malformed file is an InputError."""
    path = Path(path)
    data = read_regular_file(path, MAX_CONFIG_BYTES, "TOML file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: cannot read it (not UTF-8: {exc.reason} at byte {exc.start})") from None
    try:
        parsed = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deep: expected at most {MAX_CONFIG_DEPTH} levels "
                         "of tables and arrays") from None
    if _depth(parsed, MAX_CONFIG_DEPTH) > MAX_CONFIG_DEPTH:
        raise InputError(f"{path}: nested too deep: expected at most {MAX_CONFIG_DEPTH} levels "
                         "of tables and arrays")
    return parsed
