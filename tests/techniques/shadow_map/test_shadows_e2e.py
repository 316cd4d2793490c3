"""Renderer against reference on the library scenes."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy import ndimage

import tolerances as tol
from helpers import build_result
from texval.compare.shadow import error_masks
from helpers import ShadowMapConfig
from texval.rasterized.lightspace import cube_edge_distance


def measure(renderer, scene, reference, name, light=0, **cfg):
    sc = scene(name)
    config = ShadowMapConfig(**cfg)
    ras = renderer.render(sc, config, lights=[light])
    return build_result(sc, "moderngl", config, reference(name), ras, [light])["lights"][0], ras


def test_camera_agreement(renderer, scene, reference):
    """Raster ground-plane positions match the reference's primary hits; coverage agrees off silhouettes."""
    sc = scene("spot_cube")
    ref = reference("spot_cube")
    ras = renderer.render(sc, ShadowMapConfig(resolution=256), lights=[])
    floor = (ref.object_id == 0) & (ras.object_id == 0)
    assert floor.sum() > 0.3 * floor.size
    err = np.abs(ras.position[floor] - ref.position[floor]).max()
    assert err < tol.POSITION_TOL_M, err
    # away from silhouettes: pixels whose 3x3 neighbourhood sees one object in the reference
    ids = ref.object_id
    same = (ndimage.maximum_filter(ids, size=3) == ids) & (ndimage.minimum_filter(ids, size=3) == ids)
    assert same.sum() > 0.9 * ids.size
    assert np.count_nonzero(ras.object_id[same] != ids[same]) == 0


@pytest.mark.parametrize("name", ["spot_cube", "directional_cube", "point_ring"])
def test_each_light_type_working_bias(renderer, scene, reference, name):
    e, _ = measure(renderer, scene, reference, name, resolution=2048, bias=tol.WORKING_BIAS)
    assert e["status"] == "ok"
    assert e["acne_rate"] <= tol.ACNE_MAX, e
    assert e["leak_rate"] <= tol.LEAK_MAX, e
    assert e["boundary_error_px"] <= tol.BOUNDARY_MAX_PX, e
    assert e["receiver_pixels"] > 10000


@pytest.mark.parametrize("name", ["spot_cube", "directional_cube", "point_ring"])
def test_each_light_type_zero_bias_has_acne(renderer, scene, reference, name):
    e, _ = measure(renderer, scene, reference, name, resolution=2048, bias=0.0)
    assert e["acne_rate"] >= tol.ACNE_AT_ZERO_BIAS_MIN, e


@pytest.mark.parametrize("bias", [0.002, 0.005, tol.WORKING_BIAS])
@pytest.mark.parametrize("filt", ["none", "hw"])
def test_cube_seams_not_concentrated(renderer, scene, reference, bias, filt):
    """Errors within a few texels of a cube-face edge are no more frequent than elsewhere."""
    R = 2048
    sc = scene("point_ring")
    rl = reference("point_ring").light(0)
    ras = renderer.render(sc, ShadowMapConfig(resolution=R, bias=bias, filter=filt), lights=[0]).light(0)
    d = np.nan_to_num(reference("point_ring").position - sc.lights[0].position)
    edge = cube_edge_distance(d)
    m = error_masks(rl.visibility > 0.5, np.nan_to_num(ras.visibility, nan=1.0), mask=rl.receivers)
    err = m["acne_all"] | m["leak"]
    band = rl.receivers & (edge < tol.SEAM_BAND_TEXELS * 2.0 / R)
    rest = rl.receivers & ~band
    assert band.sum() > 300, "the scene must put receivers along face edges"
    assert err[band].mean() <= tol.SEAM_MAX_RATIO * err[rest].mean() + tol.SEAM_ABS_SLACK


