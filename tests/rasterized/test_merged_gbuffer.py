"""The G-buffer written by the first light's lighting pass (``ShadowRenderer.light_pass(..., gbuffer=True)``).

Where no light's map is fitted to the camera's G-buffer, :meth:`ShadowRenderer.render` draws the camera's geometry
once for the G-buffer and the first light's lighting. The second method here is the two passes drawn apart
(:meth:`~ShadowRenderer.gbuffer`, then :meth:`~ShadowRenderer.light_pass` without the G-buffer): every array must be
equal bit for bit, on scenes with spot and point lights, alpha-tested opacity maps (fence) and emission maps
(glossy_room_lit's textured wall, on its floor).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import library_scene
from helpers import ShadowMapConfig


def _apart_and_merged(gl_ctx, sc, cfg, i):
    from texval.rasterized.shadows import ShadowRenderer

    r = ShadowRenderer(gl_ctx)
    try:
        light = sc.lights[i]
        g = r.gbuffer(sc, cfg)
        lv = r.fit(sc, light, cfg, *g[:3])
        tex, _ = r.depth_pass(sc, light, lv, cfg)
        apart = [*r.light_pass(sc, light, lv, tex, cfg), *g]
        merged = r.light_pass(sc, light, lv, tex, cfg, gbuffer=True)
        tex.release()
    finally:
        r.release()
    return apart, merged


@pytest.mark.parametrize("name, light", [("spot_cube", 0), ("point_ring", 0), ("fence", 0), ("glossy_room_lit", 0),
                                         ("three_lights", 1)])
def test_the_lighting_pass_writes_the_g_buffer_passs_values(gl_ctx, name, light):
    import dataclasses

    sc = library_scene(name)
    if name == "glossy_room_lit":  # its emissive wall is behind the camera: the floor takes the wall's emission map
        wall = next(o for o in sc.objects if sc.material_of(o).type == "emissive")
        sc = dataclasses.replace(sc, objects=tuple(dataclasses.replace(o, material=wall.material) if o.index == 0 else o
                                                   for o in sc.objects))
    if sc.lights[light].type == "directional":
        pytest.skip("a directional map is fitted to the G-buffer: never merged")
    apart, merged = _apart_and_merged(gl_ctx, sc, ShadowMapConfig(resolution=256), light)
    assert len(merged) == len(apart) == 6
    names = ("shadow", "radiance", "position", "normal", "object_id", "emission")
    for what, a, b in zip(names, apart, merged):
        assert a.dtype == b.dtype and a.shape == b.shape, what
        np.testing.assert_array_equal(a, b, err_msg=what)
    gid, emit = apart[4], apart[5]
    assert (gid >= 0).sum() > 100 and len(np.unique(gid[gid >= 0])) >= 2  # not an empty frame
    if name == "glossy_room_lit":
        assert (gid == 0).any() and len(np.unique(emit[gid == 0])) > 10  # the emission map reached the outputs
    if name == "fence":
        mat = [sc.material_of(o) for o in sc.objects]
        assert any(m.opacity is not None for m in mat)


@pytest.mark.parametrize("name, lights", [("spot_cube", [0]), ("three_lights", [0, 1]), ("three_lights", [0, 1, 2]),
                                          ("directional_cube", [0])])
def test_a_frame_is_the_frame_of_the_passes_drawn_apart(gl_ctx, name, lights):
    """render()'s G-buffer arrays and each light's V are those of the separate G-buffer pass and lighting passes;
    the G-buffer is a pass of its own (its own timing) exactly where some light's map is fitted to it."""
    from texval.rasterized.shadows import ShadowRenderer

    sc = library_scene(name)
    cfg = ShadowMapConfig(resolution=256)
    r = ShadowRenderer(gl_ctx)
    try:
        frame = r.render(sc, cfg, lights=lights)
        gpos, gnrm, gid, _ = r.gbuffer(sc, cfg)
        vs = []
        for i in lights:
            light = sc.lights[i]
            lv = r.fit(sc, light, cfg, gpos, gnrm, gid)
            tex, _ = r.depth_pass(sc, light, lv, cfg)
            vs.append(r.light_pass(sc, light, lv, tex, cfg)[0][..., 0])
            tex.release()
    finally:
        r.release()
    directional = any(sc.lights[i].type == "directional" for i in lights)
    assert ("gbuffer" in frame.timing_ms) == directional
    np.testing.assert_array_equal(frame.object_id, gid)
    np.testing.assert_array_equal(frame.normal, gnrm)
    valid = gid >= 0
    np.testing.assert_array_equal(frame.position[valid], gpos[valid].astype(np.float64) + sc.camera.position)
    for lf, v in zip(frame.lights, vs):
        np.testing.assert_array_equal(lf.visibility[valid], v[valid])
        assert np.isnan(lf.visibility[~valid]).all()
