"""Every metric on degenerate inputs: one table of metric x case -> the value it must give, or None and the reason.

The cases: an empty mask, no receivers, no shadow edge, an all-black reference, an all-shadowed band, zero median
luminance (HDR-FLIP's exposure range), constant images and a single pixel. The expected values are worked out
independently of texval's code: by hand (MAE of constant images is |a - b|, SSIM of constant images is
(2ab + C1) / (a^2 + b^2 + C1), CIEDE2000 of two greys is |dL*| / S_L), by counting pixels, or by a second method
(FLIP of constant images does not depend on their size; flip-evaluator's own exposure range where it has one). The
README's "Degenerate inputs" table lists the same rules.

flip-evaluator ends the process on some inputs (exit(-1), which aborts with "terminate called without an active
exception" once Mitsuba's threads run; a segmentation fault; a hang). Each such input is kept here: run through
flip-evaluator directly it must still end its process (the input is a real trigger), and through texval's FLIP it
must not (one subprocess per input, so this test survives the guard regressing).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from texval.compare import images, noise, shadow
from texval.techniques.shadow_map.cascade_metrics import seam_band
from texval.techniques.area_shadow import metrics as area

# -- inputs ----------------------------------------------------------------------------------------------------
A, B = 0.5, 0.2  # the two grey levels of constant image pairs
H = W = 16


def grey(v, h=H, w=W):
    return np.full((h, w, 3), float(v))


def lum_to_lstar(y):
    """CIE L* of relative luminance y (CIE 1976, by hand)."""
    return 116.0 * np.cbrt(y) - 16.0 if y > (6 / 29) ** 3 else y * (29 / 3) ** 3


def de2000_greys(y1, y2):
    """CIEDE2000 of two neutral colours: only the lightness term is left (Sharma et al. 2005, eq. 16 with a = b = 0)."""
    l1, l2 = lum_to_lstar(y1), lum_to_lstar(y2)
    lbar = 0.5 * (l1 + l2)
    s_l = 1.0 + 0.015 * (lbar - 50.0) ** 2 / np.sqrt(20.0 + (lbar - 50.0) ** 2)
    return abs(l2 - l1) / s_l


def ssim_constant(a, b, data_range):
    c1 = (0.01 * data_range) ** 2
    return (2 * a * b + c1) / (a * a + b * b + c1)


def aces_x_max(target=0.85):
    """The input Narkowicz's ACES fit (with FLIP's 0.6 pre-exposure) maps to ``target``: the root of a quadratic."""
    p = 0.6  # tm(x) = (2.51 (px)^2 + 0.03 px) / (2.43 (px)^2 + 0.59 px + 0.14)
    roots = np.roots([2.51 * p * p - target * 2.43 * p * p, 0.03 * p - target * 0.59 * p, -target * 0.14])
    return float(max(r.real for r in roots))


X_MAX = aces_x_max()  # 2.1189: HDR-FLIP's exposures are log2(X_MAX / luminance)
FLOOR = 2.0 ** -23
E = images.EMPTY_MASK_REASON
NOMASK = np.zeros((H, W), bool)
HALF_BLACK = grey(A)
HALF_BLACK[: H // 2 + 1] = 0.0  # more than half of the pixels black: the median luminance is 0


def mid_plane(lit_cols=W // 2):
    """V* = 1 in the columns left of ``lit_cols``: one straight vertical edge."""
    v = np.zeros((H, W), bool)
    v[:, :lit_cols] = True
    return v


ALL = np.ones((H, W), bool)
LIT = np.ones((H, W), bool)
DARK = np.zeros((H, W), bool)
ONE = np.ones((1, 1), bool)


# -- the table ---------------------------------------------------------------------------------------------------
# (metric, case, call, expected): expected is a number (checked to 1e-6 relative: CIEDE2000 of greys carries the
# a*, b* of about 1e-5 that the D65 white point leaves, or within its (lo, hi) bounds),
# or ("None", reason) for a value that cannot be computed and the reason that goes beside it.
def _flip(ref, test, **kw):
    return images.flip_mean(ref, test, dynamic_range="HDR", **kw)


def _ssim(ref, test, mask=None):
    return images.ssim(ref, test, mask=mask, data_range=images.ssim_data_range(ref, mask=mask))


def _im(key, ref, test, mask=None):
    out = images.image_metrics(ref, test, mask=mask)
    return (out[key], out.get(f"{key}_reason"))


def _edge_flip(ref_img, test_img, v_ref, mask):
    return shadow.edge_flip(ref_img, test_img, mask=mask, v_ref=v_ref)


def _area(key, v_ref, v, mask):
    m = area.area_metrics(v_ref, np.zeros(v_ref.shape), 16, v, mask, smoothing=0.0, alpha=0.01, samples=64)
    return (m[key], m.get(f"{key}_reason"))


C_REF = ssim_constant(A, B, A)  # constant reference: SSIM's range is its peak, A
TABLE = [
    # image metrics (reflections, light, opacity and specular maps)
    ("mae", "empty mask", lambda: _im("mae", grey(A), grey(B), NOMASK), ("None", E)),
    ("flip_mean", "empty mask", lambda: _im("flip_mean", grey(A), grey(B), NOMASK), ("None", E)),
    ("delta_e2000_mean", "empty mask", lambda: _im("delta_e2000_mean", grey(A), grey(B), NOMASK), ("None", E)),
    ("ssim", "empty mask", lambda: _im("ssim", grey(A), grey(B), NOMASK), ("None", E)),
    ("mae", "constant images", lambda: images.mae(grey(A), grey(B)), abs(A - B)),
    ("mae", "all-black reference", lambda: images.mae(grey(0), grey(B)), B),
    ("mae", "single pixel", lambda: images.mae(grey(A, 1, 1), grey(B, 1, 1)), abs(A - B)),
    ("delta_e2000_mean", "constant images", lambda: images.delta_e2000_mean(grey(A), grey(B)), de2000_greys(A, B)),
    ("delta_e2000_mean", "all-black reference", lambda: images.delta_e2000_mean(grey(0), grey(B)), de2000_greys(0, B)),
    ("delta_e2000_mean", "single pixel", lambda: images.delta_e2000_mean(grey(A, 1, 1), grey(B, 1, 1)),
     de2000_greys(A, B)),
    ("ssim", "constant images", lambda: _ssim(grey(A), grey(B)), C_REF),
    ("ssim", "all-black reference", lambda: _ssim(grey(0), grey(B)), ssim_constant(0, B, 1.0)),  # range falls back to 1
    ("ssim", "single pixel", lambda: _ssim(grey(A, 1, 1), grey(B, 1, 1)), C_REF),
    ("ssim_data_range", "constant images", lambda: images.ssim_data_range(grey(A)), A),
    ("ssim_data_range", "all-black reference", lambda: images.ssim_data_range(grey(0)), 1.0),
    ("flip_mean", "constant images", lambda: _flip(grey(A), grey(A)), 0.0),
    # FLIP of constant images is the same at any size, 1 x 1 included (no feature, a constant colour difference)
    ("flip_mean", "single pixel", lambda: _flip(grey(A, 1, 1), grey(B, 1, 1)), ("same as", lambda: _flip(grey(A, 48, 48), grey(B, 48, 48)))),
    ("flip_mean", "all-black reference", lambda: _flip(grey(0), grey(0)), 0.0),
    # a black reference against a lit test: exposed at 2^24, the test is white, the largest error there is
    ("flip_mean", "all-black reference, lit test", lambda: _flip(grey(0), grey(B)), (0.9, 1.0)),
    ("flip_mean", "zero median luminance", lambda: _flip(HALF_BLACK, HALF_BLACK * 0.9), (1e-3, 0.5)),
    ("flip_exposure.rule", "constant images", lambda: images.flip_exposure(grey(A))["rule"], "flip"),
    ("flip_exposure.rule", "zero median luminance", lambda: images.flip_exposure(HALF_BLACK)["rule"], "median-floor"),
    ("flip_exposure.rule", "all-black reference", lambda: images.flip_exposure(grey(0))["rule"], "black-reference"),
    ("flip_exposure.stop", "zero median luminance", lambda: images.flip_exposure(HALF_BLACK)["stop"], np.log2(X_MAX / FLOOR)),
    ("flip_exposure.start", "all-black reference", lambda: images.flip_exposure(grey(0))["start"], np.log2(X_MAX / FLOOR)),
    ("flip_exposure.stop", "all-black reference", lambda: images.flip_exposure(grey(0))["stop"], np.log2(X_MAX / FLOOR)),
    ("flip_exposure.count", "all-black reference", lambda: images.flip_exposure(grey(0))["count"], 2),
    ("flip_exposure.start", "single pixel", lambda: images.flip_exposure(grey(A, 1, 1))["start"], np.log2(X_MAX / A)),
    ("parallax_error_deg_mean", "empty mask", lambda: _parallax("parallax_error_deg_mean", NOMASK), ("None", images.NO_ANGLE_REASON)),
    ("parallax_error_deg_p95", "empty mask", lambda: _parallax("parallax_error_deg_p95", NOMASK), ("None", images.NO_ANGLE_REASON)),
    ("parallax_error_deg_mean", "single pixel", lambda: _parallax("parallax_error_deg_mean", ONE, 1, 1), 45.0),
    # noise-aware comparison
    ("noise_level", "empty mask", lambda: (noise.noise_level(grey(1e-4), mask=NOMASK), E), ("None", E)),
    ("noise_level", "constant images", lambda: noise.noise_level(grey(1e-4)), 1e-2),
    ("significant_share", "empty mask", lambda: (noise.significant_share(grey(A), grey(1e-4), grey(B), mask=NOMASK), E), ("None", E)),
    ("significant_share", "constant images", lambda: noise.significant_share(grey(A), grey(1e-4), grey(B)), 1.0),
    ("significant_share", "single pixel", lambda: noise.significant_share(grey(A, 1, 1), grey(1e-4, 1, 1), grey(A, 1, 1)), 0.0),
    # shadow metrics (the contract's shares: 0.0 over an empty set)
    ("acne_rate", "no receivers", lambda: shadow.acne_rate(LIT, np.zeros((H, W)), mask=DARK), 0.0),
    ("leak_rate", "no receivers", lambda: shadow.leak_rate(DARK, np.ones((H, W)), mask=DARK), 0.0),
    ("boundary_error_px", "no receivers", lambda: shadow.boundary_error_px(mid_plane(), np.ones((H, W)), mask=DARK), 0.0),
    ("edge_mae", "no receivers", lambda: shadow.edge_mae(np.full((H, W), 0.5), np.ones((H, W)), mask=DARK, v_ref=mid_plane()), 0.0),
    ("edge_flip", "no receivers", lambda: _edge_flip(grey(A), grey(B), mid_plane(), DARK), 0.0),
    ("acne_mean", "no receivers", lambda: shadow.acne_mean(LIT, np.zeros((H, W)), mask=DARK), 0.0),
    ("light_bleeding_mean", "no receivers", lambda: shadow.light_bleeding_mean(DARK, np.ones((H, W)), mask=DARK), 0.0),
    ("light_bleeding_rate", "no receivers", lambda: shadow.light_bleeding_rate(DARK, np.ones((H, W)), mask=DARK), 0.0),
    # no shadow edge: every lit receiver is eligible for acne (no boundary, distance +inf)
    ("acne_rate", "no shadow edge", lambda: shadow.acne_rate(LIT, _stripe(), mask=ALL), 4 / H),
    ("boundary_error_px", "no shadow edge", lambda: shadow.boundary_error_px(LIT, np.zeros((H, W)), mask=ALL), 0.0),
    ("edge_mae", "no shadow edge", lambda: shadow.edge_mae(np.ones((H, W)), np.zeros((H, W)), mask=ALL, v_ref=LIT), 0.0),
    ("edge_flip", "no shadow edge", lambda: _edge_flip(grey(A), grey(B), LIT, ALL), 0.0),
    ("acne_mean", "no shadow edge", lambda: shadow.acne_mean(LIT, np.full((H, W), 0.3), mask=ALL), 0.7),
    # all-shadowed receivers: no lit pixel, no boundary; every receiver counts for leaks and light bleeding
    ("acne_rate", "all-shadowed band", lambda: shadow.acne_rate(DARK, np.zeros((H, W)), mask=ALL), 0.0),
    ("leak_rate", "all-shadowed band", lambda: shadow.leak_rate(DARK, _stripe(1.0, 0.0), mask=ALL), 4 / H),
    ("boundary_error_px", "all-shadowed band", lambda: shadow.boundary_error_px(DARK, np.ones((H, W)), mask=ALL), 0.0),
    ("light_bleeding_mean", "all-shadowed band", lambda: shadow.light_bleeding_mean(DARK, np.full((H, W), 0.25), mask=ALL), 0.25),
    ("light_bleeding_rate", "all-shadowed band", lambda: shadow.light_bleeding_rate(DARK, _stripe(1.0, 0.0), mask=ALL), 4 / H),
    # the band around an edge whose reference radiance is black (V*_ss = 0 in it) against a lit test:
    # the median of the whole reference is 0, FLIP's floor sets the stop, and the leak is visible
    ("edge_flip", "all-black reference", lambda: _edge_flip(grey(0), grey(B), mid_plane(), ALL), (0.9, 1.0)),
    ("edge_flip", "zero median luminance", lambda: _edge_flip(HALF_BLACK, HALF_BLACK * 0.9, mid_plane(), ALL), (1e-3, 0.5)),
    ("edge_flip", "constant images", lambda: _edge_flip(grey(A), grey(A), mid_plane(), ALL), 0.0),
    ("boundary_error_px", "constant images", lambda: shadow.boundary_error_px(mid_plane(), np.ones((H, W)), mask=ALL), 2 * H / H),
    ("acne_rate", "single pixel", lambda: shadow.acne_rate(ONE, np.zeros((1, 1)), mask=ONE), 1.0),
    ("leak_rate", "single pixel", lambda: shadow.leak_rate(~ONE, np.ones((1, 1)), mask=ONE), 1.0),
    ("boundary_error_px", "single pixel", lambda: shadow.boundary_error_px(ONE, np.zeros((1, 1)), mask=ONE), 0.0),
    ("edge_flip", "single pixel", lambda: _edge_flip(grey(A, 1, 1), grey(B, 1, 1), ONE, ONE), 0.0),
    ("receiver_pixels", "no receivers", lambda: shadow.shadow_metrics(LIT, np.ones((H, W)), mask=DARK)["receiver_pixels"], 0),
    ("cascade seam band", "constant images", lambda: int(seam_band(np.zeros((H, W), int), ALL).sum()), 0),
    ("cascade seam band", "single pixel", lambda: int(seam_band(np.zeros((1, 1), int), ONE).sum()), 0),
    # area lights
    ("visibility_mae", "no receivers", lambda: _area("visibility_mae", np.ones((H, W)), np.ones((H, W)), DARK),
     ("None", area.NO_RECEIVERS_REASON)),
    ("significant_share (area)", "no receivers", lambda: _area("significant_share", np.ones((H, W)), np.ones((H, W)), DARK),
     ("None", area.NO_RECEIVERS_REASON)),
    ("reference_noise (area)", "no receivers", lambda: _area("reference_noise", np.ones((H, W)), np.ones((H, W)), DARK),
     ("None", area.NO_RECEIVERS_REASON)),
    ("acne_rate (area)", "no receivers", lambda: _area("acne_rate", np.ones((H, W)), np.zeros((H, W)), DARK)[0], 0.0),
    ("penumbra_mae", "no shadow edge", lambda: _area("penumbra_mae", np.ones((H, W)), np.full((H, W), 0.5), ALL),
     ("None", area.NO_PENUMBRA_REASON)),
    ("penumbra_width_error_px", "no shadow edge", lambda: _area("penumbra_width_error_px", np.ones((H, W)), np.ones((H, W)), ALL),
     ("None", area.NO_PENUMBRA_REASON)),
    ("visibility_mae", "constant images", lambda: _area("visibility_mae", np.full((H, W), 0.5), np.full((H, W), 0.2), ALL)[0], 0.3),
    ("visibility_bias", "constant images", lambda: _area("visibility_bias", np.full((H, W), 0.5), np.full((H, W), 0.2), ALL)[0], -0.3),
    ("leak_rate (area)", "all-shadowed band", lambda: _area("leak_rate", np.zeros((H, W)), _stripe(1.0, 0.0), ALL)[0], 4 / H),
    ("penumbra_width_error_px", "single pixel", lambda: _area("penumbra_width_error_px", np.full((1, 1), 0.5), np.full((1, 1), 0.5), ONE),
     ("None", area.NO_WIDTH_REASON)),
    ("penumbra_mae", "single pixel", lambda: _area("penumbra_mae", np.full((1, 1), 0.5), np.full((1, 1), 0.2), ONE)[0], 0.3),
    ("radiance_mae", "no receivers", lambda: _radiance_split("radiance_mae", DARK), ("None", area.NO_RECEIVERS_REASON)),
]


def _stripe(low=0.0, high=1.0):
    """V = ``low`` on rows 3..6 (4 of the 16 rows), ``high`` elsewhere."""
    v = np.full((H, W), high)
    v[3:7] = low
    return v


def _parallax(key, mask, h=H, w=W):
    d = np.zeros((h, w, 3))
    d[...] = (1.0, 0.0, 0.0)
    hit = np.zeros((h, w, 3))
    hit[...] = (2.0, 2.0, 0.0)  # 45 degrees from the lookup direction, seen from the origin
    s = images.parallax_stats(images.parallax_error_deg(d, np.zeros(3), hit, mask=mask))
    return (s[key], s.get(f"{key}_reason")) if s[key] is None else s[key]


def _radiance_split(key, mask):
    one = np.ones(mask.shape)
    s = area.radiance_split(one, np.ones(mask.shape + (3,)), np.zeros(mask.shape + (3,)), one, np.ones(mask.shape + (3,)), mask)
    return (s[key], s.get(f"{key}_reason"))


@pytest.mark.parametrize(("metric", "case", "call", "expected"), TABLE, ids=[f"{m}|{c}" for m, c, _, _ in TABLE])
def test_metric_on_degenerate_input(metric, case, call, expected):
    got = call()
    if isinstance(expected, tuple) and expected[0] == "None":
        value, reason = got
        assert value is None, (metric, case, value)
        assert reason == expected[1]
        return
    if isinstance(got, tuple):  # (value, reason) from a dict: a number needs no reason
        got, reason = got
        assert reason is None
    if isinstance(expected, str):
        assert got == expected
        return
    assert got is not None and np.isfinite(got), (metric, case, got)
    if isinstance(expected, tuple) and expected[0] == "same as":
        assert got == pytest.approx(expected[1](), abs=1e-6)
    elif isinstance(expected, tuple):
        lo, hi = expected
        assert lo <= got <= hi, (metric, case, got)
    else:
        assert got == pytest.approx(expected, rel=1e-6, abs=1e-12), (metric, case, got)


def test_flip_exposure_median_floor_is_flips_own():
    """Where FLIP has a rule (its median floored at 2^-23), texval's range is FLIP's own, to float32 rounding."""
    import flip_evaluator

    for ref in (HALF_BLACK, grey(A), grey(A, 1, 1), HALF_BLACK + 1e-9):
        a = ref.astype(np.float32)
        _, _, used = flip_evaluator.evaluate(a, a * np.float32(0.9), "HDR", inputsRGB=False, applyMagma=False)
        e = images.flip_exposure(ref)
        assert e["start"] == pytest.approx(used["startExposure"], abs=1e-5)
        assert e["stop"] == pytest.approx(used["stopExposure"], abs=1e-5)
        assert e["count"] == used["numExposures"]


def test_image_metrics_record_the_exposure_rule():
    """The entry says which rule set the range: FLIP's, FLIP's median floor, or texval's black-reference floor."""
    assert images.image_metrics(grey(A), grey(B))["flip_exposure"]["rule"] == "flip"
    assert images.image_metrics(HALF_BLACK, HALF_BLACK * 0.5)["flip_exposure"]["rule"] == "median-floor"
    black = images.image_metrics(grey(0), grey(B))
    assert black["flip_exposure"]["rule"] == "black-reference"
    assert black["flip_exposure"]["start"] == black["flip_exposure"]["stop"] == pytest.approx(np.log2(X_MAX / FLOOR), abs=1e-5)
    # where FLIP has a rule, texval leaves the range to FLIP: the map is FLIP's own to the last bit
    import flip_evaluator

    a = HALF_BLACK.astype(np.float32)
    own, _, _ = flip_evaluator.evaluate(a, a * np.float32(0.5), "HDR", inputsRGB=False, applyMagma=False)
    assert np.array_equal(images.flip_map(HALF_BLACK, a * np.float32(0.5), dynamic_range="HDR"), np.asarray(own, np.float64)[..., 0])
    # just above the floor FLIP's own rule applies again, and the range is continuous across it
    above = images.flip_exposure(grey(2 * FLOOR))
    assert above["rule"] == "flip" and above["start"] == pytest.approx(np.log2(X_MAX / FLOOR) - 1, abs=1e-4)


