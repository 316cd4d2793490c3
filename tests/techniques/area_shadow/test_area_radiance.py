"""The shaded image's error split into its visibility and shading parts: U* against Lambert's polygon
formula, the identity L - L* = (V - V*) U* + V (U - U*) on the written images, the shading part of a light small enough
for the raster's point stand-in to be exact, and the visibility part against the closed-form U*."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tolerances as tol
from helpers import plate_scene_text
from texval.scenes import load_scene

RES = 64
ALBEDO, RADIANCE, HEIGHT = 0.5, 10.0, 3.0


def _load(tmp_path, size, name):
    p = tmp_path / f"{name}.toml"
    p.write_text(plate_scene_text(name, resolution=RES, size=size, radiance=RADIANCE, height=HEIGHT, albedo=ALBEDO))
    return load_scene(str(p))


def polygon_irradiance(p, corners) -> float:
    """Irradiance at floor point p (normal +y) from a Lambertian polygon of unit radiance: Lambert's formula
    E = 1/2 sum_i angle(r_i, r_i+1) * n . normalize(r_i x r_i+1), r_i the unit vectors to the corners (Arvo 1995)."""
    r = [(c - p) / np.linalg.norm(c - p) for c in corners]
    e = 0.0
    for a, b in zip(r, r[1:] + r[:1]):
        g = np.cross(a, b)
        e += math.acos(float(np.clip(a @ b, -1.0, 1.0))) * g[1] / np.linalg.norm(g)
    return abs(e) / 2


def exact_unshadowed(scene, position) -> np.ndarray:
    """(H, W) the closed-form U = albedo / pi * L_e * E at the reference's surface points."""
    lt = scene.lights[0]
    x, y, _ = lt.frame()
    c = np.asarray(lt.position, np.float64)
    hx, hy = lt.size[0] / 2, lt.size[1] / 2
    corners = [c + sx * hx * x + sy * hy * y for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    out = np.array([polygon_irradiance(q, corners) for q in position.reshape(-1, 3)]).reshape(position.shape[:2])
    return ALBEDO / math.pi * RADIANCE * out


def _configs(filt, **area):
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    return {ShadowMapConfig: ShadowMapConfig(filter=filt, resolution=1024), AreaShadowConfig: AreaShadowConfig(**area)}


def _exr(out, name):
    from texval.kit.images import read_input_image

    return read_input_image(out / name, name, size=(RES, RES), kind="rgb" if "radiance" in name or "unshadowed" in name
                            else "scalar").astype(np.float64)


def test_unshadowed_reference_matches_the_polygon_formula(tmp_path):
    """U* (the V* estimator's samples without V, with Mitsuba's BSDF and the emitted radiance) is the closed-form
    unshadowed radiance within its reported standard error, the plate notwithstanding."""
    from texval.reference import render_reference

    sc = _load(tmp_path, (0.8, 0.6), "plate_u")
    ref = render_reference(sc, shaded=False, reference_samples=256)
    rl = ref.light(0)
    rec = rl.receivers
    assert rec.sum() > 0.9 * RES * RES
    exact = exact_unshadowed(sc, ref.position)
    U, se = rl.extra["unshadowed"].astype(np.float64), rl.extra["unshadowed_stderr"].astype(np.float64)
    assert np.all(U[~rec] == 0) and np.all(se[rec] > 0)
    np.testing.assert_array_equal(U[..., 0], U[..., 2])  # grey material, grey light
    z = (U[..., 0] - exact)[rec] / se[..., 0][rec]
    assert np.mean(np.abs(z) > tol.AREA_Z_FACTOR) <= tol.AREA_Z_MAX_SHARE, np.percentile(np.abs(z), [50, 99])
    rel = abs(U[..., 0][rec].mean() - exact[rec].mean()) / exact[rec].mean()
    assert rel <= tol.AREA_UNSHADOWED_MEAN_REL_TOL, rel


@pytest.fixture(scope="module")
def accumulated(tmp_path_factory):
    """compare --out of the plate under the 0.8 x 0.6 m light with accumulate, 256 maps."""
    from texval.run.compare import compare

    d = tmp_path_factory.mktemp("radiance")
    sc = _load(d, (0.8, 0.6), "plate_acc")
    out = d / "o"
    r = compare(sc, configs=_configs("accumulate", light_samples=256, reference_samples=256), out=out)
    (e,) = r["lights"]
    return sc, e, out


def test_split_identity_holds_on_the_written_images(accumulated):
    """The entry's three means equal those recomputed from the written V*, V, U*, U; L - L* equals the sum of the
    two parts pixel by pixel to float32 precision; |L - L*| is at most the sum of the parts."""
    sc, e, out = accumulated
    vr, v = _exr(out, "area_reference_L0.exr"), _exr(out, "area_raster_L0.exr")
    ur, u = _exr(out, "area_unshadowed_reference_L0.exr"), _exr(out, "area_unshadowed_raster_L0.exr")
    lr, lras = _exr(out, "area_radiance_reference_L0.exr"), _exr(out, "area_radiance_raster_L0.exr")
    rec = ur[..., 0] > 0  # U* > 0 exactly on the receivers here (the whole floor faces the light)
    assert rec.sum() == e["receiver_pixels"]
    vis, shade = (v - vr)[..., None] * ur, v[..., None] * (u - ur)
    # the written L and L* are float32 roundings of V U and V* U*
    eps = np.finfo(np.float32).eps
    scale = np.maximum(np.abs(lr), np.abs(lras)) + ur
    assert np.all(np.abs((lras - lr) - (vis + shade))[rec] <= 4 * eps * scale[rec])
    for key, img in (("radiance_mae", lras - lr), ("radiance_error_visibility", vis), ("radiance_error_shading", shade)):
        assert e[key] == pytest.approx(float(np.abs(img[rec]).mean()), rel=tol.AREA_SPLIT_FLOAT32_REL_TOL), key
    assert e["radiance_mae"] <= e["radiance_error_visibility"] + e["radiance_error_shading"]
    assert e["radiance_reference_mean"] == pytest.approx(float(lr[rec].mean()), rel=tol.AREA_SPLIT_FLOAT32_REL_TOL)


def test_visibility_part_against_the_closed_form_unshadowed_radiance(accumulated):
    """The visibility part is the mean of |V - V*| U with U the closed form (not the estimator's U*), up to U*'s noise:
    | mean |V - V*| (U* - U) | <= AREA_Z_FACTOR * mean |V - V*| se(U*)."""
    from texval.reference.area import AreaEstimator
    from texval.reference.variants import mitsuba

    sc, e, out = accumulated
    vr, v = _exr(out, "area_reference_L0.exr"), _exr(out, "area_raster_L0.exr")
    se = _exr(out, "area_unshadowed_reference_stderr_L0.exr")[..., 0]
    rec = _exr(out, "area_unshadowed_reference_L0.exr")[..., 0] > 0
    exact = exact_unshadowed(sc, AreaEstimator(mitsuba(), sc).position)
    dv = np.abs(v - vr)
    want = float((dv * exact)[rec].mean())
    assert want > 0
    assert abs(e["radiance_error_visibility"] - want) <= tol.AREA_Z_FACTOR * float((dv * se)[rec].mean()), (e, want)


def test_shading_part_of_accumulate_is_within_its_noise(accumulated):
    """accumulate's U is the mean of its 256 points' point-light shading, an estimate of the same integral as U*:
    the shading part is at most AREA_ACCUMULATE_SHADING_NOISE_RATIO times the part an exact U would show."""
    _, e, _ = accumulated
    assert e["radiance_error_shading"] <= tol.AREA_ACCUMULATE_SHADING_NOISE_RATIO * e["radiance_shading_noise"], e


def test_shading_part_vanishes_for_a_small_light(tmp_path):
    """A 1 cm light: the hard map's stand-in (a Lambertian point at the centre, L_e A cos / d^2) is exact up to
    O((size / distance)^2), so the shading part is that small against the radiance."""
    from texval.run.compare import compare

    sc = _load(tmp_path, (0.01, 0.01), "plate_small")
    (e,) = compare(sc, configs=_configs("none", reference_samples=64))["lights"]
    assert e["radiance_error_shading"] <= tol.AREA_POINT_STAND_IN_REL_TOL * e["radiance_reference_mean"], e
    assert e["radiance_reference_mean"] > 0
