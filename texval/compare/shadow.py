"""Shadow metrics: how a rasterizer's shadow factor departs from the reference.

Every function here implements a definition of the results contract,
section "Shadow metrics" (``docs/results-contract.md``), exactly.
They all take images of shape ``(H, W)`` indexed ``[row, column]``:

``v_ref``
    V* in {0, 1}, the reference visibility at each pixel centre (an exact ray
    test toward the light); bool, or a number array holding only 0 and 1.
``v``
    V in [0, 1], the rasterizer's shadow factor for the same pixel
    (1 = lit). Only its comparison with 0.5 matters: V >= 0.5 counts as lit,
    V < 0.5 as shadowed. NaN (and +-inf) are rejected.
``mask``
    The receiver pixels of the light: True where the pixel centre sees a
    diffuse or glossy surface (never emissive or mirror) that faces the
    light (and, for a spot, lies inside its cone).
    The reference decides it, so every backend is scored on the same pixels.
    Pixels outside the mask are ignored everywhere, also as neighbours when
    finding boundary pixels.

Distances are Euclidean, in pixels, between pixel centres.

The rates are NaN-free: a share over an empty set is 0.0, and so is a mean
over an empty set (``edge_mae``, ``edge_flip`` and ``acne_mean`` with no
eligible pixel, the light-bleeding mean with no shadowed pixel away from an
edge): nothing there was measured wrong, and the pixel counts beside them
(``receiver_pixels``, ``boundary_pixels``, ``edge_pixels``,
``light_bleeding_pixels``) say that the set was empty. No edge means no
boundary pixel: every lit receiver is then eligible for acne (its distance
to a boundary is +inf) and ``boundary_error_px`` is 0.0. The docs'
"Degenerate inputs" page (``docs/degenerate-inputs.md``) tables every case.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BOUNDARY_MARGIN_PX",
    "CASTER_CLASSES",
    "LIT_THRESHOLD",
    "THRESHOLD_SETS",
    "acne_mean",
    "acne_rate",
    "boundary_distance",
    "boundary_error_px",
    "boundary_pixels",
    "edge_band",
    "edge_flip",
    "edge_mae",
    "error_masks",
    "leak_rate",
    "light_bleeding",
    "light_bleeding_mean",
    "light_bleeding_rate",
    "metric_sets",
    "shadow_metrics",
    "threshold_rates",
]

#: "within 2 px" of the results contract: the width of the band around the
#: reference shadow boundary, in pixels.
BOUNDARY_MARGIN_PX = 2.0

#: The threshold on V: V >= LIT_THRESHOLD is lit, below it shadowed.
LIT_THRESHOLD = 0.5


# ---------------------------------------------------------------------------
# input checks


def _as_image(name: str, array) -> np.ndarray:
    arr = np.asarray(array)
    if arr.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D array of shape (H, W), got shape {arr.shape}"
        )
    return arr


def _check_same_shape(name: str, arr: np.ndarray, ref_name: str, ref: np.ndarray) -> None:
    if arr.shape != ref.shape:
        raise ValueError(
            f"{name} has shape {arr.shape} but {ref_name} has shape {ref.shape}; "
            "they must be equal"
        )


def _as_binary(name: str, array) -> np.ndarray:
    """A bool image from a bool or 0/1 array; ValueError for anything else."""
    arr = _as_image(name, array)
    if arr.dtype == np.bool_:
        return arr
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise ValueError(f"{name} must be bool or hold only 0 and 1, got dtype {arr.dtype}")
    is_one = arr == 1
    if not np.all(is_one | (arr == 0)):
        raise ValueError(f"{name} must be bool or hold only 0 and 1 (found other values or NaN)")
    return is_one


def _as_factor(name: str, array) -> np.ndarray:
    """A float image of shadow factors; ValueError on NaN or infinity."""
    arr = _as_image(name, array)
    if arr.dtype == np.bool_:
        return arr.astype(np.float64)
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise ValueError(f"{name} must be a real number array, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating):
        if np.isnan(arr).any():
            raise ValueError(f"{name} contains NaN ({int(np.isnan(arr).sum())} pixels)")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} contains infinite values")
    return arr


def _ref_and_mask(v_ref, mask) -> tuple[np.ndarray, np.ndarray]:
    ref = _as_binary("v_ref", v_ref)
    rec = _as_binary("mask", mask)
    _check_same_shape("mask", rec, "v_ref", ref)
    return ref, rec


def _check_margin(margin) -> float:
    margin = float(margin)
    if not np.isfinite(margin) or margin < 0:
        raise ValueError(f"margin must be a finite number >= 0, got {margin}")
    return margin


def _distance_or_compute(
    boundary_distance_img, ref: np.ndarray, rec: np.ndarray, margin: float | None = None
) -> np.ndarray:
    if boundary_distance_img is None:
        return _boundary_distance(_boundary(ref, rec), None if margin is None else _reach(margin))
    dist = _as_image("boundary_distance", boundary_distance_img)
    _check_same_shape("boundary_distance", dist, "v_ref", ref)
    if np.isnan(dist).any():
        raise ValueError("boundary_distance contains NaN")
    return dist


def _share(numerator: int, denominator: int) -> float:
    return float(numerator) / float(denominator) if denominator else 0.0


# ---------------------------------------------------------------------------
# core (validated inputs)


def _boundary(ref: np.ndarray, rec: np.ndarray) -> np.ndarray:
    dark = _shadowed(ref, rec)  # receiver pixels with V* = 0
    near_dark = np.zeros_like(dark)
    near_dark[1:, :] |= dark[:-1, :]
    near_dark[:-1, :] |= dark[1:, :]
    near_dark[:, 1:] |= dark[:, :-1]
    near_dark[:, :-1] |= dark[:, 1:]
    return rec & ref & near_dark


#: Largest ``reach`` (px) that :func:`boundary_distance` serves by shifting the boundary over
#: the integer offsets within it; beyond, or with no reach, it runs scipy's exact transform.
SHIFT_REACH_MAX_PX = 6.0


def _boundary_distance(boundary: np.ndarray, reach: float | None = None) -> np.ndarray:
    if not boundary.any():
        return np.full(boundary.shape, np.inf)
    if reach is not None and reach <= SHIFT_REACH_MAX_PX:
        # exact up to `reach`: every boundary pixel within it lies at one of these integer offsets
        # (pixel centres); a pixel with none gets +inf. Import-free: scipy.ndimage costs ~0.3 s at start-up.
        r = int(np.floor(reach))
        h, w = boundary.shape
        d2 = np.full(boundary.shape, np.inf)
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                q = dy * dy + dx * dx
                if q > reach * reach:
                    continue
                # pixels p with a boundary pixel at p + (dy, dx)
                src = boundary[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)]
                dst = d2[max(-dy, 0):h + min(-dy, 0), max(-dx, 0):w + min(-dx, 0)]
                np.minimum(dst, np.where(src, float(q), np.inf), out=dst)
        return np.sqrt(d2)
    # distance_transform_edt gives, for every non-zero element, the distance
    # to the nearest zero element: make the boundary pixels the zeros.
    from scipy import ndimage  # imported here: scipy.ndimage costs ~0.3 s at start-up

    return ndimage.distance_transform_edt(~boundary)


def _reach(margin: float) -> float | None:
    """The reach a metric with this margin needs (None: the full transform)."""
    return margin if margin <= SHIFT_REACH_MAX_PX else None


def _shadowed(ref, rec):
    """Receivers with V* = 0: leak_rate's set (at any distance from a boundary)."""
    return rec & ~ref


