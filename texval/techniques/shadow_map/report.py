"""The self-contained HTML artifact report of a sweep (``report.html``).

:func:`build_report` reads what ``texval sweep`` wrote in its output
directory and writes ``report.html`` there, atomically. The page has no
external resource: CSS is inline, every plot and image is a base64 ``data:``
URI, so it opens from ``file://`` without a server and can be mailed or
archived as one file.

Inputs, in ``out_dir`` (see ``docs/sweeps.md``, ``texval sweep``):

``sweep.csv`` (required)
    Header row, then one row per light and setting. Columns read:
    ``scene, backend, light, light_type, resolution, bias, slope_bias,
    normal_offset, filter, depth_format, acne_rate, leak_rate,
    boundary_error_px, texel_world, raster_ms, aliasing_m_p95,
    receiver_pixels``. Required among them: ``backend, light, resolution,
    bias, acne_rate, leak_rate``; the others may be absent or empty.
    ``bias`` may be a non-numeric word (pyrender's ``fixed``): such rows are
    drawn as horizontal lines and listed in the tables.
``summary.json`` (optional)
    ``{"format": 1, "scene", "entries": [...], "prediction_formula"}``; each
    entry has ``backend, light, light_type, resolution, slope_bias,
    normal_offset, filter, depth_format, critical_bias,
    predicted_critical_bias, prediction_ratio, prediction_agrees`` and
    ``best: {bias, acne_rate, leak_rate, boundary_error_px, raster_ms}``.
    Without it the report derives the measured critical bias and the best
    setting from ``sweep.csv`` and says so.
``images/index.json`` (optional) and the PNG files it lists in ``images/``
    A list of ``{"file", "kind": "overlay"|"aliasing"|"prediction",
    "backend", "light", "resolution", "which" (overlay: low|best|high),
    "bias" (overlay), "caption"}``. Image placement is driven by this
    index only; an entry whose file is missing shows a visible note. File
    names follow ``overlay_{backend}_L{light}_R{resolution}_{which}.png``,
    ``aliasing_{backend}_L{light}_R{resolution}.png`` and
    ``prediction_{backend}_L{light}_R{resolution}.png``; when
    ``index.json`` is missing, files with these names are placed from
    their names instead (with a note).

The page ends with a small script that, on ``load``, counts the images that
decoded (``complete && naturalWidth > 0``) and sets
``document.body.dataset.imagesOk = "N/M"`` and appends ``" [images N/M]"``
to the title, so a headless browser can check the artifact.
"""

from __future__ import annotations

import json
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from texval.techniques.shadow_map.predict import ACNE_TARGET as ACNE_THRESHOLD
from texval.kit.html import g as _g
from texval.kit.html import is_num as _is_num
from texval.kit.rows import to_float as _float
from texval.kit.rows import to_int as _int
from texval.techniques.base import EXTERNAL
from texval.techniques.shadow_map.rows import SWEEP

#: Colours per resolution (matplotlib's tab10), in order of increasing resolution.
PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
    "#d62728",
)

#: Curve markers per setting of the further axes (slope bias, normal offset, filter, depth format).
VARIANT_MARKERS = (".", "s", "^", "v", "D", "x", "+", "*")

OVERLAY_WHICH = (("low", "too little bias"), ("best", "just right"), ("high", "too much bias"))

_IMAGE_NAME = re.compile(
    r"^(?P<kind>overlay|aliasing|prediction)_(?P<backend>.+)_L(?P<light>\d+)_R(?P<resolution>\d+)"
    r"(?:_(?P<which>low|best|high))?\.png$"
)

_VARIANT_KEYS = ("slope_bias", "normal_offset", "filter", "depth_format", "bias_mode", "cascades", "split", "cascade_fit",
                 "cascade_blend", "cascade_bias", "filter_radius", "light_bleeding_reduction")

# --------------------------------------------------------------------------- reading


def read_sweep_csv(path: Path) -> list[dict]:
    """Rows of a ``sweep.csv`` as dicts typed by its schema (:data:`texval.techniques.shadow_map.rows.SWEEP`).

    ``light`` and ``resolution`` become int, the numeric columns float or
    None, ``bias`` a float or, when it is not a number (pyrender's
    ``fixed``), the stripped string. Other columns stay strings (``""``
    becomes None).

    Raises
    ------
    TexvalError
        When the file cannot be read, lacks a required column or a row's
        ``light`` or ``resolution`` is not an integer.
    """
    return SWEEP.read(path)


def _variant(d: dict) -> tuple:
    return tuple(d.get(k) for k in _VARIANT_KEYS)


def _same(a, b) -> bool:
    if a is None or b is None:
        return True
    if _is_num(a) and _is_num(b):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-15)
    return str(a) == str(b)


def _variant_match(a: tuple, b: tuple) -> bool:
    return all(_same(x, y) for x, y in zip(a, b))


#: Short names of the further axes in labels and banners.
_SHORT = {"slope_bias": "slope", "normal_offset": "offset", "filter": "", "depth_format": "", "bias_mode": "",
          "cascades": "cascades", "split": "", "cascade_fit": "", "cascade_blend": "blend", "cascade_bias": "cascade bias",
          "filter_radius": "radius", "light_bleeding_reduction": "A"}


