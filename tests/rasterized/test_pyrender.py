"""The pyrender peer backend against the reference and moderngl (see texval.rasterized.pyrender_backend)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import tolerances as tol
from helpers import build_result
from helpers import ShadowMapConfig


CUBES = ["spot_cube", "directional_cube"]
SPOT_ACNE_REASON = (
    "pyrender's fixed bias is max(0.001 (1 - n.l), 1e-4) / w in window depth and its spot map's near plane is "
    "0.01 x the scene diagonal (14.2 m here): on the floor that is a median 8.4 mm of depth against a 7.3 mm texel, "
    "while its 3 x 3 bilinear PCF compares depths up to 2 texels (about 11 mm) away, so about 8 % of lit receivers "
    "fall below V = 0.5; test_extraction_reproduces_pyrender_shader shows this is pyrender's shader, not the extraction"
)


@pytest.fixture(scope="module")
def pyr():
    from texval.rasterized.pyrender_backend import PyrenderRenderer

    r = PyrenderRenderer()
    yield r
    r.release()


@pytest.fixture(scope="module")
def frames(pyr, renderer, scene):
    """Per cube scene: (pyrender frame with its maps, moderngl frame), both at the default settings."""
    cfg = ShadowMapConfig()
    out = {}
    for name in CUBES:
        sc = scene(name)
        out[name] = (pyr.render(sc, cfg, lights=[0], keep_maps=True), renderer.render(sc, cfg, lights=[0]))
    return out


def entry(scene, reference, name, frame, backend):
    return build_result(scene(name), backend, ShadowMapConfig(), reference(name), frame, [0])["lights"][0]


@pytest.mark.parametrize("name", CUBES)
def test_status_leak_and_receivers(frames, scene, reference, name):
    fp, fm = frames[name]
    e = entry(scene, reference, name, fp, "pyrender")
    assert e["status"] == "ok", e
    assert e["leak_rate"] < tol.PYRENDER_LEAK_MAX, e
    # receiver_pixels and boundary_pixels come from the reference alone (equal for every backend by
    # construction); test_shadows_e2e.py::test_receiver_pixels_follow_the_contract checks them independently
    assert fp.backend == "pyrender"
    # coverage and ids come from a pixel-centre (MSAA off) render: they agree with moderngl's G-buffer
    assert np.count_nonzero((fp.object_id >= 0) != (fm.object_id >= 0)) <= tol.PYRENDER_COVERAGE_DIFF_MAX * fp.object_id.size
    both = (fp.object_id >= 0) & (fp.object_id == fm.object_id)
    assert np.nanmax(np.abs(fp.position[both] - fm.position[both])) < tol.PYRENDER_POSITION_TOL_M


def test_timings_against_the_wall_clock(pyr, scene):
    """pyrender's timings: each part within the render's wall time, the shadow pass inside its visibility render."""
    sc = scene("spot_cube")
    cfg = ShadowMapConfig()
    pyr.render(sc, cfg, lights=[0])
    t0 = time.perf_counter()
    f = pyr.render(sc, cfg, lights=[0])
    wall = (time.perf_counter() - t0) * 1e3
    tm = f.timing_ms
    assert 0 < f.light(0).pass_ms == tm["depth_pass_0"] <= tm["visibility_0"], tm
    assert 0 < tm["seg"] + tm["visibility_0"] + tm["frame"] <= tm["total"] <= wall, (tm, wall)
    assert tm["total"] >= tol.TIMING_FRAME_MIN_SHARE * wall, (tm, wall)


@pytest.mark.parametrize("name,low,high", [("spot_cube", 0.05, 0.15), ("directional_cube", 0.0, tol.PYRENDER_ACNE_MAX)])
def test_acne(frames, scene, reference, name, low, high):
    """pyrender's acne: low on directional_cube; on spot_cube about 8 %, its own fixed bias (SPOT_ACNE_REASON)."""
    e = entry(scene, reference, name, frames[name][0], "pyrender")
    assert low <= e["acne_rate"] < high, (e, SPOT_ACNE_REASON)


