"""texval bench: the regression checks themselves, and a regression injected through configuration."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from texval.compare import bench

ROOT = Path(__file__).resolve().parents[1]
BASELINE = ROOT / "benchmarks" / "baseline.json"


def doc(acne=0.0004, leak=0.002, bnd=0.1, ratio=1.0, status="ok"):
    return {"results": [{"case": "c1", "time_ratio": ratio, "lights": [
        {"index": 0, "status": status, "acne_rate": acne, "leak_rate": leak, "boundary_error_px": bnd}]}]}


def test_compare_to_baseline_rules():
    base = doc()
    assert bench.compare_to_baseline(doc(), base) == []
    within = doc(acne=0.0004 * 1.25 + 0.0005 - 1e-9)
    assert bench.compare_to_baseline(within, base) == []
    for bad, word in ((doc(acne=0.002), "acne_rate"), (doc(leak=0.01), "leak_rate"), (doc(bnd=0.3), "boundary_error_px"),
                      (doc(ratio=1.51), "time ratio"), (doc(status="unsupported"), "unsupported")):
        msgs = bench.compare_to_baseline(bad, base)
        assert len(msgs) == 1 and msgs[0].startswith("c1:") and word in msgs[0], msgs
    assert bench.compare_to_baseline(doc(ratio=1.49), base) == []


def test_default_bias_override(monkeypatch):
    from texval.errors import OptionError
    from texval.rasterized.config import DEFAULT_BIAS

    monkeypatch.delenv("TEXVAL_DEFAULT_BIAS", raising=False)
    assert bench.default_bias() == DEFAULT_BIAS
    monkeypatch.setenv("TEXVAL_DEFAULT_BIAS", "0.003")
    assert bench.default_bias() == 0.003
    monkeypatch.setenv("TEXVAL_DEFAULT_BIAS", "abc")
    with pytest.raises(OptionError, match="TEXVAL_DEFAULT_BIAS"):
        bench.default_bias()


def test_baseline_covers_the_suite():
    base = json.loads(BASELINE.read_text())
    names = {r["case"] for r in base["results"]}
    assert {c.name for c in bench.SUITE} <= names
    assert any(c.quick for c in bench.SUITE) and any(c.backend == "pyrender" for c in bench.SUITE if c.quick)


def run_bench(tmp_path, *args, env=None):
    cmd = [sys.executable, "-m", "texval", "bench", "--quick", "--case", "moderngl", "--repeat", "1",
           "--baseline", str(BASELINE), "--out", str(tmp_path / "r.json"), *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)


def test_bench_fails_on_injected_worse_default_bias(tmp_path):
    env = {**os.environ, "TEXVAL_DEFAULT_BIAS": "0.001"}
    p = run_bench(tmp_path, env=env)
    assert p.returncode == 1, p.stderr
    assert "texval: regression: spot_cube/moderngl/R2048/bias=default/none: light 0 acne_rate" in p.stderr
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["default_bias"] == 0.001


def test_update_baseline_merges(tmp_path):
    bl = tmp_path / "bl.json"
    base = json.loads(BASELINE.read_text())
    keep = copy.deepcopy(base)
    bl.write_text(json.dumps(keep))
    cmd = [sys.executable, "-m", "texval", "bench", "--quick", "--case", "spot_cube/moderngl", "--repeat", "1",
           "--baseline", str(bl), "--out", str(tmp_path / "r.json"), "--update-baseline"]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert p.returncode == 0, p.stderr
    new = json.loads(bl.read_text())
    assert {r["case"] for r in new["results"]} == {r["case"] for r in base["results"]}