def _short_variant(v: tuple, variants=None) -> str:
    """A short label of a setting: only the axes that vary among ``variants`` (all given ones when None)."""
    parts = []
    for n, (k, x) in enumerate(zip(_VARIANT_KEYS, v)):
        if x is None:
            continue
        if variants is not None and len({str(w[n]) for w in variants}) < 2:
            continue
        val = _g(x) if _is_num(x) else str(x)
        parts.append(f"{_SHORT[k]} {val}".strip())
    return " ".join(parts)


def _setting_text(e: dict) -> str:
    """Which map a summary entry or image concerns: resolution and filter, and slope bias, offset, depth if set."""
    parts = [f"R={e.get('resolution')}", f"filter {e.get('filter') or '?'}"]
    if _is_num(e.get("slope_bias")) and e["slope_bias"] != 0:
        parts.append(f"slope bias {_g(e['slope_bias'])}")
    if _is_num(e.get("normal_offset")) and e["normal_offset"] != 0:
        parts.append(f"normal offset {_g(e['normal_offset'])}")
    if e.get("depth_format") not in (None, "d24", "fixed"):
        parts.append(str(e["depth_format"]))
    if e.get("bias_mode") not in (None, "constant"):
        parts.append(f"bias mode {e['bias_mode']}")
    if _is_num(e.get("cascades")) and e["cascades"] > 1:
        parts.append(f"{int(e['cascades'])} cascades {e.get('split')} {e.get('cascade_fit')}, blend {_g(e.get('cascade_blend'))}, "
                     f"{e.get('cascade_bias')} cascade bias")
    if e.get("filter") in ("vsm", "evsm", "msm") and _is_num(e.get("filter_radius")):
        parts.append(f"radius {_g(e['filter_radius'])}, A {_g(e.get('light_bleeding_reduction'))}")
    return ", ".join(parts)


