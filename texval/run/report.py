"""The report pages: ``report.html`` of a ``texval compare --out`` directory and of a sweep (``texval report DIR``).

Both are the page skeleton of :mod:`texval.kit.html` (self-contained: CSS
inline, images as data URIs, written atomically) around each technique's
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
from texval.kit.html import e, page, write_page


def compare_report(out: Path, result: dict) -> Path:
    """Write ``out/report.html`` for a ``texval compare --out`` or ``texval score --out`` run (see module docstring)."""
    from texval import __version__
    from texval.techniques.registry import TECHNIQUES

    from texval.techniques.base import EXTERNAL

    out = Path(out)
    command = "score" if result["backend"] == EXTERNAL else "compare"  # texval score: images rendered elsewhere
    parts = [f"<h1>texval {command}: {e(result['scene'])} ({e(result['backend'])})</h1>"]
    parts.append(f'<p class="settings">settings: {e(json.dumps(result["settings"]))} · versions: '
                 f'{e(json.dumps(result["versions"]))} · timing (ms): {e(json.dumps(result.get("timing_ms", {})))}</p>')
    for t in TECHNIQUES:
        parts.append(t.compare_section(out, result))
    parts.append(f'<p class="desc"><small>texval {e(__version__)}</small></p>')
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
    from texval.techniques.base import Page
    from texval.techniques.registry import TECHNIQUES

    out_dir = Path(out_dir)
    if not (out_dir / "sweep.csv").is_file():
        raise TexvalError(f"{out_dir}: no sweep.csv (run `texval sweep SCENE --out {out_dir}` first)")
    pg = Page(scene=out_dir.name, files=[t.sweep_csv for t in TECHNIQUES if t.sweep_csv and (out_dir / t.sweep_csv).is_file()])
    sections = [t.sweep_section(out_dir, pg) for t in TECHNIQUES]
    parts = [*pg.head, unsupported_section(out_dir), *sections,
             f'<p class="desc"><small>texval {e(__version__)} · report of {e(out_dir.name)}/sweep.csv</small></p>']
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
    lis = "".join(f"<li><b>{e(x.get('title', x.get('technique')))}</b>: unsupported: {e(x.get('reason', ''))}</li>" for x in items)
    return f'<h2 id="unsupported">Not measured on this scene</h2><ul class="desc">{lis}</ul>'
