"""Reflection mapping against ray-traced mirrors, and the image metrics.

Scene-level tests compare :class:`texval.rasterized.reflections.ReflectionRenderer`
with :func:`texval.reference.mirrors.render_mirror_reference` on the
reflection library scenes (mirror pixels seen by both):

* box projection cuts the sphere's error by 10x or more against a plain
  cube map, in the centred and in the offset room;
* with the probe fixed at the room centre, the cube map's error and its
  parallax grow as the sphere (and the camera with it) moves away;
* the cube map's error hardly depends on its resolution (parallax, not
  sampling, dominates);
* on the concave bowl, pixels whose reflected ray hits the bowl itself have
  an error far above the others;
* lit surroundings (``reflect_lit_room``: diffuse and glossy walls lit by a
  point light, one emissive wall): the reference agrees with Mitsuba's own
  ``path`` integrator light by light, the raster capture with the exact
  environment map at its texels, and box projection still beats the plain
  cube map by 5x or more;
* a box-method capture point outside the proxy box is refused.
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest

import tolerances as tol

from texval.compare.images import (
    angle_mean,
    angle_p95,
    delta_e2000_mean,
    flip_mean,
    image_metrics,
    mae,
    parallax_error_deg,
    parallax_stats,
    ssim,
)
from texval.errors import OptionError
from helpers import ShadowMapConfig
from texval.rasterized.reflections import ReflectionRenderer, check_probes, default_capture
from texval.techniques.reflection_map.config import ReflectionConfig
from tolerances import (
    CAPTURE_MAE_MAX,
    CAPTURE_OUTLIER_DIFF,
    CAPTURE_OUTLIER_SHARE,
    COARSE_SHADOW_GAIN_MIN,
    LIGHT_ORDER_ATOL,
    LIT_BOX_GAIN_MIN,
    LIT_PATH_MAE_MAX,
    LIT_PATH_OUTLIER_DIFF,
    LIT_PATH_OUTLIER_SHARE,
    LIT_REST_MAE_MAX,
    MIRROR_PATH_MAX_DIFF,
)

MIRROR = 6  # the mirror object of the reflection library scenes
ROOM_CENTRE = (0.0, 2.0, 0.0)


@functools.lru_cache(maxsize=None)
def _scene(name):
    from texval.scenes import load_scene

    return load_scene(name)


@functools.lru_cache(maxsize=None)
def _reference(name):
    from texval.reference.mirrors import render_mirror_reference

    return render_mirror_reference(_scene(name), MIRROR)


@pytest.fixture(scope="module")
def refl(gl_ctx):
    r = ReflectionRenderer(gl_ctx)
    yield r
    r.release()


def mirror_pixels(frame, ref):
    return frame.mirror_mask & ref.mirror_mask


def moved(scene, offset):
    """The scene with the mirror sphere and the camera moved by ``offset`` (the room stays)."""
    off = np.asarray(offset, np.float64)
    t = np.eye(4)
    t[:3, 3] = off
    objs = tuple(
        replace(o, mesh=replace(o.mesh, vertices=o.mesh.vertices + off), transform=t @ o.transform) if o.index == MIRROR else o
        for o in scene.objects
    )
    cam = replace(scene.camera, position=scene.camera.position + off, look_at=scene.camera.look_at + off)
    return replace(scene, objects=objs, camera=cam, name=f"{scene.name}_moved")


# --------------------------------------------------------------------------
# configuration


def test_config_defaults_and_echo():
    c = ReflectionConfig("box", 512, probe=[0, 2, 0], proxy_box="-4,0,-4,4,4,4")
    assert c.probe == (0.0, 2.0, 0.0) and c.proxy_box == (-4.0, 0.0, -4.0, 4.0, 4.0, 4.0)
    assert c.to_dict() == {"method": "box", "cube_resolution": 512, "probe": [0.0, 2.0, 0.0], "proxy_box": [-4.0, 0.0, -4.0, 4.0, 4.0, 4.0]}
    assert ReflectionConfig().method == "cube" and ReflectionConfig().cube_resolution == 256


@pytest.mark.parametrize(
    "kwargs, option",
    [
        ({"method": "planar"}, "--reflection"),
        ({"cube_resolution": 0}, "--cube-resolution"),
        ({"cube_resolution": 100000}, "--cube-resolution"),
        ({"cube_resolution": 2.5}, "--cube-resolution"),
        ({"probe": (0.0, 1.0)}, "--probe"),
        ({"probe": (0.0, float("nan"), 1.0)}, "--probe"),
        ({"method": "box", "proxy_box": (0, 0, 0, 1, 1)}, "--proxy-box"),
        ({"method": "box", "proxy_box": (0, 0, 0, 1, -1, 1)}, "--proxy-box"),
        ({"method": "cube", "proxy_box": (0, 0, 0, 1, 1, 1)}, "--proxy-box"),
    ],
)
def test_config_errors_name_the_option(kwargs, option):
    with pytest.raises(OptionError) as ei:
        ReflectionConfig(**kwargs)
    assert ei.value.option == option
    assert option in str(ei.value)


def test_render_refuses_non_mirror(refl):
    with pytest.raises(OptionError):
        refl.render(_scene("reflect_room"), ReflectionConfig(), 0)


# --------------------------------------------------------------------------
# the reference


def _mitsuba_path(scene, max_depth):
    """Mitsuba's own ``path`` integrator at the pixel centres (1 spp, no jitter), no Russian roulette."""
    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.variants import mitsuba

    mi = mitsuba()
    integ = {"type": "path", "max_depth": int(max_depth), "rr_depth": int(max_depth) + 1, "hide_emitters": False}
    ms = mi.load_dict(to_mitsuba_dict(mi, scene, scene.camera.position, integrator=integ))
    return np.array(mi.render(ms, spp=1), dtype=np.float32)[..., :3]