def _derive_entries(rows: list[dict]) -> list[dict]:
    """Summary entries computed from the rows (when summary.json is missing)."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["backend"], r["light"], r["resolution"], _variant(r))].append(r)
    out = []
    for (backend, light, res, var), rs in sorted(groups.items(), key=lambda kv: str(kv[0])):
        crit = None
        numeric = sorted((r for r in rs if _is_num(r["bias"])), key=lambda r: r["bias"])
        for r in numeric:
            if _is_num(r["acne_rate"]) and r["acne_rate"] <= ACNE_THRESHOLD:
                crit = r["bias"]
                break
        scored = [r for r in rs if _is_num(r["acne_rate"]) and _is_num(r["leak_rate"])]
        best = min(scored, key=lambda r: r["acne_rate"] + r["leak_rate"]) if scored else None
        e = {
            "backend": backend,
            "light": light,
            "light_type": rs[0].get("light_type"),
            "resolution": res,
            **dict(zip(_VARIANT_KEYS, var)),
            "critical_bias": crit,
            "predicted_critical_bias": None,
            "prediction_ratio": None,
            "prediction_agrees": None,
            "best": None,
        }
        if best is not None:
            e["best"] = {k: best.get(k) for k in ("bias", "acne_rate", "leak_rate", "boundary_error_px", "raster_ms")}
        out.append(e)
    return out


def _load_summary(path: Path, notes: list[str]) -> dict | None:
    if not path.exists():
        notes.append(
            "summary.json is missing: measured critical biases and best settings are derived from "
            "sweep.csv; predicted critical biases are not available."
        )
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        notes.append(f"summary.json could not be read ({e}); values are derived from sweep.csv instead.")
        return None
    if not isinstance(data, dict) or not isinstance(data.get("entries"), list):
        notes.append("summary.json has no list of entries; values are derived from sweep.csv instead.")
        return None
    if data.get("format") != 1:
        notes.append(f"summary.json has format {data.get('format')!r}, this report reads format 1.")
    entries = []
    for e in data["entries"]:
        if not isinstance(e, dict):
            continue
        e = dict(e)
        e["light"] = _int(e.get("light"))
        e["resolution"] = _int(e.get("resolution"))
        for k in ("slope_bias", "normal_offset"):
            if k in e:
                e[k] = _float(e[k])
        for k in ("critical_bias", "predicted_critical_bias", "prediction_ratio"):
            e[k] = _float(e.get(k))
        best = e.get("best")
        if isinstance(best, dict):
            best = dict(best)
            for k in ("acne_rate", "leak_rate", "boundary_error_px", "raster_ms"):
                best[k] = _float(best.get(k))
            b = _float(best.get("bias"))
            best["bias"] = b if b is not None else best.get("bias")
            e["best"] = best
        else:
            e["best"] = None
        entries.append(e)
    data["entries"] = entries
    return data


def _load_index(images_dir: Path, notes: list[str]) -> list[dict]:
    idx_path = images_dir / "index.json"
    if not images_dir.is_dir():
        notes.append("images/ is missing: the report has no overlay, aliasing or prediction images.")
        return []
    if idx_path.exists():
        try:
            data = json.loads(idx_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            notes.append(f"images/index.json could not be read ({e}); images are placed from their file names.")
            data = None
        if isinstance(data, dict) and isinstance(data.get("images"), list):
            data = data["images"]
        if isinstance(data, list):
            out = []
            for e in data:
                if isinstance(e, dict) and isinstance(e.get("file"), str):
                    e = dict(e)
                    e["light"] = _int(e.get("light"))
                    e["resolution"] = _int(e.get("resolution"))
                    out.append(e)
            return out
        if data is not None:
            notes.append("images/index.json is not a list; images are placed from their file names.")
    else:
        notes.append("images/index.json is missing; images are placed from their file names.")
    out = []
    for p in sorted(images_dir.glob("*.png")):
        m = _IMAGE_NAME.match(p.name)
        if not m:
            continue
        out.append(
            {
                "file": p.name,
                "kind": m["kind"],
                "backend": m["backend"],
                "light": int(m["light"]),
                "resolution": int(m["resolution"]),
                "which": m["which"],
                "caption": "",
            }
        )
    return out


# --------------------------------------------------------------------------- HTML pieces


class _Images:
    """The index entries, their bytes (read once) and which were placed."""

    def __init__(self, images_dir: Path, index: list[dict]):
        self.dir = images_dir
        self.index = index
        self.used: set[int] = set()

    def select(self, **match) -> list[tuple[int, dict]]:
        out = []
        for i, e in enumerate(self.index):
            if all(
                (e.get(k) == v) if not isinstance(v, str) else (str(e.get(k)) == v) for k, v in match.items()
            ):
                out.append((i, e))
        return out

    def figure(self, i: int, caption: str, cls: str = "thumb", attrs: dict | None = None):
        """``<figure>`` with the image of index entry ``i`` (``attrs``: its ``data-`` attributes), or a note when it
        cannot be read."""
        from texval.reports.render import render

        self.used.add(i)
        name = self.index[i]["file"]
        data, why = None, ""
        if Path(name).name != name or name in ("", ".", ".."):
            why = f"images/index.json names {name!r}, which is not a file name in images/; not shown."
        else:
            try:
                data = (self.dir / name).read_bytes()
            except OSError:
                why = f"image images/{name} listed in index.json is missing ({caption})."
            if data is not None and not data:
                why = f"image images/{name} is empty ({caption})."
        return render("shadow_thumb.html.j2", why=why, cls=cls, data=data, caption=caption, name=name, attrs=attrs or {})


def _axis_summary(name: str, values: list, unit: str = "") -> str:
    nums = sorted({v for v in values if _is_num(v)})
    words = sorted({str(v) for v in values if v is not None and not _is_num(v)})
    parts = []
    if len(nums) > 6:
        spacing = ""
        if nums[0] > 0:
            ratios = [b / a for a, b in zip(nums, nums[1:])]
            if max(ratios) / min(ratios) < 1.05:
                spacing = ", log-spaced"
        diffs = [b - a for a, b in zip(nums, nums[1:])]
        if not spacing and max(diffs) - min(diffs) <= 1e-6 * max(abs(nums[-1]), 1e-300):
            spacing = ", evenly spaced"
        parts.append(f"{len(nums)} values {_g(nums[0])} .. {_g(nums[-1])}{unit}{spacing}")
    elif nums:
        parts.append(", ".join(_g(v) for v in nums) + unit)
    if words:
        parts.append(", ".join(words))
    return f"{name}: {'; '.join(parts) if parts else '—'}"


# --------------------------------------------------------------------------- report


def sweep_section(out_dir: Path, page) -> str:
    """The shadow maps' part of the sweep's ``report.html``, from the files the sweep wrote in ``out_dir``.

    Adds the page's heading, settings, notes and prediction banners to
    ``page.head`` and returns the sections per backend and light (and the
    images the index lists that match none).

    Raises
    ------
    TexvalError
        When ``out_dir/sweep.csv`` is unreadable. Missing optional files
        (``summary.json``, ``images/``, ``images/index.json``, an image the
        index lists) give a visible note in the report instead.
    """
    from texval.reports import plots
    from texval.reports.render import render, safe
    from texval.techniques.shadow_map.report_engines import engine_sections

    out_dir = Path(out_dir)
    notes: list[str] = []
    rows = read_sweep_csv(out_dir / "sweep.csv")
    summary = _load_summary(out_dir / "summary.json", notes)
    entries = summary["entries"] if summary is not None else _derive_entries(rows)
    formula = summary.get("prediction_formula") if summary is not None else None
    images = _Images(out_dir / "images", _load_index(out_dir / "images", notes))

    # a sweep of a scene without shadow-casting lights (mirrors, light maps only) has an empty sweep.csv
    other_axes = [n for n in page.files if n != "sweep.csv"]
    shadows = bool(rows) or bool(entries) or not other_axes
    if not rows and shadows:
        notes.append("sweep.csv has no rows yet.")
    if not shadows:
        formula = None
    page.scene = (summary or {}).get("scene") or next((r["scene"] for r in rows if r.get("scene")), None) or out_dir.name
    resolutions = sorted({r["resolution"] for r in rows} | {e["resolution"] for e in entries if e["resolution"]})
    colour = {res: PALETTE[i % len(PALETTE)] for i, res in enumerate(resolutions)}
    numeric_biases = [r["bias"] for r in rows if _is_num(r["bias"]) and r["bias"] > 0]
    bias_range = (min(numeric_biases), max(numeric_biases)) if numeric_biases else (1e-5, 1e-1)

    groups: dict[tuple[str, int], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["backend"], r["light"])].append(r)
    for e in entries:
        if e.get("backend") is not None and e.get("light") is not None:
            groups.setdefault((e["backend"], e["light"]), [])
    order = sorted(groups, key=lambda k: (k[1], str(k[0])))
    factor = _float((summary or {}).get("agreement_factor")) or 2.0

    page.head.append(render("shadow_sweep_head.html.j2", shadows=shadows, scene=page.scene, other_axes=other_axes,
                            n_rows=len(rows), axes=_axes(rows), notes=notes, formula=formula,
                            **_banners(entries, factor, summary), toc=_toc(order, groups)))
    sections = [_section(key, _sid(key), groups, entries, images, colour, bias_range, formula, plots, factor)
                for key in order]
    engines = safe(engine_sections(rows, entries, images, plots))
    leftover = [images.figure(i, images.index[i].get("caption") or images.index[i]["file"])
                for i in range(len(images.index)) if i not in images.used]
    return render("shadow_sweep_tail.html.j2", sections=sections, engines=engines, leftover=leftover)


def _sid(key) -> str:
    """The anchor of one backend and light's section."""
    return f"L{key[1]}-{re.sub(r'[^A-Za-z0-9_-]', '_', str(key[0]))}"


