"""Area-light shadows (the raster side): the metrics on analytic images, PCSS and accumulate on a plate of
known penumbra, accumulate converging to the reference V*, and the clear refusals."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import tolerances as tol
from helpers import plate_scene_text
from texval.scenes import load_scene
from texval.techniques.area_shadow.metrics import area_metrics, significant_share, transition_width

# -- metrics on analytic images ---------------------------------------------------------------


def test_transition_width_of_a_linear_ramp():
    """A ramp of V from 0 to 1 over 20 px has the 10-90 % width 16 px everywhere inside it (also turned 90 degrees)."""
    h, w, W = 64, 96, 20.0
    x = np.arange(w) + 0.5
    ramp = np.clip((x - 30.0) / W, 0.0, 1.0)
    v = np.tile(ramp, (h, 1))
    mask = np.ones((h, w), bool)
    sigma = 1.5
    width = transition_width(v, mask, sigma)
    inner = (x > 30 + 3 * sigma + 1) & (x < 30 + W - 3 * sigma - 1)
    got = width[5:-5][:, inner]
    assert np.all(np.abs(got - 0.8 * W) <= tol.AREA_RAMP_WIDTH_TOL_PX), (got.min(), got.max())
    wt = transition_width(v.T.copy(), mask.T.copy(), sigma)
    assert np.all(np.abs(wt[inner][:, 5:-5] - 0.8 * W) <= tol.AREA_RAMP_WIDTH_TOL_PX)
    # flat where V is constant: capped at the image's larger side
    assert np.nanmax(width) == pytest.approx(max(h, w))


def test_transition_width_ignores_pixels_outside_the_mask():
    """A receiver's smoothed value mixes receivers only: a hole of non-receivers (V* 0 there) makes no false edge."""
    h, w = 48, 48
    v = np.ones((h, w))
    mask = np.ones((h, w), bool)
    mask[20:28, 20:28] = False
    v[~mask] = 0.0
    width = transition_width(v, mask, 1.5)
    assert np.all(np.isnan(width[~mask]))
    assert np.nanmin(width) == pytest.approx(max(h, w))  # no transition anywhere on the receivers


def test_penumbra_width_error_of_a_too_hard_shadow():
    """A raster ramp half as wide as the reference's, centred on it, no smoothing (so every width is known by hand).

    Kinks lie on pixel centres: V* = clip((x - 40.5) / 40) is 32 px wide (10-90 %) on its penumbra pixels 41..79; V =
    clip((x - 50.5) / 20) is flat (capped at 160 px) on 41..49 and 71..79, 16 px on 51..69, and 32 px at its kinks
    50 and 70 (central differences see half the slope there).
    """
    h, w = 40, 160
    x = np.arange(w) + 0.5
    ref = np.tile(np.clip((x - 40.5) / 40.0, 0.0, 1.0), (h, 1))
    ras = np.tile(np.clip((x - 50.5) / 20.0, 0.0, 1.0), (h, 1))
    mask = np.ones((h, w), bool)
    se = np.where((ref > 0) & (ref < 1), 0.01, 0.0)
    m = area_metrics(ref, se, 16, ras, mask, smoothing=0.0, alpha=0.01, samples=256)
    diffs = [160 - 32] * 9 + [32 - 32] + [16 - 32] * 19 + [32 - 32] + [160 - 32] * 9
    assert m["penumbra_pixels"] == 39 * h
    assert m["penumbra_width_signed_error_px"] == pytest.approx(np.mean(diffs), rel=1e-9)
    assert m["penumbra_width_error_px"] == pytest.approx(np.mean(np.abs(diffs)), rel=1e-9)
    assert m["penumbra_width_reference_px"] == pytest.approx(32.0, rel=1e-9)
    assert m["visibility_mae"] == pytest.approx(np.abs(ras - ref).mean())


def test_acne_and_leak_where_the_reference_is_exact():
    ref = np.array([[1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.5, 0.5]])
    ras = np.array([[1.0, 0.2, 1.0, 0.6], [0.9, 0.0, 0.0, 1.0]])
    m = area_metrics(ref, np.zeros_like(ref), 16, ras, np.ones_like(ref, bool), smoothing=0.0, alpha=0.01, samples=256)
    assert m["acne_rate"] == pytest.approx(1 / 4) and m["leak_rate"] == pytest.approx(1 / 2)
    assert m["lit_pixels"] == 4 and m["umbra_pixels"] == 2 and m["penumbra_pixels"] == 2


