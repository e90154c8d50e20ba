"""The worker side of wbc.app.peers' protocol: after the setup line, answer {"calls": N} with N
per-call times (us) of `step`, or {"run": N} with a closed loop of N steps from the start (`run`:
its per-step times, us, and its configurations), until {"quit": true}. Imported by the workers
from their folder."""

import json
import sys
import time


def read_setup() -> dict:
    return json.loads(sys.stdin.readline())


def run_loop(run, n: int) -> dict:
    """`run` = (reset, step, q): n steps from reset(), each timed; a step that raises ends the
    loop, its error kept ("failure": the step and the message)."""
    reset, step, q = run
    reset()
    times, qs, failure = [], [q()], None
    for k in range(n):
        tic = time.perf_counter_ns()
        try:
            step()
        except Exception as exc:   # noqa: BLE001 - the peer's own failure, reported
            failure = f"step {k}: {type(exc).__name__}: {exc}"
            break
        times.append((time.perf_counter_ns() - tic) / 1e3)
        qs.append(q())
    return {"times": times, "q": qs, "failure": failure}


def serve(step, name: str, run=None) -> None:
    print(json.dumps({"ready": name}), flush=True)
    for line in sys.stdin:
        msg = json.loads(line)
        if msg.get("quit"):
            return
        if "run" in msg:
            print(json.dumps(run_loop(run, msg["run"])), flush=True)
            continue
        times = []
        for _ in range(msg["calls"]):
            tic = time.perf_counter_ns()
            step()
            times.append((time.perf_counter_ns() - tic) / 1e3)
        print(json.dumps(times), flush=True)
