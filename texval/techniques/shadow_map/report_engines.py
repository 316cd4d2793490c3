"""Report sections of the shadow techniques engines ship: filters graded as they look, bias modes, cascades, moment maps.

:func:`engine_sections` adds to the sweep's ``report.html`` (after the
per-light sections of :mod:`.report`), from the rows of ``sweep.csv``, the
summary entries and the image index:

Filtered edges per filter and resolution
    At each map's best bias (least acne + leak, :func:`best`): ``edge_mae``
    (mean |V - V*_ss| in the edge band: the fractional error a viewer sees,
    which both a staircase and a blur wider than the true penumbra raise)
    beside ``boundary_error_px`` (where the thresholded edge lies: the
    staircase alone) and ``acne_mean``. A filter whose ``edge_mae`` rises
    while its boundary error falls blurs more than it fixes.
Bias modes side by side
    Acne and leak rates against bias, one curve pair per mode and
    resolution, and each mode's critical bias (the smallest swept bias with
    ``acne_rate`` <= 0.001) beside the summary's predicted one (or why there
    is none), with its leak and ``acne_mean`` there.
Cascades
    Per cascade setting at its best bias: m(x) p95, acne, leak, boundary
    error, and the seam keys' images: the cascade-index image and the m(x)
    map of each setting (the unit images of kind ``cascades`` and
    ``aliasing``); the error against the split scheme is the same table
    sorted by split; shimmer (tight against stable) where the summary
    entries carry it.
Light bleeding
    ``light_bleeding_mean`` and ``_rate`` per filter setting and
    resolution at the best bias, and the same split by depth complexity
    (the ``_casters_1`` and ``_casters_2plus`` columns).

:func:`compare_engine_section` adds to the ``texval compare`` report, per
light, the fractional keys, light bleeding by depth complexity, the
cascades table with the seam rates, the cascade-index image and shimmer.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from texval.techniques.shadow_map.predict import ACNE_TARGET
from texval.kit.html import g, is_num

#: The settings that name a map besides backend, light and resolution (the CSV's columns).
MAP_KEYS = ("slope_bias", "normal_offset", "filter", "depth_format", "bias_mode", "cascades", "split", "cascade_fit",
            "cascade_blend", "cascade_bias", "filter_radius", "light_bleeding_reduction")
MOMENT_FILTERS = ("vsm", "evsm", "msm")


def _map(r: dict) -> tuple:
    return tuple(r.get(k) for k in MAP_KEYS)


def label(r: dict, *, bias_mode: bool = True) -> str:
    """A short name of a row's map without its resolution: filter, and the further settings that are not defaults."""
    parts = [str(r.get("filter"))]
    if r.get("filter") in MOMENT_FILTERS and is_num(r.get("filter_radius")):
        parts.append(f"R{g(r['filter_radius'])}")
        if is_num(r.get("light_bleeding_reduction")) and r["light_bleeding_reduction"]:
            parts.append(f"A{g(r['light_bleeding_reduction'])}")
    if bias_mode and r.get("bias_mode") not in (None, "constant"):
        parts.append(str(r["bias_mode"]))
    if is_num(r.get("cascades")) and r["cascades"] > 1:
        parts.append(cascade_label(r))
    for k, name in (("slope_bias", "slope"), ("normal_offset", "offset")):
        if is_num(r.get(k)) and r[k]:
            parts.append(f"{name} {g(r[k])}")
    return " ".join(parts)


def cascade_label(r: dict) -> str:
    s = f"{int(r['cascades'])} cascades {r.get('split')} {r.get('cascade_fit')}"
    if is_num(r.get("cascade_blend")) and r["cascade_blend"]:
        s += f" blend {g(r['cascade_blend'])}"
    if r.get("cascade_bias") not in (None, "scaled"):
        s += f" {r['cascade_bias']} bias"
    return s


def groups(rows) -> dict:
    """Numeric-bias rows by (backend, light, resolution, map)."""
    out = defaultdict(list)
    for r in rows:
        if is_num(r.get("bias")) and is_num(r.get("acne_rate")) and is_num(r.get("leak_rate")):
            out[(r["backend"], r["light"], r["resolution"], _map(r))].append(r)
    return out


