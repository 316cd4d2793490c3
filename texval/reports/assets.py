"""The image viewer's script and style sheet, and the page-wide pass over its data blocks (:func:`dedupe`).

Apart from :mod:`texval.reports.viewer`, which renders through :mod:`texval.reports.render`, so that the page
writer can inline them without an import cycle.
"""

from __future__ import annotations

import re

#: A data block as :func:`texval.reports.viewer.block` writes it: its attributes, then its base64 text.
_BLOCK = re.compile(r'(<script type="application/octet-stream" class="tv-data" [^>]*?)data-codec="shuffle-deflate">([^<]*)</script>')


def dedupe(parts: list) -> list:
    """``parts`` (HTML fragments of one page) with each data block's text written once.

    Every block gets ``data-key``, a digest of its text; a later block with the same text (the same image shown by
    two sections: a shaded raster that a technique's own image repeats) keeps its attributes and an empty text,
    which the page takes from the first block with that key."""
    import hashlib

    from markupsafe import Markup

    seen: set = set()

    def one(m):
        key = hashlib.sha1(m.group(2).encode("ascii")).hexdigest()[:20]
        text = "" if key in seen else m.group(2)
        seen.add(key)
        return f'{m.group(1)}data-codec="shuffle-deflate" data-key="{key}">{text}</script>'

    return [Markup(_BLOCK.sub(one, str(p))) if "tv-data" in str(p) else p for p in parts]


def assets() -> tuple[str, str]:
    """The viewer's script and style sheet (package data: ``texval/reports/static/``)."""
    from importlib.resources import files

    root = files("texval.reports") / "static"
    return (root / "viewer.js").read_text(encoding="utf-8"), (root / "viewer.css").read_text(encoding="utf-8")