def _axes(rows: list[dict]) -> list[str]:
    """The page head's summary of each swept axis."""
    axes = [_axis_summary("backend", [r["backend"] for r in rows]), _axis_summary("light", [r["light"] for r in rows]),
            _axis_summary("bias", [r["bias"] for r in rows], " m"),
            _axis_summary("resolution", [r["resolution"] for r in rows], " texels")]
    for k in _VARIANT_KEYS:
        vals = [r.get(k) for r in rows]
        if any(v is not None for v in vals):
            axes.append(_axis_summary(k, vals))
    return axes


def _banners(entries: list[dict], factor: float, summary) -> dict:
    """The page head's prediction banner (the maps that disagree, or those that agree) and the derived bias axis."""
    disagree = [e for e in entries if e.get("prediction_agrees") is False]
    checked = [e for e in entries if e.get("prediction_agrees") is not None]
    agreed = ""
    if checked and not disagree:
        order_ = sorted(checked, key=lambda e: (str(e["backend"]), e["light"] or 0, e["resolution"] or 0, str(_variant(e))))
        agreed = "; ".join(dict.fromkeys(f"{e['backend']} light {e['light']} {_setting_text(e)}" for e in order_))
    axis = (summary or {}).get("bias_axis")
    shown = None
    if isinstance(axis, dict) and axis.get("derived"):
        preds = ", ".join(f"light {k}: {_g(_float(v), 'm')}" for k, v in (axis.get("predicted_critical_bias") or {}).items())
        shown = {"spec": axis.get("spec"), "rule": axis.get("rule"), "resolution": axis.get("resolution"), "preds": preds}
    return {"factor": factor, "n_checked": len(checked), "agreed": agreed, "axis": shown,
            "disagree": [{"anchor": _sid((e["backend"], e["light"])), "backend": e["backend"], "light": e["light"],
                          "setting": _setting_text(e), "critical": e["critical_bias"],
                          "predicted": e["predicted_critical_bias"], "ratio": e["prediction_ratio"]} for e in disagree]}


def _toc(order, groups) -> list[dict]:
    return [{"anchor": _sid(k), "light": k[1], "backend": k[0],
             "ltype": next((r.get("light_type") for r in groups[k] if r.get("light_type")), "?")} for k in order]


@dataclass
class _Group:
    """One backend and light of the sweep page: its rows and summary entries, and what its seven parts share."""

    backend: object
    light: int
    anchor: str
    rows: list
    ents: list
    images: _Images
    colour: dict
    variants: list = field(default_factory=list)
    resolutions: list = field(default_factory=list)
    ltype: str = "?"

    @property
    def multi(self) -> bool:
        return len(self.variants) > 1

    @property
    def title(self) -> str:
        return f"light {self.light} ({self.ltype}), {self.backend}"

    def short(self, v) -> str:
        return _short_variant(v, self.variants)

    def label(self, res, v) -> str:
        return f"R={res}" + (f" {self.short(v)}" if self.multi else "")

    def entry_for(self, res, v):
        for e in self.ents:
            if e["resolution"] == res and _variant_match(_variant(e), v):
                return e
        return None


def _group(key, anchor, groups, entries, images, colour) -> _Group:
    backend, light = key
    rows = groups[key]
    ents = [e for e in entries if e.get("backend") == backend and e.get("light") == light]
    ltype = next((r.get("light_type") for r in rows if r.get("light_type")), None) or next(
        (e.get("light_type") for e in ents if e.get("light_type")), "?"
    )
    variants: list[tuple] = []
    for r in rows:
        v = _variant(r)
        if v not in variants:
            variants.append(v)
    resolutions = sorted({r["resolution"] for r in rows} | {e["resolution"] for e in ents if e["resolution"]})
    return _Group(backend, light, anchor, rows, ents, images, colour, variants, resolutions, ltype)


def _section(key, anchor, groups, entries, images: _Images, colour, bias_range, formula, plots, factor=2.0) -> str:
    """One backend and light of the sweep page: its seven parts, each a template."""
    from texval.reports.render import render

    gr = _group(key, anchor, groups, entries, images, colour)
    parts = [_rates_part(gr, groups, bias_range, plots), _overlays_part(gr), _boundary_part(gr, plots),
             _speed_part(gr, plots), _aliasing_part(gr), _best_part(gr), _prediction_part(gr, formula, factor)]
    return render("shadow_sweep_section.html.j2", anchor=anchor, light=gr.light, ltype=gr.ltype, backend=gr.backend,
                  has_rows=bool(gr.rows), parts=parts)


