"""three.js's peer of image-based lighting (PMREMGenerator + MeshStandardMaterial at metalness 1) against the
furnace's analytic value and against Mitsuba: its error is its multiple-scattering compensation."""

import numpy as np
import pytest
from helpers import page_backend_missing

import tolerances as tol
from test_ibl_furnace import furnace




MISSING = page_backend_missing("threejs")
pytestmark = pytest.mark.skipif(MISSING is not None, reason=f"three.js backend unavailable: {MISSING}")


def _run(scene, spp=128, **ibl):
    from texval.run.compare import compare
    from texval.techniques.ibl.config import IblConfig
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig

    return compare(scene, backend="threejs", configs={IblConfig: IblConfig(samples=16, **ibl),
                                                      ReflectionConfig: ReflectionConfig(cube_resolution=16),
                                                      RadianceConfig: RadianceConfig(reference_spp=spp)})


@pytest.mark.parametrize("alpha", [pytest.param(0.1, marks=pytest.mark.slow), 0.6])
def test_three_in_the_furnace_is_one_and_its_error_is_the_multiscatter_term(tmp_path, alpha):
    from texval.rasterized.threejs import ThreejsRenderer
    from texval.reference.radiance_cache import cached_radiance
    from texval.techniques.ibl.lobe import dfg_lookup, dfg_table
    from texval.techniques.radiance import PASSES
    from texval.techniques.reflection_map.config import ReflectionConfig

    scene = furnace(tmp_path, alpha, res=32)
    k = len(scene.objects) - 1
    with ThreejsRenderer() as r:
        out = r.render_ibl(scene, ReflectionConfig(cube_resolution=16), k, np.sqrt(alpha))
    px = out["object_id"] == k
    assert px.sum() > 200
    assert np.abs(out["image"][px] - 1.0).max() <= tol.THREE_FURNACE_ABS
    # against Mitsuba (roughconductor, single scattering): per N.V bin the excess is (1 - A)
    ref, _ = cached_radiance(scene, spp_per_pass=256 // PASSES, passes=PASSES)
    from texval.reference.render import render_reference
    from texval.techniques.radiance import region

    mask = region(render_reference(scene, shaded=False).object_id, out["object_id"], [k])
    cam = scene.camera
    # N.V of the sphere's pixels from its analytic normal (centre at the origin), the camera on +z
    from texval.rasterized.threejs.renderer import pixel_rays

    d = pixel_rays(scene)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.asarray(cam.position, np.float64)
    b = d @ o
    t = -b - np.sqrt(np.maximum(b * b - (o @ o - 0.36), 0.0))
    n = o + t[..., None] * d
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    mu = np.clip(np.sum(-d * n, axis=-1), 0.0, 1.0)
    term = 1.0 - dfg_lookup(dfg_table(), mu, alpha)
    rows = 0
    for lo, hi in ((0.0, 0.4), (0.4, 0.7), (0.7, 1.01)):
        sel = mask & (mu >= lo) & (mu < hi)
        if sel.sum() < 10:
            continue
        excess = float(np.mean(out["image"][sel] - ref.mean[sel]))
        se = float(np.sqrt(np.sum(ref.var_of_mean[sel]) / 3.0) / sel.sum())
        want = float(np.mean(term[sel]))
        assert abs(excess - want) <= 5 * se + tol.THREE_MULTISCATTER_REL * want, (alpha, lo, excess, want, se)
        rows += 1
    assert rows >= 2


def test_three_entries_and_unsupported_materials(tmp_path):
    from test_ibl_technique import room

    res = _run(room(tmp_path, res=24), spp=64)
    es = {e["object"]: e for e in res["ibl"]}
    # the floor is diffuse, the ball a glossy mix of specular weight 0.7: three's metal cannot draw either
    assert es[1]["status"] == "unsupported" and "diffuse" in es[1]["reason"]
    assert es[2]["status"] == "unsupported" and "specular weight 0.7" in es[2]["reason"]
    res = _run(furnace(tmp_path, 0.3, res=24), spp=64)
    (e,) = res["ibl"]
    assert e["status"] == "ok" and e["lod_error"] is None and e["lod_error_reason"]
    assert e["settings"]["three_roughness"] == pytest.approx(np.sqrt(0.3))
    assert e["multiscatter_mae"] > 0 and e["radiance_mae"] > e["radiance_mae_without_multiscatter"]
    assert set(e["timing_ms"]) >= {"capture", "prefilter", "main_pass"}


def test_the_sweep_crosses_the_backends(tmp_path, capsys, caplog):
    """--backend moderngl,threejs: one row per backend; three's row is the peer's entry (its multiscatter term, its
    capture + PMREM + main pass time), and --reflection box is left out of three's units (a note line)."""
    from texval.cli import main
    from texval.techniques.ibl.rows import IBL

    furnace(tmp_path, 0.6, res=24)
    out = tmp_path / "sw"
    rc = main(["sweep", str(tmp_path / "furnace_0.6.toml"), "--out", str(out), "--backend", "moderngl,threejs", "--reflection",
               "cube,box", "--cube-resolution", "16", "--ibl-samples", "8", "--reference-spp", "64", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    rows = {(r["backend"], r["method"]): r for r in IBL.read(out / IBL.file)}
    assert set(rows) == {("moderngl", "cube"), ("moderngl", "box"), ("threejs", "cube")}
    assert "--reflection box left out of the units of --backend threejs" in caplog.text
    three, mine = rows[("threejs", "cube")], rows[("moderngl", "cube")]
    assert three["multiscatter_mae"] > 0 and mine["multiscatter_mae"] is None
    assert three["radiance_mae"] > mine["radiance_mae"] and three["technique_ms"] > 0 and three["main_pass_ms"] > 0
    assert three["capture_error"] == mine["capture_error"]  # texval's lobe over texval's capture, in both
