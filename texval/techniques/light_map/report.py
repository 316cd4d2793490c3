"""The light maps' section of the sweep report, from ``lightmap.csv`` (read through its schema) and the image index.

Error against light-map resolution per filter, the table of units, and the
images of each unit; the HTML is the template ``lightmap_sweep.html.j2``.
"""

from __future__ import annotations

import json
from pathlib import Path

from texval.kit.html import g
from texval.techniques.light_map.rows import LIGHTMAP

FILTER_COLOURS = {"nearest": "#d62728", "bilinear": "#1f77b4"}


#: The fields that tell the units of one light-map sweep apart (its CSV rows' identity).
UNIT_FIELDS = ("lightmap_resolution", "lightmap_filter")


def _text(r: dict) -> str:
    """A unit's row as the opened panel names it."""
    return f"{g(r['lightmap_resolution'])} texels/m, {r['lightmap_filter']}: MAE {g(r['mae'])}, edge MAE {g(r['edge_mae'])}"


def _plots(rows: list[dict], key) -> list[dict]:
    """Error against resolution and against bake cost, per filter (none with one resolution); each point opens its
    unit (``key``: row -> unit key)."""
    from texval.reports.plots import figure_png, line_figure, unit_points

    filters = sorted({r["lightmap_filter"] for r in rows})
    if len({r["lightmap_resolution"] for r in rows}) < 2:
        return []
    out = []

    def add(label, fig, xk, yk):
        out.append({"label": label, "png": figure_png(fig),
                    "points": unit_points(fig, [(r[xk], r[yk], key(r), _text(r)) for r in rows if key(r)])})

    for yk, label in (("mae", "mean absolute error"), ("edge_mae", "error within 3 px of shadow edges")):
        series = [(f, [r["lightmap_resolution"] for r in rows if r["lightmap_filter"] == f],
                   [r[yk] for r in rows if r["lightmap_filter"] == f], FILTER_COLOURS.get(f)) for f in filters]
        add(label, line_figure(f"{label} vs light-map resolution", "texels per metre (log2)", label, series, logx=True, logy=True),
            "lightmap_resolution", yk)
    series = [(f, [r["bake_ms"] for r in rows if r["lightmap_filter"] == f], [r["mae"] for r in rows if r["lightmap_filter"] == f],
               FILTER_COLOURS.get(f)) for f in filters]
    add("error vs bake cost", line_figure("error vs bake cost", "bake (ms)", "mean absolute error", series, logx=False, logy=True),
        "bake_ms", "mae")
    return out


def _figures(out_dir: Path, index: list) -> list[dict]:
    figs = []
    for item in index:
        f = out_dir / "images" / item["image"]
        if f.is_file():
            r = item["row"]
            figs.append({"data": f.read_bytes(), "unit": item.get("key") or "",
                         "caption": f"{r['lightmap_resolution']:g} texels/m, {r['lightmap_filter']}: MAE {r['mae']:.4g}"})
    return figs


def lightmap_section(out_dir: Path) -> str:
    """The sweep report's light-map section from ``lightmap.csv`` ("" when the sweep has none)."""
    from texval.reports.render import render
    from texval.reports.viewer import unit_keys

    out_dir = Path(out_dir)
    path = out_dir / LIGHTMAP.file
    if not path.is_file():
        return ""
    rows = LIGHTMAP.read(path)
    index_path = out_dir / "images" / "lightmap_index.json"
    index = json.loads(index_path.read_text()) if index_path.is_file() else []
    key = unit_keys(index, UNIT_FIELDS)
    table = [{"cells": [g(r["lightmap_resolution"]), r["lightmap_filter"], r["pixels"], g(r["mae"]), g(r["edge_mae"]),
                        g(r["flip_mean"]), g(r["delta_e2000_mean"]), g(r["significant_share"]), r["reference_spp"], g(r["bake_ms"]),
                        g(r["frame_ms"]), g(r["bake_frame_ratio"])], "units": key(r), "text": _text(r)}
             for r in sorted(rows, key=lambda r: (r["lightmap_filter"], r["lightmap_resolution"]))]
    return render("lightmap_sweep.html.j2", rows=table, plots=_plots(rows, key) if rows else [],
                  figs=_figures(out_dir, index) if rows else [])