def _sets(ref, rec, boundary, dist, margin) -> dict:
    """The pixel sets of every definition here (see :func:`metric_sets`), from validated V*, mask and distances."""
    near = dist <= margin
    away = dist > margin
    return {
        "acne": rec & ref & away,
        "leak": _shadowed(ref, rec),
        "band_lit": rec & ref & near,
        "band_dark": rec & ~ref & near,
        "band": rec & near,
        "bleed": rec & ~ref & away,
        "boundary": boundary,
    }


def _rates(size, lit) -> dict:
    """acne_rate, leak_rate and boundary_error_px from set sizes and lit counts (see :func:`threshold_rates`)."""
    return {
        "acne_rate": _share(size["acne"] - lit["acne"], size["acne"]),
        "leak_rate": _share(lit["leak"], size["leak"]),
        "boundary_error_px": _share(lit["band_dark"] + size["band_lit"] - lit["band_lit"], size["boundary"]),
    }


def _masks(sets, lit, rec, ref):
    return {
        "acne": sets["acne"] & ~lit,
        "leak": sets["leak"] & lit,
        "acne_all": rec & ref & ~lit,
    }


# ---------------------------------------------------------------------------
# public API

#: The sets of :func:`metric_sets` that :func:`threshold_rates` counts lit pixels in.
THRESHOLD_SETS = ("acne", "leak", "band_lit", "band_dark")


