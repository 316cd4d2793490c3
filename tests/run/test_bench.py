"""texval bench: the regression checks themselves, and a regression injected through configuration."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import tolerances as tol
from texval.run import bench

ROOT = Path(__file__).resolve().parents[2]
BASELINE = ROOT / "benchmarks" / "baseline.json"


def doc(acne=0.0004, leak=0.002, bnd=0.1, ratio=1.0, status="ok", bleed=0.001):
    return {"results": [{"case": "c1", "technique": "shadow_map", "time_ratio": ratio, "lights": [
        {"index": 0, "status": status, "acne_rate": acne, "leak_rate": leak, "boundary_error_px": bnd,
         "light_bleeding_mean": bleed}]}]}


def test_compare_to_baseline_rules():
    base = doc()
    assert bench.compare_to_baseline(doc(), base) == []
    within = doc(acne=0.0004 * 1.25 + 0.0005 - 1e-9)
    assert bench.compare_to_baseline(within, base) == []
    for bad, word in ((doc(acne=0.002), "acne_rate"), (doc(leak=0.01), "leak_rate"), (doc(bnd=0.3), "boundary_error_px"),
                      (doc(ratio=2.01), "time ratio"), (doc(status="unsupported"), "unsupported")):
        msgs = bench.compare_to_baseline(bad, base)
        assert len(msgs) == 1 and msgs[0].startswith("c1:") and word in msgs[0], msgs
    assert bench.compare_to_baseline(doc(ratio=1.99), base) == []


def test_time_regression_is_confirmed_by_measuring_again(monkeypatch):
    """A case over the time limit is measured again: a one-off slow frame passes, a repeated one fails.

    run_suite is replaced by a list of the ratios later attempts measure, so
    the test checks the rule (how many attempts, which one is kept, when it
    stops), not timing.
    """
    base = doc(ratio=1.0)
    case = bench.BenchCase("shadow_map", "c1", "spot_cube", {}) if hasattr(bench, "BenchCase") else None
    from texval.techniques.base import BenchCase

    case = BenchCase("shadow_map", "c1", "spot_cube", {})
    calls = []

    def fake_suite(measured):
        def run_suite(cases, *, repeat=3, progress=None):
            calls.append([c.name for c in cases])
            return {"results": [{**doc(ratio=measured.pop(0))["results"][0]}]}
        return run_suite

    # one slow measurement, then a normal one: kept, no regression, both recorded
    monkeypatch.setattr(bench, "run_suite", fake_suite([1.1]))
    out = bench.confirm_time_regressions(doc(ratio=2.5), base, [case], repeat=3)
    assert out["results"][0]["time_ratio"] == 1.1 and out["results"][0]["time_ratio_attempts"] == [2.5, 1.1]
    assert calls == [["c1"]] and bench.compare_to_baseline(out, base) == []
    # slow every time: measured TIME_CONFIRM_ATTEMPTS more times, the best kept, still a regression
    calls.clear()
    monkeypatch.setattr(bench, "run_suite", fake_suite([2.4, 2.2]))
    out = bench.confirm_time_regressions(doc(ratio=2.5), base, [case], repeat=3)
    assert len(calls) == bench.TIME_CONFIRM_ATTEMPTS == 2
    assert out["results"][0]["time_ratio"] == 2.2 and out["results"][0]["time_ratio_attempts"] == [2.5, 2.4, 2.2]
    msgs = bench.compare_to_baseline(out, base)
    assert len(msgs) == 1 and "time ratio" in msgs[0] and "3 attempts" in msgs[0], msgs
    # within the limit: not measured again
    calls.clear()
    out = bench.confirm_time_regressions(doc(ratio=1.9), base, [case], repeat=3)
    assert calls == [] and "time_ratio_attempts" not in out["results"][0]


@pytest.mark.parametrize("metric", sorted(tol.BENCH_METRIC_TOLERANCES))
def test_each_metric_tolerance_is_the_documented_one(metric):
    """new <= old (1 + rel) + abs, with the README's rel and abs: just inside passes, just outside fails.

    The baseline value is large enough that the relative term dominates, so
    a tolerance off by a factor (0.25 against 2.5) moves the limit far away.
    """
    t = tol.BENCH_METRIC_TOLERANCES[metric]
    old = 0.02
    limit = old * (1 + t["rel"]) + t["abs"]
    values = {"acne_rate": 0.0004, "leak_rate": 0.002, "boundary_error_px": 0.1, "light_bleeding_mean": 0.001, metric: old}
    arg = {"acne_rate": "acne", "leak_rate": "leak", "boundary_error_px": "bnd", "light_bleeding_mean": "bleed"}
    base = doc(**{arg[k]: v for k, v in values.items()})

    def current(v):
        return doc(**{**{arg[k]: x for k, x in values.items()}, arg[metric]: v})

    assert bench.compare_to_baseline(current(limit * (1 - 1e-6)), base) == []
    msgs = bench.compare_to_baseline(current(limit * (1 + 1e-6)), base)
    assert len(msgs) == 1 and metric in msgs[0], msgs
    from texval.techniques.registry import technique

    assert technique("shadow_map").bench_tolerances[metric] == t  # the README states them: a change is a visible diff in both places


def test_merge_baseline_replaces_measured_cases():
    old = {"format": 1, "default_bias": 0.05, "results": [
        {"case": "a", "technique": "shadow_map", "time_ratio": 9.0, "lights": []},
        {"case": "b", "technique": "shadow_map", "time_ratio": 7.0, "lights": []}]}
    new = {"format": 1, "default_bias": 0.02, "results": [{"case": "b", "technique": "shadow_map", "time_ratio": 1.0, "lights": []},
                                                          {"case": "c", "technique": "shadow_map", "time_ratio": 2.0, "lights": []}]}
    m = bench.merge_baseline(old, new)
    assert m["default_bias"] == 0.02
    assert {r["case"]: r["time_ratio"] for r in m["results"]} == {"a": 9.0, "b": 1.0, "c": 2.0}
    assert bench.merge_baseline(None, new)["results"] == new["results"]


def test_default_bias_override(monkeypatch):
    from texval.errors import OptionError
    from texval.techniques.shadow_map.config import DEFAULT_BIAS

    from texval.techniques.shadow_map import default_bias

    monkeypatch.delenv("TEXVAL_DEFAULT_BIAS", raising=False)
    assert default_bias() == DEFAULT_BIAS
    monkeypatch.setenv("TEXVAL_DEFAULT_BIAS", "0.003")
    assert default_bias() == 0.003
    monkeypatch.setenv("TEXVAL_DEFAULT_BIAS", "abc")
    with pytest.raises(OptionError, match="TEXVAL_DEFAULT_BIAS"):
        default_bias()


def test_baseline_covers_the_suite():
    """Every case of every technique is in the baseline, and --quick has a case of each technique (pyrender too)."""
    from texval.techniques.registry import TECHNIQUES

    base = json.loads(BASELINE.read_text())
    names = {r["case"] for r in base["results"]}
    cases = bench.all_cases()
    assert {c.name for c in cases} <= names
    assert {c.technique for c in cases if c.quick} == {t.name for t in TECHNIQUES}
    assert any(c.settings.get("backend") == "pyrender" for c in cases if c.quick)


def run_bench(tmp_path, *args, env=None):
    cmd = [sys.executable, "-m", "texval", "bench", "--quick", "--case", "moderngl", "--repeat", "1",
           "--baseline", str(BASELINE), "--out", str(tmp_path / "r.json"), *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)


def test_bench_fails_on_injected_worse_reflection_setting(tmp_path):
    """A worse default cube-map resolution (TEXVAL_DEFAULT_CUBE_RESOLUTION=8: blurred, blocky reflections) is a regression
    of the box-projected reflection case, named with its object and metric; the baseline's own setting passes."""
    env = {**os.environ, "TEXVAL_DEFAULT_CUBE_RESOLUTION": "8"}
    cmd = [sys.executable, "-m", "texval", "bench", "--quick", "--case", "reflect_room/reflection_map/box", "--repeat", "1",
           "--baseline", str(BASELINE), "--out", str(tmp_path / "r.json")]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert p.returncode == 1, p.stderr
    assert "texval: regression: reflect_room/reflection_map/box/cube=default: object 6 mae" in p.stderr, p.stderr
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["default_cube_resolution"] == 8
    ok = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600,
                        env={k: v for k, v in os.environ.items() if k != "TEXVAL_DEFAULT_CUBE_RESOLUTION"})
    # With one repeat under load the time ratio of a millisecond-scale raster pass is noise; the metrics must pass.
    metric_lines = [l for l in ok.stderr.splitlines() if "regression:" in l and "time ratio" not in l]
    assert metric_lines == [], ok.stderr


