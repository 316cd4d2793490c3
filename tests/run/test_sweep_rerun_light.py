"""A sweep rerun whose units are all complete starts no renderer: neither Mitsuba nor a GL backend is imported.

Nor, with ``--quiet``, rich: its console costs start-up (about 20 ms of a
rerun's 0.3-0.6 s) and the lines it would print are plain text.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

LIBRARY = Path(__file__).resolve().parents[2] / "texval" / "scenes" / "library"
#: What a rerun of complete units must not import (each starts a renderer or costs seconds).
RENDERERS = ("mitsuba", "drjit", "moderngl", "pyrender", "OpenGL", "trimesh", "playwright")
#: What a quiet rerun needs no more than the renderers: rich (no progress bar; its lines are plain text).
HEAVY = (*RENDERERS, "rich")

RUN = """
import json, sys
from texval.cli import main
rc = main(["sweep", sys.argv[1], "--out", sys.argv[2], "--quiet", "--bias", "0.01,0.02", "--resolution", "128"])
print(json.dumps({"rc": rc, "loaded": [m for m in %r if m in sys.modules]}))
""" % (HEAVY,)


def _run(scene, out, env):
    p = subprocess.run([sys.executable, "-c", RUN, str(scene), str(out)], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    assert f"texval: wrote {out / 'sweep.csv'}, summary.json, report.html" in p.stderr.splitlines()
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_complete_sweep_rerun_imports_no_renderer(tmp_path):
    text = re.sub(r"resolution = \[\d+, \d+\]", "resolution = [48, 48]", (LIBRARY / "spot_cube.toml").read_text(), count=1)
    scene = tmp_path / "spot_small.toml"
    scene.write_text(text)
    env = {**os.environ, "TEXVAL_CACHE_DIR": str(tmp_path / "cache")}
    first = _run(scene, tmp_path / "s", env)
    assert first["rc"] == 0 and {"mitsuba", "moderngl"} <= set(first["loaded"])  # the check can see them
    again = _run(scene, tmp_path / "s", env)
    assert again == {"rc": 0, "loaded": []}
