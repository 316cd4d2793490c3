"""Exact visibility through opacity (alpha) maps, ``llvm_ad_rgb`` only.

Mitsuba's ``ray_test`` knows nothing of opacity: a cut-out fence is a solid
wall to it. texval therefore walks rays through the layers of the scene
itself, with Mitsuba's own ``mask`` BSDF (:func:`texval.reference.convert.bsdf_dict`
wraps every material with ``opacity`` in one) telling how transparent each
hit is: ``si.bsdf().eval_null_transmission(si)`` is ``1 - opacity`` for a
mask (the opacity texture sampled bilinearly at the hit's uv, exactly as the
reference's shading sees it) and 0 for every ordinary BSDF.

Definitions
-----------
Visible surface (primary rays)
    The visible surface at a pixel centre is the first hit along the camera
    ray whose opacity is at least 0.5 (null transmission <= 0.5): the first
    surface that contributes at least half of the radiance reaching that
    point of the film, the rest coming from behind it. Hits with opacity
    < 0.5 are passed (the ray is re-spawned past the hit along the same
    direction, with Mitsuba's offset). At most :data:`MAX_LAYERS` hits are
    examined; if all of them are mostly transparent the last one is taken
    as the visible surface.
Shadow transmittance (shadow rays)
    ``T = prod_k (1 - opacity_k)`` over the shadow-casting surfaces hit
    between the receiver and the light (first channel of
    ``eval_null_transmission``): the ray continues past each hit until it
    hits nothing, T reaches 0 (an opaque hit) or :data:`MAX_LAYERS` hits
    were taken (then T is what was accumulated). Rays toward spot and point
    lights stop at the light (``spawn_ray_to`` semantics: ``maxt`` just
    short of the light, recomputed from each hit); rays toward directional
    lights are unbounded. ``V* = T`` in [0, 1].
Cut-out shadowed
    The shadow ray hit at least one caster whose material has an opacity
    map, whatever the opacity there: the receivers behind cut-out casters.

Everything is vectorised: each iteration traces only the rays still active
(numpy compaction, the rays rebuilt as ``mi.Ray3f`` from numpy arrays).
The reference's V* pass walks the same rules in Dr.Jit's symbolic loops
instead (:mod:`texval.reference.masked_visibility`,
:mod:`texval.reference.dr_rays`).
Coordinates are camera-relative as everywhere (:mod:`texval.conventions`).
"""

from __future__ import annotations

import numpy as np

from texval.reference.mitsuba_kit import opaque, to_np
from texval.reference.mitsuba_kit import ObjectIds  # noqa: F401 (re-exported: the one shape-id table)
from texval.scenes.model import Scene

#: Most surface hits examined along one primary or shadow ray.
MAX_LAYERS = 16

#: Opacity threshold of the visible surface (null transmission <= this).
VISIBLE_TRANSMISSION = 0.5


def has_opacity(scene: Scene) -> bool:
    """Whether any object's material has an opacity map.

    Parameters
    ----------
    scene : Scene

    Returns
    -------
    bool
    """
    return any(scene.material_of(o).opacity is not None for o in scene.objects)


# -- helpers ------------------------------------------------------------------
def _np3(v) -> np.ndarray:
    """A Mitsuba 3-vector array as numpy (N, 3) float32."""
    return np.ascontiguousarray(to_np(v, np.float32).T)


def _ray(mi, o: np.ndarray, d: np.ndarray, maxt: np.ndarray):
    import drjit as dr

    from texval.reference.mitsuba_kit import from_np

    o, d = np.asarray(o), np.asarray(d)
    return mi.Ray3f(
        mi.Point3f(*(from_np(mi.Float, o[:, c], np.float32) for c in range(3))),
        mi.Vector3f(*(from_np(mi.Float, d[:, c], np.float32) for c in range(3))),
        from_np(mi.Float, maxt, np.float32),
        mi.Float(0.0),
        dr.zeros(mi.Color0f),
    )


def make_ray(mi, o: np.ndarray, d: np.ndarray, maxt: np.ndarray):
    """A ``mi.Ray3f`` from numpy origins (N, 3), unit directions (N, 3) and ``maxt`` (N,), camera-relative."""
    return _ray(mi, o, d, maxt)


