"""One step of the stored depth in metres (depth_quantum) against the fitted projection itself.

The window depth z = (clip z / clip w) / 2 + 1/2 of the view's own matrix is
differentiated numerically along the light's depth w (central differences in
float64); one step of the stored depth, 2^-24 of z, is then 2^-24 / (dz/dw)
metres. Hyperbolic for a spot (w^2 grows it), constant for a directional
light; a point light's cube map stores distance / far (the depth pass), so
far x 2^-24.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

STEP = 2.0**-24


def window_depth(lv, p):
    c = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], -1) @ lv.view_proj[0].T
    return c[..., 2] / c[..., 3] * 0.5 + 0.5


@pytest.mark.parametrize("fmt", ["d24", "d32f"])
def test_spot_depth_step_follows_the_hyperbola(fmt):
    from texval.techniques.shadow_map.predict import depth_quantum
    from texval.rasterized.lightspace import fit_spot

    axis = np.array([0.3, -1.0, 0.2])
    axis /= np.linalg.norm(axis)
    pos = np.array([0.5, 4.0, -0.2])
    light = SimpleNamespace(type="spot", position=pos, axis=axis, cutoff=35.0)
    verts = pos + axis * np.array([0.5, 9.0])[:, None]
    lv = fit_spot(light, np.zeros(3), verts)
    w = np.linspace(lv.near * 1.5, lv.far * 0.99, 7)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    p = pos + w[:, None] * axis + 0.3 * w[:, None] * side / np.linalg.norm(side)  # off the axis, inside the cone
    h = 1e-5 * w
    dzdw = (window_depth(lv, p + h[:, None] * axis) - window_depth(lv, p - h[:, None] * axis)) / (2 * h)
    np.testing.assert_allclose(depth_quantum(lv, p, fmt), STEP / dzdw, rtol=1e-6)
    # near the far plane a step is (far / near)^2 times one near the light
    assert depth_quantum(lv, p, fmt)[-1] / depth_quantum(lv, p, fmt)[0] == pytest.approx((w[-1] / w[0]) ** 2, rel=1e-9)


def test_directional_and_point_depth_steps():
    from texval.techniques.shadow_map.predict import depth_quantum
    from texval.rasterized.lightspace import fit_directional, fit_point

    d = np.array([0.4, -1.0, 0.1])
    d /= np.linalg.norm(d)
    light = SimpleNamespace(type="directional", direction=d)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-3, 3, (200, 3))
    lv = fit_directional(light, pts, pts, 1024)
    p = pts[:5]
    h = 1e-4
    dzdw = (window_depth(lv, p + h * d) - window_depth(lv, p - h * d)) / (2 * h)
    np.testing.assert_allclose(depth_quantum(lv, p), STEP / dzdw, rtol=1e-6)
    np.testing.assert_allclose(depth_quantum(lv, p), (lv.far - lv.near) * STEP, rtol=1e-12)
    pl = SimpleNamespace(type="point", position=np.array([0.0, 3.0, 0.0]))
    lvp = fit_point(pl, np.zeros(3), pts)
    np.testing.assert_allclose(depth_quantum(lvp, p), lvp.far * STEP, rtol=1e-12)
    assert lvp.far > 3.0
