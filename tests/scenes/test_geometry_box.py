"""Boxes of vertex arrays from argmin/argmax (texval.scenes.geometry.vertex_extremes, meshes_box) against numpy's min/max."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays


@given(arrays(np.float64, st.tuples(st.integers(1, 50), st.just(3)),
              elements=st.floats(-1e300, 1e300, allow_nan=False) | st.sampled_from([0.0, -0.0, 1e-320, np.inf, -np.inf])))
@settings(max_examples=200, deadline=None)
def test_vertex_extremes_are_min_and_max(v):
    from texval.scenes.geometry import vertex_extremes

    lo, hi, i_lo, i_hi = vertex_extremes(v)
    np.testing.assert_array_equal(lo, v.min(axis=0))
    np.testing.assert_array_equal(hi, v.max(axis=0))
    assert all(v[i_lo[c], c] == lo[c] and v[i_hi[c], c] == hi[c] for c in range(3))


def test_a_nan_vertex_gives_a_nan_box_as_min_does():
    from texval.scenes.geometry import vertex_extremes

    v = np.array([[0.0, 1.0, 2.0], [np.nan, 0.0, 5.0], [3.0, -1.0, 1.0]])
    lo, hi, _, _ = vertex_extremes(v)
    np.testing.assert_array_equal(lo, v.min(axis=0))
    np.testing.assert_array_equal(hi, v.max(axis=0))


def test_scene_bounds_are_the_box_of_every_vertex():
    from texval.scenes import library_names, load_scene

    for name in library_names()[:6]:
        sc = load_scene(name)
        v = np.concatenate([o.mesh.vertices for o in sc.objects])
        np.testing.assert_array_equal(sc.bounds, np.stack([v.min(axis=0), v.max(axis=0)]))
