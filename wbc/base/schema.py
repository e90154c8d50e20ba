"""The one schema of every file a user writes (scenarios, rigs, sweeps).

A table of a file is a dataclass whose keys are fields made by :func:`setting`: the key's
default, its annotation and its doc, stated once. The annotation is msgspec's typed constraint
(``Annotated[float, Meta(gt=0, le=10)]``, ``Literal[...]``, tuples; the helpers below write the
usual ones); a nested table is a dataclass, an array of tables :class:`Tables`, a table of
typed tables (a scenario's ``[tasks.NAME]``, its ``[motion]``) :class:`Tagged`. From it follow

- :func:`read` / :func:`given`: the table read from TOML: unknown keys refused (one line with a
  did-you-mean), a missing required key named, each value converted and checked by
  ``msgspec.convert`` (strict: no bool for a number, no 1.5 for an integer), a failure one line
  ``WHERE.KEY = VALUE: expected WHAT`` with WHAT written from the annotation (:func:`expected`);
- :func:`check`: the same checks on an object built from Python;
- :func:`json_schema`: the JSON Schema of the file (msgspec writes each key's; the tables are
  closed to unknown keys), which TOML editors (taplo, Even Better TOML) use to complete and
  check a file (``wbc schema``).

Why msgspec: it loads in ~28 ms against pydantic's ~170 ms (measured here, every CLI command
pays it), converts into plain frozen dataclasses, and writes JSON Schema from the same
annotations. Its errors (``Expected `float` >= 1e-05 - at `$.dt```) omit the value and the unit,
so the line a user reads is written here from the annotation, as every message was before.
TOML has no null: a key whose default is None is simply left out.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import MISSING, dataclass, field
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from .errors import InputError
from .text import did_you_mean, one_line

REQUIRED = MISSING   # setting(REQUIRED, ...): the file must give the key


def setting(default, annotation, doc: str = "", *, expect: str = "", json: dict | None = None,
            key: str | None = None):
    """A key of a file's table: `default` (REQUIRED: none), its `annotation` (type, range, unit;
    a dataclass: a nested table), its `doc`. `expect` replaces the written expectation of a
    key whose range a message states better (e.g. "0 .. 10 frames"); `json` replaces the JSON
    Schema of a key read by its own code (annotation Any); `key`: the file's name of the key
    where the field's cannot be it (a Python keyword: `from`)."""
    meta = key_meta(annotation, doc, expect=expect, json=json, key=key)
    if isinstance(default, (list, dict)):
        raise TypeError("setting: a mutable default; use a tuple")
    return field(default=default, metadata=meta)


def key_meta(annotation, doc: str = "", *, expect: str = "", json: dict | None = None, key: str | None = None) -> dict:
    """The field metadata that makes a dataclass field a key of the schema (setting's; a task's
    `param` adds it to its own)."""
    return {"schema": annotation, "doc": doc, "expect": expect, "json": json, "key": key}


def settings(cls) -> dict[str, dataclasses.Field]:
    """The keys of table `cls` (a file's names), in declaration order."""
    return {f.metadata.get("key") or f.name: f for f in dataclasses.fields(cls) if "schema" in f.metadata}


class Invalid(InputError):
    """A key's value refused by its table's own check (a __post_init__ that relates keys):
    :func:`read` re-words it where the file has the key, ``WHERE.KEY = VALUE: expected WHAT``."""

    def __init__(self, table, key: str, value, expect: str):
        self.key, self.value, self.expect = key, value, expect
        name = table if isinstance(table, str) else type(table).__name__
        super().__init__(f"{name}.{key} = {value!r}: expected {expect}")


@dataclass(frozen=True)
class Tables:
    """An array of tables of type `cls` (``[[cameras]]``)."""
    cls: type


@dataclass(frozen=True)
class Tagged:
    """A table whose `type` key picks its dataclass in `types`; `default`: the type of a table
    without one (None: `type` is required)."""
    types: dict
    default: str | None = None
    what: str = "type"


@dataclass(frozen=True)
class Named:
    """A table of typed tables (Tagged `of`), each under a name of the user's (``[tasks.NAME]``),
    which each table gets as its field `key` (None: not kept)."""
    of: Tagged
    key: str | None = "name"


# -- the annotations of the usual keys -------------------------------------------------------------
def _meta(lo, hi, open_low, unit, what):
    bounds = {}
    if lo is not None:
        bounds["gt" if open_low else "ge"] = lo
    if hi is not None:
        bounds["le"] = hi
    return Meta(**bounds, extra={"unit": unit, "what": what})


