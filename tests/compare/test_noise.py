"""Analytic checks of the noise-aware comparison (texval.compare.noise).

A synthetic Monte Carlo reference: a known true image plus independent
Gaussian noise of known per-pass sigma, K passes combined by
``reference_with_variance``. "Off by 5 sigma" means 5 per-pass sigmas, that
is 5 sqrt(K) standard errors of the reference mean.
"""

from __future__ import annotations

import numpy as np
import pytest

from texval.compare.noise import (
    noise_level,
    p_values,
    sidak_level,
    significant_map,
    significant_share,
    z_scores,
)
from texval.reference.passes import reference_with_variance
import tolerances as tol

H, W, K = 100, 100, 32
ALPHA = 0.01


def _truth():
    y, x = np.mgrid[0:H, 0:W] / 100.0
    return np.stack([0.2 + 0.5 * x, 0.1 + 0.3 * y, 0.4 + 0.1 * x * y], axis=-1)


def _sigma():
    # spatially varying per-pass sigma, per channel
    y, x = np.mgrid[0:H, 0:W] / 100.0
    return np.stack([0.05 + 0.05 * x, 0.08 * np.ones_like(x), 0.02 + 0.1 * y], axis=-1)


def _synthetic(seed_base=0, passes=K):
    truth, sigma = _truth(), _sigma()

    def render(seed):
        rng = np.random.default_rng(1000 + seed_base + seed)
        return truth + sigma * rng.standard_normal(truth.shape)

    return truth, sigma, reference_with_variance(render, passes)


@pytest.fixture(scope="module")
def synthetic():
    return _synthetic()


def test_reference_mean_and_variance(synthetic):
    truth, sigma, (mean, var, spp) = synthetic
    assert mean.shape == var.shape == (H, W, 3)
    assert spp == K
    true_var = sigma**2 / K
    # the mean is within a few standard errors everywhere (3e4 values: 6 sigma)
    assert np.all(np.abs(mean - truth) < 6 * np.sqrt(true_var))
    # the variance estimate: unbiased, so its average is within 10% of the
    # truth (each pixel's estimate has relative sd sqrt(2 / (K - 1)) = 0.25;
    # averaged over 10^4 pixels per channel it is within 1%)
    ratio = var / true_var
    assert abs(ratio.mean() - 1.0) < tol.NOISE_VARIANCE_MEAN_REL
    for c in range(3):
        assert abs(ratio[..., c].mean() - 1.0) < tol.NOISE_VARIANCE_MEAN_REL
    assert np.median(np.abs(ratio - 1.0)) < tol.NOISE_VARIANCE_MEDIAN_ABS
    # mean standard error
    assert noise_level(var) == pytest.approx(np.sqrt(true_var).mean(), rel=tol.NOISE_VARIANCE_MEAN_REL)