def unit_key(anchor: str, resolution, variant: tuple) -> dict:
    """The ``data-`` attributes that tie a plot point, a table row and an overlay image of one map together (the
    sweep page's script opens a unit's images from a click: ``texval/reports/static/viewer.js``)."""
    var = " ".join(_g(x) if _is_num(x) else str(x) for x in variant if x is not None)
    return {"map": f"{anchor}-R{resolution}-{var}".replace(" ", "_"), "res": f"{anchor}-R{resolution}"}


def bias_key(b) -> str:
    """A bias as the page's ``data-bias`` attributes write it (one text for equal floats)."""
    return repr(float(b)) if _is_num(b) else str(b)


def _unit_rows(gr: _Group) -> dict:
    """The single-value sweep's table of the rates (one bias swept: a plot would be one vertical line)."""
    head = ["resolution", *(["setting"] if gr.multi else []), "bias", "acne rate", "leak rate", "boundary error (px)",
            "raster ms"]
    rows = []
    for r in sorted(gr.rows, key=lambda r: (r["resolution"], str(_variant(r)))):
        rows.append({"cells": [r["resolution"], *([gr.short(_variant(r))] if gr.multi else []), _g(r["bias"], "m" if _is_num(r["bias"]) else ""),
                               _g(r["acne_rate"]), _g(r["leak_rate"]), _g(r.get("boundary_error_px")), _g(r.get("raster_ms"))],
                     "attrs": {**unit_key(gr.anchor, r["resolution"], _variant(r)), "bias": bias_key(r["bias"]),
                               "text": f"{gr.label(r['resolution'], _variant(r))}, bias {_g(r['bias'])}: acne {_g(r['acne_rate'])}, leak {_g(r['leak_rate'])}"}})
    return {"head": head, "rows": rows}


def _rates_part(gr: _Group, groups, bias_range, plots):
    """1. The acne and leak rates against bias, per map, with the measured and predicted critical biases."""
    from texval.reports.render import render

    rows, multi = gr.rows, gr.multi
    # fixed-bias rows of this group and of other backends for the same light
    fixed_here = [r for r in rows if not _is_num(r["bias"])]
    fixed_other = [r for (b, l), rs in groups.items() if l == gr.light and b != gr.backend for r in rs if not _is_num(r["bias"])]
    has_numeric = any(_is_num(r["bias"]) for r in rows)
    vmark = {v: VARIANT_MARKERS[i % len(VARIANT_MARKERS)] for i, v in enumerate(gr.variants)}
    markers = []
    for res in gr.resolutions:
        for v in gr.variants or [(None,) * 4]:
            e = gr.entry_for(res, v)
            if e is not None:
                markers.append({"color": gr.colour[res], "critical": e.get("critical_bias"),
                                "predicted": e.get("predicted_critical_bias")})
    pngs = []
    for metric, name, thr in (("acne_rate", "acne rate", ACNE_THRESHOLD), ("leak_rate", "leak rate", None)):
        curves = []
        for res in gr.resolutions:
            for v in gr.variants:
                rs = [r for r in rows if r["resolution"] == res and _variant(r) == v and _is_num(r["bias"])]
                if rs:
                    curves.append({"label": gr.label(res, v), "color": gr.colour[res], "marker": vmark[v] if multi else ".",
                                   "bias": [r["bias"] for r in rs], "rate": [r[metric] for r in rs]})
        fixed = [{"label": f"{r['backend']} R={r['resolution']}", "color": gr.colour.get(r["resolution"], "k"),
                  "rate": r[metric]} for r in fixed_here + (fixed_other if has_numeric else [])]
        fig = plots.rate_vs_bias_figure(f"{name.capitalize()} vs bias — {gr.title}", f"{name} (share of pixels, symlog)", curves,
                                        fixed=fixed, markers=markers, threshold=thr, xrange=bias_range)
        pngs.append({"data": plots.figure_png(fig), "alt": f"{name} against bias, {gr.title}",
                     "points": json.dumps(_plot_points(gr, fig, metric, plots), separators=(",", ":"))})
    words = ", ".join(sorted({str(r["bias"]) for r in fixed_here}))
    one = len({r["bias"] for r in rows if _is_num(r["bias"])}) == 1  # one bias swept: a table, not vertical lines
    return render("shadow_sweep_rates.html.j2", plots=[] if one else pngs, backend=str(gr.backend), fixed_words=words,
                  threshold=f"{ACNE_THRESHOLD:g}", table=_unit_rows(gr) if one else None)


def _plot_points(gr: _Group, fig, metric: str, plots) -> list[dict]:
    """The clickable points of a rate plot: each numeric row's place in the PNG and its unit's keys."""
    rs = [r for r in gr.rows if _is_num(r["bias"]) and _is_num(r[metric])]
    where = plots.point_positions(fig, [r["bias"] for r in rs], [r[metric] for r in rs])
    return [{"x": round(p[0], 5), "y": round(p[1], 5), "bias": bias_key(r["bias"]), **unit_key(gr.anchor, r["resolution"], _variant(r)),
             "text": f"{gr.label(r['resolution'], _variant(r))}, bias {_g(r['bias'])}: acne {_g(r['acne_rate'])}, leak {_g(r['leak_rate'])}"}
            for r, p in zip(rs, where) if p is not None]