def number(lo: float | None = None, hi: float | None = None, unit: str = "", *, open_low: bool = False,
           what: str = "a number"):
    """A finite number in [lo, hi] (`open_low`: (lo, hi]) `unit`; None: that end unbounded."""
    return Annotated[float, _meta(lo, hi, open_low, unit, what)]


def integer(lo: int | None = None, hi: int | None = None, unit: str = ""):
    """An integer in lo .. hi."""
    return Annotated[int, _meta(lo, hi, False, unit, "an integer")]


def vector(n: int | None = 3, bound: float | None = None, unit: str = "", *, nonempty: bool = False):
    """n numbers (None: any number of them), each in [-bound, bound] `unit`."""
    item = number(None if bound is None else -bound, bound, unit)
    if n is None:
        return Annotated[tuple[item, ...], Meta(min_length=1 if nonempty else 0, extra={"unit": unit})]
    return Annotated[tuple[(item,) * n], Meta(extra={"unit": unit})]


def matrix(columns: int, bound: float | None = None, unit: str = ""):
    """A non-empty array of rows of `columns` numbers, each in [-bound, bound] `unit`."""
    return Annotated[tuple[vector(columns, bound, unit), ...], Meta(min_length=1, extra={"unit": unit})]


def choice(*options: str):
    """One of the strings `options`."""
    return Literal[options]


def names(what: str = "", nonempty: bool = False, every: bool = False):
    """An array of strings (`nonempty`: at least one; `every`: no key means every `what`)."""
    return Annotated[tuple[str, ...], Meta(min_length=1 if nonempty else 0, extra={"what": what, "every": every})]


def indices(what: str = "", every: bool = False):
    """A non-empty array of indices (integers >= 0); `every`: no key means every `what`."""
    return Annotated[tuple[Annotated[int, Meta(ge=0)], ...], Meta(min_length=1, extra={"what": what, "every": every})]


# -- reading ---------------------------------------------------------------------------------------
def _table(data, where: str) -> dict:
    if not isinstance(data, dict):
        raise InputError(f"{where} = {data!r}: expected a table")
    return data


def check_keys(cls, data, where: str) -> dict:
    """`data`, a table whose keys are all keys of table `cls` and which gives every required one."""
    keys = settings(cls)
    for key in _table(data, where):
        if key not in keys:
            raise InputError(f"{where}: unknown key '{one_line(key)}'{did_you_mean(key, sorted(keys), shown=len(keys))}")
    for name, f in keys.items():
        if name not in data and f.default is MISSING and f.default_factory is MISSING:
            raise InputError(f"{where}: missing key '{name}'")
    return data


def given(cls, data, where: str, keep: tuple[str, ...] = ()) -> dict:
    """The keys of table `cls` that `data` gives, each converted and checked (module doc);
    those in `keep` as given (their caller reads them, e.g. a table whose defaults cascade)."""
    keys = settings(cls)
    return {name: raw if name in keep else value(keys[name].metadata, raw, f"{where}.{name}")
            for name, raw in check_keys(cls, data, where).items()}


def read(cls, data, where: str, **extra):
    """Table `cls` read from `data` (a parsed TOML table) at `where` (module doc); `extra`:
    fields that are not keys of the file."""
    keys = settings(cls)
    values = {keys[k].name: v for k, v in given(cls, data, where).items()}
    try:
        return cls(**values, **extra)
    except Invalid as exc:
        raise InputError(f"{where}.{exc.key} = {exc.value!r}: expected {exc.expect}") from None
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def value(meta: dict, raw, where: str):
    """The value of one key (its setting's `meta`) read from `raw`."""
    ann = meta["schema"]
    if ann is Any:
        return raw
    if isinstance(ann, type) and dataclasses.is_dataclass(ann):
        return read(ann, raw, where)
    if isinstance(ann, Tables):
        if not isinstance(raw, list):
            raise InputError(f"{where} = {raw!r}: expected an array of tables")
        return tuple(read(ann.cls, item, f"{where}[{i}]") for i, item in enumerate(raw))
    if isinstance(ann, Tagged):
        return tagged(ann, raw, where)
    if isinstance(ann, Named):
        return {name: tagged(ann.of, item, f"{where}.{one_line(name)}", **{ann.key: name} if ann.key else {})
                for name, item in _table(raw, where).items()}
    try:
        out = msgspec.convert(raw, ann, strict=True)
    except msgspec.ValidationError:
        out = None
    if out is None or not _finite(out):
        raise InputError(f"{where} = {one_line(repr(raw))}: expected {meta.get('expect') or expected(ann, raw)}")
    return out


