"""shimmer_rate in ``texval compare`` (temporal stability of cascades).

Independent expectations: a camera moved by 0 m changes no pixel (exactly
0 for the raster and the reference); on ``outdoor``, at a setting where both
fits are free of acne (4 x 1024, practical:0.75, bias 0.05: acne 0.0002 and
0.0005), the stable fit (texel grid fixed in the world, the reason engines
use it) shimmers less than the tight fit, and the reference itself changes
(edges cross pixel centres). Where acne remains, the stable fit's acne
stripes, fixed in the world, move across the pixels and it shimmers more
(README, "Shadow techniques engines ship"): the expectation holds only without acne.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from helpers import ShadowMapConfig
from texval.techniques.shadow_map.evaluate import shimmer


def test_a_camera_that_does_not_move_does_not_shimmer(renderer, scene):
    sc = scene("directional_cube")
    s = shimmer(sc, ShadowMapConfig(resolution=512, bias=0.01, cascades=3), 0, renderer=renderer, step=0.0)
    assert s["shimmer_pixels"] > 10000
    assert (s["shimmer_rate"], s["shimmer_mean"], s["reference_shimmer_rate"], s["shimmer_excess_rate"]) == (0.0, 0.0, 0.0, 0.0)


def test_stable_fit_shimmers_no_more_than_tight_on_outdoor(renderer, scene, reference):
    sc = scene("outdoor")
    ref = reference("outdoor")
    got = {fit: shimmer(sc, ShadowMapConfig(resolution=1024, bias=0.05, cascades=4, split="practical:0.75", cascade_fit=fit), 0,
                        renderer=renderer, ref=ref)
           for fit in ("tight", "stable")}
    assert got["stable"]["shimmer_rate"] < got["tight"]["shimmer_rate"], got
    # the scene itself changes under a 1 cm step (edges move across pixel centres), the same for both fits
    assert got["tight"]["reference_shimmer_rate"] == got["stable"]["reference_shimmer_rate"] > 0


def test_compare_reports_shimmer_for_cascades(scene):
    from texval.run.compare import compare
    from texval.techniques.shadow_map.config import ShadowMapConfig as Shadow
    from texval.techniques.shadow_map.config import ShadowReferenceConfig

    sc = scene("directional_cube")
    cascaded = {Shadow: Shadow(resolution=256, bias=0.02, cascades=2), ShadowReferenceConfig: ShadowReferenceConfig(reference_supersample=0)}
    r = compare(sc, configs=cascaded)
    e = r["lights"][0]
    assert 0 <= e["shimmer_rate"] <= 1 and 0 <= e["reference_shimmer_rate"] <= 1 and e["shimmer_step_m"] == 0.01
    assert r["settings"]["shimmer"] == "auto" and "shimmer" in r["timing_ms"]
    # auto: a single map is not measured; off: nothing
    single = compare(sc, configs={**cascaded, Shadow: Shadow(resolution=256, bias=0.02)})
    assert "shimmer_rate" not in single["lights"][0]
    off = compare(sc, configs={**cascaded, ShadowReferenceConfig: ShadowReferenceConfig(reference_supersample=0, shimmer="off")})
    assert "shimmer_rate" not in off["lights"][0]


def test_shimmer_on_needs_a_directional_light(tmp_path):
    p = subprocess.run([sys.executable, "-m", "texval", "compare", "spot_cube", "--shimmer", "on", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().splitlines()[-1] == ("texval: error: option --shimmer: on applies to directional lights; "
                                                 "scene 'spot_cube' measures none"), p.stderr


def test_sweep_shimmer_of_a_cascaded_unit_is_compares(renderer, scene, reference):
    """The sweep's summary entry carries the shimmer of its best bias, equal to the compare path's at that bias."""
    from texval.techniques.shadow_map.evaluate import moved_camera
    from texval.reference import render_reference
    from texval.techniques.shadow_map.sweep import Unit, reference_payload, run_unit

    sc = scene("directional_cube")
    ref = reference("directional_cube")
    moved = render_reference(moved_camera(sc), lights=[0], shaded=False, supersample=0, depth_complexity=False)
    unit = Unit("moderngl", 0, 256, 0.0, 0.0, "none", "d24", cascades=3, cascade_fit="stable")
    out = run_unit(sc, unit, [0.01, 0.04], reference_payload(ref, 0, moved), renderer, base=ShadowMapConfig(), images=False)
    got = out["summary"]["shimmer"]
    want = shimmer(sc, unit.settings(ShadowMapConfig(), got["bias"]), 0, renderer=renderer, ref=ref)
    assert got["bias"] == out["summary"]["best"]["bias"]
    for k in ("shimmer_rate", "reference_shimmer_rate", "shimmer_excess_rate", "shimmer_pixels"):
        assert got[k] == pytest.approx(want[k], rel=1e-11), k
