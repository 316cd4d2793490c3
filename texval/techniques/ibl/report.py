"""Image-based lighting's section of the ``texval compare`` report: the entries, parts by N.V, images side by side."""

from __future__ import annotations

from pathlib import Path

from texval.kit.html import g as _g

PART_TITLES = (("radiance_mae", "radiance MAE"), ("split_sum_error", "split sum"), ("capture_error", "capture"),
               ("lod_error", "lod"), ("irradiance_error", "irradiance"))


def _fig(path: Path, caption: str, cls: str = "view") -> dict:
    """A figure for the kit's ``figure`` macro: the PNG's bytes, None when it is missing."""
    return {"data": path.read_bytes() if path.is_file() else None, "caption": caption, "cls": cls, "name": path.name}


#: The backends whose own image-based lighting a compare report shows beside texval's (``ibl_{backend}_O{k}``), by title.
PEER_TITLES = {"threejs": "three.js PMREM", "babylon": "Babylon.js HDRFiltering"}


def compare_section(out: Path, result: dict) -> str:
    """HTML of the ``ibl`` entries (one table, one N.V table and the reference | split sum | lobe | error images per receiver)."""
    es = result.get("ibl") or []
    if not es:
        return ""
    from texval.reports.render import render

    # lit scenes: image-based lighting's own reference (ibl_reference.*), else the radiance techniques' shared one
    stem = "ibl_reference" if any(x.get("reference_integrator") for x in es) else "radiance_reference"
    rows, objects = [], []
    backend = result.get("backend")
    for x in es:
        if x.get("status") != "ok":
            rows.append([x["object"], x.get("material"), f"unsupported: {x.get('reason', '')}"] + [""] * 8)
            continue
        rows.append([x["object"], x["material"], _g(x["roughness"]), x["receiver_pixels"], _g(x["reference_noise"]),
                     _g(x["significant_share"]), *(_g(x[k]) for k, _ in PART_TITLES)])
        k = x["object"]
        objects.append({
            "object": k,
            "nv_rows": [[f"{b['nv_min']:g}-{b['nv_max']:g}", b["pixels"], *(_g(b[kk]) for kk, _ in PART_TITLES)]
                        for b in x["by_nv"]],
            "figs": [_fig(out / f"{stem}.png", "reference (Mitsuba)"),
                     *([_fig(out / f"ibl_{backend}_O{k}.png", f"object {k}: {PEER_TITLES[backend]}")] if backend in PEER_TITLES else []),
                     _fig(out / f"ibl_split_O{k}.png", f"object {k}: split sum"),
                     _fig(out / f"ibl_lobe_O{k}.png", f"object {k}: lobe over the capture"),
                     _fig(out / f"ibl_error_O{k}.png", f"object {k}: |{PEER_TITLES.get(backend, 'split sum')} - reference|")],
            "viewer": _viewer(out, k, result.get("backend"), stem),
        })
    head = ["object", "material", "alpha", "pixels", "noise", "significant", *(t for _, t in PART_TITLES)]
    given = (result.get("settings") or {}).get("ibl") or {}  # absent when every receiver is unsupported
    settings = {k: given.get(k, "-") for k in ("ibl", "ibl_samples", "ibl_lod", "irradiance", "method", "cube_resolution")}
    return render("ibl_compare.html.j2", s=settings, head=head, rows=rows,
                  nv_head=["N.V", "pixels", *(t for _, t in PART_TITLES)], objects=objects)


def _viewer(out: Path, k: int, backend: str | None, stem: str = "radiance_reference"):
    """The image viewer of one receiver: the reference, the backend's own image (three.js's or Babylon's peer), the split
    sum and the lobe (HDR), and their errors."""
    from texval.kit.images import RADIANCE_ERROR_LABEL
    from texval.reports.viewer import exr_viewer

    own = out / f"ibl_{backend}_O{k}.exr"
    peer = [(PEER_TITLES[backend], own)] if backend in PEER_TITLES and own.is_file() else []
    return exr_viewer(f"tv-ibl-O{k}", f"image-based lighting, object {k}",
                      [("reference (Mitsuba)", out / f"{stem}.exr"), *peer, ("split sum", out / f"ibl_split_O{k}.exr"),
                       ("lobe over the capture", out / f"ibl_lobe_O{k}.exr")],
                      error_unit=RADIANCE_ERROR_LABEL + f" (every pixel; the split sum and the lobe are 0 off object {k})")


# -- the sweep report (from ibl.csv, ibl_nv.csv and images/ibl_index.json) -----------------------------------------
#: The settings that name a unit besides its receiver, in the order of the report's labels.
SETTING_KEYS = ("backend", "method", "cube_resolution", "probe_offset", "ibl_samples", "ibl_lod", "irradiance", "ibl_filtered")
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")


