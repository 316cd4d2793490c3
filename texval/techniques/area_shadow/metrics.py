"""Metrics of an area light's soft shadow against the reference's V* (the light-weighted visible fraction).

Images are ``(H, W)`` indexed ``[row, column]``; ``mask`` is the light's
receiver pixels (the reference decides them); V* comes with its per-pixel
standard error ``stderr`` estimated from ``batches`` independent batches.

``visibility_mae``
    Mean |V - V*| over the receivers (``visibility_bias``: mean V - V*).
``penumbra_pixels``
    Receivers with :data:`PENUMBRA_LO` < V* < :data:`PENUMBRA_HI`.
``acne_rate`` / ``leak_rate``
    Among receivers where V* is exactly 1 (every light sample reached the
    point), the share with V < 0.5; where V* is exactly 0, the share with
    V >= 0.5.
``penumbra_width_error_px``
    The local 10-90 % transition width of a visibility image is
    ``0.8 / |grad V|`` in pixels (exact for a linear ramp: its 10-90 % part
    spans 0.8 of it), taken after a Gaussian of standard deviation
    ``smoothing`` px normalised over the receivers (a receiver's smoothed
    value mixes receivers only), with central differences at pixels whose
    four neighbours are receivers. Widths are capped at
    ``max(H, W)`` px (a flat image, |grad V| = 0, has no transition there;
    the cap keeps it finite and reads as "no transition in this view").
    The metric is the mean over penumbra pixels of |width(V) - width(V*)|;
    ``penumbra_width_signed_error_px`` is the mean of width(V) - width(V*)
    (negative: the raster's shadows are too hard).
``significant_share``
    Share of receivers whose V differs from V* by more than V*'s noise
    explains: the two-sided Student-t test of
    :func:`texval.compare.noise.p_values` (``dof = batches - 1``) at the
    Šidák level :func:`texval.compare.noise.sidak_level` of ``alpha`` over
    the receivers (one test per pixel: V is grey). The variance floor is
    ``(1 / samples)^2``: where every one of V*'s N samples agreed (stderr 0,
    V* exactly 0 or 1) the estimate cannot resolve a blocked or lit share
    below one sample's, 1 / N, and without a floor a raster V of 0.996 at
    such a pixel would count as an error. A V equal to V*'s expectation
    flags no pixel at all with probability about 1 - alpha.
``radiance_mae``, ``radiance_error_visibility``, ``radiance_error_shading``
    The shaded image's error split into its visibility part and its shading
    part (:func:`radiance_split`): with U* the reference's unshadowed
    radiance of the light toward the camera (the ratio estimator's
    denominator as radiance, :mod:`texval.reference.area`), L* = V* U*, the
    raster's U (its own unshadowed shading of the light,
    :mod:`texval.techniques.area_shadow.passes`) and L = V U,

        L - L* = (V - V*) U* + V (U - U*)   (exactly),

    and the keys are the means over the receivers and the three channels of
    |L - L*|, |(V - V*) U*| and |V (U - U*)| (W/(m^2 sr)); the first is at
    most the sum of the other two. ``radiance_shading_noise`` is the mean
    of sqrt(2 / pi) V se(U*): the shading part that an exact U would show
    against this U*. ``radiance_reference_mean`` is the mean of L*.
``reference_noise``
    Mean standard error of V* over the receivers;
    ``reference_noise_mae`` = the mean of sqrt(2 / pi) * stderr, the MAE that
    an exact V would show against this V* (E|N(0, s^2)| = s sqrt(2 / pi)).
"""

from __future__ import annotations

import numpy as np

#: The penumbra: receivers with PENUMBRA_LO < V* < PENUMBRA_HI.
PENUMBRA_LO, PENUMBRA_HI = 0.02, 0.98
#: The 10-90 % part of a linear ramp is 0.8 of its width.
RAMP_10_90 = 0.8