def best(rs: list[dict]) -> dict:
    """The row with the least acne + leak rate (the smaller bias on a tie), as the summary's best setting."""
    return min(rs, key=lambda r: (r["acne_rate"] + r["leak_rate"], r["bias"]))


def critical(rs: list[dict]) -> dict | None:
    """The row of the smallest bias with ``acne_rate`` <= the acne target (None if none)."""
    return next((r for r in sorted(rs, key=lambda r: r["bias"]) if r["acne_rate"] <= ACNE_TARGET), None)


def engine_sections(rows: list[dict], entries: list[dict], images, plots) -> str:
    """The sweep report's sections of the engines' techniques (module docstring); empty when the sweep varies none of it."""
    gs = groups(rows)
    if not gs:
        return ""
    ctx = {"filters": _filters(gs, plots), "modes": _bias_modes(gs, entries, plots),
           "cascades": _cascades(gs, entries, images, plots), "bleeding": _bleeding(gs)}
    if not any(ctx.values()):
        return ""
    from texval.reports.render import render

    return render("engines_sweep.html.j2", acne_target=ACNE_TARGET, **ctx)


def _plot(png: bytes, alt: str) -> dict:
    return {"png": png, "alt": alt}


def _filters(gs, plots) -> list[dict]:
    """Per light: each filter's edge_mae, boundary error and acne_mean at its best bias, per resolution."""
    if not any(is_num(r.get("edge_mae")) for rs in gs.values() for r in rs):
        return []
    by_light = defaultdict(dict)
    for (backend, light, res, _), rs in gs.items():
        b = best(rs)
        by_light[(backend, light)].setdefault(label(b), {})[res] = b
    out = []
    for (backend, light), per in sorted(by_light.items(), key=lambda kv: (kv[0][1], str(kv[0][0]))):
        resolutions = sorted({res for d in per.values() for res in d})
        head = ["filter", *[f"R={r}: edge_mae / boundary px / acne_mean" for r in resolutions]]
        trs = []
        for name, d in sorted(per.items()):
            cells = ["—" if d.get(res) is None else f"{g(d[res].get('edge_mae'))} / {g(d[res].get('boundary_error_px'))} / "
                     f"{g(d[res].get('acne_mean'))} (bias {g(d[res]['bias'])})" for res in resolutions]
            trs.append([name, *cells])
        figs = []
        if len(resolutions) > 1:
            for key, what, axis in (("edge_mae", "edge_mae", "edge_mae"), ("boundary_error_px", "boundary error", "boundary error (px)")):
                series = [(n, list(d), [d[r].get(key) for r in d], None) for n, d in sorted(per.items())]
                figs.append(_plot(plots.line_png(f"{what} at the best bias, light {light}", "resolution (texels)", axis, series,
                                                 logx=True), f"{what} against resolution"))
        out.append({"light": light, "backend": backend, "head": head, "rows": trs, "plots": figs})
    return out


def _bias_modes(gs, entries, plots) -> dict | None:
    """Each bias mode's rates against bias, and its critical bias beside the predicted one, per map."""
    modes = sorted({r.get("bias_mode") for rs in gs.values() for r in rs if r.get("bias_mode")})
    if len(modes) < 2:
        return None
    pred = {(x.get("backend"), x.get("light"), x.get("resolution"), _map(x)): x for x in entries}
    per = defaultdict(lambda: defaultdict(list))  # (backend, light, resolution) -> mode label -> rows
    for (backend, light, res, _), rs in gs.items():
        per[(backend, light, res)][label(rs[0], bias_mode=False) + " · " + str(rs[0].get("bias_mode"))] += rs
    trs, figs = [], []
    for key in sorted(per, key=lambda k: (k[1], str(k[0]), k[2])):
        backend, light, res = key
        series = []
        for name, rs in sorted(per[key].items()):
            rs = sorted(rs, key=lambda r: r["bias"])
            xs = [r["bias"] for r in rs if r["bias"] > 0]
            series.append((f"{name}: acne", xs, [r["acne_rate"] for r in rs if r["bias"] > 0], None))
            series.append((f"{name}: leak", xs, [r["leak_rate"] for r in rs if r["bias"] > 0], None))
            c = critical(rs)
            x = pred.get((backend, light, res, _map(rs[0]))) or {}
            why = str(x.get("prediction") or "")
            p = (g(x["predicted_critical_bias"], "m") if is_num(x.get("predicted_critical_bias"))
                 else (why if why.startswith("not predicted") else "—"))
            trs.append([light, backend, res, name, g(c["bias"], "m") if c else "none on the axis", p,
                        g(c["leak_rate"]) if c else "—", g(c.get("acne_mean")) if c else "—"])
        figs.append(_plot(plots.line_png(f"light {light} {backend} R={res}: rates against bias per mode", "bias (m)", "rate",
                                         series, logx=True), f"rates against bias per mode, R={res}"))
    return {"plots": figs, "rows": trs}