def test_significant_share_on_pure_noise_and_on_an_offset():
    """V equal to the truth against V* = truth + noise: some pixel is flagged in about alpha of the trials, at most
    alpha (Sidak); V off by 8 standard errors: flagged almost everywhere."""
    rng = np.random.default_rng(7)
    n, alpha, se = 1000, 0.05, 0.02
    truth = rng.uniform(0.2, 0.8, (1, n))
    stderr = np.full((1, n), se)
    mask = np.ones((1, n), bool)
    flagged = 0
    for _ in range(tol.AREA_NOISE_TRIALS):
        ref = truth + rng.normal(0.0, se, (1, n))
        flagged += significant_share(ref, stderr, 16, truth, mask, alpha=alpha) > 0
    assert flagged <= tol.AREA_NOISE_FLAGGED_MAX, flagged
    ref = truth + rng.normal(0.0, se, (1, n))
    assert significant_share(ref, stderr, 16, ref + 8 * se, mask, alpha=alpha) >= tol.AREA_OFFSET_FLAGGED_MIN


def test_significant_share_floor_where_every_sample_agreed():
    """Where V* is exactly 1 (stderr 0), a V of 1 - 1/N is within the estimate's resolution; a V of 0.5 is not."""
    ref = np.ones((1, 200))
    se = np.zeros_like(ref)
    mask = np.ones_like(ref, bool)
    assert significant_share(ref, se, 16, ref - 1 / 256, mask, samples=256) == 0.0
    assert significant_share(ref, se, 16, ref - 0.5, mask, samples=256) == 1.0


# -- the techniques on a plate of known penumbra ------------------------------------------------

PLATE = plate_scene_text("plate_parallel", resolution=128)


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    p = tmp_path_factory.mktemp("plate") / "plate.toml"
    p.write_text(PLATE)
    return load_scene(str(p))


def _fitted_width(renderer, scene, settings, cfg):
    """Full width of the floor's ramp across the plate's edge (world x): 1 / slope of a line through 0.1 < V < 0.9."""
    from texval.techniques.area_shadow.passes import render_area

    out = render_area(renderer, scene, 0, settings, cfg)
    gpos, _, gid, _ = renderer.gbuffer(scene, settings)
    x = gpos[..., 0].astype(np.float64) + scene.camera.position[0]
    v = out["visibility"]
    sel = (gid == 0) & (v > 0.1) & (v < 0.9)
    slope, _ = np.polyfit(x[sel], v[sel], 1)
    return 1.0 / abs(slope), out


def _analytic_width(scene):
    """w (d_r - d_b) / d_b with w the light's extent along world x and d_b the plate's top face below the light."""
    lt = scene.lights[0]
    x, y, _ = lt.frame()
    w = abs(x[0]) * lt.size[0] + abs(y[0]) * lt.size[1]
    d_r, d_b = 3.0, 3.0 - 1.51
    return w * (d_r - d_b) / d_b


@pytest.mark.parametrize("filt,cfg_kw,rel", [("pcss", {}, tol.AREA_PCSS_WIDTH_REL_TOL),
                                             ("accumulate", {"light_samples": 256, "accumulate_weights": "equal"},
                                              tol.AREA_ACCUMULATE_WIDTH_REL_TOL)])
def test_penumbra_width_of_a_parallel_plate(renderer, plate, filt, cfg_kw, rel):
    from helpers import ShadowMapConfig

    from texval.techniques.area_shadow.config import AreaShadowConfig

    width, out = _fitted_width(renderer, plate, ShadowMapConfig(filter=filt, resolution=1024), AreaShadowConfig(**cfg_kw))
    expect = _analytic_width(plate)
    assert abs(width / expect - 1) <= rel, (width, expect)
    if filt == "pcss":  # the blockers' mean depth is the plate's top face, 1.49 m below the light
        b = out["blocker_depth"]
        assert np.nanmedian(b) == pytest.approx(1.49, abs=tol.AREA_PCSS_BLOCKER_DEPTH_ABS_M)


