"""Reading TOML configuration (rig files, scenarios) strictly: parsed, never evaluated.

Every table is checked for unknown keys (with a did-you-mean) and every value for its type,
so that a typo in a file is a one-line :class:`~wbc.base.errors.InputError` naming the key, the
file and what was expected, instead of a silently ignored setting.
"""

from __future__ import annotations

import math
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .text import did_you_mean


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


class Table:
    """A TOML table with typed, checked access; `where` names it in error messages."""

    def __init__(self, data: dict[str, Any], where: str, allowed: set[str]):
        if not isinstance(data, dict):
            raise InputError(f"{where}: expected a table, got {type(data).__name__}")
        for key in data:
            if key not in allowed:
                raise InputError(f"{where}: unknown key '{key}'{did_you_mean(key, sorted(allowed), shown=len(allowed))}")
        self.data = data
        self.where = where

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def table(self, key: str, allowed: set[str], required: bool = False) -> "Table":
        if key not in self.data and not required:
            return Table({}, f"{self.where}.{key}", allowed)
        return Table(self._get(key, None, required=True), f"{self.where}.{key}", allowed)

    def tables(self, key: str, allowed: set[str]) -> list["Table"]:
        items = self.data.get(key, [])
        if not isinstance(items, list):
            raise InputError(f"{self.where}.{key}: expected an array of tables, got {type(items).__name__}")
        return [Table(item, f"{self.where}.{key}[{i}]", allowed) for i, item in enumerate(items)]

    def _get(self, key: str, default: Any, required: bool) -> Any:
        if key in self.data:
            return self.data[key]
        if required:
            raise InputError(f"{self.where}: missing key '{key}'")
        return default

    def string(self, key: str, default: str | None = None, required: bool = False) -> str | None:
        value = self._get(key, default, required)
        if value is not None and not isinstance(value, str):
            raise InputError(f"{self.where}.{key} = {value!r}: expected a string")
        return value

    def number(self, key: str, default: float | None = None, required: bool = False,
               positive: bool = False, nonnegative: bool = False,
               within: tuple[float, float] | None = None, unit: str = "") -> float | None:
        """A finite number; `positive` (> 0), `nonnegative` (>= 0) and `within` = (lo, hi)
        (lo <= value <= hi, with `positive` the lower end open) state its physical range."""
        value = self._get(key, default, required)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{self.where}.{key} = {value!r}: expected a finite number")
        if within is not None:
            lo, hi = within
            low_ok = value > lo if positive else value >= lo
            if not (low_ok and value <= hi):
                bracket = "(" if positive else "["
                raise InputError(f"{self.where}.{key} = {value!r}: expected a number in "
                                 f"{bracket}{lo:g}, {hi:g}]{' ' + unit if unit else ''}")
            return float(value)
        if positive and value <= 0:
            raise InputError(f"{self.where}.{key} = {value!r}: expected a number > 0")
        if nonnegative and value < 0:
            raise InputError(f"{self.where}.{key} = {value!r}: expected a number >= 0")
        return float(value)

    def boolean(self, key: str, default: bool | None = None, required: bool = False) -> bool | None:
        value = self._get(key, default, required)
        if value is not None and not isinstance(value, bool):
            raise InputError(f"{self.where}.{key} = {value!r}: expected true or false")
        return value

    def integer(self, key: str, default: int | None = None, required: bool = False,
                minimum: int | None = None, maximum: int | None = None) -> int | None:
        value = self._get(key, default, required)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{self.where}.{key} = {value!r}: expected an integer")
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            want = (f"an integer in {minimum} .. {maximum}" if minimum is not None and maximum is not None
                    else f"an integer >= {minimum}" if minimum is not None else f"an integer <= {maximum}")
            raise InputError(f"{self.where}.{key} = {value!r}: expected {want}")
        return value

    def vector(self, key: str, length: int | None = None, default: Any = None,
               required: bool = False, bound: float | None = None, unit: str = "") -> np.ndarray | None:
        """A flat array of finite numbers; with `bound`, each within [-bound, bound] (`unit`)."""
        value = self._get(key, default, required)
        if value is None:
            return None
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{self.where}.{key} = {value!r}: expected an array of numbers") from None
        if arr.ndim != 1 or (length is not None and arr.size != length):
            want = f"{length} numbers" if length is not None else "a flat array of numbers"
            raise InputError(f"{self.where}.{key} = {value!r}: expected {want}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{self.where}.{key} = {value!r}: expected finite numbers")
        if bound is not None and np.any(np.abs(arr) > bound):
            raise InputError(f"{self.where}.{key} = {value!r}: expected numbers in [-{bound:g}, {bound:g}]"
                             f"{' ' + unit if unit else ''}")
        return arr

    def matrix(self, key: str, columns: int, required: bool = False, bound: float | None = None,
               unit: str = "") -> np.ndarray | None:
        value = self._get(key, None, required)
        if value is None:
            return None
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{self.where}.{key}: expected an array of {columns}-number arrays") from None
        if arr.ndim != 2 or arr.shape[1] != columns or arr.shape[0] == 0 or not np.all(np.isfinite(arr)):
            raise InputError(f"{self.where}.{key} = {value!r}: expected a non-empty array of "
                             f"{columns}-number arrays of finite numbers")
        if bound is not None and np.any(np.abs(arr) > bound):
            raise InputError(f"{self.where}.{key} = {value!r}: expected numbers in [-{bound:g}, {bound:g}]"
                             f"{' ' + unit if unit else ''}")
        return arr

    def strings(self, key: str, required: bool = False) -> list[str] | None:
        value = self._get(key, None, required)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
            raise InputError(f"{self.where}.{key} = {value!r}: expected an array of strings")
        return value
