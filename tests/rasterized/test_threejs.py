"""The three.js backend: three r187 in headless Chromium against the reference and analytic cases.

These tests need Debian's ``chromium`` and ``node_modules`` (``npm ci``); CI
has both after ``setup.sh``. Only when one of them is missing are they
skipped, with the reason. One browser session serves the whole module.
"""

from __future__ import annotations

import json
import textwrap
from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

import tolerances as tol
from helpers import build_result, page_backend_missing
from texval.compare.shadow import error_masks
from texval.conventions import orthographic_matrix, perspective_matrix, threejs_bias_metres
from texval.errors import OptionError
from texval.rasterized.lightspace import cube_edge_distance
from texval.rasterized.threejs import ThreejsShadowConfig




MISSING = page_backend_missing("threejs")
needs_browser = pytest.mark.skipif(MISSING is not None, reason=f"three.js backend unavailable: {MISSING}")


@pytest.fixture(scope="module")
def three():
    if MISSING is not None:
        pytest.skip(f"three.js backend unavailable: {MISSING}")
    from texval.rasterized.threejs import ThreejsRenderer

    with ThreejsRenderer() as r:
        yield r


def small(sc, size=128):
    return replace(sc, camera=replace(sc.camera, resolution=(size, size)))


@lru_cache(maxsize=None)
def small_library(name: str, size: int = 128):
    from texval.scenes import load_scene

    return small(load_scene(name), size)


@lru_cache(maxsize=None)
def small_reference(name: str, size: int = 128):
    from texval.reference import render_reference

    return render_reference(small_library(name, size), shaded=False)


def scene_from(tmp_path, name, body):
    from texval.scenes import load_scene

    p = tmp_path / f"{name}.toml"
    p.write_text(textwrap.dedent(body))
    return load_scene(p)


def entry(three, name, size=128, **cfg):
    sc = small_library(name, size)
    config = ThreejsShadowConfig(**cfg)
    ras = three.render(sc, config, lights=[0])
    return build_result(sc, "threejs", config, small_reference(name, size), ras, [0]), ras


# -- same scene, same pixels ---------------------------------------------------------
@pytest.mark.parametrize("offset", [0.0, 1.0e6])
def test_camera_agreement(three, scene, reference, offset):
    """three.js's position pass puts the floor at the reference's primary hits within 1e-4 m (also 1000 km out,
    where float32 world coordinates would be 6 cm apart: only camera-relative geometry keeps the pixels)."""
    from texval.reference import render_reference

    sc = small(scene("spot_cube"), 256)
    if offset:
        sc = sc.translated([offset, offset, -offset])
    ref = render_reference(sc, shaded=False, lights=[])
    ras = three.render(sc, ThreejsShadowConfig(), lights=[])
    floor = (ref.object_id == 0) & (ras.object_id == 0)
    assert floor.sum() > 0.3 * floor.size
    err = np.abs(ras.position[floor] - ref.position[floor]).max()
    assert err < tol.POSITION_TOL_M, err
    # three's own interpolated positions (what its shadow lookup uses): on the reference's floor plane
    # within 1e-4 m, and within THREE_INTERPOLATION_PX pixel footprints of the reference's hit
    ip = ras.meta["interpolated_position"]
    assert np.abs(ip[..., 1] - ref.position[..., 1])[floor].max() < tol.POSITION_TOL_M
    foot = np.maximum(np.linalg.norm(np.gradient(ref.position, axis=0), axis=-1), np.linalg.norm(np.gradient(ref.position, axis=1), axis=-1))
    ok = floor & np.isfinite(foot)
    assert np.all(np.linalg.norm(ip - ref.position, axis=-1)[ok] <= tol.THREE_INTERPOLATION_PX * foot[ok] + tol.POSITION_TOL_M)
    assert ras.meta["interpolated_offset_px"]["max"] < tol.THREE_INTERPOLATION_PX, ras.meta["interpolated_offset_px"]
    ids = ref.object_id
    same = (ndimage.maximum_filter(ids, size=3) == ids) & (ndimage.minimum_filter(ids, size=3) == ids)
    assert same.sum() > 0.9 * ids.size
    assert np.count_nonzero(ras.object_id[same] != ids[same]) == 0


