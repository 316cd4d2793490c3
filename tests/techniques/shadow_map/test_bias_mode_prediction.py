"""The acne prediction of receiver-plane and adaptive (the float32 residual).

On a flat receiver both modes leave no sub-texel slope, and what remains of
w_ref - w' is float32 rounding (texval.techniques.shadow_map.predict.residual_sigma). The
expectations here are independent of the model's code path: the normal
distribution's quantile (analytic), the constant mode's exact trapezoid
model, and the raster's measured per-tap differences and critical bias.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
import pytest

import tolerances as tol
from helpers import ShadowMapConfig, tap_pass
from texval.techniques.shadow_map.predict import ACNE_TARGET, AcnePrediction, ResidualPrediction, residual_sigma
from texval.compare.shadow import BOUNDARY_MARGIN_PX, boundary_distance
from texval.conventions import rebase
from texval.techniques.shadow_map.sweep import AGREEMENT_FACTOR, Unit, reference_payload, run_unit

MODES = ("receiver-plane", "adaptive")
#: the sweep's bias axis of these tests: 1e-6 to 1e-3 m in steps of 10^(1/12) (21 %)
BIASES = [float(b) for b in np.logspace(-6, -3, 37)]


def test_residual_rate_is_the_normal_tail_on_flat_receivers():
    """A = C = 0: the critical bias is the normal quantile sigma z_0.999, also for a mix of two sigmas."""
    z = NormalDist().inv_cdf(1.0 - ACNE_TARGET)
    sig = np.full(1000, 3e-6)
    zero = np.zeros(1000)
    everyone = np.ones(1000, bool)
    assert ResidualPrediction(zero, zero, sig, everyone).critical() == pytest.approx(z * 3e-6, rel=1e-5)
    # half the pixels at sigma, half at 2 sigma: mean tail = 0.001 at b, solved independently by bisection
    sig2 = np.where(np.arange(1000) < 500, 3e-6, 6e-6)
    lo, hi = 0.0, 1e-4
    for _ in range(100):
        mid = (lo + hi) / 2
        rate = 0.5 * (1 - NormalDist(0, 3e-6).cdf(mid)) + 0.5 * (1 - NormalDist(0, 6e-6).cdf(mid))
        lo, hi = (lo, mid) if rate <= ACNE_TARGET else (mid, hi)
    assert ResidualPrediction(zero, zero, sig2, everyone).critical() == pytest.approx(hi, rel=1e-5)


def test_residual_rate_tends_to_the_trapezoid_without_rounding():
    """sigma -> 0 with slopes: the midpoint cells give the constant mode's exact trapezoid rate and critical bias."""
    rng = np.random.default_rng(3)
    A = rng.uniform(1e-4, 1e-3, 5000)
    C = rng.uniform(0.0, 1e-3, 5000)
    everyone = np.ones(5000, bool)
    exact = AcnePrediction(A, C, everyone)
    model = ResidualPrediction(A, C, np.full(5000, 1e-12), everyone)
    assert model.critical() == pytest.approx(exact.critical(), rel=tol.RESIDUAL_CELL_REL)
    for b in (0.0, 1e-4, 3e-4):
        assert model.rate(b) == pytest.approx(exact.rate(b), rel=tol.RESIDUAL_CELL_REL, abs=1e-4)


@pytest.fixture(scope="module")
def grazing_taps(renderer, scene, reference):
    """Per mode and resolution: the raster's per-tap w_ref - w' at bias 0 on grazing's lit floor, and the model's sigma there."""
    sc = scene("grazing")
    ref = reference("grazing")
    rl = ref.light(0)
    vref = rl.visibility > 0.5
    floor = rl.receivers & vref & (ref.object_id == 0) & (boundary_distance(vref, mask=rl.receivers) > BOUNDARY_MARGIN_PX)
    pos = rebase(np.where(np.isfinite(ref.position), ref.position, 0.0), sc.camera.position).astype(np.float64)
    out = {}
    for resolution in (1024, 2048):
        for mode in MODES:
            cfg = ShadowMapConfig(resolution=resolution, bias=0.0, filter="none", bias_mode=mode)
            _, taps, lv, gid, _, _ = tap_pass(renderer, sc, cfg)
            sel = floor & (gid == 0)
            sigma = residual_sigma(mode, lv, sc.lights[0], pos, ref.normal, ref.object_id, resolution)
            out[mode, resolution] = (taps[..., 0][sel].astype(np.float64), sigma[sel])
    return out


