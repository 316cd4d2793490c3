"""Every script in benchmarks/ runs.

The default run asks each script for ``--help`` and checks that every
``texval`` name it imports (at the top or inside a function) exists, so a
script whose imports went stale fails here rather than in a reader's hands.
The slow tests run each script end to end on a tiny case (its numbers are
measured, not tested: only that it finishes and prints its tables).
"""

from __future__ import annotations

import ast
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import page_backend_missing

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCH.glob("*.py"))

#: The tiny case of each script: its arguments and what its output must hold.
TINY = {
    "area_convergence.py": (["--scenes", "area_soft", "--maps", "1,4", "--view", "24", "--resolution", "64",
                             "--reference-samples", "16"],
                            ["area_soft (24 x 24, 64-texel maps", "| accumulate (geometry, receiver-plane, bias 0.02) | 4 |"]),
    "babylon_pcss_area.py": (["--tiny"], ["| texval pcss (moderngl) |", "| babylon pcss |", "| babylon none (hard) |"]),
    "bench_reference_limit.py": (["--tiny"], ["scene build (one load_dict)", "2x2 grid, adaptive (texval: supersample)",
                                              "targets (cold process, kernel cache on)"]),
    "compare_equality.py": (["dump", "out/bench-tiny/compare_equality", "--shrink", "16", "--only", "spot_cube"],
                            ["spot_cube 0"]),
    "bench_area_estimator.py": (["--resolution", "24", "--samples", "16", "--spp", "4", "--passes", "2", "--repeat", "1",
                                 "--json"], None),
    "bench_backends.py": (["--scenes", "spot_cube", "--resolution", "64", "--repeat", "1", "--json"], None),
    "bench_bias_axis.py": (["--resolution", "64", "--repeat", "1", "--rss-resolutions", "64"],
                           ["sweep of 64 bias values", "whole processes, empty cache", "peak RSS, sweep of 1024"]),
    "bench_cache.py": (["--resolution", "64", "--bias", "0.02"],
                       ["first sweep, empty caches", "identical sweep again", "reference stage: computed"]),
    "bench_compare_cost.py": (["spot_cube", "--repeat", "1", "--resolution", "64", "--json"], None),
    "bench_shadow_techniques.py": (["--view", "24", "--max-resolution", "64"],
                                   ["## edge_mae", "| spot_cube | 64 |", "## grazing: acne and leak against bias per mode",
                                    "## stacked: light bleeding", "| msm | 8 |", "| 4 x 64 | practical:0.75 | stable |",
                                    "### shimmer", "| stable | 0.5 |"]),
    "bench_startup.py": (["--pairs", "1"], ["bare import", "compare --json", "compare --out"]),
    "ibl_peers_furnace.py": (["--alphas", "0.3", "--size", "24", "--reference-spp", "64", "--cube-resolution", "16",
                              "--ibl-samples", "8", "--backends", "moderngl,babylon"],
                             ["| 0.3 | moderngl |", "| 0.3 | babylon |"]),
    "bench_threejs.py": (["--scenes", "spot_cube", "--critical", "", "--max-resolution", "64"],
                         ["| spot_cube | three defaults | spot |", "| spot_cube | double 2048 bias 0 | spot |"]),
}


def run(script: str, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT)