def metric_sets(v_ref, *, mask, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX) -> dict:
    """The pixel sets the shadow metrics count over, from the reference alone: the definitions, once.

    Every metric of this module counts or averages the test's V over one of
    these sets; :func:`threshold_rates` turns the counts of lit pixels in
    them into the contract's rates. A caller that finds V >= 0.5 its own way
    (the sweep counts, for many biases at once, the pixels whose critical
    bias a bias reaches: :class:`texval.techniques.shadow_map.sweep.ThresholdCounter`)
    counts over these sets and calls :func:`threshold_rates`, so its rates
    are these definitions.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    boundary_distance : (H, W) array of float, optional
        :func:`boundary_distance` of the same `v_ref` and `mask`.
    margin : float, optional
        Band half-width in pixels; the contract's value is 2.

    Returns
    -------
    sets : dict of str to (H, W) ndarray of bool
        ``acne``: receivers with V* = 1 more than `margin` from a boundary
        pixel (the pixels :func:`acne_rate` and :func:`acne_mean` count);
        ``leak``: receivers with V* = 0 (:func:`leak_rate`);
        ``band_lit``, ``band_dark``: receivers within `margin` of a boundary
        pixel with V* = 1 and V* = 0 (misclassified there, they make
        :func:`boundary_error_px`'s numerator); ``band``: their union
        (:func:`edge_band`); ``bleed``: receivers with V* = 0 more than
        `margin` from a boundary pixel (:func:`light_bleeding`);
        ``boundary``: :func:`boundary_pixels` (its count is the boundary's
        length).

    Raises
    ------
    ValueError
        As :func:`boundary_pixels`, or a negative `margin`.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``), and Additions.
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    margin = _check_margin(margin)
    boundary = _boundary(ref, rec)
    if boundary_distance is None:
        dist = _boundary_distance(boundary, _reach(margin))
    else:
        dist = _distance_or_compute(boundary_distance, ref, rec, margin)
    return _sets(ref, rec, boundary, dist, margin)


def threshold_rates(sizes: dict, lit: dict) -> dict:
    """``acne_rate``, ``leak_rate`` and ``boundary_error_px`` from counts over the sets of :func:`metric_sets`.

    Parameters
    ----------
    sizes : dict of str to int
        The number of pixels of each set of :data:`THRESHOLD_SETS` and of
        ``boundary``.
    lit : dict of str to int
        The number of pixels of each set of :data:`THRESHOLD_SETS` that the
        test lights (V >= 0.5).

    Returns
    -------
    dict
        ``acne_rate``: the shadowed share of ``acne``; ``leak_rate``: the
        lit share of ``leak``; ``boundary_error_px``: the misclassified
        pixels of the band (lit in ``band_dark``, shadowed in ``band_lit``)
        per boundary pixel. Plain floats; 0.0 over an empty set.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``).
    """
    return _rates({k: int(sizes[k]) for k in THRESHOLD_SETS + ("boundary",)}, {k: int(lit[k]) for k in THRESHOLD_SETS})


def _counts(sets, lit, within=None) -> tuple[dict, dict]:
    """Sizes and lit counts of the threshold sets (and ``boundary``), optionally within a sub-mask."""
    sel = sets if within is None else {k: s & within for k, s in sets.items()}
    sizes = {k: int(np.count_nonzero(sel[k])) for k in THRESHOLD_SETS + ("boundary",)}
    return sizes, {k: int(np.count_nonzero(sel[k] & lit)) for k in THRESHOLD_SETS}


def boundary_pixels(v_ref, *, mask) -> np.ndarray:
    """Reference shadow-boundary pixels: the lit side of each shadow edge.

    A boundary pixel is a receiver pixel with V* = 1 that has a 4-neighbour
    (up, down, left or right) receiver pixel with V* = 0. Pixels outside the
    image and outside `mask` are not neighbours.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.

    Returns
    -------
    boundary : (H, W) ndarray of bool
        True at the boundary pixels. Their count is the boundary's length,
        in pixels.

    Raises
    ------
    ValueError
        If an argument is not 2-D, the shapes differ, or `v_ref` / `mask`
        hold values other than 0 and 1.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``): "Reference boundary pixels".
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    return _boundary(ref, rec)


