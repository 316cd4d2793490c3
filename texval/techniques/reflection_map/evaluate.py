"""Reflection mapping in ``texval compare``: one ``reflectors`` entry per mirror object.

For each mirror object the Mitsuba reference (:func:`texval.reference.mirrors.render_mirror_reference`:
ideal mirrors at the pixel centres, emission plus every light's exact direct
light where the mirror path ends, the true reflected ray, its hit h and
whether it hits the mirror itself) is compared on the pixels both renderers
see as that mirror with the moderngl reflection map of ``--reflection``
(:class:`texval.rasterized.reflections.ReflectionRenderer`, or three.js's
cube-map reflection), whose capture is lit by the scene's lights with shadow
maps of the main view's settings.

Entry keys (results contract): ``object``, ``method``, ``pixels``,
``parallax_error_deg_mean`` / ``_p95`` (angle between the lookup direction
and the true direction from the capture point to h), ``mae`` (mean absolute
linear RGB difference), ``flip_mean``, ``delta_e2000_mean``,
``self_reflection_pixels``; added: ``ssim``, ``flip_mode`` and
``ssim_data_range`` (the same image metrics as the textured techniques:
HDR-FLIP and SSIM with the reference's range, see
:func:`texval.compare.images.image_metrics`), ``self_reflection_mae`` and
``other_mae`` (the error on self-reflecting pixels and on the rest),
``capture``, ``settings`` (the reflection config with ``lighting``: the
lights and shadow-map settings of the capture) and ``timing_ms``.
"""

from __future__ import annotations

import contextlib

import numpy as np

from texval.compare.images import image_metrics, mae, parallax_error_deg, parallax_stats


def reflector_entry(scene, mirror: int, ref, ras, maps: dict | None = None) -> dict:
    """Score one mirror object: reference ``MirrorReference`` against raster ``ReflectionFrame``.

    ``maps``, when given, receives the FLIP map ``flip_mean`` averages (``maps["flip"]``, where FLIP runs:
    :func:`texval.compare.images.image_metrics`); :func:`write_reflection_images` writes it."""
    mask = ref.mirror_mask & ras.mirror_mask
    hit_ok = mask & np.all(np.isfinite(ref.hit), axis=-1)
    angles = parallax_error_deg(ras.lookup_dir, ras.capture, ref.hit, mask=hit_ok)
    no_mirror = "no pixel is this mirror in both the reference and the raster view"
    par = parallax_stats(angles)  # None beside its reason where no angle is defined (strict JSON)
    img = image_metrics(ref.image, ras.image, mask=mask, maps=maps) if mask.any() else {
        "mae": None, "flip_mean": None, "delta_e2000_mean": None, "ssim": None, "flip_mode": None, "ssim_data_range": None,
        **{f"{k}_reason": no_mirror for k in ("mae", "flip_mean", "delta_e2000_mean", "ssim", "flip_mode", "ssim_data_range")}}
    self_px = mask & ref.self_hit
    other = mask & ~ref.self_hit
    return {
        "object": mirror,
        "method": ras.meta["settings"]["method"],
        "pixels": int(mask.sum()),
        **par,
        **img,
        "self_reflection_pixels": int(self_px.sum()),
        "self_reflection_mae": mae(ref.image, ras.image, mask=self_px) if self_px.any() else None,
        **({} if self_px.any() else {"self_reflection_mae_reason": "no pixel of the mirror reflects the mirror itself"}),
        "other_mae": mae(ref.image, ras.image, mask=other) if other.any() else None,
        **({} if other.any() else {"other_mae_reason": "every pixel of the mirror reflects the mirror itself"
                                   if mask.any() else no_mirror}),
        "capture": [float(x) for x in ras.capture],
        "settings": ras.meta["settings"],
        "timing_ms": {
            "reference": round(float(sum(ref.timing_ms.values())), 3),
            "raster": round(float(ras.timing_ms["frame"]), 3),
            "capture": round(float(ras.timing_ms.get("capture", 0.0)), 3),
            "shadow_maps": round(float(ras.timing_ms.get("shadow_maps", 0.0)), 3),
            # what a renderer using the technique pays: its shadow maps, the capture, the sphere map and the main pass
            "technique": round(float(sum(ras.timing_ms.get(k, 0.0) for k in ("shadow_maps", "capture", "sphere_build", "main_pass"))), 3),
        },
    }


