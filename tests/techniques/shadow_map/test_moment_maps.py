"""Moment shadow maps (VSM, EVSM, MSM) against analytic expectations.

A square plate 1 m above a floor. Inside its umbra every moment-map texel
holds the plate's single depth, so the Chebyshev bound is known in closed
form; the read-back moments give V again through numpy (the Chebyshev bound,
and Peters and Klein's Hamburger reconstruction solved with numpy's linear
algebra rather than the shader's Cholesky steps); the prefilter equals a
separable Gaussian convolution done by scipy.
"""

from __future__ import annotations

import numpy as np
import pytest

from texval.techniques.shadow_map.predict import map_coordinates
from texval.errors import OptionError
from helpers import ShadowMapConfig
import tolerances as tol
from texval.rasterized.moments import gaussian_weights

PLATE_Y = 1.0
PLATE_HALF = 0.8
LIGHTS = {
    "spot": 'type = "spot"\nposition = [3.0, 5.0, 0.3]\nlook_at = [0.0, 0.0, 0.0]\ncutoff = 45.0\nintensity = [20.0, 20.0, 20.0]',
    "directional": 'type = "directional"\ndirection = [0.6, -1.0, 0.1]\nirradiance = [3.0, 3.0, 3.0]',
    "point": 'type = "point"\nposition = [2.5, 4.0, 0.2]\nintensity = [20.0, 20.0, 20.0]',
}


def plate_scene(tmp_path, light_type):
    from texval.scenes import load_scene

    text = f"""
format = 1
name = "plate_{light_type}"
[camera]
position = [0.3, 6.0, 2.5]
look_at = [0.0, 0.0, 0.0]
fov_y = 45.0
resolution = [200, 200]
[[lights]]
{LIGHTS[light_type]}
[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[[objects]]
shape = "plane"
size = [8.0, 8.0]
material = "grey"
[[objects]]
shape = "plane"
size = [{2 * PLATE_HALF}, {2 * PLATE_HALF}]
translate = [0.0, {PLATE_Y}, 0.0]
material = "grey"
"""
    p = tmp_path / f"plate_{light_type}.toml"
    p.write_text(text)
    return load_scene(p)


def passes(renderer, scene, config):
    """G-buffer, fit, moment pass, lighting pass: (V, w, lv, moments as numpy, floor mask, camera-relative positions)."""
    light = scene.lights[0]
    gpos, gnrm, gid, _ = renderer.gbuffer(scene, config)
    lv = renderer.fit(scene, light, config, gpos, gnrm, gid)
    depth, mom, _ = renderer.moment_pass(scene, light, lv, config)
    try:
        shadow, _ = renderer.light_pass(scene, light, lv, depth, config, moments=mom)
        R = config.resolution
        if light.type == "point":
            faces = [np.frombuffer(mom.read(face=f), np.float32).reshape(R, R, 4) for f in range(6)]
            m = np.stack(faces)
        else:
            m = np.frombuffer(mom.read(), np.float32).reshape(R, R, 4).copy()
    finally:
        depth.release()
        mom.release()
    return shadow[..., 0].astype(np.float64), shadow[..., 1].astype(np.float64), lv, m, gid == 0, gpos.astype(np.float64)


def umbra(scene, pos_rel, lv, margin=0.15):
    """Floor points whose ray to the light crosses the plate at least `margin` inside its edges."""
    light = scene.lights[0]
    p = pos_rel + scene.camera.position
    if light.type == "directional":
        to_light = np.broadcast_to(-light.direction, p.shape)
    else:
        to_light = light.position - p
    s = (PLATE_Y - p[..., 1]) / to_light[..., 1]
    hit = p + s[..., None] * to_light
    inside = (np.abs(hit[..., 0]) < PLATE_HALF - margin) & (np.abs(hit[..., 2]) < PLATE_HALF - margin)
    return inside, hit - scene.camera.position


def light_depth(scene, lv, pts_rel):
    light = scene.lights[0]
    if light.type == "directional":
        return pts_rel @ lv.axis
    if light.type == "spot":
        return (pts_rel - lv.position) @ lv.axis
    return np.linalg.norm(pts_rel - lv.position, axis=-1)


