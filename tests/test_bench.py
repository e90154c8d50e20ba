"""`wbc bench` runs and reports (its figures are measured by hand, never asserted here)."""

import json

import pytest

from wbc.app.bench import _grid, octopod_rig, stats
from wbc.app.benchreport import markdown
from wbc.app.cli import main
from wbc.core.robot import load_robot


def test_bench_without_peers_writes_its_json_and_plot(tmp_path, capsys):
    assert main(["bench", "--no-peers", "--calls", "20", "--rounds", "2", "--runs", "0", "--out", str(tmp_path),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert json.loads((tmp_path / "bench.json").read_text()) == result
    steps = result["steps"]
    assert set(steps) == {"wbc closed form (eq. 14), titan8", "wbc HQP, titan8",
                          "wbc HQP + velocity limits + field of view, titan8",
                          "wbc HQP + velocity limits (binding) + field of view, titan8",
                          "wbc HQP + velocity limits (binding at 0.2 x) + field of view, titan8",
                          "wbc HQP + a Python-defined task (base height), titan8",
                          "wbc closed-chain integration step, titan8"}
    assert all(s["calls"] == 40 and s["p10_us"] <= s["median_us"] <= s["p90_us"] for s in steps.values())
    for axis, counts in (("legs", {"4", "6", "8"}), ("points_per_camera", {"3", "30", "300"})):
        assert set(result["scaling"][axis]) == {"closed form", "HQP"}
        assert all(set(d["median_us"]) == counts for d in result["scaling"][axis].values())
    arm = result["arm_reach"]   # the peers' rows come with them (not here: --no-peers)
    assert list(arm) == ["wbc HQP (panda arm reach)"]
    row = arm["wbc HQP (panda arm reach)"]
    assert row["steps"] == 300 and row["pairs"] >= 20 and row["failure"] is None
    assert row["distance_min_m"] >= 0.005 - 1e-4 and row["reach_error_m"] < 0.01
    assert result["runs"] == {}   # the whole runs (--runs N, a rendered one among them) are timed by hand
    assert (tmp_path / "scaling.png").read_bytes()[:4] == b"\x89PNG"
    report = (tmp_path / "bench.md").read_text()
    assert report == markdown(result) and "| wbc closed form (eq. 14), titan8 |" in report
    assert "## Whole runs" not in report          # no part that was not timed


def test_synthetic_octopod_and_template_grid(tmp_path):
    rob = load_robot(str(octopod_rig(tmp_path)))
    assert rob.n_feet == 8 and rob.n_joints == 24
    g = _grid(30)
    assert g.shape == (30, 2) and len({tuple(p) for p in g}) == 30 and abs(g).max() <= 0.1 + 1e-12
    assert stats([1.0, 2.0, 3.0])["median_us"] == 2.0


def test_a_power_law_is_reported_only_where_it_fits():
    from wbc.app.bench import exponents

    straight = exponents({4: 10.0, 6: 22.5, 8: 40.0})        # exactly quadratic
    assert straight["exponent"] == pytest.approx(2.0) and straight["segment_exponents"]["4-6"] == pytest.approx(2.0)
    bent = exponents({3: 8.9, 30: 16.6, 300: 93.0})          # the feature points' curve: flat, then steep
    assert bent["exponent"] is None
    assert bent["segment_exponents"]["3-30"] < 0.5 < bent["segment_exponents"]["30-300"]


def test_the_whole_run_timings_cover_both_plants_and_rendered_cameras(monkeypatch, osmesa):
    """bench.runs on a 0.3 s sway (the 14 s ones are timed by hand): each run timed, its steps."""
    import wbc.app.bench as bench
    from wbc.lab.scenario import load_scenario

    monkeypatch.setattr(bench, "load_scenario", lambda: load_scenario().with_duration(0.3))
    result = bench.runs(1)
    assert list(result) == ["sway run, 33 ms (paper)", "sway run, 1 kHz", "sway run, MuJoCo plant (1 ms physics)",
                            "sway run, MuJoCo plant, rendered cameras"]
    assert [r["steps"] for r in result.values()] == [11, 301, 11, 11]
    assert all(r["median_ms"] > 0 and r["runs"] == 1 for r in result.values())
    # each run's own compiled step: part of its wall time per step
    assert all(0 < r["step_us"] < 1e3 * r["median_ms"] / r["steps"] for r in result.values())
    each = bench.per_step(result, {bench.LOOP: {"compiled_us": 10.0}})
    assert all(e["ratio_to_compiled_step"] > 1 and e["ratio_to_compiled_loop"] > 0 for e in each.values())