# -- the visibility extraction ----------------------------------------------------------
HALF = """
format = 1
name = "half_shadow"
[camera]
position = [0.0, 8.0, 8.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 50.0
resolution = [128, 128]
[[lights]]
type = "directional"
direction = [1.0, -1.0, 0.0]
irradiance = [2.0, 2.0, 2.0]
[materials.white]
type = "diffuse"
albedo = [1.0, 1.0, 1.0]
[[objects]]
shape = "plane"
size = [8.0, 8.0]
material = "white"
casts_shadows = false
[[objects]]
shape = "plane"
size = [2.0, 2.0]
translate = [-2.0, 2.0, 0.0]
material = "white"
"""


def _half_truth(pos):
    """Analytic V* on the floor of HALF: the caster plane (x in [-3, -1], |z| < 1, y = 2) under light (1, -1, 0)
    shadows floor points x in [-1, 1], |z| < 1; also the distance (m) to that rectangle's edge."""
    x, z = pos[..., 0], pos[..., 2]
    inside = (np.abs(x) < 1.0) & (np.abs(z) < 1.0)
    edge = np.minimum(np.abs(np.abs(x) - 1.0), np.abs(np.abs(z) - 1.0))
    edge = np.where(inside | (np.abs(x) < 1.0) | (np.abs(z) < 1.0), edge, np.hypot(np.abs(x) - 1.0, np.abs(z) - 1.0))
    return ~inside, edge


@pytest.mark.parametrize("shadow_type", ["basic", "pcf"])
def test_visibility_ratio_half_shadowed_plane(three, tmp_path, shadow_type):
    """V = shadowed / unshadowed is three's shadow factor: 1 and 0 exactly away from the edge, fractional only near it.

    The caster is a one-sided plane facing the light, so its front faces must
    be in the map (``shadow_side="front"``); the floor casts nothing (so it
    cannot self-shadow at bias 0).
    """
    sc = scene_from(tmp_path, "half_shadow", HALF)
    f = three.render(sc, ThreejsShadowConfig(shadow_type=shadow_type, shadow_side="front"))
    lf = f.light(0)
    floor = f.object_id == 0
    lit_true, edge = _half_truth(f.position)
    texel = float(np.nanmedian(lf.texel_world[floor]))
    band = tol.THREE_PCF_EDGE_TEXELS * texel * np.sqrt(2.0)  # the floor's footprint of a texel along x is sqrt(2) wider
    far = floor & (edge > band)
    V = lf.visibility
    assert np.count_nonzero(far & lit_true) > 500 and np.count_nonzero(far & ~lit_true) > 300
    assert np.abs(V[far & lit_true] - 1.0).max() <= tol.THREE_V_LIT_EXACT
    assert V[far & ~lit_true].max() <= tol.THREE_V_LIT_EXACT
    frac = floor & (V > tol.THREE_V_LIT_EXACT) & (V < 1.0 - tol.THREE_V_LIT_EXACT)
    if shadow_type == "basic":
        assert not frac.any()  # one nearest compare: V is 0 or 1
    else:
        assert frac.any() and not (frac & far).any()


def test_one_sided_plane_casts_nothing_by_default(three, tmp_path):
    """three's default shadow side draws a FrontSide material's back faces: the plane facing the light casts no shadow."""
    sc = scene_from(tmp_path, "half_shadow", HALF)
    f = three.render(sc, ThreejsShadowConfig(shadow_type="basic"))
    assert f.meta["settings"]["shadow_side_resolved"] == "back"
    floor = f.object_id == 0
    assert np.abs(f.light(0).visibility[floor] - 1.0).max() <= tol.THREE_V_LIT_EXACT


CONE = """
format = 1
name = "cone"
[camera]
position = [0.0, 7.0, 6.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 50.0
resolution = [128, 128]
[[lights]]
type = "spot"
position = [0.5, 3.0, 0.0]
look_at = [0.5, 0.0, 0.0]
cutoff = 30.0
intensity = [5.0, 5.0, 5.0]
[materials.white]
type = "diffuse"
albedo = [1.0, 1.0, 1.0]
[[objects]]
shape = "plane"
size = [8.0, 8.0]
material = "white"
"""