def boundary_distance(v_ref, *, mask, reach: float | None = None) -> np.ndarray:
    """Euclidean distance from every pixel to the nearest boundary pixel.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    reach : float, optional
        Pixels. When given, distances are exact up to ``reach`` and ``+inf``
        beyond it: enough for every test ``distance <= m`` or
        ``distance > m`` with ``m <= reach``, which is all the metrics ask
        (their margin is 2 px). Up to :data:`SHIFT_REACH_MAX_PX` this shifts
        the boundary over the integer offsets within ``reach``, without
        scipy (whose import costs ~0.3 s of start-up); the tests check it
        against scipy's transform.

    Returns
    -------
    distance : (H, W) ndarray of float64
        Distance in pixels between pixel centres to the nearest pixel of
        :func:`boundary_pixels` (0 on the boundary pixels themselves). It is
        defined for every pixel of the image, receiver or not. When there is
        no boundary pixel it is ``+inf`` everywhere.

    Raises
    ------
    ValueError
        As :func:`boundary_pixels`.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``): "within 2 px" is the
           Euclidean distance to the nearest boundary pixel.
    .. [2] :func:`scipy.ndimage.distance_transform_edt`, the exact Euclidean
           distance transform used here.
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    if reach is not None:
        reach = _check_margin(reach)
    return _boundary_distance(_boundary(ref, rec), reach)


def acne_rate(
    v_ref, v, *, mask, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX
) -> float:
    """Share of lit receiver pixels away from edges that the test shadows.

    The eligible pixels are the receiver pixels with V* = 1 whose distance to
    the nearest reference boundary pixel is more than `margin` (strictly
    greater); the rate is the share of them with V < 0.5 (false
    self-shadowing, "shadow acne").

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit); V < 0.5 counts as shadowed.
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    boundary_distance : (H, W) array of float, optional
        The result of :func:`boundary_distance` for the same `v_ref` and
        `mask`, to avoid computing it again. Not checked against them.
    margin : float, optional
        Band half-width in pixels; the contract's value is 2.

    Returns
    -------
    rate : float
        Dimensionless share in [0, 1]. 0.0 when no pixel is eligible (empty
        mask, no lit receiver pixel, or every lit one within `margin` of a
        boundary).

    Raises
    ------
    ValueError
        If an argument is not 2-D, the shapes differ, `v_ref` / `mask` hold
        values other than 0 and 1, `v` holds NaN or infinity, or `margin` is
        negative.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``): ``acne_rate``.
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _as_factor("v", v)
    _check_same_shape("v", test, "v_ref", ref)
    margin = _check_margin(margin)
    dist = _distance_or_compute(boundary_distance, ref, rec, margin)
    sets = _sets(ref, rec, None, dist, margin)
    return _share(np.count_nonzero(sets["acne"] & (test < LIT_THRESHOLD)), np.count_nonzero(sets["acne"]))