@pytest.mark.parametrize("resolution", [1024, 2048])
@pytest.mark.parametrize("mode", MODES)
def test_residual_sigma_matches_the_measured_tap_spread(grazing_taps, mode, resolution):
    """The model's RMS residual on the floor is the raster's measured RMS of w_ref - w' (grazing, 84 degrees)."""
    taps, sigma = grazing_taps[mode, resolution]
    # a tap whose texel centre holds a box (beside its base) is outside the floor's plane: left out
    on_plane = np.abs(taps) < tol.PLANE_TAP_MAX_M
    assert on_plane.mean() > 0.99
    measured = float(np.sqrt(np.mean(taps[on_plane] ** 2)))
    predicted = float(np.sqrt(np.mean(sigma[on_plane] ** 2)))
    assert measured > 1e-6, "the residual must be the float32 rounding, far above a depth step"
    assert 1 / tol.RESIDUAL_RMS_FACTOR <= measured / predicted <= tol.RESIDUAL_RMS_FACTOR, (mode, resolution, measured, predicted)


@pytest.mark.parametrize("name,resolution,mode", [
    ("grazing", 1024, "receiver-plane"), ("grazing", 1024, "adaptive"),
    ("grazing", 2048, "receiver-plane"), ("grazing", 2048, "adaptive"),
    ("spot_cube", 1024, "receiver-plane"), ("point_ring", 1024, "receiver-plane"),
])
def test_sweep_predicts_the_measured_critical_bias(renderer, scene, reference, name, resolution, mode):
    """The sweep's summary predicts the measured critical bias of receiver-plane and adaptive within AGREEMENT_FACTOR."""
    sc = scene(name)
    unit = Unit("moderngl", 0, resolution, 0.0, 0.0, "none", "d24", bias_mode=mode)
    out = run_unit(sc, unit, BIASES, reference_payload(reference(name), 0), renderer, base=ShadowMapConfig(), images=False)
    s = out["summary"]
    assert s["prediction"] == "predicted", s["prediction"]
    assert s["critical_bias"] is not None and s["predicted_critical_bias"] is not None
    ratio = s["critical_bias"] / s["predicted_critical_bias"]
    assert 1 / AGREEMENT_FACTOR <= ratio <= AGREEMENT_FACTOR, (name, resolution, mode, s["critical_bias"], s["predicted_critical_bias"])
    assert s["prediction_agrees"] is True
    # the rows carry the predicted rate: above the target below the prediction, at most the target above it
    below = [r for r in out["rows"] if r["bias"] < s["predicted_critical_bias"] / 2]
    above = [r for r in out["rows"] if r["bias"] > s["predicted_critical_bias"] * 1.01]
    assert below and above
    assert all(r["predicted_acne_rate"] > ACNE_TARGET for r in below)
    assert all(r["predicted_acne_rate"] <= ACNE_TARGET for r in above)


def test_adaptive_on_smooth_receivers_is_not_predicted(renderer, scene, reference):
    """spot_cube's sphere is smooth-shaded: adaptive's shading-normal term is outside the model, and the summary says so."""
    sc = scene("spot_cube")
    unit = Unit("moderngl", 0, 1024, 0.0, 0.0, "none", "d24", bias_mode="adaptive")
    out = run_unit(sc, unit, BIASES[::4], reference_payload(reference("spot_cube"), 0), renderer, base=ShadowMapConfig(),
                   images=False)
    s = out["summary"]
    assert s["prediction"].startswith("not predicted: bias mode adaptive on smooth-shaded receivers"), s["prediction"]
    assert s["predicted_critical_bias"] is None


