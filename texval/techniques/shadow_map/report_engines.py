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

from texval.compare.predict import ACNE_TARGET
from texval.kit.html import e, figure_file, g, is_num, note, table

#: The settings that name a map besides backend, light and resolution (the CSV's columns).
MAP_KEYS = ("slope_bias", "normal_offset", "filter", "depth_format", "bias_mode", "cascades", "split", "cascade_fit",
            "cascade_blend", "cascade_bias", "filter_radius", "light_bleeding_reduction")
MOMENT_FILTERS = ("vsm", "evsm", "msm")


def _map(r: dict) -> tuple:
    return tuple(r.get(k) for k in MAP_KEYS)


def label(r: dict, *, bias_mode: bool = True) -> str:
    """A short name of a row's map without its resolution: filter, and the bias-mode, cascade and moment-map settings that are not defaults."""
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
    """The bias-mode, cascade and moment-map sections of the sweep report (module docstring); empty when the sweep varies none of it."""
    gs = groups(rows)
    if not gs:
        return ""
    parts = [_filters(gs, plots), _bias_modes(gs, entries, plots), _cascades(gs, entries, images, plots), _bleeding(gs)]
    parts = [p for p in parts if p]
    if not parts:
        return ""
    return "\n".join(['<section id="engines"><h2>Shadow techniques engines ship</h2>', *parts, "</section>"])


def _filters(gs, plots) -> str:
    if not any(is_num(r.get("edge_mae")) for rs in gs.values() for r in rs):
        return ""
    out = ["<h3>Filtered edges: staircase against blur, per filter and resolution</h3>",
           '<p class="desc">At each map\'s best bias. <b>edge_mae</b> is the mean |V - V*<sub>ss</sub>| within 2 px of a '
           "reference edge (V*<sub>ss</sub>: the exact visibility averaged over the reference's sub-pixel grid): what the "
           "edge looks like, raised both by a staircase and by a blur wider than the true penumbra. <b>boundary error</b> "
           "is where the thresholded edge lies (px): the staircase alone. A filter that lowers the boundary error but raises "
           "edge_mae blurs more than it fixes.</p>"]
    by_light = defaultdict(dict)
    for (backend, light, res, _), rs in gs.items():
        b = best(rs)
        by_light[(backend, light)].setdefault(label(b), {})[res] = b
    for (backend, light), per in sorted(by_light.items(), key=lambda kv: (kv[0][1], str(kv[0][0]))):
        resolutions = sorted({res for d in per.values() for res in d})
        head = ["filter", *[f"R={r}: edge_mae / boundary px / acne_mean" for r in resolutions]]
        trs = []
        for name, d in sorted(per.items()):
            cells = []
            for res in resolutions:
                r = d.get(res)
                cells.append("—" if r is None else e(f"{g(r.get('edge_mae'))} / {g(r.get('boundary_error_px'))} / "
                                                      f"{g(r.get('acne_mean'))} (bias {g(r['bias'])})"))
            trs.append([e(name), *cells])
        out.append(f"<h4>light {e(light)}, {e(backend)}</h4>")
        out.append(table(head, trs, left=1))
        if len(resolutions) > 1:
            series = [(name, list(d), [d[r].get("edge_mae") for r in d], None) for name, d in sorted(per.items())]
            out.append(f'<div class="plots">{_img(plots.line_png(f"edge_mae at the best bias, light {light}", "resolution (texels)", "edge_mae", series, logx=True), "edge_mae against resolution")}'
                       f'{_img(plots.line_png(f"boundary error at the best bias, light {light}", "resolution (texels)", "boundary error (px)", [(n, list(d), [d[r].get("boundary_error_px") for r in d], None) for n, d in sorted(per.items())], logx=True), "boundary error against resolution")}</div>')
    return "\n".join(out)


def _img(png: bytes, alt: str) -> str:
    from texval.kit.html import img_tag

    return f"<figure>{img_tag(png, alt)}</figure>"


def _bias_modes(gs, entries, plots) -> str:
    modes = sorted({r.get("bias_mode") for rs in gs.values() for r in rs if r.get("bias_mode")})
    if len(modes) < 2:
        return ""
    out = ["<h3>Bias modes side by side</h3>",
           '<p class="desc">Acne and leak rates against the constant bias, one pair of curves per bias mode '
           "(receiver-plane: each tap against the receiver plane's depth at its texel centre; adaptive: Dou et al. 2014, "
           "the bias the small constant). The critical bias is the smallest swept bias with acne_rate &lt;= "
           f"{g(ACNE_TARGET)}; acne_mean there is how much lit receivers are still darkened (PCF kernels that half-shadow "
           "a plane). <b>predicted</b> is the summary's predicted critical bias (constant: the slope model; "
           "receiver-plane and adaptive: the float32 residual model), or why there is none.</p>"]
    pred = {(x.get("backend"), x.get("light"), x.get("resolution"), _map(x)): x for x in entries}
    per = defaultdict(lambda: defaultdict(list))  # (backend, light, resolution) -> mode label -> rows
    for (backend, light, res, _), rs in gs.items():
        per[(backend, light, res)][label(rs[0], bias_mode=False) + " · " + str(rs[0].get("bias_mode"))] += rs
    trs = []
    figs = []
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
            trs.append([e(light), e(backend), e(res), e(name), e(g(c["bias"], "m") if c else "none on the axis"), e(p),
                        e(g(c["leak_rate"]) if c else "—"), e(g(c.get("acne_mean")) if c else "—")])
        figs.append(_img(plots.line_png(f"light {light} {backend} R={res}: rates against bias per mode", "bias (m)", "rate",
                                        series, logx=True), f"rates against bias per mode, R={res}"))
    out.append(f'<div class="plots">{"".join(figs)}</div>')
    out.append(table(["light", "backend", "resolution", "map · bias mode", "critical bias", "predicted", "leak there",
                      "acne_mean there"], trs, left=4))
    return "\n".join(out)


