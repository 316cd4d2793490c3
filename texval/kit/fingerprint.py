"""Fingerprints of texval's own code, for deciding whether earlier results are still valid.

:func:`code_fingerprint` hashes the source files (``.py`` and ``.glsl``)
that compute a result, so that editing any of them invalidates what an
earlier run computed with them (a sweep's unit files,
:mod:`texval.run.sweep`). The files that only present results (the command
line and the HTML report builders) are left out: changing a report does not
change a number.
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


@functools.lru_cache(maxsize=None)
def code_fingerprint() -> str:
    """SHA-256 over the relative path and bytes of every computing source file of the package (cached)."""
    from texval.kit.cache import source_fingerprint

    return source_fingerprint(PACKAGE, ("**/*.py", "**/*.glsl", "**/*.frag", "**/*.vert"), exclude=PRESENTATION_ONLY)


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
