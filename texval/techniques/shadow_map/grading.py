"""The fractional shadow keys of a light entry (results contract, Additions).

:func:`graded_keys` adds to each light entry of ``texval compare`` the keys
that read V as a fraction rather than thresholded at 0.5, plus Lloyd's
aliasing factor. Each comes from a metric of :mod:`texval.compare.shadow`
(or :func:`texval.techniques.shadow_map.predict.aliasing_map`):

``aliasing_m_p95``
    The 95th percentile over receiver pixels of m(x) = 1 / (R sigma_min),
    from the raster's fitted map (``LightFrame.extra["light_view"]``);
    None when the backend gives no map projection (pyrender).
``edge_pixels``, ``edge_mae``
    The edge band (receiver pixels within 2 px of a reference boundary,
    where V*_ss is defined) and the mean |V - V*_ss| over it. V*_ss is the
    reference's ``extra["visibility_ss"]`` (None without it).
``edge_flip``
    HDR-FLIP over the band between the light's unshadowed radiance (the
    raster's ``extra["radiance"]``) times V*_ss and the same radiance times
    V. Both images carry the same shading, so only the shadow differs:
    the raster's unshadowed radiance agrees with the reference's to about
    1e-7 (docs/design.md), and using one radiance for both keeps shading
    differences out of a shadow metric. Where V*_ss is undefined the
    pixel-centre V* is used. None without radiance or V*_ss. Beside it
    ``edge_flip_exposure``: the exposure range (``start``, ``stop``,
    ``count``) and the ``rule`` that set it
    (:func:`texval.compare.images.flip_exposure`: ``"median-floor"`` when
    half the reference is black, ``"black-reference"`` when all of it is).
``acne_mean``
    Mean of 1 - V over the pixels ``acne_rate`` counts.
``light_bleeding_mean``, ``light_bleeding_rate``, ``light_bleeding_pixels``
    Over receiver pixels with V* = 0 more than 2 px from a boundary.
``light_bleeding_by_casters``
    The same per depth complexity of the reference's shadow ray (``"1"``:
    one caster, ``"2+"``: overlapping casters), from the reference's
    ``extra["caster_count"]``; None without it.
``cascades``, ``cascade_seam_error_rate``, ...
    Directional lights with cascaded maps: :mod:`texval.techniques.shadow_map.cascade_metrics`
    (``aliasing_m_p95`` is then over each pixel's own cascade).
"""

from __future__ import annotations

import numpy as np

from texval.compare.images import flip_exposure
from texval.compare.shadow import BOUNDARY_MARGIN_PX, acne_mean, boundary_distance, edge_band, edge_flip, edge_mae, light_bleeding


#: Why a light entry has no map-derived value (texel size, m(x)): its visibility was not rendered from a
#: shadow map of texval's (an image scored with ``texval score``, or a backend that reports no light view).
NO_MAP_REASON = "the visibility was not rendered from a shadow map of texval's, so it has no texel footprint"


def _p95(values: np.ndarray):
    values = values[np.isfinite(values)]
    return float(np.percentile(values, 95)) if values.size else None


def aliasing_p95(scene, ref, lv, resolution: int, rec: np.ndarray):
    """95th percentile of Lloyd's m(x) over ``rec`` for the map ``lv`` (None if nothing is finite)."""
    from texval.techniques.shadow_map.predict import aliasing_map
    from texval.conventions import rebase

    pos_rel = rebase(np.where(np.isfinite(ref.position), ref.position, 0.0), scene.camera.position).astype(np.float64)
    m = aliasing_map(lv, pos_rel, ref.object_id, resolution)
    return _p95(m[rec])


def graded_keys(scene, ref, ras, i: int, v: np.ndarray, maps: dict | None = None) -> dict:
    """The keys of the module docstring for light ``i``.

    Parameters
    ----------
    scene : Scene
    ref, ras : Frame
        The reference and the raster frame.
    i : int
        Light index.
    v : ndarray, shape (H, W)
        The raster's V with uncovered pixels set to 1 (as ``light_entry``
        scores them).
    maps : dict, optional
        Receives ``maps["flip"]``, the FLIP map ``edge_flip`` averages
        (:func:`texval.compare.shadow.edge_flip`), where FLIP runs.

    Returns
    -------
    dict
        Plain Python numbers (or None), ready for JSON.
    """
    rl, tl = ref.light(i), ras.light(i)
    rec = rl.receivers
    vref = rl.visibility > 0.5
    dist = boundary_distance(vref, mask=rec, reach=BOUNDARY_MARGIN_PX)  # every key below thresholds at 2 px
    out = {}
    lv = tl.extra.get("light_view")
    res = ras.meta.get("settings", {}).get("resolution")
    out["aliasing_m_p95"] = aliasing_p95(scene, ref, lv, int(res), rec) if (lv is not None and res) else None
    if out["aliasing_m_p95"] is None:
        out["aliasing_m_p95_reason"] = (NO_MAP_REASON if lv is None or not res else
                                        "no receiver pixel has a finite texel footprint in the map")
    ss = rl.extra.get("visibility_ss")
    if ss is not None:
        band = edge_band(vref, mask=rec, boundary_distance=dist) & np.isfinite(ss)
        out["edge_pixels"] = int(band.sum())
        out["edge_mae"] = edge_mae(ss, v, mask=rec, v_ref=vref, boundary_distance=dist)
        rad = tl.extra.get("radiance")
        if rad is not None:
            rad = np.nan_to_num(np.asarray(rad, np.float64))
            v_target = np.where(np.isfinite(ss), ss, vref.astype(np.float64))
            out["edge_flip"] = edge_flip(rad * v_target[..., None], rad * v[..., None], mask=rec, v_ref=vref, boundary_distance=dist,
                                        maps=maps)
            e = flip_exposure(rad * v_target[..., None])  # the range edge_flip's HDR-FLIP used, and the rule that set it
            out["edge_flip_exposure"] = {k: e[k] for k in ("start", "stop", "count", "rule")}
        else:
            out.update(edge_flip=None, edge_flip_reason="the backend returned no unshadowed radiance to weigh the edge band with")
    else:
        why = "the reference has no sub-pixel visibility (V*_ss) for this light: --reference-supersample 0"
        out.update(edge_pixels=None, edge_mae=None, edge_flip=None, edge_pixels_reason=why, edge_mae_reason=why,
                   edge_flip_reason=why)
    out["acne_mean"] = acne_mean(vref, v, mask=rec, boundary_distance=dist)
    cc = rl.extra.get("caster_count")
    lb = light_bleeding(vref, v, mask=rec, caster_count=cc, boundary_distance=dist)
    out["light_bleeding_mean"] = lb["mean"]
    out["light_bleeding_rate"] = lb["rate"]
    out["light_bleeding_pixels"] = lb["pixels"]
    out["light_bleeding_by_casters"] = lb.get("by_casters")
    if out["light_bleeding_by_casters"] is None:
        out["light_bleeding_by_casters_reason"] = "the reference counted no casters for this light"
    if "cascade_views" in tl.extra:
        from texval.techniques.shadow_map.cascade_metrics import cascade_keys

        # per-pixel m(x) of each pixel's own cascade, the cascades list and the seam rates
        out.update(cascade_keys(scene, ref, ras, i, v))
    return out