def _cascades(gs, entries, images, plots) -> str:
    casc = {k: rs for k, rs in gs.items() if is_num(rs[0].get("cascades")) and rs[0]["cascades"] > 1}
    if not casc:
        return ""
    out = ["<h3>Cascaded shadow maps</h3>",
           '<p class="desc">Per cascade setting at its best bias, sorted by split scheme (Zhang et al. 2006\'s practical:L '
           "blends uniform (L = 0) and logarithmic (L = 1) splits): Lloyd's m(x) p95 over each pixel's own cascade, the "
           "contract's rates, and beside it the single maps of the same light. Below: which cascade each receiver is "
           "looked up in, and m(x), per setting.</p>"]
    singles = {k: rs for k, rs in gs.items() if k not in casc and rs[0].get("light_type") == "directional"}
    trs = []
    for k, rs in sorted({**casc, **singles}.items(), key=lambda kv: (kv[0][1], str(kv[0][0]), str(kv[1][0].get("split")),
                                                                    str(kv[1][0].get("cascade_fit")), kv[0][2])):
        b = best(rs)
        c = critical(rs)
        trs.append([e(k[1]), e(k[0]), e(label(b)), e(k[2]), e(g(b.get("aliasing_m_p95"))), e(g(b["acne_rate"])),
                    e(g(b["leak_rate"])), e(g(b.get("boundary_error_px"))), e(g(b["bias"], "m")),
                    e(g(c["bias"], "m") if c else "none")])
    out.append(table(["light", "backend", "maps", "texels", "m(x) p95", "acne", "leak", "boundary px", "best bias",
                      "critical bias"], trs, left=3))
    figs = _split_plots(casc, plots)
    if figs:
        out.append(f'<div class="plots">{figs}</div>')
    shim = [x for x in entries if isinstance(x.get("shimmer"), dict)]
    if shim:
        srows = [[e(x["light"]), e(x["backend"]), e(label(x)), e(x["resolution"]), e(g(x["shimmer"].get("bias"), "m")),
                  e(g(x["shimmer"].get("shimmer_rate"))), e(g(x["shimmer"].get("reference_shimmer_rate"))),
                  e(g(x["shimmer"].get("shimmer_excess_rate")))]
                 for x in sorted(shim, key=lambda x: (x["light"], str(x.get("cascade_fit")), str(x.get("split"))))]
        out.append("<h4>Shimmer: the camera moved 1 cm sideways, tight against stable</h4>")
        out.append(table(["light", "backend", "maps", "texels", "at bias", "shimmer_rate", "reference's own", "excess"], srows,
                         left=3))
    figs = []
    for kind, what in (("cascades", "cascade index"), ("aliasing", "m(x)")):
        for i, x in images.select(kind=kind):
            if is_num(x.get("cascades")) and x["cascades"] > 1:
                figs.append(images.figure(i, f"{what}: R={x.get('resolution')} {cascade_label(x)}"))
    if figs:
        out.append(f'<div class="thumbs">{"".join(figs)}</div>')
    return "\n".join(out)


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


def _split_plots(casc, plots) -> str:
    """m(x) p95 and the leak rate at the best bias against Zhang's L (uniform = 0, log = 1), one curve per other setting."""
    curves = defaultdict(list)
    for (backend, light, res, _), rs in casc.items():
        b = best(rs)
        lam = split_l(b.get("split"))
        if lam is not None:
            curves[(light, backend, int(b["cascades"]), res, b.get("cascade_fit"))].append((lam, b))
    curves = {k: sorted(v, key=lambda t: t[0]) for k, v in curves.items() if len(v) > 1}
    if not curves:
        return ""
    lights = len({k[:2] for k in curves}) > 1

    def name(k):  # short: the legend sits beside the plot
        return (f"L{k[0]} " if lights else "") + f"{k[4]} {k[2]}x{k[3]}"

    curves = {name(k): v for k, v in curves.items()}
    out = []
    for key, what, label_ in (("aliasing_m_p95", "m(x) p95", "m(x) p95"), ("leak_rate", "leak rate", "leak rate"),
                              ("boundary_error_px", "boundary error", "boundary error (px)")):
        series = [(k, [lam for lam, _ in v], [b.get(key) for _, b in v], None) for k, v in sorted(curves.items())]
        out.append(_img(plots.line_png(f"{what} at the best bias against the split's L", "L (0 uniform, 1 log)", label_, series),
                        f"{what} against split L"))
    return "".join(out)