def test_reference_matches_numpy_var():
    rng = np.random.default_rng(2)
    imgs = rng.normal(size=(5, 4, 6, 3))
    mean, var, spp = reference_with_variance(lambda s: (imgs[s - 10], 64), 5, seed0=10)
    np.testing.assert_allclose(mean, imgs.mean(0), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(var, imgs.var(0, ddof=1) / 5, rtol=1e-10)
    assert spp == 5 * 64
    _, _, spp = reference_with_variance(lambda s: imgs[s], 5, spp_per_pass=16)
    assert spp == 80


def test_true_image_not_significant(synthetic):
    truth, _, (mean, var, _) = synthetic
    share = significant_share(mean, var, truth, alpha=ALPHA, dof=K - 1)
    # expected share <= alpha / N; at most a pixel or two in a bad draw
    assert share <= ALPHA
    assert share < 3.0 / (H * W)


def test_true_image_many_draws_family_rate():
    """Over independent references, the true image is flagged anywhere in
    at most about alpha of them (small images so that it is cheap)."""
    truth, sigma = _truth()[:20, :20], _sigma()[:20, :20]
    rng = np.random.default_rng(9)
    flagged = 0
    draws = 400
    for _ in range(draws):
        imgs = truth + sigma * rng.standard_normal((8,) + truth.shape)
        mean, var = imgs.mean(0), imgs.var(0, ddof=1) / 8
        flagged += significant_share(mean, var, truth, alpha=0.05, dof=7) > 0
    # family-wise rate <= 0.05; binomial sd at 400 draws is 0.011
    assert flagged / draws <= tol.NOISE_FAMILY_RATE_MAX


def test_patch_off_by_5_sigma(synthetic):
    truth, sigma, (mean, var, _) = synthetic
    test = truth.copy()
    patch = np.zeros((H, W), bool)
    patch[40:50, 60:70] = True
    test[patch] += 5.0 * sigma[patch]
    share = significant_share(mean, var, test, alpha=ALPHA, dof=K - 1)
    assert share >= patch.mean()
    sig = significant_map(mean, var, test, alpha=ALPHA, dof=K - 1)
    assert sig[patch].all()
    assert sig[~patch].sum() <= 2
    # one channel off suffices
    test = truth.copy()
    test[patch, 1] -= 5.0 * sigma[patch, 1]
    assert significant_map(mean, var, test, alpha=ALPHA, dof=K - 1)[patch].all()
    # the mask: only the patch tested
    assert significant_share(mean, var, test, mask=patch, alpha=ALPHA, dof=K - 1) == 1.0
    assert significant_share(mean, var, test, mask=~patch, alpha=ALPHA, dof=K - 1) <= 2 / (~patch).sum()


def test_small_offset_not_significant(synthetic):
    """Half a standard error of the mean is within the noise."""
    truth, sigma, (mean, var, _) = synthetic
    assert significant_share(mean, var, truth + 0.5 * sigma / np.sqrt(K), alpha=ALPHA, dof=K - 1) < 3.0 / (H * W)


def test_z_scores_and_p_values():
    ref = np.zeros((2, 2, 3))
    var = np.full((2, 2, 3), 0.04)
    test = np.full((2, 2, 3), 0.6)
    z = z_scores(ref, var, test, eps=0.0)
    np.testing.assert_allclose(z, 3.0)
    p = p_values(ref, var, test, eps=0.0)
    np.testing.assert_allclose(p, 0.0026997960632601866, rtol=1e-9)
    # Student's t has heavier tails
    assert np.all(p_values(ref, var, test, eps=0.0, dof=5) > p)
    # eps floor: zero variance and equal values give 0, different values a finite z
    zero = np.zeros((2, 2, 3))
    assert np.all(z_scores(ref, zero, ref, eps=0.0) == 0.0)
    assert np.all(np.isinf(z_scores(ref, zero, test, eps=0.0)))
    np.testing.assert_allclose(z_scores(ref, zero, test, eps=1e-2), 6.0)


def test_sidak_level():
    assert sidak_level(0.01, 1) == pytest.approx(0.01, rel=1e-15)
    assert sidak_level(0.05, 1) == pytest.approx(0.05, rel=1e-15)
    n = 10**6
    lv = sidak_level(0.01, n)
    assert lv == pytest.approx(1.0 - 0.99 ** (1.0 / n), rel=1e-6)
    assert lv == pytest.approx(-np.log(0.99) / n, rel=1e-6)
    assert lv > 0.01 / n  # slightly less conservative than Bonferroni
    assert (1.0 - lv) ** n == pytest.approx(0.99, rel=1e-9)
    n = 3 * 10**12
    assert sidak_level(0.01, n) == pytest.approx(-np.log1p(-0.01) / n, rel=1e-9)
    for bad in ((0.0, 10), (1.0, 10), (0.01, 0), (0.01, 2.5)):
        with pytest.raises(ValueError):
            sidak_level(*bad)


def test_shape_and_nan_errors():
    a = np.zeros((4, 5, 3))
    v = np.ones((4, 5, 3))
    with pytest.raises(ValueError, match="shape"):
        significant_share(a, v, np.zeros((4, 6, 3)))
    with pytest.raises(ValueError, match="shape"):
        significant_share(a, np.ones((4, 5)), a)
    with pytest.raises(ValueError, match="shape"):
        z_scores(np.zeros((4, 5, 4)), v, a)
    with pytest.raises(ValueError, match="mask"):
        significant_share(a, v, a, mask=np.ones((5, 4), bool))
    with pytest.raises(ValueError, match="bool"):
        significant_share(a, v, a, mask=np.ones((4, 5)))
    nan = a.copy()
    nan[1, 2, 0] = np.nan
    for args in ((nan, v, a), (a, v, nan), (a, np.where(nan == nan, v, np.nan), a)):
        with pytest.raises(ValueError, match="finite"):
            significant_share(*args)
    with pytest.raises(ValueError, match="non-negative"):
        significant_share(a, -v, a)
    with pytest.raises(ValueError, match="finite"):
        noise_level(np.where(nan == nan, v, np.inf))
    with pytest.raises(ValueError):
        significant_share(a, v, a, alpha=1.5)
    with pytest.raises(ValueError):
        significant_share(a, v, a, dof=0)
    assert significant_share(a, v, a, mask=np.zeros((4, 5), bool)) is None
    assert noise_level(v, mask=np.zeros((4, 5), bool)) is None
    # reference_with_variance
    with pytest.raises(ValueError, match="passes"):
        reference_with_variance(lambda s: a, 1)
    with pytest.raises(ValueError, match="shape"):
        reference_with_variance(lambda s: np.zeros((4, 5 + s, 3)), 3)
    with pytest.raises(ValueError, match="finite"):
        reference_with_variance(lambda s: nan, 3)


def test_mitsuba_passes():
    """The Mitsuba helper on a tiny diffuse quad under a constant environment."""
    from texval.reference.passes import mitsuba_passes
    from texval.reference.variants import mitsuba

    mi = mitsuba()

    def scene(spp):
        return {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": 3},
            "sensor": {
                "type": "perspective",
                "fov": 40.0,
                "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 3], target=[0, 0, 0], up=[0, 1, 0]),
                "sampler": {"type": "independent", "sample_count": spp},
                "film": {"type": "hdrfilm", "width": 8, "height": 6, "rfilter": {"type": "box"}},
            },
            "emitter": {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}},
            "quad": {"type": "rectangle", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.4, 0.3]}}},
        }

    mean, var, spp = mitsuba_passes(scene, 4, 4, seed0=1)
    assert mean.shape == var.shape == (6, 8, 3)
    assert spp == 16
    assert np.all(np.isfinite(mean)) and np.all(var >= 0)
    # the centre sees the quad under an unoccluded white sky: radiance = albedo,
    # up to the noise of emitter sampling (so the variance is positive there)
    np.testing.assert_allclose(mean[3, 4], [0.5, 0.4, 0.3], atol=6 * np.sqrt(var[3, 4]).max() + 1e-6)
    assert var[3, 4].max() > 0
    # the passes are independent (distinct seeds): not all equal
    assert noise_level(var) > 0


