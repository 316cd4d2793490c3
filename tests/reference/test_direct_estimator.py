"""The Dr.Jit direct estimator (texval.reference.direct_estimator) against
the numpy-driven estimator it replaced, and the cost benchmark's smoke run."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from texval.scenes import load_scene
from tolerances import AREA_SIGNIFICANT_MAX
import tolerances as tol

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mi():
    from texval.reference.variants import mitsuba, variant

    if variant() != "llvm_ad_rgb":
        pytest.skip("needs the llvm_ad_rgb variant (libllvm19)")
    return mitsuba()


def _small(scene, w):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, resolution=(w, w)))


def test_transparent_estimator_agrees_with_the_old_one(mi):
    """fence: the Dr.Jit estimator and the numpy one it replaced are two independent estimates of one
    expectation: their difference is within the sum of their variances (Sidak z-test), and the
    image means agree to the noise."""
    from legacy_transparent import render_numpy_direct

    from texval.compare.noise import significant_share
    from texval.reference.radiance import render_transparent_direct

    sc = _small(load_scene("fence"), 80)
    new = render_transparent_direct(sc, spp_per_pass=8, passes=8, seed0=0)
    old_mean, old_var, old_spp = render_numpy_direct(sc, spp_per_pass=8, passes=8, seed0=500)
    assert new.integrator == "texval_direct_transparent" and new.spp == old_spp == 64
    share = significant_share(old_mean, old_var + new.var_of_mean, new.mean, dof=7)
    assert share <= AREA_SIGNIFICANT_MAX, share
    lit = old_mean[..., 0] > 0
    assert abs(new.mean[lit].mean() - old_mean[lit].mean()) / old_mean[lit].mean() < tol.DIRECT_ESTIMATOR_MEAN_REL
    # the slatted shadow is there in both: same pixels dark
    assert np.mean((new.mean[..., 0] == 0) == (old_mean[..., 0] == 0)) > tol.DIRECT_ESTIMATOR_SAME_DARK_MIN


VEIL = """format = 1
name = "veil"
[camera]
position = [0.3, 2.5, 2.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 50.0
resolution = [48, 48]
[[lights]]
type = "point"
position = [0.5, 3.0, 1.0]
intensity = [20.0, 20.0, 20.0]
[materials.floor]
type = "diffuse"
albedo = [0.7, 0.7, 0.7]
[materials.veil]
type = "diffuse"
albedo = [0.2, 0.4, 0.9]
opacity = "half.png"
[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "floor"
[[objects]]
shape = "plane"
size = [1.6, 1.6]
translate = [0.0, 0.6, 0.0]
material = "veil"
"""


def test_half_opaque_veil_agrees_with_the_old_estimator(mi, tmp_path):
    """A uniformly half-opaque plane over a floor: where it is seen, half the samples stop on it and half
    pass to the floor (which it half shadows). The two estimators must agree there, which they do only
    if the walk passes hits with probability t and the surface found is weighted by 1 / (1 - t)."""
    from legacy_transparent import render_numpy_direct
    from PIL import Image

    from texval.compare.noise import significant_share
    from texval.reference.radiance import render_transparent_direct
    from texval.scenes.loader import load_scene_file

    Image.fromarray(np.full((2, 2), 128, np.uint8)).save(tmp_path / "half.png")
    (tmp_path / "veil.toml").write_text(VEIL)
    sc = load_scene_file(tmp_path / "veil.toml")
    new = render_transparent_direct(sc, spp_per_pass=8, passes=8, seed0=0)
    old_mean, old_var, _ = render_numpy_direct(sc, spp_per_pass=8, passes=8, seed0=500)
    share = significant_share(old_mean, old_var + new.var_of_mean, new.mean, dof=7)
    assert share <= AREA_SIGNIFICANT_MAX, share
    # the veil's blue is mixed with the floor's grey: the mean colour of the two agrees per channel
    np.testing.assert_allclose(new.mean.mean(axis=(0, 1)), old_mean.mean(axis=(0, 1)), rtol=tol.DIRECT_ESTIMATOR_MEAN_REL)


def test_passes_are_independent_and_reproducible(mi):
    from texval.reference.direct_estimator import DirectEstimator

    sc = _small(load_scene("fence"), 32)
    est = DirectEstimator(mi, sc)
    a, b, a2 = est.pass_image(1, 4), est.pass_image(2, 4), est.pass_image(1, 4)
    np.testing.assert_array_equal(a, a2)
    assert not np.array_equal(a, b)


def test_benchmark_runs():
    """The cost benchmark runs end to end on a tiny view (its numbers are measured, not tested)."""
    p = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_area_estimator.py"), "--resolution", "24", "--samples", "16",
         "--spp", "4", "--passes", "2", "--repeat", "1", "--json"],
        capture_output=True, text=True, timeout=600,
    )
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert [r["scene"] for r in out["rows"]] == ["area_soft", "area_soft", "fence"]
    for r in out["rows"]:
        assert r["ours_ms"] > 0 and r["mitsuba_ms"] > 0 and r["ratio"] > 0
