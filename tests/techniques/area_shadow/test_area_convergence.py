"""accumulate and PCSS converging to V*: the maps' geometry-term weights against a ray-traced sum over the same points,
the receiver-plane and adaptive bias modes of the soft filters, and the MAE against N beside the reference's noise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import tolerances as tol
from helpers import plate_scene_text
from texval.scenes import load_scene


def _cli(capsys, *args):
    from texval.cli import main

    rc = main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err.strip().splitlines()


def _small(name: str, view: int):
    sc = load_scene(name)
    return dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(view, view)))


def _entry(sc, filt="accumulate", n=64, resolution=1024, reference_samples=256, shadow=None, area=None):
    from texval.run.compare import compare
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    r = compare(sc, configs={ShadowMapConfig: ShadowMapConfig(filter=filt, resolution=resolution, **(shadow or {})),
                             AreaShadowConfig: AreaShadowConfig(light_samples=n, reference_samples=reference_samples,
                                                                **(area or {}))})
    (e,) = r["lights"]
    assert e["status"] == "ok" and e["filter"] == filt
    return e, r


# -- the geometry-term weights against the same points traced in numpy ---------------------------------------


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    p = tmp_path_factory.mktemp("plate_w") / "plate.toml"
    p.write_text(plate_scene_text("plate_parallel", resolution=128))
    return load_scene(str(p))


@pytest.mark.parametrize("weights", ["geometry", "equal"])
def test_accumulate_weights_equal_the_traced_sum_over_the_same_points(renderer, plate, weights):
    """On the plate scene each floor pixel's V is, for the N jittered points the maps come from, sum G_j v_j / sum G_j
    (``geometry``) or sum v_j / N (``equal``), where v_j is whether the segment to point j passes the plate (traced
    here against its two faces at 1.49 and 1.51 m over x < 0) and G_j = cos cos / d^2 = 9 / d^4 (light and floor
    parallel, 3 m apart). Each weighting matches its own sum to the maps' texels, and is measurably off the other's."""
    from helpers import ShadowMapConfig

    from texval.scenes.area import jittered_grid
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.area_shadow.passes import render_area

    n = 64
    st = ShadowMapConfig(filter="accumulate", resolution=1024)
    cfg = AreaShadowConfig(light_samples=n, accumulate_weights=weights)
    out = render_area(renderer, plate, 0, st, cfg)
    gpos, _, gid, _ = renderer.gbuffer(plate, st)
    floor = gid == 0
    p = gpos.astype(np.float64)[floor] + plate.camera.position
    s, _, _ = plate.lights[0].sample_area(jittered_grid(n, np.random.default_rng(cfg.light_sample_seed)))
    d = s[None] - p[:, None]
    blocked = np.zeros(d.shape[:2], bool)
    for h in (1.49, 1.51):
        t = (h - p[:, None, 1]) / d[..., 1]
        blocked |= p[:, None, 0] + t * d[..., 0] < 0
    g = 9.0 / np.einsum("ijk,ijk->ij", d, d) ** 2
    exp = {"geometry": (g * ~blocked).sum(1) / g.sum(1), "equal": (~blocked).mean(1)}
    pen = (exp["equal"] > 0.02) & (exp["equal"] < 0.98)
    assert pen.sum() > 2000
    v = out["visibility"][floor][pen]
    own = float(np.abs(v - exp[weights][pen]).mean())
    other = float(np.abs(v - exp["equal" if weights == "geometry" else "geometry"][pen]).mean())
    assert own <= tol.AREA_WEIGHTS_OWN_MAE_MAX, (own, other)
    assert other >= tol.AREA_WEIGHTS_OTHER_MAE_MIN, (own, other)
    assert out["settings"]["accumulate_weights"] == weights


# -- the bias modes of the soft filters -------------------------------------------------------------------


def test_soft_filters_take_the_receiver_plane_and_adaptive_modes_and_echo_them(capsys, tmp_path):
    """--bias-mode receiver-plane and adaptive are accepted by pcss and accumulate (texel compares), recorded per
    light in settings.area_maps; contradicting the filter's own plane switch is one line, exit 2."""
    import json

    from texval.scenes import library_path

    p = tmp_path / "cube.toml"
    p.write_text(library_path("area_cube").read_text().replace("resolution = [512, 512]", "resolution = [32, 32]"))
    for filt, extra in (("accumulate", ["--light-samples", "4"]), ("pcss", [])):
        for mode in ("receiver-plane", "adaptive"):
            rc, out, err = _cli(capsys, "compare", str(p), "--filter", filt, "--bias-mode", mode, "--resolution", "512",
                                "--reference-samples", "16", *extra, "--json")
            assert rc == 0, err
            r = json.loads(out)
            assert r["settings"]["bias_mode"] == mode and r["settings"]["area_maps"]["0"]["tap_bias_mode"] == mode
            assert r["lights"][0]["status"] == "ok"
        own = {"accumulate": "--accumulate-receiver-plane", "pcss": "--pcss-receiver-plane"}[filt]
        rc, _, err = _cli(capsys, "compare", str(p), "--filter", filt, "--bias-mode", "adaptive", own, "off", *extra)
        assert rc == 2 and len(err) == 1 and "--bias-mode" in err[0] and own in err[0], err
    # accumulate's default: receiver-plane taps under --bias-mode constant, recorded
    rc, out, err = _cli(capsys, "compare", str(p), "--filter", "accumulate", "--light-samples", "4", "--resolution", "512",
                        "--reference-samples", "16", "--json")
    used = json.loads(out)["settings"]["area_maps"]["0"]
    assert rc == 0 and used["tap_bias_mode"] == "receiver-plane" and used["accumulate_weights"] == "geometry"
    assert used["bias"] == pytest.approx(0.02)
    rc, out, err = _cli(capsys, "compare", str(p), "--filter", "accumulate", "--light-samples", "4", "--resolution", "512",
                        "--reference-samples", "16", "--accumulate-receiver-plane", "off", "--json")
    assert rc == 0 and json.loads(out)["settings"]["area_maps"]["0"]["tap_bias_mode"] == "constant"