# -- inputs on which flip-evaluator ends the process --------------------------------------------------------------
# Dr.Jit's worker threads are running, as in compare: exit(-1) inside FLIP then aborts (SIGABRT), as users saw
MITSUBA_THREADS = ("import mitsuba as mi, drjit as dr; mi.set_variant('scalar_rgb' if 'llvm_ad_rgb' not in mi.variants() "
                   "else 'llvm_ad_rgb'); dr.eval(dr.arange(mi.Float, 64) * 2)\n")
# name -> (reference, test, FLIP parameters) built in the child process; each ends flip-evaluator's process
ABORTING = {
    "all-black reference (exit -1, abort 134 with Mitsuba's threads)": MITSUBA_THREADS + "z = np.zeros((8, 8, 3)); ref, tst, par = z, z + 0.1, {}",
    "maximum luminance below the median floor (exit -1)": "ref, tst, par = np.full((8, 8, 3), 1e-38), np.full((8, 8, 3), 0.1), {}",
    "single black pixel (exit -1)": "ref, tst, par = np.zeros((1, 1, 3)), np.full((1, 1, 3), 0.4), {}",
    "start exposure above the stop (exit -1)": "ref, tst, par = np.full((8, 8, 3), .5), np.full((8, 8, 3), .4), {'startExposure': 2.0, 'stopExposure': 1.0}",
    "ppd 0 (exit 1)": "ref, tst, par = np.full((8, 8, 3), .5), np.full((8, 8, 3), .4), {'ppd': 0.0}",
    "empty image (segmentation fault)": "ref, tst, par = np.zeros((0, 0, 3)), np.zeros((0, 0, 3)), {}",
}
RAW = """
import numpy as np, flip_evaluator
{case}
flip_evaluator.evaluate(np.float32(ref), np.float32(tst), "HDR", inputsRGB=False, applyMagma=False, parameters=par)
print("returned")
"""
GUARDED = """
import json, numpy as np
from texval.compare.images import flip_evaluate
{case}
try:
    err, used = flip_evaluate(ref, tst, dynamic_range="HDR", ppd=par.get("ppd"), start_exposure=par.get("startExposure"),
                              stop_exposure=par.get("stopExposure"))
    print(json.dumps({{"mean": float(err.mean()), "finite": bool(np.all(np.isfinite(err))), "rule": used["rule"]}}))
except ValueError as exc:
    print(json.dumps({{"refused": str(exc)}}))
"""


