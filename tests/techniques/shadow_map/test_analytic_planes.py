"""Shadow-map filtering and the acne prediction against closed forms on one planar receiver.

The scene is a single 3 m square plane (receiver and its own caster) under a
directional or a spot light, seen obliquely so that the pixel centres fall at
every offset within the shadow texels (a camera looking straight down at a
plane aliases with the texel grid and misses the texel edges).

Two closed forms:

- Bilinear interpolation of a depth field that is affine in map space
  reproduces it exactly. A plane's window depth is affine in the light's
  screen space for orthographic and for perspective maps alike, so the
  ``depth-bilinear`` filter must give ``w - w' = 0`` on the plane, up to
  float32 and depth-buffer rounding, where nearest sampling (``none``) is off
  by up to half a texel's slope.
- With nearest sampling, a planar receiver whose light direction makes the
  angle theta with its normal, and whose slope runs along a map axis, has
  ``w - w' = A du`` with ``A = t tan(theta)`` (t the texel's world width,
  du uniform in [-1/2, 1/2]): the worst case is ``t tan(theta) / 2`` (Isidoro
  2006) and the acne rate at bias b is ``1/2 - b / A``, so the critical bias
  (acne rate 0.001) is ``A (1/2 - 0.001)``.
"""

from __future__ import annotations

import numpy as np
import pytest

import tolerances as tol
from texval.techniques.shadow_map.predict import ACNE_TARGET, critical_bias_map, depth_slopes
from texval.techniques.shadow_map.sweep import Unit, prediction_agrees, reference_payload, run_unit
from texval.conventions import rebase
from helpers import ShadowMapConfig

THETA = 60.0  # angle between the light and the plane's normal, degrees

_SCENE = """format = 1
name = "{name}"
description = "one plane, light at {theta} degrees from its normal"

[camera]
position = [0.4, 3.6, 2.9]
look_at = [0.0, 0.0, 0.0]
fov_y = 40.0
resolution = [256, 256]

[[lights]]
{light}

[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[[objects]]
shape = "plane"
size = [3.0, 3.0]
rotate = [{tilt}, 0.0, 0.0]
material = "grey"
"""


def _directional(azimuth_deg: float) -> str:
    """A directional light THETA from the vertical, travelling towards azimuth ``azimuth_deg`` about +y."""
    t, a = np.radians(THETA), np.radians(azimuth_deg)
    d = [float(np.sin(t) * np.cos(a)), float(-np.cos(t)), float(np.sin(t) * np.sin(a))]
    return f'type = "directional"\ndirection = [{d[0]!r}, {d[1]!r}, {d[2]!r}]\nirradiance = [1.0, 1.0, 1.0]'


SPOT = 'type = "spot"\nposition = [-2.2, 2.5, 0.3]\nlook_at = [0.0, 0.0, 0.0]\ncutoff = 50.0\nintensity = [5.0, 5.0, 5.0]'

#: (light, rotation of the plane about x in degrees)
KINDS = {
    # the directional map's grid axes are d x y and the vertical plane through d, so a horizontal
    # plane's slope runs along one grid axis ...
    "aligned": (_directional(0.0), 0.0),
    # ... and tilting the plane about x turns its slope off the grid
    "oblique": (_directional(0.0), 20.0),
    "spot": (SPOT, 0.0),
}


@pytest.fixture(scope="module")
def plane(tmp_path_factory):
    from texval.reference import render_reference
    from texval.scenes import load_scene

    d = tmp_path_factory.mktemp("planes")
    out = {}

    def get(kind):
        if kind not in out:
            f = d / f"plane_{kind}.toml"
            light, tilt = KINDS[kind]
            f.write_text(_SCENE.format(name=f"plane_{kind}", theta=THETA, light=light, tilt=tilt))
            sc = load_scene(str(f))
            out[kind] = (sc, render_reference(sc, shaded=False))
        return out[kind]

    return get


def _interior(sc, ref):
    """Receivers at least 0.3 m (many texels) from the plane's edges, where only the plane is in the map."""
    p = ref.position
    with np.errstate(invalid="ignore"):
        return ref.light(0).receivers & (np.abs(p[..., 0]) < 1.2) & (np.abs(p[..., 2]) < 1.2)