def rays_numpy(ray):
    """``(o, d, maxt)`` of a ``mi.Ray3f`` as numpy: (N, 3), (N, 3), (N,) float32.

    A direction or ``maxt`` of width 1 (a directional light's ``spawn_ray`` keeps its constant direction
    unbroadcast) is repeated to the origins' N.
    """
    import drjit as dr

    dr.eval(ray.o, ray.d, ray.maxt)  # one kernel (rays spawned from hits would trace those hits once per array read)
    o = _np3(ray.o)
    d = np.ascontiguousarray(np.broadcast_to(_np3(ray.d), o.shape))
    maxt = np.broadcast_to(to_np(ray.maxt, np.float32), (len(o),)).copy()
    return o, d, maxt


def light_target(light, origin):
    """Camera-relative light position (3,) float32, or None for a directional light."""
    if light.type == "directional":
        return None
    return (np.asarray(light.position, np.float64) - np.asarray(origin, np.float64)).astype(np.float32)


def shadow_rays(mi, it, light, origin):
    """Initial shadow rays from interactions ``it`` toward ``light`` (Mitsuba's offset).

    Parameters
    ----------
    it : mitsuba.SurfaceInteraction3f or Interaction3f, width N
        Receiver points (camera-relative) with normals.
    light : Light
    origin : ndarray, shape (3,)

    Returns
    -------
    o, d, maxt : ndarray, (N, 3), (N, 3), (N,) float32
    """
    return rays_numpy(spawned_shadow_ray(mi, it, light, origin))


def spawned_shadow_ray(mi, it, light, origin):
    """The ``mi.Ray3f`` of :func:`shadow_rays`, not yet evaluated (to be evaluated with other outputs in one kernel)."""
    tgt = light_target(light, origin)
    if tgt is None:
        return it.spawn_ray(opaque(mi, mi.Vector3f, -np.asarray(light.direction)))
    return it.spawn_ray_to(opaque(mi, mi.Point3f, tgt))


# -- the loops ----------------------------------------------------------------
def _loop_flags(mi):
    # position, geometric normal and uv are all a mask's null transmission
    # and Mitsuba's ray offset need
    return mi.RayFlags.Minimal | mi.RayFlags.UV


def primary_surface(mi, ms, o, d, maxt, *, rng=None, emission=None, max_layers: int = MAX_LAYERS):
    """The ray segment that finds each pixel's visible surface.

    Parameters
    ----------
    mi : module
    ms : mitsuba.Scene
        Scene with real BSDFs (masks where materials have opacity).
    o, d : ndarray, shape (N, 3), float32
        Camera-relative ray origins and unit directions.
    maxt : ndarray, shape (N,), float32
    rng : numpy.random.Generator, optional
        None: the deterministic rule of the module docstring (pass hits with
        null transmission t > 0.5). Given: pass a hit with probability t
        (stochastic continuation, unbiased for the mask's blend).
    emission : ndarray, shape (N, 3), float64, optional
        If given, the radiance of the area emitters hit (front side,
        ``si.emitter(ms).eval``) is added into it at every hit visited.
    max_layers : int

    Returns
    -------
    o, d, maxt : ndarray
        The last ray traced for each pixel; intersecting it again gives the
        visible surface (or no hit).
    trans : ndarray, shape (N,), float32
        Null transmission t of the surface found (0 where none); with
        ``rng`` the caller divides the BSDF by ``1 - t``.
    """
    import drjit as dr

    o = to_np(o, np.float32)
    d = to_np(d, np.float32)
    maxt = to_np(maxt, np.float32)
    n = len(o)
    fo, fd, fmaxt = o.copy(), d.copy(), maxt.copy()
    trans = np.zeros(n, dtype=np.float32)
    idx = np.arange(n)
    co, cd, cm = o, d, maxt
    flags = _loop_flags(mi)
    for layer in range(max_layers):
        ray = _ray(mi, co, cd, cm)
        si = ms.ray_intersect(ray, flags, False)
        valid_dr = si.is_valid()
        t_dr = dr.select(valid_dr, si.bsdf().eval_null_transmission(si, valid_dr)[0], 0.0)
        nray = si.spawn_ray(ray.d)
        outs = [valid_dr, t_dr, nray.o, si.t]
        if emission is not None:
            outs.append(si.emitter(ms).eval(si, valid_dr))
        dr.eval(*outs)
        valid = to_np(valid_dr, bool)
        t = np.nan_to_num(to_np(t_dr, np.float32))
        if emission is not None:
            emission[idx] += np.nan_to_num(to_np(outs[-1], np.float64).T)
        fo[idx], fd[idx], fmaxt[idx], trans[idx] = co, cd, cm, t
        if rng is None:
            cont = valid & (t > VISIBLE_TRANSMISSION)
        else:
            cont = valid & (rng.random(len(t)) < t)
        if layer == max_layers - 1 or not cont.any():
            break
        no = _np3(nray.o)[cont]
        tt = to_np(si.t, np.float32)[cont]
        idx, co, cd = idx[cont], no, cd[cont]
        cm = np.maximum(cm[cont] - tt, 0.0).astype(np.float32)
    return fo, fd, fmaxt, trans