def run_reflections(scene, config, *, renderer=None, ctx=None, mirrors=None, shadow=None, maps: dict | None = None):
    """Reference and raster for every mirror object: list of (entry, reference, raster).

    ``renderer`` is a :class:`~texval.rasterized.reflections.ReflectionRenderer`
    (made here on ``ctx``, or a new GL context, when None) or an open
    :class:`~texval.rasterized.threejs.ThreejsRenderer` (three.js's cube-map
    reflection; its ``shadow`` is not used). ``shadow`` is the forward
    renderer's settings of the lights in the capture and the view (the main
    view's). ``maps[k]``, when ``maps`` is given, receives mirror k's FLIP map (:func:`reflector_entry`).
    """
    from texval.reference.mirrors import render_mirror_reference

    mirrors = scene.mirror_objects() if mirrors is None else list(mirrors)
    out = []
    if renderer is not None and hasattr(renderer, "render_reflection"):
        for k in mirrors:
            ref = render_mirror_reference(scene, k)
            ras = renderer.render_reflection(scene, config, k)  # compiles once untimed inside
            out.append((reflector_entry(scene, k, ref, ras, None if maps is None else maps.setdefault(k, {})), ref, ras))
        return out

    def go(r):
        for k in mirrors:
            ref = render_mirror_reference(scene, k)
            r.render(scene, config, k, shadow)  # warm-up: shader compilation stays out of the timing
            ras = r.render(scene, config, k, shadow)
            out.append((reflector_entry(scene, k, ref, ras, None if maps is None else maps.setdefault(k, {})), ref, ras))

    if renderer is not None:
        go(renderer)
        return out
    from texval.rasterized.gl import gl_context
    from texval.rasterized.reflections import ReflectionRenderer

    with contextlib.ExitStack() as stack:
        c = ctx if ctx is not None else stack.enter_context(gl_context())
        r = ReflectionRenderer(c)
        try:
            go(r)
        finally:
            r.release()
    return out


#: The FLIP map ``flip_mean`` averages, per mirror object, in ``compare --out``.
FLIP_MIRROR_NAME = "flip_mirror_O{object}.exr"


def write_reflection_images(out, scene, attrs: dict, items, maps: dict | None = None) -> list:
    """EXR + PNG of reference and raster mirror images, an error heatmap and the self-reflection mask, and the FLIP
    map ``flip_mean`` averaged (:data:`FLIP_MIRROR_NAME`, on the mirror's pixels, NaN elsewhere) where ``maps`` has it
    (:func:`run_reflections`')."""
    from texval.kit.images import (RADIANCE_ERROR_LABEL, error_scale, exposure, heat_rgb8, preview, with_colorbar, write_exr,
                                   write_flip_map, write_png)

    written = []
    for entry, ref, ras in items:
        k = entry["object"]
        ex = exposure(ref.image)
        for tag, img in (("reference", ref.image), ("raster", ras.image)):
            a = {**attrs, "image": f"{tag} view with mirror object {k}, linear radiance", "reflection": entry["settings"]}
            written.append(write_exr(out / f"{tag}_mirror_O{k}.exr", img, a))
            written.append(write_png(out / f"{tag}_mirror_O{k}.png", preview(img, exposure=ex)))
        mask = ref.mirror_mask & ras.mirror_mask
        err = np.where(mask, np.abs(ref.image - ras.image).mean(axis=-1), np.nan)
        vmax = error_scale(err)
        written.append(write_png(out / f"error_mirror_O{k}.png", with_colorbar(heat_rgb8(err, vmax=vmax), vmax, RADIANCE_ERROR_LABEL)))
        selfm = np.zeros(mask.shape + (3,), np.uint8)
        selfm[mask] = (60, 60, 60)
        selfm[mask & ref.self_hit] = (255, 200, 0)
        written.append(write_png(out / f"self_reflection_O{k}.png", selfm))
        flip = (maps or {}).get(k, {}).get("flip")
        if flip is not None and entry.get("flip_mean") is not None:
            written.append(write_flip_map(out / FLIP_MIRROR_NAME.format(object=k), flip, mask, attrs,
                                          f"HDR-FLIP of mirror object {k} over its pixels (its mean: flip_mean)"))
    return written
