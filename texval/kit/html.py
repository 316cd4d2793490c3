"""The HTML kit of texval's reports: numbers for a reader, embedded images, the CSS and the page writer.

Pages are self-contained: the CSS is inline and every image is a base64
``data:`` URI, so a report opens from ``file://`` without a server and can be
mailed or archived as one file. Pages are written atomically
(:func:`write_page`). The HTML itself, escaping included, is the templates'
(:mod:`texval.reports.render`): tables, notes, figures and the page.
"""

from __future__ import annotations

import base64
import math
from pathlib import Path

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:1.5em auto;
max-width:1320px;padding:0 1em;color:#222;line-height:1.4;background:#fff}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}
h3{font-size:1.05em;margin:1.4em 0 .4em}
.desc{color:#444;margin:.2em 0}.settings{font-family:ui-monospace,Menlo,Consolas,monospace;font-size:.85em;
background:#f5f5f5;padding:.5em .7em;border-radius:4px}
.plots{display:flex;flex-wrap:wrap;gap:12px}.plots img{width:640px;max-width:100%;border:1px solid #ddd}
.thumbs{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start}
figure{margin:0;padding:6px;border:1px solid #ddd;border-radius:4px;background:#fafafa;max-width:100%}
figure.thumb img{width:280px;max-width:100%;image-rendering:pixelated;display:block;cursor:zoom-in}
figure.thumb img.zoom{width:auto;max-width:95vw;cursor:zoom-out}
figcaption{font-size:.8em;color:#333;max-width:280px;margin-top:4px}
figure.thumb:has(img.zoom) figcaption{max-width:none}
figure:has(img.wide) figcaption{max-width:none}
img.view{width:400px;max-width:100%;display:block}figure:has(img.view) figcaption{max-width:400px}
table{border-collapse:collapse;font-size:.85em;margin:.4em 0}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}th{background:#eee}
td.l,th.l{text-align:left}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.4em .7em;margin:.5em 0;font-size:.9em}
.warn{background:#fdecea;border:2px solid #c62828;color:#611a15;padding:.6em .9em;margin:.8em 0;border-radius:4px}
.warn strong{color:#b71c1c}.ok{background:#e8f5e9;border-left:4px solid #2e7d32;padding:.4em .7em;margin:.5em 0}
.formula{font-family:ui-monospace,Menlo,Consolas,monospace;background:#f5f5f5;padding:.3em .5em}
.sw{display:inline-block;width:.9em;height:.9em;vertical-align:-.1em;border:1px solid #555;margin:0 .25em}
nav ul{columns:3;font-size:.9em}
"""

SCRIPT = """
window.addEventListener("load", function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++;
  }
  var s = ok + "/" + imgs.length;
  document.body.dataset.imagesOk = s;
  document.title += " [images " + s + "]";
});
document.addEventListener("click", function (e) {
  var t = e.target;
  if (t && t.tagName === "IMG" && t.closest("figure.thumb")) t.classList.toggle("zoom");
});
"""


def is_num(x) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def g(x, unit: str = "", digits: int = 3) -> str:
    """A number for a reader: 3 significant digits, ``—`` for None, yes/no for a bool, with ``unit``."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if is_num(x):
        if x == int(x) and abs(x) < 1e6 and not isinstance(x, float):
            s = str(int(x))
        else:
            s = f"{x:.{digits}g}"
        return s + (f" {unit}" if unit else "")
    return str(x)


def data_uri(data: bytes) -> str:
    """A ``data:`` URI of image bytes (PNG, JPEG, GIF or WebP, by their signature)."""
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        mime = "image/png"
    elif data[:3] == b"\xff\xd8\xff":
        mime = "image/jpeg"
    elif data[:6] in (b"GIF87a", b"GIF89a"):
        mime = "image/gif"
    elif data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        mime = "image/webp"
    else:
        mime = "image/png"
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def write_page(target: Path, doc: str) -> Path:
    """Write an HTML page atomically; :class:`~texval.errors.OutputError` naming the file when it cannot."""
    from texval.kit.io import atomic_write

    return atomic_write(Path(target), doc.encode("utf-8"))
