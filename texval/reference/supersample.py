"""Sub-pixel reference visibility V*_ss and the depth complexity along shadow rays.

Both grade filtered shadow maps (results contract, Additions: ``edge_mae``,
``light_bleeding_*``); :func:`texval.reference.render.render_reference`
adds them to each light's ``extra``.

V*_ss (``extra["visibility_ss"]``, float32 (H, W))
    The visibility averaged over a K x K grid of sub-pixel samples on the
    receiver (``supersample=K``). Sample (a, b) of pixel (i, j) is the
    primary ray through the film point ``((i + (a + 0.5) / K) / W,
    (j + (b + 0.5) / H) / K)``, the stratified grid's centres. The renderer
    obtains them by rendering the same exact visibility (primary ray, then
    the hit's own shadow ray, ``ray_test`` or the transmittance through
    opacity maps) for a camera of K W x K H pixels with the same field of
    view: its pixel centres are exactly those sub-pixel points. No random
    numbers are involved, so V*_ss is noise-free apart from the grid itself
    (a straight edge crossing a pixel is resolved to 1 / K of a pixel).

    Which sub-samples count: only those that hit the *same object* as the
    pixel centre and are receivers of the light there (a diffuse or glossy
    surface facing the light, inside a spot's cone: the contract's receiver
    rule applied per sample). V*_ss is their mean. Sub-samples on another
    object (at a silhouette), on a non-receiver (an emissive or mirror
    surface, a face turned away from the light) or on nothing are left out:
    they measure the pixel's coverage (antialiasing), not the shadow on the
    receiver that the rasterizer shades at the pixel centre. Where no
    sub-sample counts, V*_ss is NaN. ``extra["visibility_ss_weight"]`` is
    the share of the K*K sub-samples that counted (0 to 1).

Caster count (``extra["caster_count"]``, int8 (H, W))
    The number of distinct shadow-casting objects that the pixel-centre
    shadow ray passes between the receiver and the light (for spot and point
    lights it stops at the light; a directional light's ray is unbounded):
    the depth complexity along the light ray, 0, 1, 2, ... The ray is
    continued past each hit (Mitsuba's offset) for at most
    :data:`MAX_CASTER_HITS` hits, so a closed box counts once though its
    surface is hit twice. Opacity is ignored here (every hit of a caster
    counts). ``llvm_ad_rgb`` only (the ``scalar_rgb`` fallback has no
    vectorised ray queries): without it the key is absent.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: Default K of the K x K sub-pixel grid (``--reference-supersample``).
DEFAULT_SUPERSAMPLE = 4
#: Largest K accepted (memory grows with K^2: the reference holds
#: K^2 W H surface points at once).
MAX_SUPERSAMPLE = 8
#: Hits examined along one shadow ray when counting casters.
MAX_CASTER_HITS = 32


def check_supersample(k) -> int:
    """``k`` as an int in 0..MAX_SUPERSAMPLE (0 or 1: no sub-pixel grid beyond the centre); ValueError otherwise."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= int(k) <= MAX_SUPERSAMPLE:
        raise ValueError(f"supersample must be an integer in 0..{MAX_SUPERSAMPLE}, got {k!r}")
    return int(k)


def supersampled_scene(scene, k: int):
    """``scene`` with a camera of ``k`` times the resolution (same pose and field of view).

    Its pixel (I, J) centre is the sub-pixel point (a, b) = (I mod k, J mod k)
    of pixel (I // k, J // k) of ``scene`` (see the module docstring).
    """
    cam = scene.camera
    return dataclasses.replace(scene, camera=dataclasses.replace(cam, resolution=(cam.width * k, cam.height * k)))