def test_spot_cone_units_and_dark_pixels(three, tmp_path):
    """Inside the cone three's Lambert equals I cos(theta) / (pi d^2) (the conventions' light mapping);
    outside it the unshadowed render is 0, V is undefined there and is set to 1."""
    sc = scene_from(tmp_path, "cone", CONE)
    f = three.render(sc, ThreejsShadowConfig())
    lf = f.light(0)
    floor = f.object_id == 0
    d = np.array([0.5, 3.0, 0.0]) - f.position
    dist = np.linalg.norm(d, axis=-1)
    cos_t = d[..., 1] / dist  # floor normal +y; the spot axis is -y, so the same cosine is the angle to the axis
    ang = np.degrees(np.arccos(np.clip(cos_t, -1, 1)))
    inside = floor & (ang < 30.0 - 0.5)
    outside = floor & (ang > 30.0 + 0.5)
    assert inside.sum() > 500 and outside.sum() > 500
    expect = 5.0 * cos_t / (np.pi * dist**2)
    un = lf.extra["unshadowed"]
    # three shades at its interpolated position, up to THREE_INTERPOLATION_PX off the pixel centre:
    # allow that fraction of the expected value's change to the neighbouring pixels
    gy, gx = np.gradient(np.where(floor, expect, np.nan))
    slack = tol.THREE_INTERPOLATION_PX * np.hypot(gx, gy)
    ok = inside & np.isfinite(slack)
    assert ok.sum() > 400
    for img in (un, f.shaded[..., 1]):  # the visibility render and the ordinary frame
        err = np.abs(img[ok] - expect[ok])
        assert np.all(err <= tol.THREE_LAMBERT_REL * expect[ok] + slack[ok]), (err / expect[ok]).max()
    assert np.all(un[outside] == 0.0)
    assert np.all(lf.visibility[outside] == 1.0)
    assert np.all(np.isnan(lf.visibility[f.object_id < 0]))


# -- each light type, the library scenes ------------------------------------------------------
@pytest.mark.parametrize("name", ["spot_cube", "point_ring", "directional_cube"])
def test_light_types_at_three_defaults(three, name):
    """At three's defaults (512 map, PCF, bias 0, back faces in the map) the shadows match the reference."""
    res, ras = entry(three, name)
    e = res["lights"][0]
    assert e["status"] == "ok" and e["receiver_pixels"] > 3000, e
    assert e["acne_rate"] + e["leak_rate"] <= tol.THREE_SMALL_ERROR_MAX, e
    assert res["versions"]["three"] == "187"
    s = res["settings"]
    assert (s["resolution"], s["shadow_type"], s["bias"], s["normal_bias"], s["shadow_side_resolved"]) == (512, "pcf", 0.0, 0.0, "back")
    assert ras.meta["light_views"][0]["shadow_map"]["width"] == 512
    assert ras.meta["light_views"][0]["shadow_map"]["cube"] == (name == "point_ring")
    tm = ras.timing_ms
    assert tm["technique"] > 0 and tm["startup"] > 0 and "depth_pass_0" in tm and tm["frame"] >= tm["technique"]


@pytest.mark.parametrize("name", ["spot_cube", "point_ring", "directional_cube"])
def test_both_sides_in_the_map_give_acne_at_zero_bias(three, name):
    res, _ = entry(three, name, shadow_side="double")
    assert res["lights"][0]["acne_rate"] >= tol.THREE_DOUBLE_SIDED_ACNE_MIN, res["lights"][0]


def test_point_vsm_is_unsupported(three):
    res, _ = entry(three, "point_ring", shadow_type="vsm")
    e = res["lights"][0]
    assert e["status"] == "unsupported" and "VSM" in e["reason"]


def test_directional_default_frustum_is_threes_box(three):
    res, ras = entry(three, "directional_cube", frustum="default")
    v = ras.meta["light_views"][0]
    assert v["three_camera"]["left"] == -5 and v["three_camera"]["right"] == 5
    assert (v["near"], v["far"], v["window"]) == (0.5, 500.0, 10.0)
    tw = ras.light(0).texel_world
    assert np.allclose(tw[np.isfinite(tw)], 10.0 / 512)
    fitted = entry(three, "directional_cube")[1].meta["light_views"][0]
    assert fitted["frustum"] == "fitted" and fitted["window"] != 10.0
    for k in ("left", "right", "bottom", "top", "near", "far"):  # what three's shadow camera holds, read back from the page
        assert fitted["three_camera"][k] == pytest.approx(fitted[k], rel=1e-12, abs=1e-12), k


