"""Mitsuba ground truth for ideal mirrors: the exact image and the reflected rays.

:func:`render_mirror_reference` gives, for one mirror object of a scene:

* the radiance image at the pixel centres, rendered by Mitsuba's ``path``
  integrator with one pixel-centre sample (``stratified``, one sample, no
  jitter, box filter: see :func:`texval.reference.convert.sensor_dict`). In a
  scene of emissive surfaces and ideal mirrors only, that estimate is exact
  and deterministic: the primary ray hits a surface; an emitter adds its
  emission (MIS weight 1: the ray came from the camera or from a delta
  BSDF); a mirror (``conductor`` with ``material="none"``, reflectance 1) is
  a Dirac BSDF, so the path is continued along the one reflected direction
  with weight 1 and no emitter sampling; an emissive surface's BSDF is a
  black ``diffuse``, which ends the path with weight 0. Russian roulette,
  the only other random decision, is switched off (``rr_depth`` above
  ``max_depth``). Rendering with two different seeds gives the same image
  bit for bit (``tests/test_reflections.py``). Diffuse surfaces lit by the
  emissive ones would make it a Monte-Carlo estimate: the reflection scenes
  have none;
* per pixel of the mirror object, from the same primary rays
  (:func:`texval.reference.render._pixel_rays`): the world hit point p, the
  geometric normal, the shading normal, the reflected direction r, the hit
  point h of the reflected ray and whether that ray hits the mirror object
  itself (``self_hit``).

The normal: Mitsuba's conductor works in the shading frame, whose normal is
the interpolated vertex normal (``si.sh_frame.n``); Mitsuba does not flip it
toward the geometric normal, and the BSDF is one-sided in that frame
(black when ``cos_theta(wi) <= 0``). So r = 2 (v . n_s) n_s - v with v = -d
toward the viewer and n_s the shading normal: the direction the path
integrator continues with. The reflected ray starts at ``si.spawn_ray(r)``
(Mitsuba's own offset), as the integrator's does.

Everything is camera-relative in float32 inside Mitsuba and back in world
float64 in the results.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from texval.errors import TexvalError
from texval.reference.convert import to_mitsuba_dict
from texval.reference.render import _pixel_rays
from texval.reference.variants import mitsuba, versions
from texval.scenes.model import Scene

#: Path depth of the mirror reference: enough for the bowl's multiple
#: reflections (a ray needing more bounces ends black, as in any renderer).
MAX_DEPTH = 64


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
        Emitted radiance at h toward p (the one-bounce value; equal to
        ``image`` wherever the reflected ray hits an emitter).
    timing_ms : dict
        ``render`` (the path-traced image) and ``rays`` (primary and
        reflected rays with their analysis).
    meta : dict
        Versions, variant, integrator settings.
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


def mirror_integrator(max_depth: int = MAX_DEPTH) -> dict:
    """The deterministic ``path`` integrator of the mirror reference (no Russian roulette)."""
    return {"type": "path", "max_depth": int(max_depth), "rr_depth": int(max_depth) + 1, "hide_emitters": False}


def _object_ids(mi, ms, shape_ptr, valid_np):
    import drjit as dr

    shapes = ms.shapes()
    reg = np.array(dr.reinterpret_array(mi.UInt32, ms.shapes_dr()), dtype=np.int64)
    lut = np.full(int(reg.max()) + 2, -1, dtype=np.int32)
    for r, s in zip(reg, shapes):
        lut[r] = int(s.id()[3:])
    sid = np.array(dr.reinterpret_array(mi.UInt32, shape_ptr), dtype=np.int64)
    return np.where(valid_np, lut[np.clip(sid, 0, len(lut) - 1)], -1).astype(np.int32)


def render_mirror_reference(scene: Scene, mirror: int, *, max_depth: int = MAX_DEPTH, seed: int = 0) -> MirrorReference:
    """Exact mirror reference of ``scene`` for mirror object ``mirror`` (see module docstring).

    Parameters
    ----------
    scene : Scene
    mirror : int
        Index of an object with a ``mirror`` material.
    max_depth : int
        Path depth (1: only what the camera sees directly).
    seed : int
        Sampler seed; the result does not depend on it (tests check).

    Returns
    -------
    MirrorReference
    """
    if not 0 <= mirror < len(scene.objects) or scene.material_of(scene.objects[mirror]).type != "mirror":
        raise TexvalError(f"object {mirror} of scene {scene.name} is not a mirror object")
    mi = mitsuba()
    if mi.variant() == "scalar_rgb":
        raise TexvalError("the mirror reference needs the vectorised llvm_ad_rgb variant (install libllvm19)")
    import drjit as dr

    cam = scene.camera
    w, h = cam.width, cam.height
    origin = cam.position
    ms = mi.load_dict(to_mitsuba_dict(mi, scene, origin, integrator=mirror_integrator(max_depth)))

    t0 = time.perf_counter()
    image = np.array(mi.render(ms, spp=1, seed=seed), dtype=np.float32)[..., :3]
    t_render = (time.perf_counter() - t0) * 1e3

    t0 = time.perf_counter()
    ray = _pixel_rays(mi, ms.sensors()[0], w, h)
    si = ms.ray_intersect(ray)
    valid = si.is_valid()
    dr.eval(ray, si, valid)  # one kernel; later conversions read the results, not recompute them
    valid_np = np.array(valid, dtype=bool)
    oid = _object_ids(mi, ms, si.shape, valid_np)
    on_mirror = valid_np & (oid == mirror)
    # reflect -d about the shading normal, as the conductor does
    wi_world = -ray.d
    ns = si.sh_frame.n
    r = dr.normalize(2.0 * dr.dot(wi_world, ns) * ns - wi_world)
    ray2 = si.spawn_ray(r)
    active = mi.Bool(on_mirror)
    si2 = ms.ray_intersect(ray2, active)
    dr.eval(r, si2)
    valid2 = np.array(si2.is_valid(), dtype=bool) & on_mirror
    oid2 = np.where(valid2, _object_ids(mi, ms, si2.shape, valid2), -1).astype(np.int32)
    emitter = si2.emitter(ms, si2.is_valid())
    le = emitter.eval(si2, si2.is_valid())
    dr.eval(le)
    le_np = np.array(le, dtype=np.float32).T
    le_np[~valid2] = 0.0

    p = np.array(si.p, dtype=np.float64).T + origin
    n = np.array(si.n, dtype=np.float32).T
    nsh = np.array(ns, dtype=np.float32).T
    rr = np.array(r, dtype=np.float64).T
    hp = np.array(si2.p, dtype=np.float64).T + origin
    p[~on_mirror] = np.nan
    n[~on_mirror] = 0.0
    nsh[~on_mirror] = 0.0
    rr[~on_mirror] = np.nan
    hp[~valid2] = np.nan
    t_rays = (time.perf_counter() - t0) * 1e3

    def img(a, c=3):
        return a.reshape(h, w, c) if c else a.reshape(h, w)

    return MirrorReference(
        image=np.ascontiguousarray(image),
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
        meta={**versions(), "integrator": mirror_integrator(max_depth), "spp": 1, "mirror": int(mirror)},
    )