@pytest.mark.parametrize("name", ["reflect_room", "reflect_concave"])
def test_reference_equals_mitsuba_path_in_emissive_rooms(name):
    """With emissive surroundings only, Mitsuba's path integrator at one
    pixel-centre sample is exact (mirror bounces have weight 1, an emitter
    ends the path): the reference must give its image, every bounce of the
    bowl's self-reflections included."""
    ref = _reference(name)
    path = _mitsuba_path(_scene(name), 64)
    assert ref.mirror_mask.sum() > 50000
    if name == "reflect_concave":
        assert ref.self_hit.sum() > 100000  # many pixels need two or more bounces
    diff = np.abs(ref.image - path)
    print(f"{name}: reference vs Mitsuba path, largest difference {diff.max():.2e}")
    assert diff.max() < MIRROR_PATH_MAX_DIFF


def test_reference_rays_and_hits():
    s = _scene("reflect_room")
    a = _reference("reflect_room")
    m = a.mirror_mask & ~a.self_hit
    assert m.sum() > 50000
    # one bounce: the image is the radiance leaving the hit of the reflected ray
    assert np.abs(a.image[m] - a.hit_radiance[m]).max() < tol.MIRROR_ONE_BOUNCE_TOL
    # r is the reflection about the shading normal, unit
    v = -(a.position - s.camera.position)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    n = a.shading_normal.astype(np.float64)
    r = 2 * np.sum(v * n, -1, keepdims=True) * n - v
    np.testing.assert_allclose(a.reflected[a.mirror_mask], r[a.mirror_mask] / np.linalg.norm(r[a.mirror_mask], axis=-1, keepdims=True), atol=1e-4)
    # hit points lie on the room walls (the sphere is convex)
    h = a.hit[m]
    on_wall = np.min(np.abs(np.concatenate([h - s.bounds[0], h - s.bounds[1]], axis=1)), axis=1)
    assert np.max(on_wall) < tol.MIRROR_HIT_ON_WALL_TOL_M


# --------------------------------------------------------------------------
# lit surroundings


def _with_lights(scene, lights, tag):
    return replace(scene, lights=tuple(lights), name=f"{scene.name}_{tag}")


def _lights_only(scene):
    """The scene with its emissive materials made black diffuse (its lights alone light it)."""
    from texval.scenes.model import Material

    mats = {k: (Material(k, "diffuse", albedo=np.zeros(3)) if m.type == "emissive" else m) for k, m in scene.materials.items()}
    return replace(scene, materials=mats)


def _extra_spot():
    from texval.scenes.model import SpotLight

    return SpotLight(position=np.array([2.5, 3.5, 1.5]), look_at=np.array([-1.0, 0.0, -2.0]), cutoff=35.0,
                     intensity=np.array([20.0, 6.0, 3.0]))