def _disk_plate(plate):
    """The plate scene with a disk light of radius 0.35 m in place of the rectangle (same centre and normal)."""
    from texval.scenes.model import DiskLight

    lt = plate.lights[0]
    return dataclasses.replace(plate, lights=(DiskLight(lt.position, lt.look_at, 0.35, lt.radiance),))


@pytest.mark.parametrize("filt,cfg_kw,mae_max", [("accumulate", {"light_samples": 256, "accumulate_weights": "equal"},
                                                  tol.AREA_DISK_ACCUMULATE_MAE_MAX),
                                                 ("pcss", {}, tol.AREA_DISK_PCSS_MAE_MAX)])
def test_disk_light_over_a_parallel_plate_matches_the_cut_disk(renderer, plate, filt, cfg_kw, mae_max):
    """Behind the plate's straight edge a floor point at x sees the disk cut by the line x_l = -x (d_r - d_b) / d_b:
    V = (acos(c) - c sqrt(1 - c^2)) / pi, c = -x (d_r - d_b) / (d_b r) (equal weights over the disk, as both
    techniques weigh it)."""
    from helpers import ShadowMapConfig

    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.area_shadow.passes import render_area

    sc = _disk_plate(plate)
    st = ShadowMapConfig(filter=filt, resolution=1024)
    out = render_area(renderer, sc, 0, st, AreaShadowConfig(**cfg_kw))
    gpos, _, gid, _ = renderer.gbuffer(sc, st)
    x = gpos[..., 0].astype(np.float64) + sc.camera.position[0]
    d_r, d_b, r = 3.0, 3.0 - 1.51, 0.35
    c = np.clip(-x * (d_r - d_b) / (d_b * r), -1.0, 1.0)
    expect = (np.arccos(c) - c * np.sqrt(1 - c * c)) / np.pi
    floor = gid == 0
    pen = floor & (expect > 0.02) & (expect < 0.98)
    assert pen.sum() > 1000
    mae = float(np.abs(out["visibility"][pen] - expect[pen]).mean())
    assert mae <= mae_max, mae


@pytest.mark.parametrize("filt", ["none", "pcf3", "hw"])
def test_hard_map_from_the_centre_has_a_sharp_edge_at_the_centre_s_projection(renderer, plate, filt):
    """The hard map's edge lies where the centre's ray grazes the plate's edge (x = 0 on the floor): a texel is about
    2 mm there, so every filter is 0 or 1 beyond 2 cm of it."""
    from helpers import ShadowMapConfig

    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.area_shadow.passes import render_area

    st = ShadowMapConfig(filter=filt, resolution=1024)
    out = render_area(renderer, plate, 0, st, AreaShadowConfig())
    gpos, _, gid, _ = renderer.gbuffer(plate, st)
    x = gpos[..., 0] + plate.camera.position[0]
    v = out["visibility"]
    floor = gid == 0
    assert np.all(v[floor & (x < -0.02)] == 0.0) and np.all(v[floor & (x > 0.02)] == 1.0)


# -- accumulate converges to V* -------------------------------------------------------------------


def test_accumulate_converges_to_the_reference():
    from texval.run.compare import compare
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    sc = load_scene("area_soft")
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(96, 96)))
    mae = {}
    for n in (4, 64):
        r = compare(sc, configs={ShadowMapConfig: ShadowMapConfig(filter="accumulate", resolution=1024),
                                 AreaShadowConfig: AreaShadowConfig(light_samples=n, reference_samples=64)})
        (e,) = r["lights"]
        assert e["status"] == "ok" and e["filter"] == "accumulate" and e["reference_samples"] == 64
        assert r["settings"]["light_samples"] == n and r["settings"]["area_maps"]["0"]["light_samples"] == n
        mae[n] = e["visibility_mae"]
        ch = e["contact_hardening"]  # penumbrae widen away from their casters (the box stands on the floor)
        assert len(ch["distance_m"]) == ch["bins"] and ch["distance_m"] == sorted(ch["distance_m"]) and ch["distance_m"][0] > 0
        assert ch["width_reference_px"][-1] > ch["width_reference_px"][0], ch
        assert r["timing_ms"]["technique"] == e["timing_ms"]["technique"] > 0
    assert mae[64] < mae[4], mae
    assert mae[64] <= tol.AREA_ACCUMULATE_MAE_MAX, mae


