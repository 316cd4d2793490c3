"""Bias that follows the receiver (receiver-plane, adaptive).

On a planar receiver the plane's depth at a texel centre is exactly what the
depth pass stored there, so the per-tap difference w_ref - w' must vanish up
to the depth format's step, where the constant mode's spans the sub-texel
slope +-t tan(theta) / 2. Acne then goes at a bias far below the constant
mode's critical bias t tan(theta) / 2; the sweep's one-pass bias axis still
reproduces a render at each bias.
"""

from __future__ import annotations

import numpy as np
import pytest

import tolerances as tol
from texval.techniques.shadow_map.predict import bias_mode_slopes, depth_quantum, predicted_critical_bias_mode
from helpers import build_result, tap_pass
from texval.compare.shadow import BOUNDARY_MARGIN_PX, boundary_distance, shadow_metrics
from texval.techniques.shadow_map.sweep import ThresholdCounter, critical_values
from texval.conventions import rebase
from texval.errors import OptionError
from helpers import ShadowMapConfig

MODES = ("receiver-plane", "adaptive")
GRAZING_THETA = np.radians(84.0)


def lit_floor_away_from_edges(reference, name, light=0):
    ref = reference(name)
    rl = ref.light(light)
    vref = rl.visibility > 0.5
    dist = boundary_distance(vref, mask=rl.receivers)
    return rl.receivers & vref & (ref.object_id == 0) & (dist > BOUNDARY_MARGIN_PX)


@pytest.mark.parametrize("name", ["grazing", "spot_cube", "point_ring"])
@pytest.mark.parametrize("mode", MODES)
def test_plane_depth_at_the_texel_centre_is_the_stored_depth(renderer, scene, reference, name, mode):
    """On the floor, w_ref - w' is within a few depth steps of 0 (d32f), for every light type;
    the constant mode's w - w' spans the sub-texel slope."""
    sc = scene(name)
    sel = lit_floor_away_from_edges(reference, name)
    cfg = ShadowMapConfig(resolution=1024, bias=0.0, filter="none", depth_format="d32f", bias_mode=mode)
    shadow, taps, lv, gid, gpos, _ = tap_pass(renderer, sc, cfg)
    sel &= gid == 0
    d = np.abs(taps[..., 0][sel].astype(np.float64))
    q = depth_quantum(lv, gpos[sel].astype(np.float64), "d32f")
    const = np.abs(tap_pass(renderer, sc, cfg.with_(bias_mode="constant"))[1][..., 0][sel].astype(np.float64))
    half_texel = np.quantile(const, 0.99)
    assert half_texel > 1e-3, "the constant mode must show the sub-texel slope"
    bound = tol.PLANE_RESIDUAL_REL * half_texel + tol.FP32_POSITION_M + 4 * q
    assert np.quantile(d / bound, 0.999) <= 1.0, (np.quantile(d, 0.999), half_texel)


@pytest.mark.parametrize("resolution", [1024, 2048])
def test_grazing_acne_goes_far_below_the_constant_critical_bias(renderer, scene, reference, resolution):
    """grazing (84 degrees): constant needs about t tan(theta) / 2; the receiver modes are acne-free at a twentieth of it."""
    sc = scene("grazing")
    ref = reference("grazing")
    base = ShadowMapConfig(resolution=resolution, bias=0.0, filter="pcf3")
    first = build_result(sc, "moderngl", base, ref, renderer.render(sc, base, lights=[0]), [0])["lights"][0]
    b = first["texel_world"] * np.tan(GRAZING_THETA) / 2 / 20
    const = None
    for mode in ("constant",) + MODES:
        cfg = base.with_(bias=float(b), bias_mode=mode)
        e = build_result(sc, "moderngl", cfg, ref, renderer.render(sc, cfg, lights=[0]), [0])["lights"][0]
        if mode == "constant":
            assert e["acne_rate"] > tol.GRAZING_UNDERBIASED_ACNE_MIN and e["acne_mean"] > tol.GRAZING_UNDERBIASED_ACNE_MIN, e
            const = e
        else:
            assert e["acne_rate"] <= tol.ACNE_MAX, (mode, e)
            # the fractional acne of PCF on a lit plane goes too: no tap of the floor self-shadows
            assert e["acne_mean"] <= tol.RECEIVER_PLANE_ACNE_MEAN_RATIO * const["acne_mean"], (mode, e)
            assert e["leak_rate"] <= tol.LEAK_MAX and e["boundary_error_px"] <= tol.BOUNDARY_MAX_PX, (mode, e)


