"""The loader's box and icosphere equal trimesh's, bit for bit (trimesh is the independent expectation)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from texval.scenes import primitives


@pytest.mark.parametrize("subdivisions", [0, 1, 2, 3, 4, 5])
def test_icosphere_is_trimesh_icosphere(subdivisions):
    trimesh = pytest.importorskip("trimesh")
    t = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v, f = primitives.icosphere(subdivisions)
    assert v.dtype == np.float64 and f.dtype == np.int64
    assert np.array_equal(v, np.asarray(t.vertices)) and np.array_equal(f, np.asarray(t.faces))
    assert len(f) == 20 * 4**subdivisions and len(v) == 10 * 4**subdivisions + 2


@pytest.mark.parametrize("extents", [(1.0, 1.0, 1.0), (0.3, 1e-7, 5.5), (2, 3, 4)])
def test_box_is_trimesh_box(extents):
    trimesh = pytest.importorskip("trimesh")
    b = trimesh.creation.box(extents=extents)
    v, f = primitives.box(extents)
    assert np.array_equal(v, np.asarray(b.vertices)) and np.array_equal(f, np.asarray(b.faces))


def test_library_scene_of_boxes_and_spheres_loads_without_trimesh(tmp_path):
    code = ("import sys; from texval.scenes import load_scene; s = load_scene('spot_cube'); "
            "assert len(s.objects) > 1; print('trimesh' in sys.modules)")
    env = {**os.environ, "TEXVAL_CACHE_DIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert r.stdout.strip() == "False"
