"""The one depth pass of the moderngl shadow maps (texval.rasterized.depth_pass).

The plain, cascaded and moment maps draw their casters through
:class:`CasterPass`: the GL state at each draw is read back from GL itself
(glIsEnabled, glGet), and the state's effect on the stored depth is checked
in each map kind against what culling, alpha testing and slope bias must do
to the nearest caster's depth.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import dataclasses
import pathlib

import numpy as np
import pytest

from conftest import library_scene
import tolerances as tol
from helpers import ShadowMapConfig

import texval
from texval.rasterized import depth_pass

GL_CULL_FACE, GL_CULL_FACE_MODE, GL_DEPTH_TEST = 0x0B44, 0x0B45, 0x0B71
GL_POLYGON_OFFSET_FILL, GL_POLYGON_OFFSET_FACTOR = 0x8037, 0x8038
GL_FRONT, GL_BACK = 0x0404, 0x0405

#: Map size of these tests (texels): the effects checked are whole-surface ones, visible at any size.
R = 64


def _gl():
    lib = ctypes.CDLL(ctypes.util.find_library("OpenGL") or ctypes.util.find_library("GL"))
    lib.glGetFloatv.argtypes = [ctypes.c_uint, ctypes.POINTER(ctypes.c_float)]
    lib.glGetIntegerv.argtypes = [ctypes.c_uint, ctypes.POINTER(ctypes.c_int)]
    return lib


def gl_state(lib) -> dict:
    """The raster state GL holds now."""
    f, i = ctypes.c_float(), ctypes.c_int()
    lib.glGetFloatv(GL_POLYGON_OFFSET_FACTOR, ctypes.byref(f))
    lib.glGetIntegerv(GL_CULL_FACE_MODE, ctypes.byref(i))
    return {"depth_test": bool(lib.glIsEnabled(GL_DEPTH_TEST)), "cull": bool(lib.glIsEnabled(GL_CULL_FACE)),
            "cull_mode": {GL_FRONT: "front", GL_BACK: "back"}.get(i.value, i.value),
            "offset_fill": bool(lib.glIsEnabled(GL_POLYGON_OFFSET_FILL)), "offset_factor": f.value}


def small(name: str):
    sc = library_scene(name)
    return dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(40, 30)))


def make_map(renderer, kind: str, cfg):
    """(depth texture, moments or None, light, number of view-projections) of one map kind."""
    scene = {"plain": "spot_cube", "cube": "point_ring", "cascades": "outdoor", "moments": "fence",
             "moment-cube": "point_ring"}[kind]
    sc = small(scene)
    light = sc.lights[0]
    if kind == "cascades":
        cfg = cfg.with_(cascades=3)
        _, views = renderer.fit_cascades(sc, light, cfg)
        tex, _ = renderer.cascade_pass(sc, light, views, cfg)
        return tex, None, light, len(views)
    gpos, gnrm, gid, _ = renderer.gbuffer(sc, cfg)
    lv = renderer.fit(sc, light, cfg, gpos, gnrm, gid)
    if kind.startswith("moment"):
        tex, mom, _ = renderer.moment_pass(sc, light, lv, cfg.with_(filter="vsm", filter_radius=0.0))
        return tex, mom, light, len(lv.view_proj)
    tex, _ = renderer.depth_pass(sc, light, lv, cfg)
    return tex, None, light, len(lv.view_proj)


def read(tex, cube: bool) -> np.ndarray:
    """The texture's float32 texels (a cube map's six faces stacked)."""
    if cube:
        return np.stack([np.frombuffer(tex.read(face), np.float32) for face in range(6)])
    return np.frombuffer(tex.read(), np.float32)


def stored(renderer, kind: str, **kw):
    """(stored depth, first moment or None) of one map kind with the settings ``kw``."""
    tex, mom, light, _ = make_map(renderer, kind, ShadowMapConfig(resolution=R, **kw))
    cube = light.type == "point"
    try:
        return read(tex, cube), (read(mom, cube).reshape(-1, 4)[:, 0] if mom is not None else None)
    finally:
        tex.release()
        if mom is not None:
            mom.release()


KINDS = ["plain", "cube", "cascades", "moments", "moment-cube"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("cull", ["front", "back", "none"])
def test_every_map_kind_draws_its_casters_through_the_caster_pass_with_its_state(gl_ctx, renderer, monkeypatch, kind, cull):
    """Each draw of each map kind is one CasterPass.draw, with GL's depth test, cull mode and polygon offset as configured."""
    lib = _gl()
    seen = []
    draw = depth_pass.CasterPass.draw

    def spy(self, view_proj):
        seen.append(gl_state(lib))
        draw(self, view_proj)

    monkeypatch.setattr(depth_pass.CasterPass, "draw", spy)
    slope = 1.5
    tex, mom, light, n_views = make_map(renderer, kind, ShadowMapConfig(resolution=R, cull=cull, slope_bias=slope))
    tex.release()
    if mom is not None:
        mom.release()
    assert len(seen) == n_views == {"plain": 1, "cube": 6, "cascades": 3, "moments": 1, "moment-cube": 6}[kind]
    cube = light.type == "point"
    for s in seen:
        assert s["depth_test"]
        assert s["cull"] == (cull != "none")
        if cull != "none":
            assert s["cull_mode"] == cull
        # a cube map adds the slope term in its shader: no polygon offset there
        assert s["offset_factor"] == (0.0 if cube else slope)
        assert s["offset_fill"] == (not cube)
    # and the state is reset after the pass
    after = gl_state(lib)
    assert not after["cull"] and after["offset_factor"] == 0.0