def leak_rate(v_ref, v, *, mask) -> float:
    """Share of shadowed receiver pixels that the test lights.

    Among receiver pixels with V* = 0, the share with V >= 0.5 (light leaking
    into shadow; peter-panning at contacts). Unlike :func:`acne_rate` it
    counts pixels at any distance from the boundary.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit); V >= 0.5 counts as lit.
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.

    Returns
    -------
    rate : float
        Dimensionless share in [0, 1]; 0.0 when no receiver pixel has V* = 0.

    Raises
    ------
    ValueError
        As :func:`acne_rate`.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``): ``leak_rate``.
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _as_factor("v", v)
    _check_same_shape("v", test, "v_ref", ref)
    dark = _shadowed(ref, rec)
    return _share(np.count_nonzero(dark & (test >= LIT_THRESHOLD)), np.count_nonzero(dark))


def boundary_error_px(
    v_ref, v, *, mask, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX
) -> float:
    """Mean displacement of the shadow edge, in pixels.

    The receiver pixels within `margin` (distance <= `margin`) of a reference
    boundary pixel that the test misclassifies (V >= 0.5 where V* = 0, or
    V < 0.5 where V* = 1), divided by the number of boundary pixels.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit), thresholded at 0.5.
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    boundary_distance : (H, W) array of float, optional
        The result of :func:`boundary_distance` for the same `v_ref` and
        `mask`, to avoid computing it again. Not checked against them.
    margin : float, optional
        Band half-width in pixels; the contract's value is 2.

    Returns
    -------
    error : float
        Pixels (misclassified pixels per pixel of boundary length), >= 0.
        0.0 when there is no boundary pixel.

    Raises
    ------
    ValueError
        As :func:`acne_rate`.

    Notes
    -----
    Only the band counts, so the value saturates for large displacements.
    Boundary pixels lie on the lit side of the edge, so with the contract's
    2 px the band holds the boundary row of pixels plus 2 more on the lit side
    (3 lit rows) and 2 on the shadowed side. For a straight axis-aligned edge
    moved by k whole pixels the result is therefore ``min(k, 2)`` when the
    test's lit region grows into the shadow, and ``min(k, 3)`` when its
    shadow grows into the lit region. Misclassified pixels outside the band
    show up in :func:`acne_rate` or :func:`leak_rate` instead.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``): ``boundary_error_px``.
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _as_factor("v", v)
    _check_same_shape("v", test, "v_ref", ref)
    margin = _check_margin(margin)
    boundary = _boundary(ref, rec)
    if boundary_distance is None:
        dist = _boundary_distance(boundary, _reach(margin))
    else:
        dist = _distance_or_compute(boundary_distance, ref, rec, margin)
    sizes, lit = _counts(_sets(ref, rec, boundary, dist, margin), test >= LIT_THRESHOLD)
    return _rates(sizes, lit)["boundary_error_px"]


def shadow_metrics(v_ref, v, *, mask) -> dict:
    """All shadow metrics of one light, with the distance transform done once.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit), thresholded at 0.5.
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.

    Returns
    -------
    metrics : dict
        ``receiver_pixels`` (int, pixels): the number of receiver pixels;
        ``acne_rate`` (float, share), ``leak_rate`` (float, share),
        ``boundary_error_px`` (float, pixels) as the functions of those names
        with the contract's 2 px band; ``boundary_pixels`` (int, pixels): the
        boundary's length. Plain Python numbers, ready for JSON.

    Raises
    ------
    ValueError
        As :func:`acne_rate`.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``).
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _as_factor("v", v)
    _check_same_shape("v", test, "v_ref", ref)
    boundary = _boundary(ref, rec)
    dist = _boundary_distance(boundary, _reach(BOUNDARY_MARGIN_PX))
    sizes, lit = _counts(_sets(ref, rec, boundary, dist, BOUNDARY_MARGIN_PX), test >= LIT_THRESHOLD)
    rates = _rates(sizes, lit)
    return {
        "receiver_pixels": int(np.count_nonzero(rec)),
        "acne_rate": rates["acne_rate"],
        "leak_rate": rates["leak_rate"],
        "boundary_error_px": rates["boundary_error_px"],
        "boundary_pixels": sizes["boundary"],
    }


def error_masks(v_ref, v, *, mask) -> dict:
    """Per-pixel error images for overlays.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit), thresholded at 0.5.
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.

    Returns
    -------
    masks : dict of str to (H, W) ndarray of bool
        ``acne``: receiver pixels with V* = 1 and V < 0.5 more than 2 px from
        the reference boundary (the numerator of ``acne_rate``);
        ``leak``: receiver pixels with V* = 0 and V >= 0.5 (the numerator of
        ``leak_rate``); ``acne_all``: receiver pixels with V* = 1 and V < 0.5
        at any distance.

    Raises
    ------
    ValueError
        As :func:`acne_rate`.

    References
    ----------
    .. [1] texval results contract, version 1, section "Shadow metrics"
           (``docs/results-contract.md``).
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _as_factor("v", v)
    _check_same_shape("v", test, "v_ref", ref)
    boundary = _boundary(ref, rec)
    dist = _boundary_distance(boundary, _reach(BOUNDARY_MARGIN_PX))
    return _masks(_sets(ref, rec, boundary, dist, BOUNDARY_MARGIN_PX), test >= LIT_THRESHOLD, rec, ref)