def emulate_shadow_calc(fp, sc, mask) -> np.ndarray:
    """pyrender's mesh.frag shadow_calc in numpy at ``mask`` pixels of the floor (normal +y), from its own map."""
    lf = fp.light(0)
    light = sc.lights[0]
    dmap = lf.extra["shadow_map_depth"]
    R = dmap.shape[0]
    origin = sc.camera.position
    rel = fp.position[mask] - origin
    h = np.c_[rel, np.ones(len(rel))] @ lf.extra["light_matrix"].T
    lc = h[:, :3] / h[:, 3:4] * 0.5 + 0.5
    if light.type == "spot":
        l = (light.position - origin) - rel
    else:
        l = np.broadcast_to(-light.direction, rel.shape)
    l = l / np.linalg.norm(l, axis=1, keepdims=True)
    nl = np.clip(l[:, 1], 0.0, 1.0)
    cmp = lc[:, 2] - np.maximum(0.001 * (1.0 - nl), 0.0001) / h[:, 3]

    def lit_fraction_of(uv):
        f = np.modf(uv * R + 0.5)[0]
        c = np.floor(uv * R + 0.5) / R

        def shadowed(off):
            ij = np.floor((c + off) * R).astype(np.int64) % R  # GL_NEAREST, GL_REPEAT
            return (cmp > dmap[ij[:, 1], ij[:, 0]]).astype(float)

        t = 1.0 / R
        lb, lt, rb, rt = shadowed([0, 0]), shadowed([0, t]), shadowed([t, 0]), shadowed([t, t])
        a = lb + (lt - lb) * f[:, 1]
        b = rb + (rt - rb) * f[:, 1]
        return a + (b - a) * f[:, 0]

    shadow = sum(lit_fraction_of(lc[:, :2] + np.array([x, y]) / R) for x in (-1, 0, 1) for y in (-1, 0, 1)) / 9.0
    shadow[lc[:, 2] > 1.0] = 0.0
    return 1.0 - shadow


@pytest.mark.parametrize("name", CUBES)
def test_extraction_reproduces_pyrender_shader(frames, scene, reference, name):
    """V from the two 8-bit renders equals pyrender's shadow_calc evaluated independently from its own map."""
    fp, _ = frames[name]
    sc = scene(name)
    rl = reference(name).light(0)
    floor = rl.receivers & (fp.object_id == 0) & np.isfinite(fp.light(0).visibility)
    assert floor.sum() > 100000
    v_emul = emulate_shadow_calc(fp, sc, floor)
    v_ext = fp.light(0).visibility[floor]
    dv = np.abs(v_emul - v_ext)
    assert (dv < tol.PYRENDER_EMULATION_DV).mean() >= tol.PYRENDER_EMULATION_SHARE, (dv.mean(), np.quantile(dv, 0.99))
    assert ((v_emul >= 0.5) == (v_ext >= 0.5)).mean() >= tol.PYRENDER_EMULATION_SHARE
    # the acne rates on the floor (lit reference pixels below 0.5) agree too
    lit = rl.visibility[floor] > 0.5
    assert abs(((v_emul < 0.5) & lit).sum() - ((v_ext < 0.5) & lit).sum()) <= tol.PYRENDER_EMULATION_ACNE_DIFF * lit.sum()


@pytest.mark.parametrize("name", ["directional_cube"])
def test_v_agrees_with_moderngl(frames, reference, name):
    fp, fm = frames[name]
    rec = reference(name).light(0).receivers
    vp = np.nan_to_num(fp.light(0).visibility, nan=1.0)
    vm = np.nan_to_num(fm.light(0).visibility, nan=1.0)
    assert ((vp >= 0.5) == (vm >= 0.5))[rec].mean() >= tol.PYRENDER_AGREE_MIN


