"""V* and the primary coverage of scenes with opacity maps, walked in Dr.Jit (``llvm_ad_rgb``).

The rules are :mod:`texval.reference.transparency`'s (the visible surface,
the shadow transmittance ``T``, cut-out shadowed); the walks are
:mod:`texval.reference.dr_rays`'s symbolic loops, so the visible surfaces
and every light's transmittance are one kernel, with no numpy round trip a
layer. :func:`texval.reference.render.render_reference` calls
:func:`llvm_visibility_transparent` for every scene with opacity maps.
"""

from __future__ import annotations

import time

import numpy as np

from texval.reference.mitsuba_kit import ObjectIds, opaque, to_np
from texval.reference.transparency import light_target, opacity_objects
from texval.scenes.model import Scene


def llvm_visibility_transparent(mi, scene: Scene, lights, origin, pixel_rays, *, index=None):
    """Primary coverage and V* through opacity maps (the ``_llvm_visibility`` contract).

    Parameters
    ----------
    mi : module
        Mitsuba, ``llvm_ad_rgb``.
    scene : Scene
    lights : list of int
    origin : ndarray, shape (3,)
        Camera-relative origin (camera position), float64.
    pixel_rays : callable
        ``pixel_rays(mi, sensor, w, h, index) -> mi.Ray3f`` through the pixel centres.
    index : ndarray of int, optional
        Flat pixel indices to trace (default all); the arrays returned then
        have shape (N, ...) instead of (H, W, ...).

    Returns
    -------
    geo : tuple
        ``(position (H, W, 3) float64 world, NaN where nothing is seen;
        normal (H, W, 3) float32 geometric; object_id (H, W) int32)``.
    vis : dict of int -> ndarray (H, W) float32
        V* = T in [0, 1] per light, 0 where no surface is seen.
    t_ms : float
        Wall time in milliseconds.
    extra : dict of int -> dict
        Per light ``{"cutout_shadowed": ndarray (H, W) bool}``.
    """
    import drjit as dr

    from texval.reference.dr_rays import first_surface, transmittance_and_cut
    from texval.reference.mitsuba_kit import built_scene, camera_sensor
    from texval.reference.mitsuba_kit import shadow_scene as caster_scene

    t0 = time.perf_counter()
    cam = scene.camera
    w, h = cam.width, cam.height
    n_px = w * h if index is None else len(index)
    shape = (h, w) if index is None else (n_px,)
    ms = built_scene(mi, scene, origin)
    shadow_scene = caster_scene(mi, scene, origin, ms)
    # the layer walks stay in Dr.Jit (symbolic loops): one kernel for the
    # visible surfaces and every light's transmittance, no numpy round trip per layer
    si, _ = first_surface(mi, ms, pixel_rays(mi, camera_sensor(mi, scene, origin), w, h, index), opacity=True)
    valid_dr = si.is_valid()
    ids = ObjectIds(mi, ms)
    sid = ids.raw(si)
    opq = opacity_objects(scene)
    shadow = {}
    if shadow_scene is not None:
        cut_lut = _cut_lut(mi, shadow_scene, opq)
        for i in lights:
            lt = scene.lights[i]
            if not lt.casts_shadows:
                continue
            kw = ({"direction": opaque(mi, mi.Vector3f, -np.asarray(lt.direction))} if lt.type == "directional"
                  else {"target": opaque(mi, mi.Point3f, light_target(lt, origin))})
            shadow[i] = transmittance_and_cut(mi, shadow_scene, si, valid_dr, cut_lut, **kw)
    dr.eval(valid_dr, sid, si.p, si.n, *[a for r in shadow.values() for a in r])
    valid = to_np(valid_dr, bool)
    object_id = ids.lookup(to_np(sid), valid)
    p = to_np(si.p, np.float64).T
    nrm = to_np(si.n, np.float32).T.copy()
    vis, extra = {}, {}
    for i in lights:
        if i in shadow:
            T = to_np(shadow[i][0], np.float32).copy()
            cut = to_np(shadow[i][1], bool).copy()
        else:  # no shadow rays toward a light that casts none: V* = 1
            T = valid.astype(np.float32)
            cut = np.zeros(n_px, dtype=bool)
        vis[i] = T.reshape(shape)
        extra[i] = {"cutout_shadowed": cut.reshape(shape)}
    position = p + origin
    position[~valid] = np.nan
    nrm[~valid] = 0.0
    t = (time.perf_counter() - t0) * 1e3
    return (position.reshape(*shape, 3), nrm.reshape(*shape, 3), object_id.reshape(shape)), vis, t, extra


def _cut_lut(mi, shadow_scene, objects: set):
    """A ``mi.Bool`` over ``shadow_scene``'s shape registry ids: True for the shapes of ``objects``."""
    import drjit as dr

    reg = to_np(dr.reinterpret_array(mi.UInt32, shadow_scene.shapes_dr()), np.int64)
    lut = np.zeros(int(reg.max()) + 2, dtype=bool)
    for r, s in zip(reg, shadow_scene.shapes()):
        lut[r] = int(s.id()[3:]) in objects
    return mi.Bool(lut)