def transmittance(mi, shadow_scene, o, d, maxt, target, *, opacity_objects=None, ids=None,
                  max_layers: int = MAX_LAYERS):
    """Shadow transmittance ``T`` along rays, through opacity maps.

    Parameters
    ----------
    mi : module
    shadow_scene : mitsuba.Scene
        The shadow casters, with real BSDFs.
    o, d : ndarray, shape (N, 3), float32
        Camera-relative origins and unit directions (from :func:`shadow_rays`).
    maxt : ndarray, shape (N,), float32
    target : ndarray, shape (3,) or None
        Camera-relative light position (rays re-spawned toward it stop
        there), None for a directional light.
    opacity_objects : set of int, optional
        Object indices whose material has an opacity map (for ``cutout``).
    ids : ObjectIds, optional
        :class:`ObjectIds` of ``shadow_scene`` (needed with ``opacity_objects``).
    max_layers : int

    Returns
    -------
    T : ndarray, shape (N,), float32
        In [0, 1]; 1 where the ray hits nothing.
    cutout : ndarray, shape (N,), bool
        The ray hit at least one object of ``opacity_objects``.
    """
    import drjit as dr

    n = len(o)
    T = np.ones(n, dtype=np.float32)
    cut = np.zeros(n, dtype=bool)
    idx = np.arange(n)
    co, cd, cm = np.asarray(o, np.float32), np.asarray(d, np.float32), np.asarray(maxt, np.float32)
    tgt = None if target is None else opaque(mi, mi.Point3f, target)
    opq = sorted(opacity_objects or ())
    flags = _loop_flags(mi)
    for layer in range(max_layers):
        if len(idx) == 0:
            break
        ray = _ray(mi, co, cd, cm)
        si = shadow_scene.ray_intersect(ray, flags, False)
        valid_dr = si.is_valid()
        t_dr = dr.select(valid_dr, si.bsdf().eval_null_transmission(si, valid_dr)[0], 0.0)
        nray = si.spawn_ray(ray.d) if tgt is None else si.spawn_ray_to(tgt)
        outs = [valid_dr, t_dr, nray.o, nray.d, nray.maxt]
        if opq:
            sid = ids.raw(si)
            outs.append(sid)
        dr.eval(*outs)
        valid = to_np(valid_dr, bool)
        t = np.nan_to_num(to_np(t_dr, np.float32))
        hit = idx[valid]
        T[hit] *= t[valid]
        if opq:
            oid = ids.lookup(to_np(sid), valid)
            cut[idx[np.isin(oid, opq)]] = True
        cont = valid & (t > 0.0)
        if layer == max_layers - 1 or not cont.any():
            break
        no, nd, nm = rays_numpy(nray)
        idx, co, cd, cm = idx[cont], no[cont], nd[cont], nm[cont]
    return np.clip(T, 0.0, 1.0), cut


def opacity_objects(scene: Scene) -> set:
    """Indices of the objects whose material has an opacity map."""
    return {o.index for o in scene.objects if scene.material_of(o).opacity is not None}
