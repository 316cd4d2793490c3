"""Report sections of the techniques judged on radiance (specular, opacity and light maps).

:func:`technique_section` is the ``texval compare`` report's section of one
``images`` entry (the page itself is :mod:`texval.run.report`), from the
images :func:`texval.techniques.radiance.write_map_images` wrote: per
technique the reference, the raster, the error heat map (with its colour
bar) and the significant pixels; for opacity maps the shadow with
``--shadow-alpha off`` beside ``on``; for light maps the baked maps.
The light maps' sweep section is :mod:`texval.techniques.light_map.report`.
Images are embedded (data URIs), so a report is one file. Above them, an image
viewer of the float data (:func:`radiance_viewer`): the reference and the
raster radiance under an exposure and a tone map, the error and the FLIP map.
"""

from __future__ import annotations

from pathlib import Path

from texval.kit.html import g as _g

TITLES = {
    "specular_map": "Specular maps",
    "opacity_map": "Opacity maps",
    "lightmap": "Light maps",
}


def _fig(path: Path, caption: str, cls: str = "view") -> dict:
    """A figure for the kit's ``figure`` macro: the PNG's bytes, None when it is missing."""
    return {"data": path.read_bytes() if path.is_file() else None, "caption": caption, "cls": cls, "name": path.name}


def _opacity_parts(out: Path, e: dict) -> dict:
    """The opacity maps' coverage image, and their shadows with ``--shadow-alpha`` off beside on."""
    rows = []
    for label, block in ((e["shadow_alpha"], e["shadows"]), (e["counterpart"]["shadow_alpha"], e["counterpart"]["shadows"])):
        for s in block:
            rows.append(["on" if label else "off", s["light"], s["receiver_pixels"], _g(s["acne_rate"]), _g(s["leak_rate"]),
                         _g(s["boundary_error_px"])])
    figs = []
    for s in e["shadows"]:
        i = s["light"]
        figs.append(_fig(out / f"opacity_shadow_alpha_off_L{i}.png", f"light {i}, shadow-alpha off (the bug)"))
        figs.append(_fig(out / f"opacity_shadow_alpha_on_L{i}.png", f"light {i}, shadow-alpha on (fixed)"))
    return {"coverage": _fig(out / "opacity_coverage.png", "coverage differences (magenta)"), "shadow_rows": rows,
            "shadow_figs": figs}


def technique_section(out: Path, e: dict, result: dict) -> str:
    """The compare report's section of one ``images`` entry."""
    from texval.reports.render import render

    t = e["technique"]
    ok = e.get("status") == "ok"
    ctx = {"t": t, "title": TITLES.get(t, t), "ok": ok, "reason": e.get("reason", ""), "e": e}
    if not ok:
        return render("radiance_compare.html.j2", **ctx)
    ctx["figs"] = [
        _fig(out / "radiance_reference.png", "reference radiance"),
        _fig(out / f"{t}_raster.png", "raster radiance"),
        _fig(out / f"{t}_error.png", f"|error| over the scored pixels (magma, 0 to {_g(e.get('error_scale'))} W/(m² sr))"),
        _fig(out / f"{t}_significant.png", "significant pixels (red) given the reference's noise"),
    ]
    ctx["viewer"] = radiance_viewer(out, t, e, result["backend"])
    if t == "opacity_map":
        ctx.update(_opacity_parts(out, e))
    if t == "lightmap":
        ctx["texels"] = ", ".join(f"{w}x{h}" for w, h in e["texels"])
        ctx["lightmap_figs"] = [_fig(out / f"lightmap_O{k}.png", f"baked irradiance, object {k}") for k in e["objects"]]
    return render("radiance_compare.html.j2", **ctx)


def radiance_viewer(out: Path, t: str, e: dict, backend: str):
    """The viewer of one technique's radiance (:func:`texval.reports.viewer.exr_viewer`): 1 the reference, 2 the
    raster (HDR, ``radiance_reference.exr`` and ``{t}_raster.exr``), 3 the mean |error| of linear RGB (magma, 0 to
    the heat map's ``error_scale``), 4 the HDR-FLIP map ``flip_mean`` averages (``{t}_flip.exr``, 0 to 1; where
    ``flip_mean`` is null the viewer says why)."""
    from texval.kit.images import RADIANCE_ERROR_LABEL
    from texval.reports.viewer import exr_viewer
    from texval.techniques.radiance import FLIP_MAP_NAME

    scale = e.get("error_scale")
    flip = (out / FLIP_MAP_NAME.format(technique=t), e.get("flip_mean_reason"))
    return exr_viewer(f"tv-{t}", f"{TITLES.get(t, t)}, {backend}",
                      [("reference", out / "radiance_reference.exr"), (f"raster ({backend})", out / f"{t}_raster.exr")],
                      error_range=float(scale) if scale else None,
                      error_unit=RADIANCE_ERROR_LABEL + " (every pixel; the PNG greys those not scored)", flip=flip)