def _cascades(gs, entries, images, plots) -> dict | None:
    """The cascade settings at their best bias beside the single maps, against the split, shimmer and their images."""
    casc = {k: rs for k, rs in gs.items() if is_num(rs[0].get("cascades")) and rs[0]["cascades"] > 1}
    if not casc:
        return None
    singles = {k: rs for k, rs in gs.items() if k not in casc and rs[0].get("light_type") == "directional"}
    trs = []
    for k, rs in sorted({**casc, **singles}.items(), key=lambda kv: (kv[0][1], str(kv[0][0]), str(kv[1][0].get("split")),
                                                                    str(kv[1][0].get("cascade_fit")), kv[0][2])):
        b = best(rs)
        c = critical(rs)
        trs.append([k[1], k[0], label(b), k[2], g(b.get("aliasing_m_p95")), g(b["acne_rate"]), g(b["leak_rate"]),
                    g(b.get("boundary_error_px")), g(b["bias"], "m"), g(c["bias"], "m") if c else "none"])
    shim = [x for x in entries if isinstance(x.get("shimmer"), dict)]
    srows = [[x["light"], x["backend"], label(x), x["resolution"], g(x["shimmer"].get("bias"), "m"),
              g(x["shimmer"].get("shimmer_rate")), g(x["shimmer"].get("reference_shimmer_rate")),
              g(x["shimmer"].get("shimmer_excess_rate"))]
             for x in sorted(shim, key=lambda x: (x["light"], str(x.get("cascade_fit")), str(x.get("split"))))]
    figs = []
    for kind, what in (("cascades", "cascade index"), ("aliasing", "m(x)")):
        for i, x in images.select(kind=kind):
            if is_num(x.get("cascades")) and x["cascades"] > 1:
                figs.append(images.figure(i, f"{what}: R={x.get('resolution')} {cascade_label(x)}"))
    return {"rows": trs, "plots": _split_plots(casc, plots), "shimmer": srows, "figs": figs}
def split_l(split: str):
    """Zhang's L of a split scheme: uniform 0, log 1, practical:L (None if unknown)."""
    if split == "uniform":
        return 0.0
    if split == "log":
        return 1.0
    if isinstance(split, str) and split.startswith("practical:"):
        try:
            return float(split.split(":", 1)[1])
        except ValueError:
            return None
    return None


def _split_plots(casc, plots) -> list[dict]:
    """m(x) p95 and the leak rate at the best bias against Zhang's L (uniform = 0, log = 1), one curve per other setting."""
    curves = defaultdict(list)
    for (backend, light, res, _), rs in casc.items():
        b = best(rs)
        lam = split_l(b.get("split"))
        if lam is not None:
            curves[(light, backend, int(b["cascades"]), res, b.get("cascade_fit"))].append((lam, b))
    curves = {k: sorted(v, key=lambda t: t[0]) for k, v in curves.items() if len(v) > 1}
    if not curves:
        return []
    lights = len({k[:2] for k in curves}) > 1

    def name(k):  # short: the legend sits beside the plot
        return (f"L{k[0]} " if lights else "") + f"{k[4]} {k[2]}x{k[3]}"

    curves = {name(k): v for k, v in curves.items()}
    out = []
    for key, what, label_ in (("aliasing_m_p95", "m(x) p95", "m(x) p95"), ("leak_rate", "leak rate", "leak rate"),
                              ("boundary_error_px", "boundary error", "boundary error (px)")):
        series = [(k, [lam for lam, _ in v], [b.get(key) for _, b in v], None) for k, v in sorted(curves.items())]
        out.append(_plot(plots.line_png(f"{what} at the best bias against the split's L", "L (0 uniform, 1 log)", label_, series),
                         f"{what} against split L"))
    return out