def test_adaptive_on_flat_receivers_under_a_spot_is_predicted(renderer, tmp_path):
    """spot_cube without its sphere (a box on a floor, every receiver flat-shaded): adaptive's spot path (the ray
    from the light through the texel centre, unprojected at NDC z = 0) is predicted within AGREEMENT_FACTOR."""
    from importlib.resources import files

    from texval.reference import render_reference
    from texval.scenes import load_scene

    text = (files("texval.scenes") / "library" / "spot_cube.toml").read_text()
    head, sphere = text.split('shape = "sphere"')
    assert "[[objects]]" not in sphere  # the sphere is the last object
    path = tmp_path / "spot_box.toml"
    path.write_text(head[: head.rindex("[[objects]]")].replace('name = "spot_cube"', 'name = "spot_box"'))
    sc = load_scene(path)
    ref = render_reference(sc, shaded=False, supersample=0, depth_complexity=False)
    unit = Unit("moderngl", 0, 1024, 0.0, 0.0, "none", "d24", bias_mode="adaptive")
    s = run_unit(sc, unit, BIASES, reference_payload(ref, 0), renderer, base=ShadowMapConfig(), images=False)["summary"]
    assert s["prediction"] == "predicted", s["prediction"]
    ratio = s["critical_bias"] / s["predicted_critical_bias"]
    assert 1 / AGREEMENT_FACTOR <= ratio <= AGREEMENT_FACTOR, (s["critical_bias"], s["predicted_critical_bias"])


def test_default_bias_axis_starts_below_the_receiver_modes_critical_bias(renderer, scene, reference):
    """spot_cube's receiver-plane critical bias (4e-6 m) is below the default axis's usual start (1e-5 m): with the mode
    swept the axis starts lower, so the measured critical bias lies inside it (the first bias still has acne)."""
    from texval.techniques.shadow_map.sweep import DEFAULT_BIAS_START, default_bias_axis

    sc = scene("spot_cube")
    ref = reference("spot_cube")
    plain, _ = default_bias_axis(sc, ref, [0], [1024])
    assert min(plain) == pytest.approx(DEFAULT_BIAS_START)
    axis, record = default_bias_axis(sc, ref, [0], [1024], {"constant", "receiver-plane"})
    assert min(axis) < DEFAULT_BIAS_START and max(axis) == max(plain)
    assert min(axis) <= record["predicted_residual_bias"]["0 receiver-plane"] / 10
    # the start is the largest of 1, 2 or 5 x 10^k at most a tenth of the mode's prediction at the highest
    # resolution (enumerated here), not any smaller power of ten, nor the prediction at a lower resolution
    from texval.techniques.shadow_map.predict import predicted_critical_bias_for

    pred = {r: predicted_critical_bias_for(sc, ref, 0, r, mode="receiver-plane") for r in (256, 1024)}
    assert pred[256] != pytest.approx(pred[1024], rel=0.05), pred
    for resolutions in ([1024], [256, 1024]):
        axis2, record2 = default_bias_axis(sc, ref, [0], resolutions, {"constant", "receiver-plane"})
        assert record2["predicted_residual_bias"]["0 receiver-plane"] == pytest.approx(pred[1024], rel=1e-8)
        nice = [m * 10.0**k for k in range(-12, 0) for m in (1, 2, 5)]
        expected = max(v for v in nice if v <= pred[1024] / 10 * (1 + 1e-12))
        assert min(axis2) == pytest.approx(expected, rel=1e-9), (min(axis2), expected, pred)
    unit = Unit("moderngl", 0, 1024, 0.0, 0.0, "none", "d24", bias_mode="receiver-plane")
    out = run_unit(sc, unit, [float(b) for b in axis], reference_payload(ref, 0), renderer, base=ShadowMapConfig(), images=False)
    rows = sorted(out["rows"], key=lambda r: r["bias"])
    assert rows[0]["acne_rate"] > ACNE_TARGET, rows[0]
    assert out["summary"]["prediction_agrees"] is True, out["summary"]