def tagged(ann: Tagged, raw, where: str, **extra):
    """The table of the type its `type` key names (Tagged)."""
    if not isinstance(raw, dict):
        raise InputError(f"{where} = {raw!r}: expected a table" + (" with a 'type'" if ann.default is None else ""))
    data = raw
    kind = data.get("type", ann.default)
    if kind is None:
        raise InputError(f"{where}: missing key 'type'")
    if not isinstance(kind, str) or kind not in ann.types:
        raise InputError(f"{where}.type = {kind!r}: unknown {ann.what}"
                         f"{did_you_mean(kind, sorted(ann.types), shown=len(ann.types))}")
    return read(ann.types[kind], {k: v for k, v in data.items() if k != "type"}, where, **extra)


def check(obj, where: str | None = None) -> None:
    """The checks of a file's keys on `obj`, a table built from Python: every setting that is not
    None converts under its annotation; a failure names `where` (default: the class)."""
    where = where or type(obj).__name__
    for name, f in settings(type(obj)).items():
        raw, ann = getattr(obj, f.name), f.metadata["schema"]
        if raw is None or ann is Any or isinstance(ann, (Tables, Tagged, Named)) or dataclasses.is_dataclass(ann):
            continue
        value(f.metadata, plain(raw), f"{where}.{name}")


def plain(raw):
    """Python values as TOML gives them: numpy arrays and tuples as lists, numpy scalars as floats."""
    if hasattr(raw, "tolist"):
        return raw.tolist()
    if isinstance(raw, tuple):
        return [plain(v) for v in raw]
    return raw


def _finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, tuple):
        return all(_finite(v) for v in value)
    return True


# -- what a key expects, in words -------------------------------------------------------------------
def _unwrap(ann) -> tuple[Any, dict, dict]:
    """(base type, its bounds, its extra) of an annotation, Annotated layers merged."""
    bounds, extra = {}, {}
    while typing.get_origin(ann) is Annotated:
        ann, *metas = typing.get_args(ann)
        for m in metas:
            for b in ("ge", "gt", "le", "lt", "min_length", "max_length"):
                if getattr(m, b) is not None:
                    bounds.setdefault(b, getattr(m, b))
            extra = {**(m.extra or {}), **extra}
    return ann, bounds, extra


def _range(what: str, bounds: dict, unit: str) -> str:
    lo = bounds.get("ge", bounds.get("gt"))
    hi = bounds.get("le")
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f"{what} in {'(' if 'gt' in bounds else '['}{lo:g}, {hi:g}]{u}"
    if lo is not None:
        return f"{what} {'>' if 'gt' in bounds else '>='} {lo:g}{u}"
    if hi is not None:
        return f"{what} <= {hi:g}{u}"
    return f"a finite number{u}" if what == "a number" else what


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def expected(ann, raw=None) -> str:
    """What a key of annotation `ann` expects, in the words of a message (`raw`: the value given,
    which picks the words: 'a finite number' for a string, the range for a number out of it)."""
    base, bounds, extra = _unwrap(ann)
    unit, what = extra.get("unit", ""), extra.get("what", "")
    origin = typing.get_origin(base)
    if base is bool:
        return "true or false"
    if base is str:
        return "a string"
    if base is float:
        if not _real(raw) or not math.isfinite(raw):
            return "a finite number"
        return _range(what or "a number", bounds, unit)
    if base is int:
        if not isinstance(raw, int) or isinstance(raw, bool):
            return "an integer"
        lo, hi = bounds.get("ge"), bounds.get("le")
        if unit and lo is not None and hi is not None:
            return f"{lo} .. {hi} {unit}"
        return (f"an integer in {lo} .. {hi}" if lo is not None and hi is not None
                else f"an integer >= {lo}" if lo is not None else f"an integer <= {hi}" if hi is not None
                else "an integer")
    if origin is Literal:
        return f"one of {', '.join(map(str, typing.get_args(base)))}"
    if origin is tuple:
        args = typing.get_args(base)
        variadic = len(args) == 2 and args[1] is Ellipsis
        item, item_bounds, _ = _unwrap(args[0])
        if raw == [] and bounds.get("min_length"):
            one = {str: f"{what} name", int: f"{what} index"}.get(item, "number")
            return f"at least one {one}" + (f" (or no key: every {what})" if extra.get("every") else "")
        if item is str:
            return f"an array of {what} names" if what else "an array of strings"
        if item is int:
            return f"an array of {what} indices (>= 0)" if what else "an array of integers >= 0"
        if typing.get_origin(item) is tuple:   # a matrix
            cols = len(typing.get_args(item))
            shaped = isinstance(raw, list) and raw and all(
                isinstance(r, list) and len(r) == cols and all(_real(v) and math.isfinite(v) for v in r) for r in raw)
            return (_bound_text(_unwrap(typing.get_args(item)[0])[1], unit) if shaped else
                    f"a non-empty array of {cols}-number arrays of finite numbers")
        rows = raw if isinstance(raw, list) else None
        if rows is None or not all(_real(v) for v in rows):
            return "an array of numbers" if rows is None or variadic else f"{len(args)} numbers"
        if not variadic and len(rows) != len(args):
            return f"{len(args)} numbers"
        if variadic and len(rows) < bounds.get("min_length", 0):
            return "at least one number"
        if not all(math.isfinite(v) for v in rows):
            return "finite numbers"
        return _bound_text(item_bounds, unit) or "numbers"
    return "a value of the schema's type"


