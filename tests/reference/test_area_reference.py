"""The area-light reference: V* against closed forms, its standard
error against repeated runs, transmittance through opacity maps, receivers,
the fold into render_reference and its cache, radiance against the
closed-form irradiance and against Mitsuba's direct integrator where that is
exact, and the clear errors of code paths without area lights."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate

from texval.errors import TexvalError
from texval.scenes import RectLight, load_scene
from texval.scenes.loader import load_scene_file
import tolerances as tol
from tolerances import (
    AREA_EXACT_TOL,
    AREA_MSE_RATIO_RANGE,
    AREA_RADIANCE_MEAN_REL_TOL,
    AREA_SIGNIFICANT_MAX,
    AREA_STDERR_RATIO_RANGE,
    AREA_Z_FACTOR,
    AREA_Z_MAX_SHARE,
)

@dataclasses.dataclass(frozen=True)
class Geo:
    """An analytic set-up: a light ``h`` m above the floor facing straight down, an opaque half-plane
    occluder ``h_occ`` m up covering world x < ``x_edge``, and a camera ``cam_y`` m up (below the
    occluder) looking straight down at the floor, so that it sees nothing else."""

    h: float
    h_occ: float
    x_edge: float
    rect: tuple  # [w, h]: along the light's x = world -z, and y = world +x
    radius: float
    cam_y: float


#: A small light far away, and a large one close by (where G varies much over the light).
FAR = Geo(h=3.0, h_occ=1.0, x_edge=0.1, rect=(1.0, 0.6), radius=0.4, cam_y=0.9)
NEAR = Geo(h=1.2, h_occ=0.6, x_edge=0.1, rect=(1.6, 1.0), radius=0.6, cam_y=0.5)
SPHERE_NEAR = dataclasses.replace(NEAR, radius=0.4)
RES = 64


@pytest.fixture(scope="module")
def mi():
    from texval.reference.variants import mitsuba, variant

    if variant() != "llvm_ad_rgb":
        pytest.skip("needs the llvm_ad_rgb variant (libllvm19)")
    return mitsuba()


def light_toml(shape: str, geo: Geo = FAR, casts_shadows: bool = True, position=None, look_at=(0.0, 0.0, 0.0)) -> str:
    p = ", ".join(map(str, position or (0.0, geo.h, 0.0)))
    la = ", ".join(map(str, look_at))
    t = f'[[lights]]\ntype = "{shape}"\nposition = [{p}]\nradiance = [10.0, 10.0, 10.0]\n'
    if shape != "sphere":
        t += f"look_at = [{la}]\n"
    t += f"size = [{geo.rect[0]}, {geo.rect[1]}]\n" if shape == "rect" else f"radius = {geo.radius}\n"
    if not casts_shadows:
        t += "casts_shadows = false\n"
    return t


def scene_toml(tmp_path, shape="rect", geo: Geo = FAR, *, occluder=True, opacity=False, light=None, occluder_casts=True,
               name="s", occluder_x=None):
    occluder_x = geo.x_edge - 10.0 if occluder_x is None else occluder_x
    text = f"""format = 1
