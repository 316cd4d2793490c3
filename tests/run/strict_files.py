"""Helpers of the strict-JSON and environment-failure tests: tiny copies of library scenes, and checks of a whole
output directory (every JSON file strict, every EXR header strict, no temporary or staging files)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from texval.kit.io import loads_strict

LIBRARY = Path(__file__).resolve().parents[2] / "texval" / "scenes" / "library"


def tiny_scene(name: str, where: Path, size=(48, 36)) -> Path:
    """Library scene ``name`` with its view shrunk to ``size``, written in ``where`` (its textures and meshes linked)."""
    where.mkdir(parents=True, exist_ok=True)
    text = (LIBRARY / f"{name}.toml").read_text()
    text, n = re.subn(r"(?m)^resolution = \[\d+, \d+\]", f"resolution = [{size[0]}, {size[1]}]", text, count=1)
    assert n == 1, name
    for p in LIBRARY.iterdir():
        if p.suffix != ".toml" and not (where / p.name).exists():
            (where / p.name).symlink_to(p)
    f = where / f"{name}.toml"
    f.write_text(text)
    return f


def reason_siblings(doc, path="") -> list[str]:
    """Where a ``X_reason`` key stands beside an ``X`` that is not null (a reason for a value that was computed)."""
    bad = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            if isinstance(k, str) and k.endswith("_reason") and k[:-7] in doc and doc[k[:-7]] is not None:
                bad.append(f"{path}.{k[:-7]}")
            bad += reason_siblings(v, f"{path}.{k}")
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            bad += reason_siblings(v, f"{path}[{i}]")
    return bad


def check_strict_tree(out: Path) -> list[Path]:
    """Every ``*.json`` under ``out`` parses as strict JSON, with no reason beside a computed value; every EXR's
    texval header attribute that is JSON is strict JSON; returns the JSON files."""
    import OpenImageIO as oiio

    files = sorted(out.rglob("*.json"))
    for f in files:
        doc = loads_strict(f.read_text())
        assert reason_siblings(doc) == [], (f, reason_siblings(doc))
    for f in sorted(out.rglob("*.exr")):
        inp = oiio.ImageInput.open(str(f))
        assert inp is not None, f
        attrs = {a.name: a.value for a in inp.spec().extra_attribs if a.name.startswith("texval:")}
        inp.close()
        for k, v in attrs.items():
            try:
                json.loads(v)
            except ValueError:
                continue  # a plain string attribute
            loads_strict(v)
    return files


def leftovers(out: Path) -> list[str]:
    """Temporary files of the atomic writers and staging directories left in ``out``."""
    return sorted(str(p.relative_to(out)) for p in out.rglob("*")
                  if ".tmp" in p.name or p.name.startswith(".texval-staging-"))
