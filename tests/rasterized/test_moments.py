"""Moment maps where no caster is: the clear value is the far plane's moments.

A plate 1 m above a floor that casts no shadows (``casts_shadows = false``):
every moment-map texel outside the plate's light-space footprint holds what
the depth pass clears it to, and a receiver there is lit only if that clear
value is the moments of z = 1 (the far plane) written the way the shader
writes them. The expectations are computed here from the filters' published
definitions (VSM: (z, z^2); EVSM: (e^(c+ z'), e^(2 c+ z'), -e^(-c- z'),
e^(-2 c- z')) with z' = 2 z - 1; MSM: (z, z^2, z^3, z^4)), never with
:func:`texval.rasterized.moments.far_moments`. The plate's footprint is found
by projecting a dense grid of its points into the map
(:func:`texval.techniques.shadow_map.predict.map_coordinates`), not from the map itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from helpers import ShadowMapConfig
from tolerances import MOMENT_CLEAR_REL_TOL, MOMENT_UNCOVERED_V_SHARE_TOL
import tolerances as tol

PLATE_Y = 1.0
PLATE_HALF = 0.8
LIGHTS = {
    "spot": 'type = "spot"\nposition = [3.0, 5.0, 0.3]\nlook_at = [0.0, 0.0, 0.0]\ncutoff = 45.0\nintensity = [20.0, 20.0, 20.0]',
    "directional": 'type = "directional"\ndirection = [0.6, -1.0, 0.1]\nirradiance = [3.0, 3.0, 3.0]',
    "point": 'type = "point"\nposition = [2.5, 4.0, 0.2]\nintensity = [20.0, 20.0, 20.0]',
}
FILTERS = ("vsm", "evsm", "msm")


def scene_text(light_type, width=160, height=120):
    return f"""
