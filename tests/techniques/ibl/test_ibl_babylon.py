"""Babylon.js's peer of image-based lighting (ReflectionProbe + HDRFiltering + PBRMaterial at metallic 1) against the
furnace's analytic values, against Mitsuba and against numerical integration of its own environment-BRDF LUT.

Babylon's split sum with F0 = F90 = 1 is the prefiltered radiance times its LUT's second channel; its energy
conservation (multiple scattering, on by default) multiplies that by 1 / LUT.y, and can be turned off: the peer draws
both. Babylon's LUT is the directional albedo of GGX with height-correlated Smith masking, format 1's (and Mitsuba's)
is separable Smith, so Babylon's image without the compensation differs from the reference by the difference of the
two albedos, and is checked against exactly that, computed here by quadrature.
"""

import numpy as np
import pytest
from helpers import page_backend_missing

import tolerances as tol
from test_ibl_furnace import furnace

MISSING = page_backend_missing("babylon")
pytestmark = pytest.mark.skipif(MISSING is not None, reason=f"Babylon.js backend unavailable: {MISSING}")


def _lambda(c, a):
    c2 = np.maximum(c * c, 1e-300)
    return 0.5 * (-1.0 + np.sqrt(1.0 + a * a * np.maximum(1.0 - c2, 0.0) / c2))


def albedo_height_correlated(mu, alpha, nodes: int = 64):
    """The directional albedo of GGX with height-correlated Smith G2 = 1 / (1 + Lambda_i + Lambda_o) and Fresnel 1,
    by Gauss-Legendre quadrature over the half vector sampled as D(m) cos(theta_m) (Walter et al. 2007)."""
    from texval.techniques.ibl.lobe import sample_ggx_normals

    x, w = np.polynomial.legendre.leggauss(nodes)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    u = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1).reshape(-1, 2)
    wt = np.outer(w, w).ravel()
    c = np.atleast_1d(np.asarray(mu, np.float64))[:, None]
    a = np.broadcast_to(np.asarray(alpha, np.float64), c.shape)
    m = sample_ggx_normals(np.broadcast_to(u, (c.shape[0],) + u.shape), a)
    im = m[..., 0] * np.sqrt(np.maximum(1.0 - c * c, 0.0)) + m[..., 2] * c
    co = 2.0 * im * m[..., 2] - c
    g = 1.0 / (1.0 + _lambda(c, a) + _lambda(np.maximum(co, 1e-12), a))
    return np.where((co > 0) & (im > 0), g * im / (c * m[..., 2]), 0.0) @ wt


def sphere_nv(scene):
    """N.V of each pixel's ray with the furnace's sphere (radius 0.6 at the origin), from the analytic normal; NaN off it."""
    from texval.rasterized.threejs.renderer import pixel_rays

    d = pixel_rays(scene)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.asarray(scene.camera.position, np.float64)
    b = d @ o
    disc = b * b - (o @ o - 0.36)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    n = o + t[..., None] * d
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.where(disc > 0, np.clip(np.sum(-d * n, axis=-1), 0.0, 1.0), np.nan)


def test_babylons_lut_is_the_height_correlated_ggx_albedo(tmp_path):
    """Babylon's default environment-BRDF LUT (its second channel, read back as PBRMaterial samples it) is the
    height-correlated GGX albedo; against format 1's separable-Smith DFG table it is higher at grazing rough texels."""
    from texval.rasterized.babylon import BabylonRenderer
    from texval.techniques.ibl.lobe import dfg_lookup, dfg_table

    with BabylonRenderer() as r:
        lut, nv, rough, info = r.environment_brdf_lut(furnace(tmp_path, 0.3, res=16))
    assert (info["width"], info["height"]) == (256, 256)
    hc = np.array([albedo_height_correlated(nv, max(p * p, 1e-4)) for p in rough])
    sep = np.array([dfg_lookup(dfg_table(), nv, max(p * p, 1e-4)) for p in rough])
    assert np.abs(lut[..., 1] - hc).max() <= tol.BABYLON_LUT_ABS
    # the Smith form is the difference: near 0 where smooth (off grazing), large at grazing rough texels
    smooth = np.ix_(rough < 0.3, nv > 0.1)
    assert np.abs(lut[..., 1][smooth] - sep[smooth]).max() <= tol.BABYLON_LUT_ABS
    assert (lut[rough > 0.85, 0, 1] - sep[rough > 0.85, 0]).min() >= tol.BABYLON_SMITH_GRAZING_MIN