@pytest.mark.parametrize("mode", ("constant",) + MODES)
@pytest.mark.parametrize("filt", ["none", "pcf3"])
def test_one_pass_bias_axis_still_equals_a_render(renderer, scene, reference, mode, filt):
    """The sweep evaluates every bias from the per-tap differences: for each mode a row equals the render at that bias."""
    name = "spot_cube"
    sc = scene(name)
    ref = reference(name)
    rl = ref.light(0)
    vref = rl.visibility > 0.5
    cfg0 = ShadowMapConfig(resolution=512, bias=0.0, filter=filt, bias_mode=mode)
    _, taps, _, gid, _, _ = tap_pass(renderer, sc, cfg0)
    counter = ThresholdCounter(critical_values(taps, gid >= 0), vref, rl.receivers)
    for b in (1e-4, 2e-3, 0.03):
        ras = renderer.render(sc, cfg0.with_(bias=b), lights=[0]).light(0)
        v = np.where(np.isnan(ras.visibility), 1.0, ras.visibility)
        m = shadow_metrics(vref, v, mask=rl.receivers)
        got = counter.metrics(b)
        for k in ("acne_rate", "leak_rate", "boundary_error_px"):
            assert got[k] == m[k], (mode, filt, b, k, got[k], m[k])


def test_prediction_per_mode(renderer, scene, reference):
    """grazing's floor is flat: the modes leave no slope (A = C = 0) and their prediction is the float32
    residual alone, far below constant's t tan(theta) / 2 and above half a depth step."""
    sc = scene("grazing")
    ref = reference("grazing")
    rl = ref.light(0)
    vref = rl.visibility > 0.5
    cfg = ShadowMapConfig(resolution=1024, bias=0.0)
    ras = renderer.render(sc, cfg, lights=[0])
    lv = ras.light(0).extra["light_view"]
    pos = rebase(np.where(np.isfinite(ref.position), ref.position, 0.0), sc.camera.position).astype(np.float64)
    texel = np.where(rl.receivers, ras.light(0).texel_world, np.nan).astype(np.float64)
    elig = rl.receivers & vref & (boundary_distance(vref, mask=rl.receivers) > BOUNDARY_MARGIN_PX)
    t = float(np.nanmedian(texel[rl.receivers]))
    crit = {m: predicted_critical_bias_mode(m, lv, sc.lights[0], pos, ref.normal, ras.normal, texel, elig,
                                            object_id=ref.object_id, resolution=1024)
            for m in ("constant",) + MODES}
    assert crit["constant"] == pytest.approx(t * np.tan(GRAZING_THETA) / 2, rel=tol.GRAZING_CONSTANT_PREDICTION_REL)
    q = depth_quantum(lv, pos[elig])
    for m in MODES:
        assert q.max() < crit[m] < crit["constant"] / 100, (m, crit[m])
        A, C = bias_mode_slopes(m, lv, sc.lights[0], pos[elig], ref.normal[elig], ras.normal[elig], texel[elig])
        assert np.nanmax(A + C) < 1e-6
        e = build_result(sc, "moderngl", cfg.with_(bias=1e-4, bias_mode=m), ref,
                         renderer.render(sc, cfg.with_(bias=1e-4, bias_mode=m), lights=[0]), [0])["lights"][0]
        assert e["acne_rate"] <= tol.ACNE_MAX


def test_bias_mode_validation():
    with pytest.raises(OptionError, match="--bias-mode"):
        ShadowMapConfig(bias_mode="slope")
    for f in ("depth-bilinear", "vsm", "evsm", "msm"):
        with pytest.raises(OptionError, match="--bias-mode"):
            ShadowMapConfig(bias_mode="adaptive", filter=f)
    with pytest.raises(OptionError, match="--bias-plane-min-cos"):
        ShadowMapConfig(bias_mode="adaptive", bias_plane_min_cos=0.0)
    assert ShadowMapConfig(bias_mode="receiver-plane", filter="hw").to_dict()["bias_mode"] == "receiver-plane"
