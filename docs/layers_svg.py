"""Draw texval's layers as ``docs/images/layers.svg`` from the import-linter contract in pyproject.toml.

Run ``python docs/layers_svg.py`` after changing the layers contract; ``tests/test_docs.py`` checks that
the drawing equals what this script makes from the contract, so the picture cannot drift from the code.
"""

from __future__ import annotations

import sys
import tomllib
from html import escape
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "images" / "layers.svg"

# what each layer holds (the module docstrings say more); a module missing here is drawn with its name alone
ROLES = {
    "texval.__main__": "python -m texval",
    "texval.cli": "the command line: options generated from the configs",
    "texval.run": "generic drivers: compare, sweep (one unit loop) + Dask, report pages, bench, listing",
    "texval.techniques": "protocol, registry, session; one folder per technique",
    "texval.compare": "metrics any technique uses",
    "texval.reports": "plots",
    "texval.reference": "Mitsuba 3 ground truth",
    "texval.rasterized": "forward renderer, backends, pyrender, three.js",
    "texval.scenes": "the scene model, loaders, glTF, library",
    "texval.kit": "io, cache, images, html, options, outputs, axes",
    "texval.errors": "exceptions",
    "texval.conventions": "shared conventions",
    "texval.results": "typed frames",
}

WIDTH, ROW_H, BOX_H, GAP, MARGIN = 900, 74, 50, 14, 20


def layers(pyproject: Path = ROOT / "pyproject.toml") -> list[list[str]]:
    """The layers of the contract, top first, each a list of independent modules."""
    config = tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["importlinter"]
    contract = next(c for c in config["contracts"] if c["type"] == "layers")
    return [[m.strip() for m in layer.split("|")] for layer in contract["layers"]]


def svg(rows: list[list[str]]) -> str:
    """The drawing: one row of boxes per layer, an arrow from each layer to the one below it."""
    height = MARGIN * 2 + ROW_H * len(rows) - (ROW_H - BOX_H)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
        f'viewBox="0 0 {WIDTH} {height}" font-family="sans-serif">',
        "<title>texval's layers: each imports only the layers below it</title>",
        '<defs><marker id="a" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="8" markerHeight="8" '
        'orient="auto"><path d="M0 0 L10 5 L0 10 z" fill="#555"/></marker></defs>',
    ]
    inner = WIDTH - 2 * MARGIN
    for i, row in enumerate(rows):
        y = MARGIN + i * ROW_H
        w = (inner - GAP * (len(row) - 1)) / len(row)
        for j, module in enumerate(row):
            x = MARGIN + j * (w + GAP)
            parts.append(f'<rect x="{x:.1f}" y="{y}" width="{w:.1f}" height="{BOX_H}" rx="6" '
                         'fill="#e8eef7" stroke="#4a6fa5"/>')
            cx = x + w / 2
            parts.append(f'<text x="{cx:.1f}" y="{y + 21}" text-anchor="middle" font-size="15" '
                         f'font-weight="bold" fill="#1d3557">{escape(module)}</text>')
            parts.append(f'<text x="{cx:.1f}" y="{y + 40}" text-anchor="middle" font-size="11.5" '
                         f'fill="#333">{escape(ROLES.get(module, ""))}</text>')
        if i + 1 < len(rows):
            x = MARGIN + 40
            parts.append(f'<line x1="{x}" y1="{y + BOX_H + 2}" x2="{x}" y2="{y + ROW_H - 4}" '
                         'stroke="#555" stroke-width="1.5" marker-end="url(#a)"/>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def main(argv: list[str]) -> int:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(svg(layers()), encoding="utf-8")
    print(OUT)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