def test_receiver_plane_taps_remove_the_acne_of_accumulate_and_pcss_on_the_cube():
    """area_cube's faces and floor lit at grazing angles: with the constant bias alone each map's taps darken lit
    receivers (V* = 1), a signed error no N removes; comparing each tap with the receiver's plane at its texel centre
    (accumulate's default, and either mode) removes it. PCSS: its acne against V* = 1 falls with receiver-plane."""
    sc = _small("area_cube", 64)
    off, _ = _entry(sc, area={"accumulate_receiver_plane": False})
    on, _ = _entry(sc)
    ad, _ = _entry(sc, shadow={"bias_mode": "adaptive"})
    assert off["visibility_bias"] <= -tol.AREA_CONSTANT_BIAS_SIGNED_MIN, off["visibility_bias"]
    for e in (on, ad):
        assert abs(e["visibility_bias"]) <= tol.AREA_PLANE_BIAS_SIGNED_MAX, e["visibility_bias"]
        assert e["visibility_mae"] < off["visibility_mae"] / 2, (e["visibility_mae"], off["visibility_mae"])
    pc, _ = _entry(sc, filt="pcss")
    pr, _ = _entry(sc, filt="pcss", shadow={"bias_mode": "receiver-plane"})
    assert pc["acne_rate"] >= tol.AREA_PCSS_CONSTANT_ACNE_MIN, pc["acne_rate"]
    assert pr["acne_rate"] <= pc["acne_rate"] / 4, (pr["acne_rate"], pc["acne_rate"])
    assert pr["visibility_mae"] < pc["visibility_mae"], (pr["visibility_mae"], pc["visibility_mae"])


# -- the MAE against N beside the reference's noise ------------------------------------------------------


@pytest.mark.parametrize("name", ["area_soft", "area_cube"])
def test_accumulate_error_falls_toward_the_reference_noise(name):
    """64 x 64 views, 1024-texel maps, V* at 256 samples: the MAE falls from N = 4 to 16 to 64, and at 64 maps is
    within AREA_CONVERGENCE_FAST_RATIO_MAX of the reference's noise MAE; the old accumulation (equal weights, the
    constant bias alone) stays above it."""
    sc = _small(name, 64)
    mae = {}
    for n in (4, 16, 64):
        e, r = _entry(sc, n=n)
        mae[n] = e["visibility_mae"]
        noise = e["reference_noise_mae"]
    assert mae[64] < mae[16] < mae[4], mae
    assert mae[64] <= tol.AREA_CONVERGENCE_FAST_RATIO_MAX * noise, (mae, noise)
    old, _ = _entry(sc, n=64, area={"accumulate_weights": "equal", "accumulate_receiver_plane": False})
    assert old["visibility_mae"] > tol.AREA_CONVERGENCE_FAST_RATIO_MAX * noise, (old["visibility_mae"], noise)


@pytest.mark.slow  # 10 s on a quiet machine, 30-60 s under load: two scenes at 256 maps of 2048 texels
@pytest.mark.parametrize("name", ["area_soft", "area_cube"])
def test_accumulate_at_256_maps_is_within_3x_the_reference_noise(name):
    """128 x 128 views, 2048-texel maps (compare's default), V* at its default 256 samples: at 256 maps the MAE is
    within 3x the reference's noise MAE (the MAE an exact V would show)."""
    sc = _small(name, 128)
    e, r = _entry(sc, n=256, resolution=2048)
    assert e["reference_samples"] == 256
    assert e["visibility_mae"] <= tol.AREA_CONVERGENCE_RATIO_MAX * e["reference_noise_mae"], e