@pytest.mark.parametrize("name", ["spot_cube", "directional_cube", "point_ring", "thin_caster"])
def test_receiver_pixels_follow_the_contract(renderer, scene, reference, name):
    """receiver_pixels and boundary_pixels recounted from the contract's definitions with numpy.

    Receivers: pixels whose centre sees a diffuse or glossy surface whose
    geometric normal faces the light and, for a spot, inside its cone;
    boundary: receivers with V* = 1 that have a 4-neighbour receiver with
    V* = 0. Positions, normals and V* are the reference's (Mitsuba's
    primary hits and shadow rays); the light geometry is the scene's.
    """
    sc = scene(name)
    ref = reference(name)
    lt = sc.lights[0]
    e, _ = measure(renderer, scene, reference, name, resolution=512)
    ids = ref.object_id
    seen = ids >= 0
    shading = np.array([sc.material_of(o).type in ("diffuse", "glossy") for o in sc.objects])
    p = np.where(seen[..., None], ref.position, 0.0)
    if lt.type == "directional":
        to_light = np.broadcast_to(-lt.direction / np.linalg.norm(lt.direction), p.shape)
    else:
        d = lt.position - p
        to_light = d / np.linalg.norm(d, axis=-1, keepdims=True)
    rec = seen & shading[np.where(seen, ids, 0)] & ((ref.normal * to_light).sum(-1) > 0)
    if lt.type == "spot":
        axis = (lt.look_at - lt.position) / np.linalg.norm(lt.look_at - lt.position)
        rec &= (-to_light @ axis) >= np.cos(np.radians(lt.cutoff))
    assert abs(e["receiver_pixels"] - int(rec.sum())) <= tol.RECEIVER_COUNT_TOL_PX, (e["receiver_pixels"], rec.sum())
    lit = ref.light(0).visibility > 0.5
    dark = rec & ~lit
    nb = np.zeros_like(dark)
    nb[1:] |= dark[:-1]
    nb[:-1] |= dark[1:]
    nb[:, 1:] |= dark[:, :-1]
    nb[:, :-1] |= dark[:, 1:]
    boundary = rec & lit & nb
    assert boundary.sum() > 100
    assert abs(e["boundary_pixels"] - int(boundary.sum())) <= tol.RECEIVER_COUNT_TOL_PX, (e["boundary_pixels"], boundary.sum())


def test_point_ring_covers_several_faces(renderer, scene, reference):
    _, ras = measure(renderer, scene, reference, "point_ring", resolution=256)
    faces = ras.light(0).extra["cube_face"]
    rec = reference("point_ring").light(0).receivers
    assert len(np.unique(faces[rec])) >= 4


def grazing_predicted_bias(renderer, scene, reference):
    sc = scene("grazing")
    e, _ = measure(renderer, scene, reference, "grazing", resolution=2048, bias=0.0)
    theta = np.arccos(-sc.lights[0].direction[1])  # floor normal is +y
    assert np.degrees(theta) > 80
    return e["texel_world"] * np.tan(theta)


def test_grazing_bias_semantics(renderer, scene, reference):
    """Acne vanishes once the bias passes about texel_world * tan(theta), and not far below it.

    Nearest sampling puts the stored depth within half a texel's slope of
    the receiver's, so the measured threshold sits near half of
    t * tan(theta): the test brackets it with GRAZING_LOW and GRAZING_HIGH.
    """
    b = grazing_predicted_bias(renderer, scene, reference)
    hi, _ = measure(renderer, scene, reference, "grazing", resolution=2048, bias=tol.GRAZING_HIGH * b)
    lo, _ = measure(renderer, scene, reference, "grazing", resolution=2048, bias=tol.GRAZING_LOW * b)
    assert hi["acne_rate"] <= tol.ACNE_MAX, hi
    assert lo["acne_rate"] >= tol.GRAZING_ACNE_PRESENT, lo