def _taps(renderer, sc, filt, resolution, *, read_map=False):
    """One light pass with per-tap output: (light view, shadow (H, W, 4), w - w' (H, W)[, the map's window depth])."""
    cfg = ShadowMapConfig(resolution=resolution, filter=filt, bias=0.0)
    lt = sc.lights[0]
    gpos, gnrm, gid, _ = renderer.gbuffer(sc)
    lv = renderer.fit(sc, lt, cfg, gpos, gnrm, gid)
    tex, _ = renderer.depth_pass(sc, lt, lv, cfg)
    try:
        shadow, taps = renderer.light_pass(sc, lt, lv, tex, cfg, taps=True)
        depth_map = np.frombuffer(tex.read(), np.float32).reshape(resolution, resolution) if read_map else None
    finally:
        tex.release()
    return (lv, shadow, taps[..., 0]) + ((depth_map,) if read_map else ())


@pytest.mark.parametrize("kind", ["aligned", "spot"])
def test_depth_bilinear_reproduces_planar_depth(renderer, plane, kind):
    """depth-bilinear: the filtered stored depth equals the plane's depth; nearest is off by half a texel's slope."""
    sc, ref = plane(kind)
    inner = _interior(sc, ref)
    assert inner.sum() > 20000
    R = 512
    _, _, lin = _taps(renderer, sc, "depth-bilinear", R)
    _, _, near = _taps(renderer, sc, "none", R)
    assert np.abs(lin[inner]).max() <= tol.BILINEAR_PLANE_DEPTH_TOL_M, np.abs(lin[inner]).max()
    # nearest sampling on the same pixels: the differences span +- half a texel's slope
    assert np.abs(near[inner]).max() >= tol.BILINEAR_NEAREST_SEPARATION * tol.BILINEAR_PLANE_DEPTH_TOL_M
    # the compare outcome at a bias between the two: the filtered plane is acne-free, the nearest one is not
    b = np.float32(tol.BILINEAR_PLANE_DEPTH_TOL_M)
    assert np.count_nonzero(lin[inner] > b) == 0
    assert np.mean(near[inner] > b) > 0.4


def test_depth_bilinear_matches_numpy_interpolation_of_the_map(renderer, scene, reference):
    """On spot_cube (not planar): w' of depth-bilinear equals numpy's bilinear interpolation of the read-back map.

    The map is read back from GL (window depth, row 0 = v 0) and interpolated
    at each pixel's map coordinate (from the reference's surface point and the
    map's projection, float64), then turned into w with the spot's
    perspective depth; the shader's w - w' must equal w minus that.
    Nearest sampling of the same map differs by up to a texel's slope at
    the silhouettes and slopes of the scene.
    """
    from texval.techniques.shadow_map.predict import map_coordinates

    sc = scene("spot_cube")
    ref = reference("spot_cube")
    R = 256
    lv, shadow, lin, z = _taps(renderer, sc, "depth-bilinear", R, read_map=True)
    rec = ref.light(0).receivers
    pos_rel = rebase(np.nan_to_num(ref.position), sc.camera.position).astype(np.float64)
    uv, _ = map_coordinates(lv, pos_rel)
    # bilinear interpolation between texel centres, clamped at the edges (GL_LINEAR, clamp to edge)
    fx = np.clip(uv[..., 0] * R - 0.5, 0, R - 1)
    fy = np.clip(uv[..., 1] * R - 0.5, 0, R - 1)
    x0 = np.minimum(np.floor(fx).astype(int), R - 2)
    y0 = np.minimum(np.floor(fy).astype(int), R - 2)
    ax, ay = fx - x0, fy - y0
    zl = ((1 - ax) * (1 - ay) * z[y0, x0] + ax * (1 - ay) * z[y0, x0 + 1]
          + (1 - ax) * ay * z[y0 + 1, x0] + ax * ay * z[y0 + 1, x0 + 1])
    zn = z[np.clip(np.floor(uv[..., 1] * R).astype(int), 0, R - 1), np.clip(np.floor(uv[..., 0] * R).astype(int), 0, R - 1)]

    def to_w(zw):
        ndc = 2.0 * zw - 1.0
        return 2.0 * lv.far * lv.near / ((lv.far + lv.near) - ndc * (lv.far - lv.near))

    w = shadow[..., 1].astype(np.float64)
    inside = rec & np.all((uv > 1.0 / R) & (uv < 1 - 1.0 / R), axis=-1) & np.isfinite(w)
    shader_wl = w - lin
    err = np.abs(shader_wl - to_w(zl))[inside]
    assert np.percentile(err, 99) <= tol.BILINEAR_MAP_TOL_M, np.percentile(err, 99)
    # nearest differs: the test can tell the filters apart on this scene
    assert np.percentile(np.abs(to_w(zn) - to_w(zl))[inside], 99) >= tol.BILINEAR_NEAREST_SEPARATION * tol.BILINEAR_MAP_TOL_M