def test_every_benchmark_has_a_tiny_case():
    assert SCRIPTS and sorted(TINY) == SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_answers_help(script):
    p = run(script, "--help", timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("usage: " + script)


def texval_imports(path: Path) -> list[tuple[str, str]]:
    """(module, name) of every ``from texval... import name`` in a script, nested ones included."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "texval":
            out += [(node.module, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names if a.name.split(".")[0] == "texval"]
    return out


def missing_imports(path: Path) -> list[str]:
    """The texval modules and names a script imports that do not exist."""
    missing = []
    for module, name in texval_imports(path):
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            missing.append(f"{module}: {exc}")
            continue
        if name and not hasattr(mod, name):
            try:
                importlib.import_module(f"{module}.{name}")
            except ImportError:
                missing.append(f"{module}.{name}")
    return missing


@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_imports_exist(script):
    """Each texval name a script imports exists (a stale import fails here, not only in the slow run)."""
    assert missing_imports(BENCH / script) == []


def test_the_import_check_sees_a_stale_import(tmp_path):
    """Negative control of the import check: a module or a name that is gone is caught, nested in a function or not."""
    f = tmp_path / "bench_x.py"
    f.write_text("from texval.scenes import load_scene, no_such_scene_name\n\n"
                 "def main():\n    from texval.no_such_module import x\n    import texval.rasterized.gl\n")
    assert texval_imports(f) == [("texval.scenes", "load_scene"), ("texval.scenes", "no_such_scene_name"),
                                 ("texval.no_such_module", "x"), ("texval.rasterized.gl", "")]
    missing = missing_imports(f)
    assert missing[0] == "texval.scenes.no_such_scene_name" and missing[1].startswith("texval.no_such_module: ")
    assert len(missing) == 2


def test_the_equality_diff_allows_only_the_named_new_keys(tmp_path, capsys):
    """``compare_equality.py diff --new-key technique``: a field the second dump adds passes, a changed value does not."""
    sys.path.insert(0, str(BENCH))
    try:
        eq = importlib.import_module("compare_equality")
    finally:
        sys.path.remove(str(BENCH))
    old = {"lights": [{"index": 0, "acne_rate": 0.1}], "images": [{"technique": "lightmap", "mae": 0.2}]}
    new = {"lights": [{"index": 0, "technique": "shadow_map", "acne_rate": 0.1}], "images": [{"technique": "lightmap", "mae": 0.2}]}
    for d, doc in (("a", old), ("b", new)):
        (tmp_path / d / "spot_cube").mkdir(parents=True)
        (tmp_path / d / "spot_cube" / "stdout.json").write_text(json.dumps(doc))
    assert eq.diff(tmp_path / "a", tmp_path / "b") == 1
    assert eq.diff(tmp_path / "a", tmp_path / "b", ["technique"]) == 0
    new["lights"][0]["acne_rate"] = 0.2
    (tmp_path / "b" / "spot_cube" / "stdout.json").write_text(json.dumps(new))
    assert eq.diff(tmp_path / "a", tmp_path / "b", ["technique"]) == 1
    new["lights"][0]["acne_rate"] = 0.1
    (tmp_path / "b" / "spot_cube" / "stdout.json").write_text(json.dumps(new))
    # a new output file passes only when named, and only as an addition
    (tmp_path / "b" / "spot_cube" / "pixels_L0.npz").write_bytes(b"x")
    assert eq.diff(tmp_path / "a", tmp_path / "b", ["technique"]) == 1
    assert eq.diff(tmp_path / "a", tmp_path / "b", ["technique"], ["pixels_L*.npz"]) == 0
    (tmp_path / "a" / "spot_cube" / "pixels_L0.npz").write_bytes(b"y")
    assert eq.diff(tmp_path / "a", tmp_path / "b", ["technique"], ["pixels_L*.npz"]) == 1
    capsys.readouterr()






@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_runs_a_tiny_case(script):
    if script == "bench_threejs.py" and (why := page_backend_missing("threejs")) is not None:
        pytest.skip(f"three.js backend unavailable: {why}")
    if script in ("babylon_pcss_area.py", "ibl_peers_furnace.py") and (why := page_backend_missing("babylon")) is not None:
        pytest.skip(f"babylon backend unavailable: {why}")
    args, markers = TINY[script]
    p = run(script, *args)
    assert p.returncode == 0, p.stderr[-3000:]
    if markers is not None:
        for m in markers:
            assert m in p.stdout, (m, p.stdout[-3000:])
        return
    doc = json.loads(p.stdout)
    rows = doc["rows"] if isinstance(doc, dict) else doc
    assert rows
    times = {"bench_area_estimator.py": ("ours_ms", "mitsuba_ms"), "bench_backends.py": ("moderngl_ms", "pyrender_ms"),
             "bench_compare_cost.py": ("reference_ms", "raster_ms")}[script]
    for r in rows:
        assert all(r[k] > 0 for k in times), r


@pytest.mark.slow
def test_babylon_pcss_is_graded_against_the_area_reference():
    """``babylon_pcss_area.py --tiny``: texval's and Babylon's PCSS both graded against V* with finite numbers, and
    two expectations that do not come from the script's own code: against a soft reference Babylon's PCSS is closer
    than its unfiltered shadow of the same stand-in spot, and a larger contactHardeningLightSizeUVRatio (x0, x1, x4
    of the mapped size) widens Babylon's filter disc, so it lets more light into the umbrae: the mean V - V* rises."""
    import math

    if (why := page_backend_missing("babylon")) is not None:
        pytest.skip(f"babylon backend unavailable: {why}")
    p = run("babylon_pcss_area.py", "--tiny", "--json")
    assert p.returncode == 0, p.stderr[-3000:]
    doc = json.loads(p.stdout)
    rows = {r["method"]: r for r in doc["rows"]}
    for m in ("texval pcss (moderngl)", "babylon pcss", "babylon none (hard)"):
        for k in ("visibility_mae", "penumbra_width_error_px"):
            assert rows[m][k] is not None and math.isfinite(rows[m][k]), (m, k, rows[m])
    assert rows["babylon pcss"]["settings"]["light_size_uv"] == doc["light_size_uv"] > 0
    assert rows["babylon pcss"]["visibility_mae"] < rows["babylon none (hard)"]["visibility_mae"]
    bias = [rows[m]["visibility_bias"] for m in ("babylon pcss, light size x0", "babylon pcss", "babylon pcss, light size x4")]
    assert bias[0] < bias[1] < bias[2], bias