@pytest.mark.parametrize("side, bias", [("default", 0.0), ("double", -0.002), ("double", -0.01)])
def test_point_cube_seams(three, side, bias):
    """Errors within a few texels of a cube-face edge are no more frequent than elsewhere: moderngl's seam test
    (tests/techniques/shadow_map/test_shadows_e2e.py::test_cube_seams_not_concentrated, same band and tolerances)
    on three's cube shadow maps, at its defaults (back faces, no acne) and with both faces in the map below
    (-0.002 = 0.034 m, acne 0.3 %) and above (-0.01 = 0.16 m) point_ring's critical shadow.bias at 512 texels."""
    R = 512
    sc = small_library("point_ring", 256)
    rl = small_reference("point_ring", 256).light(0)
    ras = three.render(sc, ThreejsShadowConfig(resolution=R, shadow_side=side, bias=bias), lights=[0]).light(0)
    d = np.nan_to_num(small_reference("point_ring", 256).position - sc.lights[0].position)
    edge = cube_edge_distance(d)
    m = error_masks(rl.visibility > 0.5, np.nan_to_num(ras.visibility, nan=1.0), mask=rl.receivers)
    err = m["acne_all"] | m["leak"]
    band = rl.receivers & (edge < tol.SEAM_BAND_TEXELS * 2.0 / R)
    rest = rl.receivers & ~band
    assert band.sum() > 300
    assert err[band].mean() <= tol.SEAM_MAX_RATIO * err[rest].mean() + tol.SEAM_ABS_SLACK


# -- shadow.bias in metres ---------------------------------------------------------------
def _window_z(matrix, depth):
    """Window depth 0.5 z_ndc + 0.5 of the point at view depth ``depth`` on the axis (an independent path: the matrix)."""
    h = matrix @ np.array([0.0, 0.0, -depth, 1.0])
    return 0.5 * h[2] / h[3] + 0.5


def _flip_depth(matrix, z_target, lo, hi):
    """View depth whose window depth is ``z_target`` (bisection; z grows with depth)."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _window_z(matrix, mid) < z_target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@settings(max_examples=60, deadline=None)
@given(
    near=st.floats(0.05, 5.0), ratio=st.floats(2.0, 1e4), frac=st.floats(0.05, 0.95),
    bias=st.floats(-2e-3, 2e-3), kind=st.sampled_from(["spot", "point", "directional"]),
)
def test_bias_metres_against_projection_and_bisection(near, ratio, frac, bias, kind):
    """threejs_bias_metres equals w - w', w' found by bisection on the projection matrix's window depth."""
    far = near * ratio
    w = near + frac * (far - near)
    m = orthographic_matrix(-1, 1, -1, 1, near, far) if kind == "directional" else perspective_matrix(90.0, 1.0, near, far)
    z = _window_z(m, w) + bias
    if not (_window_z(m, near) < z < _window_z(m, far)):
        return  # the flip lies outside the camera's range: the closed form extrapolates, bisection cannot
    expect = w - _flip_depth(m, z, near, far)
    got = float(threejs_bias_metres(bias, kind, near, far, w))
    assert got == pytest.approx(expect, rel=1e-6, abs=1e-9 * far)
    if abs(bias) > 1e-12:
        assert np.sign(got) == -np.sign(bias)


def test_bias_metres_point_is_radial():
    """For a point light the axis-depth metres scale to the Euclidean (contract) depth by |d| / max|d_i|."""
    b_axis = threejs_bias_metres(-1e-3, "point", 0.5, 20.0, 4.0)
    b = threejs_bias_metres(-1e-3, "point", 0.5, 20.0, 4.0, radial_scale=np.sqrt(3.0))
    assert b == pytest.approx(np.sqrt(3.0) * b_axis)


