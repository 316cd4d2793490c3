"""The area-light section of ``texval compare``'s report.html: the metrics, V*, V, V - V* and the penumbra-width maps.

The HTML is the template ``area_compare.html.j2`` (:mod:`texval.reports.render`).
"""

from __future__ import annotations

from pathlib import Path

from texval.kit.html import g


def _fig(path: Path, caption: str, cls: str = "view") -> dict:
    """A figure for the kit's ``figure`` macro: the PNG's bytes, None when it is missing."""
    return {"data": path.read_bytes() if path.is_file() else None, "caption": caption, "cls": cls, "name": path.name}


def _figures(out: Path, x: dict) -> list[dict]:
    i = x["index"]
    figs = [_fig(out / f"area_reference_L{i}.png", f"light {i}: reference V*"),
            _fig(out / f"area_raster_L{i}.png", f"light {i}: raster V ({x['filter']})"),
            _fig(out / f"area_difference_L{i}.png", f"light {i}: V - V*, MAE {g(x['visibility_mae'])}"),
            _fig(out / f"area_width_reference_L{i}.png", f"light {i}: penumbra width of V* (px)"),
            _fig(out / f"area_width_raster_L{i}.png",
                 f"light {i}: penumbra width of V (px), error {g(x['penumbra_width_error_px'])} px")]
    if (out / f"area_contact_L{i}.png").is_file():
        figs.append(_fig(out / f"area_contact_L{i}.png", f"light {i}: contact hardening, V* and V", cls="wide"))
    return figs


def compare_section(out: Path, result: dict) -> str:
    area = [x for x in result.get("lights", []) if x.get("technique") == "area_shadow" and x.get("status") == "ok"]
    if not area:
        return ""
    from texval.reports.render import render

    rows = [[x["index"], x["type"], x["filter"], g(x["visibility_mae"]), x["penumbra_pixels"],
             g(x["penumbra_width_error_px"]), g(x["penumbra_width_signed_error_px"]), g(x["significant_share"]),
             g(x["acne_rate"]), g(x["leak_rate"]), g(x["reference_noise"]), g(x["timing_ms"]["technique"])]
            for x in area]
    shading = []
    if any(x.get("radiance_mae") is not None for x in area):
        shading = [[x["index"], x["filter"], g(x["radiance_mae"]), g(x["radiance_error_visibility"]),
                    g(x["radiance_error_shading"]), g(x["radiance_shading_noise"]), g(x["radiance_reference_mean"])]
                   for x in area]
    s = result["settings"]
    settings = {k: s.get(k) for k in ("filter", "resolution", "bias", "reference_samples", "penumbra_smoothing", "significance")}
    return render("area_compare.html.j2", s=settings, rows=rows, shading=shading, lights=[_figures(out, x) for x in area],
                  viewers=[_viewer(out, x) for x in area])


def _viewer(out: Path, x: dict):
    """The image viewer of one area light: V* and V (the EXRs; 0 off the receivers) and V - V*."""
    from texval.reports.viewer import exr_viewer

    i = x["index"]
    return exr_viewer(f"tv-area-L{i}", f"area light {i}, {x['filter']}",
                      [("V* (reference)", out / f"area_reference_L{i}.exr"), (f"V ({x['filter']})", out / f"area_raster_L{i}.exr")],
                      kind="unit", error_label="V - V*", error_unit="V - V* (blue: darker than the reference; 0 off the receivers)")
