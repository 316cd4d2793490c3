"""Radiance-judged techniques end to end: specular maps, opacity maps, light maps.

What these must show (numbers in tests/tolerances.py):

- specular maps: at most SPECULAR_SIGNIFICANT_MAX of the specular plane's
  pixels differ significantly from the noisy reference;
- light maps: the error falls monotonically over five resolutions and
  bilinear beats nearest at each;
- opacity maps: behind the fence, ``shadow_alpha`` off is far worse than
  on, and on is within the usual shadow-map error;
- every entry reports the reference's noise level and spp.
"""

from __future__ import annotations

import csv
import json
import math
import time

import pytest

from tests import tolerances as tol

LIGHTMAP_RESOLUTIONS = (4, 8, 16, 32, 64)


@pytest.fixture(scope="module")
def specular_result(tmp_path_factory):
    from helpers import compare

    out = tmp_path_factory.mktemp("specular")
    from texval.scenes import load_scene

    return compare(load_scene("specular_tiles"), out=out), out


@pytest.fixture(scope="module")
def fence_result(tmp_path_factory):
    from helpers import compare
    from texval.scenes import load_scene

    out = tmp_path_factory.mktemp("fence")
    return compare(small(load_scene("fence")), out=out), out


def small(scene, side: int = 256):
    """The scene at a side x side camera: the fence's own-estimator reference costs 4x less."""
    from dataclasses import replace

    return replace(scene, camera=replace(scene.camera, resolution=(side, side)))


def _entry(result, technique):
    (e,) = [e for e in result["images"] if e["technique"] == technique]
    assert e["status"] == "ok"
    return e


def test_specular_map_few_significant_pixels(specular_result):
    result, _ = specular_result
    e = _entry(result, "specular_map")
    assert e["pixels"] > 50_000
    assert e["significant_share"] <= tol.SPECULAR_SIGNIFICANT_MAX, e
    assert e["integrator"] == "direct"
    assert e["reference_spp"] >= 128 and e["reference_passes"] == 32
    assert math.isfinite(e["reference_noise"]) and e["reference_noise"] > 0
    for k in ("mae", "flip_mean", "delta_e2000_mean", "ssim"):
        assert math.isfinite(e[k])


def test_specular_map_outputs_and_report(specular_result):
    result, out = specular_result
    for name in ("radiance_reference.exr", "radiance_reference_var.exr", "specular_map_raster.png", "specular_map_error.png",
                 "specular_map_significant.png", "report.html", "result.json"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "result.json").read_text())
    assert doc["images"][0]["technique"] == "specular_map"
    html = (out / "report.html").read_text()
    assert "Specular maps" in html and "significant share" in html


def test_opacity_shadow_alpha_off_is_the_bug(fence_result):
    result, _ = fence_result
    e = _entry(result, "opacity_map")
    assert e["shadow_alpha"] is True and e["counterpart"]["shadow_alpha"] is False
    (on,) = e["shadows"]
    (off,) = e["counterpart"]["shadows"]
    assert on["receiver_pixels"] > 1_500
    # on: within the usual shadow-map error (the slat edges sit inside the
    # 2 px band acne excludes; leaks include the edge pixels)
    assert on["acne_rate"] <= tol.CUTOUT_ACNE_MAX, on
    assert on["leak_rate"] <= tol.CUTOUT_LEAK_MAX, on
    # off: the gaps' light is lost, far above on
    bad_off = off["acne_rate"] + off["leak_rate"]
    bad_on = on["acne_rate"] + on["leak_rate"]
    assert bad_off >= tol.CUTOUT_OFF_MIN, off
    assert bad_off >= tol.CUTOUT_OFF_RATIO * max(bad_on, 1e-4)