def _bleeding(gs) -> str:
    moment = {k: rs for k, rs in gs.items() if rs[0].get("filter") in MOMENT_FILTERS}
    if not moment:
        return ""
    out = ["<h3>Light bleeding</h3>",
           '<p class="desc">Over receivers in shadow more than 2 px from a reference edge: the mean of V (moment maps bleed '
           "faintly and widely, which only the mean shows) and the share with V &gt;= 0.5, at each map's best bias, beside "
           "the comparison filters of the same light, split by the depth complexity of the reference's shadow ray (one "
           "caster, or overlapping casters, where the Chebyshev bound of variance shadow maps bleeds).</p>"]
    lights = {(k[0], k[1]) for k in moment}
    trs = []
    for k, rs in sorted(gs.items(), key=lambda kv: (kv[0][1], str(kv[0][0]), label(kv[1][0]), kv[0][2])):
        if (k[0], k[1]) not in lights:
            continue
        b = best(rs)
        trs.append([e(k[1]), e(k[0]), e(label(b)), e(k[2]), e(g(b.get("light_bleeding_mean"))), e(g(b.get("light_bleeding_rate"))),
                    e(f"{g(b.get('light_bleeding_mean_casters_1'))} / {g(b.get('light_bleeding_rate_casters_1'))}"),
                    e(f"{g(b.get('light_bleeding_mean_casters_2plus'))} / {g(b.get('light_bleeding_rate_casters_2plus'))}"),
                    e(g(b.get("edge_mae"))), e(g(b["bias"], "m")), e(g(b.get("technique_ms"), "ms"))])
    out.append(table(["light", "backend", "filter", "texels", "light_bleeding_mean", "light_bleeding_rate",
                      "one caster: mean / rate", "overlapping casters: mean / rate", "edge_mae", "best bias", "technique ms"],
                     trs, left=3))
    return "\n".join(out)


# -- texval compare -------------------------------------------------------------------

def compare_engine_section(out: Path, lights: list[dict]) -> str:
    """Per light of a compare result: the fractional keys, light bleeding by depth complexity, cascades, shimmer."""
    if not lights:
        return ""
    parts = ["<h3>Filtered shadows, light bleeding, cascades</h3>"]
    trs = []
    for x in lights:
        by = x.get("light_bleeding_by_casters") or {}
        one, more = by.get("1") or {}, by.get("2+") or {}
        trs.append([e(x["index"]), e(g(x.get("edge_mae"))), e(g(x.get("edge_flip"))), e(g(x.get("acne_mean"))),
                    e(g(x.get("aliasing_m_p95"))), e(f"{g(x.get('light_bleeding_mean'))} / {g(x.get('light_bleeding_rate'))}"),
                    e(f"{g(one.get('mean'))} / {g(one.get('rate'))} ({one.get('pixels', '—')} px)"),
                    e(f"{g(more.get('mean'))} / {g(more.get('rate'))} ({more.get('pixels', '—')} px)")])
    parts.append(table(["light", "edge_mae", "edge_flip", "acne_mean", "m(x) p95", "light bleeding mean / rate",
                        "one caster", "overlapping casters"], trs, left=1))
    for x in lights:
        if x.get("cascades"):
            crs = [[e(c["index"]), e(f"{g(c['near'], 'm')} .. {g(c['far'], 'm')}"), e(g(c["texel_world"], "m")),
                    e(c["receiver_pixels"]), e(g(c["acne_rate"])), e(g(c["leak_rate"])), e(g(c["boundary_error_px"])),
                    e(g(c.get("aliasing_m_p95")))] for c in x["cascades"]]
            parts.append(f"<h4>light {e(x['index'])}: {len(x['cascades'])} cascades; seam error "
                         f"{e(g(x.get('cascade_seam_error_rate')))} within 2 px of a cascade boundary, "
                         f"{e(g(x.get('cascade_seam_error_rate_elsewhere')))} elsewhere</h4>")
            parts.append(table(["cascade", "view depth", "texel", "receivers", "acne", "leak", "boundary px", "m(x) p95"], crs))
            parts.append('<div class="thumbs">' + figure_file(out / f"cascade_index_L{x['index']}.png",
                                                                 f"light {x['index']}: cascade index per pixel") + "</div>")
        if "shimmer_rate" in x:
            parts.append(f"<p>light {e(x['index'])}: shimmer (camera moved {e(g(x.get('shimmer_step_m'), 'm'))} sideways): "
                         f"{e(g(x['shimmer_rate']))} of {e(x.get('shimmer_pixels'))} receivers change lit state, the "
                         f"reference's own {e(g(x.get('reference_shimmer_rate')))}, excess {e(g(x.get('shimmer_excess_rate')))}</p>")
    if not any(x.get("edge_mae") is not None for x in lights):
        parts.append(note("edge_mae and edge_flip need the reference's sub-pixel grid (--reference-supersample above 0)."))
    return "\n".join(parts)
