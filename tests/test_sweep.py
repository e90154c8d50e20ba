"""`wbc sweep` (wbc.app.sweep): the sweep file's checks, the same rows on one worker, two and a real
Dask cluster (a scheduler and two workers started here as processes on 127.0.0.1 and stopped by
their pids), a failing run recorded while the sweep goes on, and a client killed mid-sweep
resumed with every run exactly once."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import sqlite3
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from wbc.app.cli import main
from wbc.base.errors import InputError
from wbc.app.sweep import load_sweep, run_sweep

BIN = Path(sys.executable).parent
SMALL = """
scenario = "sway_horizontal"
solvers = ["analytic", "hqp"]
[axes]
"timing.latency_frames" = [0, 2]
"tasks.vision.gain" = { from = 5.0, to = 20.0, n = 2, scale = "log" }
"timing.duration" = [0.5]
"""


def sweep_file(tmp_path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def rows_of(db: Path) -> dict[int, dict]:
    """The store's rows by run, without what differs between machines (wall time, worker)."""
    con = sqlite3.connect(db)
    out = {run: json.loads(text) for run, text in con.execute("SELECT run, row FROM runs")}
    con.close()
    for r in out.values():
        r.pop("seconds"), r.pop("worker")
    return out


@pytest.mark.parametrize("text, message", [
    ('scenario = "sway_horizontal"\nsolver = ["hqp"]', "unknown key 'solver'; did you mean 'solvers'?"),
    ('scenario = "sway_horizonal"', "did you mean 'sway_horizontal'?"),
    ('scenario = "sway_horizontal"\n[axes]\n"tasks.vision.gain" = [10.0, -1.0]',
     "axes.'tasks.vision.gain' = -1.0: "),
    ('scenario = "sway_horizontal"\n[axes]\n"tasks.vison.gain" = [10.0]', "axes.'tasks.vison.gain' = 10.0"),
    ('scenario = "sway_horizontal"\nrobots = ["titan9"]', "'titan9' is not a shipped robot, a rig (.toml) or a URDF; "
     "did you mean 'titan8'?"),
    ('scenario = "sway_horizontal"\nrobots = ["mine.toml"]', "robots: no such file "),
    ('scenario = "sway_horizontal"\nsolvers = ["qp"]', "'qp' is not one of analytic, hqp; did you mean 'hqp'?"),
    ('scenario = "sway_horizontal"\nmax_runs = 10\n[axes]\n"tasks.vision.gain" = { from = 1.0, to = 9.0, n = 11 }',
     "11 runs (robots x solvers x plants x axes x repetitions): expected at most max_runs = 10"),
    ('scenario = "sway_horizontal"\n[axes]\n"sensing.noise_px" = { random = [2.0, 1.0], n = 3 }',
     "expected [lo, hi] with lo <= hi"),
])
def test_a_bad_sweep_file_is_refused_in_one_line_before_any_run(tmp_path, text, message):
    with pytest.raises(InputError) as info:
        load_sweep(sweep_file(tmp_path, text))
    assert message in str(info.value) and "\n" not in str(info.value)


def test_the_runs_are_the_product_of_the_axes_in_order(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, "repetitions = 2\n" + SMALL))
    runs = list(sweep.runs())
    assert sweep.count == len(runs) == 2 * 2 * 2 * 2 and [r["run"] for r in runs] == list(range(16))
    assert [r["seed"] for r in runs[:2]] == [0, 1]                   # repetitions over the noise seeds
    assert {r["solver"] for r in runs} == {"analytic", "hqp"} and runs[0]["values"]["tasks.vision.gain"] == 5.0
    assert runs[2]["values"]["tasks.vision.gain"] == pytest.approx(20.0)


