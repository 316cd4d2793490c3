"""Area-light shadows in ``texval compare``: the reference V*, one warm raster frame per light, the entries and images.

The reference is V* at ``reference_samples`` light samples per pixel with its
standard error, and U*, the light's unshadowed radiance from the same
samples (:func:`texval.reference.render_reference`, unshaded: its shaded
image shows the delta lights only). The raster is
:func:`texval.techniques.area_shadow.passes.render_area`, timed after an
untimed warm-up frame (compilation left out; ``accumulate`` warms up with
one light sample, which compiles the same programs); its U (``shading``)
passes are left out of ``timing_ms``. The entry's radiance keys are
:func:`texval.techniques.area_shadow.metrics.radiance_split`'s.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from texval.techniques.area_shadow.config import AreaShadowConfig
from texval.techniques.area_shadow.metrics import area_metrics, radiance_split, transition_width

def describe(settings, cfg) -> str:
    f = settings.filter
    from texval.techniques.area_shadow.passes import tap_bias_mode

    what = {"pcss": f"PCSS ({cfg.pcss_blocker_taps} blocker / {cfg.pcss_filter_taps} filter taps, {cfg.pcss_pattern})",
            "accumulate": f"the {cfg.accumulate_weights}-weighted average of {cfg.light_samples} maps ({cfg.accumulate_filter})"
            }.get(f, f"a hard map from the centre, filter {f}")
    mode = tap_bias_mode(settings, cfg) if f in ("pcss", "accumulate") else settings.bias_mode
    return f"area lights: {what} at {settings.resolution} texels, bias {settings.bias:g} ({mode})"


def support(session, light, filt):
    """Whether the session's backend does this area light's shadows with ``filt`` (its capabilities against
    :func:`~texval.techniques.area_shadow.config.requirement`), with the reason where not."""
    from texval.techniques.area_shadow.config import requirement

    return session.entry().check(requirement(light.type, filt))


def evaluate(session, lights: list[int], settings=None) -> dict:
    """Reference, raster and metrics of each area light in ``lights``.

    ``settings``: the forward renderer's (default the session's).

    Returns
    -------
    dict
        ``entries`` (the light entries), ``timing_ms``, ``settings`` (per
        light: what the passes used), ``frames`` ({index: (reference light
        frame, raster dict)}) for :func:`write_outputs`.
    """
    from texval.compare.shadow import shadow_metrics

    scene = session.scene
    cfg = session.config(AreaShadowConfig)
    settings = session.raster_settings() if settings is None else settings
    filt = getattr(settings, "filter", None)
    entries, frames, used = [], {}, {}
    ok = []
    for i in lights:
        s = support(session, scene.lights[i], filt)
        if not s:
            entries.append({"index": i, "type": scene.lights[i].type, "status": "unsupported", "reason": s.reason})
        else:
            ok.append(i)
    timing = {}
    if ok:
        session.say(f"reference: V* of {len(ok)} area light(s) at {cfg.reference_samples} samples/pixel, "
                    f"{scene.camera.width}x{scene.camera.height}")
        t0 = time.perf_counter()
        ref = session.reference(lights=ok, shaded=False, options={"reference_samples": cfg.reference_samples})
        session.say(f"reference done in {time.perf_counter() - t0:.2f} s")
        timing["area_reference"] = round(float(ref.timing_ms["visibility"]), 3)
        session.say(describe(settings, cfg))
        renderer = session.renderer()
        from texval.techniques.area_shadow.passes import render_area

        tech = raster = 0.0
        for i in ok:
            warm_cfg = replace(cfg, light_samples=1) if filt == "accumulate" else cfg
            render_area(renderer, scene, i, settings, warm_cfg)  # untimed: compilation
            t0 = time.perf_counter()
            ras = render_area(renderer, scene, i, settings, cfg, shading=True)
            raster += (time.perf_counter() - t0) * 1e3 - ras["shading_ms"]  # U's passes are the measurement's, not the frame's
            tech += ras["timing_ms"]["technique"]
            rl = ref.light(i)
            rec = rl.receivers
            m = area_metrics(rl.visibility, rl.extra["stderr"], rl.extra["batches"], ras["visibility"], rec,
                             smoothing=cfg.penumbra_smoothing, alpha=cfg.significance,
                             samples=int(rl.extra["samples"]))
            v = np.where(np.isnan(ras["visibility"]), 1.0, ras["visibility"])
            half = shadow_metrics(rl.visibility > 0.5, v, mask=rec)  # the V* = 0.5 contour's displacement
            tw = ras["texel_world"][rec]
            tw = tw[np.isfinite(tw)]
            entry = {"index": i, "type": scene.lights[i].type, "status": "ok", "filter": filt, **m,
                     "texel_world": float(np.median(tw)) if tw.size else None,
                     "boundary_error_px": half["boundary_error_px"], "boundary_pixels": half["boundary_pixels"],
                     "reference_samples": int(rl.extra["samples"]), "reference_batches": int(rl.extra["batches"]),
                     "depth_pass_ms": round(float(ras["timing_ms"]["depth"]), 3),
                     "timing_ms": {k: round(float(v_), 3) for k, v_ in ras["timing_ms"].items()}}
            if entry["texel_world"] is None:
                entry["texel_world_reason"] = "no receiver pixel has a finite texel size in the centre's map"
            entry.update(radiance_split(rl.visibility, rl.extra["unshadowed"], rl.extra["unshadowed_stderr"],
                                        ras["visibility"], ras["unshadowed"], rec))
            entry["contact_hardening"] = contact_hardening(renderer, scene, i, settings, cfg, ref, rl, ras)
            entries.append(entry)
            frames[i] = (rl, ras)
            used[str(i)] = ras["settings"]
        timing.update(area_raster=round(raster, 3), area_technique=round(tech, 3))
    entries.sort(key=lambda e: e["index"])
    return {"entries": entries, "timing_ms": timing, "settings": used, "frames": frames}


def contact_hardening(renderer, scene, i, settings, cfg, ref, rl, ras) -> dict:
    """The penumbra's width against the distance from its caster, for V* and V (binned medians).

    The distance is w_r - w_b along the light's normal: the receiver's depth
    w_r minus the mean blocker depth w_b of PCSS's blocker search on the
    centre's map (the method's own pass for ``pcss``, an untimed extra pass
    for the others), over the penumbra pixels where the search found a
    blocker, in :data:`CONTACT_BINS` bins of equal count.
    """
    from texval.techniques.area_shadow.metrics import PENUMBRA_HI, PENUMBRA_LO
    from texval.techniques.area_shadow.passes import render_area

    wb = ras["blocker_depth"]
    if wb is None:
        wb = render_area(renderer, scene, i, settings.with_(filter="pcss", bias_mode="constant"), cfg)["blocker_depth"]
    light = scene.lights[i]
    _, _, z = light.frame()
    # written out, not ``@ z``: BLAS's dot product sums in an order that depends on the array's alignment, so a
    # position read from the cache and one just traced gave depths apart in the last bit
    p = np.nan_to_num(ref.position) - np.asarray(light.position, np.float64)
    wr = p[..., 0] * z[0] + p[..., 1] * z[1] + p[..., 2] * z[2]
    dist = wr - wb
    rec = rl.receivers
    w_ref = transition_width(rl.visibility, rec, cfg.penumbra_smoothing)
    w_ras = transition_width(np.nan_to_num(ras["visibility"], nan=1.0), rec, cfg.penumbra_smoothing)
    sel = rec & (rl.visibility > PENUMBRA_LO) & (rl.visibility < PENUMBRA_HI) & np.isfinite(dist) & (dist > 0) \
        & np.isfinite(w_ref) & np.isfinite(w_ras)
    out = {"distance_m": [], "width_reference_px": [], "width_px": [], "pixels": [], "bins": CONTACT_BINS}
    if sel.sum() < CONTACT_BINS:
        return out
    d, a, b = dist[sel], w_ref[sel], w_ras[sel]
    order = np.argsort(d)
    for part in np.array_split(order, CONTACT_BINS):
        out["distance_m"].append(float(np.median(d[part])))
        out["width_reference_px"].append(float(np.median(a[part])))
        out["width_px"].append(float(np.median(b[part])))
        out["pixels"].append(int(part.size))
    return out


#: Bins (equal pixel counts) of the contact-hardening curve.
CONTACT_BINS = 10


def _signed_rgb8(d, mask, vmax: float):
    from matplotlib import colormaps

    rgb = colormaps["coolwarm"](np.clip((np.nan_to_num(d) / vmax + 1) / 2, 0, 1))[..., :3]
    rgb[~mask] = 0.5
    return (rgb * 255).astype(np.uint8)


def write_outputs(out: Path, scene, result: dict, frames: dict, cfg) -> list[Path]:
    """V* and V (EXR + PNG), L*, L, U* (with its error) and U (EXR, :func:`~texval.techniques.area_shadow.metrics.radiance_parts`),
    the signed difference and the penumbra-width maps (PNG with colour bars), the overlay."""
    from texval.kit.images import error_scale, heat_rgb8, overlay, preview, with_colorbar, write_exr, write_png

    out.mkdir(parents=True, exist_ok=True)
    attrs = {"scene": scene.name, "settings": result["settings"], "versions": result["versions"], "backend": result["backend"]}
    written = []
    for i, (rl, ras) in frames.items():
        rec = rl.receivers
        vref = np.where(rec, rl.visibility, np.nan)
        v = ras["visibility"]
        for tag, img, what in (("reference", vref, "reference V* (light-weighted visible fraction)"),
                               ("raster", v, "raster V"), ("reference_stderr", np.where(rec, rl.extra["stderr"], np.nan),
                                                          "standard error of V*")):
            written.append(write_exr(out / f"area_{tag}_L{i}.exr", np.nan_to_num(img, nan=0.0).astype(np.float32),
                                     {**attrs, "image": f"{what}, light {i}"}))
        from texval.techniques.area_shadow.metrics import radiance_parts

        parts = radiance_parts(rl.visibility, rl.extra["unshadowed"], ras["visibility"], ras["unshadowed"])
        for tag, img, what in (("radiance_reference", parts["reference"], "reference radiance L* = V* U*"),
                               ("radiance_raster", parts["raster"], "raster radiance L = V U"),
                               ("unshadowed_reference", rl.extra["unshadowed"], "reference unshadowed radiance U*"),
                               ("unshadowed_reference_stderr", rl.extra["unshadowed_stderr"], "standard error of U*"),
                               ("unshadowed_raster", np.nan_to_num(ras["unshadowed"], nan=0.0), "raster unshadowed radiance U")):
            img = np.where(rec[..., None], img, 0.0).astype(np.float32)
            written.append(write_exr(out / f"area_{tag}_L{i}.exr", img,
                                     {**attrs, "image": f"{what} of light {i}, W/(m^2 sr), 0 off the receivers"}))
        written.append(write_png(out / f"area_reference_L{i}.png", preview(np.nan_to_num(vref), exposure=1.0)))
        written.append(write_png(out / f"area_raster_L{i}.png", preview(np.nan_to_num(v, nan=1.0), exposure=1.0)))
        d = np.where(rec, np.nan_to_num(v, nan=1.0) - rl.visibility, np.nan)
        dmax = error_scale(np.abs(d))  # the 99th percentile of |V - V*|: one symmetric scale
        written.append(write_png(out / f"area_difference_L{i}.png",
                                 with_colorbar(_signed_rgb8(d, rec, dmax), dmax, "V - V* (blue: darker than the reference)",
                                               vmin=-dmax, cmap="coolwarm")))
        wr = transition_width(rl.visibility, rec, cfg.penumbra_smoothing)
        wv = transition_width(np.nan_to_num(v, nan=1.0), rec, cfg.penumbra_smoothing)
        fin = wr[np.isfinite(wr) & (rl.visibility > 0.02) & (rl.visibility < 0.98)]
        vmax = float(np.percentile(fin, 95)) if fin.size else 1.0
        for tag, wimg in (("reference", wr), ("raster", wv)):
            written.append(write_png(out / f"area_width_{tag}_L{i}.png",
                                     with_colorbar(heat_rgb8(wimg, vmax=vmax), vmax, "10-90 % transition width (px)")))
        entry = next((x for x in result["lights"] if x["index"] == i and x.get("technique") == "area_shadow"
                      and x.get("status") == "ok"), None)
        if entry is not None and (entry.get("contact_hardening") or {}).get("distance_m"):
            from texval.reports.plots import line_png

            ch = entry["contact_hardening"]
            png = line_png(f"light {i}: contact hardening ({entry['filter']})",
                           "distance from the caster along the light's normal, w_r - w_b (m)", "median 10-90 % width (px)",
                           [("reference V*", ch["distance_m"], ch["width_reference_px"], "#444444"),
                            (f"raster V ({entry['filter']})", ch["distance_m"], ch["width_px"], "#d62728")])
            from texval.kit.io import atomic_write

            written.append(atomic_write(out / f"area_contact_L{i}.png", png))
        vv = np.nan_to_num(v, nan=1.0)
        acne = rec & (rl.visibility == 1.0) & (vv < 0.5)
        leak = rec & (rl.visibility == 0.0) & (vv >= 0.5)
        written.append(write_png(out / f"overlay_L{i}.png", overlay(np.where(rec, rl.visibility, 0.0), acne, leak, exposure=1.0)))
    return written