FLIP = """
format = 1
name = "flip"
[camera]
position = [0.0, 2.5, 7.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 40.0
resolution = [128, 128]
[[lights]]
{light}
[materials.white]
type = "diffuse"
albedo = [1.0, 1.0, 1.0]
[[objects]]
shape = "plane"
size = [10.0, 10.0]
material = "white"
[[objects]]
shape = "plane"
size = [1.5, 1.5]
translate = [0.0, 3.0, 0.0]
material = "white"
"""
FLIP_LIGHTS = {
    "spot": 'type = "spot"\nposition = [0.0, 6.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\ncutoff = 40.0\nintensity = [10.0, 10.0, 10.0]',
    "directional": 'type = "directional"\ndirection = [0.0, -1.0, 0.0]\nirradiance = [1.0, 1.0, 1.0]',
}


@pytest.mark.parametrize("kind", ["spot", "directional"])
def test_bias_flip_through_three(three, tmp_path, kind):
    """A receiver 3 m behind its caster along the light turns lit where three's shadow.bias reaches 3 m.

    The flip bias comes from the shadow camera's projection matrix (window
    depth of caster minus receiver); threejs_bias_metres must put it at 3 m,
    and three must shadow the receiver at 0.8 of it and light it at 1.25.
    """
    sc = scene_from(tmp_path, f"flip_{kind}", FLIP.format(light=FLIP_LIGHTS[kind]))
    base = ThreejsShadowConfig(shadow_type="basic", shadow_side="front")
    v = three.render(sc, base).meta["light_views"][0]
    n, f = v["near"], v["far"]
    if kind == "spot":  # the spot at y = 6 looks down: caster at view depth 3, floor at 6
        m = perspective_matrix(80.0, 1.0, n, f)
        w_c, w_r = 3.0, 6.0
    else:  # orthographic: only the 3 m difference matters
        m = orthographic_matrix(-1, 1, -1, 1, n, f)
        w_r = 0.5 * (n + f)
        w_c = w_r - 3.0
    b_star = _window_z(m, w_c) - _window_z(m, w_r)
    assert b_star < 0
    lo, hi = (float(threejs_bias_metres(k * b_star, kind, n, f, w_r)) for k in (0.8, 1.25))
    assert lo < 3.0 < hi
    shade = {}
    for k in (0.8, 1.25):
        fr = three.render(sc, base.with_(bias=k * b_star))
        under = (fr.object_id == 0) & (np.abs(fr.position[..., 0]) < 0.6) & (np.abs(fr.position[..., 2]) < 0.6)
        assert under.sum() > 100
        shade[k] = fr.light(0).visibility[under]
    assert np.mean(shade[0.8] < 0.5) >= tol.THREE_BIAS_FLIP_SHARE
    assert np.mean(shade[1.25] > 0.5) >= tol.THREE_BIAS_FLIP_SHARE


# -- reflections ---------------------------------------------------------------------
def test_cube_reflection_matches_moderngl(three, gl_ctx):
    """three's CubeCamera + envMap mirror against texval's own cube map: the same lookup, nearly the same pixels."""
    from texval.compare.images import mae
    from texval.rasterized.reflections import ReflectionRenderer
    from texval.techniques.reflection_map.config import ReflectionConfig

    sc = small_library("reflect_room", 128)
    k = sc.mirror_objects()[0]
    cfg = ReflectionConfig(method="cube", cube_resolution=128)
    t = three.render_reflection(sc, cfg, k)
    r = ReflectionRenderer(gl_ctx)
    try:
        g = r.render(sc, cfg, k)
    finally:
        r.release()
    mask = t.mirror_mask & g.mirror_mask
    assert mask.sum() > 500
    assert np.count_nonzero(t.mirror_mask != g.mirror_mask) <= 0.02 * mask.sum()
    assert mae(g.image, t.image, mask=mask) <= tol.THREE_MIRROR_VS_MODERNGL_MAE
    for method in ("box", "sphere"):
        with pytest.raises(OptionError, match="unsupported by the threejs backend"):
            three.render_reflection(sc, ReflectionConfig(method=method, cube_resolution=64), k)