def _bleeding(gs) -> list[list]:
    """The moment maps' light bleeding at their best bias, beside the other filters of the same light."""
    moment = {k: rs for k, rs in gs.items() if rs[0].get("filter") in MOMENT_FILTERS}
    if not moment:
        return []
    lights = {(k[0], k[1]) for k in moment}
    trs = []
    for k, rs in sorted(gs.items(), key=lambda kv: (kv[0][1], str(kv[0][0]), label(kv[1][0]), kv[0][2])):
        if (k[0], k[1]) not in lights:
            continue
        b = best(rs)
        trs.append([k[1], k[0], label(b), k[2], g(b.get("light_bleeding_mean")), g(b.get("light_bleeding_rate")),
                    f"{g(b.get('light_bleeding_mean_casters_1'))} / {g(b.get('light_bleeding_rate_casters_1'))}",
                    f"{g(b.get('light_bleeding_mean_casters_2plus'))} / {g(b.get('light_bleeding_rate_casters_2plus'))}",
                    g(b.get("edge_mae")), g(b["bias"], "m"), g(b.get("technique_ms"), "ms")])
    return trs


# -- texval compare -------------------------------------------------------------------

def _compare_light(out: Path, x: dict) -> dict:
    """One light's cascades table and image, and its shimmer, for the compare report."""
    cascades = [[c["index"], f"{g(c['near'], 'm')} .. {g(c['far'], 'm')}", g(c["texel_world"], "m"), c["receiver_pixels"],
                 g(c["acne_rate"]), g(c["leak_rate"]), g(c["boundary_error_px"]), g(c.get("aliasing_m_p95"))]
                for c in x.get("cascades") or []]
    path = out / f"cascade_index_L{x['index']}.png"
    shimmer = None
    if "shimmer_rate" in x:
        shimmer = {"step": x.get("shimmer_step_m"), "rate": x["shimmer_rate"], "pixels": x.get("shimmer_pixels"),
                   "reference": x.get("reference_shimmer_rate"), "excess": x.get("shimmer_excess_rate")}
    return {"index": x["index"], "cascades": cascades, "seam": x.get("cascade_seam_error_rate"),
            "seam_elsewhere": x.get("cascade_seam_error_rate_elsewhere"), "shimmer": shimmer,
            "figure": {"data": path.read_bytes() if cascades and path.is_file() else None,
                       "caption": f"light {x['index']}: cascade index per pixel", "cls": "view", "name": path.name}}


def compare_engine_section(out: Path, lights: list[dict]) -> str:
    """Per light of a compare result: the fractional keys, light bleeding by depth complexity, cascades, shimmer."""
    if not lights:
        return ""
    from texval.reports.render import render

    trs = []
    for x in lights:
        by = x.get("light_bleeding_by_casters") or {}
        one, more = by.get("1") or {}, by.get("2+") or {}
        trs.append([x["index"], g(x.get("edge_mae")), g(x.get("edge_flip")), g(x.get("acne_mean")), g(x.get("aliasing_m_p95")),
                    f"{g(x.get('light_bleeding_mean'))} / {g(x.get('light_bleeding_rate'))}",
                    f"{g(one.get('mean'))} / {g(one.get('rate'))} ({one.get('pixels', '—')} px)",
                    f"{g(more.get('mean'))} / {g(more.get('rate'))} ({more.get('pixels', '—')} px)"])
    return render("engines_compare.html.j2", rows=trs, lights=[_compare_light(out, x) for x in lights],
                  no_edge=not any(x.get("edge_mae") is not None for x in lights))
