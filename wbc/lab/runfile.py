"""run.npz read as an untrusted file: only its known keys, each checked before its data is read.

A run.npz is a zip of .npy members. Read naively (numpy.load, then every member) a crafted file
decompresses whatever it holds: a megabyte-sized member that inflates to gigabytes under an
unused key, or a header claiming 10^12 elements. Here:

- the path must be a regular file (a FIFO would block, a device never end);
- only the members named in RUN_SCHEMA are opened; a file holding any other is refused by the
  member's name, never decompressed (wbc writes none);
- each member's .npy header (dtype, shape, order) is read first and checked against the
  schema: the dtype's kind (f float64, b bool, i integer, u uint8, U text), the number of dimensions,
  and the sizes, whose names (T the samples, nq, nj, m the features, p the points, n the feet, F the kept frames,
  pairs, L the levels, cams) must agree across the file; the data is read only if all the
  members together stay within MAX_RUN_BYTES;
- a file that breaks any of this is an InputError naming the member and what was expected.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..base.config import regular_file
from ..base.errors import InputError

MAX_RUN_BYTES = 2 << 30      # the largest log a run may keep (wbc.lab.log.MAX_LOG_BYTES)
MAX_TEXT_CHARS = 1 << 16     # one string of run.npz (a stack's description, a path)

# key -> (dtype kind, shape): a size is a number, the name of a size shared across keys, or
# None (any: the estimator's features are 0 or m)
RUN_SCHEMA: dict[str, tuple[str, tuple]] = {
    "t": ("f", ("T",)), "q": ("f", ("T", "nq")), "u": ("f", ("T", "nj")),
    "x": ("f", ("T", "m")), "x_image": ("f", ("T", "m")), "x_true": ("f", ("T", "m")), "x_still": ("f", ("T", "m")),
    "x_d": ("f", ("m",)),
    "ff_velocity": ("f", ("T", None)), "jacobian": ("f", ("T", None, 6)), "jacobian_error": ("f", ("T", None)),
    "targets": ("f", ("T", "p", 3)), "law_points": ("f", ("T", "p", 3)), "l": ("f", ("T", "pairs")), "l_d": ("f", ("pairs",)),
    "slip": ("f", ("T", "n", 3)), "footholds": ("f", ("n", 3)),
    "level_names": ("U", ("L",)), "level_residual": ("f", ("T", "L")), "level_violation": ("f", ("T", "L")),
    "level_met": ("b", ("T", "L")), "level_active": ("i", ("T", "L")), "damped": ("b", ("T", "n")), "at_limit": ("b", ("T", "nj")),
    "saturated": ("b", ("T", "nj")), "valid": ("i", ("T",)), "stop_reason": ("U", ()),
    "step_seconds": ("f", ("T",)), "velocity_limit": ("f", ("nj",)), "camera_names": ("U", ("cams",)),
    "camera_joints": ("U", ("cams",)), "camera_in_base": ("f", ("cams", 4, 4)), "intrinsics": ("f", ("cams", 6)),
    "intrinsics_columns": ("U", (6,)),
    "foot_frames": ("U", ("n",)), "gains": ("f", (2,)), "gains_columns": ("U", (2,)), "solver": ("U", ()),
    "stack": ("U", ()), "latency_frames": ("i", ()), "dt": ("f", ()), "robot": ("U", ()),
    "robot_source": ("U", ()), "scenario": ("U", ()), "scenario_name": ("U", ()), "wbc_version": ("U", ()),
    "pin_version": ("U", ()), "plant": ("U", ()), "depth": ("f", ("T", "cams", "p")),
    "depth_true": ("f", ("T", "cams", "p")), "feet_true": ("f", ("T", "n", 3)), "contact_force": ("f", ("T", "n", 3)),
    "contact_point": ("f", ("T", "n", 3)),
    "base_true": ("f", ("T", 7)), "base_estimate": ("f", ("T", 7)), "detection_error": ("f", ("T", None)),
    "frames": ("u", ("F", "cams", None, None, 3)), "frame_steps": ("i", ("F",)), "friction": ("f", ()),
}
KINDS = {"f": "float64", "b": "bool", "i": "an integer type", "u": "uint8", "U": "text"}


def _header(fh, where: str) -> tuple[np.dtype, tuple, bool]:
    """(dtype, shape, fortran_order) of the .npy stream `fh`, its header only."""
    try:
        version = np.lib.format.read_magic(fh)
        if version in ((1, 0), (2, 0)):
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, fortran, dtype = read(fh)
            return dtype, shape, fortran
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{where}: not an .npy array ({exc})") from None
    raise InputError(f"{where}: .npy format version {version}: expected 1.0 or 2.0")


def _check(key: str, dtype: np.dtype, shape: tuple, sizes: dict, where: str) -> None:
    kind, spec = RUN_SCHEMA[key]
    ok = {"f": dtype == np.float64, "b": dtype == np.bool_, "i": dtype.kind == "i", "u": dtype == np.uint8,
          "U": dtype.kind == "U" and dtype.itemsize <= 4 * MAX_TEXT_CHARS}[kind]
    if not ok:
        raise InputError(f"{where}: dtype {dtype}: expected {KINDS[kind]}")
    if len(shape) != len(spec):
        raise InputError(f"{where}: shape {shape}: expected {len(spec)} dimension(s) {spec}")
    for got, want in zip(shape, spec):
        if want is None:
            continue
        if isinstance(want, str):
            want = sizes.setdefault(want, got)
        if got != want:
            raise InputError(f"{where}: shape {shape}: expected {spec} with {sizes} (lengths that disagree "
                             "with the file's other arrays)")


def read_run(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of the run.npz at `path`, by key (RUN_SCHEMA's keys, all of them)."""
    p = Path(path)
    if p.is_dir():
        p = p / "run.npz"
    regular_file(p, "run.npz written by wbc sway")
    try:
        with zipfile.ZipFile(p) as zf:
            names = zf.namelist()
            members = {name[:-4]: name for name in names if name.endswith(".npy")}
            unknown = [name for name in names if name[:-4] not in RUN_SCHEMA or not name.endswith(".npy")]
            if unknown:   # refused by name: never decompressed
                raise InputError(f"{p}: a member '{unknown[0]}' that wbc does not write: expected only the keys "
                                 f"of a run (wbc.lab.log.RUN_KEYS)")
            missing = [key for key in RUN_SCHEMA if key not in members]
            if missing:
                raise InputError(f"{p}: a run.npz without {', '.join(missing)} (written by another version of "
                                 f"wbc?), expected the keys {', '.join(RUN_SCHEMA)}")
            sizes: dict = {}
            headers, total = {}, 0
            for key in RUN_SCHEMA:
                where = f"{p}: {key}"
                with zf.open(members[key]) as fh:
                    dtype, shape, fortran = _header(fh, where)
                _check(key, dtype, shape, sizes, where)
                headers[key] = (dtype, shape, fortran)
                total += int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
                if total > MAX_RUN_BYTES:
                    raise InputError(f"{where}: the arrays so far take {total} bytes: expected a run of at most "
                                     f"{MAX_RUN_BYTES} bytes")
            arrays = {}
            for key, (dtype, shape, fortran) in headers.items():
                with zf.open(members[key]) as fh:
                    _header(fh, key)
                    n = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
                    data = fh.read(n)
                if len(data) != n:
                    raise InputError(f"{p}: {key}: {len(data)} bytes of data: expected {n} (a truncated file?)")
                arrays[key] = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C").copy()
    except zipfile.BadZipFile as exc:
        raise InputError(f"{p}: not a run.npz ({exc})") from None
    except (OSError, EOFError, zlib.error) as exc:
        raise InputError(f"{p}: not a run.npz ({type(exc).__name__}: {exc})") from None
    return arrays