def test_bench_fails_on_injected_worse_default_bias(tmp_path):
    env = {**os.environ, "TEXVAL_DEFAULT_BIAS": "0.001"}
    p = run_bench(tmp_path, env=env)
    assert p.returncode == 1, p.stderr
    assert "texval: regression: spot_cube/moderngl/R2048/bias=default/none: light 0 acne_rate" in p.stderr
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["default_bias"] == 0.001


def test_update_baseline_stores_the_new_measurement(tmp_path):
    """On a doctored baseline, --update-baseline replaces the measured case with this run's numbers and keeps the rest."""
    bl = tmp_path / "bl.json"
    base = json.loads(BASELINE.read_text())
    doctored = copy.deepcopy(base)
    case = "spot_cube/moderngl/R2048/bias=default/none"
    for r in doctored["results"]:
        if r["case"] == case:
            r["time_ratio"] = 123.0
            r["raster_ms"] = 9999.0
            for l in r["lights"]:
                l["acne_rate"], l["leak_rate"], l["boundary_error_px"] = 0.77, 0.66, 55.0
    bl.write_text(json.dumps(doctored))
    cmd = [sys.executable, "-m", "texval", "bench", "--quick", "--case", "spot_cube/moderngl", "--repeat", "1",
           "--baseline", str(bl), "--out", str(tmp_path / "r.json"), "--update-baseline"]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert p.returncode == 0, p.stderr
    new = json.loads(bl.read_text())
    run = json.loads((tmp_path / "r.json").read_text())
    assert [r["case"] for r in run["results"]] == [case]
    got = {r["case"]: r for r in new["results"]}
    assert set(got) == {r["case"] for r in base["results"]}
    assert got[case] == run["results"][0]  # the new measurement ...
    assert got[case]["time_ratio"] != 123.0 and got[case]["lights"][0]["acne_rate"] < 0.1  # ... not the old one
    for r in doctored["results"]:
        if r["case"] != case:
            assert got[r["case"]] == r  # the cases not measured are kept as they were