def _overlays_part(gr: _Group):
    """2. The error overlays at too little, just right and too much bias, one row per map."""
    from texval.reports.render import render

    ov = gr.images.select(kind="overlay", backend=str(gr.backend), light=gr.light)
    # one row per map: resolution and setting of the further axes (index entries of old sweeps have no setting)
    maps = sorted({(e["resolution"] if e["resolution"] is not None else -1, _variant(e)) for _, e in ov},
                  key=lambda k: (k[0], str(k[1])))
    order = {w: n for n, (w, _) in enumerate(OVERLAY_WHICH)}
    rows = []
    for res, var in maps:
        here = [(i, e) for i, e in ov if (e["resolution"] if e["resolution"] is not None else -1) == res and _variant(e) == var]
        here.sort(key=lambda ie: (order.get(ie[1].get("which"), 9), str(ie[1].get("bias"))))
        seen = {e.get("which") for _, e in here}
        where = _setting_text({"resolution": res if res >= 0 else "?", **dict(zip(_VARIANT_KEYS, var))}) \
            if any(x is not None for x in var) else f"R={res if res >= 0 else '?'}"
        figs = []
        # one bias swept: one image, not three copies (an index without biases, placed from file names, keeps all)
        one = len(here) > 1 and here[0][1].get("bias") is not None and len({str(e.get("bias")) for _, e in here}) == 1
        for i, e in (here[:1] if one else here):
            which = e.get("which")
            what = "the only bias swept" if one else dict(OVERLAY_WHICH).get(which, which or "overlay")
            bias = _float(e.get("bias"))
            cap = f"{where}, {what}: bias = {_g(bias, 'm') if bias is not None else _g(e.get('bias'))}"
            if e.get("caption") and not one:
                cap += f" — {e['caption']}"
            attrs = {**unit_key(gr.anchor, res if res >= 0 else "?", var), "bias": bias_key(bias if bias is not None else e.get("bias"))}
            if e.get("viewer") and (gr.images.dir.parent / e["viewer"]).is_file():  # the overlay's float data: its viewer
                attrs["unit"] = Path(e["viewer"]).stem
            figs.append(gr.images.figure(i, cap, attrs=attrs))
        if one:
            gr.images.used.update(i for i, _ in here)
        rows.append({"where": where, "figs": figs, "missing": [] if one else [(w, what) for w, what in OVERLAY_WHICH if w not in seen]})
    return render("shadow_sweep_overlays.html.j2", maps=rows)


def _boundary_part(gr: _Group, plots):
    """3. The boundary error against resolution: at the best bias and the least over the swept biases."""
    from texval.reports.render import render

    rows, multi = gr.rows, gr.multi
    series = []
    for n, v in enumerate(gr.variants or [(None,) * 4]):
        best_res, best_err, min_res, min_err = [], [], [], []
        for res in gr.resolutions:
            b = (gr.entry_for(res, v) or {}).get("best") or {}
            err = b.get("boundary_error_px")
            if err is None and b.get("bias") is not None:
                err = next((r["boundary_error_px"] for r in rows
                            if r["resolution"] == res and _variant(r) == v and _same_bias(r["bias"], b["bias"])), None)
            if _is_num(err):
                best_res.append(res)
                best_err.append(err)
            errs = [r["boundary_error_px"] for r in rows
                    if r["resolution"] == res and _variant(r) == v and _is_num(r["boundary_error_px"])]
            if errs:
                min_res.append(res)
                min_err.append(min(errs))
        suffix = f" {gr.short(v)}" if multi else ""
        mk = VARIANT_MARKERS[(n + 1) % len(VARIANT_MARKERS)] if multi else "o"
        series.append({"label": "best bias" + suffix, "color": "#1f4e9c", "marker": mk, "linestyle": "-", "markersize": 8,
                       "resolution": best_res, "error": best_err})
        series.append({"label": "least edge error" + suffix, "color": "#c05800", "marker": mk, "linestyle": "--",
                       "markersize": 4, "resolution": min_res, "error": min_err})
    if len(gr.resolutions) == 1:  # one resolution swept: a table, not a plot of one x value
        rows = [[s["label"], gr.resolutions[0], _g(s["error"][0]) if s["error"] else "—"] for s in series]
        return render("shadow_sweep_boundary.html.j2", png=None, title=gr.title, rows=rows)
    png = plots.boundary_vs_resolution_png(f"Boundary error vs resolution — {gr.title}", series)
    return render("shadow_sweep_boundary.html.j2", png=png, title=gr.title, rows=[])