format = 1
name = "plate_nocast_{light_type}"
[camera]
position = [0.3, 6.0, 2.5]
look_at = [0.0, 0.0, 0.0]
fov_y = 45.0
resolution = [{width}, {height}]
[[lights]]
{LIGHTS[light_type]}
[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[[objects]]
shape = "plane"
size = [8.0, 8.0]
material = "grey"
casts_shadows = false
[[objects]]
shape = "plane"
size = [{2 * PLATE_HALF}, {2 * PLATE_HALF}]
translate = [0.0, {PLATE_Y}, 0.0]
material = "grey"
"""


def load(tmp_path, light_type, **kw):
    from texval.scenes import load_scene

    p = tmp_path / f"nocast_{light_type}.toml"
    p.write_text(scene_text(light_type, **kw))
    return load_scene(p)


def analytic_moments(filt, z, evsm_exponents=(40.0, 5.0)):
    """The four stored moments of depth z (float64), from each filter's definition."""
    z = np.asarray(z, np.float64)
    if filt == "vsm":
        return np.stack([z, z**2, 0 * z, 0 * z], -1)
    if filt == "evsm":
        cp, cn = evsm_exponents
        zz = 2 * z - 1
        p, n = np.exp(cp * zz), -np.exp(-cn * zz)
        return np.stack([p, p**2, n, n**2], -1)
    return np.stack([z, z**2, z**3, z**4], -1)


def read_maps(renderer, scene, config):
    """Moment map (faces, R, R, 4) float64, the LightView, and the lighting pass's V (H, W)."""
    light = scene.lights[0]
    gpos, gnrm, gid, _ = renderer.gbuffer(scene, config)
    lv = renderer.fit(scene, light, config, gpos, gnrm, gid)
    depth, mom, _ = renderer.moment_pass(scene, light, lv, config)
    try:
        shadow, _ = renderer.light_pass(scene, light, lv, depth, config, moments=mom)
        R = config.resolution
        if light.type == "point":
            m = np.stack([np.frombuffer(mom.read(face=f), np.float32).reshape(R, R, 4) for f in range(6)])
        else:
            m = np.frombuffer(mom.read(), np.float32).reshape(1, R, R, 4)
    finally:
        depth.release()
        mom.release()
    return m.astype(np.float64), lv, shadow[..., 0].astype(np.float64), gid


def footprint(scene, lv, R, faces, radius):
    """Texels (faces, R, R) that the plate may reach: a dense grid of its points projected into the map, each
    texel hit dilated by the prefilter's reach ceil(R) plus one texel (the rasterizer's coverage rule)."""
    from texval.techniques.shadow_map.predict import map_coordinates

    s = np.linspace(-PLATE_HALF, PLATE_HALF, 801)
    x, zz = np.meshgrid(s, s)
    pts = np.stack([x, np.full_like(x, PLATE_Y), zz], -1).reshape(-1, 3) - scene.camera.position
    uv, face = map_coordinates(lv, pts)
    hit = np.zeros((faces, R, R), bool)
    i = np.clip(np.floor(uv[:, 0] * R).astype(int), 0, R - 1)
    j = np.clip(np.floor(uv[:, 1] * R).astype(int), 0, R - 1)
    hit[face, j, i] = True
    reach = int(math.ceil(radius)) + 1
    st = np.ones((1, 2 * reach + 1, 2 * reach + 1), bool)
    return binary_dilation(hit, structure=st)


@pytest.mark.parametrize("light_type", ["spot", "directional", "point"])
@pytest.mark.parametrize("filt", FILTERS)
@pytest.mark.parametrize("radius", [0.0, 2.0])
def test_uncovered_texels_hold_the_far_planes_moments(renderer, tmp_path, light_type, filt, radius):
    """Every texel outside the plate's footprint equals the analytic moments of z = 1; the plate's own texels hold
    the moments of depths inside (0, 1), so the map has both kinds."""
    sc = load(tmp_path, light_type)
    R = 64 if light_type == "point" else 128
    cfg = ShadowMapConfig(resolution=R, bias=0.01, filter=filt, filter_radius=radius)
    m, lv, _, _ = read_maps(renderer, sc, cfg)
    near_plate = footprint(sc, lv, R, m.shape[0], radius)
    free = ~near_plate
    assert free.sum() > 0.3 * free.size, "most of the map must be uncovered"
    assert near_plate.sum() > 50
    far = analytic_moments(filt, 1.0, cfg.evsm_exponents)
    got = m[free]
    np.testing.assert_allclose(got, np.broadcast_to(far, got.shape), rtol=MOMENT_CLEAR_REL_TOL, atol=1e-30)
    # the plate's texels (radius 0: the exact moments of one depth each) are not the far plane's
    first = m[..., 0]
    far0 = far[0]
    assert (np.abs(first[near_plate] - far0) > 1e-3 * abs(far0)).sum() > 30


@pytest.mark.parametrize("filt", FILTERS)
def test_covered_texels_hold_the_moments_of_one_depth(renderer, tmp_path, filt):
    """Unfiltered, a texel on the plate holds the moments of its one depth z in (0, 1): recovered from the first
    moment and checked against the definitions, so the shader's moments and the clear value follow one formula."""
    sc = load(tmp_path, "directional")
    cfg = ShadowMapConfig(resolution=128, bias=0.01, filter=filt, filter_radius=0.0)
    m, lv, _, _ = read_maps(renderer, sc, cfg)
    far = analytic_moments(filt, 1.0, cfg.evsm_exponents)
    on = ~np.isclose(m[..., 0], far[0], rtol=1e-3)
    assert on.sum() > 200
    mm = m[on]
    if filt == "evsm":
        z = (np.log(mm[:, 0]) / cfg.evsm_exponents[0] + 1) / 2
    else:
        z = mm[:, 0]
    assert ((z > 0.0) & (z < 0.99)).all()
    np.testing.assert_allclose(mm, analytic_moments(filt, z, cfg.evsm_exponents), rtol=1e-4, atol=1e-7)


def dark_share(v, mask):
    return float((v[mask] < 0.5).mean())


@pytest.mark.parametrize("light_type", ["spot", "directional", "point"])
@pytest.mark.parametrize("filt", FILTERS)
def test_floor_that_casts_nothing_is_lit_outside_the_plates_shadow(tmp_path, capsys, light_type, filt):
    """``texval compare`` end to end: the share of receiver pixels with V < 0.5 equals the reference's share with
    V* = 0 (the plate's shadow, a few per cent of the floor) within MOMENT_UNCOVERED_V_SHARE_TOL; acne stays small.
    A clear value other than the far plane's darkens the uncovered floor (most of it)."""
    import json

    from texval.cli import main
    from texval.kit.images import read_exr
    from texval.reference import render_reference
    from texval.scenes import load_scene

    p = tmp_path / f"nocast_{light_type}.toml"
    p.write_text(scene_text(light_type, width=128, height=96))
    out = tmp_path / "out"
    capsys.readouterr()
    rc = main(["compare", str(p), "--filter", filt, "--resolution", "512", "--bias", "0.02", "--out", str(out), "--json"])
    c = capsys.readouterr()
    assert rc == 0, c.err
    e = json.loads(c.out)["lights"][0]
    v_ref = read_exr(out / "reference_visibility_L0.exr")[0]
    v = read_exr(out / "raster_visibility_L0.exr")[0]
    v_ref = v_ref if v_ref.ndim == 2 else v_ref[..., 0]
    v = v if v.ndim == 2 else v[..., 0]
    rec = render_reference(load_scene(p), shaded=False, supersample=0, depth_complexity=False).light(0).receivers
    assert rec.sum() > 0.5 * rec.size
    ref_share, share = dark_share(v_ref, rec), dark_share(v, rec)
    print(f"{light_type} {filt}: V < 0.5 on {share:.4f} of the pixels, reference {ref_share:.4f}; acne {e['acne_rate']}")
    assert 0.01 < ref_share < 0.3, "the plate's shadow must be a small part of the floor"
    assert abs(share - ref_share) < MOMENT_UNCOVERED_V_SHARE_TOL
    assert e["acne_rate"] < tol.MOMENT_UNCOVERED_ACNE_MAX