# ---------------------------------------------------------------------------
# fractional grading (results contract, Additions): filtered shadows as they
# look. These read V as a fraction, not thresholded at 0.5.


#: Depth-complexity classes of :func:`light_bleeding`: the number of casters
#: the reference's shadow ray passes, one or overlapping (two or more).
CASTER_CLASSES = {"1": (1, 1), "2+": (2, None)}


def _fraction_of(name: str, array, shape, ref_name: str = "v_ref") -> np.ndarray:
    arr = _as_factor(name, array)
    if arr.shape != shape:
        raise ValueError(f"{name} has shape {arr.shape} but {ref_name} has shape {shape}; they must be equal")
    return arr.astype(np.float64)


def edge_band(v_ref, *, mask, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX) -> np.ndarray:
    """Receiver pixels within `margin` of a reference shadow boundary: the edge band.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* at the pixel centres (1 = lit).
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    boundary_distance : (H, W) array of float, optional
        :func:`boundary_distance` of the same `v_ref` and `mask`.
    margin : float, optional
        Band half-width in pixels (distance <= margin); the contract's 2.

    Returns
    -------
    band : (H, W) ndarray of bool
        On both sides of the edge: the boundary pixels (the lit side), lit
        pixels up to `margin` away from them and shadowed pixels likewise.

    References
    ----------
    .. [1] texval results contract, Additions: ``edge_mae`` ("over receiver
           pixels within 2 px of a reference shadow boundary").
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    margin = _check_margin(margin)
    dist = _distance_or_compute(boundary_distance, ref, rec, margin)
    return _sets(ref, rec, None, dist, margin)["band"]


def edge_mae(v_ref_ss, v, *, mask, v_ref, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX) -> float:
    """Mean absolute error of the fractional shadow factor at shadow edges.

    ``mean |V - V*_ss|`` over the :func:`edge_band` pixels (receiver pixels
    within `margin` of a boundary of the pixel-centre reference `v_ref`),
    V*_ss being the reference visibility averaged over a K x K sub-pixel
    grid (:mod:`texval.reference.supersample`). Band pixels whose V*_ss is
    NaN (no sub-sample on the receiver) are left out.

    Parameters
    ----------
    v_ref_ss : (H, W) array of float
        V*_ss in [0, 1], NaN where undefined.
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit), used as a fraction.
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    v_ref : (H, W) array of bool or {0, 1}
        Pixel-centre reference V*, which places the boundary.
    boundary_distance : (H, W) array of float, optional
        :func:`boundary_distance` of `v_ref` and `mask`.
    margin : float, optional
        Band half-width, pixels; the contract's value is 2.

    Returns
    -------
    mae : float
        Dimensionless (visibility), in [0, 1]. 0.0 when the band is empty.
        A hard edge at the right place scores the sub-pixel coverage error
        of thresholding (about 1/4 on average along an edge crossing pixels
        at random offsets); a filter that blurs over more than about a
        pixel scores worse again.

    Raises
    ------
    ValueError
        Shapes differ, not 2-D, `v` holds NaN or infinity, `v_ref` / `mask`
        are not binary, or `v_ref_ss` holds values outside [0, 1].

    References
    ----------
    .. [1] texval results contract, Additions: ``edge_mae``.
    .. [2] Reeves, W. T., Salesin, D. H. and Cook, R. L. "Rendering
           antialiased shadows with depth maps", SIGGRAPH 1987 (the
           fractional visibility a filter estimates).
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _fraction_of("v", v, ref.shape)
    ss = np.asarray(v_ref_ss, dtype=np.float64)
    if ss.shape != ref.shape:
        raise ValueError(f"v_ref_ss has shape {ss.shape} but v_ref has shape {ref.shape}; they must be equal")
    fin = np.isfinite(ss)
    if np.any((ss[fin] < 0) | (ss[fin] > 1)):
        raise ValueError("v_ref_ss must lie in [0, 1] (NaN where undefined)")
    band = edge_band(ref, mask=rec, boundary_distance=boundary_distance, margin=margin) & fin
    if not band.any():
        return 0.0
    return float(np.abs(test[band] - ss[band]).mean())