@pytest.mark.parametrize("name", CUBES)
def test_disagreement_with_moderngl_is_explained(frames, reference, name):
    """Where the two disagree: pyrender self-shadows a lit pixel (its acne), or moderngl is the one wrong, or the
    pixel is within 3 px of a reference shadow edge (pyrender's texels are coarser and its PCF wider)."""
    from texval.compare.shadow import boundary_distance

    fp, fm = frames[name]
    rl = reference(name).light(0)
    rec, vref = rl.receivers, rl.visibility > 0.5
    vp = np.nan_to_num(fp.light(0).visibility, nan=1.0) >= 0.5
    vm = np.nan_to_num(fm.light(0).visibility, nan=1.0) >= 0.5
    dis = rec & (vp != vm)
    near_edge = boundary_distance(vref, mask=rec) <= 3.0
    explained = (vref & ~vp) | (vm != vref) | near_edge
    assert (dis & ~explained).sum() <= tol.PYRENDER_UNEXPLAINED_SHARE * dis.sum() + tol.PYRENDER_UNEXPLAINED_PX, (dis.sum(), (dis & ~explained).sum())


def test_point_light_unsupported(pyr, scene, reference):
    sc = scene("point_ring")
    fp = pyr.render(sc, ShadowMapConfig(resolution=512))
    lf = fp.light(0)
    assert lf.status == "unsupported" and lf.visibility is None
    assert "point" in lf.reason and "pyrender" in lf.reason
    e = build_result(sc, "pyrender", ShadowMapConfig(resolution=512), reference("point_ring"), fp, [0])["lights"][0]
    assert e["status"] == "unsupported" and e["reason"] == lf.reason
    # the ordinary frame is still rendered (and timed within the call: test_timings_against_the_wall_clock)
    assert fp.shaded is not None and 0 < fp.timing_ms["frame"] <= fp.timing_ms["total"]


def test_resolution_changes_the_map(pyr, scene):
    import pyrender

    sc = scene("spot_cube")
    tw = {}
    for R in (512, 1024, 2048):
        fp = pyr.render(sc, ShadowMapConfig(resolution=R), lights=[0])
        lf = fp.light(0)
        assert lf.extra["shadow_map"]["width"] == lf.extra["shadow_map"]["height"] == R  # as GL reports it
        assert pyr.scene_light(0).shadow_texture.width == R
        assert fp.meta["settings"]["resolution"] == R
        tw[R] = np.nanmedian(lf.texel_world)
        # the module attributes are set for the render only
        assert pyrender.light.SHADOW_TEX_SZ == pyrender.renderer.SHADOW_TEX_SZ == pyrender.constants.SHADOW_TEX_SZ == 2048
    assert tw[512] == pytest.approx(4 * tw[2048], rel=1e-5)
    assert tw[1024] == pytest.approx(2 * tw[2048], rel=1e-5)


def test_settings_are_fixed(frames):
    s = frames["spot_cube"][0].meta["settings"]
    assert s["bias"] == "fixed" and s["slope_bias"] == "fixed" and s["normal_offset"] == "fixed"
    assert s["filter"] == "pyrender-pcf3-bilinear"
    assert s["depth_format"] == "d24"
    assert s["resolution"] == 2048
    assert frames["spot_cube"][0].meta["msaa_samples"] == 4


def test_gl_contexts_coexist(renderer, scene):
    """A moderngl frame is the same before and after pyrender renders and after a pyrender renderer is released."""
    from texval.rasterized.pyrender_backend import PyrenderRenderer

    sc = scene("spot_cube")
    cfg = ShadowMapConfig(resolution=512)
    before = renderer.render(sc, cfg, lights=[0]).light(0).visibility
    r = PyrenderRenderer()
    r.render(sc, cfg, lights=[0])
    after = renderer.render(sc, cfg, lights=[0]).light(0).visibility
    r.release()
    released = renderer.render(sc, cfg, lights=[0]).light(0).visibility
    r2 = PyrenderRenderer()  # the shared EGL display was not terminated
    again = r2.render(sc, cfg, lights=[0]).light(0).visibility
    r2.release()
    assert np.array_equal(before, after, equal_nan=True)
    assert np.array_equal(before, released, equal_nan=True)
    assert np.isfinite(again).sum() > 0


