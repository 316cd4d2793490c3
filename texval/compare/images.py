"""Image metrics: how a rasterized radiance image departs from the reference.

Every metric takes ``metric(reference, test, *, mask=None, ...)`` with

``reference``, ``test``
    Linear RGB radiance, shape ``(H, W, 3)``, same shape, finite; row 0 at
    the top.
``mask``
    ``(H, W)`` bool: the pixels scored (for the reflection results, the
    mirror object's pixels). None scores every pixel. An empty mask gives
    None (there is nothing to average; :data:`EMPTY_MASK_REASON` says so
    beside it in a result).

and returns a float (the mean over the mask), or None where it is not
defined. The per-pixel maps are available from the ``*_map`` functions.
Shapes are checked and a mismatch raises ValueError. The value of every
metric on degenerate inputs (empty mask, black or constant images, one
pixel) is tabled in ``docs/degenerate-inputs.md``.

Parallax (results contract, "Reflection and image results"):
:func:`parallax_error_deg` is, per pixel, the angle between the direction a
map was looked up with and the true direction from the capture point to the
reflected ray's hit; :func:`angle_mean` and :func:`angle_p95` summarise it.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "EMPTY_MASK_REASON",
    "FLIP_DYNAMIC_RANGES",
    "FLIP_LUMINANCE_FLOOR",
    "NO_ANGLE_REASON",
    "IMAGE_FLIP_MODE",
    "angle_mean",
    "angle_p95",
    "delta_e2000_map",
    "delta_e2000_mean",
    "flip_evaluate",
    "flip_exposure",
    "flip_exposure_range",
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

#: Why an image metric is None: the mask holds no pixel.
EMPTY_MASK_REASON = "no pixel to score: the mask is empty"
#: Why a parallax statistic is None: no scored pixel has a defined angle.
NO_ANGLE_REASON = ("no scored pixel has a defined parallax angle (the mask is empty, or every reflected ray "
                   "escapes the scene or starts at the capture point)")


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


def _masked_mean(values: np.ndarray, m: np.ndarray) -> float | None:
    return float(values[m].mean()) if m.any() else None


def mae(reference, test, *, mask=None) -> float | None:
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
    float or None
        Radiance units, >= 0; None for an empty mask. Constant images a
        and b give |a - b| (the mean over the channels).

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
        exposure range from the reference, texval's floor where FLIP has
        none, see :func:`flip_exposure`, and ACES tone mapping), for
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


#: The most exposures texval lets HDR-FLIP evaluate. With both luminances floored at
#: :data:`FLIP_LUMINANCE_FLOOR` the range is at most log2(float32 max / floor) = 151 stops,
#: so this only stops exposures given by hand (FLIP would evaluate 2e9 of them for -1e9..1e9).
FLIP_MAX_EXPOSURES = 256


def _flip_guard(a: np.ndarray, b: np.ndarray, dynamic_range: str, params: dict, rule: str | None) -> None:
    """Refuse, with ValueError, every input on which flip-evaluator ends the process or answers nonsense.

    Found by running it in a subprocess (``tests/compare/test_degenerate_inputs.py`` keeps each input):
    an HDR reference whose maximum luminance is 0 or below the median floor (the start exposure is
    then above the stop: FLIP calls ``exit(-1)``, which aborts with "terminate called without an
    active exception" once Mitsuba's threads run), a start exposure above the stop, a huge exposure
    range (2e9 exposures: it never returns), ``ppd <= 0`` (``exit(1)``), an empty image (a
    segmentation fault in HDR), and NaN or infinity, which FLIP takes without a word and answers
    with a mean of 0 (no exposure evaluated) or garbage.
    """
    if a.ndim != 3 or a.shape[-1] != 3 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"FLIP needs images of shape (H, W, 3) with H, W >= 1, got {a.shape}")
    if b.shape != a.shape:
        raise ValueError(f"test has shape {b.shape}, reference {a.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("FLIP needs finite values in float32 (no NaN, no infinity, nothing above 3.4e38)")
    if "ppd" in params and not (np.isfinite(params["ppd"]) and params["ppd"] > 0):
        raise ValueError(f"ppd must be a finite number > 0, got {params['ppd']}")
    if dynamic_range == "HDR":
        start, stop = params.get("startExposure"), params.get("stopExposure")
        if (start is None) != (stop is None):
            raise ValueError("HDR-FLIP needs both exposures or neither")
        if start is None:
            # FLIP's own range: finite and ordered, at most 151 exposures, when the maximum is above the floor
            if rule not in ("flip", "median-floor"):
                raise ValueError("HDR-FLIP cannot choose an exposure range for this reference (flip_exposure has it)")
            return
        if not (np.isfinite(start) and np.isfinite(stop) and start <= stop):
            raise ValueError(f"HDR-FLIP's exposures must be finite with start <= stop, got {start} and {stop}")
        if max(2.0, np.ceil(stop - start)) > FLIP_MAX_EXPOSURES:
            raise ValueError(f"HDR-FLIP's exposure range {start}..{stop} needs more than {FLIP_MAX_EXPOSURES} exposures")


def _flip(ref: np.ndarray, tst: np.ndarray, dynamic_range: str, ppd: float | None, extra: dict | None = None):
    """FLIP map (H, W) and the parameters FLIP used (exposure range, tone mapper, ppd; HDR: ``rule`` too).

    HDR-FLIP chooses its own exposure range where it has one (:func:`flip_exposure`'s rule
    ``"flip"`` or ``"median-floor"``, the same range); on a black reference it gets
    :func:`flip_exposure`'s, and the range in ``extra`` when given (:func:`flip_at`'s, of the whole
    image). Every input is checked by :func:`_flip_guard` first: flip-evaluator ends the process on
    some inputs.
    """
    if dynamic_range not in FLIP_DYNAMIC_RANGES:
        raise ValueError(f"dynamic_range must be 'LDR' or 'HDR', got {dynamic_range!r}")
    import flip_evaluator

    params = {} if ppd is None else {"ppd": float(ppd)}
    params.update(extra or {})
    if dynamic_range == "LDR":
        a = np.clip(ref, 0.0, 1.0).astype(np.float32)
        b = np.clip(tst, 0.0, 1.0).astype(np.float32)
    else:
        with np.errstate(over="ignore"):  # beyond float32: infinity, refused by the guard below
            a = np.clip(ref, 0.0, None).astype(np.float32)
            b = np.clip(tst, 0.0, None).astype(np.float32)
    rule = params.pop("rule", None)
    if dynamic_range == "HDR" and "startExposure" not in params and a.size and np.all(np.isfinite(a)):
        e = flip_exposure(a)
        rule = e["rule"]
        if rule == "black-reference":  # FLIP has no range here (it would exit): texval's
            params.update(startExposure=e["start"], stopExposure=e["stop"])
        # otherwise FLIP chooses its own range, the same as flip_exposure's to float32 rounding
    _flip_guard(a, b, dynamic_range, params, rule)
    err, _, used = flip_evaluator.evaluate(
        np.ascontiguousarray(a), np.ascontiguousarray(b), dynamic_range, inputsRGB=False, applyMagma=False, parameters=params
    )
    used = dict(used)
    if dynamic_range == "HDR":
        used["rule"] = rule or "given"
    return np.asarray(err, dtype=np.float64).reshape(ref.shape[:2]), used


def flip_evaluate(reference, test, *, dynamic_range: str = "HDR", ppd: float | None = None,
                  start_exposure: float | None = None, stop_exposure: float | None = None):
    """flip-evaluator on checked inputs: the FLIP map (H, W) and the parameters it used.

    Every texval FLIP goes through here (or :func:`flip_map`, :func:`flip_at`), so that no input
    reaches flip-evaluator on which it ends the process (:func:`_flip_guard` lists them); such an
    input raises ValueError instead. HDR without exposures takes :func:`flip_exposure`'s range
    and reports its ``rule``; given exposures report ``rule: "given"``.

    Parameters
    ----------
    reference, test : array_like, shape (H, W, 3)
        Linear RGB radiance (clipped to [0, 1] for LDR, to [0, inf) for HDR).
    dynamic_range : {"HDR", "LDR"}
    ppd : float, optional
        Pixels per degree, > 0 (FLIP's default 67).
    start_exposure, stop_exposure : float, optional
        HDR: both or neither; finite, start <= stop.

    References
    ----------
    .. [1] flip-evaluator (NVlabs/flip), ``flip_evaluator.evaluate``.
    """
    ref = np.asarray(reference, np.float64)
    tst = np.asarray(test, np.float64)
    extra = {}
    if (start_exposure is None) != (stop_exposure is None):
        raise ValueError("give both start_exposure and stop_exposure, or neither")
    if start_exposure is not None:
        extra = {"startExposure": float(start_exposure), "stopExposure": float(stop_exposure)}
    if ref.ndim != 3 or ref.shape[-1] != 3 or tst.shape != ref.shape:
        raise ValueError(f"reference and test must have the same shape (H, W, 3), got {ref.shape} and {tst.shape}")
    return _flip(ref, tst, dynamic_range, ppd, extra)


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
#: The luminance floor of HDR-FLIP's exposure range: float32's machine epsilon, 2^-23. flip-evaluator
#: 1.7 floors the median luminance at it (a reference more than half black gets the stop exposure
#: log2(x_max / 2^-23) = 24.08); texval floors the maximum luminance at it too, which FLIP does not.
FLIP_LUMINANCE_FLOOR = float(np.finfo(np.float32).eps)
#: ``flip_exposure["rule"]``: which rule set the range. ``"flip"``: FLIP's own (median and maximum
#: luminance above the floor); ``"median-floor"``: FLIP's own, its median floored (half or more of the
#: reference black); ``"black-reference"``: texval's, where FLIP has none (maximum luminance at or below
#: the floor, e.g. an all-black reference: FLIP's start exposure would be infinite or above its stop,
#: and it ends the process); start = stop = log2(x_max / 2^-23), the exposure FLIP gives a black median.
FLIP_EXPOSURE_RULES = ("flip", "median-floor", "black-reference")


def _x_max() -> float:
    t0, t1, t2, t3, t4, t5 = _ACES
    a, b, c = t0 - _FLIP_TARGET * t3, t1 - _FLIP_TARGET * t4, t2 - _FLIP_TARGET * t5
    disc = float(np.sqrt(b * b - 4.0 * a * c))
    return max((-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a))


def flip_exposure(reference) -> dict:
    """HDR-FLIP's exposure range for a reference image and the rule that set it.

    With luminance Y of the linear sRGB reference (negative values clipped
    to 0, as HDR-FLIP's input is), x_max the input at which the ACES fit
    reaches 0.85, the median as the element at n // 2 of the sorted values
    and F = :data:`FLIP_LUMINANCE_FLOOR` (2^-23)::

        start = log2(x_max / max(max Y, F)),  stop = log2(x_max / max(median Y, F))

    FLIP's own rule floors the median only; the floor on the maximum is
    texval's, for references FLIP cannot expose (see
    :data:`FLIP_EXPOSURE_RULES`). start <= stop always.

    Parameters
    ----------
    reference : array_like, shape (H, W, 3)
        Linear RGB radiance, finite, at least one pixel.

    Returns
    -------
    dict
        ``start``, ``stop`` (stops of exposure, float), ``count``
        (``max(2, ceil(stop - start))``, the exposures FLIP evaluates),
        ``rule`` (one of :data:`FLIP_EXPOSURE_RULES`), ``median_luminance``
        and ``max_luminance`` (of the reference, before the floor).

    Raises
    ------
    ValueError
        No pixel, or a value that is not finite in float32.

    References
    ----------
    .. [1] P. Andersson, J. Nilsson, P. Shirley and T. Akenine-Moeller,
           "Visualizing and Communicating Errors in Rendered Images", Ray
           Tracing Gems II, chapter 19, 2021, section 19.4.
    .. [2] flip-evaluator 1.7 (NVlabs/flip): the exposure range it returns,
           median floor included; the tests check these values against it.
    """
    ref = np.clip(np.asarray(reference, dtype=np.float32), np.float32(0.0), None)
    if ref.ndim != 3 or ref.shape[-1] != 3 or ref.shape[0] * ref.shape[1] == 0:
        raise ValueError(f"reference must have shape (H, W, 3) with at least one pixel, got {ref.shape}")
    if not np.all(np.isfinite(ref)):
        raise ValueError("reference must be finite in float32 (no NaN, no infinity, nothing above 3.4e38)")
    y = (ref[..., 0] * np.float32(0.2126) + ref[..., 1] * np.float32(0.7152) + ref[..., 2] * np.float32(0.0722)).ravel()
    if not np.all(np.isfinite(y)):
        raise ValueError("the reference's luminance overflows float32")
    med = float(np.partition(y, y.size // 2)[y.size // 2])
    ymax = float(y.max())
    floor = FLIP_LUMINANCE_FLOOR
    rule = "black-reference" if ymax <= floor else ("median-floor" if med < floor else "flip")
    x_max = _x_max()
    start = float(np.log2(x_max / max(ymax, floor)))
    stop = float(np.log2(x_max / max(med, floor)))
    return {"start": start, "stop": stop, "count": int(max(2.0, np.ceil(stop - start))), "rule": rule,
            "median_luminance": med, "max_luminance": ymax}


def flip_exposure_range(reference) -> tuple[float, float]:
    """HDR-FLIP's start and stop exposures for a reference image: ``(start, stop)`` of :func:`flip_exposure`.

    References
    ----------
    .. [1] P. Andersson et al., 2021, section 19.4 (see :func:`flip_exposure`).
    """
    e = flip_exposure(reference)
    return e["start"], e["stop"]


def flip_at(reference, test, where, *, dynamic_range: str = "LDR", ppd: float | None = None,
            maps: dict | None = None) -> np.ndarray:
    """FLIP values at the pixels ``where``, computed on crops around them only.

    Equals ``flip_map(reference, test, ...)[where]`` (the tests check it):
    each crop keeps :data:`FLIP_CONTEXT_PX` pixels of context, beyond the
    reach of FLIP's filters, and HDR-FLIP is given the exposure range of the
    whole reference (:func:`flip_exposure`), which it would otherwise
    take from the crop. The crops are one box around every pixel of
    ``where`` or, when cheaper, the :data:`FLIP_TILE_PX` tiles that hold
    them: an edge band costs its neighbourhood, not the image.

    ``maps``, when given and ``where`` has a pixel, receives the values as an image:
    ``maps["flip"]`` (H, W), the FLIP value on ``where`` and NaN elsewhere.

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
        e = flip_exposure(ref)
        params = {"startExposure": e["start"], "stopExposure": e["stop"], "rule": e["rule"]}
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
    if maps is not None:
        maps["flip"] = np.where(m, out, np.nan)
    return out[m]


def flip_mean(reference, test, *, mask=None, dynamic_range: str = "LDR", ppd: float | None = None) -> float | None:
    """Mean FLIP error over the mask (see :func:`flip_map` for the modes).

    The FLIP map is computed on the whole images (FLIP filters spatially,
    so pixels next to the mask matter) and averaged over the mask. None for
    an empty mask (FLIP is then not run).

    References
    ----------
    .. [1] P. Andersson et al., "FLIP: A Difference Evaluator for
       Alternating Images", 2020 (see :func:`flip_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    if not m.any():
        return None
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


def delta_e2000_mean(reference, test, *, mask=None) -> float | None:
    """Mean CIEDE2000 difference over the mask (linear sRGB -> XYZ -> Lab, D65); None for an empty mask.

    References
    ----------
    .. [1] G. Sharma, W. Wu and E. N. Dalal, 2005 (see :func:`delta_e2000_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    if not m.any():
        return None
    return float(delta_e2000_map(ref, tst)[m].mean())


#: The smallest side scikit-image's SSIM takes with Wang et al.'s Gaussian window (11 x 11);
#: :func:`ssim_map` pads smaller images to it.
SSIM_MIN_SIDE = 11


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

    h, w = ref.shape[:2]
    if h < SSIM_MIN_SIDE or w < SSIM_MIN_SIDE:  # scikit-image refuses images smaller than its 7 x 7 window
        pad = ((0, max(SSIM_MIN_SIDE - h, 0)), (0, max(SSIM_MIN_SIDE - w, 0)), (0, 0))
        return ssim_map(np.pad(ref, pad, mode="edge"), np.pad(tst, pad, mode="edge"), data_range=data_range)[:h, :w]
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


def ssim(reference, test, *, mask=None, data_range: float = 1.0) -> float | None:
    """Mean SSIM over the mask (1 for identical images; see :func:`ssim_map`); None for an empty mask.

    scikit-image needs images of at least :data:`SSIM_MIN_SIDE` (11) pixels
    a side (the Gaussian window); :func:`ssim_map` edge-pads smaller ones to
    it and scores the original pixels. So a 1 x 1 pair of grey levels a, b
    scores SSIM's value for two constant images,
    ``(2 a b + C1) / (a^2 + b^2 + C1)``, C1 = (0.01 L)^2 (the contrast and
    structure terms are 1).

    References
    ----------
    .. [1] Z. Wang et al., 2004 (see :func:`ssim_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    if not m.any():
        return None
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


def angle_mean(angles) -> float | None:
    """Mean of the finite entries of an angle map (None when none: :data:`NO_ANGLE_REASON`)."""
    a = np.asarray(angles, np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else None


def angle_p95(angles) -> float | None:
    """95th percentile (linear interpolation) of the finite entries (None when none: :data:`NO_ANGLE_REASON`)."""
    a = np.asarray(angles, np.float64)
    a = a[np.isfinite(a)]
    return float(np.percentile(a, 95.0)) if a.size else None


def parallax_stats(angles) -> dict:
    """``{"parallax_error_deg_mean", "parallax_error_deg_p95"}`` of an angle map (contract keys).

    Where no entry is finite both are None, each with its ``*_reason``
    (:data:`NO_ANGLE_REASON`).
    """
    out = {"parallax_error_deg_mean": angle_mean(angles), "parallax_error_deg_p95": angle_p95(angles)}
    return with_reasons(out, NO_ANGLE_REASON)


def with_reasons(values: dict, reason: str) -> dict:
    """``values`` with a ``KEY_reason`` beside every None (a value that cannot be computed, results contract)."""
    out = {}
    for k, v in values.items():
        out[k] = v
        if v is None and not k.endswith("_reason"):
            out[f"{k}_reason"] = reason
    return out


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


#: Why ``flip_mean`` is None on radiance FLIP cannot take (it computes in float32).
FLIP_RANGE_REASON = "the radiance exceeds float32's range (3.4e38), in which FLIP computes"


def image_metrics(reference, test, *, mask=None, flip_dynamic_range: str = IMAGE_FLIP_MODE, maps: dict | None = None) -> dict:
    """The image-error keys of an entry over the mask: ``mae``, ``flip_mean``, ``delta_e2000_mean``, ``ssim``.

    Besides the contract's keys it returns how they were taken:
    ``flip_mode`` (``"HDR"``: HDR-FLIP, :data:`IMAGE_FLIP_MODE`; ``"LDR"``
    when asked), ``flip_exposure`` (HDR: the start and stop exposures and
    their count, from the reference, the tone mapper, and ``rule``: which of
    :data:`FLIP_EXPOSURE_RULES` set the range, ``"black-reference"`` where
    FLIP's own has none) and ``ssim_data_range`` (:func:`ssim_data_range`
    of the reference over the mask, the L of SSIM's constants).

    A key that cannot be computed is None with a ``KEY_reason`` beside it:
    all four over an empty mask (:data:`EMPTY_MASK_REASON`; FLIP is not
    run and there is no ``flip_exposure``), ``flip_mean`` on radiance
    beyond float32 (:data:`FLIP_RANGE_REASON`).

    Parameters
    ----------
    reference, test : array_like, shape (H, W, 3)
        Linear RGB radiance.
    mask : array_like of bool, shape (H, W), optional
    flip_dynamic_range : {"HDR", "LDR"}
    maps : dict, optional
        Where FLIP runs, ``maps["flip"]`` receives the per-pixel FLIP map
        (H, W) that ``flip_mean`` averages over the mask (the same array:
        ``compare --out`` writes it, FLIP is not run again); untouched
        where ``flip_mean`` is None.

    References
    ----------
    .. [1] P. Andersson et al., 2020 and 2021 (see :func:`flip_map`).
    .. [2] Z. Wang et al., 2004 (see :func:`ssim_map`).
    """
    ref, tst, m = _check(reference, test, mask)
    if flip_dynamic_range not in FLIP_DYNAMIC_RANGES:
        raise ValueError(f"dynamic_range must be 'LDR' or 'HDR', got {flip_dynamic_range!r}")
    L = ssim_data_range(ref, mask=m)
    if not m.any():
        out = with_reasons({"mae": None, "flip_mean": None, "delta_e2000_mean": None, "ssim": None}, EMPTY_MASK_REASON)
        return {**out, "flip_mode": flip_dynamic_range, "ssim_data_range": L}
    out = {
        "mae": mae(ref, tst, mask=m),
        "flip_mean": None,
        "delta_e2000_mean": delta_e2000_mean(ref, tst, mask=m),
        "ssim": ssim(ref, tst, mask=m, data_range=L),
        "flip_mode": flip_dynamic_range,
        "ssim_data_range": L,
    }
    f32 = np.finfo(np.float32).max
    if np.abs(ref).max() > f32 or np.abs(tst).max() > f32:
        out["flip_mean_reason"] = FLIP_RANGE_REASON
        return out
    fmap, used = _flip(ref, tst, flip_dynamic_range, None)
    out["flip_mean"] = _masked_mean(fmap, m)
    if maps is not None:
        maps["flip"] = fmap
    if flip_dynamic_range == "HDR":
        out["flip_exposure"] = {"start": float(used["startExposure"]), "stop": float(used["stopExposure"]),
                                "count": int(used["numExposures"]), "tonemapper": str(used["tonemapper"]),
                                "rule": str(used["rule"])}
    return out