@pytest.mark.parametrize("light_type", ["spot", "directional", "point"])
def test_vsm_umbra_is_the_chebyshev_bound_of_one_depth(renderer, tmp_path, light_type):
    """Inside the umbra the moments are (z_c, z_c^2): V = s2 / (s2 + (z_r - z_c)^2), s2 the variance floor."""
    sc = plate_scene(tmp_path, light_type)
    s2 = 2e-2  # a floor large enough that the bleeding is far from 0
    cfg = ShadowMapConfig(resolution=512, bias=0.0, filter="vsm", filter_radius=2.0, moment_min_variance=s2)
    V, w, lv, _, floor, pos = passes(renderer, sc, cfg)
    inside, hit = umbra(sc, pos, lv)
    sel = floor & inside
    assert sel.sum() > 300
    span = lv.far - lv.near
    dz = (light_depth(sc, lv, pos) - light_depth(sc, lv, hit)) / span
    expected = s2 / (s2 + dz**2)
    assert 0.05 < np.median(expected[sel]) < 0.95, "the test must sit on the bound's slope"
    np.testing.assert_allclose(V[sel], expected[sel], atol=tol.VSM_UMBRA_BOUND_ATOL)


def bilinear(m, uv):
    """Clamp-to-edge bilinear lookup of a (R, R, 4) map (row 0 at v = 0) at uv (N, 2)."""
    R = m.shape[0]
    x = uv[:, 0] * R - 0.5
    y = uv[:, 1] * R - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def at(yy, xx):
        return m[np.clip(yy, 0, R - 1), np.clip(xx, 0, R - 1)].astype(np.float64)

    return (at(y0, x0) * (1 - fx) * (1 - fy) + at(y0, x0 + 1) * fx * (1 - fy)
            + at(y0 + 1, x0) * (1 - fx) * fy + at(y0 + 1, x0 + 1) * fx * fy)


def chebyshev(mean, second, t, floor):
    var = np.maximum(second - mean**2, floor)
    return np.where(t <= mean, 1.0, var / (var + (t - mean) ** 2))


def hamburger_intensity(b, zf):
    """Peters and Klein 2015, Algorithm 2, with numpy's solver and the quadratic's roots (float64)."""
    n = len(zf)
    B = np.empty((n, 3, 3))
    one = np.ones(n)
    B[:, 0] = np.stack([one, b[:, 0], b[:, 1]], 1)
    B[:, 1] = np.stack([b[:, 0], b[:, 1], b[:, 2]], 1)
    B[:, 2] = np.stack([b[:, 1], b[:, 2], b[:, 3]], 1)
    c = np.linalg.solve(B, np.stack([one, zf, zf**2], 1)[..., None])[..., 0]
    disc = np.maximum(c[:, 1] ** 2 - 4 * c[:, 2] * c[:, 0], 0.0)
    r1 = (-c[:, 1] - np.sqrt(disc)) / (2 * c[:, 2])
    r2 = (-c[:, 1] + np.sqrt(disc)) / (2 * c[:, 2])
    z2, z3 = np.minimum(r1, r2), np.maximum(r1, r2)
    mid = (zf * z3 - b[:, 0] * (zf + z3) + b[:, 1]) / ((z3 - z2) * (zf - z2))
    far = 1.0 - (z2 * z3 - b[:, 0] * (z2 + z3) + b[:, 1]) / ((zf - z2) * (zf - z3))
    g = np.where(zf <= z2, 0.0, np.where(zf <= z3, mid, far))
    return np.clip(g, 0.0, 1.0)


@pytest.mark.parametrize("filt,extra", [("vsm", {}), ("evsm", {}), ("msm", {}), ("msm", {"msm_moment_bias": 1e-2})])
def test_lookup_of_read_back_moments_equals_the_shader(renderer, tmp_path, filt, extra):
    """V from the read-back moments (numpy bilinear lookup, then the bound) equals the shader's V."""
    sc = plate_scene(tmp_path, "spot")
    cfg = ShadowMapConfig(resolution=512, bias=0.01, filter=filt, filter_radius=3.0, **extra)
    V, w, lv, m, floor, pos = passes(renderer, sc, cfg)
    uv, _ = map_coordinates(lv, pos[floor])
    mm = bilinear(m, uv)
    zr = np.clip((w[floor] - cfg.bias - lv.near) / (lv.far - lv.near), 0.0, 1.0)
    if filt == "vsm":
        v = chebyshev(mm[:, 0], mm[:, 1], zr, cfg.moment_min_variance)
    elif filt == "evsm":
        cp, cn = cfg.evsm_exponents
        zz = 2 * zr - 1
        wp, wn = np.exp(cp * zz), -np.exp(-cn * zz)
        v = np.minimum(chebyshev(mm[:, 0], mm[:, 1], wp, cfg.moment_min_variance * (cp * wp) ** 2),
                       chebyshev(mm[:, 2], mm[:, 3], wn, cfg.moment_min_variance * (cn * wn) ** 2))
    else:
        b = (1 - cfg.msm_moment_bias) * mm + cfg.msm_moment_bias * 0.5
        v = 1.0 - hamburger_intensity(b, zr)
    d = np.abs(V[floor] - v)
    partial = (v > 0.02) & (v < 0.98)
    assert partial.sum() > 200, "the comparison must include the penumbra's fractional values"
    assert np.median(d) < 1e-4
    # float32 (shader) against float64 (here), and the uv rounding of the two lookups
    assert np.quantile(d, 0.995) < 5e-3, np.quantile(d, 0.995)


