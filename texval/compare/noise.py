"""Noise-aware comparison of a test image with a Monte Carlo reference.

A path-traced reference is a random estimate: comparing a rasterized image
with it pixel by pixel with a fixed tolerance either fails on reference noise
or hides real errors. These functions instead ask, per pixel, whether the
difference is larger than the reference's own noise explains, as Mitsuba's
render regression tests do (``src/render/tests/test_renders.py``: a two-sided
z-test per pixel against a reference of known variance, at a Šidák-corrected
significance level over all pixels).

The reference comes as its mean and the variance *of that mean*, per pixel
and channel. :func:`texval.reference.passes.reference_with_variance` gets both
from K independent renders ("passes", one seed each): the mean of the passes, and the unbiased
sample variance of the passes divided by K. The test image (the rasterizer's)
is taken as exact, that is without noise of its own.

The test, per pixel and channel c::

    z_c = (test_c - mean_c) / sqrt(var_of_mean_c + eps)
    p_c = 2 * P(|Z| >= |z_c|)        Z ~ N(0, 1), or Student's t with ``dof``

Each **channel** is tested (not luminance: luminance needs the channels'
covariance, which per-channel variance images do not carry, and a pure
chroma error would cancel in it). A pixel is significant when any of its 3
channels is. The levels (Šidák): over the N tested pixels the per-pixel level
is ``alpha_1 = 1 - (1 - alpha)^(1/N)``, and within a pixel each of the 3
channels is tested at ``1 - (1 - alpha_1)^(1/3)``, so the whole test is one
test of 3N hypotheses at ``1 - (1 - alpha)^(1/(3N))`` each. If the test image
equals the expected value of the reference, the probability that *any* pixel
is flagged is at most ``alpha`` (exactly ``alpha`` for independent channels;
less for the positively correlated channels of real renders, by Šidák's
inequality), so the expected significant share is at most ``alpha / N``:
essentially 0.

Estimated variance: with the variance estimated from K passes, z follows
Student's t with K - 1 degrees of freedom, whose tails at the small Šidák
levels are far heavier than the normal's (at K = 16 and 3 * 10^4 tests, the
normal's threshold would flag about 1 pixel in 2600 of a *correct*
image, 4 of 10^4 pixels, instead of none at probability 0.99).
Pass ``dof=passes - 1`` whenever the variance comes from
:func:`texval.reference.passes.reference_with_variance`; ``dof=None`` (normal) is right only for a
variance known exactly or estimated from very many samples (Mitsuba's tests
use a per-sample variance image from a high-spp render).

The ``eps`` floor keeps pixels with zero estimated variance (background,
pixels every pass saw identically) from giving infinite z for a tiny
difference; Mitsuba's tests floor the per-sample variance at 1e-4 likewise.

Shapes follow :mod:`texval.compare.images`: images ``(H, W, 3)`` linear RGB,
finite; ``mask`` an ``(H, W)`` bool array of the pixels tested (None: all).
A mismatch or a non-finite value raises ValueError.

References
----------
.. [1] W. Jakob et al., Mitsuba 3 renderer, ``src/render/tests/test_renders.py``
   (``z_test`` and the Šidák-corrected ``significance_level``),
   https://github.com/mitsuba-renderer/mitsuba3
.. [2] Z. Šidák, "Rectangular confidence regions for the means of
   multivariate normal distributions", J. Amer. Statist. Assoc. 62 (1967),
   626-633.
.. [3] B. P. Welford, "Note on a method for calculating corrected sums of
   squares and products", Technometrics 4 (1962), 419-420.
"""

from __future__ import annotations

import numpy as np
from scipy import special, stats

from texval.compare.images import check_mask as _mask

__all__ = [
    "DEFAULT_EPS",
    "noise_level",
    "p_values",
    "sidak_level",
    "significant_map",
    "significant_share",
    "z_scores",
]

#: Floor added to the variance of the mean (radiance^2): a standard-error
#: floor of 1e-4, far below any radiance difference that matters.
DEFAULT_EPS = 1e-8

_CHANNELS = 3


