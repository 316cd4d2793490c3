"""Light maps in ``texval compare`` and the bench: bake (cached), draw light-mapped, compose with the dynamic frame."""

from __future__ import annotations

import logging

import numpy as np

from texval.techniques.radiance import EDGE_PX, region, shadow_edge_distance

log = logging.getLogger("texval")


def lightmap_test(r, scene, ref, ras, objects, lightmap, frame_ms: float, *, say=None, use_cache: bool = True):
    """Bake ``objects`` (cached) and draw the light-mapped frame.

    Parameters
    ----------
    r : ForwardRenderer
    scene : Scene
    ref : Frame
        Visibility reference (object ids, shadow edges).
    ras : Frame
        The dynamic shadow-mapped frame (its shading is kept for the objects
        that are not light-mapped).
    objects : list of int
    lightmap : LightmapConfig
    frame_ms : float
        Cost of one dynamic shadow-mapped frame (``timing_ms["technique"]``).

    Returns
    -------
    shaded : ndarray (H, W, 3) float32
    region : ndarray (H, W) bool
    extra : dict
        The light-map keys of the entry (with a temporary ``edge_mask``).
    images : dict
    """
    from texval.rasterized.lightmaps import render_lightmapped
    from texval.reference.lightmap import cached_bake

    say = say or (lambda m: log.info(m))
    maps, bakes = {}, []
    for k in objects:
        lm, hit = cached_bake(scene, k, lightmap.resolution, use_cache=use_cache)
        say(f"light map of object {k}: {lm.layout.width}x{lm.layout.height} texels "
            f"({'from cache' if hit else f'baked in {lm.bake_ms / 1e3:.2f} s'})")
        maps[k] = lm.irradiance
        bakes.append(lm)
    render_lightmapped(r, scene, maps, lightmap)  # warm-up (compilation)
    img, lm_mask, lm_ms = render_lightmapped(r, scene, maps, lightmap)
    shaded = np.where(lm_mask[..., None], img, np.nan_to_num(ras.shaded)).astype(np.float32)
    reg = region(ref.object_id, ras.object_id, objects) & lm_mask
    dist = shadow_edge_distance(ref)
    bake_ms = float(sum(b.bake_ms for b in bakes))
    extra = {
        "lightmap_resolution": float(lightmap.resolution),
        "lightmap_filter": lightmap.filter,
        "texel_world": 1.0 / float(lightmap.resolution),
        "texels": [[int(b.layout.width), int(b.layout.height)] for b in bakes],
        "edge_mask": reg & (dist <= EDGE_PX),
        "bake_ms": round(bake_ms, 3),
        "raster_ms": round(float(lm_ms), 3),
        "frame_ms": round(float(frame_ms), 3),
        "bake_frame_ratio": bake_ms / frame_ms if frame_ms > 0 else None,
    }
    if extra["bake_frame_ratio"] is None:
        extra["bake_frame_ratio_reason"] = "the frame took no measurable time"
    return shaded, reg, extra, {"raster": shaded, "irradiance": maps}



def write_lightmap_images(out, result: dict, images: dict) -> list:
    """The baked irradiance of each light-mapped object (EXR and preview)."""
    from texval.kit.images import exposure, preview, write_exr, write_png

    attrs = {"scene": result["scene"], "versions": result["versions"], "settings": result["settings"]}
    files = []
    for k, E in images["irradiance"].items():
        files.append(write_exr(out / f"lightmap_O{k}.exr", E, {**attrs, "image": f"baked irradiance of object {k}, W/m^2, row 0 = v 1"}))
        files.append(write_png(out / f"lightmap_O{k}.png", preview(E, exposure=exposure(E, float64=True))))
    return files