# -- refusals and unsupported backends ----------------------------------------------------------


def _cli(capsys, *args):
    from texval.cli import main

    rc = main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err.strip().splitlines()


def test_soft_filters_refuse_delta_lights(capsys):
    rc, _, err = _cli(capsys, "compare", "spot_cube", "--filter", "pcss")
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith("texval: error: option --filter: pcss is for area lights, and light 0 (spot)"), err


def test_area_lights_refuse_moment_filters_and_cascades(capsys):
    rc, _, err = _cli(capsys, "compare", "area_soft", "--filter", "vsm")
    assert rc == 2 and len(err) == 1 and "light 0 (rect) is an area light" in err[0] and "not vsm" in err[0], err
    rc, _, err = _cli(capsys, "compare", "area_soft", "--cascades", "2")
    assert rc == 2 and len(err) == 1 and err[0].startswith("texval: error: option --cascades: cascaded maps are for directional"), err


def test_sweep_of_an_area_light_equals_compare_and_reruns_equal(capsys, tmp_path):
    """texval sweep's area units: one row per filter (accumulate per light-sample count), each equal to compare's entry;
    a rerun into the same directory reuses every unit and writes the same area.csv; the report has the section."""
    from texval.run.compare import compare
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    text = _library_text("area_soft").replace("resolution = [512, 512]", "resolution = [64, 64]")
    scene_file = tmp_path / "area_small.toml"
    scene_file.write_text(text)
    out = tmp_path / "sw"
    args = ["sweep", str(scene_file), "--out", str(out), "--filter", "none,accumulate", "--light-samples", "4,16",
            "--resolution", "256", "--reference-samples", "16", "--quiet"]
    rc, _, err = _cli(capsys, *args)
    assert rc == 0, err
    import csv

    rows = list(csv.DictReader(open(out / "area.csv", newline="")))
    assert [(r["filter"], r["light_samples"]) for r in rows] == [("none", ""), ("accumulate", "4"), ("accumulate", "16")]
    first = (out / "area.csv").read_bytes()
    rc, _, err = _cli(capsys, *args)
    assert rc == 0 and (out / "area.csv").read_bytes() == first
    assert "Area-light shadows" in (out / "report.html").read_text()
    sc = load_scene(str(scene_file))
    r = compare(sc, configs={ShadowMapConfig: ShadowMapConfig(filter="accumulate", resolution=256),
                             AreaShadowConfig: AreaShadowConfig(light_samples=16, reference_samples=16)})
    e = r["lights"][0]
    assert float(rows[2]["visibility_mae"]) == e["visibility_mae"]
    assert float(rows[2]["penumbra_width_error_px"]) == e["penumbra_width_error_px"]


def _library_text(name):
    from importlib import resources

    return resources.files("texval.scenes").joinpath("library", f"{name}.toml").read_text()


def test_sweep_refuses_the_soft_filters_in_one_line(capsys, tmp_path):
    rc, _, err = _cli(capsys, "sweep", "spot_cube", "--filter", "none,pcss", "--out", str(tmp_path / "sw"))
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith("texval: error: option --filter: pcss is for area lights, and light 0 (spot)"), err
    assert not (tmp_path / "sw").exists()


def test_pyrender_and_threejs_mark_area_lights_unsupported(capsys):
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import technique
    from texval.techniques.support import support

    area = technique("area_shadow")
    for name, why in (("pyrender", "pyrender has no area lights"), ("threejs", "RectAreaLight casts none")):
        s = support(area, BACKENDS[name], light="rect", filter="pcss")
        assert not s and why in s.reason, (name, s)
    assert support(area, BACKENDS["moderngl"], light="rect") and not support(area, BACKENDS["moderngl"], light="sphere")
    rc, out, _ = _cli(capsys, "compare", "area_soft", "--backend", "pyrender", "--json")
    assert rc == 0
    (e,) = json.loads(out)["lights"]
    assert e["status"] == "unsupported" and "pyrender has no area lights" in e["reason"] and e["technique"] == "area_shadow", e