@pytest.mark.parametrize("name", ["spot_cube", "directional_cube", "point_ring"])
def test_far_from_origin(renderer, scene, name):
    """50 km from the origin gives the same rates as at the origin (camera-relative float64 rebasing)."""
    from texval.reference import render_reference

    near_scene = scene(name)
    far_scene = near_scene.translated([50000.0, 0.0, 0.0])
    cfg = ShadowMapConfig(resolution=2048, bias=tol.WORKING_BIAS)
    rates = []
    for sc in (near_scene, far_scene):
        ref = render_reference(sc, shaded=False)
        ras = renderer.render(sc, cfg)
        rates.append(build_result(sc, "moderngl", cfg, ref, ras, [0])["lights"][0])
    for k in ("acne_rate", "leak_rate"):
        assert abs(rates[0][k] - rates[1][k]) <= tol.FAR_RATE_TOL, (k, rates)
    assert rates[0]["receiver_pixels"] == rates[1]["receiver_pixels"], rates


def test_far_from_origin_breaks_without_rebasing(scene):
    """Negative control: rebasing on the world origin at 50 km ruins the reference."""
    from texval.reference import render_reference

    far_scene = scene("spot_cube").translated([50000.0, 0.0, 0.0])
    good = render_reference(far_scene, shaded=False).light(0)
    bad = render_reference(far_scene, shaded=False, origin=np.zeros(3)).light(0)
    rec = good.receivers & bad.receivers
    differ = np.count_nonzero((good.visibility > 0.5)[rec] != (bad.visibility > 0.5)[rec]) / rec.sum()
    assert differ > tol.FAR_NO_REBASE_MIN_DIFF, differ


@pytest.mark.parametrize("fmt,bits", [("d24", 24), ("d32f", 32)])
def test_depth_formats(gl_ctx, renderer, scene, reference, fmt, bits):
    sc = scene("spot_cube")
    cfg = ShadowMapConfig(resolution=512, depth_format=fmt)
    lv = renderer.fit(sc, sc.lights[0], cfg)
    tex, _ = renderer.depth_pass(sc, sc.lights[0], lv, cfg)
    assert gl_ctx.extra.depth_bits(tex.glo) == bits
    tex.release()
    e, _ = measure(renderer, scene, reference, "spot_cube", resolution=2048, bias=tol.WORKING_BIAS, depth_format=fmt)
    assert e["acne_rate"] <= tol.ACNE_MAX


@pytest.mark.parametrize("filt", ["pcf3", "pcf5", "hw"])
def test_filters_soften_edges(renderer, scene, reference, filt):
    """PCF and the hardware compare give fractional V at shadow edges, and stay acne-free at the working bias."""
    e, ras = measure(renderer, scene, reference, "spot_cube", resolution=1024, bias=tol.WORKING_BIAS * 2, filter=filt)
    v = ras.light(0).visibility
    frac = np.count_nonzero((v > 0.01) & (v < 0.99))
    assert frac > tol.FILTER_FRACTIONAL_MIN_PX
    assert e["acne_rate"] <= tol.FILTER_ACNE_MAX


def test_slope_bias_and_normal_offset_reduce_acne(renderer, scene, reference):
    base, _ = measure(renderer, scene, reference, "spot_cube", resolution=1024, bias=0.0)
    slope, _ = measure(renderer, scene, reference, "spot_cube", resolution=1024, bias=0.0, slope_bias=4.0)
    normal, _ = measure(renderer, scene, reference, "spot_cube", resolution=1024, bias=0.0, normal_offset=2.0)
    assert slope["acne_rate"] < tol.ACNE_REDUCTION_FACTOR * base["acne_rate"]
    assert normal["acne_rate"] < tol.ACNE_REDUCTION_FACTOR * base["acne_rate"]


def test_point_slope_bias_reduces_acne(renderer, scene, reference):
    base, _ = measure(renderer, scene, reference, "point_ring", resolution=1024, bias=0.0)
    slope, _ = measure(renderer, scene, reference, "point_ring", resolution=1024, bias=0.0, slope_bias=4.0)
    assert slope["acne_rate"] < tol.ACNE_REDUCTION_FACTOR * base["acne_rate"]


