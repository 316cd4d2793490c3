"""Mitsuba ground truth for ideal mirrors: the exact image and the reflected rays.

:func:`render_mirror_reference` gives, for one mirror object of a scene:

* the radiance image at the pixel centres, for any mix of emissive, diffuse
  and glossy surroundings lit by the scene's delta lights, computed
  deterministically (no sampling, no seed) on Mitsuba's ray queries, BSDFs
  and emitters, vectorised in ``llvm_ad_rgb``. Per pixel the camera ray
  through the pixel centre (:func:`texval.reference.render.pixel_rays`) is
  followed through ideal mirrors: at a mirror (``conductor`` with
  ``material="none"``, reflectance exactly 1) it continues along
  r = 2 (v . n_s) n_s - v from ``si.spawn_ray(r)`` with weight 1, or ends
  black where v . n_s <= 0 (Mitsuba's conductor is one-sided), for at most
  ``max_depth`` surface vertices. At the first non-mirror surface h the
  value is

      L(h -> previous vertex) = L_e(h) + sum over every light j of
                                f(h, wi, l_j) cos(theta_j) E_j V_j

  with L_e the area emitter's radiance (front side only, ``si.emitter().eval``),
  f cos the material's own Mitsuba BSDF ``eval`` (diffuse, the glossy blend,
  textures sampled bilinearly as the reference's shading sees them) with wi
  the true direction toward the previous vertex (the mirror point, or the
  camera), E_j the light's deterministic ``sample_direction`` weight
  (intensity / d^2 with the spot's cone, or the irradiance) and V_j one
  exact shadow ray (``ray_test`` from ``si.spawn_ray_to(light)``, or
  ``si.spawn_ray(-direction)``, against the shadow-casting objects; 1 for a
  light with ``casts_shadows = false``). Each light is evaluated
  explicitly: never Mitsuba's emitter selection, which at one pixel-centre
  sample always picks the light at index floor(N / 2). Emissive surfaces
  light nothing else and there is no indirect light: the rasterizer models
  emission plus direct light, and so does this reference. In a scene of
  emissive surfaces and mirrors only this is exactly what Mitsuba's ``path``
  integrator computes at one pixel-centre sample, and with one light and
  emitters off, what ``path`` with ``max_depth`` 3 computes on single-bounce
  mirror pixels (``tests/test_reflections.py`` checks both);
* per pixel of the mirror object, from the same primary rays: the world hit
  point p, the geometric normal, the shading normal, the reflected direction
  r, the hit point h of the reflected ray, the object it hits and whether it
  is the mirror object itself (``self_hit``), and ``hit_radiance``, the
  value above at h toward p (the one-bounce value).

The normal: Mitsuba's conductor works in the shading frame, whose normal is
the interpolated vertex normal (``si.sh_frame.n``); Mitsuba does not flip it
toward the geometric normal, and the BSDF is one-sided in that frame. So
r = 2 (v . n_s) n_s - v with v = -d toward the viewer and n_s the shading
normal, the direction Mitsuba's integrators continue with.

Limits: ``scalar_rgb`` (no vectorised ray queries) is refused with a
one-line error; scenes with opacity maps (``ray_test`` ignores them) raise
:class:`~texval.errors.Unsupported` (:data:`OPACITY_REASON`): the reflection
technique reports its reflectors ``unsupported`` and the run goes on.

Everything is camera-relative in float32 inside Mitsuba and back in world
float64 in the results.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from texval.reference.mitsuba_kit import from_np, opaque, to_np
from texval.errors import TexvalError, Unsupported
from texval.reference.convert import to_mitsuba_dict
from texval.reference.mitsuba_kit import ObjectIds, pixel_rays, shadow_scene
from texval.reference.transparency import has_opacity, light_target
from texval.reference.variants import mitsuba, versions
from texval.scenes.model import Scene

#: Most surface vertices along one camera path (1: only what the camera sees
#: directly): enough for the bowl's multiple reflections; a path needing more
#: mirror bounces ends black, as in any renderer.
MAX_DEPTH = 64

#: Name of the estimator in the result's metadata.
INTEGRATOR = "texval_mirror_direct"
NOTE = (
    "ideal mirrors followed to the first other surface, there emission plus the direct light of every light "
    "with one exact shadow ray each (Mitsuba's BSDF eval and ray_test; deterministic, no sampling)"
)

#: Why reflections are not measured in a scene with opacity maps (the mirror reference's rays do not pass through them).
OPACITY_REASON = ("reflection maps are not measured in scenes with opacity maps (scene {scene!r} has one): the mirror "
                  "reference's rays do not pass through the cut-out parts")


@dataclass(frozen=True, eq=False)
class MirrorReference:
    """Ground truth for one mirror object.

    Attributes
    ----------
    image : ndarray, shape (H, W, 3), float32
        Linear radiance at the pixel centres (the whole view).
    mirror_mask : ndarray, shape (H, W), bool
        Pixels whose primary ray hits the mirror object first.
    object_id : ndarray, shape (H, W), int32
        Object seen per pixel, -1 for none.
    position : ndarray, shape (H, W, 3), float64
        World hit point p of the primary ray on mirror pixels, NaN elsewhere.
    normal : ndarray, shape (H, W, 3), float32
        Geometric (face) normal on mirror pixels, 0 elsewhere.
    shading_normal : ndarray, shape (H, W, 3), float32
        The interpolated vertex normal the conductor reflects about.
    reflected : ndarray, shape (H, W, 3), float64
        True reflected direction r (unit) on mirror pixels, NaN elsewhere.
    hit : ndarray, shape (H, W, 3), float64
        World hit point h of the reflected ray; NaN where it escapes or off
        the mirror.
    hit_object : ndarray, shape (H, W), int32
        Object the reflected ray hits, -1 for none or off the mirror.
    self_hit : ndarray, shape (H, W), bool
        The reflected ray hits the mirror object itself.
    hit_radiance : ndarray, shape (H, W, 3), float32
        Radiance leaving h toward p, emission plus direct light (the
        one-bounce value; equal to ``image`` wherever the reflected ray hits
        a non-mirror surface), 0 where h is a mirror or there is no h.
    timing_ms : dict
        ``render`` (the image: every bounce, emission, BSDF and shadow rays)
        and ``rays`` (the mirror pixels' reflected rays and their analysis).
    meta : dict
        Versions, variant, ``integrator``, ``note``, ``max_depth``,
        ``lights`` (the indices evaluated), ``mirror``.
    """

    image: np.ndarray
    mirror_mask: np.ndarray
    object_id: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    shading_normal: np.ndarray
    reflected: np.ndarray
    hit: np.ndarray
    hit_object: np.ndarray
    self_hit: np.ndarray
    hit_radiance: np.ndarray
    timing_ms: dict
    meta: dict = field(default_factory=dict)


class _Shader:
    """Emission plus exact direct light at surface interactions (see module docstring).

    ``objects``: the objects rays can hit (default all); shadow rays always
    test the shadow-casting objects.
    """

    def __init__(self, mi, scene: Scene, origin, *, objects=None, sensor: bool = True):
        self.mi = mi
        self.origin = origin
        seen = sorted(range(len(scene.objects)) if objects is None else set(objects))
        self.ms = mi.load_dict(to_mitsuba_dict(mi, scene, origin, objects=seen, lights=True, sensor=sensor))
        self.shadow_scene = shadow_scene(mi, scene, origin, self.ms, seen=seen)
        byid = {e.id(): e for e in self.ms.emitters()}
        self.lights = [(lt, byid[f"light{i}"]) for i, lt in enumerate(scene.lights)]

    def radiance(self, si, active):
        """Radiance (Color3f) leaving each ``si`` toward ``-ray.d``: emission plus every light's direct light."""
        import drjit as dr

        mi = self.mi
        out = si.emitter(self.ms, active).eval(si, active)
        bsdf = si.bsdf()
        ctx = mi.BSDFContext()
        for lt, em in self.lights:
            ds, weight = em.sample_direction(si, mi.Point2f(0.5, 0.5), active)
            lit = active & (ds.pdf > 0)
            f = bsdf.eval(ctx, si, si.to_local(ds.d), lit)  # includes the cosine
            if lt.casts_shadows and self.shadow_scene is not None:
                tgt = light_target(lt, self.origin)
                if tgt is None:
                    sray = si.spawn_ray(opaque(mi, mi.Vector3f, -np.asarray(lt.direction)))
                else:
                    sray = si.spawn_ray_to(opaque(mi, mi.Point3f, tgt))
                lit &= ~self.shadow_scene.ray_test(sray, lit)
            out += dr.select(lit, f * weight, 0.0)
        return out


def _check_variant(mi, scene: Scene) -> None:
    if mi.variant() == "scalar_rgb":
        raise TexvalError("the mirror reference needs the vectorised llvm_ad_rgb variant (install libllvm19)")
    if has_opacity(scene):
        raise Unsupported(OPACITY_REASON.format(scene=scene.name))


def environment_reference(scene: Scene, capture, directions) -> np.ndarray:
    """What an exact environment map captured at ``capture`` holds along each direction.

    The radiance that the first non-mirror surface along the ray from
    ``capture`` sends back toward ``capture``: its emission plus every
    light's direct light with one exact shadow ray (as in
    :func:`render_mirror_reference`, whose shading this is, with mirror
    objects left out of the rays but not of the shadow casters, as a cube-map
    capture draws them). A glossy surface is seen from ``capture``, so this
    is the content of a perfect cube map, not the mirror's true reflection.

    Parameters
    ----------
    scene : Scene
    capture : array_like, shape (3,)
        World capture point.
    directions : array_like, shape (N, 3)
        World directions (need not be unit).

    Returns
    -------
    ndarray, shape (N, 3), float32
        Linear radiance; 0 where a ray hits nothing.
    """
    import drjit as dr

    mi = mitsuba()
    _check_variant(mi, scene)
    origin = scene.camera.position
    seen = [o.index for o in scene.objects if scene.material_of(o).type != "mirror"]
    shader = _Shader(mi, scene, origin, objects=seen, sensor=False)
    d = np.asarray(directions, np.float64).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(np.asarray(capture, np.float64) - origin, d.shape)
    ray = mi.Ray3f(mi.Point3f(*(from_np(mi.Float, o[:, c], np.float32) for c in range(3))),
                   mi.Vector3f(*(from_np(mi.Float, d[:, c], np.float32) for c in range(3))))
    si = shader.ms.ray_intersect(ray)
    le = shader.radiance(si, si.is_valid())
    dr.eval(le)
    return np.ascontiguousarray(to_np(le, np.float32).T)


def render_mirror_reference(scene: Scene, mirror: int, *, max_depth: int = MAX_DEPTH) -> MirrorReference:
    """Exact mirror reference of ``scene`` for mirror object ``mirror`` (see module docstring).

    Parameters
    ----------
    scene : Scene
    mirror : int
        Index of an object with a ``mirror`` material.
    max_depth : int
        Most surface vertices along a camera path (1: only what the camera
        sees directly, shaded; 2: one mirror bounce; ...).

    Returns
    -------
    MirrorReference

    Raises
    ------
    TexvalError
        ``mirror`` is not a mirror object, the variant is ``scalar_rgb``, or
        the scene has opacity maps.
    """
    if not 0 <= mirror < len(scene.objects) or scene.material_of(scene.objects[mirror]).type != "mirror":
        raise TexvalError(f"object {mirror} of scene {scene.name} is not a mirror object")
    if int(max_depth) != max_depth or max_depth < 1:
        raise ValueError(f"max_depth must be an integer >= 1, got {max_depth!r}")
    mi = mitsuba()
    _check_variant(mi, scene)
    import drjit as dr

    cam = scene.camera
    w, h = cam.width, cam.height
    origin = cam.position
    shader = _Shader(mi, scene, origin)
    ms = shader.ms
    ids = ObjectIds(mi, ms)

    t0 = time.perf_counter()
    ray = first_ray = pixel_rays(mi, ms.sensors()[0], w, h)
    si = first = ms.ray_intersect(ray)
    active = si.is_valid()
    image = dr.zeros(mi.Color3f, w * h)
    for depth in range(int(max_depth)):
        is_mirror = active & mi.has_flag(si.bsdf().flags(), mi.BSDFFlags.Delta)
        image += shader.radiance(si, active & ~is_mirror)
        if depth + 1 == max_depth:
            break
        wi = -ray.d
        ns = si.sh_frame.n
        cos = dr.dot(wi, ns)
        active = is_mirror & (cos > 0)  # the conductor is one-sided
        dr.eval(image, active)
        if not dr.any(active):
            break
        ray = si.spawn_ray(dr.normalize(2.0 * cos * ns - wi))
        si = ms.ray_intersect(ray, active)
        active &= si.is_valid()
    dr.eval(image)
    image_np = to_np(image, np.float32).T.reshape(h, w, 3)
    t_render = (time.perf_counter() - t0) * 1e3

    # the mirror pixels' first reflection, for the parallax and self-reflection analysis
    t0 = time.perf_counter()
    si = first
    valid = si.is_valid()
    valid_np = to_np(valid, bool)
    oid = ids(si, valid_np)
    on_mirror = valid_np & (oid == mirror)
    wi_world = -first_ray.d
    ns = si.sh_frame.n
    r = dr.normalize(2.0 * dr.dot(wi_world, ns) * ns - wi_world)
    ray2 = si.spawn_ray(r)
    si2 = ms.ray_intersect(ray2, mi.Bool(on_mirror))
    dr.eval(r, si2)
    valid2 = to_np(si2.is_valid(), bool) & on_mirror
    oid2 = np.where(valid2, ids(si2, valid2), -1).astype(np.int32)
    hit_surface = valid2 & (_material_types(scene)[np.maximum(oid2, 0)] != "mirror")
    le = shader.radiance(si2, mi.Bool(hit_surface))
    dr.eval(le)
    le_np = to_np(le, np.float32).T
    le_np[~hit_surface] = 0.0

    p = to_np(si.p, np.float64).T + origin
    n = to_np(si.n, np.float32).T
    nsh = to_np(ns, np.float32).T
    rr = to_np(r, np.float64).T
    hp = to_np(si2.p, np.float64).T + origin
    p[~on_mirror] = np.nan
    n[~on_mirror] = 0.0
    nsh[~on_mirror] = 0.0
    rr[~on_mirror] = np.nan
    hp[~valid2] = np.nan
    t_rays = (time.perf_counter() - t0) * 1e3

    def img(a, c=3):
        return a.reshape(h, w, c) if c else a.reshape(h, w)

    return MirrorReference(
        image=np.ascontiguousarray(image_np),
        mirror_mask=img(on_mirror, 0),
        object_id=img(oid, 0),
        position=img(p),
        normal=img(n),
        shading_normal=img(nsh),
        reflected=img(rr),
        hit=img(hp),
        hit_object=img(oid2, 0),
        self_hit=img(valid2 & (oid2 == mirror), 0),
        hit_radiance=img(le_np),
        timing_ms={"render": t_render, "rays": t_rays},
        meta={
            **versions(), "integrator": INTEGRATOR, "note": NOTE, "max_depth": int(max_depth),
            "lights": list(range(len(scene.lights))), "mirror": int(mirror),
        },
    )


def _material_types(scene: Scene) -> np.ndarray:
    """Material type per object index, as a numpy array of str."""
    return np.array([scene.material_of(o).type for o in scene.objects])
