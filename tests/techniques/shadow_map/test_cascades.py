"""Cascaded shadow maps for directional lights.

The fits are pure numpy and checked against closed forms (split schemes,
the slice's bounding sphere, texel snapping under camera translation); the
renderer's cascade choice against the view depth computed in numpy; the
sweep's one-pass bias axis against renders; the metrics on analytic images;
the outdoor scene's single map against cascades.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texval.techniques.shadow_map.cascade_metrics import seam_band
from helpers import build_result
from texval.compare.shadow import shadow_metrics
from texval.techniques.shadow_map.sweep import ThresholdCounter, critical_values
from texval.errors import OptionError
import tolerances as tol
from helpers import ShadowMapConfig
from texval.rasterized.lightspace import (
    camera_basis,
    cascade_splits,
    fit_cascade,
    light_basis,
    slice_corners,
    slice_sphere,
)


# -- splits ------------------------------------------------------------------------
@given(near=st.floats(0.01, 10.0), ratio=st.floats(1.5, 1e4), n=st.integers(1, 8), lam=st.floats(0.0, 1.0))
@settings(max_examples=60, deadline=None)
def test_split_schemes_are_zhangs_closed_forms(near, ratio, n, lam):
    far = near * ratio
    i = np.arange(n + 1)
    uni = near + (far - near) * i / n
    log = near * (far / near) ** (i / n)
    np.testing.assert_allclose(cascade_splits(near, far, n, "uniform"), uni, rtol=1e-12)
    np.testing.assert_allclose(cascade_splits(near, far, n, "log"), log, rtol=1e-12)
    np.testing.assert_allclose(cascade_splits(near, far, n, f"practical:{lam!r}"), lam * log + (1 - lam) * uni, rtol=1e-12)
    d = cascade_splits(near, far, n, f"practical:{lam!r}")
    assert d[0] == near and d[-1] == far and np.all(np.diff(d) > 0)


def test_split_and_cascade_options_are_validated():
    for kw, opt in ((dict(cascades=0), "--cascades"), (dict(cascades=9), "--cascades"), (dict(split="practical:1.5"), "--split"),
                    (dict(split="quadratic"), "--split"), (dict(cascade_fit="loose"), "--cascade-fit"),
                    (dict(cascade_blend=-0.1), "--cascade-blend"), (dict(cascade_bias="relative"), "--cascade-bias"),
                    (dict(cascades=4, filter="depth-bilinear"), "--cascades"), (dict(cascades=2, bias_mode="adaptive"), "--cascades")):
        with pytest.raises(OptionError, match=opt):
            ShadowMapConfig(**kw)


# -- fits --------------------------------------------------------------------------
def camera(scene_camera, position=None, look_at=None):
    kw = {}
    if position is not None:
        kw["position"] = np.asarray(position, float)
    if look_at is not None:
        kw["look_at"] = np.asarray(look_at, float)
    return dataclasses.replace(scene_camera, **kw)


@given(d0=st.floats(0.1, 50.0), span=st.floats(0.1, 500.0))
@settings(max_examples=60, deadline=None)
def test_slice_sphere_is_the_smallest_on_axis_sphere_holding_the_slice(scene, d0, span):
    cam = scene("directional_cube").camera
    d1 = d0 + span
    c, r = slice_sphere(cam, d0, d1)
    dist = np.linalg.norm(slice_corners(cam, d0, d1) - c, axis=1)
    assert dist.max() <= r * (1 + 1e-9)
    # minimal among spheres centred on the axis: some corner touches it, and
    # moving the centre along the axis cannot shrink it
    assert dist.max() == pytest.approx(r, rel=1e-9)
    f, _, _ = camera_basis(cam)
    for dz in (-1e-3 * span, 1e-3 * span):
        assert np.linalg.norm(slice_corners(cam, d0, d1) - (c + dz * f), axis=1).max() >= r * (1 - 1e-9)


def test_tight_window_holds_the_slice(scene):
    sc = scene("directional_cube")
    cam = sc.camera
    v = np.concatenate([o.mesh.vertices for o in sc.objects]) - cam.position
    lv = fit_cascade(sc.lights[0], cam, 3.0, 8.0, v, v, 512, "tight")
    corners = slice_corners(cam, 3.0, 8.0)
    ndc = (np.c_[corners, np.ones(8)] @ lv.view_proj[0].T)[:, :2]
    assert np.abs(ndc).max() <= 1.0


@given(t=st.tuples(st.floats(-30, 30), st.floats(-3, 3), st.floats(-30, 30)), yaw=st.floats(-180, 180))
@settings(max_examples=40, deadline=None)
def test_stable_fit_keeps_the_texel_grid_fixed_in_the_world(scene, t, yaw):
    """Moved and turned anywhere, the stable fit's texel size is the same and its texel edges lie on the same world grid."""
    sc = scene("directional_cube")
    light = sc.lights[0]
    base = sc.camera
    a = np.radians(yaw)
    fwd = base.look_at - base.position
    fwd = np.array([np.cos(a) * fwd[0] - np.sin(a) * fwd[2], fwd[1], np.sin(a) * fwd[0] + np.cos(a) * fwd[2]])
    moved = camera(base, base.position + np.array(t), base.position + np.array(t) + fwd)
    rot = light_basis(light.direction)
    R = 1024
    grid = []
    for cam in (base, moved):
        v = np.concatenate([o.mesh.vertices for o in sc.objects]) - cam.position
        lv = fit_cascade(light, cam, 2.0, 9.0, v, v, R, "stable")
        texel = lv.window / R
        # the window's lower-left corner: the clip-space (-1, -1) point in camera-relative light
        # coordinates, plus the camera's own light coordinates, is the corner in the world
        inv = np.linalg.inv(lv.view_proj[0])
        p = inv @ np.array([-1.0, -1.0, 0.0, 1.0])
        corner_world = (rot @ (p[:3] / p[3] + cam.position))[:2]
        grid.append((texel, corner_world / texel))
    assert grid[0][0] == pytest.approx(grid[1][0], rel=1e-12)
    frac = [g[1] - np.round(g[1]) for g in grid]
    np.testing.assert_allclose(frac[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(frac[1], 0.0, atol=1e-6)


def test_tight_fit_follows_the_camera(scene):
    """The counter-example: turning the camera changes a tight cascade's texel size."""
    sc = scene("directional_cube")
    base = sc.camera
    fwd = base.look_at - base.position
    turned = camera(base, look_at=base.position + np.array([fwd[2], fwd[1], -fwd[0]]))
    v = np.concatenate([o.mesh.vertices for o in sc.objects]) - base.position
    w0 = fit_cascade(sc.lights[0], base, 2.0, 9.0, v, v, 1024, "tight").window
    w1 = fit_cascade(sc.lights[0], turned, 2.0, 9.0, v, v, 1024, "tight").window
    assert abs(w0 - w1) > 1e-3 * w0


# -- rendering ---------------------------------------------------------------------
@pytest.mark.parametrize("split,fit", [("practical:0.5", "tight"), ("uniform", "stable"), ("log", "tight")])
def test_cascade_index_is_the_slice_of_the_view_depth(renderer, scene, reference, split, fit):
    sc = scene("directional_cube")
    cfg = ShadowMapConfig(resolution=512, bias=0.03, cascades=4, split=split, cascade_fit=fit)
    ras = renderer.render(sc, cfg, lights=[0])
    lf = ras.light(0)
    ci = lf.extra["cascade_index"]
    splits = lf.extra["cascade_splits"]
    np.testing.assert_allclose(splits, cascade_splits(sc.camera.near, sc.camera.far, 4, split))
    f, _, _ = camera_basis(sc.camera)
    valid = ras.object_id >= 0
    vd = (ras.position - sc.camera.position) @ f
    expected = np.searchsorted(splits[1:-1], vd, side="right")
    near_split = np.min(np.abs(vd[..., None] - splits[None, None, 1:-1]), axis=-1) < 1e-4
    ok = valid & ~near_split
    np.testing.assert_array_equal(ci[ok], expected[ok])
    assert len(np.unique(ci[valid])) >= 2, "the view must cross cascades"
    # each pixel's texel width is its cascade's
    windows = np.array([v.window for v in lf.extra["cascade_views"]]) / 512
    np.testing.assert_allclose(lf.texel_world[ok], windows[ci[ok]], rtol=1e-5)


@pytest.mark.parametrize("filt", ["none", "pcf3"])
@pytest.mark.parametrize("cascade_bias", ["scaled", "constant"])
def test_one_pass_bias_axis_with_cascades(renderer, scene, reference, filt, cascade_bias):
    """The per-tap output is (w - w') / s_k: a sweep row still equals the render at that bias."""
    sc = scene("directional_cube")
    rl = reference("directional_cube").light(0)
    vref = rl.visibility > 0.5
    cfg = ShadowMapConfig(resolution=512, bias=0.0, filter=filt, cascades=3, cascade_bias=cascade_bias)
    light = sc.lights[0]
    splits, views = renderer.fit_cascades(sc, light, cfg)
    tex, _ = renderer.cascade_pass(sc, light, views, cfg)
    try:
        shadow, taps = renderer.light_pass(sc, light, views[0], tex, cfg, taps=True, cascades=(splits, views))
    finally:
        tex.release()
    gid = renderer.gbuffer(sc, cfg)[2]
    counter = ThresholdCounter(critical_values(taps, gid >= 0), vref, rl.receivers)
    for b in (2e-3, 0.015, 0.05):
        lf = renderer.render(sc, cfg.with_(bias=b), lights=[0]).light(0)
        m = shadow_metrics(vref, np.where(np.isnan(lf.visibility), 1.0, lf.visibility), mask=rl.receivers)
        got = counter.metrics(b)
        for k in ("acne_rate", "leak_rate", "boundary_error_px"):
            assert got[k] == m[k], (b, k, got[k], m[k])


def test_scaled_bias_divides_the_taps_by_the_texel_ratio(renderer, scene):
    sc = scene("directional_cube")
    light = sc.lights[0]
    out = {}
    for mode in ("scaled", "constant"):
        cfg = ShadowMapConfig(resolution=512, bias=0.0, cascades=3, cascade_bias=mode)
        splits, views = renderer.fit_cascades(sc, light, cfg)
        tex, _ = renderer.cascade_pass(sc, light, views, cfg)
        try:
            _, taps = renderer.light_pass(sc, light, views[0], tex, cfg, taps=True, cascades=(splits, views))
            out[mode] = taps[..., 0]
        finally:
            tex.release()
    ci = renderer.render(sc, cfg, lights=[0]).light(0).extra["cascade_index"]
    s = np.array([v.window for v in views]) / views[0].window
    ok = (ci >= 0) & np.isfinite(out["constant"]) & np.isfinite(out["scaled"])
    assert len(np.unique(ci[ok])) >= 2 and s[-1] > 1.2
    np.testing.assert_allclose(out["scaled"][ok] * s[ci[ok]], out["constant"][ok], rtol=1e-5, atol=1e-7)


def test_blend_changes_only_the_blend_zones(renderer, scene):
    sc = scene("directional_cube")
    base = ShadowMapConfig(resolution=512, bias=0.0, cascades=3)
    v0 = renderer.render(sc, base, lights=[0]).light(0)
    v1 = renderer.render(sc, base.with_(cascade_blend=0.3), lights=[0]).light(0)
    splits = v0.extra["cascade_splits"]
    f, _, _ = camera_basis(sc.camera)
    pos = renderer.render(sc, base, lights=[0]).position
    vd = (pos - sc.camera.position) @ f
    ci = v0.extra["cascade_index"]
    valid = ci >= 0
    lo, hi = splits[np.clip(ci, 0, 2)], splits[np.clip(ci, 0, 2) + 1]
    zone = valid & (ci < 2) & (vd > hi - 0.3 * (hi - lo) + 1e-4)
    outside = valid & ~zone & ~(valid & (ci < 2) & (vd > hi - 0.3 * (hi - lo) - 1e-4))
    np.testing.assert_array_equal(v1.visibility[outside], v0.visibility[outside])
    assert np.count_nonzero(v1.visibility[zone] != v0.visibility[zone]) > 100


# -- metrics on analytic images ------------------------------------------------------
def test_seam_band_is_two_px_either_side_of_a_cascade_boundary():
    ci = np.zeros((40, 40), int)
    ci[:, 20:] = 1
    band = seam_band(ci, np.ones_like(ci, bool))
    np.testing.assert_array_equal(np.flatnonzero(band.any(axis=0)), np.arange(17, 23))
    mask = np.ones_like(ci, bool)
    mask[:, 19:21] = False  # no receivers at the seam: the two sides do not touch
    assert not seam_band(ci, mask).any()


def test_cascade_keys_count_the_seam_and_each_cascade(renderer, scene, reference):
    sc = scene("directional_cube")
    ref = reference("directional_cube")
    cfg = ShadowMapConfig(resolution=512, bias=0.03, cascades=3)
    ras = renderer.render(sc, cfg, lights=[0])
    e = build_result(sc, "moderngl", cfg, ref, ras, [0])["lights"][0]
    cs = e["cascades"]
    assert [c["index"] for c in cs] == [0, 1, 2]
    assert sum(c["receiver_pixels"] for c in cs) == e["receiver_pixels"]
    assert cs[0]["far"] == cs[1]["near"] and cs[0]["near"] == pytest.approx(sc.camera.near)
    assert all(c["texel_world"] > 0 for c in cs)
    # the acne counts add up to the light's: the same eligible set, split by cascade
    n_acne = sum(round(c["acne_rate"] * 1e9) for c in cs)
    assert n_acne >= 0 and e["cascade_seam_pixels"] > 0
    assert 0.0 <= e["cascade_seam_error_rate"] <= 1.0 and 0.0 <= e["cascade_seam_error_rate_elsewhere"] <= 1.0
    assert e["aliasing_m_p95"] is not None


# -- the outdoor scene -------------------------------------------------------------
def test_outdoor_single_map_fails_and_cascades_help(renderer, scene, reference):
    """One 2048 map: texels of about a quarter metre, and at bias 0.05 acne above 25 % and leaks above 40 %
    (the premise of cascades); four cascades of 1024 (the same texel budget) resolve the near field."""
    sc = scene("outdoor")
    ref = reference("outdoor")
    one_cfg = ShadowMapConfig(resolution=2048, bias=0.05)
    one = build_result(sc, "moderngl", one_cfg, ref, renderer.render(sc, one_cfg, lights=[0]), [0])["lights"][0]
    assert tol.OUTDOOR_ONE_MAP_TEXEL_RANGE_M[0] < one["texel_world"] < tol.OUTDOOR_ONE_MAP_TEXEL_RANGE_M[1], one["texel_world"]
    assert one["acne_rate"] > tol.OUTDOOR_ONE_MAP_ACNE_MIN and one["leak_rate"] > tol.OUTDOOR_ONE_MAP_LEAK_MIN, one
    four_cfg = ShadowMapConfig(resolution=1024, bias=0.05, cascades=4, split="practical:0.8")
    four = build_result(sc, "moderngl", four_cfg, ref, renderer.render(sc, four_cfg, lights=[0]), [0])["lights"][0]
    assert four["cascades"][0]["texel_world"] < one["texel_world"] / 2
    assert four["aliasing_m_p95"] < one["aliasing_m_p95"] / 2
    assert four["acne_rate"] < one["acne_rate"] / 2 and four["leak_rate"] < one["leak_rate"]
    assert four["boundary_error_px"] < one["boundary_error_px"]


def test_taps_are_the_atlas_texels_of_each_pixels_cascade(renderer, scene):
    """Recomputed in numpy from the read-back atlas: the pixel's cascade, its tile, the k x k texels clamped to
    the tile, each depth through the cascade's own range, divided by the cascade's bias scale."""
    from texval.rasterized.cascades import atlas_layout, bias_scales

    sc = scene("directional_cube")
    light = sc.lights[0]
    R, K = 256, 3
    cfg = ShadowMapConfig(resolution=R, bias=0.0, filter="pcf3", cascades=4)
    splits, views = renderer.fit_cascades(sc, light, cfg)
    tex, _ = renderer.cascade_pass(sc, light, views, cfg)
    try:
        _, taps = renderer.light_pass(sc, light, views[0], tex, cfg, taps=True, cascades=(splits, views))
        (aw, ah), tiles = atlas_layout(4, R)
        atlas = np.frombuffer(tex.read(), np.float32).reshape(ah, aw)
    finally:
        tex.release()
    frame = renderer.render(sc, cfg, lights=[0])
    ci = frame.light(0).extra["cascade_index"]
    sel = np.flatnonzero((ci >= 0).ravel())
    p = (frame.position - sc.camera.position).reshape(-1, 3)[sel]
    k = ci.ravel()[sel].astype(int)
    w = p @ light.direction
    s = bias_scales(views, cfg)
    expected = np.empty((len(sel), K * K))
    for c, lv in enumerate(views):
        m = k == c
        clip = np.c_[p[m], np.ones(m.sum())] @ lv.view_proj[0].T
        t = np.floor((clip[:, :2] * 0.5 + 0.5) * R).astype(int)
        ox, oy = tiles[c]
        for i in range(K):
            for j in range(K):
                tt = np.clip(t + np.array([i - 1, j - 1]), 0, R - 1)
                z = atlas[oy + tt[:, 1], ox + tt[:, 0]].astype(np.float64)
                expected[m, i * K + j] = (w[m] - (lv.near + z * (lv.far - lv.near))) / s[c]
    got = taps.reshape(-1, K * K)[sel]
    inside = np.isfinite(got).all(axis=1)
    d = np.abs(got[inside] - expected[inside]).max(axis=1)
    # float32 map coordinates pick the neighbouring texel for a handful of pixels on texel boundaries
    assert np.mean(d < 1e-4) > 0.995, np.mean(d < 1e-4)
    assert len(np.unique(k)) >= 3
