"""Moving the light compiles no new ray-tracing kernel: light positions and box corners are kernel inputs, not literals.

In a fresh process with an empty Dr.Jit kernel cache, the reference of
spot_cube (V*, V*_ss, caster counts) is rendered, then that of spot_cube
with its light moved; Dr.Jit's kernel history lists the kernels of the
second render that were neither in memory nor on disk (compiled). With
literals written into the code (before ``mitsuba_kit.opaque``) 10 were
compiled again, 9 of them ray-tracing kernels of 170-250 operations; now at
most two of 14 operations. The shaded image is left
out: Mitsuba's spot emitter holds its position as a literal, so its
522-operation kernel is compiled again for a moved light.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CODE = """
import json
from dataclasses import replace
import numpy as np
from texval.scenes import load_scene
from texval.reference.variants import mitsuba
from texval.reference.render import render_reference
mi = mitsuba()
import drjit as dr
sc = load_scene("spot_cube")
sc = replace(sc, camera=replace(sc.camera, resolution=(24, 24)))
render_reference(sc, shaded=False, supersample=2, depth_complexity=True)
lt = sc.lights[0]
moved = replace(sc, lights=(replace(lt, position=lt.position + np.array([0.3, 0.1, -0.2])),))
dr.set_flag(dr.JitFlag.KernelHistory, True)
dr.kernel_history()
render_reference(moved, shaded=False, supersample=2, depth_complexity=True)
jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
print(json.dumps({"kernels": len(jit), "compiled": [k["operation_count"] for k in jit if not k["cache_hit"]]}))
"""


def test_moving_the_light_compiles_no_new_kernel(tmp_path):
    from texval.reference.variants import variant

    if variant() != "llvm_ad_rgb":
        pytest.skip("kernels are compiled by the llvm_ad_rgb variant only")
    env = {**os.environ, "DRJIT_CACHE_DIR": str(tmp_path / "kernels"), "TEXVAL_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout.strip().splitlines()[-1])
    #: the ray-tracing kernels have hundreds of operations; a copy of numpy inputs has 14
    assert got["kernels"] > 5 and len(got["compiled"]) <= 2 and max(got["compiled"], default=0) <= 20, got