def _bound_text(bounds: dict, unit: str) -> str:
    hi = bounds.get("le")
    return "" if hi is None else f"numbers in [-{hi:g}, {hi:g}]{' ' + unit if unit else ''}"


# -- JSON Schema ------------------------------------------------------------------------------------
def json_schema(root, title: str, description: str = "", also: tuple = ()) -> dict:
    """The JSON Schema (draft 2020-12) of a file whose top table is `root` (module doc); `also`:
    tables that keys read by their own code refer to (``#/$defs/NAME``)."""
    defs: dict = {}
    top = _object(root, defs)
    for cls in also:
        _ref(cls, defs)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "description": description, **top, "$defs": defs}


def _object(cls, defs: dict, fixed: dict | None = None) -> dict:
    props, required = dict(fixed or {}), []
    for name, f in settings(cls).items():
        props[name] = _key(f, defs)
        if f.default is MISSING and f.default_factory is MISSING:
            required.append(name)
    out = {"type": "object", "properties": props, "additionalProperties": False}
    if cls.__doc__:
        out["description"] = " ".join(cls.__doc__.split())
    if required:
        out["required"] = required
    return out


def _ref(cls, defs: dict, fixed: dict | None = None, name: str | None = None) -> dict:
    name = name or cls.__name__
    if name not in defs:
        defs[name] = {}
        defs[name] = _object(cls, defs, fixed)
    return {"$ref": f"#/$defs/{name}"}


def _key(f: dataclasses.Field, defs: dict) -> dict:
    meta = f.metadata
    out = dict(meta["json"]) if meta["json"] else _annotation(meta["schema"], defs)
    doc = meta["doc"]
    unit = _unwrap(meta["schema"])[2].get("unit", "") if meta["json"] is None else ""
    if doc or unit:
        out["description"] = doc + (f" ({unit})" if unit else "")
    if f.default is not MISSING and f.default is not None and not isinstance(meta["schema"], (Tagged, Named)):
        default = plain(f.default)
        if not (dataclasses.is_dataclass(default) or isinstance(default, (list, tuple)) and default
                and dataclasses.is_dataclass(default[0])):
            out["default"] = default
    return out


def _annotation(ann, defs: dict) -> dict:
    if isinstance(ann, type) and dataclasses.is_dataclass(ann):
        return _ref(ann, defs)
    if isinstance(ann, Tables):
        return {"type": "array", "items": _ref(ann.cls, defs)}
    if isinstance(ann, Named):
        return {"type": "object", "additionalProperties": _annotation(ann.of, defs)}
    if isinstance(ann, Tagged):
        variants = []
        for kind, cls in ann.types.items():
            ref = _ref(cls, defs, fixed={"type": {"const": kind}}, name=f"{cls.__name__}")
            variants.append(ref)
            if kind != ann.default:
                defs[cls.__name__].setdefault("required", []).insert(0, "type")
        return {"anyOf": variants}   # one at most matches: each other type's `type` is required
    return msgspec.json.schema(ann)


def partial(json: dict, prefix: str = "Partial") -> dict:
    """A copy of JSON Schema (part) `json` in which no key is required (a file that changes
    another gives only what it changes), its references renamed to PREFIX + name."""
    if isinstance(json, list):
        return [partial(v, prefix) for v in json]
    if not isinstance(json, dict):
        return json
    out = {}
    for k, v in json.items():
        if k == "required":
            continue
        if k == "$ref" and v.startswith("#/$defs/"):
            out[k] = "#/$defs/" + prefix + v.removeprefix("#/$defs/")
        elif k in ("properties", "$defs"):
            out[k] = {name: partial(sub, prefix) for name, sub in v.items()}
        else:
            out[k] = partial(v, prefix)
    return out