@pytest.mark.parametrize("kind", ["aligned", "oblique", "spot"])
def test_prediction_bound_on_planar_receiver(renderer, plane, kind):
    """The heat map's bound (A + C) / 2 against the plane's closed form, and the measured |w - w'| reaches it.

    Closed form for a plane of normal n under a directional light l, with the
    map's grid axes u, v taken from its projection matrix (the map the
    rasterizer used): the depth changes by t |n.u| / |n.l| per texel along u
    and t |n.v| / |n.l| along v, so the bound is
    t tan(theta) (|cos phi| + |sin phi|) / 2, phi the slope's angle to the
    grid: t tan(theta) / 2 when the slope runs along an axis (aligned) and up
    to sqrt(2) times that off the grid (oblique). The unit's
    ``depth_error_bound_p99`` (the 99th percentile of the heat map's ratio
    |w - w'| / bound) must be that of offsets (du, dv) uniform over the texel:
    0.99 when aligned, less off the grid (a trapezoidal distribution).
    """
    sc, ref = plane(kind)
    R = 256
    lt = sc.lights[0]
    lv, shadow, near = _taps(renderer, sc, "none", R)
    inner = _interior(sc, ref)
    pos_rel = rebase(np.nan_to_num(ref.position), sc.camera.position).astype(np.float64)
    A, C = depth_slopes(lv, lt, pos_rel, ref.normal, shadow[..., 3])
    bound = critical_bias_map(A, C)[inner]
    if lt.type == "directional":
        n = sc.objects[0].mesh.face_normals()[0]
        rows = lv.view_proj[0][:2, :3]
        u, v = rows[0] / np.linalg.norm(rows[0]), rows[1] / np.linalg.norm(rows[1])
        nl = abs(n @ lt.direction)
        t = lv.window / R
        tan_theta = np.sqrt(1 - nl**2) / nl
        expect = t / nl * (abs(n @ u) + abs(n @ v)) / 2
        np.testing.assert_allclose(bound, expect, rtol=1e-6)
        if kind == "aligned":
            np.testing.assert_allclose(bound, t * np.tan(np.radians(THETA)) / 2, rtol=1e-6)
        else:
            assert expect > 1.1 * t * tan_theta / 2  # truly off the grid
    # the measured depth differences reach the bound and never pass it
    ratio = np.abs(near[inner]) / bound
    assert ratio.max() <= 1.0 + tol.PLANAR_BOUND_EXCESS, ratio.max()
    assert ratio.max() >= 1.0 - tol.PLANAR_BOUND_EXCESS, ratio.max()
    # the sweep unit's heat map statistic on the same scene
    unit = Unit("moderngl", 0, R, 0.0, 0.0, "none", "d24")
    res = run_unit(sc, unit, [0.0, 1e-3], reference_payload(ref, 0), renderer, base=ShadowMapConfig(), images=False)
    p99 = res["summary"]["depth_error_bound_p99"]
    # expected: |A du + C dv| / ((A + C) / 2) with du, dv uniform on [-1/2, 1/2] (Monte Carlo over the same pixels)
    rng = np.random.default_rng(0)
    a, c = A[inner], C[inner]
    du, dv = rng.uniform(-0.5, 0.5, (2, 20) + a.shape)
    expect_p99 = np.percentile(np.abs(a * du + c * dv) / ((a + c) / 2), 99)
    assert p99 == pytest.approx(expect_p99, abs=tol.PLANAR_BOUND_P99_TOL), (p99, expect_p99)


