"""The untimed frame before a timed one (texval.rasterized.shadows.ShadowRenderer.warm_up, few_triangles).

The warm-up draws the scene's objects cut to a few triangles, so a large
scene is not rasterized twice; the timed frame that follows must be the
frame a fully warmed renderer draws, pixel for pixel.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import library_scene
from helpers import ShadowMapConfig


def test_few_triangles_keeps_each_object_its_first_faces_and_their_vertices():
    from texval.rasterized.shadows import few_triangles

    sc = library_scene("spot_cube")
    small = few_triangles(sc, faces=3)
    assert len(small.objects) == len(sc.objects)
    for o, s in zip(sc.objects, small.objects):
        assert (s.index, s.material, s.casts_shadows) == (o.index, o.material, o.casts_shadows)
        assert len(s.mesh.faces) == min(3, len(o.mesh.faces))
        # the same triangles, corner for corner (positions and normals), with only the vertices they use
        np.testing.assert_array_equal(s.mesh.vertices[s.mesh.faces], o.mesh.vertices[o.mesh.faces[:3]])
        np.testing.assert_array_equal(s.mesh.normals[s.mesh.faces], o.mesh.normals[o.mesh.faces[:3]])
        assert len(s.mesh.vertices) == len(np.unique(o.mesh.faces[:3]))
    assert small.lights is sc.lights and small.materials is sc.materials and small.camera is sc.camera


@pytest.mark.parametrize("name", ["spot_cube", "outdoor", "point_ring", "fence"])
def test_the_frame_after_warm_up_is_the_fully_warmed_frame(gl_ctx, name):
    from texval.rasterized.shadows import ShadowRenderer

    sc = library_scene(name)
    cfg = ShadowMapConfig(resolution=256)
    a, b = ShadowRenderer(gl_ctx), ShadowRenderer(gl_ctx)
    try:
        a.render(sc, cfg)
        full = a.render(sc, cfg)
        b.warm_up(sc, cfg)
        warm = b.render(sc, cfg)
    finally:
        a.release()
        b.release()
    for fa, fb in zip(full.lights, warm.lights):
        np.testing.assert_array_equal(fa.visibility, fb.visibility)
        np.testing.assert_array_equal(fa.depth, fb.depth)
    np.testing.assert_array_equal(full.shaded, warm.shaded)
