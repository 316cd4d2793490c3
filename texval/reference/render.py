"""Mitsuba ground truth: exact visibility at the pixel centres, and direct light.

For a shadow question the reference needs no path tracing: primary rays
through the pixel centres give each pixel's surface point, geometric normal
and object, and one shadow ray per light (``scene.ray_test``) gives the exact
visibility V*. Everything is vectorised over pixels.

``llvm_ad_rgb``
    Primary rays come from ``sensor.sample_ray`` at film coordinates
    ``((i + 0.5) / W, (j + 0.5) / H)`` (these land on the OpenGL pixel
    centres), ``scene.ray_intersect`` gives the hits, and shadow rays start
    at ``si.spawn_ray_to(light)`` (spot, point) or ``si.spawn_ray(-d)``
    (directional) with Mitsuba's own offset, then ``ray_test`` against a
    scene of the shadow-casting objects only.

``scalar_rgb`` (fallback without LLVM)
    Scalar Mitsuba has no vectorised ray queries, and looping over pixels in
    Python is not an option, so the work runs inside ``mi.render`` (C++):
    an ``aov`` render with one pixel-centre sample gives position, geometric
    normal and object id (encoded in the albedo); for each light, a
    ``direct`` render with emitter sampling only, of the same triangles
    flat-shaded with reflectance 1 and the light alone at unit intensity,
    gives ``V * cos / (pi d^2)`` exactly (delta lights involve no random
    sampling), and dividing by the analytic unshadowed value gives V*.
    Limitations: a back-facing visible surface reports V* = 0, and objects
    with ``casts_shadows = false`` and scenes with opacity maps are refused.

Opacity maps (``llvm_ad_rgb``)
    ``ray_test`` ignores opacity, so for scenes with opacity maps the
    primary and shadow rays are walked through the layers with Mitsuba's
    ``mask`` BSDF (see :mod:`texval.reference.transparency`): the visible
    surface is the first hit with opacity >= 0.5, and V* is the shadow
    transmittance T = prod (1 - opacity) in [0, 1]; each light's
    ``extra["cutout_shadowed"]`` marks receivers behind cut-out casters.

The receiver mask is computed in numpy (float64) from the reference's
positions, geometric normals and object ids: surfaces of a ``diffuse`` or
``glossy`` material (never ``emissive`` or ``mirror``, whose appearance does
not depend on the light; :data:`texval.scenes.model.RECEIVER_TYPES`) with
``n . l > 0`` and, for a spot, inside the cone.

The shaded image (:func:`render_direct`)
    What the rasterizer draws, and nothing else: at each pixel centre the
    emission of an ``emissive`` surface seen there (front side), plus, for
    every light of the scene (delta lights: spot, point, directional), its
    exact direct light ``f(wi, wo) cos(theta) E V``, with V from one exact
    shadow ray toward that light (casters only; 1 for a light with
    ``casts_shadows = false``). Emissive surfaces do not light other
    surfaces, and there is no indirect light: the rasterizer's lighting
    passes model the scene's lights only. Each light is evaluated
    explicitly, never by random emitter selection: Mitsuba's ``direct``
    integrator at one pixel-centre sample (jitter off) would pick the
    emitter at ``floor(0.5 N)`` for every pixel and weight it by N.

    ``llvm_ad_rgb``: vectorised, with Mitsuba's own pieces: ``bsdf.eval``
    (cosine included; glossy lobes and textures as Mitsuba shades them),
    each emitter's ``sample_direction`` (deterministic for delta lights:
    intensity / d^2 with the spot's falloff, or the irradiance), the area
    emitter's ``eval`` for emission, and the same shadow rays as V*
    (through opacity maps for scenes that have them, with the visible
    surface of :mod:`texval.reference.transparency` and its BSDF's opacity
    factor divided out, as the rasterizer's alpha test draws it opaque).
    The per-light part is :func:`direct_light_at`, which takes any surface
    interactions (for example the hits of reflected rays).

    ``scalar_rgb``: the sum of one ``direct`` render per light with only
    that light in the scene (one emitter: no selection, and a delta light
    involves no random number), plus one render of the emission alone
    (every BSDF black, only the area emitters). Scenes with opacity maps,
    objects or lights with ``casts_shadows = false`` are refused there
    (Mitsuba's integrators shadow every light by every object).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from texval.conventions import light_space_depth, light_vectors
from texval.errors import TexvalError
from texval.reference.convert import make_mesh, sensor_dict, to_mitsuba_dict
from texval.reference.mitsuba_kit import ObjectIds, built_scene, camera_sensor, opaque, pixel_rays, to_np
from texval.reference.mitsuba_kit import shadow_scene as caster_scene
from texval.reference.supersample import (
    adaptive_pixels,
    block_visibility,
    caster_counts,
    check_supersample,
    supersampled_scene,
    traced_blocks,
)
from texval.reference.masked_visibility import llvm_visibility_transparent
from texval.reference.transparency import has_opacity
from texval.reference.variants import mitsuba, versions
from texval.results import Frame, LightFrame
from texval.scenes.model import Scene

log = logging.getLogger(__name__)

_ID_SCALE = 4096.0


def receiver_mask(scene: Scene, light, position: np.ndarray, normal: np.ndarray, object_id: np.ndarray) -> np.ndarray:
    """Receiver pixels of one light (results contract).

    Parameters
    ----------
    scene : Scene
        Decides which objects can receive shadows (``diffuse`` and
        ``glossy`` materials, :meth:`texval.scenes.model.Scene.receiver_objects`).
    light : Light
    position : ndarray, shape (H, W, 3), float64, world space
    normal : ndarray, shape (H, W, 3), geometric normals
    object_id : ndarray, shape (H, W), int
        Object index seen at each pixel centre, -1 where nothing is seen.

    Returns
    -------
    ndarray, shape (H, W), bool
        The pixel sees a diffuse or glossy surface, ``n . l > 0`` and, for
        a spot light, the point lies inside the cone. (For an area light
        ``l`` points to its centre; :func:`render_reference` takes an area
        light's receivers from :mod:`texval.reference.area` instead: the
        pixels some part of the light reaches.)

    Computed in blocks of rows of about :data:`RECEIVER_BLOCK` pixels (the
    same float64 operations per pixel: the K x K grid's 4 M points at once
    took 2.5 s, in cache-sized blocks 0.5 s).
    """
    position, normal, object_id = np.asarray(position), np.asarray(normal), np.asarray(object_id)
    rows = max(1, RECEIVER_BLOCK // max(1, int(np.prod(object_id.shape[1:]))))
    if object_id.ndim >= 1 and len(object_id) > rows:
        out = np.empty(object_id.shape, bool)
        for r in range(0, len(object_id), rows):
            out[r:r + rows] = _receiver_block(scene, light, position[r:r + rows], normal[r:r + rows], object_id[r:r + rows])
        return out
    return _receiver_block(scene, light, position, normal, object_id)


#: Pixels a block of :func:`receiver_mask` holds (its float64 temporaries then stay in the CPU's cache).
RECEIVER_BLOCK = 1 << 15


def _receiver_block(scene: Scene, light, position, normal, object_id) -> np.ndarray:
    valid = object_id >= 0
    receiving = scene.receiver_objects()
    valid = valid & receiving[np.clip(object_id, 0, max(len(receiving) - 1, 0))]
    p = np.where(valid[..., None], position, 0.0)
    l, _ = light_vectors(light, p)
    m = valid & (np.einsum("hwc,hwc->hw", normal.astype(np.float64), l) > 0.0)
    if light.type == "spot":
        m &= np.einsum("hwc,c->hw", -l, light.axis) >= np.cos(np.radians(light.cutoff))
    return m


def render_reference(scene: Scene, *, lights=None, shaded: bool = True, spp: int = 1, origin=None,
                     reference_samples: int | None = None, seed: int = 0,
                     supersample: int = 0, depth_complexity: bool = False, adaptive: bool = True) -> Frame:
    """Render the reference for ``scene``.

    Parameters
    ----------
    scene : Scene
    lights : iterable of int, optional
        Light indices to evaluate (default: every light that casts shadows).
        Area lights (``rect``, ``disk``, ``sphere``) get V* from
        :mod:`texval.reference.area` (``llvm_ad_rgb`` only).
    shaded : bool
        Also render the direct-light image (:func:`render_direct`) of the
        scene's delta lights: a scene with area lights gets the image of its
        delta lights only (:func:`delta_light_scene`; an area light's
        radiance is the noisy :func:`texval.reference.radiance.render_radiance`),
        and ``meta["shaded_lights"]`` lists the lights it shows.
    spp : int
        Samples per pixel of the shaded image: only 1, the exact value at
        the pixel centre (the noisy pixel average is
        :func:`texval.reference.radiance.render_radiance`).
    origin : array_like, shape (3,), optional
        The point subtracted (in float64) before the cast to float32;
        default the camera position. Only tests change it, to show what
        happens without rebasing.
    reference_samples : int, optional
        Light samples per pixel of an area light's V* (default
        :data:`texval.reference.area.DEFAULT_SAMPLES`).
    seed : int
        Seed of the area lights' estimates (delta lights are exact).
    supersample : int
        K of the K x K sub-pixel grid of V*_ss (each light's
        ``extra["visibility_ss"]`` and ``extra["visibility_ss_weight"]``,
        :mod:`texval.reference.supersample`); 0 leaves them out.
    adaptive : bool
        Trace the K x K grid only for the pixels that
        :func:`texval.reference.supersample.adaptive_pixels` flags (the
        others get V*_ss = V*, as the full grid gives them); False traces
        the whole grid (``scalar_rgb`` always does).
    depth_complexity : bool
        Count the casters along each pixel-centre shadow ray
        (``extra["caster_count"]``, ``llvm_ad_rgb`` only).

    Returns
    -------
    Frame
        ``backend="reference"``; each light's ``visibility`` is V* (float32
        0/1) and ``receivers`` its receiver mask. For an area light V* is
        the light-weighted visible fraction in [0, 1], ``receivers`` the
        pixels it reaches, and ``extra`` holds ``stderr`` (H, W) float32,
        its standard error, ``samples`` (samples per pixel used),
        ``batches`` (the error's degrees of freedom are ``batches - 1``),
        ``unshadowed`` (H, W, 3) float32, U*, the light's unshadowed
        radiance toward the camera from the same samples, and
        ``unshadowed_stderr`` (:mod:`texval.reference.area`).
        ``timing_ms`` has ``visibility`` (primary + shadow rays, area
        lights included), ``area_visibility_L{i}`` per area light and
        ``shaded``. With ``supersample`` and
        ``depth_complexity``, each delta light's ``extra`` also holds
        ``visibility_ss``, ``visibility_ss_weight`` and ``caster_count``;
        ``timing_ms`` then has ``supersample`` and ``caster_count``.

    Raises
    ------
    TexvalError
        An area light in ``scalar_rgb``.
    """
    from texval.scenes.model import is_area_light

    mi = mitsuba()
    var = versions()["variant"]
    if lights is None:
        lights = [i for i, lt in enumerate(scene.lights) if lt.casts_shadows]
    lights = list(lights)
    area = [i for i in lights if is_area_light(scene.lights[i])]
    delta = [i for i in lights if i not in area]
    origin = scene.camera.position if origin is None else np.asarray(origin, np.float64)
    extra: dict = {}
    if area and var == "scalar_rgb":
        raise TexvalError(
            f"light {area[0]} ({scene.lights[area[0]].type}): the area-light reference needs vectorised ray queries "
            "(llvm_ad_rgb); install libllvm19"
        )
    if var == "scalar_rgb":
        geo, vis, t_vis = _scalar_visibility(mi, scene, delta, origin)
    else:
        geo, vis, t_vis, extra = _llvm_visibility(mi, scene, delta, origin)
    position, normal, object_id = geo
    valid = object_id >= 0
    area_rec, area_ms = {}, {}
    if area:
        from texval.reference.area import DEFAULT_SAMPLES, AreaEstimator

        est = AreaEstimator(mi, scene, origin)
        t_vis += est.primary_ms
        for i in area:
            av = est.estimate(i, samples=DEFAULT_SAMPLES if reference_samples is None else reference_samples, seed=seed,
                              unshadowed=True)
            vis[i], area_rec[i] = av.visibility, av.receivers
            extra[i] = {"stderr": av.stderr, "samples": av.samples, "batches": av.batches,
                        "unshadowed": av.unshadowed, "unshadowed_stderr": av.unshadowed_stderr}
            area_ms[f"area_visibility_L{i}"] = av.timing_ms
            t_vis += av.timing_ms
    timing = {"visibility": t_vis, **area_ms}
    extra = {i: dict(extra.get(i, {})) for i in lights}
    k = check_supersample(supersample)
    if k >= 1 and delta:  # V*_ss of the delta lights (an area light's V* is already fractional)
        t0 = time.perf_counter()
        hi = supersampled_scene(scene, k)
        if var == "scalar_rgb":
            geo_hi, vis_hi, _ = _scalar_visibility(mi, hi, delta, origin)
            for i in delta:
                rec_hi = receiver_mask(hi, scene.lights[i], *geo_hi)
                v_ss, wt = block_visibility(np.asarray(vis_hi[i]), rec_hi, geo_hi[2], object_id, k)
                extra[i].update(visibility_ss=v_ss, visibility_ss_weight=wt)
            del geo_hi, vis_hi
            SUPERSAMPLE_STATS.update(pixels=int(object_id.size), traced=int(object_id.size))
        elif not adaptive:  # the full grid, traced and counted in Dr.Jit
            blocks = traced_blocks(mi, scene, delta, origin, k, np.ones(object_id.shape, bool), object_id)
            for i in delta:
                v_ss, wt = blocks[i]
                extra[i].update(visibility_ss=v_ss.reshape(object_id.shape), visibility_ss_weight=wt.reshape(object_id.shape))
            SUPERSAMPLE_STATS.update(pixels=int(object_id.size), traced=int(object_id.size))
        else:
            _adaptive_supersample(mi, scene, hi, delta, origin, k, position, normal, object_id, vis, extra)
        timing["supersample"] = (time.perf_counter() - t0) * 1e3
    if depth_complexity and var != "scalar_rgb" and delta:
        t0 = time.perf_counter()
        for i, cc in caster_counts(mi, scene, delta, origin, pixel_rays).items():
            extra[i]["caster_count"] = cc
        timing["caster_count"] = (time.perf_counter() - t0) * 1e3
    frames = []
    for i in lights:
        lt = scene.lights[i]
        rec = area_rec[i] if i in area_rec else receiver_mask(scene, lt, position, normal, object_id)
        depth = np.where(valid, light_space_depth(lt, np.where(valid[..., None], position, 0.0)), np.nan)
        frames.append(
            LightFrame(
                index=i,
                type=lt.type,
                visibility=vis[i].astype(np.float32),
                receivers=rec,
                depth=depth.astype(np.float32),
                extra=extra.get(i, {}),
            )
        )
    img = None
    shaded_lights = [i for i, lt in enumerate(scene.lights) if not is_area_light(lt)]
    if shaded:
        t0 = time.perf_counter()
        img = render_direct(delta_light_scene(scene), spp=spp)
        timing["shaded"] = (time.perf_counter() - t0) * 1e3
    return Frame(
        backend="reference",
        position=position,
        normal=normal,
        object_id=object_id,
        shaded=img,
        lights=tuple(frames),
        timing_ms=timing,
        meta={**versions(), "spp": spp, "integrator": SHADED_INTEGRATOR, "supersample": k, "shaded_lights": shaded_lights,
              **({"reference_samples": int(extra[area[0]]["samples"]), "seed": int(seed)} if area else {})},
    )


#: Pixels of the last V*_ss (``pixels``) and those whose K x K grid was traced (``traced``).
SUPERSAMPLE_STATS: dict = {}


def _adaptive_supersample(mi, scene, hi, delta, origin, k, position, normal, object_id, vis, extra):
    """V*_ss of the delta lights with the K x K grid traced only where :func:`adaptive_pixels` asks for it."""
    recs = {i: receiver_mask(scene, scene.lights[i], position, normal, object_id) for i in delta}
    need = adaptive_pixels(scene, delta, position, normal, object_id, vis, recs)
    n = int(need.sum())
    SUPERSAMPLE_STATS.update(pixels=int(object_id.size), traced=n)
    blocks = traced_blocks(mi, scene, delta, origin, k, need, object_id) if n else {}
    for i in delta:
        rec = recs[i]
        v_ss = np.where(rec, np.asarray(vis[i]).astype(np.float64), np.nan).astype(np.float32)
        wt = rec.astype(np.float32)
        if n:
            v_ss[need], wt[need] = blocks[i]
        extra[i].update(visibility_ss=v_ss, visibility_ss_weight=wt)


#: Name of the shaded image's integrator in the reference frame's metadata.
SHADED_INTEGRATOR = "texval_direct_delta"

#: Light types :func:`render_direct` evaluates exactly (one shadow ray each).
DELTA_LIGHTS = ("spot", "point", "directional")


def render_direct(scene: Scene, *, spp: int = 1) -> np.ndarray:
    """The reference's shaded image: exact direct light at the pixel centres.

    Emission seen directly plus every light's direct light with an exact
    shadow ray, deterministic (see the module docstring, "The shaded
    image").

    Parameters
    ----------
    scene : Scene
    spp : int
        Must be 1 (kept for callers that pass it).

    Returns
    -------
    ndarray, shape (H, W, 3), float32
        Linear radiance, W/(m^2 sr); 0 where nothing is seen.

    Raises
    ------
    TexvalError
        A light that is not a delta light; in ``scalar_rgb``, a scene with
        opacity maps or with objects or lights that do not cast shadows.
    ValueError
        ``spp`` other than 1.
    """
    if spp != 1:
        raise ValueError(f"the shaded reference is the exact pixel-centre value (spp 1), got spp={spp}; "
                         "use texval.reference.radiance.render_radiance for a pixel-averaged estimate")
    _check_delta_lights(scene)
    mi = mitsuba()
    if versions()["variant"] == "scalar_rgb":
        return _scalar_direct(mi, scene)
    return _llvm_direct(mi, scene)


def delta_light_scene(scene: Scene) -> Scene:
    """``scene`` with its area lights removed: what :attr:`Frame.shaded` of :func:`render_reference` shows.

    An area light is not drawn and blocks nothing (format 1), so removing it
    changes nothing else; the delta lights keep their order (their indices
    in the original scene are ``meta["shaded_lights"]`` of the frame).
    """
    from dataclasses import replace

    from texval.scenes.model import is_area_light

    lights = tuple(lt for lt in scene.lights if not is_area_light(lt))
    return scene if len(lights) == len(scene.lights) else replace(scene, lights=lights)


def _check_delta_lights(scene: Scene) -> None:
    for i, lt in enumerate(scene.lights):
        if lt.type not in DELTA_LIGHTS:
            raise TexvalError(
                f"light {i} ({lt.type}) of scene {scene.name!r}: the exact shaded reference evaluates delta lights only "
                f"({', '.join(DELTA_LIGHTS)}); an area light's radiance is the noisy "
                "texval.reference.radiance.render_radiance"
            )


def _shadow_ray(mi, si, light, origin):
    """The one shadow ray from ``si`` toward ``light`` (V* and the shaded image share it)."""
    if light.type == "directional":
        return si.spawn_ray(opaque(mi, mi.Vector3f, -light.direction))
    return si.spawn_ray_to(opaque(mi, mi.Point3f, light.position - origin))


def _llvm_direct(mi, scene: Scene) -> np.ndarray:
    import drjit as dr

    from texval.reference.transparency import make_ray, primary_surface, rays_numpy

    origin = scene.camera.position
    w, h = scene.camera.width, scene.camera.height
    ms = built_scene(mi, scene, origin)
    shadow_scene = shadow_casters(mi, scene, ms)
    ray = pixel_rays(mi, camera_sensor(mi, scene, origin), w, h)
    trans = None
    if has_opacity(scene):
        fo, fd, fm, trans = primary_surface(mi, ms, *rays_numpy(ray))
        ray = make_ray(mi, fo, fd, fm)
    si = ms.ray_intersect(ray)
    valid_dr = si.is_valid()
    emitted = si.emitter(ms).eval(si, valid_dr)
    dr.eval(valid_dr, emitted)
    valid = to_np(valid_dr, bool)
    out = np.nan_to_num(to_np(emitted, np.float64).T)
    out[~valid] = 0.0
    if valid.any():
        # a mask BSDF's eval carries the opacity factor (1 - t); the rasterizer
        # draws the alpha-tested surface opaque, so it is divided out
        scale = 1.0 if trans is None else 1.0 / np.maximum(1.0 - trans.astype(np.float64), 1e-12)[:, None]
        out += direct_light_at(mi, scene, ms, shadow_scene, si, valid_dr) * scale
    return out.reshape(h, w, 3).astype(np.float32)


def shadow_casters(mi, scene: Scene, ms):
    """The Mitsuba scene that shadow rays test: ``ms`` itself when every object casts shadows, else the casters only (None if none).

    Parameters
    ----------
    mi : module
    scene : Scene
    ms : mitsuba.Scene
        The whole scene (from :func:`texval.reference.convert.to_mitsuba_dict`, camera-relative).
    """
    return caster_scene(mi, scene, scene.camera.position, ms)


def direct_light_at(mi, scene: Scene, ms, shadow_scene, si, valid) -> np.ndarray:
    """Exact direct light of every light of ``scene`` at surface interactions ``si`` (``llvm_ad_rgb``).

    Per light: ``bsdf.eval(ctx, si, wo)`` (cosine included) times the
    weight of the emitter's ``sample_direction`` (deterministic for delta
    lights) times V, V from one shadow ray toward the light (``ray_test``
    against ``shadow_scene``, or the transmittance through opacity maps for
    scenes that have them; 1 for a light with ``casts_shadows = false``).
    No emission, no emitter selection, no random numbers.

    Parameters
    ----------
    mi : module
    scene : Scene
    ms : mitsuba.Scene
        Built by :func:`texval.reference.convert.to_mitsuba_dict` with
        ``lights=True`` (its emitters ``light{i}``), camera-relative.
    shadow_scene : mitsuba.Scene or None
        :func:`shadow_casters` of ``ms``.
    si : mitsuba.SurfaceInteraction3f
        Hits in ``ms`` (any rays: pixel centres, reflected rays).
    valid : drjit Bool
        ``si.is_valid()``.

    Returns
    -------
    ndarray, shape (N, 3), float64
        Reflected radiance toward ``-si.wi``, W/(m^2 sr); 0 where not valid.
        For a ``mask`` BSDF it carries the opacity factor (as Mitsuba's
        ``eval`` does).
    """
    import drjit as dr

    from texval.reference.transparency import ObjectIds, light_target, shadow_rays, transmittance

    origin = scene.camera.position
    opacity = has_opacity(scene)
    vmask = to_np(valid, bool)
    out = np.zeros((len(vmask), 3))
    bsdf = si.bsdf()
    ctx = mi.BSDFContext()
    emitters = {e.id(): e for e in ms.emitters()}
    sids = ObjectIds(mi, shadow_scene) if (opacity and shadow_scene is not None) else None
    for i, lt in enumerate(scene.lights):
        ds, wt = emitters[f"light{i}"].sample_direction(si, mi.Point2f(0.5, 0.5), valid)
        f = bsdf.eval(ctx, si, si.to_local(ds.d), valid) * wt
        shadowed = lt.casts_shadows and shadow_scene is not None
        occ = shadow_scene.ray_test(_shadow_ray(mi, si, lt, origin), valid) if shadowed and not opacity else None
        dr.eval(f, *([] if occ is None else [occ]))  # one kernel for the light and its shadow ray
        c = np.nan_to_num(to_np(f, np.float64).T)
        c[~vmask] = 0.0
        if shadowed:
            if opacity:
                live = np.flatnonzero(vmask & np.any(c > 0, axis=1))
                V = np.zeros(len(vmask))
                if len(live):
                    so, sd, sm = shadow_rays(mi, si, lt, origin)
                    V[live], _ = transmittance(mi, shadow_scene, so[live], sd[live], sm[live], light_target(lt, origin), ids=sids)
            else:
                V = ~to_np(occ, bool)
            c *= V[:, None]
        out += c
    return out


def _scalar_direct(mi, scene: Scene) -> np.ndarray:
    if has_opacity(scene):
        raise TexvalError(
            "the scalar_rgb fallback cannot shade through opacity maps (Mitsuba's shadow rays ignore them); "
            "install libllvm19 for the llvm_ad_rgb variant"
        )
    off = [f"object {o.index}" for o in scene.objects if not o.casts_shadows]
    off += [f"light {i}" for i, lt in enumerate(scene.lights) if not lt.casts_shadows]
    if off:
        raise TexvalError(
            f"the scalar_rgb fallback cannot shade a scene with casts_shadows = false ({', '.join(off)}): "
            "Mitsuba's integrators shadow every light by every object; install libllvm19 for the llvm_ad_rgb variant"
        )
    origin = scene.camera.position
    w, h = scene.camera.width, scene.camera.height
    out = np.zeros((h, w, 3))
    if any(scene.material_of(o).type == "emissive" for o in scene.objects):
        # emission seen directly: every BSDF black, only the area emitters
        black = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}
        d = to_mitsuba_dict(mi, scene, origin, lights=False, integrator={"type": "direct"}, material_override=black, area_lights=True)
        out += np.array(mi.render(mi.load_dict(d), spp=1), dtype=np.float64)[..., :3]
    integ = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
    for i in range(len(scene.lights)):
        d = to_mitsuba_dict(mi, scene, origin, lights=[i], integrator=integ, area_lights=False)
        out += np.array(mi.render(mi.load_dict(d), spp=1), dtype=np.float64)[..., :3]
    return out.astype(np.float32)


def _llvm_visibility(mi, scene: Scene, lights, origin, index=None):
    """Coverage and V* (llvm): ``(geo, vis, t_ms, extra)``.

    Scenes with opacity maps go through
    :func:`texval.reference.masked_visibility.llvm_visibility_transparent`
    (real BSDFs, rays continued through the mask's null transmission,
    V* = T in [0, 1], ``extra[i]["cutout_shadowed"]``); other scenes take
    the ``ray_test`` path below unchanged, with ``extra`` empty. Both trace
    the shared Mitsuba scene (:func:`texval.reference.mitsuba_kit.built_scene`).
    ``index`` (flat pixel indices) traces those pixels only: the arrays
    then have shape (N, ...) instead of (H, W, ...).
    """

    import drjit as dr

    if has_opacity(scene):
        return llvm_visibility_transparent(mi, scene, lights, origin, pixel_rays, index=index)
    t0 = time.perf_counter()
    cam = scene.camera
    w, h = cam.width, cam.height
    shape = (h, w) if index is None else (len(index),)
    ms = built_scene(mi, scene, origin)
    shadow_scene = caster_scene(mi, scene, origin, ms)
    ray = pixel_rays(mi, camera_sensor(mi, scene, origin), w, h, index)
    si = ms.ray_intersect(ray)
    valid = si.is_valid()
    ids = ObjectIds(mi, ms)  # object ids from the registry ids of the shape pointers
    sid = ids.raw(si)
    occ = {i: shadow_scene.ray_test(_shadow_ray(mi, si, scene.lights[i], origin), valid) for i in lights
           if shadow_scene is not None and scene.lights[i].casts_shadows}
    # one kernel: the primary rays are traced once for every output (each array read on its own would trace them again)
    dr.eval(valid, sid, si.p, si.n, *occ.values())
    valid_np = to_np(valid, bool)
    object_id = ids.lookup(to_np(sid), valid_np)
    # (N, 3) views of (3, N) arrays, camera-relative: the layout the metrics' sums were measured with
    # (a by-rows copy holds the same values, but numpy's matrix products then sum in another order)
    position = to_np(si.p, np.float64).T
    n = to_np(si.n, np.float32).T
    vis = {}
    for i in lights:
        if i not in occ:  # no casters, or a light with casts_shadows = false: never occluded, V* = 1
            vis[i] = valid_np.reshape(shape).copy()
            continue
        vis[i] = (valid_np & ~to_np(occ[i], bool)).reshape(shape)
    position += origin
    position[~valid_np] = np.nan
    n[~valid_np] = 0.0
    t = (time.perf_counter() - t0) * 1e3
    return (position.reshape(*shape, 3), n.reshape(*shape, 3), object_id.reshape(shape)), vis, t, {}


def _scalar_visibility(mi, scene: Scene, lights, origin):
    if has_opacity(scene):
        raise TexvalError(
            "the scalar_rgb fallback cannot trace visibility through opacity maps (ray_test ignores them); "
            "install libllvm19 for the llvm_ad_rgb variant"
        )
    if any(not o.casts_shadows for o in scene.objects):
        raise TexvalError(
            "the scalar_rgb fallback cannot exclude objects with casts_shadows = false from shadow rays; "
            "install libllvm19 for the llvm_ad_rgb variant"
        )
    t0 = time.perf_counter()
    d = {"type": "scene", "sensor": sensor_dict(mi, scene, origin, spp=1)}
    d["integrator"] = {"type": "aov", "aovs": "p:position,n:geo_normal,a:albedo"}
    for o in scene.objects:
        bsdf = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": [(o.index + 1) / _ID_SCALE] * 3}})
        d[f"obj{o.index}"] = make_mesh(mi, f"obj{o.index}", o.mesh, origin, bsdf=bsdf, smooth=False)
    aov = np.array(mi.render(mi.load_dict(d), spp=1), dtype=np.float64)
    p, n, a = aov[..., 0:3], aov[..., 3:6], aov[..., 6]
    object_id = (np.rint(a * _ID_SCALE) - 1).astype(np.int32)
    valid = object_id >= 0
    position = p + origin
    position[~valid] = np.nan
    n = np.where(valid[..., None], n, 0.0).astype(np.float32)
    vis = {}
    white = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}
    for i in lights:
        lt = scene.lights[i]
        if not lt.casts_shadows:  # never occluded: V* = 1
            vis[i] = valid.copy()
            continue
        dd = {"type": "scene", "sensor": sensor_dict(mi, scene, origin, spp=1)}
        dd["integrator"] = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
        for o in scene.objects:
            dd[f"obj{o.index}"] = make_mesh(mi, f"obj{o.index}", o.mesh, origin, bsdf=mi.load_dict(white), smooth=False)
        if lt.type == "directional":
            dd["light"] = {"type": "directional", "direction": [float(x) for x in lt.direction], "irradiance": {"type": "rgb", "value": [1.0] * 3}}
        else:
            dd["light"] = {"type": "point", "position": [float(x) for x in lt.position - origin], "intensity": {"type": "rgb", "value": [1.0] * 3}}
        L = np.array(mi.render(mi.load_dict(dd), spp=1), dtype=np.float64)[..., 0]
        pp = np.where(valid[..., None], position, 0.0)
        l, dist = light_vectors(lt, pp)
        cos = np.einsum("hwc,hwc->hw", n.astype(np.float64), l)
        lu = cos / np.pi if lt.type == "directional" else cos / (np.pi * dist**2)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(lu > 0, L / lu, 0.0)
        vis[i] = valid & (ratio > 0.5)
    t = (time.perf_counter() - t0) * 1e3
    return (position, n, object_id), vis, t