def test_significance_test_has_power():
    """Negative control: a 3 % brighter raster, or a wrong roughness, must be flagged on most pixels."""
    import numpy as np

    from texval.compare.noise import significant_share
    from texval.scenes import load_scene
    from texval.techniques.radiance import ALPHA, shared
    from texval.techniques.registry import technique
    from texval.techniques.session import Session

    with Session(load_scene("specular_tiles")) as s:
        spec = technique("specular_map")
        spec.prepare(s)
        entry = spec.compare(s).entries["images"][0]
        ref = shared(s).reference()
        test, mask = shared(s).tests["specular_map"]
    share = significant_share(ref.mean, ref.var_of_mean, np.nan_to_num(test) * 1.03, mask=mask, alpha=ALPHA,
                              dof=ref.passes - 1)
    assert share >= tol.NEGATIVE_CONTROL_SHARE_MIN
    assert entry["significant_share"] <= tol.SPECULAR_SIGNIFICANT_MAX


def test_opacity_coverage(fence_result):
    result, out = fence_result
    e = _entry(result, "opacity_map")
    assert e["footprint_pixels"] > 2_500
    assert e["coverage_error"] <= tol.COVERAGE_MAX, e
    assert e["integrator"] == "texval_direct_transparent"
    assert (out / "opacity_shadow_alpha_off_L0.png").is_file() and (out / "opacity_shadow_alpha_on_L0.png").is_file()
    html = (out / "report.html").read_text()
    assert "shadow-alpha off beside on" in html


def test_opacity_threshold_changes_coverage():
    """A threshold far from the reference's 0.5 must show as coverage error (the metric can fail)."""
    from texval.techniques.radiance import coverage_error
    from helpers import ShadowMapConfig
    from texval.rasterized.gl import gl_context
    from texval.rasterized.shadows import ShadowRenderer
    from texval.reference import render_reference
    from texval.scenes import load_scene
    import numpy as np

    sc = load_scene("fence")
    ref = render_reference(sc, shaded=False)
    with gl_context() as ctx:
        r = ShadowRenderer(ctx)
        try:
            ids = {t: r.gbuffer(sc, ShadowMapConfig(alpha_threshold=t))[2] for t in (0.5, 0.0)}
        finally:
            r.release()
    footprint = (ids[0.0] == 1) | (ref.object_id == 1)
    good = coverage_error(ref.object_id, ids[0.5], footprint)
    solid = coverage_error(ref.object_id, ids[0.0], footprint)
    assert good <= tol.COVERAGE_MAX
    assert solid >= tol.COVERAGE_SOLID_MIN
    assert np.isnan(coverage_error(ref.object_id, ids[0.5], np.zeros_like(footprint)))


