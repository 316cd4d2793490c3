"""Every JSON file texval writes is strict JSON: ``compare --out`` and ``--json``, ``sweep --out``, ``bench``,
``export``; each file is loaded with a parser that rejects NaN and Infinity. A mirror whose reflected rays all
leave the scene has no parallax statistics: null beside the reason, not NaN."""

from __future__ import annotations

import sys
import types
from pathlib import Path

import numpy as np
import pytest

from strict_files import check_strict_tree, leftovers, reason_siblings, tiny_scene
from texval.cli import main
from texval.kit.io import json_text, loads_strict


def _compare(scene: Path, out: Path, capsys) -> dict:
    capsys.readouterr()
    assert main(["compare", str(scene), "--out", str(out), "--json"]) == 0
    stdout = capsys.readouterr().out
    printed = loads_strict(stdout)
    files = {f.relative_to(out).as_posix() for f in check_strict_tree(out)}
    assert {"result.json", ".texval-manifest.json"} <= files, files
    assert loads_strict((out / "result.json").read_text()) == printed  # --json prints what result.json holds
    assert leftovers(out) == []
    return printed


def test_compare_and_sweep_write_strict_json(tmp_path, capsys):
    scene = tiny_scene("spot_cube", tmp_path / "scenes")
    res = _compare(scene, tmp_path / "c", capsys)
    assert res["lights"][0]["status"] == "ok"
    out = tmp_path / "s"
    assert main(["sweep", str(scene), "--out", str(out), "--quiet", "--resolution", "256", "--bias", "0.01,0.05"]) == 0
    files = {f.relative_to(out).as_posix() for f in check_strict_tree(out)}
    units = [f for f in files if f.startswith("units/")]
    assert {"sweep.json", "summary.json", "images/index.json", ".texval-manifest.json"} <= files and units, files
    assert leftovers(out) == []


def test_export_view_is_strict_json(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["export", "spot_cube", str(out)]) == 0
    files = check_strict_tree(out)
    assert [f.name for f in files] == ["view.json"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["reflect_room", "area_soft", "lightmap_room", "fence", "specular_tiles", "three_lights"])
def test_library_scenes_write_strict_json(name, tmp_path, capsys):
    """Shadows of every light type, reflections, light maps, opacity and specular maps: each compare's files."""
    _compare(tiny_scene(name, tmp_path / "scenes"), tmp_path / "c", capsys)


@pytest.mark.slow
def test_reflection_sweep_and_bench_write_strict_json(tmp_path, capsys):
    out = tmp_path / "s"
    scene = tiny_scene("reflect_room", tmp_path / "scenes")
    assert main(["sweep", str(scene), "--out", str(out), "--quiet", "--resolution", "256", "--bias", "0.02",
                 "--cube-resolution", "32"]) == 0
    assert any(f.parent.name == "units" for f in check_strict_tree(out))
    bench = tmp_path / "b" / "bench.json"
    assert main(["bench", "--quick", "--case", "spot_cube/moderngl", "--repeat", "1", "--out", str(bench)]) in (0, 1)
    doc = loads_strict(bench.read_text())
    assert doc["results"] and reason_siblings(doc) == []


@pytest.mark.slow
def test_cut_outs_outside_the_view_have_no_coverage_error_but_a_reason(tmp_path, capsys):
    """The fence moved out of the view: its footprint is empty, so the coverage error and the image errors are null
    beside their reasons (the coverage error was NaN in result.json)."""
    scene = tiny_scene("fence", tmp_path / "scenes")
    scene.write_text(scene.read_text().replace("translate = [0.0, 0.8, 0.0]", "translate = [30.0, 0.8, 30.0]"))
    res = _compare(scene, tmp_path / "c", capsys)
    (e,) = [x for x in res["images"] if x["technique"] == "opacity_map"]
    assert e["footprint_pixels"] == 0 and e["pixels"] == 0, e
    assert e["coverage_error"] is None and e["coverage_error_reason"] == "no cut-out object is in the view"
    for k in ("mae", "flip_mean", "significant_share"):
        assert e[k] is None and e[f"{k}_reason"].startswith("no pixel to score"), (k, e)


def _frames(hit, lookup, capture=(0.0, 0.0, 0.0), n=16):
    """A synthetic mirror reference and raster frame of n x n mirror pixels (all seen by both)."""
    rng = np.random.default_rng(1)
    img = (0.2 + rng.random((n, n, 3))).astype(np.float32)
    mask = np.ones((n, n), bool)
    ref = types.SimpleNamespace(mirror_mask=mask, hit=np.broadcast_to(np.asarray(hit, np.float64), (n, n, 3)).copy(),
                                image=img, self_hit=np.zeros((n, n), bool), timing_ms={"mirror": 1.0})
    ras = types.SimpleNamespace(mirror_mask=mask, lookup_dir=np.broadcast_to(np.asarray(lookup, np.float64), (n, n, 3)).copy(),
                                capture=np.asarray(capture, np.float64), image=img * 1.1,
                                meta={"settings": {"method": "cube"}}, timing_ms={"frame": 1.0})
    return ref, ras


def test_parallax_of_a_mirror_that_reflects_nothing_is_null_with_its_reason():
    """Every reflected ray leaves the scene (hit is not finite): the angle statistics of no angle are null with a
    reason, and the entry is strict JSON; with hits, the statistics are the angle (here exactly 90 degrees)."""
    from texval.techniques.reflection_map.evaluate import reflector_entry

    ref, ras = _frames(hit=(np.inf, np.inf, np.inf), lookup=(0.0, 0.0, 1.0))
    e = reflector_entry(None, 0, ref, ras)
    for k in ("parallax_error_deg_mean", "parallax_error_deg_p95"):
        assert e[k] is None and "reflected ray" in e[f"{k}_reason"], e
    assert e["mae"] == pytest.approx(float(np.abs(ref.image * 0.1).mean()), rel=1e-5)  # the image is still scored
    assert e["self_reflection_mae"] is None and e["self_reflection_mae_reason"]
    assert e["other_mae"] == pytest.approx(e["mae"]) and "other_mae_reason" not in e
    loads_strict(json_text(e))
    assert reason_siblings(e) == []

    ref, ras = _frames(hit=(1.0, 0.0, 0.0), lookup=(0.0, 0.0, 1.0))  # the true direction +x, the lookup +z
    e = reflector_entry(None, 0, ref, ras)
    assert e["parallax_error_deg_mean"] == pytest.approx(90.0) and e["parallax_error_deg_p95"] == pytest.approx(90.0)
    assert "parallax_error_deg_mean_reason" not in e


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