def test_lit_reference_agrees_with_mitsuba_path_light_by_light():
    """The lit room with two lights of different colours (its point light and
    a spot). An independent computation of the same quantity from Mitsuba's
    own integrator: on mirror pixels whose reflected ray hits a non-mirror
    surface, ``path`` with max_depth 3 (camera, mirror, surface, next-event
    estimation there) on each light alone, with the emissive wall blackened
    (so that the only emitter is that delta light: deterministic), summed,
    plus ``path`` with max_depth 2 of the emission alone. Reordering the
    lights leaves the reference unchanged."""
    from texval.reference.mirrors import render_mirror_reference

    base = _scene("reflect_lit_room")
    lights = (base.lights[0], _extra_spot())
    s = _with_lights(base, lights, "two")
    ref = render_mirror_reference(s, MIRROR)
    m = ref.mirror_mask & (ref.hit_object >= 0) & ~ref.self_hit
    assert m.sum() > 60000
    per_light = [_mitsuba_path(_lights_only(_with_lights(base, (lt,), f"l{i}")), 3) for i, lt in enumerate(lights)]
    emission = _mitsuba_path(_with_lights(base, (), "dark"), 2)
    # every part is there to be missed: each light lights a good share of the mirror's view
    for p in per_light:
        assert (p[m].max(axis=-1) > 0.01).mean() > 0.1
    assert (emission[m].max(axis=-1) > 0.01).mean() > 0.05
    expected = sum(per_light) + emission
    d = np.abs(ref.image[m] - expected[m])
    share = float((d.max(axis=-1) > LIT_PATH_OUTLIER_DIFF).mean())
    print(f"lit room, 2 lights: reference vs Mitsuba path per light, MAE {d.mean():.2e}, largest {d.max():.2e}, outlier share {share:.2e}")
    assert d.mean() < LIT_PATH_MAE_MAX
    assert share <= LIT_PATH_OUTLIER_SHARE
    swapped = render_mirror_reference(_with_lights(base, lights[::-1], "swapped"), MIRROR)
    np.testing.assert_allclose(swapped.image, ref.image, atol=LIGHT_ORDER_ATOL, rtol=0)


def _three_light_room():
    """The lit room with a point, a spot and a directional light (the ceiling casts no shadow, so the sun gets in)."""
    from texval.scenes.model import DirectionalLight

    base = _scene("reflect_lit_room")
    sun = DirectionalLight(direction=np.array([0.3, -1.0, 0.2]), irradiance=np.array([0.2, 0.4, 1.2]))
    objs = tuple(replace(o, casts_shadows=False) if o.index == 1 else o for o in base.objects)
    return replace(_with_lights(base, (base.lights[0], _extra_spot(), sun), "three"), objects=objs)


def test_capture_equals_exact_environment_map(refl):
    """The raster capture of a lit room (point, spot and directional light,
    diffuse, glossy and emissive walls, shadows of the box and the sphere)
    against what an exact cube map at the same point holds at each texel
    centre (Mitsuba: first non-mirror surface along the texel's direction,
    emission plus every light's direct light toward the capture point, exact
    shadow rays)."""
    from texval.rasterized.envmap import cube_direction
    from texval.reference.mirrors import environment_reference

    s = _three_light_room()
    c = default_capture(s, MIRROR)
    R = 128
    faces = refl.render(s, ReflectionConfig("cube", R), MIRROR, ShadowMapConfig(), keep_cube=True).cube_faces
    centres = (np.arange(R) + 0.5) / R
    t, u = np.meshgrid(centres, centres, indexing="ij")  # row = t, column = s
    dirs = np.stack([cube_direction(f, u, t) for f in range(6)])
    exact = environment_reference(s, c, dirs.reshape(-1, 3)).reshape(faces.shape)
    assert (exact.max(axis=-1) > 0.01).mean() > 0.9  # the room is lit almost everywhere
    d = np.abs(faces - exact)
    share = float((d.max(axis=-1) > CAPTURE_OUTLIER_DIFF).mean())
    print(f"capture vs exact environment map: MAE {d.mean():.2e}, outlier share {share:.2e}")
    assert d.mean() < CAPTURE_MAE_MAX
    assert share <= CAPTURE_OUTLIER_SHARE