def _speed_part(gr: _Group, plots):
    """4. The raster time against the errors, with the Pareto fronts."""
    from texval.reports.render import render

    pts = [r for r in gr.rows if _is_num(r["raster_ms"])]
    fronts = []
    for ename, xlabel, errf, lt in (
        ("acne + leak rate", "acne rate + leak rate (share of pixels)",
         lambda r: r["acne_rate"] + r["leak_rate"] if _is_num(r["acne_rate"]) and _is_num(r["leak_rate"]) else None,
         plots.RATE_LINTHRESH),
        ("boundary error", "boundary error (px)", lambda r: r["boundary_error_px"], 1e-2),
    ) if pts else ():
        errs = [errf(r) for r in pts]
        times = [r["raster_ms"] for r in pts]
        front = plots.pareto_front(times, errs)
        grp = []
        for res in gr.resolutions:
            sel = [k for k, r in enumerate(pts) if r["resolution"] == res]
            if sel:
                grp.append({"label": f"R={res}", "color": gr.colour[res], "error": [errs[k] for k in sel],
                            "ms": [times[k] for k in sel]})
        fig = plots.speed_vs_error_figure(f"Raster time vs {ename} — {gr.title}", xlabel, grp,
                                          [(errs[k], times[k]) for k in front], linthresh=lt)
        where = plots.point_positions(fig, errs, times)
        points = [{"x": round(p[0], 5), "y": round(p[1], 5), "bias": bias_key(r["bias"]),
                   **unit_key(gr.anchor, r["resolution"], _variant(r)),
                   "text": f"{gr.label(r['resolution'], _variant(r))}, bias {_g(r['bias'])}: {ename} {_g(e)}, {_g(t)} ms"}
                  for r, p, e, t in zip(pts, where, errs, times) if p is not None]
        png = plots.figure_png(fig)
        trows = [[pts[k]["resolution"], _g(pts[k]["bias"], "m" if _is_num(pts[k]["bias"]) else ""),
                  *([gr.short(_variant(pts[k]))] if gr.multi else []), _g(errs[k]), _g(times[k])] for k in front]
        head = ["resolution", "bias", *(["setting"] if gr.multi else []), ename, "raster ms"]
        fronts.append({"name": ename, "png": png, "head": head, "rows": trows,
                       "points": json.dumps(points, separators=(",", ":"))})
    return render("shadow_sweep_speed.html.j2", fronts=fronts, title=gr.title)