def edge_flip(reference, test, *, mask, v_ref, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX,
              maps: dict | None = None) -> float:
    """Mean HDR-FLIP error of two shaded images over the edge band.

    FLIP is computed around the band only, with the whole image's exposure
    range and enough context that each value is the whole image's
    (:func:`texval.compare.images.flip_at`), and averaged over the
    :func:`edge_band` pixels of `v_ref` and `mask`.

    Parameters
    ----------
    reference, test : (H, W, 3) array of float
        Linear RGB radiance, W/(m^2 sr), finite. texval passes the light's
        unshadowed radiance times V*_ss and times V (the shadow map's
        light entry does, :mod:`texval.techniques.shadow_map.grading`).
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    v_ref : (H, W) array of bool or {0, 1}
        Pixel-centre reference V*, which places the boundary.
    boundary_distance, margin
        As :func:`edge_band`.
    maps : dict, optional
        Receives ``maps["flip"]`` (H, W): the FLIP values this mean is
        taken over, on the band, NaN elsewhere (:func:`texval.compare.images.flip_at`'s
        own values: ``compare --out`` writes them); untouched for an empty band.

    Returns
    -------
    flip : float
        Mean FLIP value in [0, 1] (dimensionless; 0 = indistinguishable).
        0.0 when the band is empty. A reference that is black over half the
        image or more (shadowed receivers, black albedo) gets FLIP's own
        median floor, and an all-black one texval's floor of the maximum
        (:func:`texval.compare.images.flip_exposure`): a light leak into a
        black band is then a large error, never a crash.

    References
    ----------
    .. [1] P. Andersson, J. Nilsson, P. Shirley and T. Akenine-Moeller,
           "Visualizing and Communicating Errors in Rendered Images", Ray
           Tracing Gems II, chapter 19, 2021 (HDR-FLIP).
    .. [2] texval results contract, Additions: ``edge_flip``.
    """
    from texval.compare.images import flip_at

    ref, rec = _ref_and_mask(v_ref, mask)
    a = np.asarray(reference, dtype=np.float64)
    b = np.asarray(test, dtype=np.float64)
    if a.shape != ref.shape + (3,) or b.shape != a.shape:
        raise ValueError(f"reference and test must have shape {ref.shape + (3,)}, got {a.shape} and {b.shape}")
    band = edge_band(ref, mask=rec, boundary_distance=boundary_distance, margin=margin)
    if not band.any():
        return 0.0
    return float(flip_at(a, b, band, dynamic_range="HDR", maps=maps).mean())