def test_lit_room_box_beats_cube_by_5x(refl):
    s, ref = _scene("reflect_lit_room"), _reference("reflect_lit_room")
    shadow = ShadowMapConfig()
    errs = {}
    for method in ("cube", "box"):
        f = refl.render(s, ReflectionConfig(method), MIRROR, shadow)
        m = mirror_pixels(f, ref)
        assert m.sum() > 0.99 * ref.mirror_mask.sum()
        errs[method] = mae(ref.image, f.image, mask=m)
        # the view's own lit walls agree with the reference
        rest = (f.object_id >= 0) & (f.object_id == ref.object_id) & ~f.mirror_mask
        assert mae(ref.image, f.image, mask=rest) < LIT_REST_MAE_MAX
        assert f.meta["settings"]["lighting"]["shadow_map"] == shadow.to_dict()
        assert f.meta["settings"]["lighting"]["lights"] == [0]
    print(f"reflect_lit_room: MAE cube {errs['cube']:.4f} box {errs['box']:.5f} ratio {errs['cube'] / errs['box']:.1f}")
    assert errs["cube"] >= LIT_BOX_GAIN_MIN * errs["box"]


def test_capture_uses_the_given_shadow_settings(refl):
    """A 64-texel shadow map (blocky, misplaced shadow edges) or no bias
    (acne) must show in the mirror, not only in the rest of the view."""
    s, ref = _scene("reflect_lit_room"), _reference("reflect_lit_room")
    errs = {}
    for cfg in (ShadowMapConfig(), ShadowMapConfig(resolution=64), ShadowMapConfig(bias=0.0)):
        f = refl.render(s, ReflectionConfig("box"), MIRROR, cfg)
        errs[(cfg.resolution, cfg.bias)] = mae(ref.image, f.image, mask=mirror_pixels(f, ref))
        assert f.meta["settings"]["lighting"]["shadow_map"] == cfg.to_dict()
    print("box MAE by shadow-map (resolution, bias):", errs)
    good = errs[(2048, ShadowMapConfig().bias)]
    assert errs[(64, ShadowMapConfig().bias)] >= COARSE_SHADOW_GAIN_MIN * good
    assert errs[(2048, 0.0)] >= COARSE_SHADOW_GAIN_MIN * good


def test_box_probe_outside_proxy_box_is_refused(refl):
    s = _scene("reflect_room")  # bounds [-4, 0, -4] .. [4, 4, 4]
    check_probes(s, ReflectionConfig("box", probe=(4.0, 2.0, 0.0)))  # on the boundary: allowed
    check_probes(s, ReflectionConfig("cube", probe=(9.0, 2.0, 0.0)))  # cube maps have no proxy
    for cfg, option in (
        (ReflectionConfig("box", probe=(4.5, 2.0, 0.0)), "--probe"),
        (ReflectionConfig("box", probe=(0.0, -0.1, 0.0)), "--probe"),
        (ReflectionConfig("box", probe=(1.0, 1.0, 1.0), proxy_box=(-1, 0, -1, 0.5, 4, 4)), "--probe"),
        (ReflectionConfig("box", proxy_box=(1, 0, 1, 4, 4, 4)), "--proxy-box"),  # the default centre 0,2,0 is outside
    ):
        with pytest.raises(OptionError) as ei:
            check_probes(s, cfg)
        assert ei.value.option == option and "box projection is undefined" in str(ei.value)
        with pytest.raises(OptionError):
            refl.render(s, cfg, MIRROR)


# --------------------------------------------------------------------------
# raster vs reference


@pytest.mark.parametrize("name", ["reflect_room", "reflect_room_offset"])
def test_box_projection_beats_cube_by_10x(refl, name):
    s, ref = _scene(name), _reference(name)
    errs = {}
    for method in ("cube", "box"):
        f = refl.render(s, ReflectionConfig(method), MIRROR)
        m = mirror_pixels(f, ref)
        assert m.sum() > 0.99 * ref.mirror_mask.sum()
        errs[method] = mae(ref.image, f.image, mask=m)
        # the rest of the view (emissive walls) is the same in both renderers
        rest = (f.object_id >= 0) & (f.object_id == ref.object_id) & ~f.mirror_mask
        assert mae(ref.image, f.image, mask=rest) < tol.EMISSIVE_REST_MAE_MAX
        if method == "box":
            par = parallax_error_deg(f.lookup_dir, f.capture, ref.hit, mask=m & ~ref.self_hit)
            assert angle_mean(par) < tol.BOX_PARALLAX_MAX_DEG
    print(f"{name}: MAE cube {errs['cube']:.4f} box {errs['box']:.5f} ratio {errs['cube'] / errs['box']:.1f}")
    assert errs["cube"] >= tol.BOX_GAIN_MIN * errs["box"]