# -- checks -------------------------------------------------------------------
def _image(name, a, shape=None):
    x = np.asarray(a, dtype=np.float64)
    if x.ndim != 3 or x.shape[-1] != _CHANNELS:
        raise ValueError(f"{name} must have shape (H, W, 3), got {x.shape}")
    if shape is not None and x.shape != shape:
        raise ValueError(f"{name} has shape {x.shape}, reference {shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite (no NaN or infinity)")
    return x


def _variance(name, v, shape):
    x = _image(name, v, shape)
    if np.any(x < 0):
        raise ValueError(f"{name} must be non-negative")
    return x


def _alpha(alpha):
    a = float(alpha)
    if not 0.0 < a < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    return a


def _dof(dof):
    if dof is None:
        return None
    d = float(dof)
    if not (d > 0 and np.isfinite(d)):
        raise ValueError(f"dof must be positive, got {dof}")
    return d


# -- the test -----------------------------------------------------------------
def sidak_level(alpha: float, n: int) -> float:
    """Šidák-corrected per-test level: ``1 - (1 - alpha)^(1/n)``.

    n independent tests at this level are all passed with probability
    exactly ``1 - alpha`` under the null hypothesis [1]_. Computed as
    ``-expm1(log1p(-alpha) / n)`` so that it stays accurate for large n
    (where it tends to ``-log(1 - alpha) / n``).

    Parameters
    ----------
    alpha : float
        Family-wise level, in (0, 1).
    n : int
        Number of tests, >= 1.

    References
    ----------
    .. [1] Z. Šidák, "Rectangular confidence regions for the means of
       multivariate normal distributions", J. Amer. Statist. Assoc. 62
       (1967), 626-633.
    """
    a = _alpha(alpha)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n}")
    return float(-np.expm1(np.log1p(-a) / int(n)))


def z_scores(ref_mean, ref_var_of_mean, test, *, eps: float = DEFAULT_EPS) -> np.ndarray:
    """Per-pixel, per-channel z of the test image against the reference.

    ``z = (test - ref_mean) / sqrt(ref_var_of_mean + eps)``.

    Parameters
    ----------
    ref_mean : array (H, W, 3)
        Reference mean (e.g. from :func:`reference_with_variance`).
    ref_var_of_mean : array (H, W, 3)
        Variance of ``ref_mean``, non-negative.
    test : array (H, W, 3)
        Image under test, taken as exact.
    eps : float
        Non-negative floor added to the variance (see the module notes).

    Returns
    -------
    ndarray (H, W, 3), float64
        Signed; infinite only where the variance and ``eps`` are both 0 and
        the images differ.

    References
    ----------
    .. [1] Mitsuba 3, ``src/render/tests/test_renders.py`` (``z_test``),
       https://github.com/mitsuba-renderer/mitsuba3
    """
    ref = _image("ref_mean", ref_mean)
    var = _variance("ref_var_of_mean", ref_var_of_mean, ref.shape)
    tst = _image("test", test, ref.shape)
    e = float(eps)
    if not (e >= 0 and np.isfinite(e)):
        raise ValueError(f"eps must be finite and >= 0, got {eps}")
    sd = np.sqrt(var + e)
    d = tst - ref
    with np.errstate(divide="ignore", invalid="ignore"):
        z = d / sd
    z[(sd == 0) & (d == 0)] = 0.0
    return z


def p_values(ref_mean, ref_var_of_mean, test, *, eps: float = DEFAULT_EPS, dof: float | None = None) -> np.ndarray:
    """Two-sided p-values of :func:`z_scores`, per pixel and channel.

    ``p = 2 * sf(|z|)`` with the standard normal, or Student's t with
    ``dof`` degrees of freedom when ``dof`` is given (``passes - 1`` for a
    variance estimated from passes).

    Returns
    -------
    ndarray (H, W, 3), float64 in [0, 1]

    References
    ----------
    .. [1] Mitsuba 3, ``src/render/tests/test_renders.py`` (``z_test``),
       https://github.com/mitsuba-renderer/mitsuba3
    """
    z = np.abs(z_scores(ref_mean, ref_var_of_mean, test, eps=eps))
    d = _dof(dof)
    if d is None:
        return 2.0 * special.ndtr(-z)
    return 2.0 * stats.t.sf(z, d)


