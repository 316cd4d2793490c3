"""The report pages: ``report.html`` of a ``texval compare --out`` directory and of a sweep (``texval report DIR``).

Both are the page template of :mod:`texval.reports.render` (self-contained:
CSS inline, images as data URIs, written atomically) around each technique's
section, in registry order:

``compare_report``
    a heading, the header (:func:`compare_header`: the settings that differ
    from their defaults, the versions and the timings, every setting behind a
    disclosure), then each technique's
    ``compare_section`` (shadows, reflections, the textured techniques).
``build_report``
    the sweep page: what the techniques add to its head (the heading and the
    banners of the first one with results), then each technique's
    ``sweep_section``, from the files the sweep wrote in the directory (the
    techniques ``sweep.json`` lists as ``unsupported`` first, each with its
    reason). The
    page ends with a small script that, on ``load``, counts the images that
    decoded and sets ``document.body.dataset.imagesOk = "N/M"`` and appends
    ``" [images N/M]"`` to the title, so a headless browser can check it.
"""

from __future__ import annotations

import json
from pathlib import Path

from texval.errors import TexvalError
from texval.kit.html import write_page


def compare_report(out: Path, result: dict) -> Path:
    """Write ``out/report.html`` for a ``texval compare --out`` or ``texval score --out`` run (see module docstring)."""
    from texval import __version__
    from texval.techniques.registry import TECHNIQUES

    from texval.techniques.base import EXTERNAL

    from texval.reports.render import page, render

    out = Path(out)
    command = "score" if result["backend"] == EXTERNAL else "compare"  # texval score: images rendered elsewhere
    parts = [render("run_compare_head.html.j2", command=command, scene=result["scene"], backend=result["backend"]),
             compare_header(result)]
    for t in TECHNIQUES:
        parts.append(t.compare_section(out, result))
    parts.append(render("run_footer.html.j2", version=__version__, csv=""))
    return write_page(out / "report.html", page(f"texval {command}: {result['scene']}", parts))


def build_report(out_dir: Path) -> Path:
    """Write ``out_dir/report.html`` from the files a sweep wrote in ``out_dir``.

    Raises
    ------
    TexvalError
        When ``out_dir/sweep.csv`` (the sweep's table, always written) is
        missing or unreadable. Missing optional files give a visible note in
        the report instead.
    """
    from texval import __version__
    from texval.reports.render import page, render
    from texval.techniques.base import Page
    from texval.techniques.registry import TECHNIQUES

    out_dir = Path(out_dir)
    if not (out_dir / "sweep.csv").is_file():
        raise TexvalError(f"{out_dir}: no sweep.csv (run `texval sweep SCENE --out {out_dir}` first)")
    pg = Page(scene=out_dir.name, files=[t.sweep_csv for t in TECHNIQUES if t.sweep_csv and (out_dir / t.sweep_csv).is_file()])
    sections = [t.sweep_section(out_dir, pg) for t in TECHNIQUES]
    parts = [*pg.head, sweep_header(out_dir, pg.files), unsupported_section(out_dir), *sections,
             render("run_footer.html.j2", version=__version__, csv=out_dir.name)]
    return write_page(out_dir / "report.html", page(f"texval sweep: {pg.scene}", parts, script=True))


def _values_text(values) -> str:
    return ",".join(value_text(v) for v in values)