def test_pipeline_significance_uses_passes_minus_one_dof():
    """The images pipeline (maps_run.image_entry) flags exactly the pixels beyond Student's t critical value
    with passes - 1 degrees of freedom.

    A controlled input: reference mean 0.5, standard error SE everywhere, and a
    test image whose channel 0 is offset by z_i SE, z_i spread over [0, 1.5 c],
    c the two-sided critical value of t(passes - 1) at the Šidák level over the
    3 N tests. The expected share is the analytic count of z_i > c. With passes
    (not passes - 1) degrees of freedom, or the normal (dof None), the critical
    value drops (here from 110 to 43, or 4.8) and many more pixels are flagged.
    """
    from scipy import stats

    from texval.techniques.radiance import ALPHA, image_entry
    from texval.reference.radiance import RadianceReference

    passes, h, w = 4, 40, 50
    n = h * w
    se = 0.01
    crit = stats.t.isf(sidak_level(ALPHA, 3 * n) / 2, passes - 1)
    z = np.linspace(0.0, 1.5 * crit, n)
    z[np.abs(z / crit - 1) < 0.01] = 0.0  # keep clear of the threshold (the variance floor eps shifts z by 5e-5)
    mean = np.full((h, w, 3), 0.5, np.float32)
    var = np.full((h, w, 3), se**2, np.float32)
    test = mean.astype(np.float64).copy()
    test[..., 0] += (z * se).reshape(h, w)
    ref = RadianceReference(mean=mean, var_of_mean=var, spp=passes * 4, passes=passes, integrator="direct", note="",
                            variant="test", timing_ms=0.0)
    e = image_entry("specular_map", [0], ref, test.astype(np.float32), np.ones((h, w), bool))
    expected = np.count_nonzero(z > crit) / n
    assert 0.2 < expected < 0.5
    assert e["significant_share"] == pytest.approx(expected, abs=0.5 / n), (e["significant_share"], expected)