@pytest.mark.parametrize("kind", KINDS)
def test_culling_front_faces_stores_the_farther_back_faces_in_every_map_kind(renderer, kind):
    """Culling removes surfaces, so the nearest remaining one is never nearer; front culling moves many texels back.

    Back-face culling keeps the casters' lit sides (closed boxes and the
    floor face the light), so its map is the unculled one on most texels.
    """
    none, m_none = stored(renderer, kind, cull="none")
    back, _ = stored(renderer, kind, cull="back")
    front, m_front = stored(renderer, kind, cull="front")
    assert np.all(front >= none) and np.all(back >= none)
    covered = none < 1.0
    assert covered.mean() > tol.DEPTH_PASS_COVERED_MIN
    assert np.mean(front[covered] > none[covered]) > tol.DEPTH_PASS_MOVED_SHARE_MIN
    assert np.mean(back[covered] == none[covered]) > tol.DEPTH_PASS_MOVED_SHARE_MIN
    if m_none is not None:  # the moments are of the same nearest caster
        moved = np.mean(m_front > m_none + tol.DEPTH_PASS_MOMENT_EPS)
        assert moved > tol.DEPTH_PASS_MOVED_SHARE_MIN * np.mean(covered)


@pytest.mark.parametrize("kind", KINDS)
def test_slope_bias_pushes_sloped_casters_back_in_every_map_kind(renderer, kind):
    """A slope bias S > 0 never brings a stored depth nearer, and moves it back on sloped surfaces (with no effect at S = 0)."""
    flat, _ = stored(renderer, kind, slope_bias=0.0)
    again, _ = stored(renderer, kind, slope_bias=0.0)
    biased, _ = stored(renderer, kind, slope_bias=4.0)
    np.testing.assert_array_equal(flat, again)
    covered = flat < 1.0
    assert np.all(biased[covered] >= flat[covered])
    assert np.mean(biased[covered] > flat[covered]) > tol.DEPTH_PASS_MOVED_SHARE_MIN


def stored_fence(renderer, kind: str, shadow_alpha: bool) -> np.ndarray:
    """The stored depth of fence's spot map (``plain`` or ``moments``) with or without the casters' alpha test."""
    sc = small("fence")
    cfg = ShadowMapConfig(resolution=R, shadow_alpha=shadow_alpha)
    light = sc.lights[0]
    gpos, gnrm, gid, _ = renderer.gbuffer(sc, cfg)
    lv = renderer.fit(sc, light, cfg, gpos, gnrm, gid)
    if kind == "moments":
        tex, mom, _ = renderer.moment_pass(sc, light, lv, cfg.with_(filter="vsm"))
        mom.release()
    else:
        tex, _ = renderer.depth_pass(sc, light, lv, cfg)
    out = read(tex, False)
    tex.release()
    return out


@pytest.mark.parametrize("kind", ["plain", "moments"])
def test_the_alpha_test_of_casters_follows_shadow_alpha(renderer, kind):
    """fence: with shadow_alpha the fence's cut-outs store the floor behind them (farther); without, the fence is solid.

    None may move nearer; the gaps' share of the map is small (tolerances).
    """
    cut = stored_fence(renderer, kind, True)
    solid = stored_fence(renderer, kind, False)
    assert np.all(cut >= solid)
    assert np.mean(cut > solid) > tol.DEPTH_PASS_ALPHA_MOVED_MIN


@pytest.mark.parametrize("cube,size", [(False, (32, 32)), (True, (32, 32)), (False, (64, 32))])
@pytest.mark.parametrize("fmt,bits", [("d24", 24), ("d32f", 32)])
def test_depth_texture_has_the_format_s_bits(gl_ctx, cube, size, fmt, bits):
    """Square, cube and atlas (non-square) maps get the depth bits of --depth-format."""
    tex = depth_pass.depth_texture(gl_ctx, size, fmt, cube=cube)
    try:
        assert gl_ctx.extra.depth_bits(tex.glo, cube=cube) == bits
        assert tex.size == (size if not cube else (size[0], size[0]))
    finally:
        tex.release()


def test_no_other_module_sets_up_a_light_depth_pass():
    """The depth program, the polygon offset and depth-texture storage are set up in depth_pass.py alone."""
    root = pathlib.Path(texval.__file__).parent
    markers = ('program("depth"', "polygon_offset", "depth_texture_cube", "set_depth_storage(", "set_depth_storage_2d(",
               "cull_face")
    offenders = []
    for path in root.rglob("*.py"):
        if path.name == "depth_pass.py":
            continue
        text = path.read_text()
        for m in markers:
            for line in text.splitlines():
                if m in line and "def " not in line:
                    offenders.append(f"{path.relative_to(root)}: {line.strip()}")
    assert offenders == []