def test_one_worker_and_two_give_the_same_rows_and_a_figure(tmp_path, capsys):
    path = sweep_file(tmp_path, SMALL)
    assert main(["sweep", str(path), "--workers", "1", "--out", str(tmp_path / "one")]) == 0
    assert main(["sweep", str(path), "--workers", "2", "--out", str(tmp_path / "two"), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out.splitlines()[-1])
    one, two = rows_of(tmp_path / "one" / "sweep.sqlite"), rows_of(tmp_path / "two" / "sweep.sqlite")
    assert len(one) == 8 and one == two and len(printed) == 8
    assert all(r["passed"] and r["error"] == "" and 0 < r["peak_ratio"] < 1 for r in one.values())
    assert (tmp_path / "two" / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "two" / "sweep.csv").read_text().splitlines()[0].startswith("timing.latency_frames,")
    with pytest.raises(InputError, match="exists: expected --resume"):
        run_sweep(load_sweep(path), tmp_path / "one")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def tls_files(folder: Path) -> dict[str, str]:
    """A CA, and a key and certificate it signed, as PEM files (Dask's Security.temporary makes
    them; a site has its own): what a secured scheduler, its workers and a client are given."""
    from distributed.security import Security

    sec = Security.temporary()
    files = {}
    for name, text in (("ca", sec.tls_ca_file), ("cert", sec.tls_scheduler_cert), ("key", sec.tls_scheduler_key)):
        (folder / f"{name}.pem").write_text(text)
        files[name] = str(folder / f"{name}.pem")
    return files


def test_a_real_tls_cluster_of_a_scheduler_and_two_workers_gives_the_same_rows(tmp_path):
    """A scheduler and two workers started here (`dask scheduler` / `dask worker` with TLS
    certificates, on 127.0.0.1, stopped by their pids); wbc reaches it at its tls:// address with
    the certificates of Dask's own config (docs/reference.md), and its rows equal a local sweep's."""
    import dask

    port, tls = free_port(), tls_files(tmp_path)
    address = f"tls://127.0.0.1:{port}"
    certs = ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"]]
    config = {"distributed.comm.tls.ca-file": tls["ca"], "distributed.comm.tls.client.cert": tls["cert"],
              "distributed.comm.tls.client.key": tls["key"]}
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--protocol", "tls", "--no-dashboard", *certs],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs += [subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                                    "--no-dashboard", "--name", f"w{i}", *certs],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for i in range(2)]
        path = sweep_file(tmp_path, SMALL)
        from dask.distributed import Client
        with dask.config.set(config):
            with Client(address, timeout=60) as client:
                client.wait_for_workers(2, timeout=120)
            table = run_sweep(load_sweep(path), tmp_path / "cluster", scheduler=address)
        assert table.attrs["workers"] == 2 and len(table) == 8
        assert main(["sweep", str(path), "--workers", "1", "--out", str(tmp_path / "local")]) == 0
        assert rows_of(tmp_path / "cluster" / "sweep.sqlite") == rows_of(tmp_path / "local" / "sweep.sqlite")
        assert len(set(table["worker"])) == 2   # both workers ran some
    finally:
        for p in reversed(procs):   # stopped by pid: the workers, then the scheduler
            os.kill(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait(timeout=30)


def test_a_failing_run_records_its_error_and_the_sweep_goes_on(tmp_path):
    path = sweep_file(tmp_path, '''
scenario = "sway_horizontal"
plants = ["mujoco"]
[axes]
"plant.kp" = [2.0, 841.0]
"timing.duration" = [1.0]
''')
    table = run_sweep(load_sweep(path), tmp_path / "o", workers=1)
    weak, strong = table.iloc[0], table.iloc[1]
    assert weak["error"].startswith("fall: the base is") and not weak["passed"]
    assert strong["error"] == "" and strong["passed"]


def test_a_client_killed_mid_sweep_resumes_with_every_run_exactly_once(tmp_path):
    path = sweep_file(tmp_path, '''
scenario = "sway_horizontal"
[axes]
"tasks.vision.gain" = { from = 4.0, to = 20.0, n = 12 }
''')
    out = tmp_path / "o"
    proc = subprocess.Popen([str(BIN / "wbc"), "sweep", str(path), "--workers", "1", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    db = out / "sweep.sqlite"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if db.exists():
                con = sqlite3.connect(db)
                try:
                    n = con.execute("SELECT count(*) FROM runs").fetchone()[0]
                except sqlite3.OperationalError:
                    n = 0
                con.close()
                if n >= 6:   # about half the runs
                    break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)   # the client and its local cluster, at once
        proc.wait(timeout=30)
    before = rows_of(db)
    assert 6 <= len(before) < 12
    assert main(["sweep", str(path), "--workers", "1", "--out", str(out), "--resume"]) == 0
    after = rows_of(db)
    assert sorted(after) == list(range(12))                          # every run, once
    assert all(after[r] == before[r] for r in before)                # the earlier rows kept as they were


def test_a_scheduler_that_does_not_answer_is_one_line_and_leaves_no_store(tmp_path, monkeypatch):
    import wbc.app.sweep

    monkeypatch.setattr(wbc.app.sweep, "CONNECT_SECONDS", 1)
    address = f"tcp://127.0.0.1:{free_port()}"   # nothing listens there
    with pytest.raises(InputError, match=f"--scheduler {address}: no Dask scheduler answered within 1 s"):
        run_sweep(load_sweep(sweep_file(tmp_path, SMALL)), tmp_path / "o", scheduler=address)
    assert not (tmp_path / "o" / "sweep.sqlite").exists()


@contextlib.contextmanager
def rogue_peer(send):
    """A "scheduler" on 127.0.0.1 that answers each connection with `send(conn, stop)` (until
    the client hangs up or the test ends); yields its tcp:// address."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(0.2)
    stop = threading.Event()

    def talk(conn):
        try:
            send(conn, stop)
        except OSError:   # the client hung up
            pass

    def serve():
        conns = []
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            conns.append(conn)
            threading.Thread(target=talk, args=(conn,), daemon=True).start()
        for conn in conns:
            conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(timeout=10)
        server.close()


def sweep_with_peak(args) -> tuple[subprocess.CompletedProcess, list[str], int]:
    """`wbc ARGS` in a process of its own: (the process, its stderr lines less the last, its
    peak resident memory in KiB, printed last: VmHWM, its own memory's; ru_maxrss would carry the
    forking process's over the exec)."""
    code = ("import sys\nfrom wbc.app.cli import main\nrc = main(sys.argv[1:])\n"
            "print(next(l.strip() for l in open('/proc/self/status') if l.startswith('VmHWM')), file=sys.stderr)\n"
            "sys.exit(rc)")
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600)
    *lines, peak = done.stderr.splitlines()
    return done, lines, int(peak.split()[1])


def test_a_peer_that_claims_a_huge_message_is_one_line_and_bounded(tmp_path):
    """A "scheduler" at a tcp:// address that answers a connection with a 3 GB frame header and
    streams zeros: `wbc sweep --scheduler` exits 2 with one line naming the bound, its memory
    stays far below the claim (it grew by 5.9 GiB before), and no store is left."""
    def flood(conn, stop):
        conn.sendall(struct.pack("Q", 3_000_000_000))
        zeros = bytes(1 << 20)
        while not stop.is_set():
            conn.sendall(zeros)

    out = tmp_path / "o"
    with rogue_peer(flood) as address:
        done, lines, peak = sweep_with_peak(["sweep", str(sweep_file(tmp_path, SMALL)), "--scheduler", address,
                                             "--out", str(out)])
    assert done.returncode == 2 and lines == [
        f"wbc: error: --scheduler {address}: its peer sent more than this sweep holds from a cluster (2 GiB): "
        "expected a Dask scheduler"], done.stderr
    assert peak < 1 << 20            # KiB: under 1 GiB at its peak
    assert not (out / "sweep.sqlite").exists()


def test_a_peer_that_is_not_a_scheduler_is_one_line(tmp_path):
    """A peer that answers with a well-framed message of bytes that are not Dask's: one line
    naming the peer and what Dask made of it, exit 2, no store."""
    def garbage(conn, stop):
        conn.sendall(struct.pack("Q", 24) + struct.pack("Q", 16) + b"\xff" * 16)
        stop.wait()

    out = tmp_path / "o"
    with rogue_peer(garbage) as address:
        done, lines, _ = sweep_with_peak(["sweep", str(sweep_file(tmp_path, SMALL)), "--scheduler", address,
                                          "--out", str(out)])
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith(f"wbc: error: --scheduler {address}: its peer did not answer as a Dask scheduler")
    assert not (out / "sweep.sqlite").exists()


def test_resuming_another_sweep_in_the_same_store_is_refused(tmp_path):
    first = sweep_file(tmp_path, SMALL, "a.toml")
    run_sweep(load_sweep(first), tmp_path / "o", workers=1)
    other = sweep_file(tmp_path, SMALL.replace("[0, 2]", "[0, 3]"), "b.toml")
    with pytest.raises(InputError, match="holds the runs of another sweep"):
        run_sweep(load_sweep(other), tmp_path / "o", workers=1, resume=True)
    assert len(run_sweep(load_sweep(first), tmp_path / "o", workers=1, resume=True)) == 8   # nothing to run


def raw_rows(db: Path) -> dict[int, str]:
    """The store's rows by run, as stored (their text, wall times included)."""
    con = sqlite3.connect(db)
    out = dict(con.execute("SELECT run, row FROM runs"))
    con.close()
    return out


def test_a_resume_runs_exactly_the_missing_runs_whichever_they_are(tmp_path):
    """A store missing runs 0, 3 and 6 (not a prefix: with several workers the finished runs are
    any of them): --resume runs those three and nothing else, keeps every other row as stored,
    and its progress reaches the total; a complete store resumes without running anything."""
    path, out = sweep_file(tmp_path, SMALL), tmp_path / "o"
    run_sweep(load_sweep(path), out, workers=1)
    db = out / "sweep.sqlite"
    full = raw_rows(db)
    assert sorted(full) == list(range(8))
    con = sqlite3.connect(db)
    con.execute("DELETE FROM runs WHERE run IN (0, 3, 6)")
    con.commit()
    con.close()
    told = []
    table = run_sweep(load_sweep(path), out, workers=1, resume=True, progress=lambda n, failed: told.append(n))
    assert table.attrs["ran"] == 3 and sum(told) == 8 and told[0] == 5   # the 5 held, then the 3 run
    after = raw_rows(db)
    assert sorted(after) == list(range(8)) and all(after[r] == full[r] for r in full if r not in (0, 3, 6))
    assert all(json.loads(after[r])["values"] == json.loads(full[r])["values"] for r in (0, 3, 6))
    again = run_sweep(load_sweep(path), out, workers=1, resume=True)
    assert again.attrs["ran"] == 0 and raw_rows(db) == after


def test_an_edited_base_scenario_does_not_resume_into_the_old_store(tmp_path):
    from wbc.base.resources import shipped_dir

    scenario = tmp_path / "mine.toml"
    scenario.write_text((shipped_dir("tasks") / "sway_horizontal.toml").read_text())
    path = sweep_file(tmp_path, '''
scenario = "mine.toml"
[axes]
"timing.duration" = [0.2]
''')
    run_sweep(load_sweep(path), tmp_path / "o", workers=1)
    scenario.write_text(scenario.read_text().replace("latency_frames = 1 ", "latency_frames = 2 "))
    with pytest.raises(InputError, match="holds the runs of another sweep"):
        run_sweep(load_sweep(path), tmp_path / "o", workers=1, resume=True)


ATTACK = r'''
import concurrent.futures, json, os, sys, urllib.request
from distributed import Client
from distributed.security import Security
ports, marker = json.loads(sys.argv[1]), sys.argv[2]
own = Security.temporary()   # a certificate of the intruder's own (not signed by the cluster's CA)

def plant(path):   # what an intruder would run in the worker and in the client's process
    open(path, "w").write("ran")

def join(address, security):
    with Client(address, timeout=3, security=security) as c:
        c.run(plant, marker)
        c.run_on_scheduler(plant, marker)
    return "joined"

def read(url):
    try:
        with urllib.request.urlopen(url, timeout=3) as r:
            return f"served {r.status}"
    except urllib.error.HTTPError as exc:
        return f"status {exc.code}"

pool = concurrent.futures.ThreadPoolExecutor(32)
tries = {}
for port in ports:
    tries[f"tcp:{port}"] = pool.submit(join, f"tcp://127.0.0.1:{port}", None)
    tries[f"tls:{port}"] = pool.submit(join, f"tls://127.0.0.1:{port}", own)
    tries[f"http:{port}"] = pool.submit(read, f"http://127.0.0.1:{port}/info/main/workers.html")
report = {}
for name, future in tries.items():
    try:
        report[name] = future.result(timeout=10)
    except concurrent.futures.TimeoutError:
        report[name] = "refused: no answer"
    except Exception as exc:
        report[name] = "refused: " + type(exc).__name__
print(json.dumps(report), flush=True)
os._exit(0)   # threads still waiting on a listener that never answers
'''


def listening(procs) -> list[tuple[str, int]]:
    """The TCP addresses the processes listen on."""
    return sorted({(c.laddr.ip, c.laddr.port) for p in procs for c in p.net_connections("tcp")
                   if c.status == "LISTEN"})


def other_user() -> dict:
    """subprocess' keywords that run a process as another user (uid 65534) where this one can
    (root, and this Python readable by that user), else {} (the same user)."""
    if os.geteuid() != 0:
        return {}
    try:
        probe = subprocess.run([sys.executable, "-c", "import distributed"], user=65534, cwd="/", capture_output=True)
    except PermissionError:   # this Python is in a folder that user cannot enter
        return {}
    return {"user": 65534} if probe.returncode == 0 else {}


def test_no_other_process_joins_a_running_sweep_or_reads_a_dashboard(tmp_path):
    """While a local sweep runs, another process — another user (uid 65534) where the test can
    run one, the same user otherwise — tries every port the sweep's processes listen on: Dask's
    client over tcp:// and tls:// without the cluster's credentials (to run code in a worker and
    in the client's process), and HTTP (the dashboard's pages). Every one is refused, the code
    runs nowhere, and every listener is on 127.0.0.1."""
    import tempfile

    import psutil

    marker = tmp_path / "intruded"
    attack = Path(tempfile.mkdtemp()) / "attack.py"   # readable by the other user
    attack.parent.chmod(0o755)
    attack.write_text(ATTACK)
    attack.chmod(0o644)
    seen = {}

    def progress(n, failed):
        if seen:
            return
        me = psutil.Process()
        seen["listen"] = listening([me, *me.children(recursive=True)])
        out = subprocess.run([sys.executable, str(attack), json.dumps([p for _, p in seen["listen"]]), str(marker)],
                             capture_output=True, text=True, cwd="/", timeout=300, **other_user())
        seen["report"] = json.loads(out.stdout.splitlines()[-1]) if out.stdout else out.stderr

    table = run_sweep(load_sweep(sweep_file(tmp_path, SMALL)), tmp_path / "o", workers=2, progress=progress)
    assert len(table) == 8 and table["passed"].all()
    assert len(seen["listen"]) >= 3 and all(ip == "127.0.0.1" for ip, _ in seen["listen"])  # scheduler, nannies, workers
    report = seen["report"]
    assert isinstance(report, dict), report
    joined = [k for k, v in report.items() if v == "joined" or v.startswith("served")]
    assert joined == [] and not marker.exists(), report


def test_the_run_count_is_exact_and_refused_before_any_value_is_checked(tmp_path):
    """8 axes of 256 values are 2^64 runs (a product in int64 wraps to 0): counted exactly and
    refused before the values are checked (here the last value of the last axis is bad, and the
    count is what is named)."""
    axes = "".join(f'"tasks.vision.gain{"" if i == 0 else i}" = [{", ".join(["1.0"] * 255)}, -1.0]\n'
                   for i in range(8))
    text = 'scenario = "sway_horizontal"\n[axes]\n' + axes
    with pytest.raises(InputError, match=f"{2 ** 64} runs .*expected at most max_runs = 10000"):
        load_sweep(sweep_file(tmp_path, text))


@pytest.mark.parametrize("axis, message", [
    ("robot", "a run's robot comes from the sweep's own key: expected robots = [...]"),
    ("plant.type", "expected plants = [...]"),
    ("name", "not a setting of a run"),
    ("extends", "not a setting of a run"),
])
def test_an_axis_the_run_takes_from_the_sweep_is_refused_naming_the_sweeps_key(tmp_path, axis, message):
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_sweep(sweep_file(tmp_path, f'scenario = "sway_horizontal"\n[axes]\n"{axis}" = ["solo12"]\n'))


def test_a_seed_axis_sets_each_points_first_seed(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, 'scenario = "sway_horizontal"\nrepetitions = 2\n[axes]\n'
                                            '"sensing.seed" = [1, 5]\n'))
    assert [r["seed"] for r in sweep.runs()] == [1, 2, 5, 6]


def test_a_sweep_of_a_million_runs_holds_a_bounded_number_of_batches_out(tmp_path):
    """10^6 runs (the schema's maximum): the runs are made one at a time and at most IN_FLIGHT
    batches per worker are out, so the client's memory does not grow with the sweep; stopped
    after its first rows, which are in the store."""
    from dask.distributed import default_client

    import wbc.app.sweep as sw

    path = sweep_file(tmp_path, 'scenario = "sway_horizontal"\nmax_runs = 1000000\n[axes]\n'
                                '"timing.duration" = [0.1]\n'
                                '"tasks.vision.gain" = { from = 1.0, to = 40.0, n = 1000 }\n'
                                '"sensing.noise_px" = { from = 0.0, to = 1.0, n = 1000 }\n')
    sweep = load_sweep(path)
    held = []

    class Enough(Exception):
        pass

    def progress(n, failed):
        held.append(len(default_client().futures))
        if len(held) == 3:
            raise Enough

    with pytest.raises(Enough):
        run_sweep(sweep, tmp_path / "o", workers=1, progress=progress)
    assert sweep.count == 10 ** 6 and max(held) <= sw.IN_FLIGHT
    con = sqlite3.connect(tmp_path / "o" / "sweep.sqlite")
    assert 3 <= con.execute("SELECT count(*) FROM runs").fetchone()[0] <= 3 * sw.IN_FLIGHT * 5 * 10
    con.close()


def test_a_sweep_over_strings_and_one_whose_runs_all_stop_write_their_table_and_figure(tmp_path):
    path = sweep_file(tmp_path, 'scenario = "sway_horizontal"\n[axes]\n"timing.duration" = [0.2]\n'
                                '"sensing.camera" = ["projected", "rendered"]\n')
    assert main(["sweep", str(path), "--workers", "1", "--out", str(tmp_path / "s")]) == 0
    assert (tmp_path / "s" / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert "projected" in (tmp_path / "s" / "sweep.csv").read_text()
    stopped = sweep_file(tmp_path, '''
scenario = "sway_horizontal"
plants = ["mujoco"]
[axes]
"plant.kp" = [1.0, 2.0]
"timing.duration" = [1.0, 1.5]
''', "fall.toml")
    assert main(["sweep", str(stopped), "--workers", "1", "--out", str(tmp_path / "f")]) == 0
    csv = (tmp_path / "f" / "sweep.csv").read_text().splitlines()
    assert len(csv) == 5 and all("fall" in line for line in csv[1:])
    assert (tmp_path / "f" / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_dasks_messages_after_the_cluster_has_closed_go_to_its_log(tmp_path):
    """Dask's event loop outlives the cluster: a callback it runs after `wbc sweep` closed its
    cluster (under load, a worker's connection reset during a Ctrl-C's teardown) still logs,
    through tornado.application or distributed.client (which Dask's import gives handlers of
    their own), and that goes to DIR/dask.log, not onto the screen (it printed a 40-line
    traceback once). The command in a process of its own, its standard error as it is."""
    out = tmp_path / "o"
    code = ("import logging, sys\nfrom wbc.app.cli import main\nrc = main(sys.argv[1:])\n"
            "for name in ('tornado.application', 'distributed.client', 'distributed.worker'):\n"
            "    logging.getLogger(name).error('a straggler in %s', name)\nsys.exit(rc)")
    done = subprocess.run([sys.executable, "-c", code, "sweep", str(sweep_file(tmp_path, SMALL)), "--workers", "1",
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and "straggler" not in done.stderr, done.stderr
    log = (out / "dask.log").read_text()
    assert all(f"ERROR - a straggler in {n}" in log for n in ("tornado.application", "distributed.client",
                                                               "distributed.worker")), log[-2000:]


@pytest.mark.parametrize("when", ["starting", "running"])
def test_ctrl_c_on_a_sweep_is_one_line_and_keeps_its_rows(tmp_path, when):
    """Ctrl-C as a terminal sends it, twice, to the sweep's whole process group (its workers
    too): while its cluster starts (the progress bar drawn), or once rows are stored. Exit 130,
    one line on stderr (Dask's own messages go to DIR/dask.log), the stored rows intact."""
    import pty
    import re
    import select

    path = sweep_file(tmp_path, 'scenario = "sway_horizontal"\n[axes]\n'
                                '"tasks.vision.gain" = { from = 4.0, to = 20.0, n = 40 }\n"timing.duration" = [2.0]\n')
    out, master_slave = tmp_path / "o", pty.openpty()
    master, slave = master_slave
    proc = subprocess.Popen([str(BIN / "wbc"), "sweep", str(path), "--workers", "2", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=slave, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(slave)
    seen = b""

    def read(timeout: float) -> bool:
        nonlocal seen
        if select.select([master], [], [], timeout)[0]:
            try:
                chunk = os.read(master, 65536)
            except OSError:   # the process closed its terminal
                return False
            seen += chunk
            return bool(chunk)
        return True

    try:
        end = time.monotonic() + 600   # a deadline only for a sweep that hangs
        while b"/40" not in seen:   # the progress bar: the sweep has started
            assert proc.poll() is None and time.monotonic() < end, seen
            read(1.0)
        if when == "running":
            while not (out / "sweep.sqlite").exists() or not rows_of(out / "sweep.sqlite"):
                assert proc.poll() is None and time.monotonic() < end, seen
                read(0.2)
        os.killpg(proc.pid, signal.SIGINT)
        read(0.5)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)   # a second Ctrl-C
        proc.wait(timeout=120)
        while read(1.0):
            pass
    finally:
        os.close(master)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", seen.decode(errors="replace")).replace("\r", "\n")
    lines = [x for x in text.splitlines() if x.strip() and "/40" not in x and x.strip() != "^C"]
    assert proc.returncode == 130 and lines == ["wbc: interrupted"], text
    if when == "running":
        rows = rows_of(out / "sweep.sqlite")
        assert 1 <= len(rows) < 40 and all(r["error"] == "" for r in rows.values())
