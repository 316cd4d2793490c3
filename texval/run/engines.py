"""``texval engines``: the engines table, run as one ``texval compare`` per engine, setting and scene.

The table itself (which engines, which settings, the rows, the page) belongs to the technique that declares
``engines_table()`` (the shadow-map technique's module of that name); this driver runs its
plan. Each run's kept result is stored in ``DIR/runs/`` under the digest of its settings and reused by a rerun with
the same settings, so a rerun computes nothing; ``DIR/engines.csv`` and ``DIR/engines.html`` are written atomically.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

from texval.errors import OptionError


def table_module():
    """The engines table of the registry (the technique that declares ``engines_table``)."""
    from texval.techniques.registry import TECHNIQUES

    for t in TECHNIQUES:
        if hasattr(t, "engines_table"):
            return t.engines_table()
    raise OptionError("engines", "no technique of the registry declares an engines table")


def _runner(out: Path, progress):
    from texval.kit.io import atomic_write
    from texval.run.compare import compare

    table = table_module()

    def run(scene, backend, cfgs, bc, echo) -> dict:
        key = json.dumps({"scene": scene.name, "camera": list(scene.camera.resolution), "backend": backend,
                          "configs": {c.__name__: v.to_dict() for c, v in cfgs.items()},
                          "backend_config": bc.to_dict() if bc is not None else None}, sort_keys=True, default=str)
        path = out / "runs" / f"{scene.name}_{backend}_{hashlib.sha256(key.encode()).hexdigest()[:12]}.json"
        if path.is_file():
            doc = json.loads(path.read_text())
            if doc.get("key") == key:
                return {**doc, "echo": tuple(doc["echo"]), "reused": True}
        if progress:
            progress(f"engines: {scene.name} {backend} " + " ".join(str(x) for x in echo))
        doc = {"key": key, "echo": list(echo), **table.keep(compare(scene, backend=backend, configs=cfgs, backend_config=bc))}
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, json.dumps(doc, allow_nan=False))
        return {**doc, "echo": tuple(echo), "reused": False}

    return run


def engines(scene_names, out: Path, *, texels: int = 2048, size: int | None = None, progress=None) -> dict:
    """Every engine on every scene; ``{"rows": [...], "computed": runs computed (0 on a rerun), "files": [...]}``."""
    from texval.kit.io import atomic_write, write_csv
    from texval.scenes import load_scene

    if isinstance(texels, bool) or not isinstance(texels, int) or not 1 <= texels <= 16384:
        raise OptionError("--texels", f"must be an integer in 1..16384, got {texels!r}")
    if size is not None and (isinstance(size, bool) or not isinstance(size, int) or not 8 <= size <= 4096):
        raise OptionError("--size", f"must be an integer in 8..4096, got {size!r}")
    table = table_module()
    scenes = [load_scene(n) for n in scene_names]
    out.mkdir(parents=True, exist_ok=True)
    run = _runner(out, progress)
    rows, computed = [], 0
    for sc in scenes:
        if size is not None:
            w, h = sc.camera.width, sc.camera.height
            sc = replace(sc, camera=replace(sc.camera, resolution=(size, max(1, round(size * h / w)))))
        r, c = table.rows_of_scene(sc, run, texels)
        rows += r
        computed += c
    csv = write_csv(out / "engines.csv", table.COLUMNS, rows)
    html = atomic_write(out / "engines.html", table.page_html(rows, texels, size))
    return {"rows": rows, "computed": computed, "files": [str(csv), str(html)]}
