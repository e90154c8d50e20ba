"""Reading TOML configuration (rig files, scenarios) strictly: parsed, never evaluated.

Every table is checked for unknown keys (with a did-you-mean) and every value for its type,
so that a typo in a file is a one-line :class:`~wbc.errors.InputError` naming the key, the
file and what was expected, instead of a silently ignored setting.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a missing, unreadable or malformed file is an InputError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read it ({exc.__class__.__name__}: {exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None


class Table:
    """A TOML table with typed, checked access; `where` names it in error messages."""

    def __init__(self, data: dict[str, Any], where: str, allowed: set[str]):
        if not isinstance(data, dict):
            raise InputError(f"{where}: expected a table, got {type(data).__name__}")
        for key in data:
            if key not in allowed:
                close = difflib.get_close_matches(key, sorted(allowed), n=1)
                hint = f"; did you mean '{close[0]}'?" if close else f"; expected one of {sorted(allowed)}"
                raise InputError(f"{where}: unknown key '{key}'{hint}")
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
               positive: bool = False, nonnegative: bool = False) -> float | None:
        value = self._get(key, default, required)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{self.where}.{key} = {value!r}: expected a finite number")
        if positive and value <= 0:
            raise InputError(f"{self.where}.{key} = {value!r}: expected a number > 0")
        if nonnegative and value < 0:
            raise InputError(f"{self.where}.{key} = {value!r}: expected a number >= 0")
        return float(value)

    def integer(self, key: str, default: int | None = None, required: bool = False,
                minimum: int | None = None) -> int | None:
        value = self._get(key, default, required)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{self.where}.{key} = {value!r}: expected an integer")
        if minimum is not None and value < minimum:
            raise InputError(f"{self.where}.{key} = {value!r}: expected an integer >= {minimum}")
        return value

    def vector(self, key: str, length: int | None = None, default: Any = None,
               required: bool = False) -> np.ndarray | None:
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
        return arr

    def matrix(self, key: str, columns: int, required: bool = False) -> np.ndarray | None:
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
        return arr

    def strings(self, key: str, required: bool = False) -> list[str] | None:
        value = self._get(key, None, required)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
            raise InputError(f"{self.where}.{key} = {value!r}: expected an array of strings")
        return value