def acne_mean(v_ref, v, *, mask, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX) -> float:
    """Mean darkening of lit receivers away from edges: the fractional acne.

    ``mean (1 - V)`` over the pixels :func:`acne_rate` counts: receiver
    pixels with V* = 1 more than `margin` from a reference boundary. A PCF
    kernel that half-shadows a lit plane scores 0.5 here, though V stays
    at 0.5 and :func:`acne_rate` counts nothing.

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit), used as a fraction.
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    boundary_distance : (H, W) array of float, optional
        :func:`boundary_distance` of `v_ref` and `mask`.
    margin : float, optional
        Pixels; the contract's 2.

    Returns
    -------
    mean : float
        Dimensionless, in [0, 1]; 0.0 when no pixel is eligible.

    References
    ----------
    .. [1] texval results contract, Additions: ``acne_mean``.
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _fraction_of("v", v, ref.shape)
    margin = _check_margin(margin)
    dist = _distance_or_compute(boundary_distance, ref, rec, margin)
    eligible = _sets(ref, rec, None, dist, margin)["acne"]
    return float((1.0 - test[eligible]).mean()) if eligible.any() else 0.0


def light_bleeding(v_ref, v, *, mask, caster_count=None, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX) -> dict:
    """Light inside shadows, away from their edges, split by depth complexity.

    The pixels are the receiver pixels with V* = 0 more than `margin` from a
    reference boundary (light inside shadows, not edge displacement). Over
    them, ``mean`` is the mean of V and ``rate`` the share with V >= 0.5.
    With `caster_count` the same two numbers are given per class of
    :data:`CASTER_CLASSES`: pixels whose reference shadow ray passes one
    caster, and two or more (overlapping casters, where the Chebyshev bound
    of variance shadow maps bleeds).

    Parameters
    ----------
    v_ref : (H, W) array of bool or {0, 1}
        Reference visibility V* (1 = lit).
    v : (H, W) array of float
        Test shadow factor V in [0, 1] (1 = lit).
    mask : (H, W) array of bool or {0, 1}
        Receiver pixels.
    caster_count : (H, W) array of int, optional
        Casters along each pixel's reference shadow ray
        (``extra["caster_count"]`` of the reference).
    boundary_distance : (H, W) array of float, optional
        :func:`boundary_distance` of `v_ref` and `mask`.
    margin : float, optional
        Pixels; the contract's 2.

    Returns
    -------
    dict
        ``pixels`` (int), ``mean`` (float, visibility in [0, 1]), ``rate``
        (float, share in [0, 1]); with `caster_count` also ``by_casters``:
        ``{"1": {...}, "2+": {...}}`` with the same three keys. Empty sets
        give 0.0.

    References
    ----------
    .. [1] texval results contract, Additions: ``light_bleeding_mean`` and
           ``light_bleeding_rate``.
    .. [2] Lauritzen, A. and McCool, M. "Layered variance shadow maps",
           Graphics Interface 2008 (light bleeding behind overlapping
           casters).
    """
    ref, rec = _ref_and_mask(v_ref, mask)
    test = _fraction_of("v", v, ref.shape)
    margin = _check_margin(margin)
    dist = _distance_or_compute(boundary_distance, ref, rec, margin)
    inside = _sets(ref, rec, None, dist, margin)["bleed"]

    def stats(sel):
        n = int(np.count_nonzero(sel))
        return {
            "pixels": n,
            "mean": float(test[sel].mean()) if n else 0.0,
            "rate": _share(np.count_nonzero(sel & (test >= LIT_THRESHOLD)), n),
        }

    out = stats(inside)
    if caster_count is not None:
        cc = _as_image("caster_count", caster_count)
        _check_same_shape("caster_count", cc, "v_ref", ref)
        cc = cc.astype(np.int64)
        out["by_casters"] = {
            name: stats(inside & (cc >= lo) & (True if hi is None else cc <= hi)) for name, (lo, hi) in CASTER_CLASSES.items()
        }
    return out


def light_bleeding_mean(v_ref, v, *, mask, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX) -> float:
    """Mean V over receiver pixels with V* = 0 more than `margin` from a boundary (:func:`light_bleeding`'s ``mean``).

    Returns
    -------
    float
        Visibility in [0, 1]; 0.0 over an empty set.

    References
    ----------
    .. [1] texval results contract, Additions: ``light_bleeding_mean``.
    """
    return light_bleeding(v_ref, v, mask=mask, boundary_distance=boundary_distance, margin=margin)["mean"]


def light_bleeding_rate(v_ref, v, *, mask, boundary_distance=None, margin: float = BOUNDARY_MARGIN_PX) -> float:
    """Share with V >= 0.5 of receiver pixels with V* = 0 more than `margin` from a boundary (:func:`light_bleeding`'s ``rate``).

    Returns
    -------
    float
        Share in [0, 1]; 0.0 over an empty set.

    References
    ----------
    .. [1] texval results contract, Additions: ``light_bleeding_rate``.
    """
    return light_bleeding(v_ref, v, mask=mask, boundary_distance=boundary_distance, margin=margin)["rate"]
