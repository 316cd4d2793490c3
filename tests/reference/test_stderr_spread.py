"""Every reported standard error against the spread of independent runs, on both sides.

A reported error that is too small makes correct images look wrong; one too
large hides real errors (a z-test then flags nothing). So each estimate is
run with several disjoint seeds and the spread of the runs is compared with
what each run reports, as a ratio that must lie inside a range around 1:
the variance of the radiance references' means (``var_of_mean`` of Mitsuba's
``direct``, of texval's transparent and area-light estimators), the
standard error of the area reference's unshadowed radiance U*, and the
noise levels the results report from them (``reference_noise`` of the
radiance techniques, ``reference_noise``, ``reference_noise_mae`` and
``radiance_shading_noise`` of the area-light entries). V*'s own standard error is checked the same way
in ``test_area_reference.py``. The tolerances are in ``tolerances.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from texval.scenes import load_scene
from tolerances import STDERR_RUNS, STDERR_SPREAD_RATIO_RANGE, NOISE_MAE_RATIO_RANGE

LO, HI = STDERR_SPREAD_RATIO_RANGE


@pytest.fixture(scope="module")
def mi():
    from texval.reference.variants import mitsuba, variant

    if variant() != "llvm_ad_rgb":
        pytest.skip("needs the llvm_ad_rgb variant (libllvm19)")
    return mitsuba()


def small(name, w, h=None):
    sc = load_scene(name)
    return dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(w, h or w)))


def variance_ratio(means, reported_var, mask=None):
    """Mean over pixels (and channels) of the runs' sample variance, over the mean reported variance of the mean."""
    means = np.asarray(means, np.float64)
    rep = np.asarray(reported_var, np.float64)
    m = np.ones(means.shape[1:3], bool) if mask is None else mask
    return float(means.var(axis=0, ddof=1)[m].mean() / rep[:, m].mean())


#: The three integrators of render_radiance: a glossy scene (Mitsuba's direct), the fence (opacity maps, texval's
#: transparent estimator), area_soft (a rect light, texval's area estimator).
INTEGRATORS = {"direct": ("specular_tiles", 48), "texval_direct_transparent": ("fence", 48),
               "texval_direct_area": ("area_soft", 40)}


@pytest.fixture(scope="module")
def radiance_runs(mi):
    """name -> (scene, list of RadianceReference over STDERR_RUNS disjoint seed ranges)."""
    from texval.reference.radiance import render_radiance

    out = {}
    passes = 4
    for integ, (name, side) in INTEGRATORS.items():
        sc = small(name, side)
        runs = [render_radiance(sc, spp_per_pass=4, passes=passes, seed0=1000 * s) for s in range(STDERR_RUNS)]
        assert {r.integrator for r in runs} == {integ}
        out[integ] = (sc, runs)
    return out


@pytest.mark.parametrize("integrator", list(INTEGRATORS))
def test_radiance_variance_of_the_mean_matches_the_spread_of_runs(radiance_runs, integrator):
    """var_of_mean (4 passes of 4 spp each run) against the variance of the runs' means: ratio near 1 both ways."""
    _, runs = radiance_runs[integrator]
    means = np.stack([r.mean for r in runs])
    var = np.stack([r.var_of_mean for r in runs])
    assert (var > 0).mean() > 0.2, "the test needs noisy pixels"
    ratio = variance_ratio(means, var)
    print(f"{integrator}: spread / reported variance = {ratio:.3f}")
    assert LO <= ratio <= HI, ratio
    assert not np.array_equal(runs[0].mean, runs[1].mean)


@pytest.mark.parametrize("integrator", list(INTEGRATORS))
def test_reported_reference_noise_matches_the_spread_of_runs(radiance_runs, integrator):
    """The radiance techniques' ``reference_noise`` (mean standard error over the pixels, image_entry) against the
    mean over pixels of the runs' standard deviation (both from as many passes / runs, so the same small bias of a
    square root of an estimated variance)."""
    from texval.techniques.radiance import image_entry

    _, runs = radiance_runs[integrator]
    means = np.stack([r.mean for r in runs]).astype(np.float64)
    h, w = means.shape[1:3]
    mask = np.ones((h, w), bool)
    reported = [image_entry("x", [0], r, r.mean, mask)["reference_noise"] for r in runs]
    spread = float(means.std(axis=0, ddof=1)[mask].mean())
    # STDERR_RUNS runs against 4 passes: c4(n) = E[s] / sigma is 0.921 at n = 4 and 0.965 at 8
    c4 = lambda n: math.sqrt(2 / (n - 1)) * math.gamma(n / 2) / math.gamma((n - 1) / 2)  # noqa: E731
    ratio = (spread / c4(STDERR_RUNS)) / (float(np.mean(reported)) / c4(runs[0].passes))
    print(f"{integrator}: spread / reported reference_noise = {ratio:.3f}")
    assert NOISE_MAE_RATIO_RANGE[0] <= ratio <= NOISE_MAE_RATIO_RANGE[1], ratio