def significant_map(ref_mean, ref_var_of_mean, test, *, mask=None, alpha: float = 0.01,
                    eps: float = DEFAULT_EPS, dof: float | None = None) -> np.ndarray:
    """Pixels whose difference from the reference is significant.

    A pixel in the mask is significant when any of its 3 channels has
    ``p < 1 - (1 - alpha)^(1/(3N))``, N the number of pixels in the mask
    (the Šidák level over the N pixels, split again over the 3 channels; see
    the module notes).

    Returns
    -------
    ndarray (H, W), bool
        False outside the mask.

    References
    ----------
    .. [1] Mitsuba 3, ``src/render/tests/test_renders.py``,
       https://github.com/mitsuba-renderer/mitsuba3
    .. [2] Z. Šidák (1967), J. Amer. Statist. Assoc. 62, 626-633.
    """
    p = p_values(ref_mean, ref_var_of_mean, test, eps=eps, dof=dof)
    m = _mask(mask, p.shape[:2])
    a = _alpha(alpha)
    n = int(m.sum())
    out = np.zeros(m.shape, dtype=bool)
    if n == 0:
        return out
    level = sidak_level(a, _CHANNELS * n)
    out[m] = np.any(p[m] < level, axis=-1)
    return out


def significant_share(ref_mean, ref_var_of_mean, test, *, mask=None, alpha: float = 0.01,
                      eps: float = DEFAULT_EPS, dof: float | None = None) -> float | None:
    """Share of the masked pixels whose difference is significant.

    Parameters
    ----------
    ref_mean, ref_var_of_mean : array (H, W, 3)
        The reference and the variance of its mean.
    test : array (H, W, 3)
        Image under test.
    mask : array (H, W) bool, optional
        Pixels tested (None: all). N is the number of them.
    alpha : float
        Family-wise significance level: for a test image equal to the
        reference's expectation, no pixel at all is flagged with
        probability >= 1 - alpha.
    eps : float
        Variance floor, see :func:`z_scores`.
    dof : float, optional
        Degrees of freedom of the variance estimate (``passes - 1``); None
        treats the variance as known (normal distribution).

    Returns
    -------
    float or None
        In [0, 1]; None for an empty mask (no pixel to test).

    References
    ----------
    .. [1] Mitsuba 3, ``src/render/tests/test_renders.py``,
       https://github.com/mitsuba-renderer/mitsuba3
    .. [2] Z. Šidák (1967), J. Amer. Statist. Assoc. 62, 626-633.
    """
    sig = significant_map(ref_mean, ref_var_of_mean, test, mask=mask, alpha=alpha, eps=eps, dof=dof)
    m = _mask(mask, sig.shape)
    n = int(m.sum())
    return float(sig[m].sum() / n) if n else None


def noise_level(ref_var_of_mean, *, mask=None) -> float | None:
    """Mean standard error of the reference over the mask.

    ``mean over masked pixels and the 3 channels of sqrt(var_of_mean)``, in
    radiance units: the typical size of a difference the reference cannot
    resolve (a difference must be several times this, how many set by the
    Šidák level, to be significant).

    Parameters
    ----------
    ref_var_of_mean : array (H, W, 3)
        Non-negative, finite.
    mask : array (H, W) bool, optional

    Returns
    -------
    float or None
        Radiance units, >= 0; None for an empty mask. A constant variance v
        gives sqrt(v).

    References
    ----------
    .. [1] Mitsuba 3, ``src/render/tests/test_renders.py``,
       https://github.com/mitsuba-renderer/mitsuba3
    """
    v = _image("ref_var_of_mean", ref_var_of_mean)
    if np.any(v < 0):
        raise ValueError("ref_var_of_mean must be non-negative")
    m = _mask(mask, v.shape[:2])
    return float(np.sqrt(v[m]).mean()) if m.any() else None