def _setting(r: dict) -> tuple:
    return tuple(r[k] for k in SETTING_KEYS)


def _label(r: dict) -> str:
    off = f", probe +{r['probe_offset']:.3g} m" if r.get("probe_offset") else ""
    fis = ", filtered" if r["ibl_filtered"] == "on" else ""
    return (f"{r['backend']} {r['method']} {r['cube_resolution']}{off}, N={r['ibl_samples']}, {r['ibl_lod']}, "
            f"{r['irradiance']}{fis}")


def _finest(rows: list[dict]) -> tuple:
    """The most accurate setting swept: the largest cube and sample count (then the first of the others)."""
    return max((_setting(r) for r in rows), key=lambda s: (s[2], s[4]))


def _along(rows: list[dict], axis: str, fixed: tuple) -> list[dict]:
    """The rows that differ from setting ``fixed`` only along ``axis``."""
    i = SETTING_KEYS.index(axis)
    return [r for r in rows if all(v == fixed[j] for j, v in enumerate(_setting(r)) if j != i)]


#: The fields that tell the units of one image-based lighting sweep apart (its CSV rows' identity).
UNIT_FIELDS = ("object", *SETTING_KEYS)


def _text(r: dict) -> str:
    """A unit's row as the opened panel names it."""
    return f"object {r['object']} (alpha {_g(r['roughness'])}), {_label(r)}: radiance MAE {_g(r['radiance_mae'])}"


def _plot(label: str, fig, points) -> dict:
    """A plot of the section: its PNG and its clickable points ``[(x, y, units, text), ...]``."""
    from texval.reports.plots import figure_png, unit_points

    return {"label": label, "png": figure_png(fig), "points": unit_points(fig, [p for p in points if p[2]])}


def _part_plots(rows: list[dict], nv_rows: list[dict], fixed: tuple, key) -> tuple[list[dict], list]:
    """The parts against roughness (receivers) and against N.V (per glossy receiver), at setting ``fixed``; one
    receiver gives a table of its parts instead of a plot of one roughness (the second value)."""
    from texval.reports.plots import line_figure

    at = [r for r in rows if _setting(r) == fixed and r["roughness"] is not None]
    plots, table = [], []
    if len({r["roughness"] for r in at}) > 1:
        series = [(t, [r["roughness"] for r in at], [r[k] for r in at], COLOURS[n]) for n, (k, t) in enumerate(PART_TITLES)]
        fig = line_figure("error parts against the receivers' roughness", "GGX alpha (log2)", "MAE (linear radiance)", series,
                          logx=True)
        plots.append(_plot("parts vs roughness", fig, [(r["roughness"], r[k], key(r), _text(r)) for r in at for k, _ in PART_TITLES]))
    else:
        table = [{"cells": [r["object"], r["material"], _g(r["roughness"]), *(_g(r[k]) for k, _ in PART_TITLES)],
                  "units": key(r), "text": _text(r)} for r in at]
    for obj in sorted({r["object"] for r in at}):
        b = [x for x in nv_rows if x["object"] == obj and _setting(x) == fixed]
        if not b:
            continue
        mid = [(x["nv_min"] + x["nv_max"]) / 2 for x in b]
        series = [(t, mid, [x[k] for x in b], COLOURS[n]) for n, (k, t) in enumerate(PART_TITLES)]
        r = next(r for r in at if r["object"] == obj)
        fig = line_figure(f"error parts against N.V, object {obj} (alpha {r['roughness']:g})", "N.V (bin centre)",
                          "MAE (linear radiance)", series)
        plots.append(_plot(f"parts vs N.V, object {obj}", fig,
                           [(m, x[k], key(r), _text(r)) for m, x in zip(mid, b) for k, _ in PART_TITLES]))
    return plots, table


def _axis_plots(rows: list[dict], fixed: tuple, key) -> list[dict]:
    """Each part against the cube resolution and against the sample count (a curve per receiver), the rest at ``fixed``."""
    from texval.reports.plots import line_figure

    plots = []
    for axis, xlabel in (("cube_resolution", "cube-map resolution (texels, log2)"), ("ibl_samples", "GGX samples (log2)")):
        sel = [r for r in _along(rows, axis, fixed) if r["status"] == "ok"]
        if len({r[axis] for r in sel}) < 2:
            continue
        objs = sorted({r["object"] for r in sel})
        for k, title in PART_TITLES:
            series = [(f"object {o}", [r[axis] for r in sel if r["object"] == o], [r[k] for r in sel if r["object"] == o],
                       COLOURS[n % len(COLOURS)]) for n, o in enumerate(objs)]
            if any(y is not None for _, _, ys, _ in series for y in ys):
                fig = line_figure(f"{title} against {axis}", xlabel, "MAE (linear radiance)", series, logx=True, logy=True)
                plots.append(_plot(f"{title} vs {axis}", fig, [(r[axis], r[k], key(r), _text(r)) for r in sel]))
    return plots