# -- errors ---------------------------------------------------------------------------------
def test_config_validation_names_the_flag():
    for kw, flag in (({"shadow_type": "pcfsoft"}, "--threejs-shadow-type"), ({"bias": float("nan")}, "--threejs-bias"),
                     ({"normal_bias": float("inf")}, "--threejs-normal-bias"), ({"radius": -1.0}, "--threejs-radius"),
                     ({"blur_samples": 0}, "--threejs-blur-samples"), ({"shadow_side": "left"}, "--threejs-shadow-side"),
                     ({"frustum": "tight"}, "--threejs-frustum"), ({"resolution": 0}, "--resolution"),
                     ({"shadow_alpha": False}, "--shadow-alpha")):
        with pytest.raises(OptionError, match=flag):
            ThreejsShadowConfig(**kw)
    assert ThreejsShadowConfig(bias=-1e-4).bias == -1e-4  # three's bias may be negative
    d = ThreejsShadowConfig.three_defaults()
    assert (d.resolution, d.shadow_type, d.bias, d.normal_bias, d.frustum) == (512, "pcf", 0.0, 0.0, "default")


def _cli(capsys, *args):
    from texval.cli import main

    rc = main(list(args))
    return rc, capsys.readouterr()


def test_missing_chromium_is_one_line_exit_3(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("TEXVAL_CHROMIUM", str(tmp_path / "no-such-chromium"))
    rc, cap = _cli(capsys, "compare", "spot_cube", "--backend", "threejs")
    assert rc == 3  # the environment, not the input (exit 2 is for bad input and options)
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("texval: error:") and "Debian package chromium" in lines[0]


@pytest.mark.parametrize("stale", [False, True])
def test_missing_or_stale_node_modules_is_one_line_exit_3(monkeypatch, capsys, tmp_path, stale):
    nm = tmp_path / "node_modules"
    if stale:
        (nm / "three" / "build").mkdir(parents=True)
        for f in ("three.module.js", "three.core.js"):
            (nm / "three" / "build" / f).write_text("")
        (nm / "three" / "package.json").write_text(json.dumps({"version": "0.160.0"}))
    monkeypatch.setenv("TEXVAL_NODE_MODULES", str(nm))
    rc, cap = _cli(capsys, "compare", "spot_cube", "--backend", "threejs")
    assert rc == 3  # the environment, not the input
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("texval: error:") and "npm ci" in lines[0]
    assert ("node_modules is stale" in lines[0]) == stale


def test_cli_options_belong_to_their_backend(capsys):
    rc, cap = _cli(capsys, "compare", "spot_cube", "--backend", "threejs", "--bias", "0.1")
    assert rc == 2 and "option --bias" in cap.err and "--threejs-" in cap.err
    rc, cap = _cli(capsys, "compare", "spot_cube", "--threejs-bias", "-1e-4")
    assert rc == 2 and "option --threejs-bias" in cap.err
    rc, cap = _cli(capsys, "compare", "spot_cube", "--backend", "threejs", "--threejs-shadow-type", "soft")
    assert rc == 2 and "option --threejs-shadow-type" in cap.err


@needs_browser
def test_cli_compare_end_to_end(capsys, tmp_path):
    """`texval compare --backend threejs --json` on a small scene: the contract's keys, three's revision and settings."""
    p = tmp_path / "small.toml"
    from texval.scenes import library_path

    p.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [128, 128]"))
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "threejs", "--resolution", "512", "--threejs-bias", "-1e-4", "--json")
    assert rc == 0, cap.err
    res = json.loads(cap.out)
    assert res["backend"] == "threejs" and res["versions"]["three"] == "187"
    assert res["settings"]["bias"] == -1e-4 and res["settings"]["shadow_type"] == "pcf"
    e = res["lights"][0]
    assert e["status"] == "ok" and e["bias_m_median"] > 0
    assert {"technique", "startup", "raster"} <= set(res["timing_ms"])


def test_cutout_shadows_through_alpha_map(three):
    """fence: three's alphaMap + alphaTest cut the shadow's gaps (the reference's V* is lit there); a one-sided
    cut-out plane needs both faces in the map to cast at all."""
    res, _ = entry(three, "fence", size=256, resolution=2048, shadow_side="double", bias=-5e-4)
    e = res["lights"][0]
    assert e["status"] == "ok" and e["acne_rate"] + e["leak_rate"] <= tol.THREE_SMALL_ERROR_MAX, e
    res, _ = entry(three, "fence", size=256, resolution=1024)
    assert res["lights"][0]["leak_rate"] >= 0.9  # three's default side: the fence casts nothing