@pytest.mark.parametrize("name", ["spot_cube", "directional_cube"])
def test_each_pass_is_timed(renderer, scene, reference, name):
    """The passes' times add up to at most the frame's, and the frame's is the wall time of render() in ms.

    The test's own clock (perf_counter around the call) is the independent
    measure: a frame time in seconds or microseconds, or one that leaves
    out most of the work, fails.
    """
    sc = scene(name)
    cfg = ShadowMapConfig(resolution=512)
    renderer.render(sc, cfg, lights=[0])  # compiled and warm
    t0 = time.perf_counter()
    ras = renderer.render(sc, cfg, lights=[0])
    wall = (time.perf_counter() - t0) * 1e3
    tm = ras.timing_ms
    # a spot map does not wait for the G-buffer: the lighting pass writes it (no pass of its own)
    assert ("gbuffer" in tm) == (sc.lights[0].type == "directional"), tm
    gb = tm.get("gbuffer", 0.0)
    passes = gb + tm["depth_pass_0"] + tm["light_pass_0"]
    assert min(tm.get("gbuffer", 1.0), tm["depth_pass_0"], tm["light_pass_0"]) > 0, tm
    assert passes <= tm["frame"] <= wall, (tm, wall)
    assert tm["frame"] >= tol.TIMING_FRAME_MIN_SHARE * wall, (tm, wall)
    # technique: depth and lighting passes, plus the G-buffer where a directional map is fitted to it
    assert tm["technique"] == pytest.approx(tm["depth_pass_0"] + tm["light_pass_0"] + gb, rel=1e-12)
    e = build_result(sc, "moderngl", cfg, reference(name), ras, [0])
    assert e["lights"][0]["depth_pass_ms"] == round(tm["depth_pass_0"], 3)
    assert e["timing_ms"]["raster"] == round(tm["frame"], 3)


@pytest.mark.parametrize("name", ["directional_cube", "grazing"])
def test_texel_world_directional_from_the_light_geometry(renderer, scene, reference, name):
    """Directional texel_world = window / R, the window recomputed from the reference's receivers and the light.

    The map is fitted to the visible surface points that face the light: their
    projections on the plane perpendicular to the light, on the map's grid
    axes (v along d x y, u = v x d for a light not near vertical), span a
    square grown by one texel on each side (lightspace.fit_directional).
    Here the points and normals are Mitsuba's primary hits, not the
    rasterizer's G-buffer, so the silhouettes can move the extremes by a
    fraction of a pixel's footprint.
    """
    R = 1024
    sc = scene(name)
    ref = reference(name)
    d = sc.lights[0].direction / np.linalg.norm(sc.lights[0].direction)
    assert abs(d[1]) < 0.9
    v = np.cross(d, [0.0, 1.0, 0.0])
    v /= np.linalg.norm(v)
    u = np.cross(v, d)
    seen = ref.object_id >= 0
    facing = seen & (np.einsum("hwc,c->hw", np.nan_to_num(ref.normal), -d) > 0)
    p = ref.position[facing] - sc.camera.position
    extent = max(np.ptp(p @ u), np.ptp(p @ v))
    expect = extent * (1 + 2.0 / R) / R
    e, _ = measure(renderer, scene, reference, name, resolution=R)
    assert e["texel_world"] == pytest.approx(expect, rel=tol.TEXEL_WORLD_RTOL), (e["texel_world"], expect)


def test_texel_world_spot_formula(renderer, scene, reference):
    """texel_world = median over receivers of 2 w tan(fov/2) / R, w from the reference positions."""
    sc = scene("spot_cube")
    lt = sc.lights[0]
    rl = reference("spot_cube").light(0)
    e, _ = measure(renderer, scene, reference, "spot_cube", resolution=1024)
    w = (reference("spot_cube").position[rl.receivers] - lt.position) @ lt.axis
    expect = np.median(2 * w * np.tan(np.radians(lt.cutoff)) / 1024)
    assert e["texel_world"] == pytest.approx(expect, rel=tol.TEXEL_WORLD_RTOL)