def _child(code):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("name", list(ABORTING))
def test_flip_evaluator_input_that_ends_the_process_is_guarded(name):
    raw = _child(RAW.format(case=ABORTING[name]))
    assert raw.returncode != 0 and "returned" not in raw.stdout, f"flip-evaluator no longer dies on {name}: {raw}"
    if "134" in name:
        assert raw.returncode == -6 and "terminate called without an active exception" in raw.stderr, raw
    got = _child(GUARDED.format(case=ABORTING[name]))
    assert got.returncode == 0, (name, got.returncode, got.stderr[-2000:])
    out = json.loads(got.stdout.strip().splitlines()[-1])
    if "refused" in out:  # bad parameters: one clear ValueError
        assert name.startswith(("start exposure", "ppd", "empty"))
    else:  # a black reference: scored with texval's rule, a finite map
        assert out["finite"] and out["rule"] == "black-reference" and 0.0 <= out["mean"] <= 1.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e39])
def test_flip_refuses_values_flip_evaluator_would_score_silently(bad):
    """NaN, infinity and values beyond float32: flip-evaluator answers them (mean 0 after a negative count of
    exposures, for infinity), texval refuses them with ValueError, and image_metrics gives None with the reason."""
    ref = grey(A)
    ref[2, 3] = bad
    with pytest.raises(ValueError):
        images.flip_evaluate(ref, grey(B))
    if np.isfinite(bad):
        out = images.image_metrics(ref, grey(B))
        assert out["flip_mean"] is None and out["flip_mean_reason"] == images.FLIP_RANGE_REASON
        assert out["mae"] == pytest.approx(((bad - B) + (H * W - 1) * (A - B)) / (H * W))