def test_sphere_map_agrees_with_cube_map(refl):
    """The sphere map is built from the cube map: away from the silhouette
    (where the sphere map is singular) the two lookups give the same image."""
    s, ref = _scene("reflect_room"), _reference("reflect_room")
    fc = refl.render(s, ReflectionConfig("cube"), MIRROR)
    fs = refl.render(s, ReflectionConfig("sphere"), MIRROR)
    m = mirror_pixels(fc, ref)
    assert fs.meta["sphere_resolution"] == 512
    assert mae(fc.image, fs.image, mask=m) < tol.SPHERE_CUBE_MAE_MAX
    np.testing.assert_allclose(fs.lookup_dir[m], fc.lookup_dir[m], atol=1e-5)
    e_cube, e_sphere = mae(ref.image, fc.image, mask=m), mae(ref.image, fs.image, mask=m)
    assert abs(e_sphere - e_cube) < tol.SPHERE_CUBE_ERROR_REL * e_cube


def test_cube_error_and_parallax_grow_with_offset(refl):
    base = _scene("reflect_room")
    from texval.reference.mirrors import render_mirror_reference

    rows = []
    for dx in (0.0, 0.75, 1.5, 2.25):
        s = moved(base, (dx, 0.0, 0.0))
        ref = render_mirror_reference(s, MIRROR)
        f = refl.render(s, ReflectionConfig("cube", probe=ROOM_CENTRE), MIRROR)
        m = mirror_pixels(f, ref) & ~ref.self_hit
        par = parallax_error_deg(f.lookup_dir, f.capture, ref.hit, mask=m)
        rows.append((dx, mae(ref.image, f.image, mask=m), angle_mean(par), angle_p95(par)))
    for r in rows:
        print(f"offset {r[0]:.2f} m: MAE {r[1]:.4f}, parallax mean {r[2]:.2f} deg, p95 {r[3]:.2f} deg")
    errs = [r[1] for r in rows]
    pars = [r[2] for r in rows]
    assert all(b > a for a, b in zip(errs, errs[1:])), errs
    assert all(b > a for a, b in zip(pars, pars[1:])), pars


def test_cube_error_independent_of_resolution(refl):
    s, ref = _scene("reflect_room"), _reference("reflect_room")
    errs = {}
    for R in (256, 512, 1024):
        f = refl.render(s, ReflectionConfig("cube", cube_resolution=R), MIRROR)
        errs[R] = mae(ref.image, f.image, mask=mirror_pixels(f, ref))
    print("cube MAE vs resolution:", {k: round(v, 5) for k, v in errs.items()})
    v = np.array(list(errs.values()))
    assert v.max() / v.min() - 1.0 < tol.CUBE_RESOLUTION_REL_TOL


def test_concave_self_reflection(refl):
    s, ref = _scene("reflect_concave"), _reference("reflect_concave")
    assert ref.self_hit.sum() > 1000
    assert np.all(ref.hit_object[ref.self_hit] == MIRROR)
    out = {}
    for method in ("cube", "box"):
        f = refl.render(s, ReflectionConfig(method), MIRROR)
        m = mirror_pixels(f, ref)
        e_self = mae(ref.image, f.image, mask=m & ref.self_hit)
        e_other = mae(ref.image, f.image, mask=m & ~ref.self_hit)
        out[method] = (int((m & ref.self_hit).sum()), e_self, e_other)
    print("concave:", out)
    # the map holds no mirror, so a reflection of the bowl in itself is missing
    assert out["box"][1] > tol.SELF_REFLECTION_BOX_RATIO * out["box"][2]
    assert out["cube"][1] > tol.SELF_REFLECTION_CUBE_RATIO * out["cube"][2]


