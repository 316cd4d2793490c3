"""Image metrics: how a rasterized radiance image departs from the reference.

Every metric takes ``metric(reference, test, *, mask=None, ...)`` with

``reference``, ``test``
    Linear RGB radiance, shape ``(H, W, 3)``, same shape, finite; row 0 at
    the top.
``mask``
    ``(H, W)`` bool: the pixels scored (for the reflection results, the
    mirror object's pixels). None scores every pixel. An empty mask gives
    NaN (there is nothing to average).

and returns a float (the mean over the mask). The per-pixel maps are
available from the ``*_map`` functions. Shapes are checked and a mismatch
raises ValueError.

Parallax (results contract, "Reflection and image results"):
:func:`parallax_error_deg` is, per pixel, the angle between the direction a
map was looked up with and the true direction from the capture point to the
reflected ray's hit; :func:`angle_mean` and :func:`angle_p95` summarise it.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "FLIP_DYNAMIC_RANGES",
    "IMAGE_FLIP_MODE",
    "angle_mean",
    "angle_p95",
    "delta_e2000_map",
    "delta_e2000_mean",
    "flip_map",
    "flip_mean",
    "image_metrics",
    "linear_srgb_to_lab",
    "mae",
    "parallax_error_deg",
    "parallax_stats",
    "ssim",
    "ssim_data_range",
    "ssim_map",
]

FLIP_DYNAMIC_RANGES = ("LDR", "HDR")


def _check(reference, test, mask):
    ref = np.asarray(reference, dtype=np.float64)
    tst = np.asarray(test, dtype=np.float64)
    if ref.ndim != 3 or ref.shape[-1] != 3:
        raise ValueError(f"reference must have shape (H, W, 3), got {ref.shape}")
    if tst.shape != ref.shape:
        raise ValueError(f"test has shape {tst.shape}, reference {ref.shape}")
    if not (np.all(np.isfinite(ref)) and np.all(np.isfinite(tst))):
        raise ValueError("images must be finite (no NaN or infinity)")
    m = check_mask(mask, ref.shape[:2])
    return ref, tst, m


def check_mask(mask, shape):
    """``mask`` as a bool (H, W) array of ``shape`` (None: every pixel); ValueError on a shape or dtype mismatch."""
    if mask is None:
        return np.ones(shape, dtype=bool)
    m = np.asarray(mask)
    if m.shape != tuple(shape):
        raise ValueError(f"mask has shape {m.shape}, images {tuple(shape)}")
    if m.dtype != bool:
        raise ValueError(f"mask must be bool, got {m.dtype}")
    return m


def _masked_mean(values: np.ndarray, m: np.ndarray) -> float:
    return float(values[m].mean()) if m.any() else float("nan")


def mae(reference, test, *, mask=None) -> float:
    """Mean absolute difference of linear RGB over the mask.

    ``mean over pixels in mask and over the 3 channels of |test - reference|``
    (the contract's ``mae``).

    Parameters
    ----------
    reference, test : array_like, shape (H, W, 3)
        Linear RGB.
    mask : array_like of bool, shape (H, W), optional

    Returns
    -------
    float
        NaN for an empty mask.

    References
    ----------
    .. [1] texval results contract, section "Reflection and image results".
    """
    ref, tst, m = _check(reference, test, mask)
    return _masked_mean(np.abs(tst - ref).mean(axis=-1), m)


def flip_map(reference, test, *, dynamic_range: str = "LDR", ppd: float | None = None) -> np.ndarray:
    """Per-pixel FLIP error, shape (H, W), in [0, 1].

    Parameters
    ----------
    reference, test : array_like, shape (H, W, 3)
        Linear RGB radiance.
    dynamic_range : {"LDR", "HDR"}
        ``"LDR"`` (default): the linear values, clipped to [0, 1], go to
        LDR-FLIP with ``inputsRGB=False``, i.e. FLIP is told they are
        linear and does not decode them again (handing it linear values as
        if they were sRGB-encoded would be the mistake to avoid; passing the
        sRGB-encoded image with ``inputsRGB=True`` gives the same map up to
        rounding, which the tests check). This is the error of the image
        shown as it is, without tone mapping: right for texval's
        reflection scenes, whose radiance (8-bit emissive textures) lies in
        [0, 1]. ``"HDR"``: HDR-FLIP on the linear values (FLIP's own
        exposure range from the reference and ACES tone mapping), for
        radiance beyond 1 (the mode of :func:`image_metrics`); about 1.7x
        slower (0.73 s against 0.43 s at 512 x 512 here).
    ppd : float, optional
        Pixels per degree of visual angle (FLIP's default 67).

    References
    ----------
    .. [1] P. Andersson, J. Nilsson, T. Akenine-Moeller, M. Oskarsson,
       K. Astroem and M. D. Fairchild, "FLIP: A Difference Evaluator for
       Alternating Images", Proc. ACM Comput. Graph. Interact. Tech. 3(2),
       2020.
    .. [2] P. Andersson, J. Nilsson, P. Shirley and T. Akenine-Moeller,
       "Visualizing and Communicating Errors in Rendered Images", Ray
       Tracing Gems II, chapter 19, 2021 (HDR-FLIP).
    .. [3] flip-evaluator (NVlabs/flip), ``flip_evaluator.evaluate``.
    """
    ref, tst, _ = _check(reference, test, None)
    return _flip(ref, tst, dynamic_range, ppd)[0]


def _flip(ref: np.ndarray, tst: np.ndarray, dynamic_range: str, ppd: float | None, extra: dict | None = None):
    """FLIP map (H, W) and the parameters FLIP used (exposure range, tone mapper, ppd)."""
    if dynamic_range not in FLIP_DYNAMIC_RANGES:
        raise ValueError(f"dynamic_range must be 'LDR' or 'HDR', got {dynamic_range!r}")
    import flip_evaluator

    params = {} if ppd is None else {"ppd": float(ppd)}
    params.update(extra or {})
    if dynamic_range == "LDR":
        a = np.clip(ref, 0.0, 1.0).astype(np.float32)
        b = np.clip(tst, 0.0, 1.0).astype(np.float32)
    else:
        a = np.clip(ref, 0.0, None).astype(np.float32)
        b = np.clip(tst, 0.0, None).astype(np.float32)
    err, _, used = flip_evaluator.evaluate(
        np.ascontiguousarray(a), np.ascontiguousarray(b), dynamic_range, inputsRGB=False, applyMagma=False, parameters=params
    )
    return np.asarray(err, dtype=np.float64).reshape(ref.shape[:2]), used


#: Pixels of context around each crop of :func:`flip_at`: twice the reach of FLIP's filters at its
#: default 67 pixels per degree (a crop with 12 px of context gives the full image's values to the
#: last bit; 8 px does not). Scaled with ``ppd`` when another is given.
FLIP_CONTEXT_PX = 24
#: Tile size (px) of :func:`flip_at` when tiles cost less than one crop around every pixel asked for.
FLIP_TILE_PX = 128
#: ACES fit that FLIP's HDR mode tone maps with (the coefficients of flip-evaluator's ``aces``),
#: and the tone-mapped value its exposure range is set to reach (Andersson et al. 2021, sec. 19.4).
_ACES = (0.6 * 0.6 * 2.51, 0.6 * 0.03, 0.0, 0.6 * 0.6 * 2.43, 0.6 * 0.59, 0.14)
_FLIP_TARGET = 0.85


def flip_exposure_range(reference) -> tuple[float, float]:
    """HDR-FLIP's start and stop exposures for a reference image, as FLIP chooses them.

    With luminance Y of the linear sRGB reference, x_max the input at which
    the ACES fit reaches 0.85, ``start = log2(x_max / max Y)`` and
    ``stop = log2(x_max / median Y)`` (the median as the element at n // 2
    of the sorted values).

    References
    ----------
    .. [1] P. Andersson, J. Nilsson, P. Shirley and T. Akenine-Moeller,
           "Visualizing and Communicating Errors in Rendered Images", Ray
           Tracing Gems II, chapter 19, 2021, section 19.4.
    .. [2] flip-evaluator (NVlabs/flip): the exposure range it returns; the
           tests check these values against it.
    """
    ref = np.asarray(reference, dtype=np.float32)
    y = (ref[..., 0] * np.float32(0.2126) + ref[..., 1] * np.float32(0.7152) + ref[..., 2] * np.float32(0.0722)).ravel()
    med = float(np.partition(y, y.size // 2)[y.size // 2])
    ymax = float(y.max())
    t0, t1, t2, t3, t4, t5 = _ACES
    a, b, c = t0 - _FLIP_TARGET * t3, t1 - _FLIP_TARGET * t4, t2 - _FLIP_TARGET * t5
    disc = float(np.sqrt(b * b - 4.0 * a * c))
    x_max = max((-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a))
    return float(np.log2(x_max / ymax)), float(np.log2(x_max / med))


def flip_at(reference, test, where, *, dynamic_range: str = "LDR", ppd: float | None = None) -> np.ndarray:
    """FLIP values at the pixels ``where``, computed on crops around them only.

    Equals ``flip_map(reference, test, ...)[where]`` (the tests check it):
    each crop keeps :data:`FLIP_CONTEXT_PX` pixels of context, beyond the
    reach of FLIP's filters, and HDR-FLIP is given the exposure range of the
    whole reference (:func:`flip_exposure_range`), which it would otherwise
    take from the crop. The crops are one box around every pixel of
    ``where`` or, when cheaper, the :data:`FLIP_TILE_PX` tiles that hold
    them: an edge band costs its neighbourhood, not the image.

    Returns
    -------
    values : (N,) ndarray of float64
        In the order of ``np.nonzero(where)``.
    """
    ref, tst, m = _check(reference, test, where)
    if not m.any():
        return np.zeros(0)
    ctx = FLIP_CONTEXT_PX if ppd is None else int(np.ceil(FLIP_CONTEXT_PX * float(ppd) / 67.0))
    params = {}
    if dynamic_range == "HDR":
        start, stop = flip_exposure_range(np.clip(ref, 0.0, None))
        params = {"startExposure": start, "stopExposure": stop}
    h, w = m.shape
    ys, xs = np.nonzero(m)
    box = [(max(ys.min() - ctx, 0), min(ys.max() + 1 + ctx, h), max(xs.min() - ctx, 0), min(xs.max() + 1 + ctx, w))]
    t = FLIP_TILE_PX
    tiles = sorted(set(zip((ys // t).tolist(), (xs // t).tolist())))
    tile_boxes = [(max(ty * t - ctx, 0), min(ty * t + t + ctx, h), max(tx * t - ctx, 0), min(tx * t + t + ctx, w))
                  for ty, tx in tiles]

    def area(bs):
        return sum((y1 - y0) * (x1 - x0) for y0, y1, x0, x1 in bs)

    out = np.full(m.shape, np.nan)
    if area(tile_boxes) < area(box):
        for (ty, tx), (y0, y1, x0, x1) in zip(tiles, tile_boxes):
            e = _flip(ref[y0:y1, x0:x1], tst[y0:y1, x0:x1], dynamic_range, ppd, params)[0]
            iy0, ix0 = ty * t, tx * t
            iy1, ix1 = min(iy0 + t, h), min(ix0 + t, w)
            out[iy0:iy1, ix0:ix1] = e[iy0 - y0:iy1 - y0, ix0 - x0:ix1 - x0]
    else:
        y0, y1, x0, x1 = box[0]
        out[y0:y1, x0:x1] = _flip(ref[y0:y1, x0:x1], tst[y0:y1, x0:x1], dynamic_range, ppd, params)[0]
    return out[m]


def flip_mean(reference, test, *, mask=None, dynamic_range: str = "LDR", ppd: float | None = None) -> float:
    """Mean FLIP error over the mask (see :func:`flip_map` for the modes).

    The FLIP map is computed on the whole images (FLIP filters spatially,
    so pixels next to the mask matter) and averaged over the mask.

    References
    ----------
    .. [1] P. Andersson et al., "FLIP: A Difference Evaluator for
       Alternating Images", 2020 (see :func:`flip_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    return _masked_mean(flip_map(ref, tst, dynamic_range=dynamic_range, ppd=ppd), m)


def linear_srgb_to_lab(rgb) -> np.ndarray:
    """CIE L*a*b* (D65) of linear sRGB values (Y of RGB white = 1 -> L* = 100).

    Linear sRGB -> XYZ with the sRGB primaries (no decoding: the input is
    linear already), then XYZ -> Lab with the D65 white point of sRGB.
    """
    import colour

    cs = colour.RGB_COLOURSPACES["sRGB"]
    xyz = colour.RGB_to_XYZ(np.asarray(rgb, np.float64), cs, illuminant=cs.whitepoint, apply_cctf_decoding=False)
    return colour.XYZ_to_Lab(xyz, illuminant=cs.whitepoint)


def delta_e2000_map(reference, test) -> np.ndarray:
    """Per-pixel CIEDE2000 colour difference, shape (H, W).

    References
    ----------
    .. [1] G. Sharma, W. Wu and E. N. Dalal, "The CIEDE2000 color-difference
       formula: Implementation notes, supplementary test data, and
       mathematical observations", Color Research & Application 30(1),
       21-30, 2005.
    .. [2] IEC 61966-2-1:1999, sRGB (primaries and D65 white point).
    """
    ref, tst, _ = _check(reference, test, None)
    import colour

    return np.asarray(colour.delta_E(linear_srgb_to_lab(ref), linear_srgb_to_lab(tst), method="CIE 2000"), np.float64)


def delta_e2000_mean(reference, test, *, mask=None) -> float:
    """Mean CIEDE2000 difference over the mask (linear sRGB -> XYZ -> Lab, D65).

    References
    ----------
    .. [1] G. Sharma, W. Wu and E. N. Dalal, 2005 (see :func:`delta_e2000_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    if not m.any():
        return float("nan")
    return float(delta_e2000_map(ref, tst)[m].mean())


def ssim_map(reference, test, *, data_range: float = 1.0) -> np.ndarray:
    """Per-pixel SSIM (mean over the channels), shape (H, W).

    Wang et al.'s settings: 11 x 11 Gaussian window of sigma 1.5, population
    covariances, K1 = 0.01, K2 = 0.03, on the linear values with
    ``data_range`` (1.0: radiance in [0, 1]).

    References
    ----------
    .. [1] Z. Wang, A. C. Bovik, H. R. Sheikh and E. P. Simoncelli, "Image
       quality assessment: From error visibility to structural similarity",
       IEEE Transactions on Image Processing 13(4), 600-612, 2004.
    .. [2] scikit-image, ``skimage.metrics.structural_similarity``.
    """
    ref, tst, _ = _check(reference, test, None)
    from skimage.metrics import structural_similarity

    _, full = structural_similarity(
        ref,
        tst,
        channel_axis=-1,
        data_range=float(data_range),
        gaussian_weights=True,
        sigma=1.5,
        use_sample_covariance=False,
        full=True,
    )
    return np.asarray(full, np.float64).mean(axis=-1)


def ssim(reference, test, *, mask=None, data_range: float = 1.0) -> float:
    """Mean SSIM over the mask (1 for identical images; see :func:`ssim_map`).

    References
    ----------
    .. [1] Z. Wang et al., 2004 (see :func:`ssim_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    if not m.any():
        return float("nan")
    return float(ssim_map(ref, tst, data_range=data_range)[m].mean())


def parallax_error_deg(lookup_dir, capture, hit_points, *, mask=None) -> np.ndarray:
    """Per-pixel parallax error: angle between the lookup direction and ``h - capture``.

    Parameters
    ----------
    lookup_dir : array_like, shape (H, W, 3)
        World direction the map was looked up with.
    capture : array_like, shape (3,)
        World point the map was captured from.
    hit_points : array_like, shape (H, W, 3)
        World hit point h of the true reflected ray (NaN where it escapes).
    mask : array_like of bool, shape (H, W), optional

    Returns
    -------
    ndarray, shape (H, W), float64
        Degrees in [0, 180]; NaN outside the mask, where h or the lookup
        direction is not finite, or where h equals the capture point.

    Notes
    -----
    ``atan2(|a x b|, a . b)``, accurate near 0 and 180 degrees. For a
    cube map looked up with r from a point p, the error is about
    ``|(p - c) x r| / |h - c|`` radians [2]_.

    References
    ----------
    .. [1] texval results contract, section "Reflection and image results".
    .. [2] S. Lagarde and A. Zanuttini, "Local Image-based Lighting With
       Parallax-corrected Cubemap", SIGGRAPH 2012 Talks.
    """
    d = np.asarray(lookup_dir, np.float64)
    h = np.asarray(hit_points, np.float64)
    if d.ndim != 3 or d.shape[-1] != 3:
        raise ValueError(f"lookup_dir must have shape (H, W, 3), got {d.shape}")
    if h.shape != d.shape:
        raise ValueError(f"hit_points has shape {h.shape}, lookup_dir {d.shape}")
    c = np.asarray(capture, np.float64).reshape(-1)
    if c.shape != (3,):
        raise ValueError(f"capture must be 3 numbers, got shape {c.shape}")
    m = check_mask(mask, d.shape[:2])
    t = h - c
    with np.errstate(invalid="ignore"):
        cr = np.linalg.norm(np.cross(d, t), axis=-1)
        dt = np.sum(d * t, axis=-1)
        ang = np.degrees(np.arctan2(cr, dt))
    ok = m & np.all(np.isfinite(d), axis=-1) & np.all(np.isfinite(t), axis=-1)
    ok &= (np.linalg.norm(np.where(np.isfinite(t), t, 0.0), axis=-1) > 0) & (
        np.linalg.norm(np.where(np.isfinite(d), d, 0.0), axis=-1) > 0
    )
    return np.where(ok, ang, np.nan)


def angle_mean(angles) -> float:
    """Mean of the finite entries of an angle map (NaN when none)."""
    a = np.asarray(angles, np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def angle_p95(angles) -> float:
    """95th percentile (linear interpolation) of the finite entries (NaN when none)."""
    a = np.asarray(angles, np.float64)
    a = a[np.isfinite(a)]
    return float(np.percentile(a, 95.0)) if a.size else float("nan")


def parallax_stats(angles) -> dict:
    """``{"parallax_error_deg_mean", "parallax_error_deg_p95"}`` of an angle map (contract keys)."""
    return {"parallax_error_deg_mean": angle_mean(angles), "parallax_error_deg_p95": angle_p95(angles)}


def ssim_data_range(reference, *, mask=None) -> float:
    """SSIM's dynamic range L taken from the reference: its peak-to-peak value over the mask.

    ``max - min`` of the reference's values (all channels) over the mask's
    pixels, the convention of scikit-image for float images, so that
    radiance above 1 is not scored as if 1 were white. When that range is
    0 (a constant reference) or the mask is empty, the peak ``max |x|`` is
    used, and 1.0 when that is 0 too.

    Parameters
    ----------
    reference : array_like, shape (H, W, 3)
        Linear RGB radiance.
    mask : array_like of bool, shape (H, W), optional

    Returns
    -------
    float
        In the units of the images (W/(m^2 sr) for radiance), > 0.

    References
    ----------
    .. [1] Z. Wang et al., 2004 (see :func:`ssim_map`): L is "the dynamic
       range of the pixel values".
    """
    ref = np.asarray(reference, np.float64)
    if ref.ndim != 3 or ref.shape[-1] != 3:
        raise ValueError(f"reference must have shape (H, W, 3), got {ref.shape}")
    m = check_mask(mask, ref.shape[:2])
    vals = ref[m] if m.any() else ref.reshape(-1, 3)
    if vals.size == 0:
        return 1.0
    rng = float(vals.max() - vals.min())
    if rng > 0:
        return rng
    peak = float(np.abs(vals).max())
    return peak if peak > 0 else 1.0


#: The FLIP mode of texval's image entries (reflections, light, opacity and
#: specular maps): HDR-FLIP on the linear radiance. Its exposure range comes
#: from the reference (FLIP's own rule: from the exposure that maps the
#: reference's maximum luminance near white to the one that maps its median
#: there, ACES tone mapping at each), so the score does not change when both
#: images are scaled, and radiance above 1 (highlights) is not clipped away
#: as LDR-FLIP on the linear values would.
IMAGE_FLIP_MODE = "HDR"


def image_metrics(reference, test, *, mask=None, flip_dynamic_range: str = IMAGE_FLIP_MODE) -> dict:
    """The image-error keys of an entry over the mask: ``mae``, ``flip_mean``, ``delta_e2000_mean``, ``ssim``.

    Besides the contract's keys it returns how they were taken:
    ``flip_mode`` (``"HDR"``: HDR-FLIP, :data:`IMAGE_FLIP_MODE`; ``"LDR"``
    when asked), ``flip_exposure`` (HDR: the start and stop exposures and
    their count, from the reference, and the tone mapper) and
    ``ssim_data_range`` (:func:`ssim_data_range` of the reference over the
    mask, the L of SSIM's constants).

    Parameters
    ----------
    reference, test : array_like, shape (H, W, 3)
        Linear RGB radiance.
    mask : array_like of bool, shape (H, W), optional
    flip_dynamic_range : {"HDR", "LDR"}

    References
    ----------
    .. [1] P. Andersson et al., 2020 and 2021 (see :func:`flip_map`).
    .. [2] Z. Wang et al., 2004 (see :func:`ssim_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    fmap, used = _flip(ref, tst, flip_dynamic_range, None)
    L = ssim_data_range(ref, mask=m)
    out = {
        "mae": mae(ref, tst, mask=m),
        "flip_mean": _masked_mean(fmap, m),
        "delta_e2000_mean": delta_e2000_mean(ref, tst, mask=m),
        "ssim": ssim(ref, tst, mask=m, data_range=L),
        "flip_mode": flip_dynamic_range,
        "ssim_data_range": L,
    }
    if flip_dynamic_range == "HDR":
        out["flip_exposure"] = {"start": float(used["startExposure"]), "stop": float(used["stopExposure"]),
                                "count": int(used["numExposures"]), "tonemapper": str(used["tonemapper"])}
    return out