def _aliasing_part(gr: _Group):
    """5. Lloyd's perspective aliasing m(x): the heatmaps and the p95 per resolution."""
    from texval.reports.render import render

    al = gr.images.select(kind="aliasing", backend=str(gr.backend), light=gr.light)
    al.sort(key=lambda ie: (ie[1]["resolution"] is None, ie[1]["resolution"] or 0))
    figs = [gr.images.figure(i, f"{_setting_text(e) if e.get('filter') else 'R=' + str(e['resolution'])}: m(x)"
                             + (f" — {e['caption']}" if e.get("caption") else "")) for i, e in al]
    arows = []
    for res in gr.resolutions:
        here = [r for r in gr.rows if r["resolution"] == res]
        vals = sorted(r["aliasing_m_p95"] for r in here if _is_num(r.get("aliasing_m_p95")))
        if vals:
            med = vals[len(vals) // 2] if len(vals) % 2 else 0.5 * (vals[len(vals) // 2 - 1] + vals[len(vals) // 2])
            spread = "" if math.isclose(vals[0], vals[-1], rel_tol=1e-6) else f"{_g(vals[0])} .. {_g(vals[-1])}"
            tw = sorted(r["texel_world"] for r in here if _is_num(r.get("texel_world")))
            arows.append([res, _g(med), spread, _g(tw[len(tw) // 2], "m") if tw else "—"])
    return render("shadow_sweep_aliasing.html.j2", figs=figs, rows=arows)


def _best_part(gr: _Group):
    """6. The best setting of each map, its critical bias and the predicted one."""
    from markupsafe import Markup

    from texval.reports.render import render

    ents, multi = gr.ents, gr.multi
    trows, attrs = [], []
    for e in sorted(ents, key=lambda e: (e["resolution"] or 0, str(_variant(e)))):
        b = e.get("best") or {}
        bb = b.get("bias")
        attrs.append({**unit_key(gr.anchor, e["resolution"], _variant(e)), "bias": bias_key(bb) if bb is not None else "",
                      "text": f"{gr.label(e['resolution'], _variant(e))}, best bias {_g(bb)}"})
        ratio = _g(e.get("prediction_ratio"))
        if e.get("prediction_agrees") is False:
            ratio = Markup('<strong style="color:#b71c1c">{} &#9888;</strong>').format(ratio)
        trows.append([e["resolution"], *([gr.short(_variant(e))] if multi else []), _g(bb, "m") if _is_num(bb) else _g(bb),
                      _g(b.get("acne_rate")), _g(b.get("leak_rate")), _g(b.get("boundary_error_px")), _g(b.get("raster_ms")),
                      _g(e.get("critical_bias"), "m"), _g(e.get("predicted_critical_bias"), "m"), ratio])
    head = ["resolution", *(["setting"] if multi else []), "best bias", "acne", "leak", "boundary err (px)",
            "raster ms", "critical bias", "predicted", "ratio"]
    no_critical = any(e.get("critical_bias") is None for e in ents if e.get("best") is not None)
    return render("shadow_sweep_best.html.j2", head=head, rows=trows, attrs=attrs, no_critical=no_critical,
                  threshold=f"{ACNE_THRESHOLD:g}")


def _unchecked_why(e: dict) -> str:
    if e.get("predicted_critical_bias") is None and str(e.get("prediction", "")).startswith("not predicted: "):
        return "no prediction: " + e["prediction"][len("not predicted: "):]
    if e.get("predicted_critical_bias") is None:
        return ("no prediction: it covers the plain map (filter none, no slope bias or normal offset) of a backend "
                "whose bias texval sets")
    return f"no swept bias brought the acne rate to {ACNE_THRESHOLD:g} or below"


def _prediction_part(gr: _Group, formula, factor):
    """7. The prediction check: each map's measured critical bias against the predicted one, and the prediction maps."""
    from texval.reports.render import render

    images = gr.images
    pred_imgs = images.select(kind="prediction", backend=str(gr.backend), light=gr.light)

    def same_map(pe, e):
        return pe["resolution"] == e["resolution"] and (pe.get("filter") is None or _variant_match(_variant(pe), _variant(e)))

    def by_map(e):
        return (e["resolution"] or 0, str(_variant(e)))

    def numbers(e):
        return {"setting": _setting_text(e), "critical": e.get("critical_bias"),
                "predicted": e.get("predicted_critical_bias"), "ratio": e.get("prediction_ratio")}

    bad = []
    for e in sorted((e for e in gr.ents if e.get("prediction_agrees") is False), key=by_map):
        figs = [images.figure(i, f"{_setting_text(e)}: where they disagree (per-pixel |w - w'| over the predicted bound)"
                              + (f" — {pe['caption']}" if pe.get("caption") else ""))
                for i, pe in pred_imgs if same_map(pe, e) and i not in images.used]
        bad.append({**numbers(e), "figs": figs})
    agree = [numbers(e) for e in sorted((e for e in gr.ents if e.get("prediction_agrees") is True), key=by_map)]
    unchecked = [{"setting": _setting_text(e), "why": _unchecked_why(e)}
                 for e in sorted((e for e in gr.ents if e.get("prediction_agrees") is None), key=by_map)]
    rest = sorted([(i, pe) for i, pe in pred_imgs if i not in images.used], key=lambda ie: ie[1]["resolution"] or 0)
    rest_figs = [images.figure(i, f"{_setting_text(pe) if pe.get('filter') else 'R=' + str(pe['resolution'])}: prediction map"
                               + (f" — {pe['caption']}" if pe.get("caption") else "")) for i, pe in rest]
    return render("shadow_sweep_prediction.html.j2", anchor=gr.anchor, formula=formula, backend=gr.backend, light=gr.light,
                  factor=factor, bad=bad, agree=agree, unchecked=unchecked, rest=rest_figs)


def _same_bias(a, b) -> bool:
    if _is_num(a) and _is_num(b):
        return math.isclose(a, b, rel_tol=1e-6)
    return str(a) == str(b)


def _fig(path: Path, caption: str, cls: str = "view") -> dict:
    """A figure for the kit's ``figure`` macro: the PNG's bytes, None when it is missing."""
    return {"data": path.read_bytes() if path.is_file() else None, "caption": caption, "cls": cls, "name": path.name}


def _compare_figures(out: Path, result: dict, lights: list[dict], area: list[dict]) -> list[dict]:
    """The shaded images (when written) and each light's overlay."""
    only = "" if not area else f" (lights {', '.join(str(e['index']) for e in lights)} only; area lights: their own section)"
    figs = [_fig(out / "reference_shaded.png", f"reference (Mitsuba), shaded{only}"),
            _fig(out / "raster_shaded.png", f"raster ({result['backend']}), shaded{only}")] \
        if (out / "reference_shaded.png").is_file() else []
    if result["backend"] == EXTERNAL and not (out / "raster_shaded.png").is_file():  # no --shaded image
        figs = figs[:1]
    return figs + [_fig(out / f"overlay_L{e['index']}.png",
                        f"light {e['index']} ({e['type']}): acne {_g(e['acne_rate'])}, leak {_g(e['leak_rate'])}")
                   for e in lights]


def compare_section(out: Path, result: dict) -> str:
    """The shadow maps' section of the ``texval compare`` report: the metrics table, the shaded images and the overlays."""
    # the area lights' measured entries ("technique": "area_shadow") have their own section; the table lists every
    # light this backend could not do
    every = result.get("lights", [])
    area = [e for e in every if e.get("technique") == "area_shadow" and e.get("status") == "ok"]
    lights = [e for e in every if e.get("technique") == "shadow_map" and e.get("status") == "ok"]
    others = [e for e in every if e.get("status") != "ok"]
    if not lights and not others:
        return ""
    from texval.reports.render import render, safe
    from texval.techniques.shadow_map.report_engines import compare_engine_section

    files = ", ".join(f"{x['file']} ({x['option']} {x['key']})" if x.get("key") is not None else f"{x['file']} ({x['option']})"
                      for x in result.get("inputs", []))
    rows = [[e["index"], e["type"], e["receiver_pixels"], _g(e["texel_world"], "m"), _g(e["acne_rate"]),
             _g(e["leak_rate"]), _g(e["boundary_error_px"])] for e in lights]
    rows += [[e["index"], e["type"], f"unsupported: {e.get('reason', '')}", "", "", "", ""] for e in others]
    s = result["settings"]
    settings = {k: s.get(k) for k in ("resolution", "filter", "bias", "slope_bias", "normal_offset", "depth_format")}
    return render("shadow_compare.html.j2", external=result["backend"] == EXTERNAL, files=files, s=settings, rows=rows,
                  figures=_compare_figures(out, result, lights, area), engines=safe(compare_engine_section(out, lights)),
                  viewer=_compare_viewers(out, result, lights))


def _compare_viewers(out: Path, result: dict, lights: list[dict]):
    """The image viewer of each scored light (:mod:`texval.techniques.shadow_map.viewer`), the shaded images held once."""
    from texval.reports.viewer import block
    from texval.techniques.shadow_map.viewer import compare_viewer

    shared: dict = {}
    views = [compare_viewer(Path(out), e, backend=result["backend"], shared=shared) for e in lights]
    return block(views) if any(v is not None for v in views) else ""
