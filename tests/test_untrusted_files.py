"""Files from elsewhere, read as an attacker would write them (hardening, second round: items 5,
6, 7, 9, 10, 11): crafted run.npz files, URDFs with injected or oversized names, scenario
`extends` outside tasks/. Each gets one line and exit 2, within bounded memory, or is read as
written; nothing is left that does not load back."""

import io
import os
import subprocess
import sys
import tomllib
import zipfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from wbc.app.cli import main
from wbc.lab.log import load_run
from wbc.base.resources import shipped_dir
from wbc.lab.scenario import load_scenario

TITAN8_URDF = (shipped_dir("robots") / "titan8.urdf").read_text()


def cli(*args):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def one_line_exit_2(code, err, message):
    assert code == 2, err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def peak_rss_mib(args) -> tuple[int, str, float]:
    """A `wbc` command in a fresh process: (exit status, stderr, its peak resident memory, MiB)."""
    # VmHWM: the peak of this process's own memory since its exec (ru_maxrss would count the
    # forked parent's, which a test runner's is)
    code = ("import sys; from wbc.app.cli import main; status = main(sys.argv[1:]); "
            "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')][0].split()[1]; "
            "print(hwm, file=sys.stderr); sys.exit(status)")
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)
    *lines, rss = proc.stderr.strip().splitlines()
    return proc.returncode, "\n".join(lines), int(rss) / 1024


@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run")
    code, _, err = cli("sway", "--duration", "0.3", "--out", str(out))
    assert code == 0, err
    return out / "run.npz"


def rewritten(good_run: Path, path: Path, change=None, extra=None) -> Path:
    """good_run's arrays written to `path` with `change(arrays)` applied and `extra(zipfile)` added."""
    with np.load(good_run) as npz:
        arrays = {k: npz[k] for k in npz.files}
    if change is not None:
        change(arrays)
    np.savez_compressed(path, **arrays)
    if extra is not None:
        with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as zf:
            extra(zf)
    return path