name = "analytic"
[camera]
position = [0.0, {geo.cam_y}, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov_y = 90.0
resolution = [{RES}, {RES}]

{light if light is not None else light_toml(shape, geo)}
[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[materials.screen]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
{'opacity = "half.png"' if opacity else ''}

[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "grey"
"""
    if occluder:
        text += f"""
[[objects]]
shape = "plane"
size = [20.0, 20.0]
translate = [{occluder_x}, {geo.h_occ}, 0.0]
material = "screen"
{'casts_shadows = false' if not occluder_casts else ''}
"""
    if opacity:
        from PIL import Image

        Image.fromarray(np.full((2, 2), 128, np.uint8)).save(tmp_path / "half.png")
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return load_scene_file(p)


# -- closed forms ----------------------------------------------------------------------------


def _rect_ff_corner(x, z, h):
    """Form factor of a parallel rectangle [0, x] x [0, z] at height h from the foot point, signed."""
    X, Z = abs(x) / h, abs(z) / h
    f = X / math.sqrt(1 + X * X) * math.atan(Z / math.sqrt(1 + X * X)) + Z / math.sqrt(1 + Z * Z) * math.atan(X / math.sqrt(1 + Z * Z))
    return math.copysign(1.0, x) * math.copysign(1.0, z) * f / (2 * math.pi)


def rect_ff(p, x0, x1, z0, z1, h):
    """Form factor from floor point p of the parallel rectangle [x0, x1] x [z0, z1] (world) at height h
    (the corner formula, Howell's catalogue C-11, by superposition)."""
    if x1 <= x0 or z1 <= z0:
        return 0.0
    a = [x0 - p[0], x1 - p[0]]
    b = [z0 - p[2], z1 - p[2]]
    f = _rect_ff_corner
    return f(a[1], b[1], h) - f(a[0], b[1], h) - f(a[1], b[0], h) + f(a[0], b[0], h)


def cut_x(p, geo):
    """Light points with world x below this are hidden from floor point p by the occluder's edge."""
    return p[0] + (geo.x_edge - p[0]) * geo.h / geo.h_occ


def vstar_rect(p, geo):
    hx, hz = geo.rect[1] / 2, geo.rect[0] / 2
    full = rect_ff(p, -hx, hx, -hz, hz, geo.h)
    return rect_ff(p, max(cut_x(p, geo), -hx), hx, -hz, hz, geo.h) / full


_GL_X, _GL_W = np.polynomial.legendre.leggauss(256)


def _disk_strip(p, x0, x1, geo):
    """integral over the disk's part with world x in [x0, x1] of 1 / d^4: the inner z integral in closed
    form, the outer one by 256-point Gauss-Legendre in phi, x = r sin(phi) (smooth at the rim)."""
    r = geo.radius
    if x1 <= x0:
        return 0.0
    a, b = math.asin(max(-1.0, x0 / r)), math.asin(min(1.0, x1 / r))
    phi = 0.5 * (b - a) * _GL_X + 0.5 * (b + a)
    x = r * np.sin(phi)
    s = r * np.cos(phi)
    A = geo.h**2 + (x - p[0]) ** 2

    def F(z):
        return z / (2 * A * (A + z * z)) + np.arctan(z / np.sqrt(A)) / (2 * A**1.5)

    inner = F(s - p[2]) - F(-s - p[2])
    return float(0.5 * (b - a) * np.sum(_GL_W * inner * r * np.cos(phi)))


def vstar_disk(p, geo):
    r = geo.radius
    return _disk_strip(p, max(cut_x(p, geo), -r), r, geo) / _disk_strip(p, -r, r, geo)


def vstar_sphere(p, geo):
    """The cone of the sphere seen from p cut by the half-space of unblocked directions {w . q >= 0},
    q = (h_occ, -(x_edge - p_x), 0): per cone angle theta the visible arc of phi and the integral of
    w . n over it in closed form, then a quadrature over theta."""
    c = np.array([0.0, geo.h, 0.0])
    p = np.asarray(p, np.float64)
    a = c - p
    d = np.linalg.norm(a)
    a /= d
    alpha = math.asin(geo.radius / d)
    e1 = np.cross(a, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    n = np.array([0.0, 1.0, 0.0])
    q = np.array([geo.h_occ, -(geo.x_edge - p[0]), 0.0])
    aq, an = a @ q, a @ n
    Rq, bq = math.hypot(e1 @ q, e2 @ q), math.atan2(e2 @ q, e1 @ q)
    Rn, bn = math.hypot(e1 @ n, e2 @ n), math.atan2(e2 @ n, e1 @ n)

    def visible(theta):
        ct, st = math.cos(theta), math.sin(theta)
        k = -ct * aq / (st * Rq) if st * Rq > 0 else (-math.inf if aq >= 0 else math.inf)
        delta = math.pi if k <= -1 else (0.0 if k >= 1 else math.acos(k))
        # integral over the visible arc of w . n = ct an + st Rn cos(phi - bn)
        return st * (2 * delta * ct * an + 2 * st * Rn * math.sin(delta) * math.cos(bq - bn))

    num = integrate.quad(visible, 0.0, alpha, epsabs=0, epsrel=1e-10, limit=200)[0]
    den = integrate.quad(lambda t: math.sin(t) * 2 * math.pi * math.cos(t) * an, 0.0, alpha, epsabs=0, epsrel=1e-12)[0]
    return num / den


EXACT = {"rect": vstar_rect, "disk": vstar_disk, "sphere": vstar_sphere}


def _estimate(mi, sc, index=0, **kw):
    from texval.reference.area import AreaEstimator

    est = AreaEstimator(mi, sc)
    return est, est.estimate(index, **kw)


def _expected(est, shape, pixels):
    pos = est.position.reshape(-1, 3)
    return np.array([EXACT[shape](pos[k]) for k in pixels])


# -- V* against closed forms -------------------------------------------------------------------


def test_unoccluded_is_exactly_one(mi, tmp_path):
    for shape in ("rect", "disk", "sphere"):
        sc = scene_toml(tmp_path, shape, occluder=False, name=shape)
        _, av = _estimate(mi, sc)
        assert av.receivers.all(), shape
        assert np.all(av.visibility == 1.0) and np.all(av.stderr == 0.0), shape
        assert av.samples == 256 and av.batches == 16


def test_under_a_large_occluder_is_exactly_zero(mi, tmp_path):
    sc = scene_toml(tmp_path, "rect", occluder_x=0.0)  # a 20 m plane centred over the view hides the whole light
    _, av = _estimate(mi, sc)
    assert av.receivers.all()
    assert np.all(av.visibility == 0.0) and np.all(av.stderr == 0.0)


def _check_against_exact(est, av, shape, geo, expected_fn=None):
    v = av.visibility.reshape(-1)
    e = av.stderr.reshape(-1)
    pos = est.position.reshape(-1, 3)
    xc = np.array([cut_x(p, geo) for p in pos])
    half = geo.rect[1] / 2 if shape == "rect" else geo.radius
    # the sphere's cut is not a plane section of the light: its penumbra spans the cone's shadow
    band = 1.5 * half if shape == "sphere" else half
    inside = np.flatnonzero((xc > -band) & (xc < band))
    fn = expected_fn or (lambda p: EXACT[shape](p, geo))
    exact = np.array([fn(pos[k]) for k in inside])
    pen = (exact > 1e-6) & (exact < 1 - 1e-6)
    assert pen.sum() > 300, pen.sum()
    k = inside[pen]
    zmask = e[k] > 0
    z = (v[k][zmask] - exact[pen][zmask]) / e[k][zmask]
    assert np.mean(np.abs(z) > AREA_Z_FACTOR) <= AREA_Z_MAX_SHARE, np.sort(np.abs(z))[-10:]
    ratio = np.mean((v[k][zmask] - exact[pen][zmask]) ** 2) / np.mean(e[k][zmask] ** 2)
    assert AREA_MSE_RATIO_RANGE[0] <= ratio <= AREA_MSE_RATIO_RANGE[1], ratio
    # where every sample agreed the estimate is exact up to a sliver
    assert np.all(np.abs(v[k][~zmask] - exact[pen][~zmask]) <= AREA_EXACT_TOL)
    # outside the penumbra: exactly lit or exactly shadowed (V constant over the light)
    far = np.setdiff1d(np.arange(len(v)), inside)
    lit, dark = far[xc[far] <= -band], far[xc[far] >= band]
    assert len(lit) + len(dark) > 100
    for side in (lit, dark):
        pick = side[:: max(1, len(side) // 50)]
        np.testing.assert_allclose(v[pick], [fn(pos[j]) for j in pick], atol=1e-6)
        # no error beyond float rounding (exactly 0 when V* is 0 or 1)
        assert np.all(e[side] <= 1e-6)
    return ratio


@pytest.mark.parametrize("geo", [FAR, NEAR], ids=["far", "near"])
@pytest.mark.parametrize("shape", ["rect", "disk", "sphere"])
def test_half_covered_light_matches_closed_form(mi, tmp_path, shape, geo):
    """A straight-edged occluder hides part of the light: V* is the visible share of the form factor
    (closed form for the rectangle, a 1D quadrature of the closed-form strip integral for the disk,
    the cone cut by a plane of directions for the sphere), within the stated multiple of the
    estimator's standard error. ``near``: a large light close by, where G varies by 60 % over it."""
    if shape == "sphere" and geo is NEAR:
        geo = SPHERE_NEAR
    sc = scene_toml(tmp_path, shape, geo)
    est, av = _estimate(mi, sc)
    assert av.receivers.all()
    _check_against_exact(est, av, shape, geo)


def test_transmittance_through_an_opacity_map(mi, tmp_path):
    """A half-transparent occluder (opacity 128/255): V* = 1 - opacity (1 - V_opaque)."""
    sc = scene_toml(tmp_path, "rect", opacity=True)
    est, av = _estimate(mi, sc)
    op = 128 / 255
    _check_against_exact(est, av, "rect", FAR, expected_fn=lambda p: 1 - op * (1 - vstar_rect(p, FAR)))
    # fully behind the occluder: exactly the transmittance
    v = av.visibility.reshape(-1)
    xc = np.array([cut_x(p, FAR) for p in est.position.reshape(-1, 3)])
    dark = xc > FAR.rect[1] / 2
    assert dark.sum() > 100
    np.testing.assert_allclose(v[dark], 1 - op, rtol=1e-6)


def test_stderr_matches_the_spread_of_repeated_runs(mi, tmp_path):
    """Eight seeds: the per-pixel variance across runs against the mean reported variance (penumbra pixels)."""
    sc = scene_toml(tmp_path, "rect")
    from texval.reference.area import AreaEstimator

    est = AreaEstimator(mi, sc)
    runs = [est.estimate(0, samples=64, seed=s) for s in range(8)]
    V = np.stack([r.visibility for r in runs])
    E = np.stack([r.stderr for r in runs])
    pen = np.all((V > 0.05) & (V < 0.95), axis=0)
    assert pen.sum() > 300
    ratio = V.var(axis=0, ddof=1)[pen].mean() / (E[:, pen] ** 2).mean()
    assert AREA_STDERR_RATIO_RANGE[0] <= ratio <= AREA_STDERR_RATIO_RANGE[1], ratio
    # distinct seeds give distinct estimates, the same seed the same one
    assert not np.array_equal(runs[0].visibility, runs[1].visibility)
    np.testing.assert_array_equal(est.estimate(0, samples=64, seed=3).visibility, runs[3].visibility)


def test_sample_counts(mi, tmp_path):
    from texval.errors import OptionError
    from texval.reference.area import sample_plan

    assert sample_plan(256) == (16, 16, (4, 4))
    assert sample_plan(1024) == (16, 64, (8, 8))
    assert sample_plan(100) == (16, 7, (1, 7))  # rounded up to 112
    assert sample_plan(8) == (4, 2, (1, 2))
    for bad in (1, 0, -4, 2.5, True):
        with pytest.raises(OptionError, match="--reference-samples"):
            sample_plan(bad)
    sc = scene_toml(tmp_path, "rect")
    _, av = _estimate(mi, sc, samples=100)
    assert av.samples == 112 and av.batches == 16


def test_lights_without_shadows(mi, tmp_path):
    sc = scene_toml(tmp_path, "rect", light=light_toml("rect", casts_shadows=False), name="a")
    _, av = _estimate(mi, sc)
    assert av.receivers.all() and np.all(av.visibility == 1.0)
    sc = scene_toml(tmp_path, "disk", occluder_casts=False, name="b")
    _, av = _estimate(mi, sc)
    assert av.receivers.all() and np.all(av.visibility == 1.0)


@pytest.mark.parametrize("shape,position,look_at", [
    ("rect", (0.0, -1.0, 0.0), (0.0, -2.0, 0.0)),  # below the floor, facing down: behind its surface
    ("rect", (0.0, 3.0, 0.0), (0.0, 5.0, 0.0)),  # above, but facing up: the floor is behind the light
    ("disk", (0.0, 3.0, 0.0), (0.0, 5.0, 0.0)),
    ("sphere", (0.0, -1.0, 0.0), None),  # below the floor's horizon
])
def test_no_receivers_where_no_light_arrives(mi, tmp_path, shape, position, look_at):
    sc = scene_toml(tmp_path, shape, occluder=False, light=light_toml(shape, position=position, look_at=look_at or (0, 0, 0)))
    _, av = _estimate(mi, sc)
    assert not av.receivers.any()
    assert np.all(av.visibility == 0.0) and np.all(av.stderr == 0.0)


def test_not_an_area_light(mi):
    from texval.reference.area import area_visibility

    with pytest.raises(TexvalError, match="light 0 .* is not an area light"):
        area_visibility(load_scene("spot_cube"), 0)


def test_points_match_the_numpy_sampling_maps(mi, tmp_path):
    """The Dr.Jit rect and disk maps give the points of the model's sample_area for the same u."""
    import drjit as dr

    from texval.reference.dr_rays import LightShape

    u = np.random.default_rng(2).random((500, 2))
    for shape in ("rect", "disk"):
        s2 = scene_toml(tmp_path, shape, occluder=False, name=shape)
        lt = s2.lights[0]
        origin = s2.camera.position
        ls = LightShape(mi, lt, origin)
        p = mi.Point3f(0.0, float(-origin[1]), 0.0)  # the floor point under the light
        y, g = ls.sample(p, mi.Normal3f(0, 1, 0), mi.Float(u[:, 0].astype(np.float32)), mi.Float(u[:, 1].astype(np.float32)))
        dr.eval(y, g)
        ours = np.array(y, dtype=np.float64).T + origin
        ref, _, _ = lt.sample_area(u)
        np.testing.assert_allclose(ours, ref, atol=2e-6)
        assert np.all(np.array(g) > 0)


# -- render_reference, cache, geometry ---------------------------------------------------------


def _small(scene, w):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, resolution=(w, w)))


def test_render_reference_folds_area_lights(mi):
    from texval.reference import render_reference
    from texval.reference.area import AreaEstimator

    sc = _small(load_scene("area_soft"), 64)
    fr = render_reference(sc, shaded=False, reference_samples=64)
    lf = fr.light(0)
    assert lf.type == "rect" and lf.visibility.dtype == np.float32
    assert np.all((lf.visibility >= 0) & (lf.visibility <= 1))
    # V*'s standard error, and the unshadowed radiance U* of the same samples with its own (the radiance split)
    assert set(lf.extra) == {"stderr", "samples", "batches", "unshadowed", "unshadowed_stderr"} and lf.extra["samples"] == 64
    assert lf.extra["stderr"].shape == lf.visibility.shape and lf.extra["stderr"].dtype == np.float32
    assert lf.extra["unshadowed"].shape[:2] == lf.visibility.shape
    pen = lf.receivers & (lf.visibility > 0.02) & (lf.visibility < 0.98)
    assert pen.sum() > 50 and np.all(lf.extra["stderr"][pen] > 0)
    assert fr.meta["reference_samples"] == 64
    assert fr.timing_ms["area_visibility_L0"] > 0
    # the estimator's pixels are the reference's, bit for bit
    est = AreaEstimator(mi, sc)
    np.testing.assert_array_equal(est.object_id, fr.object_id)
    np.testing.assert_array_equal(est.position, fr.position)
    np.testing.assert_array_equal(est.normal, fr.normal)
    # receivers: a subset of the diffuse pixels, the floor behind the panel's plane left out
    assert not (lf.receivers & (fr.object_id < 0)).any()
    assert (~lf.receivers & (fr.object_id == 0)).sum() > 10


def test_geometry_through_opacity_maps_matches(mi):
    """On fence with a rectangle light, the area estimator's visible surface is the reference's (opacity >= 0.5)."""
    from texval.reference import render_reference
    from texval.reference.area import AreaEstimator

    sc = _small(load_scene("fence"), 96)
    rect = RectLight(position=np.array([0.6, 3.2, 3.0]), look_at=np.array([0.0, 0.0, -1.2]), size=np.array([0.5, 0.5]),
                     radiance=np.array([50.0, 50.0, 50.0]))
    sc = dataclasses.replace(sc, lights=(rect,))
    fr = render_reference(sc, shaded=False, reference_samples=16)
    est = AreaEstimator(mi, sc)
    np.testing.assert_array_equal(est.object_id, fr.object_id)
    np.testing.assert_array_equal(est.position, fr.position)
    v = fr.light(0).visibility
    rec = fr.light(0).receivers
    # soft slatted shadows: partial values behind the fence
    assert ((v > 0.05) & (v < 0.95) & rec).sum() > 100


def test_cached_reference_round_trip(mi, tmp_path, monkeypatch):
    import texval.reference.cache as cache

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    sc = _small(load_scene("area_soft"), 48)
    a, hit_a = cache.cached_reference(sc, shaded=False, reference_samples=32)
    b, hit_b = cache.cached_reference(sc, shaded=False, reference_samples=32)
    c, hit_c = cache.cached_reference(sc, shaded=False, reference_samples=64)
    assert (hit_a, hit_b, hit_c) == (False, True, False)
    la, lb = a.light(0), b.light(0)
    np.testing.assert_array_equal(la.visibility, lb.visibility)
    np.testing.assert_array_equal(la.extra["stderr"], lb.extra["stderr"])
    assert lb.extra["samples"] == 32 and lb.extra["batches"] == 16 and isinstance(lb.extra["samples"], int)
    assert c.light(0).extra["samples"] == 64


# -- radiance ------------------------------------------------------------------------------------


def _irradiance_factor(shape, p, geo):
    """integral of cos cos / (pi d^2) over the light from floor point p (the form factor): radiance = albedo L F."""
    if shape == "rect":
        hx, hz = geo.rect[1] / 2, geo.rect[0] / 2
        return rect_ff(p, -hx, hx, -hz, hz, geo.h)
    if shape == "disk":
        return geo.h**2 * _disk_strip(p, -geo.radius, geo.radius, geo) / math.pi
    # a sphere wholly above the horizon: (r / d)^2 cos(beta)
    a = np.array([0.0, geo.h, 0.0]) - p
    d = np.linalg.norm(a)
    return (geo.radius / d) ** 2 * a[1] / d


@pytest.mark.parametrize("shape", ["rect", "disk", "sphere"])
def test_radiance_unoccluded_matches_closed_form(mi, tmp_path, shape):
    """Diffuse floor (albedo 0.5) under a light of radiance 10, nothing in between: L_out = 0.5 * 10 * F."""
    from texval.compare.noise import significant_share
    from texval.reference.area import AreaEstimator
    from texval.reference.radiance import render_radiance

    geo = SPHERE_NEAR if shape == "sphere" else NEAR
    sc = scene_toml(tmp_path, shape, geo, occluder=False)
    r = render_radiance(sc, spp_per_pass=16, passes=8)
    assert r.integrator == "texval_direct_area" and r.spp == 128 and "area emitter" in r.note
    pos = AreaEstimator(mi, sc).position.reshape(-1, 3)
    exact = np.array([0.5 * 10.0 * _irradiance_factor(shape, p, geo) for p in pos]).reshape(RES, RES)
    exact3 = np.repeat(exact[..., None], 3, axis=2)
    rel = np.abs(r.mean.mean() - exact3.mean()) / exact3.mean()
    assert rel <= AREA_RADIANCE_MEAN_REL_TOL, rel
    share = significant_share(r.mean, r.var_of_mean, exact3, dof=r.passes - 1)
    assert share <= AREA_SIGNIFICANT_MAX, share


def test_radiance_matches_mitsuba_direct_where_it_is_exact(mi, tmp_path):
    """Glossy floor, a box casting a soft shadow, a rectangle light out of the camera's view and no other
    light: there Mitsuba's direct integrator with the light's shape in the scene is exact (its shape is
    never seen and blocks nothing), so the two estimators must agree within their noise."""
    from texval.compare.noise import significant_share
    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.passes import mitsuba_passes
    from texval.reference.radiance import render_radiance

    p = tmp_path / "g.toml"
    p.write_text("""format = 1
name = "glossy_area"
[camera]
position = [0.0, 1.2, 3.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 40.0
resolution = [64, 64]
[[lights]]
type = "rect"
position = [0.3, 1.6, -0.6]
look_at = [0.0, 0.0, 0.0]
size = [1.6, 1.0]
radiance = [4.0, 4.0, 4.0]
[materials.tiles]
type = "glossy"
albedo = [0.5, 0.5, 0.6]
specular = 0.5
roughness = 0.25
[materials.grey]
type = "diffuse"
albedo = [0.6, 0.6, 0.6]
[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "tiles"
[[objects]]
shape = "box"
size = [0.5, 0.5, 0.5]
translate = [0.0, 0.25, 0.0]
material = "grey"
""")
    sc = load_scene_file(p)
    ours = render_radiance(sc, spp_per_pass=16, passes=8, seed0=100)
    integ = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 1}

    def scene_dict(spp):
        d = to_mitsuba_dict(mi, sc, sc.camera.position, spp=spp, integrator=integ, area_emitters=True)
        d["sensor"]["sampler"] = {"type": "independent", "sample_count": int(spp)}
        return d

    mean, var, _ = mitsuba_passes(scene_dict, 16, 8, 0)
    share = significant_share(mean, var + ours.var_of_mean, ours.mean, dof=7)
    assert share <= AREA_SIGNIFICANT_MAX, share
    assert abs(ours.mean.mean() - mean.mean()) / mean.mean() < tol.AREA_RADIANCE_MITSUBA_MEAN_REL


# -- code paths without area lights fail clearly ---------------------------------------------------


def test_to_mitsuba_dict_refuses_area_lights(mi):
    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.render import render_direct

    sc = _small(load_scene("area_soft"), 16)
    from texval.errors import Unsupported

    with pytest.raises(Unsupported, match=r"light 0 \(rect\) of scene 'area_soft' is an area light") as info:
        to_mitsuba_dict(mi, sc, sc.camera.position, lights=True)
    assert "texval." not in str(info.value)  # written for users: no module names
    d = to_mitsuba_dict(mi, sc, sc.camera.position, lights=False)
    assert "light0" not in d
    with pytest.raises(TexvalError, match=r"light 0 \(rect\).*delta lights only"):
        render_direct(sc)


def test_area_emitter_is_one_sided(mi):
    """The Mitsuba emitter on the tessellated rectangle radiates from the side facing look_at only."""
    import drjit as dr

    from texval.reference.convert import area_light_scene

    sc = load_scene("area_soft")
    lt = sc.lights[0]
    ls = area_light_scene(mi, lt, np.zeros(3))
    em = ls.emitters()[0]
    z = lt.frame()[2]
    c = lt.position
    for side, expect in ((+1, True), (-1, False)):
        o = c + side * 0.5 * z
        ray = mi.Ray3f(mi.Point3f(*[float(v) for v in o]), mi.Vector3f(*[float(v) for v in -side * z]))
        si = ls.ray_intersect(ray)
        le = em.eval(si, si.is_valid())
        dr.eval(le)
        assert bool(np.array(si.is_valid())[0])
        np.testing.assert_allclose(np.array(le).ravel(), lt.radiance if expect else 0.0)


def test_moderngl_refuses_area_lights(renderer):
    from helpers import ShadowMapConfig

    sc = _small(load_scene("area_soft"), 32)
    with pytest.raises(TexvalError, match=r"light 0 \(rect\) of scene 'area_soft': moderngl shadow maps support"):
        renderer.render(sc, ShadowMapConfig(resolution=256), lights=[0])


def test_pyrender_marks_area_lights_unsupported(tmp_path):
    from helpers import ShadowMapConfig
    from texval.rasterized.pyrender_backend import PyrenderRenderer

    base = _small(load_scene("spot_cube"), 32)
    sc = dataclasses.replace(base, lights=base.lights + _small(load_scene("area_soft"), 32).lights)
    r = PyrenderRenderer()
    try:
        fr = r.render(sc, ShadowMapConfig(resolution=256), lights=[0, 1])
    finally:
        r.release()
    assert fr.light(0).status == "ok"
    lf = fr.light(1)
    assert lf.status == "unsupported" and lf.visibility is None and "area" in lf.reason and "pyrender" in lf.reason