def sweep_header(out_dir: Path, csv_files) -> str:
    """The sweep page's settings block, from ``sweep.json``: the options given other values than their defaults
    as a table (option, default, values swept), every option behind a ``<details>``, the versions, and the
    timings: the median and the largest value of every ``*_ms`` column of the techniques' CSVs in ``csv_files``
    (a CSV row is not always a unit: a shadow unit's map gives a row per bias). "" for a directory whose
    ``sweep.json`` has no settings (an older sweep's)."""
    import csv
    import statistics

    from texval.reports.render import render

    try:
        stamp = json.loads((Path(out_dir) / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    if not isinstance(stamp, dict) or not isinstance(stamp.get("settings"), list):
        return ""
    every = [[r["setting"], value_text(r["default"]), "(default)" if r["values"] is None else _values_text(r["values"])]
             for r in stamp["settings"]]
    changed = [row for row in every if row[2] != "(default)" and row[2] != row[1]]
    timing = []
    for name in csv_files:
        try:
            with open(Path(out_dir) / name, newline="", encoding="utf-8") as f:
                rows = list(csv.DictReader(f))
        except (OSError, csv.Error):
            continue
        for col in (rows[0].keys() if rows else ()):
            if col.endswith("_ms"):
                vals = sorted(float(r[col]) for r in rows if r.get(col) not in (None, ""))
                if vals:
                    timing.append(f"{name} {col} {statistics.median(vals):.1f} / {vals[-1]:.1f}")
    return render("run_sweep_settings.html.j2", rows=changed, every=every, backends=", ".join(stamp.get("backends", [])),
                  units=stamp.get("units"), versions=" · ".join(f"{k} {v}" for k, v in (stamp.get("versions") or {}).items()),
                  timing=" · ".join(timing))


def unsupported_section(out_dir: Path) -> str:
    """The sweep page's list of the techniques that ran no units on this scene, with the reasons (``sweep.json``)."""
    try:
        doc = json.loads((Path(out_dir) / "sweep.json").read_text())
    except (OSError, ValueError):
        return ""
    items = doc.get("unsupported") if isinstance(doc, dict) else None
    if not items:
        return ""
    from texval.reports.render import render

    return render("run_unsupported.html.j2", items=[{"title": x.get("title", x.get("technique")), "reason": x.get("reason", "")}
                                                     for x in items])


# -- the settings that differ from their defaults (the terminal's table and the report's header) ----------------------

#: A setting the command line does not set (what the run derived for the scene): no default to differ from.
DERIVED = "derived"


def setting_defaults(backend: str) -> dict:
    """The defaults of the settings a result records, by key: every option group's config constructed with no
    arguments (:func:`texval.techniques.registry.option_groups`), then the own config of ``backend`` (if it has
    one), whose fields that take a technique option's value (``shared``) keep that option's default. A nested
    dict value is matched to the config whose fields are its keys: :func:`setting_rows`."""
    from texval.kit.options import fields_dict, options
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import option_groups

    out: dict = {}
    for cls in option_groups():
        for k, v in fields_dict(cls()).items():
            out.setdefault(k, v)
    entry = BACKENDS.get(backend)
    own = entry.config_class() if entry is not None and entry.config is not None else None
    if own is not None:
        shared = {f.name for f, o in options(own) if o.shared}
        out.update({k: v for k, v in fields_dict(own()).items() if k not in shared or k not in out})
    return out


def _config_defaults() -> list[dict]:
    """Every option group's and backend config's defaults (``to_dict()`` of the config made with no arguments)."""
    from texval.kit.options import fields_dict
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import option_groups

    classes = [*option_groups(), *(b.config_class() for b in BACKENDS.values() if b.config is not None)]
    return [fields_dict(c()) for c in classes]


def _same(a, b) -> bool:
    """Equal as the JSON records them: a tuple default equals the list it is written as; a bool is not a number."""
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    return a == b


def setting_rows(result: dict, *, every: bool = False) -> list[tuple[str, object, object]]:
    """``(key, default, value)`` of each setting of ``result`` that differs from its default (every setting with
    ``every``), in the result's order.

    The settings are ``result["settings"]`` (defaults: :func:`setting_defaults`) and each
    ``result["NAME_settings"]`` a technique adds (its keys are written ``NAME_settings.key`` and its defaults
    are those of the config sharing the most keys with it). A dict value ``KEY: {...}`` is one row per key
    (``KEY.field``) when a config has exactly those fields, else one row. A setting without a default
    (:data:`DERIVED`: what the run derived, not an option's value, such as the maps each light used) is listed
    only with ``every``.
    """
    configs = _config_defaults()
    rows = []

    def add(key, value, default):
        if every or (default is not DERIVED and not _same(value, default)):
            rows.append((key, default, value))

    for name in ("settings", *(k for k in result if k.endswith("_settings"))):
        values = result.get(name) or {}
        if name == "settings":
            prefix, defaults = "", setting_defaults(result.get("backend", ""))
        else:
            prefix, defaults = f"{name}.", max(configs, key=lambda d: len(set(d) & set(values)), default={})
        for k, v in values.items():
            sub = next((d for d in configs if set(d) == set(v)), None) if isinstance(v, dict) else None
            if sub is not None:
                for kk, vv in v.items():
                    add(f"{prefix}{k}.{kk}", vv, sub[kk])
            else:
                add(prefix + k, v, defaults.get(k, DERIVED))
    return rows


def value_text(x) -> str:
    """A setting's value as the tables show it: numbers with ``g``, on/off, ``a,b`` lists, compact JSON otherwise."""
    if x is DERIVED:
        return "(derived)"
    if isinstance(x, bool):
        return "on" if x else "off"
    if isinstance(x, float):
        return f"{x:g}"
    if x is None:
        return "-"
    if isinstance(x, (list, tuple)) and all(isinstance(v, (int, float, str)) and not isinstance(v, bool) for v in x):
        return ",".join(value_text(v) for v in x)
    if isinstance(x, (dict, list, tuple)):
        return json.dumps(x, separators=(",", ":"))
    return str(x)


def compare_header(result: dict) -> str:
    """The report's first block: the settings that differ from their defaults as a table (or a line saying that
    all are at their defaults), the versions and the timings, and every setting behind a ``<details>``."""
    from texval.reports.render import render

    def cells(rows):
        return [[k, value_text(d), value_text(v)] for k, d, v in rows]

    return render("run_compare_settings.html.j2", rows=cells(setting_rows(result)),
                  every=cells(setting_rows(result, every=True)),
                  versions=" · ".join(f"{k} {v}" for k, v in result.get("versions", {}).items()),
                  timing=" · ".join(f"{k} {v:.1f}" for k, v in result.get("timing_ms", {}).items()))
