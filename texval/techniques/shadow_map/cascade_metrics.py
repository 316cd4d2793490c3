"""Cascaded shadow maps: per-cascade keys, seam errors and temporal stability (shimmer).

:func:`cascade_keys` gives the light entry's ``cascades`` list, its
``aliasing_m_p95`` over every cascade and ``cascade_seam_error_rate``;
:func:`shimmer_rates` gives ``shimmer_rate`` from two frames, which the
technique renders (:func:`texval.techniques.shadow_map.evaluate.shimmer`).
The definitions (results contract, Additions):

``cascades[k]``
    ``index``; ``near``, ``far``: the cascade's view-depth range (metres
    along the camera's forward axis); ``texel_world``: its map's window / R;
    ``receiver_pixels``: the receivers the raster looked up in cascade k;
    ``acne_rate``, ``leak_rate``, ``boundary_error_px`` as the contract's,
    with the eligible sets and the boundary taken over the whole image (so
    they add up to the light's) and counted over cascade k's receivers;
    ``aliasing_m_p95``: Lloyd's m(x) of cascade k's map over its receivers.
``cascade_seam_error_rate``
    Receiver pixels within 2 px (Euclidean, :data:`SEAM_MARGIN_PX`) of a
    cascade boundary (a receiver pixel with a 4-neighbour receiver in
    another cascade), the share that the raster misclassifies (V >= 0.5
    where V* = 0 or V < 0.5 where V* = 1); beside it
    ``cascade_seam_error_rate_elsewhere`` over the other receivers and
    ``cascade_seam_pixels``.
``shimmer_rate``
    The camera (position and target) moved by 1 cm along its right vector:
    the share of receiver pixels (receivers in both frames) whose
    rasterized lit state (V >= 0.5) changes, and
    ``reference_shimmer_rate`` the same for V*: what the scene itself
    changes (edges move across pixel centres), the floor of any technique.
    ``shimmer_mean`` is the mean |V - V'| over the same pixels, and
    ``shimmer_excess_rate`` the share of pixels whose lit state changes in
    one of the two renderers but not in the other: the temporal error
    proper. A fit whose texel grid is fixed in the world (``stable``) keeps
    shadow edges where the reference has them, but acne stripes are fixed in
    the world too and so move across the pixels with the camera; a ``tight``
    fit translated with the camera keeps its acne stripes on the same pixels
    and moves its edges with the camera instead.
"""

from __future__ import annotations

import numpy as np

from texval.compare.shadow import BOUNDARY_MARGIN_PX, LIT_THRESHOLD, THRESHOLD_SETS, boundary_distance, metric_sets, threshold_rates

#: "within 2 px of a cascade boundary".
SEAM_MARGIN_PX = BOUNDARY_MARGIN_PX
#: The sideways camera step of shimmer_rate, metres.
SHIMMER_STEP_M = 0.01


def _share(n, d):
    return float(n) / float(d) if d else 0.0


def seam_band(cascade_index: np.ndarray, mask: np.ndarray, margin: float = SEAM_MARGIN_PX) -> np.ndarray:
    """Receiver pixels within ``margin`` px of a cascade boundary (see the module docstring)."""
    from scipy import ndimage

    ci = np.where(mask, cascade_index, -1)
    edge = np.zeros(ci.shape, bool)
    for a, b in (((slice(1, None), slice(None)), (slice(None, -1), slice(None))),
                 ((slice(None), slice(1, None)), (slice(None), slice(None, -1)))):
        diff = (ci[a] != ci[b]) & (ci[a] >= 0) & (ci[b] >= 0)
        edge[a] |= diff
        edge[b] |= diff
    if not edge.any():
        return np.zeros(ci.shape, bool)
    return mask & (ndimage.distance_transform_edt(~edge) <= margin)