@pytest.fixture(scope="module")
def lightmap_sweep(tmp_path_factory):
    from helpers import sweep
    from texval.scenes import load_scene

    out = tmp_path_factory.mktemp("lmsweep")
    spec = dict(bias=(0.02,), resolution=(1024,), lightmap_resolution=LIGHTMAP_RESOLUTIONS,
                lightmap_filter=("nearest", "bilinear"), reference_spp=128)
    t0 = time.perf_counter()
    sweep(load_scene("lightmap_room"), out, progress=lambda d, t, m: None, **spec)
    wall_ms = (time.perf_counter() - t0) * 1e3
    with open(out / "lightmap.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["_wall_ms"] = wall_ms
    return rows, out


def test_lightmap_error_falls_with_resolution(lightmap_sweep):
    rows, _ = lightmap_sweep
    assert len(rows) == 2 * len(LIGHTMAP_RESOLUTIONS)
    for f in ("nearest", "bilinear"):
        sel = sorted((float(r["lightmap_resolution"]), float(r["mae"])) for r in rows if r["lightmap_filter"] == f)
        errs = [e for _, e in sel]
        assert all(b < a for a, b in zip(errs, errs[1:])), (f, sel)


def test_lightmap_bilinear_beats_nearest(lightmap_sweep):
    rows, _ = lightmap_sweep
    by = {(float(r["lightmap_resolution"]), r["lightmap_filter"]): float(r["mae"]) for r in rows}
    for res in LIGHTMAP_RESOLUTIONS:
        assert by[(res, "bilinear")] < by[(res, "nearest")], res


def test_lightmap_rows_report_cost_and_noise(lightmap_sweep):
    rows, out = lightmap_sweep
    # the sweep's own wall time bounds every bake (one per resolution, shared by the filters) and frame
    wall = rows[0]["_wall_ms"]
    bakes = {float(r["lightmap_resolution"]): float(r["bake_ms"]) for r in rows}
    assert 0 < sum(bakes.values()) <= wall, (bakes, wall)
    for r in rows:
        assert 0 < float(r["frame_ms"]) <= wall
        assert math.isclose(float(r["bake_frame_ratio"]), float(r["bake_ms"]) / float(r["frame_ms"]), rel_tol=1e-3)
        assert int(r["reference_spp"]) == 128
        assert float(r["reference_noise"]) > 0
        assert int(r["edge_pixels"]) > 0
    html = (out / "report.html").read_text()
    assert 'id="lightmaps"' in html and 'alt="mean absolute error"' in html and 'alt="error within 3 px of shadow edges"' in html


def test_lightmap_sweep_resumes(lightmap_sweep):
    from helpers import sweep
    from texval.scenes import load_scene

    rows, out = lightmap_sweep
    before = (out / "lightmap.csv").read_text()
    spec = dict(bias=(0.02,), resolution=(1024,), lightmap_resolution=LIGHTMAP_RESOLUTIONS,
                lightmap_filter=("nearest", "bilinear"), reference_spp=128)
    msgs = []
    sweep(load_scene("lightmap_room"), out, progress=lambda d, t, m: msgs.append(m), **spec)
    assert (out / "lightmap.csv").read_text() == before
    assert not any(m.startswith("light_map: lightmap_") for m in msgs)


def test_lightmap_compare_entry(tmp_path):
    from helpers import compare
    from texval.techniques.light_map.config import LightmapConfig
    from texval.scenes import load_scene

    res = compare(load_scene("lightmap_room"), lightmap=LightmapConfig(resolution=16, filter="bilinear"),
                  reference_spp=64, out=tmp_path)
    e = _entry(res, "lightmap")
    assert e["objects"] == [0, 1]
    assert e["texels"] == [[96, 96], [96, 48]]
    assert e["reference_spp"] == 64
    assert res["settings"]["lightmap"] == {"resolution": 16.0, "filter": "bilinear", "alpha_threshold": 0.5}
    assert (tmp_path / "lightmap_O0.exr").is_file()
    assert "Light maps" in (tmp_path / "report.html").read_text()


def test_pyrender_maps_unsupported():
    from helpers import compare
    from texval.scenes import load_scene

    res = compare(load_scene("specular_tiles"), backend="pyrender")
    (e,) = res["images"]
    assert e["status"] == "unsupported" and e["reason"]


def test_cli_option_errors(tmp_path, capsys):
    from texval.cli import main

    assert main(["compare", "fence", "--shadow-alpha", "maybe"]) == 2
    assert "--shadow-alpha" in capsys.readouterr().err
    assert main(["compare", "fence", "--alpha-threshold", "1.5"]) == 2
    assert "--alpha-threshold" in capsys.readouterr().err
    assert main(["compare", "spot_cube", "--lightmap-filter", "nearest"]) == 2
    assert "--lightmap-filter" in capsys.readouterr().err
    assert main(["compare", "spot_cube", "--lightmap-resolution", "-3"]) == 2
    assert "--lightmap-resolution" in capsys.readouterr().err
    sc = tmp_path / "ball.toml"
    sc.write_text(
        'format = 1\nname = "ball"\n[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\nfov_y = 40\nresolution = [32, 32]\n'
        '[[lights]]\ntype = "point"\nposition = [0, 3, 3]\nintensity = [5, 5, 5]\n'
        '[materials.m]\ntype = "diffuse"\nalbedo = [0.5, 0.5, 0.5]\n[[objects]]\nshape = "sphere"\nradius = 1\nmaterial = "m"\n'
    )
    assert main(["compare", str(sc), "--lightmap-resolution", "8"]) == 2
    err = capsys.readouterr().err
    assert "--lightmap-resolution" in err and "no object to light-map" in err
    assert main(["sweep", "spot_cube", "--out", str(tmp_path / "s"), "--lightmap-filter", "cubic", "--lightmap-resolution", "8"]) == 2
    assert "--lightmap-filter" in capsys.readouterr().err