def smooth_on(v, mask, sigma: float) -> np.ndarray:
    """``v`` smoothed by a Gaussian of ``sigma`` px over the ``mask`` pixels only (normalised convolution); NaN outside."""
    from scipy.ndimage import gaussian_filter

    m = np.asarray(mask, bool)
    x = np.where(m, np.nan_to_num(np.asarray(v, np.float64)), 0.0)
    if sigma > 0:
        num = gaussian_filter(x, sigma, mode="constant")
        den = gaussian_filter(m.astype(np.float64), sigma, mode="constant")
        with np.errstate(invalid="ignore", divide="ignore"):
            x = num / den
    return np.where(m, x, np.nan)


def transition_width(v, mask, sigma: float, cap: float | None = None) -> np.ndarray:
    """The local 10-90 % width ``0.8 / |grad V|`` in px (module docstring); NaN where a 4-neighbour is no receiver."""
    m = np.asarray(mask, bool)
    h, w = m.shape
    cap = float(max(h, w)) if cap is None else float(cap)
    s = smooth_on(v, m, sigma)
    gy = np.full(m.shape, np.nan)
    gx = np.full(m.shape, np.nan)
    gy[1:-1, :] = (s[2:, :] - s[:-2, :]) / 2
    gx[:, 1:-1] = (s[:, 2:] - s[:, :-2]) / 2
    g = np.hypot(gx, gy)
    with np.errstate(divide="ignore", invalid="ignore"):
        width = np.minimum(RAMP_10_90 / g, cap)
    return np.where(m & np.isfinite(g), width, np.nan)


def significant_share(v_ref, stderr, batches: int, v, mask, *, alpha: float = 0.01, samples: int | None = None) -> float:
    """See the module docstring; None for an empty mask. ``samples`` None: no variance floor but noise.py's ``DEFAULT_EPS``."""
    from texval.compare.noise import DEFAULT_EPS

    from texval.compare.noise import p_values, sidak_level

    m = np.asarray(mask, bool)
    n = int(m.sum())
    if n == 0:
        return None
    rep = lambda a: np.repeat(np.asarray(a, np.float64)[..., None], 3, axis=-1)  # noqa: E731 - the (H, W, 3) of noise.py
    p = p_values(rep(np.where(m, v_ref, 0.0)), rep(np.where(m, np.square(stderr), 0.0)), rep(np.where(m, np.nan_to_num(v), 0.0)),
                 dof=max(int(batches) - 1, 1), eps=DEFAULT_EPS if samples is None else 1.0 / float(samples) ** 2)[..., 0]
    return float((p[m] < sidak_level(alpha, n)).sum() / n)


def area_metrics(v_ref, stderr, batches: int, v, mask, *, smoothing: float, alpha: float, samples: int) -> dict:
    """Every metric of the module docstring, as the light entry's keys.

    ``v`` NaN (the rasterizer saw nothing there) counts as lit. A key that
    cannot be computed is None with a ``KEY_reason`` beside it (no
    receivers, no penumbra pixel, no penumbra pixel with a width); the
    shares over an empty set (``acne_rate`` with no V* = 1 receiver,
    ``leak_rate`` with no V* = 0 one) are 0.0, as the contract's.
    """
    m = np.asarray(mask, bool)
    ref = np.asarray(v_ref, np.float64)
    se = np.asarray(stderr, np.float64)
    vv = np.where(np.isnan(v), 1.0, np.asarray(v, np.float64))
    n = int(m.sum())
    d = (vv - ref)[m]
    pen = m & (ref > PENUMBRA_LO) & (ref < PENUMBRA_HI)
    one, zero = m & (ref == 1.0), m & (ref == 0.0)
    cap = float(max(m.shape))
    wr = transition_width(ref, m, smoothing, cap)
    wv = transition_width(vv, m, smoothing, cap)
    both = pen & np.isfinite(wr) & np.isfinite(wv)
    dw = (wv - wr)[both]

    def share(sel, bad):
        k = int(sel.sum())
        return float((bad & sel).sum() / k) if k else 0.0

    out = {
        "receiver_pixels": n,
        "visibility_mae": float(np.abs(d).mean()) if n else None,
        "visibility_bias": float(d.mean()) if n else None,
        "penumbra_pixels": int(pen.sum()),
        "penumbra_mae": float(np.abs(vv - ref)[pen].mean()) if pen.any() else None,
        "lit_pixels": int(one.sum()),
        "umbra_pixels": int(zero.sum()),
        "acne_rate": share(one, vv < 0.5),
        "leak_rate": share(zero, vv >= 0.5),
        "penumbra_width_error_px": float(np.abs(dw).mean()) if dw.size else None,
        "penumbra_width_signed_error_px": float(dw.mean()) if dw.size else None,
        "penumbra_width_reference_px": float(wr[both].mean()) if dw.size else None,
        "penumbra_width_smoothing_px": float(smoothing),
        "penumbra_width_cap_px": cap,
        "significant_share": significant_share(ref, se, batches, vv, m, alpha=alpha, samples=samples),
        "significance_alpha": float(alpha),
        "significance_variance_floor": 1.0 / float(samples) ** 2,
        "reference_noise": float(se[m].mean()) if n else None,
        "reference_noise_mae": float(np.sqrt(2 / np.pi) * se[m].mean()) if n else None,
    }
    return with_reasons(out, n, int(pen.sum()))


