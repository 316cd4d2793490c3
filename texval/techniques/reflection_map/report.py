"""The reflection map's report sections: the sweep report's (from ``reflect.csv``) and the compare report's.

Sweep (:func:`reflection_section`, from ``reflect.csv``, read through its
schema :data:`texval.techniques.reflection_map.rows.REFLECT`, and
``images/reflect_index.json``), per mirror object: reference, raster and
error heatmap side by side for each measured setting; mean absolute error and
parallax error against the probe's offset from the mirror's centre; error
against cube-map resolution; the self-reflection mask (yellow: the reflected
ray hits the mirror itself, which a reflection map cannot show). The HTML is
the templates ``reflect_sweep.html.j2`` and ``reflect_compare.html.j2``.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from texval.kit.html import g as _g
from texval.techniques.reflection_map.rows import REFLECT

METHOD_COLOURS = {"cube": "#1f77b4", "sphere": "#2ca02c", "box": "#d62728"}


def _text(r: dict) -> str:
    """A unit's row as the opened panel names it."""
    return (f"object {r['object']}, {r['method']}, cube {r['cube_resolution']}, probe offset {_g(r['probe_offset'])} m: "
            f"MAE {_g(r['mae'])}, parallax {_g(r['parallax_error_deg_mean'])} deg")


def _plots(obj: int, rs: list[dict], key) -> tuple[list[dict], list[str]]:
    """Error and parallax against the probe's offset, and error against cube resolution, with a note for each missing
    axis (one value: a table, not a plot of one x); each point opens its unit (``key``: row -> unit key)."""
    from texval.reports.plots import figure_png, line_figure, unit_points

    methods = sorted({r["method"] for r in rs})
    offsets = sorted({round(r["probe_offset"], 6) for r in rs})
    cres = sorted({r["cube_resolution"] for r in rs})
    plots, notes = [], []

    def add(label, fig, sel, xk, yk):
        plots.append({"label": label, "png": figure_png(fig),
                      "points": unit_points(fig, [(r[xk], r[yk], key(r), _text(r)) for r in sel if key(r)])})

    if len(offsets) > 1:
        for yk, label in (("mae", "mean absolute error (linear)"), ("parallax_error_deg_mean", "mean parallax error (deg)")):
            series, sel = [], []
            for m in methods:
                here = [r for r in rs if r["method"] == m and r["cube_resolution"] == cres[-1]]
                sel += here
                series.append((m, [r["probe_offset"] for r in here], [r[yk] for r in here], METHOD_COLOURS.get(m)))
            add(label, line_figure(f"{label} vs probe offset, object {obj}", "probe offset from the mirror's centre (m)",
                                   label, series), sel, "probe_offset", yk)
    else:
        notes.append("One probe position only: pass several to --probe (x,y,z;x,y,z) to plot parallax error against probe offset.")
    if len(cres) > 1:
        series, sel = [], []
        for m in methods:
            here = [r for r in rs if r["method"] == m and round(r["probe_offset"], 6) == offsets[0]]
            sel += here
            series.append((m, [r["cube_resolution"] for r in here], [r["mae"] for r in here], METHOD_COLOURS.get(m)))
        add("error vs cube resolution", line_figure(f"error vs cube resolution, object {obj}", "cube-map resolution (texels, log2)",
                                                    "mean absolute error (linear)", series, logx=True, logy=True),
            sel, "cube_resolution", "mae")
    else:
        notes.append("One cube resolution only: pass several to --cube-resolution to plot error against resolution.")
    return plots, notes


def _figures(out_dir: Path, obj: int, rs: list[dict], index: list[dict]) -> tuple[list[dict], dict | None]:
    """The reference | raster | error image of each setting of mirror ``obj`` (with its unit's key), and its
    self-reflection mask."""
    figs, self_img = [], None
    for item in index:
        if int(item["row"]["object"]) != obj:
            continue
        f = out_dir / "images" / item["image"]
        self_img = self_img or item.get("self_image")
        if f.is_file():
            r = item["row"]
            cap = f"{r['method']}, cube {r['cube_resolution']}, probe offset {r['probe_offset']:.3g} m: MAE {r['mae']:.4f}"
            figs.append({"data": f.read_bytes(), "caption": cap, "unit": item.get("key") or ""})
    mask = None
    if self_img and (out_dir / "images" / self_img).is_file():
        n = rs[0]["self_reflection_pixels"]
        mask = {"data": (out_dir / "images" / self_img).read_bytes(),
                "caption": f"self-reflection mask of object {obj}: {n} pixels (yellow) whose reflected ray hits the mirror itself"}
    return figs, mask


#: The fields that tell the units of one reflection sweep apart (its CSV rows' identity).
UNIT_FIELDS = ("object", "method", "cube_resolution", "probe_x", "probe_y", "probe_z")