@pytest.fixture(scope="module")
def area_runs(mi):
    """area_soft at 40 x 40: STDERR_RUNS estimates of V* and U* (64 samples, 16 batches), disjoint seeds."""
    from texval.reference.area import AreaEstimator

    sc = small("area_soft", 40)
    est = AreaEstimator(mi, sc)
    return sc, [est.estimate(0, samples=64, seed=s, unshadowed=True) for s in range(STDERR_RUNS)]


def test_unshadowed_radiance_stderr_matches_the_spread_of_runs(area_runs):
    """U*'s standard error (16 batch means) against the variance of U* over the runs, on the receivers."""
    _, runs = area_runs
    U = np.stack([r.unshadowed for r in runs])
    E = np.stack([r.unshadowed_stderr for r in runs])
    rec = np.all([r.receivers for r in runs], axis=0)
    assert rec.sum() > 500 and (E[:, rec] > 0).all()
    ratio = variance_ratio(U, E**2, rec)
    print(f"U*: spread / reported variance = {ratio:.3f}")
    assert LO <= ratio <= HI, ratio


def leave_one_out(x):
    """For each run, the mean of the other runs: an estimate independent of it, with 1 / (M - 1) of its variance."""
    x = np.asarray(x, np.float64)
    return (x.sum(axis=0, keepdims=True) - x) / (len(x) - 1)


def test_reference_noise_mae_is_the_mae_of_an_exact_v(area_runs):
    """``reference_noise_mae`` claims the MAE that an exact V would show against this V*: a V from the other runs
    (independent, variance 1 / (M - 1) of one run's) shows sqrt(1 + 1 / (M - 1)) times it."""
    from texval.techniques.area_shadow.metrics import area_metrics

    _, runs = area_runs
    V = np.stack([r.visibility for r in runs])
    others = leave_one_out(V)
    rec = np.all([r.receivers for r in runs], axis=0)
    mae, noise, se = [], [], []
    for r, o in zip(runs, others):
        m = area_metrics(r.visibility, r.stderr, r.batches, o, rec, smoothing=1.0, alpha=0.01, samples=r.samples)
        mae.append(m["visibility_mae"])
        noise.append(m["reference_noise_mae"])
        se.append(m["reference_noise"])
    M = len(runs)
    ratio = float(np.mean(mae)) / (float(np.mean(noise)) * math.sqrt(1 + 1 / (M - 1)))
    # reference_noise, the mean standard error itself: E|N(0, s^2)| = s sqrt(2 / pi)
    ratio_se = float(np.mean(mae)) / (float(np.mean(se)) * math.sqrt(2 / np.pi) * math.sqrt(1 + 1 / (M - 1)))
    print(f"V*: measured MAE / reported reference_noise_mae = {ratio:.3f}, via reference_noise {ratio_se:.3f}")
    assert np.mean(noise) > 1e-3
    assert NOISE_MAE_RATIO_RANGE[0] <= ratio <= NOISE_MAE_RATIO_RANGE[1], ratio
    assert NOISE_MAE_RATIO_RANGE[0] <= ratio_se <= NOISE_MAE_RATIO_RANGE[1], ratio_se


def test_radiance_shading_noise_is_the_shading_error_of_an_exact_u(area_runs):
    """``radiance_shading_noise`` claims the shading part an exact U would show against this U*: the same check
    with U from the other runs, V = 1."""
    from texval.techniques.area_shadow.metrics import radiance_split

    _, runs = area_runs
    U = np.stack([r.unshadowed for r in runs])
    others = leave_one_out(U)
    rec = np.all([r.receivers for r in runs], axis=0)
    ones = np.ones(rec.shape)
    err, noise = [], []
    for r, o in zip(runs, others):
        s = radiance_split(ones, r.unshadowed, r.unshadowed_stderr, ones, o, rec)
        err.append(s["radiance_error_shading"])
        noise.append(s["radiance_shading_noise"])
    M = len(runs)
    ratio = float(np.mean(err)) / (float(np.mean(noise)) * math.sqrt(1 + 1 / (M - 1)))
    print(f"U*: measured shading error / reported radiance_shading_noise = {ratio:.3f}")
    assert np.mean(noise) > 0
    assert NOISE_MAE_RATIO_RANGE[0] <= ratio <= NOISE_MAE_RATIO_RANGE[1], ratio