def test_prefilter_is_a_separable_gaussian(renderer, tmp_path):
    from scipy.ndimage import convolve1d

    sc = plate_scene(tmp_path, "directional")
    raw = passes(renderer, sc, ShadowMapConfig(resolution=256, filter="vsm", filter_radius=0.0))[3]
    R = 3.0
    blurred = passes(renderer, sc, ShadowMapConfig(resolution=256, filter="vsm", filter_radius=R))[3]
    k = gaussian_weights(R)
    assert len(k) == 7 and k.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(k, np.exp(-0.5 * (np.arange(-3, 4) / (R / 2)) ** 2) / np.exp(-0.5 * (np.arange(-3, 4) / (R / 2)) ** 2).sum())
    expected = convolve1d(convolve1d(raw.astype(np.float64), k, axis=1, mode="nearest"), k, axis=0, mode="nearest")
    np.testing.assert_allclose(blurred[..., :2], expected[..., :2], atol=2e-6)
    assert np.abs(blurred - raw).max() > 0.01, "the map must have edges to blur"


def test_point_light_faces_are_blurred_into_the_cube(renderer, tmp_path):
    from scipy.ndimage import convolve1d

    sc = plate_scene(tmp_path, "point")
    raw = passes(renderer, sc, ShadowMapConfig(resolution=128, filter="vsm", filter_radius=0.0))[3]
    blurred = passes(renderer, sc, ShadowMapConfig(resolution=128, filter="vsm", filter_radius=2.0))[3]
    k = gaussian_weights(2.0)
    for f in range(6):
        expected = convolve1d(convolve1d(raw[f].astype(np.float64), k, axis=1, mode="nearest"), k, axis=0, mode="nearest")
        np.testing.assert_allclose(blurred[f, ..., :2], expected[..., :2], atol=2e-6)


def test_light_bleeding_reduction_is_lauritzens_clamp(renderer, tmp_path):
    sc = plate_scene(tmp_path, "spot")
    base = ShadowMapConfig(resolution=256, bias=0.0, filter="vsm", moment_min_variance=2e-3)
    v0 = passes(renderer, sc, base)[0]
    v3 = passes(renderer, sc, base.with_(light_bleeding_reduction=0.3))[0]
    ok = np.isfinite(v0) & np.isfinite(v3)
    np.testing.assert_allclose(v3[ok], np.clip((v0[ok] - 0.3) / 0.7, 0.0, 1.0), atol=1e-5)
    assert ((v0[ok] > 0.05) & (v0[ok] < 0.3)).sum() > 100


def test_moment_settings_are_validated_and_recorded():
    for kw, opt in ((dict(filter_radius=-1.0), "--filter-radius"), (dict(filter_radius=17.0), "--filter-radius"),
                    (dict(light_bleeding_reduction=1.0), "--light-bleeding-reduction"),
                    (dict(light_bleeding_reduction=-0.1), "--light-bleeding-reduction"),
                    (dict(evsm_exponents=(45.0, 5.0)), "--evsm-exponents"), (dict(evsm_exponents=(40.0,)), "--evsm-exponents"),
                    (dict(msm_moment_bias=-1e-5), "--msm-moment-bias")):
        with pytest.raises(OptionError, match=opt):
            ShadowMapConfig(filter="msm", **kw)
    d = ShadowMapConfig(filter="evsm", evsm_exponents=[30, 4]).to_dict()
    assert d["evsm_exponents"] == (30.0, 4.0) and d["filter_radius"] == 2.0 and d["msm_moment_bias"] == 3e-5
    assert d["light_bleeding_reduction"] == 0.0


def test_moment_filters_have_no_per_tap_differences(renderer, tmp_path):
    sc = plate_scene(tmp_path, "spot")
    cfg = ShadowMapConfig(resolution=64, filter="msm")
    light = sc.lights[0]
    gpos, gnrm, gid, _ = renderer.gbuffer(sc, cfg)
    lv = renderer.fit(sc, light, cfg, gpos, gnrm, gid)
    depth, mom, _ = renderer.moment_pass(sc, light, lv, cfg)
    try:
        with pytest.raises(ValueError, match="moment"):
            renderer.light_pass(sc, light, lv, depth, cfg, moments=mom, taps=True)
        with pytest.raises(ValueError, match="moment"):
            renderer.light_pass(sc, light, lv, depth, cfg)
    finally:
        depth.release()
        mom.release()
