"""Jinja2 rendering of the report pages: one environment, autoescaped, strict.

Every report fragment is a template in ``texval/reports/templates/`` (package
data, shipped in the wheel). The environment escapes every value it prints
(``autoescape=True``), so a scene, object or file name with HTML
metacharacters reaches the page as text; an already rendered fragment passes
through unescaped because :func:`render` returns :class:`markupsafe.Markup`.
An undefined name is an error (``StrictUndefined``), not an empty string.
Jinja2 is imported on the first :func:`render`, that is, only when a report
is written.

Filters: ``g`` (:func:`texval.kit.html.g`, a number for a reader),
``data_uri`` (:func:`texval.kit.html.data_uri`, embedded image bytes).
Macros (``kit.html.j2``): ``table``, ``note``, ``img``, ``figure``.
"""

from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=1)
def environment():
    """The report templates' :class:`jinja2.Environment` (built once)."""
    import jinja2

    from texval.kit.html import data_uri, g, is_num

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("texval.reports", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=False,
    )
    env.filters["g"] = g
    env.filters["data_uri"] = data_uri
    env.tests["num"] = is_num
    return env


def render(name: str, /, **context):
    """Template ``name`` rendered with ``context``, as :class:`markupsafe.Markup` (safe to embed in another)."""
    from markupsafe import Markup

    return Markup(environment().get_template(name).render(**context))


def safe(html: str):
    """``html``, a fragment built by a template or by :mod:`texval.kit.html`, marked as already escaped."""
    from markupsafe import Markup

    return Markup(html)


def page(title: str, parts: list, *, script: bool = False) -> str:
    """A whole self-contained page: the head with the kit's CSS, ``parts`` (empty ones skipped), optionally its script.

    A page with an image viewer (a part holding ``class="tv-viewer"``, :func:`texval.reports.viewer.block`) or
    with clickable plots and table rows (``tv-plot``, ``tv-unit-row``: the sweep page's links to a unit's images)
    gets the viewer's script and style sheet inlined, whatever ``script`` says."""
    from texval.kit.html import CSS, SCRIPT

    parts = [p for p in parts if p]
    viewer_js = viewer_css = ""
    if any(k in str(p) for p in parts for k in ('class="tv-viewer"', 'class="tv-plot', 'class="tv-unit-row"')):
        from texval.reports.assets import assets, dedupe

        viewer_js, viewer_css = assets()
        parts = dedupe(parts)
    return render("page.html.j2", title=title, css=safe(CSS + viewer_css), parts=[safe(p) for p in parts],
                  script=safe(SCRIPT) if script else "", viewer=safe(viewer_js)) + "\n"