def block_visibility(vis_hi: np.ndarray, receivers_hi: np.ndarray, object_hi: np.ndarray, object_centre: np.ndarray, k: int):
    """V*_ss and its weight from the sub-pixel samples (the counting rule of the module docstring).

    Parameters
    ----------
    vis_hi : ndarray, shape (k H, k W)
        Exact visibility of each sub-sample in [0, 1].
    receivers_hi : ndarray, shape (k H, k W), bool
        Whether each sub-sample is a receiver of the light.
    object_hi : ndarray, shape (k H, k W), int
        Object index seen by each sub-sample (-1: nothing).
    object_centre : ndarray, shape (H, W), int
        Object index seen at each pixel centre.
    k : int

    Returns
    -------
    v_ss : ndarray, shape (H, W), float32
        Mean visibility of the counted sub-samples; NaN where none counts.
    weight : ndarray, shape (H, W), float32
        Share of the k*k sub-samples counted.
    """
    h, w = object_centre.shape
    if vis_hi.shape != (k * h, k * w) or receivers_hi.shape != vis_hi.shape or object_hi.shape != vis_hi.shape:
        raise ValueError(f"sub-sample images must have shape {(k * h, k * w)}, got {vis_hi.shape}, {receivers_hi.shape}, {object_hi.shape}")

    def blocks(a):
        return a.reshape(h, k, w, k)

    same = blocks(object_hi) == object_centre[:, None, :, None]
    use = blocks(receivers_hi.astype(bool)) & same & (object_centre[:, None, :, None] >= 0)
    n = use.sum(axis=(1, 3))
    s = np.where(use, blocks(vis_hi.astype(np.float64)), 0.0).sum(axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(n > 0, s / np.maximum(n, 1), np.nan)
    return v.astype(np.float32), (n / float(k * k)).astype(np.float32)


def caster_counts(mi, scene, lights, origin, pixel_rays) -> dict:
    """Distinct casters along each pixel-centre shadow ray, per light (``llvm_ad_rgb``).

    Parameters
    ----------
    mi : module
        Mitsuba with ``llvm_ad_rgb`` set.
    scene : Scene
    lights : list of int
    origin : ndarray, shape (3,)
        Camera-relative origin (the camera position), float64.
    pixel_rays : callable
        ``pixel_rays(mi, sensor, w, h) -> mi.Ray3f`` through the pixel centres.

    Returns
    -------
    dict of int -> ndarray, shape (H, W), int8
        0 where nothing is seen, where no caster is hit, or for a scene
        without casters (see the module docstring).
    """
    import drjit as dr

    from texval.reference.mitsuba_kit import built_scene, camera_sensor
    from texval.reference.transparency import ObjectIds, light_target, make_ray, primary_surface, rays_numpy, shadow_rays

    cam = scene.camera
    w, h = cam.width, cam.height
    casters = [o.index for o in scene.objects if o.casts_shadows]
    out = {i: np.zeros((h, w), np.int8) for i in lights}
    if not casters or not lights:
        return out
    opacity = any(scene.material_of(o).opacity is not None for o in scene.objects)
    ms = built_scene(mi, scene, origin)
    shadow_scene = ms if len(casters) == len(scene.objects) else built_scene(mi, scene, origin, objects=casters)
    ids = ObjectIds(mi, shadow_scene)
    ray = pixel_rays(mi, camera_sensor(mi, scene, origin), w, h)
    if opacity:
        # the same visible surface as the reference's V* (first hit with opacity >= 0.5)
        fo, fd, fm, _ = primary_surface(mi, ms, *rays_numpy(ray))
        ray = make_ray(mi, fo, fd, fm)
    si = ms.ray_intersect(ray)
    valid = np.array(si.is_valid(), dtype=bool)
    sel = np.flatnonzero(valid)
    for i in lights:
        lt = scene.lights[i]
        tgt = light_target(lt, origin)
        tgt_mi = None if tgt is None else mi.Point3f(*[float(x) for x in tgt])
        so, sd, sm = shadow_rays(mi, si, lt, origin)
        n_all = len(valid)
        # a directional light's direction (and maxt) come back as one value
        so, sd = (np.broadcast_to(a, (n_all, 3)) for a in (so, sd))
        sm = np.broadcast_to(sm, (n_all,))
        idx = sel
        co, cd, cm = so[sel], sd[sel], sm[sel]
        hits = np.full((len(sel), MAX_CASTER_HITS), -1, np.int32)
        pos = np.arange(len(sel))
        for layer in range(MAX_CASTER_HITS):
            if len(pos) == 0:
                break
            r = make_ray(mi, co, cd, cm)
            s2 = shadow_scene.ray_intersect(r)
            v_dr = s2.is_valid()
            nray = s2.spawn_ray(r.d) if tgt_mi is None else s2.spawn_ray_to(tgt_mi)
            sid = ids.raw(s2)
            dr.eval(v_dr, nray.o, nray.d, nray.maxt, sid)
            v = np.array(v_dr, dtype=bool)
            hits[pos[v], layer] = ids.lookup(np.array(sid), v)[v]
            if not v.any():
                break
            no, nd, nm = rays_numpy(nray)
            pos, co, cd, cm = pos[v], no[v], nd[v], nm[v]
        # distinct non-negative ids per row: -1 (no hit) sorts first
        srt = np.sort(hits, axis=1)
        distinct = (srt[:, 0] >= 0).astype(np.int32) + np.count_nonzero((srt[:, 1:] != srt[:, :-1]) & (srt[:, 1:] >= 0), axis=1)
        flat = np.zeros(w * h, np.int32)
        flat[idx] = distinct
        out[i] = np.clip(flat, 0, 127).astype(np.int8).reshape(h, w)
    return out