def test_capture_and_frame_contents(refl):
    s = _scene("reflect_room_offset")
    assert s.mirror_objects() == [MIRROR]
    np.testing.assert_allclose(default_capture(s, MIRROR), [2.0, 2.0, 1.0], atol=1e-9)
    f = refl.render(s, ReflectionConfig("box", 64, probe=(0.5, 2.0, 0.5), proxy_box=(-4, 0, -4, 4, 4, 4)), MIRROR)
    np.testing.assert_allclose(f.capture, [0.5, 2.0, 0.5])
    np.testing.assert_allclose(f.proxy_box, [[-4, 0, -4], [4, 4, 4]])
    assert f.image.shape == (512, 512, 3) and f.image.dtype == np.float32
    assert f.mirror_mask.dtype == bool and f.mirror_mask.sum() > 1000
    assert np.all(np.isnan(f.lookup_dir[~f.mirror_mask & (f.object_id != MIRROR)]))
    d = f.lookup_dir[f.mirror_mask]
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-5)
    assert set(f.timing_ms) >= {"capture", "main_pass", "frame"}
    assert f.meta["settings"]["method"] == "box"


# --------------------------------------------------------------------------
# image metrics on analytic images


def _img(value, shape=(32, 32)):
    return np.broadcast_to(np.asarray(value, np.float64), shape + (3,)).copy()


def test_mae_analytic():
    a = _img([0.2, 0.4, 0.6])
    b = a + np.array([0.1, -0.2, 0.3])
    assert mae(a, b) == pytest.approx(0.2)
    mask = np.zeros((32, 32), bool)
    mask[:4] = True
    c = a.copy()
    c[4:] = 1.0  # differences only outside the mask
    assert mae(a, c, mask=mask) == 0.0
    assert mae(a, c, mask=np.zeros((32, 32), bool)) is None
    with pytest.raises(ValueError):
        mae(a, b[:, :16])
    with pytest.raises(ValueError):
        mae(a, b, mask=mask[:16])
    with pytest.raises(ValueError):
        mae(a, b, mask=mask.astype(int))


def test_delta_e2000_analytic():
    black, white = _img(0.0), _img(1.0)
    assert delta_e2000_mean(white, white) == pytest.approx(0.0, abs=1e-9)
    # a pure lightness difference L* 100 -> 0 at mean L* 50: S_L = 1, so dE00 = 100
    assert delta_e2000_mean(white, black) == pytest.approx(100.0, abs=1e-6)
    # an achromatic grey against white: dE00 = |dL*| / S_L (Sharma et al. 2005, eq. 13)
    grey = _img(0.18)
    from texval.compare.images import linear_srgb_to_lab

    L = linear_srgb_to_lab(np.array([0.18, 0.18, 0.18]))[0]
    Lbar = (L + 100.0) / 2
    SL = 1 + 0.015 * (Lbar - 50) ** 2 / np.sqrt(20 + (Lbar - 50) ** 2)
    assert delta_e2000_mean(white, grey) == pytest.approx((100.0 - L) / SL, rel=1e-6)


def test_ssim_analytic():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 1, (48, 48, 3))
    assert ssim(a, a) == pytest.approx(1.0)
    assert ssim(a, 1.0 - a) < 0.0  # anti-correlated structure
    # a constant offset keeps the structure term but lowers the luminance term
    assert 0.5 < ssim(np.full((48, 48, 3), 0.5), np.full((48, 48, 3), 0.6)) < 1.0


def test_flip_analytic():
    rng = np.random.default_rng(2)
    a = rng.uniform(0.1, 0.9, (64, 64, 3))
    assert flip_mean(a, a) == pytest.approx(0.0, abs=1e-6)
    small = flip_mean(a, np.clip(a + 0.02, 0, 1))
    large = flip_mean(a, np.clip(a + 0.2, 0, 1))
    assert 0 < small < large <= 1
    # linear input with inputsRGB=False equals the sRGB-encoded input with inputsRGB=True
    import colour
    import flip_evaluator

    b = np.clip(a + 0.1, 0, 1)
    enc = lambda x: colour.cctf_encoding(x, function="sRGB").astype(np.float32)  # noqa: E731
    _, ldr_enc, _ = flip_evaluator.evaluate(enc(a), enc(b), "LDR", inputsRGB=True, applyMagma=False)
    assert flip_mean(a, b) == pytest.approx(ldr_enc, abs=1e-4)
    assert flip_mean(a, a, dynamic_range="HDR") == pytest.approx(0.0, abs=1e-6)
    assert flip_mean(a, b, dynamic_range="HDR") > 0
    with pytest.raises(ValueError):
        flip_mean(a, b, dynamic_range="hdr")


