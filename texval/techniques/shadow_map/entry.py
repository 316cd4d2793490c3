"""The shadow metrics of one light as the results contract's entry, scored on the reference's receivers.

:func:`light_entry` turns a reference frame and a raster frame into the
contract's per-light entry (``receiver_pixels``, ``texel_world``,
``acne_rate``, ``leak_rate``, ``boundary_error_px``, ``status``) with the
generic metrics of :mod:`texval.compare.shadow`, and the fractional keys
of :mod:`texval.techniques.shadow_map.grading`. ``compare``
(:mod:`texval.techniques.shadow_map.evaluate`), ``score`` and ``bench``
call it; the light selection is :mod:`texval.techniques.shadow_map.lights`.
"""

from __future__ import annotations

import logging

import numpy as np

from texval.compare.shadow import shadow_metrics
from texval.results import Frame
from texval.scenes.model import Scene

log = logging.getLogger("texval")


def light_entry(scene: Scene, ref: Frame, ras: Frame, i: int, maps: dict | None = None) -> dict:
    """The contract's per-light entry, scored on the reference's receiver pixels (``maps``: see :func:`graded_keys`)."""
    rl = ref.light(i)
    lt = scene.lights[i]
    try:
        tl = ras.light(i)
    except KeyError:
        tl = None
    entry = {"index": i, "type": lt.type}
    if tl is None or tl.status != "ok":
        entry.update(status="unsupported", reason=tl.reason if tl is not None else "not rendered by this backend")
        return entry
    rec = rl.receivers
    v = tl.visibility
    # pixels the rasterizer does not cover (it saw nothing there) count as lit
    v = np.where(np.isnan(v), 1.0, v)
    m = shadow_metrics(rl.visibility > 0.5, v, mask=rec)
    # an image rendered elsewhere (texval score) has no shadow map of texval's: no texel size, no depth pass
    tw = tl.texel_world[rec] if tl.texel_world is not None else np.zeros(0)
    tw = tw[np.isfinite(tw)]
    entry.update(
        status="ok",
        receiver_pixels=m["receiver_pixels"],
        texel_world=float(np.median(tw)) if tw.size else None,
        acne_rate=m["acne_rate"],
        leak_rate=m["leak_rate"],
        boundary_error_px=m["boundary_error_px"],
        boundary_pixels=m["boundary_pixels"],
        depth_pass_ms=round(float(tl.pass_ms), 3) if tl.pass_ms is not None else None,
    )
    from texval.techniques.shadow_map.grading import NO_MAP_REASON

    if entry["texel_world"] is None:
        entry["texel_world_reason"] = NO_MAP_REASON if tl.texel_world is None else "no receiver pixel has a finite texel size"
    if entry["depth_pass_ms"] is None:
        entry["depth_pass_ms_reason"] = "no depth pass of texval's was timed for this light"
    if "bias_m" in tl.extra:  # threejs: its shadow.bias in metres of light-space depth at the receivers
        b = tl.extra["bias_m"][rec]
        b = b[np.isfinite(b)]
        entry["bias_m_median"] = float(np.median(b)) if b.size else None
        if entry["bias_m_median"] is None:
            entry["bias_m_median_reason"] = "no receiver pixel has a finite bias"
    # the fractional keys (edge_mae, edge_flip, acne_mean, light
    # bleeding) and aliasing_m_p95, see texval.techniques.shadow_map.grading
    from texval.techniques.shadow_map.grading import graded_keys

    entry.update(graded_keys(scene, ref, ras, i, v, maps))  # maps: the FLIP map edge_flip averages, where it runs
    return entry
