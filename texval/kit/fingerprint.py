"""Fingerprints of texval's own code, for deciding whether earlier results are still valid.

:func:`code_fingerprint` hashes the source files (``.py``, the shaders and
the web engines' page scripts) that compute a result, so that editing any of them invalidates what an
earlier run computed with them (a sweep's unit files,
:mod:`texval.run.sweep`). The files that only present results (the command
line and the HTML report builders) are left out: changing a report does not
change a number. :func:`report_fingerprint` hashes them all, the report's
own scripts and templates too: it decides whether a sweep's report is current.
"""

from __future__ import annotations

import functools
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]

#: Package files that only present results: not part of the code fingerprint.
PRESENTATION_ONLY = (
    "cli.py",
    "__main__.py",
    "kit/html.py",
    "reports/plots.py",
    "reports/render.py",
    "run/report.py",
    "run/listing.py",
    "techniques/shadow_map/report.py",
    "techniques/reflection_map/report.py",
    "techniques/radiance_report.py",
    "techniques/light_map/report.py",
)


#: The files that compute: Python, the shaders, and the web engines' page scripts (``rasterized/threejs/page``,
#: ``rasterized/babylon/page``: they draw the engines' frames).
CODE_PATTERNS = ("**/*.py", "**/*.glsl", "**/*.frag", "**/*.vert", "rasterized/*/page/*.js", "rasterized/*/page/*.html")

#: Every source file of the package, the presentation's too: the report's scripts, style sheet and templates.
REPORT_PATTERNS = (*CODE_PATTERNS, "reports/static/*", "reports/templates/*")


@functools.lru_cache(maxsize=None)
def code_fingerprint(base=None) -> str:
    """SHA-256 over the relative path and bytes of every computing source file of the package (cached).

    ``base``: another copy of the package (the tests'); the installed one by default.
    """
    from texval.kit.cache import source_fingerprint

    return source_fingerprint(PACKAGE if base is None else base, CODE_PATTERNS, exclude=PRESENTATION_ONLY)


@functools.lru_cache(maxsize=None)
def report_fingerprint(base=None) -> str:
    """SHA-256 over every source file of the package, the presentation's included (cached).

    A sweep's report is rebuilt on a rerun when this differs from the one that built it (``sweep.json``'s
    ``report_code``): a new texval's report, with numbers that are still current.
    """
    from texval.kit.cache import source_fingerprint

    return source_fingerprint(PACKAGE if base is None else base, REPORT_PATTERNS)


def library_versions(*distributions: str) -> dict:
    """Installed versions of ``distributions`` (None for one that is not installed), without importing them.

    Looked up once a process per tuple of names (each lookup reads the
    installed distributions' metadata: about 10 ms a name); a new dict each call.
    """
    return dict(_library_versions(distributions))


@functools.lru_cache(maxsize=None)
def _library_versions(distributions: tuple) -> tuple:
    from importlib import metadata

    out = {}
    for d in distributions:
        try:
            out[d] = metadata.version(d)
        except metadata.PackageNotFoundError:
            out[d] = None
    return tuple(out.items())