def _object_part(out_dir: Path, obj: int, rs: list[dict], index: list[dict]) -> dict:
    from texval.reports.viewer import unit_keys

    key = unit_keys(index, UNIT_FIELDS)
    plots, notes = _plots(obj, rs, key)
    rows = [{"cells": [r["method"], r["cube_resolution"], _g(r["probe_offset"]), r["pixels"],
                       f"{_g(r['parallax_error_deg_mean'])} / {_g(r['parallax_error_deg_p95'])}", _g(r["mae"]), _g(r["flip_mean"]),
                       _g(r["delta_e2000_mean"]), r["self_reflection_pixels"], _g(r["self_reflection_mae"]), _g(r["other_mae"]),
                       _g(r["raster_ms"]), _g(r["reference_ms"])], "units": key(r), "text": _text(r)}
            for r in sorted(rs, key=lambda r: (r["method"], r["cube_resolution"], r["probe_offset"]))]
    figs, mask = _figures(out_dir, obj, rs, index)
    return {"object": obj, "plots": plots, "notes": notes, "rows": rows, "figs": figs, "self": mask}


def reflection_section(out_dir: Path) -> str:
    """HTML of the reflection section, or "" when the sweep has no reflect.csv."""
    from texval.reports.render import render

    out_dir = Path(out_dir)
    path = out_dir / REFLECT.file
    if not path.is_file():
        return ""
    rows = REFLECT.read(path)
    index_path = out_dir / "images" / "reflect_index.json"
    index = json.loads(index_path.read_text()) if index_path.is_file() else []
    by_obj = defaultdict(list)
    for r in rows:
        by_obj[r["object"]].append(r)
    return render("reflect_sweep.html.j2",
                  objects=[_object_part(out_dir, obj, rs, index) for obj, rs in sorted(by_obj.items())])


def _fig(path: Path, caption: str, cls: str = "view") -> dict:
    """A figure for the kit's ``figure`` macro: the PNG's bytes, None when it is missing."""
    return {"data": path.read_bytes() if path.is_file() else None, "caption": caption, "cls": cls, "name": path.name}


def compare_section(out: Path, result: dict) -> str:
    """The reflections' section of the ``texval compare`` report: the reflector entries and their images."""
    refl = result.get("reflectors") or []
    if not refl:
        return ""
    from texval.reports.render import render

    rows = []
    for e in refl:
        if e.get("status") != "ok":
            rows.append([e["object"], e.get("method"), f"unsupported: {e.get('reason', '')}"] + [""] * 8)
            continue
        rows.append([e["object"], e["method"], e["pixels"], f"{_g(e['parallax_error_deg_mean'])} / {_g(e['parallax_error_deg_p95'])}",
                     _g(e["mae"]), _g(e["flip_mean"]), _g(e["delta_e2000_mean"]), _g(e.get("ssim")),
                     e["self_reflection_pixels"], _g(e.get("self_reflection_mae")), _g(e.get("other_mae"))])
    objects = []
    for e in refl:
        if e.get("status") == "ok":
            k = e["object"]
            objects.append([
                _fig(out / f"reference_mirror_O{k}.png", f"object {k}: reference (Mitsuba mirror)"),
                _fig(out / f"raster_mirror_O{k}.png", f"object {k}: raster ({e['method']} map)"),
                _fig(out / f"error_mirror_O{k}.png", f"object {k}: |error| over the mirror's pixels"),
                _fig(out / f"self_reflection_O{k}.png", f"object {k}: {e['self_reflection_pixels']} pixels (yellow) reflect the mirror itself"),
            ])
    rs = result.get("reflection_settings") or {}
    from texval.kit.images import RADIANCE_ERROR_LABEL
    from texval.reports.viewer import exr_viewer
    from texval.techniques.reflection_map.evaluate import FLIP_MIRROR_NAME

    viewers = [exr_viewer(f"tv-mirror-O{e['object']}", f"mirror, object {e['object']}, {e['method']} map",
                          [("reference (Mitsuba mirror)", out / f"reference_mirror_O{e['object']}.exr"),
                           (f"raster ({e['method']} map)", out / f"raster_mirror_O{e['object']}.exr")],
                          error_unit=RADIANCE_ERROR_LABEL,
                          flip=(out / FLIP_MIRROR_NAME.format(object=e["object"]), e.get("flip_mean_reason")))
               for e in refl if e.get("status") == "ok"]
    return render("reflect_compare.html.j2", method=rs.get("method"), cube_resolution=rs.get("cube_resolution"),
                  probe=rs.get("probe") or "the mirror's centre", box=rs.get("proxy_box") or "the scene bounds",
                  rows=rows, objects=objects, viewers=viewers)