#: Why an area-light key is None (the results contract's ``KEY_reason``).
NO_RECEIVERS_REASON = "the light has no receiver pixels in this view"
NO_PENUMBRA_REASON = "no receiver pixel lies in the penumbra (0.02 < V* < 0.98)"
NO_WIDTH_REASON = ("no penumbra pixel has a transition width in both images "
                   "(each needs its four neighbours on receivers)")


def with_reasons(entry: dict, receivers: int, penumbra: int) -> dict:
    """``entry`` with a ``KEY_reason`` beside each None key: no receivers, no penumbra, or no measurable width."""
    out = {}
    for k, v in entry.items():
        out[k] = v
        if v is None:
            out[f"{k}_reason"] = (NO_RECEIVERS_REASON if receivers == 0 else NO_PENUMBRA_REASON if penumbra == 0 or k == "penumbra_mae"
                                  else NO_WIDTH_REASON)
    return out


def radiance_split(v_ref, u_ref, u_ref_stderr, v, u, mask) -> dict:
    """The radiance error and its visibility and shading parts (module docstring), as the light entry's keys.

    ``v_ref``, ``v``: (H, W); ``u_ref``, ``u_ref_stderr``, ``u``: (H, W, 3).
    ``v`` NaN counts as lit (as in :func:`area_metrics`); ``u`` NaN (the
    rasterizer drew nothing there) as no light. None for an empty mask, each with its ``KEY_reason``.
    """
    m = np.asarray(mask, bool)
    keys = ("radiance_mae", "radiance_error_visibility", "radiance_error_shading", "radiance_shading_noise",
            "radiance_reference_mean")
    if not m.any():
        return {x: y for k in keys for x, y in ((k, None), (f"{k}_reason", NO_RECEIVERS_REASON))}
    parts = radiance_parts(v_ref, u_ref, v, u)
    vv = np.where(np.isnan(v), 1.0, np.asarray(v, np.float64))
    noise = np.sqrt(2 / np.pi) * vv[..., None] * np.asarray(u_ref_stderr, np.float64)
    vals = [np.abs(parts["error"]), np.abs(parts["visibility"]), np.abs(parts["shading"]), noise, parts["reference"]]
    return {k: float(x[m].mean()) for k, x in zip(keys, vals)}


def radiance_parts(v_ref, u_ref, v, u) -> dict:
    """Per pixel, (H, W, 3) float64: ``reference`` L* = V* U*, ``raster`` L = V U, ``error`` L - L*, ``visibility``
    (V - V*) U* and ``shading`` V (U - U*); ``error`` = ``visibility`` + ``shading`` up to rounding."""
    vr = np.asarray(v_ref, np.float64)[..., None]
    ur = np.asarray(u_ref, np.float64)
    vv = np.where(np.isnan(v), 1.0, np.asarray(v, np.float64))[..., None]
    uu = np.nan_to_num(np.asarray(u, np.float64), nan=0.0)
    ref, ras = vr * ur, vv * uu
    return {"reference": ref, "raster": ras, "error": ras - ref, "visibility": (vv - vr) * ur, "shading": vv * (uu - ur)}