@pytest.mark.parametrize("alpha", [pytest.param(0.1, marks=pytest.mark.slow), 0.6])
def test_babylon_in_the_furnace(tmp_path, alpha):
    """Inside walls of radiance 1: with energy conservation Babylon's image is 1; without it, its excess over Mitsuba
    per N.V bin is the height-correlated albedo minus format 1's (separable Smith), and its compensation adds 1 - LUT.y."""
    from texval.rasterized.babylon import BabylonRenderer
    from texval.reference.radiance_cache import cached_radiance
    from texval.reference.render import render_reference
    from texval.techniques.ibl.lobe import dfg_lookup, dfg_table
    from texval.techniques.radiance import PASSES, region
    from texval.techniques.reflection_map.config import ReflectionConfig

    scene = furnace(tmp_path, alpha, res=32)
    k = len(scene.objects) - 1
    with BabylonRenderer() as r:
        out = r.render_ibl(scene, ReflectionConfig(cube_resolution=16), k, np.sqrt(alpha), 16)
    px = out["object_id"] == k
    assert px.sum() > 200
    assert np.abs(out["image"][px] - 1.0).max() <= tol.BABYLON_FURNACE_ABS
    info = out["info"]
    assert info["prefiltered"] and info["energy_conservation"] and not info["energy_conservation_when_off"]
    assert info["height_correlated"] and info["lod_based"] and not info["realtime_filtering"] and not info["final_clamp"]
    ref, _ = cached_radiance(scene, spp_per_pass=256 // PASSES, passes=PASSES)
    mask = region(render_reference(scene, shaded=False).object_id, out["object_id"], [k])
    mu = sphere_nv(scene)
    rows = 0
    for lo, hi in ((0.0, 0.4), (0.4, 0.7), (0.7, 1.01)):
        sel = mask & (mu >= lo) & (mu < hi)
        if sel.sum() < 10:
            continue
        hc = albedo_height_correlated(mu[sel], alpha)
        sep = dfg_lookup(dfg_table(), mu[sel], alpha)
        excess = float(np.mean(out["image_no_ms"][sel] - ref.mean[sel]))
        se = float(np.sqrt(np.sum(ref.var_of_mean[sel]) / 3.0) / sel.sum())
        want = float(np.mean(hc - sep))
        assert abs(excess - want) <= 5 * se + tol.BABYLON_NO_MS_ABS, (alpha, lo, excess, want, se)
        term = float(np.mean(out["image"][sel] - out["image_no_ms"][sel]))
        assert term == pytest.approx(float(np.mean(1.0 - hc)), abs=tol.BABYLON_NO_MS_ABS), (alpha, lo)
        rows += 1
    assert rows >= 2


def test_babylon_reads_back_radiance_above_its_clamp(tmp_path):
    """Walls of radiance 40: Babylon's PBR output is clamped to 0..30 unless skipFinalColorClamp; the peer reads 40."""
    from texval.rasterized.babylon import BabylonRenderer
    from texval.scenes import load_scene_file
    from texval.techniques.reflection_map.config import ReflectionConfig

    furnace(tmp_path, 0.3, res=16)
    p = tmp_path / "furnace_0.3.toml"
    p.write_text(p.read_text().replace("radiance = [1.0, 1.0, 1.0]", "radiance = [40.0, 40.0, 40.0]"))
    scene = load_scene_file(p)
    k = len(scene.objects) - 1
    with BabylonRenderer() as r:
        out = r.render_ibl(scene, ReflectionConfig(cube_resolution=8), k, np.sqrt(0.3), 4)
    px = out["object_id"] == k
    assert np.abs(out["image"][px] - 40.0).max() <= 40.0 * tol.BABYLON_FURNACE_ABS


def _run(scene, spp=64, backend="babylon", **reflection):
    from texval.run.compare import compare
    from texval.techniques.ibl.config import IblConfig
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig

    return compare(scene, backend=backend, configs={IblConfig: IblConfig(samples=16),
                                                    ReflectionConfig: ReflectionConfig(cube_resolution=16, **reflection),
                                                    RadianceConfig: RadianceConfig(reference_spp=spp)})


def test_babylon_entries_carry_its_measured_multiscatter_term(tmp_path):
    """compare --backend babylon on the furnace: the entry's multiscatter_mae is Babylon's own term, the mean of
    1 - A_hc(N.V, alpha) over the sphere (N.V analytic, A_hc by quadrature): roughness sqrt(alpha) reached the page."""
    scene = furnace(tmp_path, 0.3, res=24)
    (e,) = _run(scene)["ibl"]
    assert e["status"] == "ok" and e["lod_error"] is None and "HDRFiltering" in e["lod_error_reason"]
    assert e["settings"]["babylon_roughness"] == pytest.approx(np.sqrt(0.3))
    assert e["settings"]["babylon_prefilter_samples"] == 16 and e["settings"]["babylon_lod_generation_scale"] == 0.8
    mu = sphere_nv(scene)
    on = np.isfinite(mu)
    want = float(np.mean(1.0 - albedo_height_correlated(mu[on], 0.3)))
    assert e["multiscatter_mae"] == pytest.approx(want, rel=tol.BABYLON_ENTRY_TERM_REL)
    assert e["radiance_mae"] > e["radiance_mae_without_multiscatter"] and 0 < e["multiscatter_explained"] < 1
    assert set(e["timing_ms"]) >= {"capture", "prefilter", "main_pass"} and e["texval_timing_ms"]


@pytest.mark.slow
def test_babylon_on_a_small_glossy_room(tmp_path):
    """glossy_room at 48 x 48: the four spheres (specular 1) have finite Babylon entries, box as well as cube; the
    other receivers are unsupported with their reason; a box --probe off the box's centre makes every receiver unsupported."""
    import json

    from texval.scenes import load_scene_file
    from texval.scenes import library_path

    lib = library_path("glossy_room")
    text = lib.read_text().replace("resolution = [256, 256]", "resolution = [48, 48]")
    (tmp_path / "textures").symlink_to(lib.parent / "textures")  # the emissive walls' textures
    p = tmp_path / "glossy_room.toml"
    p.write_text(text)
    scene = load_scene_file(p)
    for method in ("cube", "box"):
        es = _run(scene, spp=64, method=method)["ibl"]
        ok = [e for e in es if e["status"] == "ok"]
        assert len(ok) == 4, [(e["object"], e.get("reason")) for e in es]
        for e in ok:
            for key in ("radiance_mae", "split_sum_error", "capture_error", "multiscatter_mae",
                        "radiance_mae_without_multiscatter", "texval_split_sum_mae"):
                assert np.isfinite(e[key]), (method, e["object"], key)
        assert all("Babylon's peer is PBRMaterial" in e["reason"] for e in es if e["status"] != "ok")
        json.dumps(es, allow_nan=False)
    es = _run(scene, spp=64, method="box", probe=(0.1, 1.0, 0.2))["ibl"]
    assert es and all(e["status"] == "unsupported" and "boundingBoxPosition" in e["reason"] for e in es)


def test_the_sweep_crosses_babylon(tmp_path, capsys):
    """--backend moderngl,babylon --reflection cube,box: Babylon has rows for both methods, with its measured term and
    its capture + prefilter + main pass as technique_ms; its lobe (texval's, over texval's capture) is moderngl's."""
    from texval.cli import main
    from texval.techniques.ibl.rows import IBL

    furnace(tmp_path, 0.6, res=24)
    out = tmp_path / "sw"
    rc = main(["sweep", str(tmp_path / "furnace_0.6.toml"), "--out", str(out), "--backend", "moderngl,babylon", "--reflection",
               "cube,box", "--cube-resolution", "16", "--ibl-samples", "8", "--reference-spp", "64", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    rows = {(r["backend"], r["method"]): r for r in IBL.read(out / IBL.file)}
    assert set(rows) == {(b, m) for b in ("moderngl", "babylon") for m in ("cube", "box")}
    mine, bab = rows[("moderngl", "cube")], rows[("babylon", "cube")]
    assert bab["status"] == "ok" and bab["multiscatter_mae"] > 0 and mine["multiscatter_mae"] is None
    assert bab["technique_ms"] > 0 and bab["prefilter_ms"] > 0 and bab["main_pass_ms"] > 0
    assert bab["capture_error"] == mine["capture_error"]
