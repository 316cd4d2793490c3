"""Dump ``texval compare --json --out`` of every library scene at a small view, and diff two dumps.

Used to show that a change to the reference leaves every result equal:
run ``dump`` once with the old code on ``PYTHONPATH`` (a ``git archive``
export of the base commit) and once with the new, then ``diff``::

    git archive BASE texval | tar -x -C /tmp/base
    PYTHONPATH=/tmp/base python benchmarks/compare_equality.py dump /tmp/eq_base
    python benchmarks/compare_equality.py dump /tmp/eq_new
    python benchmarks/compare_equality.py diff /tmp/eq_base /tmp/eq_new

``diff --new-key K`` (repeatable) leaves out the keys K of the second dump's
JSON objects whose counterparts in the first lack them: fields a change adds
(``technique`` in each ``lights`` entry) while every other value stays;
``--new-file PATTERN`` (repeatable) leaves out the files of the second dump
named by the pattern that the first lacks (new outputs, such as the
report viewer's ``pixels_L*.npz``).

``dump`` runs ``texval`` from the code on ``PYTHONPATH`` (the checkout
when unset) in a temporary working folder, so the checkout never shadows a
base export. It copies the scene library to a temporary folder with every camera
resolution divided by ``--shrink`` (default 6: 512 -> 85), runs each
scene's ``compare`` in its own process with an empty cache
(``TEXVAL_CACHE_DIR``), and keeps ``result.json`` (timings removed), the
CSVs and the EXRs of ``--out``. ``diff`` compares JSON values exactly,
CSV files byte for byte (their timing columns dropped) and EXR pixels
exactly; it prints one line per difference and exits 1 if there is any.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "texval" / "scenes" / "library"


def _strip(x):
    """JSON without timings (keys naming ms or timing) and without cache paths."""
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if not ("timing" in k or k.endswith("_ms") or k == "cache")}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def _drop_new(a, b, keys):
    """``b`` without the keys in ``keys`` of its objects whose counterpart in ``a`` lacks them (same paths)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return {k: _drop_new(a.get(k), v, keys) for k, v in b.items() if k in a or k not in keys}
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [_drop_new(x, y, keys) for x, y in zip(a, b)]
    return b


def _small_library(dst: Path, shrink: int) -> list[str]:
    shutil.copytree(LIBRARY, dst)
    names = []
    for p in sorted(dst.glob("*.toml")):
        txt = p.read_text()
        m = re.search(r"resolution\s*=\s*\[(\d+),\s*(\d+)\]", txt)
        if m:
            w, h = (max(8, int(v) // shrink) for v in m.groups())
            txt = txt[: m.start()] + f"resolution = [{w}, {h}]" + txt[m.end():]
            p.write_text(txt)
        names.append(p.stem)
    return names


def dump(out: Path, shrink: int, only: list[str]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        lib = Path(tmp) / "library"
        names = _small_library(lib, shrink)
        for name in names:
            if only and name not in only:
                continue
            dest = out / name
            shutil.rmtree(dest, ignore_errors=True)
            # run in the temporary folder: ``python -m`` puts the working directory first on sys.path, which
            # would shadow the PYTHONPATH of a base export when run from the checkout
            env = {**os.environ, "TEXVAL_CACHE_DIR": str(Path(tmp) / f"cache_{name}"),
                   "PYTHONPATH": os.environ.get("PYTHONPATH") or str(ROOT)}
            cmd = [sys.executable, "-m", "texval", "compare", str(lib / f"{name}.toml"), "--json", "--out", str(dest.resolve())]
            r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp)
            dest.mkdir(parents=True, exist_ok=True)
            (dest / "rc.txt").write_text(f"{r.returncode}\n{r.stderr[-2000:] if r.returncode else ''}")
            if r.returncode == 0:
                (dest / "stdout.json").write_text(json.dumps(_strip(json.loads(r.stdout)), indent=1, sort_keys=True))
            print(name, r.returncode, flush=True)


def _csv_rows(p: Path):
    rows = list(csv.reader(io.StringIO(p.read_text())))
    if not rows:
        return rows
    keep = [i for i, c in enumerate(rows[0]) if not ("timing" in c or c.endswith("_ms"))]
    return [[r[i] for i in keep if i < len(r)] for r in rows]


def _exr(p: Path):
    import OpenImageIO as oiio

    return oiio.ImageInput.open(str(p)).read_image()


def diff(a: Path, b: Path, new_keys=(), new_files=()) -> int:
    import fnmatch

    import numpy as np

    bad = 0
    for da in sorted(x for x in a.iterdir() if x.is_dir()):
        db = b / da.name
        fa = sorted(p.relative_to(da) for p in da.rglob("*") if p.is_file())
        fb = sorted(p.relative_to(db) for p in db.rglob("*") if p.is_file()) if db.exists() else []
        fb = [p for p in fb if p in fa or not any(fnmatch.fnmatch(p.name, g) for g in new_files)]
        if fa != fb:
            print(f"{da.name}: files differ: {sorted(set(fa) ^ set(fb))}")
            bad += 1
        n = 0
        for rel in fa:
            pa, pb = da / rel, db / rel
            if not pb.exists():
                continue
            n += 1
            if rel.name == ".texval-manifest.json":
                same = True  # the files' SHA-256, result.json's (with its timings) among them
            elif rel.suffix == ".json":
                ja, jb = _strip(json.loads(pa.read_text())), _strip(json.loads(pb.read_text()))
                same = ja == _drop_new(ja, jb, set(new_keys))
            elif rel.suffix == ".csv":
                same = _csv_rows(pa) == _csv_rows(pb)
            elif rel.suffix == ".exr":
                xa, xb = _exr(pa), _exr(pb)
                same = xa.shape == xb.shape and np.array_equal(xa, xb, equal_nan=True)
                if not same and xa.shape == xb.shape:
                    m = ~((xa == xb) | (np.isnan(xa) & np.isnan(xb)))
                    print(f"{da.name}/{rel}: {int(m.any(axis=-1).sum())} pixels differ")
            elif rel.suffix in (".html", ".log") or rel.name == "rc.txt":
                same = rel.name != "rc.txt" or pa.read_text() == pb.read_text()
            else:
                same = pa.read_bytes() == pb.read_bytes()
            if not same:
                print(f"{da.name}/{rel}: differs")
                bad += 1
        print(f"{da.name}: {n} files compared", flush=True)
    print("EQUAL" if not bad else f"{bad} differences")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out", type=Path)
    d.add_argument("--shrink", type=int, default=6)
    d.add_argument("--only", nargs="*", default=[])
    f = sub.add_parser("diff")
    f.add_argument("a", type=Path)
    f.add_argument("b", type=Path)
    f.add_argument("--new-key", action="append", default=[], help="a key the second dump's objects may add (repeatable)")
    f.add_argument("--new-file", action="append", default=[],
                   help="a file-name pattern the second dump's outputs may add, such as 'pixels_L*.npz' (repeatable)")
    args = ap.parse_args(argv)
    if args.cmd == "dump":
        dump(args.out, args.shrink, args.only)
        return 0
    return diff(args.a, args.b, args.new_key, args.new_file)


if __name__ == "__main__":
    sys.exit(main())