# -- texval sweep --backend threejs -----------------------------------------------------------
def _small_spot(tmp_path):
    from texval.scenes import library_path

    p = tmp_path / "small.toml"
    p.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [128, 128]"))
    return p


def _csv(path):
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@needs_browser
def test_cli_sweep_and_compare_end_to_end(capsys, tmp_path):
    """A tiny `texval sweep --backend threejs` over three's shadow.bias (both faces in the map) on a 128 x 128
    spot_cube, against `texval compare` at -0.005 (a second path: compare's session and scoring): the row equals
    the compare entry; the result JSON names three's revision and every setting; at bias 0 a double-sided
    map self-shadows about half the lit receivers, at -0.005 (0.045 m, above moderngl's measured critical 0.042 m
    at 512 texels) the acne is gone. A rerun computes nothing; one more bias value computes one unit."""
    import os

    p = _small_spot(tmp_path)
    out = tmp_path / "sw"
    args = ["sweep", str(p), "--out", str(out), "--backend", "threejs", "--resolution", "512",
            "--threejs-shadow-side", "double", "--quiet"]
    rc, cap = _cli(capsys, *args, "--threejs-bias", "0,-0.005")
    assert rc == 0, cap.err
    rows = _csv(out / "sweep.csv")
    assert {"threejs_shadow_type", "threejs_bias", "threejs_normal_bias", "threejs_radius"} <= set(rows[0])
    assert [float(r["threejs_bias"]) for r in rows] == [0.0, -0.005]
    assert all((r["backend"], r["threejs_shadow_type"], r["threejs_shadow_side"], r["resolution"]) == ("threejs", "pcf", "double", "512")
               for r in rows)
    for r in rows[1:]:  # one compare (its reference with the sub-pixel grid costs more than the sweep's frames)
        rc, cap = _cli(capsys, "compare", str(p), "--backend", "threejs", "--resolution", "512", "--threejs-shadow-side", "double",
                       "--threejs-bias", r["threejs_bias"], "--json")
        assert rc == 0, cap.err
        res = json.loads(cap.out)
        assert res["backend"] == "threejs" and res["versions"]["three"] == "187"
        s = res["settings"]
        assert (s["resolution"], s["bias"], s["shadow_side"], s["shadow_side_resolved"], s["shadow_type"]) == (
            512, float(r["threejs_bias"]), "double", "double", "pcf")
        e = res["lights"][0]
        for k in ("acne_rate", "leak_rate", "boundary_error_px"):
            assert float(r[k]) == pytest.approx(e[k], abs=1e-12), k
        assert float(r["bias"]) == pytest.approx(e["bias_m_median"], rel=1e-6)
        assert float(r["technique_ms"]) > 0
    acne0, acne5 = (float(r["acne_rate"]) for r in rows)
    assert acne0 >= tol.THREE_DOUBLE_SIDED_ACNE_MIN and acne5 <= tol.THREE_SMALL_ERROR_MAX
    summary = json.loads((out / "summary.json").read_text())
    (e,) = summary["entries"]
    assert e["critical_backend_bias"] == (-0.005 if acne5 <= summary["acne_target"] else None)
    # resume: nothing recomputed; a longer axis computes the new value only
    units = sorted((out / "units").glob("*.json"))
    stamps = {u.name: os.stat(u).st_mtime_ns for u in units}
    before = (out / "sweep.csv").read_bytes()
    rc, cap = _cli(capsys, *args, "--threejs-bias", "0,-0.005")
    assert rc == 0 and (out / "sweep.csv").read_bytes() == before
    rc, cap = _cli(capsys, *args, "--threejs-bias", "0,-0.005,-0.002")
    assert rc == 0, cap.err
    after = {u.name: os.stat(u).st_mtime_ns for u in (out / "units").glob("*.json")}
    assert len(after) == 3 and all(after[k] == v for k, v in stamps.items())
    assert [float(r["threejs_bias"]) for r in _csv(out / "sweep.csv")] == [0.0, -0.005, -0.002]