def _front(rows: list[dict], key) -> tuple[dict | None, list[dict]]:
    """Speed against error per setting: the receivers' summed technique time against their pixel-weighted radiance
    MAE (no plot for one setting: its row says it all); a point or a row opens the units of its receivers."""
    from texval.reports.plots import pareto_front, speed_vs_error_figure

    per: dict = {}
    for r in rows:
        if r["status"] == "ok" and r["radiance_mae"] is not None and r["receiver_pixels"]:
            a = per.setdefault(_setting(r), {"ms": 0.0, "err": 0.0, "px": 0, "row": r, "units": []})
            a["ms"] += r["technique_ms"] or 0.0
            a["err"] += r["radiance_mae"] * r["receiver_pixels"]
            a["px"] += r["receiver_pixels"]
            a["units"] += [key(r)] if key(r) else []
    items = [(s, a["err"] / a["px"], a["ms"], a["row"], " ".join(a["units"])) for s, a in per.items()]
    front = pareto_front([x[2] for x in items], [x[1] for x in items])

    def text(x):
        return f"{_label(x[3])}: radiance MAE {_g(x[1])} (pixel-weighted over its receivers), {_g(x[2])} ms"

    plot = None
    if len(items) > 1:
        res = sorted({x[0][2] for x in items})
        groups = [{"label": f"cube {c}", "color": COLOURS[n % len(COLOURS)], "error": [x[1] for x in items if x[0][2] == c],
                   "ms": [x[2] for x in items if x[0][2] == c]} for n, c in enumerate(res)]
        fig = speed_vs_error_figure("split sum: technique time against radiance MAE (all receivers)", "radiance MAE (pixel-weighted)",
                                    groups, [(items[k][1], items[k][2]) for k in front])
        plot = _plot("speed against error", fig, [(x[1], x[2], x[4], text(x)) for x in items])
    table = [{"cells": [_label(x[3]), _g(x[1]), _g(x[2]), "yes" if k in front else ""], "units": x[4], "text": text(x)}
             for k, x in enumerate(items)]
    return plot, table


def sweep_section(out_dir: Path) -> str:
    """The sweep report's image-based lighting section ("" when the sweep has no ibl.csv)."""
    import json

    from texval.reports.render import render
    from texval.reports.viewer import unit_keys
    from texval.techniques.ibl.rows import IBL, IBL_NV

    out_dir = Path(out_dir)
    if not (out_dir / IBL.file).is_file():
        return ""
    rows = IBL.read(out_dir / IBL.file)
    nv_rows = IBL_NV.read(out_dir / IBL_NV.file) if (out_dir / IBL_NV.file).is_file() else []
    index_path = out_dir / "images" / "ibl_index.json"
    index = json.loads(index_path.read_text()) if index_path.is_file() else []
    key = unit_keys(index, UNIT_FIELDS)
    ok = [r for r in rows if r["status"] == "ok"]
    unsupported = [f"object {r['object']} ({r['material']}): {r['reason']}" for r in rows if r["status"] != "ok"]
    if not ok:
        return render("ibl_sweep.html.j2", rows=[], unsupported=sorted(set(unsupported)))
    fixed = _finest(ok)
    front, front_rows = _front(ok, key)
    table = [{"cells": [r["object"], r["material"], _g(r["roughness"]), _label(r), r["receiver_pixels"], _g(r["significant_share"]),
                        *(_g(r[k]) for k, _ in PART_TITLES), _g(r["technique_ms"])], "units": key(r), "text": _text(r)} for r in ok]
    figs = []
    for item in index:
        r = item["row"]
        f = out_dir / "images" / item["image"] if item.get("image") else None
        if f is not None and f.is_file() and _setting(r) == fixed:  # the index's rows hold the CSV's typed values
            figs.append({"data": f.read_bytes(), "unit": item.get("key") or "",
                         "caption": f"object {r['object']} (alpha {_g(r['roughness'])}), {_label(r)}: "
                         f"reference | split sum | lobe | |split sum - reference|, radiance MAE {_g(r['radiance_mae'])}"})
    part_plots, part_table = _part_plots(ok, nv_rows, fixed, key)
    return render("ibl_sweep.html.j2", rows=table, fixed=_label(next(r for r in ok if _setting(r) == fixed)),
                  part_plots=part_plots, part_table=part_table, part_head=["object", "material", "alpha", *(t for _, t in PART_TITLES)],
                  axis_plots=_axis_plots(ok, fixed, key), front=front,
                  front_rows=front_rows, figs=figs, unsupported=sorted(set(unsupported)),
                  head=["object", "material", "alpha", "setting", "pixels", "significant", *(t for _, t in PART_TITLES), "technique ms"])