# -- the light entry's edge_flip, where compare met ZeroDivisionError ---------------------------------------------
def _graded(visibility_ref, v, radiance):
    """``graded_keys`` of one light on synthetic frames (no map projection: aliasing is left out)."""
    from types import SimpleNamespace

    from texval.techniques.shadow_map.grading import graded_keys

    rl = SimpleNamespace(receivers=ALL, visibility=visibility_ref.astype(np.float64),
                         extra={"visibility_ss": visibility_ref.astype(np.float64)})
    tl = SimpleNamespace(extra={"radiance": radiance})
    ref = SimpleNamespace(light=lambda i: rl)
    ras = SimpleNamespace(light=lambda i: tl, meta={"settings": {}})
    return graded_keys(None, ref, ras, 0, v)


@pytest.mark.parametrize(("lit_cols", "rule"), [(W // 2 - 1, "median-floor"), (0, "black-reference"), (W, "flip")])
def test_edge_flip_of_a_dark_band_is_scored_and_its_rule_recorded(lit_cols, rule):
    """Half the receivers or more in shadow make the median of V* x radiance 0 (the outdoor scene's case); all of
    them make the reference black. edge_flip is a number in [0, 1] and ``edge_flip_exposure`` names the rule."""
    vref = mid_plane(lit_cols)
    v = np.where(vref, 1.0, 0.0)
    v[:, lit_cols:lit_cols + 1] = 1.0  # a one-pixel leak beside the edge (no edge when every receiver is lit)
    out = _graded(vref, v, grey(A))
    assert out["edge_flip_exposure"]["rule"] == rule
    assert 0.0 <= out["edge_flip"] <= 1.0
    assert (out["edge_flip"] > 0.1) == (0 < lit_cols < W)  # a leak at a real edge is visible; no edge, no band
    if rule != "flip":
        assert out["edge_flip_exposure"]["stop"] == pytest.approx(np.log2(X_MAX / FLOOR), abs=1e-5)