def _closed_form_slopes(sc, lv, R):
    """Depth change per texel along the directional map's grid axes for the plane: (hi, lo), metres."""
    n = sc.objects[0].mesh.face_normals()[0]
    rows = lv.view_proj[0][:2, :3]
    u, v = rows[0] / np.linalg.norm(rows[0]), rows[1] / np.linalg.norm(rows[1])
    t = lv.window / R
    nl = abs(n @ sc.lights[0].direction)
    a, c = t * abs(n @ u) / nl, t * abs(n @ v) / nl
    return max(a, c), min(a, c)


def _closed_form_acne(hi, lo, b):
    """P(hi du + lo dv > b), du, dv uniform on [-1/2, 1/2], b >= 0 (a trapezoidal density)."""
    top, edge = (hi - lo) / 2, (hi + lo) / 2
    if b < top:
        return 0.5 - b / hi
    return (edge - b) ** 2 / (2 * hi * lo) if b < edge and lo > 0 else 0.0


@pytest.mark.parametrize("kind", ["aligned", "oblique"])
def test_predicted_and_measured_critical_bias_on_planar_receiver(renderer, plane, kind):
    """Nearest sampling on a plane: acne(b) = P(A du + C dv > b) in closed form; both critical biases solve it = 0.001.

    Aligned (C = 0): acne(b) = 1/2 - b / A, critical bias A (1/2 - 0.001).
    Oblique: the tail (edge - b)^2 / (2 A C) with edge = (A + C) / 2, critical
    bias edge - sqrt(2 A C 0.001).
    """
    sc, ref = plane(kind)
    R = 256
    lv = renderer.fit(sc, sc.lights[0], ShadowMapConfig(resolution=R), *renderer.gbuffer(sc)[:3])
    hi, lo = _closed_form_slopes(sc, lv, R)
    if kind == "aligned":
        assert lo < 1e-9 * hi
        expect = hi * (0.5 - ACNE_TARGET)
    else:
        assert lo > 0.1 * hi and ACNE_TARGET < lo / (2 * hi)
        expect = (hi + lo) / 2 - np.sqrt(2 * hi * lo * ACNE_TARGET)
    assert _closed_form_acne(hi, lo, expect) == pytest.approx(ACNE_TARGET, rel=1e-9)
    biases = [float(b) for b in np.linspace(0.9 * expect, 1.1 * expect, 201)] + [0.5 * expect]
    unit = Unit("moderngl", 0, R, 0.0, 0.0, "none", "d24")
    res = run_unit(sc, unit, biases, reference_payload(ref, 0), renderer, base=ShadowMapConfig(), images=False)
    s = res["summary"]
    assert s["predicted_critical_bias"] == pytest.approx(expect, rel=tol.PLANAR_PREDICTED_CRITICAL_RTOL)
    assert s["critical_bias"] == pytest.approx(expect, rel=tol.PLANAR_MEASURED_CRITICAL_RTOL)
    # the predicted acne curve against the closed form, on and off the ramp
    for row in res["rows"]:
        assert row["predicted_acne_rate"] == pytest.approx(_closed_form_acne(hi, lo, row["bias"]), abs=1e-6), row["bias"]
    assert s["prediction_agrees"] is True


def test_prediction_agreement_factor_is_two():
    """The report's 'agrees' flag: measured / predicted within a factor 2 (README, results)."""
    assert prediction_agrees(0.03, 0.01) is False  # ratio 3
    assert prediction_agrees(0.01, 0.03) is False  # ratio 1/3
    assert prediction_agrees(0.021, 0.01) is False  # just outside
    assert prediction_agrees(0.019, 0.01) is True
    assert prediction_agrees(0.0051, 0.01) is True
    assert prediction_agrees(0.0049, 0.01) is False
    assert prediction_agrees(None, 0.01) is None and prediction_agrees(0.01, None) is None
