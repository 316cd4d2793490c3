"""The report pages: ``report.html`` of a ``texval compare --out`` directory and of a sweep (``texval report DIR``).

Both are the page template of :mod:`texval.reports.render` (self-contained:
CSS inline, images as data URIs, written atomically) around each technique's
section, in registry order:

``compare_report``
    a heading, the settings, versions and timings, then each technique's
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
             render("run_compare_settings.html.j2", settings=json.dumps(result["settings"]),
                    versions=json.dumps(result["versions"]), timing=json.dumps(result.get("timing_ms", {})))]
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
    parts = [*pg.head, unsupported_section(out_dir), *sections, render("run_footer.html.j2", version=__version__, csv=out_dir.name)]
    return write_page(out_dir / "report.html", page(f"texval sweep: {pg.scene}", parts, script=True))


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