@pytest.mark.parametrize("args, flag", [
    (["--threejs-bias", "-1e-3"], "--threejs-bias"),  # the default backend axis is moderngl
    (["--backend", "threejs", "--bias", "0.1"], "--bias"),
    (["--backend", "threejs", "--filter", "pcf3"], "--filter"),
    (["--backend", "threejs", "--threejs-shadow-type", "soft"], "--threejs-shadow-type"),
    (["--backend", "threejs", "--threejs-blur-samples", "0"], "--threejs-blur-samples"),
    (["--backend", "threejs", "--threejs-bias", "log:-1e-4:1e-2:3"], "--threejs-bias"),
    (["--backend", "threejs", "--threejs-radius", "1,-1"], "--threejs-radius"),
    (["--backend", "moderngl", "--bias", "log:-1e-4:-1e-2:3"], "--bias"),
])
def test_cli_sweep_threejs_options_are_checked_first(capsys, tmp_path, args, flag):
    """Bad or misplaced three.js sweep options: one line naming the option, exit 2, before anything renders."""
    rc, cap = _cli(capsys, "sweep", "spot_cube", "--out", str(tmp_path / "o"), *args)
    lines = cap.err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and f"option {flag}" in lines[0], cap.err
    assert not (tmp_path / "o").exists()


def test_threejs_sweep_units_cover_the_axes_with_distinct_keys(scene):
    """Units: the cross product of resolution and every three.js axis, one key and one depends each (resume never
    mixes two settings); negative log ranges for shadow.bias."""
    from texval.kit.axes import parse_axis
    from texval.techniques.registry import technique
    from texval.techniques.session import Session
    from texval.techniques.shadow_map.config import ShadowMapConfig

    biases = parse_axis("--threejs-bias", "log:-1e-4:-1e-2:3")
    assert biases == pytest.approx([-1e-4, -1e-3, -1e-2])
    axes = {ShadowMapConfig: {"resolution": (512, 2048)},
            ThreejsShadowConfig: {"bias": tuple(biases), "shadow_side": ("default", "double"), "shadow_type": ("pcf", "basic")}}
    s = Session(scene("spot_cube"), backend="threejs", backends=("threejs",), axes=axes)
    t = technique("shadow_map")
    units = t.units(s)
    assert len(units) == 2 * 3 * 2 * 2
    assert len({u.key() for u in units}) == len(units)
    settings = {(u.resolution, *(v for _, v in u.backend_settings)) for u in units}
    assert len(settings) == len(units)
    for u in units:
        cfg = s.raster_settings("threejs").with_(resolution=u.resolution, **dict(u.backend_settings))
        assert isinstance(cfg, ThreejsShadowConfig) and cfg.normal_bias == 0.0 and cfg.frustum == "fitted"
        assert "biases" not in t.depends(s, u)["settings"]  # three's bias is in the unit, not the moderngl axis


def test_own_config_entries_critical_is_the_smallest_metre_bias_under_the_acne_target():
    from texval.techniques.shadow_map.predict import ACNE_TARGET
    from texval.techniques.shadow_map.sweep import own_config_entries

    def doc(b3, bm, acne, leak):
        head = {"backend": "threejs", "light": 0, "light_type": "spot", "resolution": 512, "slope_bias": "n/a",
                "normal_offset": "n/a", "filter": "threejs:x", "depth_format": "n/a", "backend_settings": {"bias": b3, "shadow_side": "double"}}
        row = {"bias": bm, "acne_rate": acne, "leak_rate": leak, "boundary_error_px": 0.1, "raster_ms": 1.0, "technique_ms": 1.0,
               "texel_world": 0.02}
        return {"summary": {**head, "status": "ok"}, "rows": [row]}

    docs = [doc(0.0, 0.0, 0.5, 0.0), doc(-0.01, 0.09, 0.0, 0.02), doc(-0.002, 0.018, ACNE_TARGET, 0.003), doc(-0.001, 0.009, 0.01, 0.001)]
    (e,) = own_config_entries(docs)
    assert (e["critical_backend_bias"], e["critical_bias"]) == (-0.002, 0.018)
    assert e["best"]["backend_bias"] == -0.002 and e["biases"] == 4
    assert e["backend_settings"] == {"shadow_side": "double"}
    (e,) = own_config_entries(docs[:1])
    assert e["critical_bias"] is None and e["critical_backend_bias"] is None