def cascade_keys(scene, ref, ras, i: int, v: np.ndarray) -> dict:
    """``cascades``, ``aliasing_m_p95`` and the seam keys of light ``i`` (a raster frame with ``extra["cascade_views"]``)."""
    from texval.techniques.shadow_map.predict import aliasing_map
    from texval.conventions import rebase

    rl, tl = ref.light(i), ras.light(i)
    rec = rl.receivers
    vref = rl.visibility > 0.5
    ci = np.asarray(tl.extra["cascade_index"]).astype(np.int64)
    views = tl.extra["cascade_views"]
    splits = tl.extra["cascade_splits"]
    R = int(ras.meta["settings"]["resolution"])
    dist = boundary_distance(vref, mask=rec, reach=BOUNDARY_MARGIN_PX)
    sets = metric_sets(vref, mask=rec, boundary_distance=dist)  # the light's sets, counted per cascade
    lit = v >= LIT_THRESHOLD
    wrong = rec & (lit != vref)
    pos_rel = rebase(np.where(np.isfinite(ref.position), ref.position, 0.0), scene.camera.position).astype(np.float64)
    alias_all = np.full(rec.shape, np.nan)
    entries = []
    for k, lv in enumerate(views):
        in_k = rec & (ci == k)
        mk = aliasing_map(lv, pos_rel, np.where(ci == k, ref.object_id, -1), R)
        alias_all[in_k] = mk[in_k]
        a = mk[in_k]
        a = a[np.isfinite(a)]
        sizes = {name: np.count_nonzero(s & in_k) for name, s in sets.items()}
        rates = threshold_rates(sizes, {name: np.count_nonzero(sets[name] & in_k & lit) for name in THRESHOLD_SETS})
        entries.append({
            "index": k,
            "near": float(splits[k]),
            "far": float(splits[k + 1]),
            "texel_world": float(lv.window / R),
            "receiver_pixels": int(in_k.sum()),
            "acne_rate": rates["acne_rate"],
            "leak_rate": rates["leak_rate"],
            "boundary_error_px": rates["boundary_error_px"],
            "aliasing_m_p95": float(np.percentile(a, 95)) if a.size else None,
        })
    seam = seam_band(ci, rec)
    rest = rec & ~seam
    a = alias_all[rec]
    a = a[np.isfinite(a)]
    return {
        "aliasing_m_p95": float(np.percentile(a, 95)) if a.size else None,
        "cascades": entries,
        "cascade_seam_pixels": int(seam.sum()),
        "cascade_seam_error_rate": _share(np.count_nonzero(wrong & seam), np.count_nonzero(seam)),
        "cascade_seam_error_rate_elsewhere": _share(np.count_nonzero(wrong & rest), np.count_nonzero(rest)),
    }


def shimmer_rates(v_ref, v_ref_moved, v, v_moved, *, mask, step: float = SHIMMER_STEP_M) -> dict:
    """The shimmer keys (module docstring) of two frames, the second with the camera moved ``step`` sideways.

    Parameters
    ----------
    v_ref, v_ref_moved : (H, W) array of bool or {0, 1}
        The reference's V* in the two frames (1 = lit; a number array is thresholded at 0.5).
    v, v_moved : (H, W) array of float
        The raster's V in the two frames; NaN (nothing seen) counts as lit.
    mask : (H, W) array of bool
        The receiver pixels of both frames.
    step : float
        The camera's step, metres (echoed as ``shimmer_step_m``).

    Returns
    -------
    dict
        ``shimmer_rate``, ``shimmer_mean``, ``reference_shimmer_rate``,
        ``shimmer_excess_rate`` (shares, and a mean of |V - V'|, 0.0 over no
        pixel), ``shimmer_pixels`` and ``shimmer_step_m``. The frames are
        rendered by the technique (:func:`texval.techniques.shadow_map.evaluate.shimmer`).
    """
    rec = np.asarray(mask, bool)
    v1 = np.nan_to_num(v, nan=1.0)
    v2 = np.nan_to_num(v_moved, nan=1.0)
    r1, r2 = np.asarray(v_ref) > 0.5, np.asarray(v_ref_moved) > 0.5
    n = int(rec.sum())
    return {
        "shimmer_rate": _share(np.count_nonzero(rec & ((v1 >= LIT_THRESHOLD) != (v2 >= LIT_THRESHOLD))), n),
        "shimmer_mean": float(np.abs(v1 - v2)[rec].mean()) if n else 0.0,
        "reference_shimmer_rate": _share(np.count_nonzero(rec & (r1 != r2)), n),
        "shimmer_excess_rate": _share(np.count_nonzero(rec & (((v1 >= LIT_THRESHOLD) != (v2 >= LIT_THRESHOLD)) != (r1 != r2))), n),
        "shimmer_pixels": n,
        "shimmer_step_m": step,
    }
