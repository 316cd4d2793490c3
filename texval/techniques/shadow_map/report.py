"""The self-contained HTML artifact report of a sweep (``report.html``).

:func:`build_report` reads what ``texval sweep`` wrote in its output
directory and writes ``report.html`` there, atomically. The page has no
external resource: CSS is inline, every plot and image is a base64 ``data:``
URI, so it opens from ``file://`` without a server and can be mailed or
archived as one file.

Inputs, in ``out_dir`` (see the README's "Sweeps", ``texval sweep``):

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

import csv
import json
import math
import re
from collections import defaultdict
from pathlib import Path

from texval.compare.predict import ACNE_TARGET as ACNE_THRESHOLD
from texval.errors import TexvalError
from texval.kit.html import e as _e
from texval.kit.html import figure_file
from texval.kit.html import g as _g
from texval.kit.html import img_tag as _img_tag
from texval.kit.html import is_num as _is_num
from texval.kit.html import note as _note
from texval.kit.html import table as _table
from texval.techniques.base import EXTERNAL

#: Columns ``sweep.csv`` must have.
REQUIRED_COLUMNS = ("backend", "light", "resolution", "bias", "acne_rate", "leak_rate")

#: Numeric columns (parsed as float; empty or non-numeric becomes None).
FLOAT_COLUMNS = (
    "slope_bias",
    "normal_offset",
    "acne_rate",
    "leak_rate",
    "boundary_error_px",
    "texel_world",
    "raster_ms",
    "aliasing_m_p95",
    "receiver_pixels",
    # the bias modes, cascades and moment maps
    "cascades",
    "cascade_blend",
    "filter_radius",
    "light_bleeding_reduction",
    "acne_mean",
    "light_bleeding_mean",
    "light_bleeding_rate",
    "edge_mae",
    "light_bleeding_mean_casters_1",
    "light_bleeding_rate_casters_1",
    "light_bleeding_mean_casters_2plus",
    "light_bleeding_rate_casters_2plus",
)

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


def _float(s):
    if s is None:
        return None
    if isinstance(s, (int, float)) and not isinstance(s, bool):
        return float(s) if math.isfinite(float(s)) else None
    s = str(s).strip()
    if not s:
        return None
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _int(s):
    v = _float(s)
    if v is None or v != int(v):
        return None
    return int(v)


def read_sweep_csv(path: Path) -> list[dict]:
    """Rows of a ``sweep.csv`` as dicts with typed values.

    ``light`` and ``resolution`` become int, the columns of
    :data:`FLOAT_COLUMNS` float or None, ``bias`` a float or, when it is not
    a number (pyrender's ``fixed``), the stripped string. Other columns stay
    strings (``""`` becomes None).

    Raises
    ------
    TexvalError
        When the file cannot be read, lacks a required column or a row's
        ``light`` or ``resolution`` is not an integer.
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            header = [h.strip() for h in (reader.fieldnames or [])]
            missing = [c for c in REQUIRED_COLUMNS if c not in header]
            if missing:
                raise TexvalError(f"{path}: missing column(s) {', '.join(missing)} (header: {', '.join(header)})")
            reader.fieldnames = header
            rows = []
            for n, raw in enumerate(reader, start=2):
                if not any((v or "").strip() for v in raw.values() if isinstance(v, str)):
                    continue
                row = {k: (v.strip() if isinstance(v, str) else v) or None for k, v in raw.items() if k is not None}
                light, res = _int(row.get("light")), _int(row.get("resolution"))
                if light is None or res is None:
                    raise TexvalError(
                        f"{path}: line {n}: light {row.get('light')!r} and resolution "
                        f"{row.get('resolution')!r} must be integers"
                    )
                row["light"], row["resolution"] = light, res
                for c in FLOAT_COLUMNS:
                    row[c] = _float(row.get(c))
                b = _float(row.get("bias"))
                row["bias"] = b if b is not None else (row.get("bias") or "missing")
                rows.append(row)
    except OSError as e:
        raise TexvalError(f"{path}: cannot read: {e.strerror or e}") from e
    except csv.Error as e:
        raise TexvalError(f"{path}: malformed CSV: {e}") from e
    return rows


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

    def figure(self, i: int, caption: str, cls: str = "thumb") -> str:
        """``<figure>`` with the image of index entry ``i``, or a note when it cannot be read."""
        self.used.add(i)
        e = self.index[i]
        name = e["file"]
        if Path(name).name != name or name in ("", ".", ".."):
            return _note(f"images/index.json names {name!r}, which is not a file name in images/; not shown.")
        path = self.dir / name
        try:
            data = path.read_bytes()
        except OSError:
            return _note(f"image images/{name} listed in index.json is missing ({caption}).")
        if not data:
            return _note(f"image images/{name} is empty ({caption}).")
        return (
            f'<figure class="{cls}">{_img_tag(data, caption or name)}'
            f"<figcaption>{_e(caption)}<br><small>{_e(name)}</small></figcaption></figure>"
        )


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

    out_dir = Path(out_dir)
    csv_path = out_dir / "sweep.csv"
    notes: list[str] = []
    rows = read_sweep_csv(csv_path)
    summary = _load_summary(out_dir / "summary.json", notes)
    if summary is not None:
        entries = summary["entries"]
        formula = summary.get("prediction_formula")
    else:
        entries = _derive_entries(rows)
        formula = None
    images = _Images(out_dir / "images", _load_index(out_dir / "images", notes))

    # a sweep of a scene without shadow-casting lights (mirrors, light maps only) has an empty sweep.csv
    other_axes = [n for n in page.files if n != "sweep.csv"]
    shadows = bool(rows) or bool(entries) or not other_axes
    if not rows and shadows:
        notes.append("sweep.csv has no rows yet.")
    scene = (summary or {}).get("scene") or next((r["scene"] for r in rows if r.get("scene")), None) or out_dir.name
    page.scene = scene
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

    def sid(key):
        return f"L{key[1]}-{re.sub(r'[^A-Za-z0-9_-]', '_', str(key[0]))}"

    # ---- page head
    parts = page.head
    if not shadows:
        parts.append(f"<h1>texval sweep: {_e(scene)}</h1>")
        parts.append('<p class="desc">The scene has no shadow-casting light, so the sweep has no shadow-map '
                     f"axes; its {_e(' and '.join(other_axes))} follow.</p>")
        formula = None
    else:
        parts.append(f"<h1>Shadow-map bias sweep: {_e(scene)}</h1>")
        parts.append(
            '<p class="desc">Rasterized shadow maps measured against the ray-traced reference over the swept '
            "settings: acne (false self-shadowing) and leak (light in shadow) rates, shadow-edge displacement, "
            "speed, Lloyd's perspective aliasing m(x), and the analytic prediction of the critical bias.</p>"
        )
    axes = [
        _axis_summary("backend", [r["backend"] for r in rows]),
        _axis_summary("light", [r["light"] for r in rows]),
        _axis_summary("bias", [r["bias"] for r in rows], " m"),
        _axis_summary("resolution", [r["resolution"] for r in rows], " texels"),
    ]
    for k in _VARIANT_KEYS:
        vals = [r.get(k) for r in rows]
        if any(v is not None for v in vals):
            axes.append(_axis_summary(k, vals))
    if shadows:
        parts.append(f'<p class="settings">{_e(len(rows))} rows · ' + " · ".join(_e(a) for a in axes) + "</p>")
    for n in notes:
        parts.append(_note(n))

    factor = _float((summary or {}).get("agreement_factor")) or 2.0
    disagree = [e for e in entries if e.get("prediction_agrees") is False]
    checked = [e for e in entries if e.get("prediction_agrees") is not None]
    if disagree:
        items = "".join(
            f'<li><a href="#{sid((e["backend"], e["light"]))}-pred">{_e(e["backend"])} light {_e(e["light"])}, '
            f"{_e(_setting_text(e))}</a>: measured critical bias {_e(_g(e['critical_bias'], 'm'))}, "
            f"predicted {_e(_g(e['predicted_critical_bias'], 'm'))}, ratio {_e(_g(e['prediction_ratio']))}</li>"
            for e in disagree
        )
        parts.append(
            f'<div class="warn" id="prediction-warning"><strong>&#9888; Prediction check failed for '
            f"{len(disagree)} of the {len(checked)} checked maps</strong> (measured critical bias not within a factor "
            f"{_g(factor)} of the prediction):<ul>{items}</ul></div>"
        )
    elif checked:
        order_ = sorted(checked, key=lambda e: (str(e["backend"]), e["light"] or 0, e["resolution"] or 0, str(_variant(e))))
        which = "; ".join(dict.fromkeys(f"{e['backend']} light {e['light']} {_setting_text(e)}" for e in order_))
        parts.append(f'<div class="ok">The predicted critical bias agrees with the measured one within a factor '
                     f"{_e(_g(factor))} for every checked map ({_e(which)}).</div>")
    axis = (summary or {}).get("bias_axis")
    if isinstance(axis, dict) and axis.get("derived"):
        preds = ", ".join(f"light {k}: {_g(_float(v), 'm')}" for k, v in (axis.get("predicted_critical_bias") or {}).items())
        parts.append(f'<p class="desc">Bias axis <span class="formula">{_e(axis.get("spec"))}</span>, the default: '
                     f"{_e(axis.get('rule'))} (predicted critical bias at R={_e(axis.get('resolution'))}: {_e(preds)}).</p>")
    if formula:
        parts.append(f'<p>Prediction formula: <span class="formula">{_e(formula)}</span></p>')

    if order:
        toc = "".join(
            f'<li><a href="#{sid(k)}">light {_e(k[1])} ({_e(next((r.get("light_type") for r in groups[k] if r.get("light_type")), "?"))})'
            f" — {_e(k[0])}</a></li>"
            for k in order
        )
        parts.append(f"<nav><ul>{toc}</ul></nav>")

    # ---- one section per backend and light
    body: list[str] = []
    for key in order:
        body.append(
            _section(key, sid(key), groups, entries, images, colour, bias_range, formula, plots, factor)
        )

    from texval.techniques.shadow_map.report_engines import engine_sections

    body.append(engine_sections(rows, entries, images, plots))

    leftover = [i for i in range(len(images.index)) if i not in images.used]
    if leftover:
        body.append("<h2>Other images</h2>")
        body.append(_note("These images of images/index.json match no backend and light of sweep.csv."))
        figs = "".join(images.figure(i, images.index[i].get("caption") or images.index[i]["file"]) for i in leftover)
        body.append(f'<div class="thumbs">{figs}</div>')
    return "\n".join(body)


def _section(key, anchor, groups, entries, images: _Images, colour, bias_range, formula, plots, factor=2.0) -> str:
    backend, light = key
    rows = groups[key]
    ents = [e for e in entries if e.get("backend") == backend and e.get("light") == light]
    ltype = next((r.get("light_type") for r in rows if r.get("light_type")), None) or next(
        (e.get("light_type") for e in ents if e.get("light_type")), "?"
    )
    title = f"light {light} ({ltype}), {backend}"
    out = [f'<section id="{anchor}"><h2>Light {_e(light)} ({_e(ltype)}) — {_e(backend)}</h2>']
    if not rows:
        out.append(_note("sweep.csv has no rows for this backend and light (summary.json lists it)."))

    variants: list[tuple] = []
    for r in rows:
        v = _variant(r)
        if v not in variants:
            variants.append(v)
    multi = len(variants) > 1
    vmark = {v: VARIANT_MARKERS[i % len(VARIANT_MARKERS)] for i, v in enumerate(variants)}
    resolutions = sorted({r["resolution"] for r in rows} | {e["resolution"] for e in ents if e["resolution"]})

    def label(res, v):
        return f"R={res}" + (f" {_short_variant(v, variants)}" if multi else "")

    def entry_for(res, v):
        for e in ents:
            if e["resolution"] == res and _variant_match(_variant(e), v):
                return e
        return None

    # fixed-bias rows of this group and of other backends for the same light
    fixed_here = [r for r in rows if not _is_num(r["bias"])]
    fixed_other = [
        r for (b, l), rs in groups.items() if l == light and b != backend for r in rs if not _is_num(r["bias"])
    ]
    has_numeric = any(_is_num(r["bias"]) for r in rows)

    # ---- 1. rates against bias
    out.append("<h3>1. Acne and leak rates against bias</h3>")
    markers = []
    for res in resolutions:
        for v in variants or [(None,) * 4]:
            e = entry_for(res, v)
            if e is not None:
                markers.append(
                    {"color": colour[res], "critical": e.get("critical_bias"), "predicted": e.get("predicted_critical_bias")}
                )
    pngs = []
    for metric, name, thr in (("acne_rate", "acne rate", ACNE_THRESHOLD), ("leak_rate", "leak rate", None)):
        curves = []
        for res in resolutions:
            for v in variants:
                rs = [r for r in rows if r["resolution"] == res and _variant(r) == v and _is_num(r["bias"])]
                if rs:
                    curves.append(
                        {
                            "label": label(res, v),
                            "color": colour[res],
                            "marker": vmark[v] if multi else ".",
                            "bias": [r["bias"] for r in rs],
                            "rate": [r[metric] for r in rs],
                        }
                    )
        fixed = [
            {
                "label": f"{r['backend']} R={r['resolution']}",
                "color": colour.get(r["resolution"], "k"),
                "rate": r[metric],
            }
            for r in fixed_here + (fixed_other if has_numeric else [])
        ]
        png = plots.rate_vs_bias_png(
            f"{name.capitalize()} vs bias — {title}",
            f"{name} (share of pixels, symlog)",
            curves,
            fixed=fixed,
            markers=markers,
            threshold=thr,
            xrange=bias_range,
        )
        pngs.append(_img_tag(png, f"{name} against bias, {title}"))
    out.append(f'<div class="plots">{"".join(pngs)}</div>')
    if fixed_here:
        out.append(
            _note(
                f"{backend} cannot vary its bias ({', '.join(sorted({str(r['bias']) for r in fixed_here}))}): "
                "its rows are drawn as dotted horizontal lines with a diamond, one per resolution."
            )
        )
    out.append(
        "<p><small>Vertical lines: measured critical bias (solid; smallest swept bias with acne rate &le; "
        f"{ACNE_THRESHOLD:g}) and predicted critical bias (dashed), in the colour of their resolution.</small></p>"
    )

    # ---- 2. overlays
    out.append("<h3>2. Error overlays at too little, just right and too much bias</h3>")
    out.append(
        '<p><span class="sw" style="background:#ff0000"></span>acne (lit in the reference, shadowed here) '
        '<span class="sw" style="background:#0040ff"></span>leaks (shadowed in the reference, lit here)'
        "<small> — click an image to enlarge it</small></p>"
    )
    ov = images.select(kind="overlay", backend=str(backend), light=light)
    if not ov:
        out.append(_note("No overlay images for this backend and light."))
    else:
        # one row per map: resolution and setting of the further axes (index entries of old sweeps have no setting)
        maps = sorted({(e["resolution"] if e["resolution"] is not None else -1, _variant(e)) for _, e in ov},
                      key=lambda k: (k[0], str(k[1])))
        order = {w: n for n, (w, _) in enumerate(OVERLAY_WHICH)}
        for res, var in maps:
            figs = []
            here = [(i, e) for i, e in ov if (e["resolution"] if e["resolution"] is not None else -1) == res and _variant(e) == var]
            here.sort(key=lambda ie: (order.get(ie[1].get("which"), 9), str(ie[1].get("bias"))))
            seen = {e.get("which") for _, e in here}
            where = _setting_text({"resolution": res if res >= 0 else "?", **dict(zip(_VARIANT_KEYS, var))}) \
                if any(x is not None for x in var) else f"R={res if res >= 0 else '?'}"
            for i, e in here:
                which = e.get("which")
                what = dict(OVERLAY_WHICH).get(which, which or "overlay")
                bias = _float(e.get("bias"))
                cap = f"{where}, {what}: bias = {_g(bias, 'm') if bias is not None else _g(e.get('bias'))}"
                if e.get("caption"):
                    cap += f" — {e['caption']}"
                figs.append(images.figure(i, cap))
            for w, what in OVERLAY_WHICH:
                if w not in seen:
                    figs.append(_note(f"{where}: no '{w}' ({what}) overlay."))
            out.append(f'<div class="thumbs">{"".join(figs)}</div>')
        out.append(
            "<p><small>Too much bias: the smallest swept bias above the best one where the leak rate is at least "
            "twice the best bias's and two percentage points above it (peter-panning); the largest swept bias when "
            "the leak never grows that much (its caption says so).</small></p>"
        )

    # ---- 3. boundary error against resolution
    out.append("<h3>3. Boundary error against resolution</h3>")
    series = []
    for n, v in enumerate(variants or [(None,) * 4]):
        best_res, best_err, min_res, min_err = [], [], [], []
        for res in resolutions:
            e = entry_for(res, v)
            b = (e or {}).get("best") or {}
            err = b.get("boundary_error_px")
            if err is None and b.get("bias") is not None:
                for r in rows:
                    if r["resolution"] == res and _variant(r) == v and _same_bias(r["bias"], b["bias"]):
                        err = r["boundary_error_px"]
                        break
            if _is_num(err):
                best_res.append(res)
                best_err.append(err)
            errs = [
                r["boundary_error_px"]
                for r in rows
                if r["resolution"] == res and _variant(r) == v and _is_num(r["boundary_error_px"])
            ]
            if errs:
                min_res.append(res)
                min_err.append(min(errs))
        suffix = f" {_short_variant(v, variants)}" if multi else ""
        mk = VARIANT_MARKERS[(n + 1) % len(VARIANT_MARKERS)] if multi else "o"
        series.append(
            {"label": "best bias" + suffix, "color": "#1f4e9c", "marker": mk,
             "linestyle": "-", "markersize": 8, "resolution": best_res, "error": best_err}
        )
        series.append(
            {"label": "least edge error" + suffix, "color": "#c05800", "marker": mk,
             "linestyle": "--", "markersize": 4, "resolution": min_res, "error": min_err}
        )
    png = plots.boundary_vs_resolution_png(f"Boundary error vs resolution — {title}", series)
    out.append(f'<div class="plots">{_img_tag(png, f"boundary error against resolution, {title}")}</div>')

    # ---- 4. speed against error
    out.append("<h3>4. Speed against error</h3>")
    pts = [r for r in rows if _is_num(r["raster_ms"])]
    if not pts:
        out.append(_note("sweep.csv has no raster_ms for this backend and light."))
    else:
        pngs, tables = [], []
        for ename, xlabel, errf, lt in (
            ("acne + leak rate", "acne rate + leak rate (share of pixels)",
             lambda r: r["acne_rate"] + r["leak_rate"] if _is_num(r["acne_rate"]) and _is_num(r["leak_rate"]) else None,
             plots.RATE_LINTHRESH),
            ("boundary error", "boundary error (px)", lambda r: r["boundary_error_px"], 1e-2),
        ):
            errs = [errf(r) for r in pts]
            times = [r["raster_ms"] for r in pts]
            front = plots.pareto_front(times, errs)
            grp = []
            for res in resolutions:
                sel = [k for k, r in enumerate(pts) if r["resolution"] == res]
                if sel:
                    grp.append(
                        {"label": f"R={res}", "color": colour[res], "error": [errs[k] for k in sel],
                         "ms": [times[k] for k in sel]}
                    )
            png = plots.speed_vs_error_png(
                f"Raster time vs {ename} — {title}", xlabel, grp, [(errs[k], times[k]) for k in front], linthresh=lt
            )
            pngs.append(_img_tag(png, f"raster time against {ename}, {title}"))
            trows = [
                [_e(pts[k]["resolution"]), _e(_g(pts[k]["bias"], "m" if _is_num(pts[k]["bias"]) else "")),
                 *([_e(_short_variant(_variant(pts[k]), variants))] if multi else []), _e(_g(errs[k])), _e(_g(times[k]))]
                for k in front
            ]
            head = ["resolution", "bias", *(["setting"] if multi else []), ename, "raster ms"]
            tables.append(f"<div><p><small>Pareto front, {_e(ename)}:</small></p>{_table(head, trows)}</div>")
        out.append(f'<div class="plots">{"".join(pngs)}</div>')
        out.append(f'<div class="plots">{"".join(tables)}</div>')

    # ---- 5. aliasing
    out.append("<h3>5. Perspective aliasing m(x)</h3>")
    al = images.select(kind="aliasing", backend=str(backend), light=light)
    if al:
        al.sort(key=lambda ie: (ie[1]["resolution"] is None, ie[1]["resolution"] or 0))
        figs = "".join(
            images.figure(i, f"{_setting_text(e) if e.get('filter') else 'R=' + str(e['resolution'])}: m(x)"
                          + (f" — {e['caption']}" if e.get("caption") else ""))
            for i, e in al
        )
        out.append(f'<div class="thumbs">{figs}</div>')
    else:
        out.append(_note("No m(x) heatmap images for this backend and light."))
    arows = []
    for res in resolutions:
        vals = sorted(r["aliasing_m_p95"] for r in rows if r["resolution"] == res and _is_num(r.get("aliasing_m_p95")))
        if vals:
            med = vals[len(vals) // 2] if len(vals) % 2 else 0.5 * (vals[len(vals) // 2 - 1] + vals[len(vals) // 2])
            spread = "" if math.isclose(vals[0], vals[-1], rel_tol=1e-6) else f"{_g(vals[0])} .. {_g(vals[-1])}"
            tw = sorted(r["texel_world"] for r in rows if r["resolution"] == res and _is_num(r.get("texel_world")))
            arows.append([_e(res), _e(_g(med)), _e(spread), _e(_g(tw[len(tw) // 2], "m") if tw else "—")])
    if arows:
        out.append(_table(["resolution", "m(x) p95 (median over rows)", "range over rows", "texel_world"], arows))
    else:
        out.append(_note("sweep.csv has no aliasing_m_p95 values for this backend and light."))

    # ---- 6. best settings
    out.append("<h3>6. Best settings</h3>")
    if ents:
        trows = []
        for e in sorted(ents, key=lambda e: (e["resolution"] or 0, str(_variant(e)))):
            b = e.get("best") or {}
            bb = b.get("bias")
            agrees = e.get("prediction_agrees")
            ratio = _e(_g(e.get("prediction_ratio")))
            if agrees is False:
                ratio = f'<strong style="color:#b71c1c">{ratio} &#9888;</strong>'
            trows.append(
                [_e(e["resolution"]), *([_e(_short_variant(_variant(e), variants))] if multi else []),
                 _e(_g(bb, "m") if _is_num(bb) else _g(bb)), _e(_g(b.get("acne_rate"))), _e(_g(b.get("leak_rate"))),
                 _e(_g(b.get("boundary_error_px"))), _e(_g(b.get("raster_ms"))),
                 _e(_g(e.get("critical_bias"), "m")), _e(_g(e.get("predicted_critical_bias"), "m")), ratio]
            )
        head = ["resolution", *(["setting"] if multi else []), "best bias", "acne", "leak", "boundary err (px)",
                "raster ms", "critical bias", "predicted", "ratio"]
        out.append(_table(head, trows))
        if any(e.get("critical_bias") is None for e in ents if e.get("best") is not None):
            out.append(
                "<p><small>critical bias —: no swept bias brought the acne rate to "
                f"{ACNE_THRESHOLD:g} or below (or the backend's bias is fixed).</small></p>"
            )
    else:
        out.append(_note("summary.json has no entries for this backend and light."))

    # ---- 7. prediction check
    out.append(f'<h3 id="{anchor}-pred">7. Prediction check</h3>')
    if formula:
        out.append(f'<p>Predicted critical bias: <span class="formula">{_e(formula)}</span></p>')
    pred_imgs = images.select(kind="prediction", backend=str(backend), light=light)

    def same_map(pe, e):
        return pe["resolution"] == e["resolution"] and (pe.get("filter") is None or _variant_match(_variant(pe), _variant(e)))

    def by_map(e):
        return (e["resolution"] or 0, str(_variant(e)))

    bad = [e for e in ents if e.get("prediction_agrees") is False]
    for e in sorted(bad, key=by_map):
        figs = "".join(
            images.figure(i, f"{_setting_text(e)}: where they disagree (per-pixel |w - w'| over the predicted bound)"
                          + (f" — {pe['caption']}" if pe.get("caption") else ""))
            for i, pe in pred_imgs
            if same_map(pe, e) and i not in images.used
        )
        if not figs:
            figs = _note(f"No prediction image for {_setting_text(e)}.")
        out.append(
            f'<div class="warn"><strong>&#9888; Prediction disagrees</strong> for {_e(backend)} light {_e(light)}, '
            f"{_e(_setting_text(e))}: measured critical bias {_e(_g(e.get('critical_bias'), 'm'))}, "
            f"predicted {_e(_g(e.get('predicted_critical_bias'), 'm'))}, ratio "
            f"<strong>{_e(_g(e.get('prediction_ratio')))}</strong> (outside a factor {_e(_g(factor))})."
            f'<div class="thumbs">{figs}</div></div>'
        )
    for e in sorted((e for e in ents if e.get("prediction_agrees") is True), key=by_map):
        out.append(
            f'<div class="ok">{_e(_setting_text(e))}: the prediction agrees within a factor {_e(_g(factor))} '
            f"(measured {_e(_g(e.get('critical_bias'), 'm'))}, predicted {_e(_g(e.get('predicted_critical_bias'), 'm'))}, "
            f"ratio {_e(_g(e.get('prediction_ratio')))}).</div>"
        )
    for e in sorted((e for e in ents if e.get("prediction_agrees") is None), key=by_map):
        if e.get("predicted_critical_bias") is None and str(e.get("prediction", "")).startswith("not predicted: "):
            why = "no prediction: " + e["prediction"][len("not predicted: "):]
        elif e.get("predicted_critical_bias") is None:
            why = ("no prediction: it covers the plain map (filter none, no slope bias or normal offset) of a backend "
                   "whose bias texval sets")
        else:
            why = f"no swept bias brought the acne rate to {ACNE_THRESHOLD:g} or below"
        out.append(_note(f"{_setting_text(e)}: prediction not checked ({why})."))
    rest = [(i, pe) for i, pe in pred_imgs if i not in images.used]
    if rest:
        rest.sort(key=lambda ie: ie[1]["resolution"] or 0)
        out.append("<p><small>Prediction maps: per pixel, the measured |w - w'| over the predicted worst case (A + C) / 2 "
                   "(log2; red: above the prediction, where the planar-receiver model misses).</small></p>")
        figs = "".join(
            images.figure(i, f"{_setting_text(pe) if pe.get('filter') else 'R=' + str(pe['resolution'])}: prediction map"
                          + (f" — {pe['caption']}" if pe.get("caption") else ""))
            for i, pe in rest
        )
        out.append(f'<div class="thumbs">{figs}</div>')
    out.append("</section>")
    return "\n".join(out)


def _same_bias(a, b) -> bool:
    if _is_num(a) and _is_num(b):
        return math.isclose(a, b, rel_tol=1e-6)
    return str(a) == str(b)


def compare_section(out: Path, result: dict) -> str:
    """The shadow maps' section of the ``texval compare`` report: the metrics table, the shaded images and the overlays."""
    # area lights' entries (V* graded, "visibility_mae") have their own section (area_shadow)
    area = [e for e in result.get("lights", []) if "visibility_mae" in e]
    mine = [e for e in result.get("lights", []) if "visibility_mae" not in e]
    lights = [e for e in mine if e.get("status") == "ok"]
    others = [e for e in mine if e.get("status") != "ok"]
    if not lights and not others:
        return ""
    parts = ['<h2 id="shadows">Shadows</h2>']
    s = result["settings"]
    external = result["backend"] == EXTERNAL
    if external:  # texval score: images rendered elsewhere
        files = ", ".join(f"{x['file']} ({x['option']} {x['key']})" if x.get("key") is not None else f"{x['file']} ({x['option']})"
                          for x in result.get("inputs", []))
        parts.append(f'<p class="desc">Images rendered elsewhere ({_e(files)}), scored on the receivers the reference '
                     "decides, with the metrics of texval compare (results contract).</p>")
    else:
        parts.append(f'<p class="desc">Shadow maps of {_e(s.get("resolution"))} texels, filter {_e(s.get("filter"))}, bias '
                     f'{_e(_g(s.get("bias"), "m"))}, slope bias {_e(_g(s.get("slope_bias")))}, normal offset '
                     f'{_e(_g(s.get("normal_offset")))} texels, depth {_e(s.get("depth_format"))}; scored on the receivers '
                     "the reference decides (results contract).</p>")
    rows = [[_e(e["index"]), _e(e["type"]), _e(e["receiver_pixels"]), _e(_g(e["texel_world"], "m")), _e(_g(e["acne_rate"])),
             _e(_g(e["leak_rate"])), _e(_g(e["boundary_error_px"]))] for e in lights]
    rows += [[_e(e["index"]), _e(e["type"]), f"unsupported: {_e(e.get('reason', ''))}", "", "", "", ""] for e in others]
    parts.append(_table(["light", "type", "receivers", "texel", "acne rate", "leak rate", "boundary error (px)"], rows, left=2))
    parts.append('<p><span class="sw" style="background:#ff0000"></span>acne (lit in the reference, shadowed here) '
                 '<span class="sw" style="background:#0040ff"></span>leaks (shadowed in the reference, lit here), '
                 "over the reference in grey</p>")
    only = "" if not area else f" (lights {', '.join(str(e['index']) for e in lights)} only; area lights: their own section)"
    figs = [figure_file(out / "reference_shaded.png", f"reference (Mitsuba), shaded{only}"),
            figure_file(out / "raster_shaded.png", f"raster ({result['backend']}), shaded{only}")] \
        if (out / "reference_shaded.png").is_file() else []
    if external and not (out / "raster_shaded.png").is_file():  # no --shaded image
        figs = figs[:1]
    figs += [figure_file(out / f"overlay_L{e['index']}.png",
                         f"light {e['index']} ({e['type']}): acne {_g(e['acne_rate'])}, leak {_g(e['leak_rate'])}")
             for e in lights]
    parts.append('<div class="thumbs">' + "".join(figs) + "</div>")
    from texval.techniques.shadow_map.report_engines import compare_engine_section

    parts.append(compare_engine_section(out, lights))
    return "\n".join(parts)