def test_parallax_analytic():
    d = np.zeros((2, 3, 3))
    d[...] = [1.0, 0.0, 0.0]
    c = np.array([1.0, 2.0, 3.0])
    h = np.zeros((2, 3, 3))
    h[0] = c + np.array([2.0, 2.0, 0.0])  # 45 degrees
    h[1] = c + np.array([5.0, 0.0, 0.0])  # 0 degrees
    h[1, 2] = np.nan  # an escaped ray
    mask = np.ones((2, 3), bool)
    mask[0, 0] = False
    a = parallax_error_deg(d, c, h, mask=mask)
    assert np.isnan(a[0, 0]) and np.isnan(a[1, 2])
    np.testing.assert_allclose(a[0, 1:], 45.0)
    np.testing.assert_allclose(a[1, :2], 0.0, atol=1e-12)
    assert angle_mean(a) == pytest.approx(45.0 * 2 / 4)
    assert angle_p95(a) == pytest.approx(np.percentile([45, 45, 0, 0], 95))
    assert parallax_stats(a)["parallax_error_deg_mean"] == pytest.approx(22.5)
    assert angle_mean(np.full((2, 2), np.nan)) is None


def test_image_metrics_keys():
    a = _img(0.3)
    out = image_metrics(a, a)
    assert set(out) == {"mae", "flip_mean", "delta_e2000_mean", "ssim", "flip_mode", "flip_exposure", "ssim_data_range"}
    assert out["mae"] == 0 and out["ssim"] == pytest.approx(1.0)


def test_far_from_origin_same_error(refl):
    """Both renderers are camera-relative: 58 km out, the error is unchanged."""
    from texval.reference.mirrors import render_mirror_reference

    s0, ref0 = _scene("reflect_room"), _reference("reflect_room")
    s = s0.translated((5e4, 0.0, -3e4))
    ref = render_mirror_reference(s, MIRROR)
    assert np.array_equal(ref.mirror_mask, ref0.mirror_mask)
    for method in ("cube", "box"):
        f0 = refl.render(s0, ReflectionConfig(method), MIRROR)
        f = refl.render(s, ReflectionConfig(method), MIRROR)
        e0 = mae(ref0.image, f0.image, mask=mirror_pixels(f0, ref0))
        e = mae(ref.image, f.image, mask=mirror_pixels(f, ref))
        assert abs(e - e0) < tol.REFLECT_FAR_REL * e0 + tol.REFLECT_FAR_ABS


@pytest.mark.parametrize("settings", [{"filter": "vsm"}, {"cascades": 3}])
def test_capture_with_moment_maps_and_cascades_equals_the_exact_map(refl, settings):
    """Moment maps and cascades light the capture too: the capture
    still equals the exact environment map. The capture (seen from the probe) takes a directional light's single
    map of the whole scene; the view's cascades are the camera's."""
    from texval.rasterized.envmap import cube_direction
    from texval.reference.mirrors import environment_reference

    s = _three_light_room()
    c = default_capture(s, MIRROR)
    R = 128
    shadow = ShadowMapConfig(**settings)
    frame = refl.render(s, ReflectionConfig("cube", R), MIRROR, shadow, keep_cube=True)
    faces = frame.cube_faces
    centres = (np.arange(R) + 0.5) / R
    t, u = np.meshgrid(centres, centres, indexing="ij")
    dirs = np.stack([cube_direction(f, u, t) for f in range(6)])
    exact = environment_reference(s, c, dirs.reshape(-1, 3)).reshape(faces.shape)
    d = np.abs(faces - exact)
    share = float((d.max(axis=-1) > CAPTURE_OUTLIER_DIFF).mean())
    print(f"{settings}: capture vs exact environment map: MAE {d.mean():.2e}, outlier share {share:.2e}")
    assert d.mean() < CAPTURE_MAE_MAX
    assert share <= CAPTURE_OUTLIER_SHARE
    assert frame.meta["settings"]["lighting"]["shadow_map"] == shadow.to_dict()
