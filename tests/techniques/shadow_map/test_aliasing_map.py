"""Lloyd's aliasing factor m(x) and the map Jacobian on receivers where both are known in closed form.

Synthetic "images" of camera-relative points: two planes seen as regular grids
(object 0 at spacing s, object 1 below it at spacing 2 s), so that the image
coordinates map affinely onto each plane. Under a directional light tilted by
theta from the planes' normal the orthographic map's (u, v) change by
s cos(theta) / S and s / S per pixel (S the window), so m = texel / (s cos
theta); under a spot looking straight down at a plane at depth w the map is
affine on that plane too, with m = texel(w) / s. The differences must not
cross from one object to the other (the boundary columns take the one-sided
difference within their own object), and the last row and column the
backward one. The texel size is the fitted view's (an input, not the code
under test); the expectation is computed here.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

H, W = 12, 16
S = 0.05  # metres between neighbouring pixels on object 0
DROP = 0.5  # object 1 lies this far below object 0


def grid():
    """(H, W, 3) points and object ids: columns < W // 2 on y = 0 (spacing S), the rest on y = -DROP (spacing 2 S)."""
    r, c = np.mgrid[0:H, 0:W].astype(np.float64)
    left = c < W // 2
    x = np.where(left, c * S, 1.0 + c * 2 * S)
    z = np.where(left, r * S, r * 2 * S)
    y = np.where(left, 0.0, -DROP)
    oid = np.where(left, 0, 1)
    return np.stack([x, y, z], -1) - np.array([0.3, 0.0, 0.4]), oid, left


@pytest.mark.parametrize("tilt_deg", [0.0, 35.0])
@pytest.mark.parametrize("resolution", [512, 1024])
def test_directional_aliasing_is_texel_over_foreshortened_spacing(tilt_deg, resolution):
    """The light tilts toward an azimuth of 30 degrees from the grid's columns, so the Jacobian is not diagonal."""
    from texval.techniques.shadow_map.predict import aliasing_map, map_coordinates, map_jacobian
    from texval.rasterized.lightspace import fit_directional

    t, az = np.radians(tilt_deg), np.radians(30.0)
    light = SimpleNamespace(type="directional", direction=np.array([np.sin(t) * np.cos(az), -np.cos(t), np.sin(t) * np.sin(az)]))
    p, oid, left = grid()
    lv = fit_directional(light, p.reshape(-1, 3), p.reshape(-1, 3), resolution)
    texel = lv.window / resolution
    m = aliasing_map(lv, p, oid, resolution)
    expected = np.where(left, texel / (S * np.cos(t)), texel / (2 * S * np.cos(t)))
    np.testing.assert_allclose(m, expected, rtol=1e-9)
    # the Jacobian in texels per pixel, columns x (one column right) and y up (one row up), against the map
    # coordinates of points moved by one pixel's step on their own plane
    J = map_jacobian(lv, p, oid, resolution)
    step = np.where(left, S, 2 * S)[..., None]
    ex, ey = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    uv0, _ = map_coordinates(lv, p)
    jx = (map_coordinates(lv, p + step * ex)[0] - uv0) * resolution
    jy = (map_coordinates(lv, p + step * ey)[0] - uv0) * resolution
    np.testing.assert_allclose(J[..., 0], jx, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(J[..., 1], jy, rtol=1e-7, atol=1e-9)
    sv = np.linalg.svd(J[left].reshape(-1, 2, 2), compute_uv=False)
    np.testing.assert_allclose(sv[:, 0], S / texel, rtol=1e-9)
    np.testing.assert_allclose(sv[:, 1], S / texel * np.cos(t), rtol=1e-9)
    if tilt_deg:
        assert np.abs(J[left][:, 0, 1]).min() > 0.05 * S / texel, "the test needs a Jacobian that is not diagonal"


def test_spot_aliasing_is_texel_at_the_depth_over_spacing():
    from texval.techniques.shadow_map.predict import aliasing_map
    from texval.rasterized.lightspace import fit_spot

    p, oid, left = grid()
    h = 3.0
    centre = p[H // 2, W // 4]
    pos = centre + np.array([0.0, h, 0.0])
    light = SimpleNamespace(type="spot", position=pos, axis=np.array([0.0, -1.0, 0.0]), cutoff=40.0)
    lv = fit_spot(light, np.zeros(3), p.reshape(-1, 3))
    R = 1024
    m = aliasing_map(lv, p, oid, R)
    tex = lambda w: 2 * w * np.tan(np.radians(40.0)) / R  # noqa: E731
    expected = np.where(left, tex(h) / S, tex(h + DROP) / (2 * S))
    np.testing.assert_allclose(m, expected, rtol=1e-7)


def test_pixels_of_no_object_and_lone_pixels_are_nan():
    from texval.techniques.shadow_map.predict import aliasing_map
    from texval.rasterized.lightspace import fit_directional

    p, oid, _ = grid()
    oid = oid.copy()
    oid[3, :] = -1  # a row of background
    oid[7, 5] = 2  # a lone pixel of its own object: no neighbour to difference with
    light = SimpleNamespace(type="directional", direction=np.array([0.0, -1.0, 0.0]))
    lv = fit_directional(light, p.reshape(-1, 3), p.reshape(-1, 3), 512)
    m = aliasing_map(lv, p, oid, 512)
    assert np.isnan(m[3]).all() and np.isnan(m[7, 5])
    # the rows beside the background row still have a neighbour of their own object (backward or forward)
    assert np.isfinite(m[2, :W // 2]).all() and np.isfinite(m[4, :W // 2]).all()
    np.testing.assert_allclose(m[2, : W // 2], lv.window / 512 / S, rtol=1e-9)
    np.testing.assert_allclose(m[[4, 6, 7, 7, 8], [5, 5, 4, 6, 5]], lv.window / 512 / S, rtol=1e-9)