def bomb(zf, name="bomb.npy", mib=512):
    """An .npy member of `mib` MiB of zeros, about a thousand times smaller compressed."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (mib << 17,)})
    with zf.open(name, "w", force_zip64=True) as fh:
        fh.write(header.getvalue())
        chunk = bytes(1 << 20)
        for _ in range(mib):
            fh.write(chunk)


def test_a_zip_bomb_under_an_unknown_key_is_refused_never_inflated(good_run, tmp_path):
    path = rewritten(good_run, tmp_path / "run.npz", extra=bomb)
    assert path.stat().st_size < 4 << 20                       # half a GiB inside a few MB
    code, err, rss = peak_rss_mib(["plot", str(path), "--out", str(tmp_path / "figs")])
    one_line_exit_2(code, err, "a member 'bomb.npy' that wbc does not write")
    assert rss <= 300, f"peak RSS {rss:.0f} MiB"
    assert not (tmp_path / "figs").exists()


def test_a_zip_bomb_in_a_known_key_is_refused_by_its_header(good_run, tmp_path):
    """The bomb as `q`: its header's shape disagrees with the file's samples: refused before
    its data is read."""
    path = tmp_path / "run.npz"
    with np.load(good_run) as npz:
        np.savez_compressed(path, **{k: npz[k] for k in npz.files if k != "q"})
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as zf:
        bomb(zf, "q.npy", mib=64)
    code, err, rss = peak_rss_mib(["plot", str(path)])
    one_line_exit_2(code, err, "q: shape (8388608,): expected 2 dimension(s)")
    assert rss <= 300, f"peak RSS {rss:.0f} MiB"


def test_a_header_claiming_a_trillion_samples_is_refused_before_reading(good_run, tmp_path):
    def huge_t(zf):
        header = io.BytesIO()
        np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
        with zf.open("t.npy", "w") as fh:
            fh.write(header.getvalue() + bytes(64))

    path = tmp_path / "run.npz"
    with np.load(good_run) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "t"}
    np.savez_compressed(path, **arrays)
    with zipfile.ZipFile(path, "a") as zf:
        huge_t(zf)
    code, err, rss = peak_rss_mib(["plot", str(path)])
    one_line_exit_2(code, err, "expected a run of at most")
    assert rss <= 300


def _structured(a):
    a["t"] = np.zeros(a["t"].size, dtype=[("a", "f8"), ("b", "i4")])


def _npy_renamed(good, path):
    np.save(path.with_suffix(".npy"), np.zeros(3))
    path.with_suffix(".npy").rename(path)


CRAFTED = [
    ("an .npy renamed", _npy_renamed, "not a run.npz"),
    ("an empty file", lambda good, p: p.write_bytes(b""), "not a run.npz"),
    ("mismatched lengths", lambda good, p: rewritten(good, p, lambda a: a.update(u=a["u"][:-2])), "lengths that disagree"),
    ("an array-valued solver", lambda good, p: rewritten(good, p, lambda a: a.update(solver=np.array(["hqp", "x"]))),
     "solver: shape (2,): expected 0 dimension(s)"),
    ("complex joint rates", lambda good, p: rewritten(good, p, lambda a: a.update(u=a["u"].astype(complex))),
     "u: dtype complex128: expected float64"),
    ("a structured t", lambda good, p: rewritten(good, p, _structured), "t: dtype"),
    ("a datetime t", lambda good, p: rewritten(good, p, lambda a: a.update(t=a["t"].astype("datetime64[s]"))),
     "t: dtype datetime64[s]: expected float64"),
    ("an object array", lambda good, p: rewritten(good, p, lambda a: a.update(solver=np.array({"x": 1}))),
     "solver: dtype object: expected text"),
    ("a key missing", lambda good, p: rewritten(good, p, lambda a: a.pop("slip")), "a run.npz without slip"),
]


@pytest.mark.parametrize("name, make, message", CRAFTED, ids=[c[0] for c in CRAFTED])
def test_crafted_run_files_get_one_line_and_exit_2(good_run, tmp_path, name, make, message):
    path = tmp_path / "run.npz"
    make(good_run, path)
    code, out, err = cli("plot", str(path), "--out", str(tmp_path / "figs"))
    one_line_exit_2(code, err, message)
    assert not (tmp_path / "figs").exists() or not list((tmp_path / "figs").glob("*.png"))


def test_a_fifo_named_run_npz_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "run.npz"
    os.mkfifo(fifo)
    code, out, err = cli("plot", str(fifo))
    one_line_exit_2(code, err, "not a regular file")


def test_the_schema_reads_back_what_wbc_writes(good_run):
    run = load_run(good_run)
    with np.load(good_run) as npz:
        assert all(np.array_equal(getattr(run, k), npz[k], equal_nan=npz[k].dtype.kind == "f") for k in npz.files)


# -- URDFs and rigs --------------------------------------------------------------------------

INJECTED = {
    "LF_foot": 'LF_foot&#10;description = &quot;INJECTED&quot;&#10;#',
    "LF_knee": 'LF_knee&#27;&#10;srdf = &quot;/etc/passwd&quot;',
    "RF_foot": 'RF_foot_&#129302;',
}
AS_WRITTEN = {"LF_foot": 'LF_foot\ndescription = "INJECTED"\n#', "LF_knee": 'LF_knee\x1b\nsrdf = "/etc/passwd"',
              "RF_foot": "RF_foot_\U0001F916"}


def test_injected_urdf_names_load_back_as_written(tmp_path):
    text = TITAN8_URDF
    for name, crafted in INJECTED.items():
        text = text.replace(f'"{name}"', f'"{crafted}"')
    (tmp_path / "bot.urdf").write_text(text)
    rig = tmp_path / "bot.toml"
    code, out, err = cli("rig", str(tmp_path / "bot.urdf"), "--out", str(rig), "--name", "robot-\U0001F916")
    assert code == 0, err
    data = tomllib.loads(rig.read_text())
    assert "description" not in data and "srdf" not in data                # no key injected
    assert data["name"] == "robot-\U0001F916"
    assert AS_WRITTEN["LF_foot"] in data["feet"] and AS_WRITTEN["RF_foot"] in data["feet"]
    code, out, err = cli("stack", "--robot", str(rig))
    assert code == 0, err


def test_a_rig_that_cannot_load_back_is_never_written(tmp_path):
    """solo8-like: two-joint legs. The proposal is refused by the loader; nothing is left."""
    text = TITAN8_URDF
    for leg in ("LF", "RF", "LH", "RH"):   # the hip yaw made fixed: two joints per leg
        text = text.replace(f'<joint name="{leg}_hip_yaw" type="revolute"', f'<joint name="{leg}_hip_yaw" type="fixed"')
    (tmp_path / "two.urdf").write_text(text)
    code, out, err = cli("rig", str(tmp_path / "two.urdf"), "--out", str(tmp_path / "two.toml"))
    assert code == 2 and "expected a leg of at least 3 DOF" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["two.urdf"]     # no rig, no temporary file


def leg_urdf(n_legs: int, name_length: int = 8) -> str:
    legs = []
    for k in range(n_legs):
        j = f"j{k}".ljust(name_length, "x")
        legs.append(
            f'<link name="c{k}"/><joint name="{j}a" type="revolute"><parent link="base"/><child link="c{k}"/>'
            f'<origin xyz="{0.01 * k} 0 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
            f'</joint><link name="t{k}"/><joint name="{j}b" type="revolute"><parent link="c{k}"/><child link="t{k}"/>'
            f'<origin xyz="0 0.1 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
            f'<link name="s{k}"/><joint name="{j}c" type="revolute"><parent link="t{k}"/><child link="s{k}"/>'
            f'<origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
    return '<robot name="many"><link name="base"/>' + "".join(legs) + "</robot>"


def test_a_urdf_of_200_legs_is_one_line_in_bounded_memory(tmp_path):
    (tmp_path / "many.urdf").write_text(leg_urdf(200))
    code, err, rss = peak_rss_mib(["rig", str(tmp_path / "many.urdf"), "--out", str(tmp_path / "many.toml")])
    assert code == 2 and "600 joints: expected at most 64" in err and len(err.splitlines()) == 1, err
    assert rss <= 500, f"peak RSS {rss:.0f} MiB"


def test_a_200_000_character_name_is_refused_at_once(tmp_path):
    (tmp_path / "long.urdf").write_text(leg_urdf(4, name_length=200_000))
    code, err, rss = peak_rss_mib(["rig", str(tmp_path / "long.urdf"), "--out", str(tmp_path / "long.toml")])
    assert code == 2 and "a name of 200001 characters" in err, err


def test_a_non_utf8_urdf_is_an_input_error(tmp_path):
    (tmp_path / "bad.urdf").write_bytes(b'<robot name="r"><link name="base\xff"/></robot>')
    code, out, err = cli("rig", str(tmp_path / "bad.urdf"), "--out", str(tmp_path / "bad.toml"))
    one_line_exit_2(code, err, "byte 0xff at offset 32 is not UTF-8")


@pytest.mark.parametrize("out, message", [("DIR/", "expected a rig file name ending in .toml"),
                                          ("/proc/rig.toml", "cannot write there")])
def test_a_rig_output_that_cannot_be_written_is_refused_before_the_work(tmp_path, out, message):
    (tmp_path / "bot.urdf").write_text(TITAN8_URDF)
    code, stdout, err = cli("rig", str(tmp_path / "bot.urdf"), "--out", out if out.startswith("/") else str(tmp_path / out))
    one_line_exit_2(code, err, message)
    assert stdout == ""                                                    # nothing was proposed first


# -- scenarios that extend others ------------------------------------------------------------

def test_a_task_of_another_type_replaces_the_base_task_whole(tmp_path):
    (tmp_path / "s.toml").write_text('extends = "sway_horizontal"\nname = "s"\n'
                                     '[tasks.vision]\ntype = "regularization"\n')
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.stack.levels[1].tasks[0].kind == "regularization"


@pytest.mark.parametrize("base, message", [("../../../../etc/passwd", "unknown scenario '../../../../etc/passwd'"),
                                           ("", "extends = '': expected a scenario name or file")])
def test_extends_by_name_stays_inside_tasks(tmp_path, base, message):
    (tmp_path / "s.toml").write_text(tomli_w.dumps({"extends": base, "name": "s"}))
    code, out, err = cli("stack", "--scenario", str(tmp_path / "s.toml"))
    one_line_exit_2(code, err, message)


@pytest.mark.parametrize("element", ["visual", "collision"])
def test_a_mesh_past_its_bound_is_refused_by_its_size_before_it_is_parsed(tmp_path, element):
    """A 150 MB STL (a sparse file: its size alone) as a link's visual or collision mesh: one line
    naming the mesh and the bound, exit 2, and the parser never reads it (peak memory small)."""
    from wbc.core.robot import MAX_MESH_BYTES

    (tmp_path / "meshes").mkdir()
    with open(tmp_path / "meshes" / "big.stl", "wb") as fh:
        fh.truncate(150_000_000)
    mesh = f'<{element}><geometry><mesh filename="meshes/big.stl"/></geometry></{element}>'
    (tmp_path / "big.urdf").write_text(leg_urdf(4).replace('<link name="base"/>', f'<link name="base">{mesh}</link>'))
    code, err, rss = peak_rss_mib(["rig", str(tmp_path / "big.urdf"), "--out", str(tmp_path / "big.toml")])
    assert code == 2 and len(err.splitlines()) == 1, err
    assert f"big.stl is 143.1 MiB: expected at most {MAX_MESH_BYTES >> 20} MiB" in err
    assert rss <= 500, f"peak RSS {rss:.0f} MiB"