def _run(code: str, env=None) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    e.update(env or {})
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=e, timeout=60)


def test_import_sets_no_platform():
    p = _run(
        """
        import os, sys
        import texval, texval.rasterized.pyrender_backend, texval.techniques.shadow_map.entry
        print("PYOPENGL_PLATFORM" in os.environ, any(m == "OpenGL" or m.startswith("OpenGL.") for m in sys.modules))
        """
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False", "False"]


def test_other_opengl_platform_is_a_clear_error():
    p = _run(
        """
        import os
        os.environ.pop("DISPLAY", None)
        import OpenGL.platform  # PyOpenGL picks GLX on Linux without PYOPENGL_PLATFORM
        from texval.errors import TexvalError
        from texval.rasterized.pyrender_backend import PyrenderRenderer
        from texval.techniques.session import raster_settings as ShadowMapConfig
        from texval.scenes import load_scene
        try:
            PyrenderRenderer().render(load_scene("spot_cube"), ShadowMapConfig())
        except TexvalError as exc:
            print("TexvalError:", exc)
        """
    )
    assert p.returncode == 0, p.stderr
    assert "TexvalError:" in p.stdout and "EGL" in p.stdout and "GLXPlatform" in p.stdout


@pytest.mark.parametrize(
    "setup, error",
    [
        ("os.environ['PYOPENGL_PLATFORM'] = 'osmesa'", "TexvalError"),
        ("sys.modules['pyrender'] = None  # as if pyrender (or libEGL under it) could not be loaded", "EnvironmentMissing"),
    ],
)
def test_environment_errors(setup, error):
    p = _run(
        f"""
        import os, sys
        {setup}
        from texval.errors import EnvironmentMissing, TexvalError
        from texval.rasterized.pyrender_backend import PyrenderRenderer
        from texval.techniques.session import raster_settings as ShadowMapConfig
        from texval.scenes import load_scene
        try:
            PyrenderRenderer().render(load_scene("spot_cube"), ShadowMapConfig())
        except EnvironmentMissing as exc:
            print("EnvironmentMissing:", exc)
        except TexvalError as exc:
            print("TexvalError:", exc)
        """
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith(error + ":"), p.stdout
    if error == "EnvironmentMissing":
        from texval.rasterized.gl import EGL_PACKAGES

        assert EGL_PACKAGES in p.stdout


def test_offscreen_reused_per_size_and_non_square_camera(pyr, renderer, scene):
    from dataclasses import replace

    sc = scene("spot_cube")
    cfg = ShadowMapConfig(resolution=512)
    pyr.render(sc, cfg, lights=[0])
    osr = pyr.offscreen
    pyr.render(sc, cfg, lights=[0])
    assert pyr.offscreen is osr  # same size: reused
    small = replace(sc, camera=replace(sc.camera, resolution=(320, 200)))
    fp = pyr.render(small, cfg, lights=[0])
    assert pyr.offscreen is not osr
    assert fp.light(0).visibility.shape == fp.object_id.shape == (200, 320)
    fm = renderer.render(small, cfg, lights=[0])
    both = (fp.object_id >= 0) & (fp.object_id == fm.object_id)
    assert both.mean() > 0.5
    assert np.count_nonzero((fp.object_id >= 0) != (fm.object_id >= 0)) <= tol.PYRENDER_COVERAGE_DIFF_MAX * fp.object_id.size
    assert np.nanmax(np.abs(fp.position[both] - fm.position[both])) < tol.PYRENDER_POSITION_TOL_M
