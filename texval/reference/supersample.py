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
    view: its pixel centres are exactly those sub-pixel points
    (:func:`traced_blocks` traces them and counts each pixel's K*K lanes
    in Dr.Jit, so only two numbers a pixel come back). No random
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

Adaptive V*_ss (:func:`adaptive_pixels`, the default of ``render_reference``)
    The K x K grid is traced only for the pixels whose V*_ss can differ
    from V*: a non-uniform 3 x 3 neighbourhood, a caster's grown bounding
    box met by the centre's shadow ray (casters thinner than a pixel), an
    object's grown box met by the camera ray (objects thinner than a
    pixel), the image border, and a margin of :data:`ADAPTIVE_MARGIN`
    pixels. The sub-samples of those pixels are the same rays as in the
    full grid (:func:`subsample_index`, ``pixel_rays(..., index)``), so
    their V*_ss is the full grid's; the others get V*_ss = V*.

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
import itertools

import numpy as np

from texval.reference.mitsuba_kit import to_np
from texval.scenes.geometry import vertex_extremes

#: Default K of the K x K sub-pixel grid (``--reference-supersample``).
DEFAULT_SUPERSAMPLE = 4
#: Largest K accepted (memory grows with K^2: the reference holds
#: K^2 W H surface points at once).
MAX_SUPERSAMPLE = 8
#: Hits examined along one shadow ray when counting casters.
MAX_CASTER_HITS = 32
#: Scenes of at most this many objects count casters in one kernel (the objects hit are a 64-bit mask's bits);
#: larger scenes walk the shadow rays from numpy.
MASK_OBJECTS = 64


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

    from texval.reference.mitsuba_kit import built_scene, camera_sensor, opaque
    from texval.reference.transparency import ObjectIds, light_target, make_ray, primary_surface, rays_numpy, spawned_shadow_ray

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
    if len(scene.objects) <= MASK_OBJECTS:
        return _caster_counts_in_kernel(mi, scene, lights, origin, pixel_rays, ms, shadow_scene, ids, opacity)
    ray = pixel_rays(mi, camera_sensor(mi, scene, origin), w, h)
    if opacity:
        # the same visible surface as the reference's V* (first hit with opacity >= 0.5)
        fo, fd, fm, _ = primary_surface(mi, ms, *rays_numpy(ray))
        ray = make_ray(mi, fo, fd, fm)
    si = ms.ray_intersect(ray)
    valid_dr = si.is_valid()
    first = {i: spawned_shadow_ray(mi, si, scene.lights[i], origin) for i in lights}
    dr.eval(valid_dr, *[a for r in first.values() for a in (r.o, r.d, r.maxt)])  # one kernel: the hits traced once
    valid = to_np(valid_dr, bool)
    sel = np.flatnonzero(valid)
    for i in lights:
        lt = scene.lights[i]
        tgt = light_target(lt, origin)
        tgt_mi = None if tgt is None else opaque(mi, mi.Point3f, tgt)
        so, sd, sm = rays_numpy(first[i])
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
            v = to_np(v_dr, bool)
            hits[pos[v], layer] = ids.lookup(to_np(sid), v)[v]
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


def _caster_counts_in_kernel(mi, scene, lights, origin, pixel_rays, ms, shadow_scene, ids, opacity) -> dict:
    """:func:`caster_counts` in one Dr.Jit kernel a light, for scenes of at most :data:`MASK_OBJECTS` objects.

    The same walk (the visible surface, then up to :data:`MAX_CASTER_HITS`
    hits along the shadow ray, each continued with Mitsuba's offset) in a
    Dr.Jit loop; the objects hit are the bits of a 64-bit mask and the
    count is its population, where the numpy walk sorted each ray's hits.
    The loop is evaluated (a kernel an iteration): a symbolic loop was twice
    as fast, but its shape calls hold the offset of the scene's shapes in
    Mitsuba's registry, so every new build of a scene (a moved light)
    compiled it again (on spot_cube at 512: 40 ms symbolic, 80 ms
    evaluated, 160 ms for the numpy walk).
    """
    import drjit as dr

    from texval.reference.dr_rays import first_surface
    from texval.reference.mitsuba_kit import camera_sensor, opaque
    from texval.reference.transparency import light_target

    cam = scene.camera
    w, h = cam.width, cam.height
    si, _ = first_surface(mi, ms, pixel_rays(mi, camera_sensor(mi, scene, origin), w, h), opacity=opacity)
    valid = si.is_valid()
    lut = mi.Int32(ids.lut)
    out = {}
    for i in lights:
        tgt = light_target(scene.lights[i], origin)
        tgt_mi = None if tgt is None else opaque(mi, mi.Point3f, tgt)
        dir_mi = opaque(mi, mi.Vector3f, -np.asarray(scene.lights[i].direction)) if tgt is None else None

        def spawn(x, d=None):
            return x.spawn_ray_to(tgt_mi) if tgt_mi is not None else x.spawn_ray(dir_mi if d is None else d)

        ray = spawn(si)
        mask = mi.UInt64(0)
        k = mi.UInt32(0)
        act = mi.Bool(valid)

        def cond(ray, mask, k, act):
            return act

        def body(ray, mask, k, act):
            s2 = shadow_scene.ray_intersect(ray, act)
            hit = act & s2.is_valid()
            oid = dr.gather(mi.Int32, lut, dr.reinterpret_array(mi.UInt32, s2.shape), hit)
            mask = dr.select(hit & (oid >= 0), mask | (mi.UInt64(1) << mi.UInt64(mi.UInt32(oid))), mask)
            go = hit & (k + 1 < MAX_CASTER_HITS)
            ray = dr.select(go, spawn(s2, ray.d), ray)
            return ray, mask, k + 1, go

        ray, mask, k, act = dr.while_loop((ray, mask, k, act), cond, body, labels=("ray", "mask", "k", "act"),
                                          label="texval_caster_count", mode="evaluated")
        count = dr.select(valid, dr.popcnt(mask), 0)
        out[i] = np.clip(to_np(count, np.int64), 0, 127).astype(np.int8).reshape(h, w)
    return out


#: Pixels of margin added around every pixel that :func:`adaptive_pixels` flags.
ADAPTIVE_MARGIN = 1


_OFFSETS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)]


def _shifted(pad: np.ndarray, dy: int, dx: int, h: int, w: int) -> np.ndarray:
    return pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]


def _edge_pad(a: np.ndarray) -> np.ndarray:
    return np.pad(a, [(1, 1), (1, 1)] + [(0, 0)] * (a.ndim - 2), mode="edge")


def _not_uniform(a: np.ndarray) -> np.ndarray:
    """(H, W) bool: some pixel of the 3 x 3 neighbourhood (edge-replicated) differs from the centre (NaN equals NaN)."""
    a = np.asarray(a)
    if np.issubdtype(a.dtype, np.floating):
        a = np.where(np.isnan(a), np.inf, a)  # NaN (nothing seen) equals NaN; inf is never a V* or a normal
    h, w = a.shape[:2]
    out = np.zeros((h, w), bool)
    for c in range(a.shape[2]) if a.ndim == 3 else [None]:
        ac = a if c is None else np.ascontiguousarray(a[..., c])
        pad = _edge_pad(ac)
        for dy, dx in _OFFSETS:
            out |= _shifted(pad, dy, dx, h, w) != ac
    return out


def _dilate(m: np.ndarray, n: int) -> np.ndarray:
    h, w = m.shape
    for _ in range(int(n)):
        pad = _edge_pad(m)
        out = m.copy()
        for dy, dx in _OFFSETS:
            out |= _shifted(pad, dy, dx, h, w)
        m = out
    return m


def planar_mesh(mesh, extremes=None) -> bool:
    """Whether every vertex of ``mesh`` lies on one plane (such an object cannot shadow or hide itself).

    ``extremes`` is :func:`texval.scenes.geometry.vertex_extremes` of the mesh's vertices, when the caller has it.
    """
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces)
    if len(f) == 0:
        return True
    if _surely_not_planar(v, vertex_extremes(v) if extremes is None else extremes):
        return False
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cr = np.cross(b - a, c - a)
    k = int(np.argmax(np.einsum("ij,ij->i", cr, cr)))
    n = cr[k] / max(np.linalg.norm(cr[k]), 1e-300)
    ext = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    return bool(np.abs((v - a[k]) @ n).max() <= 1e-9 * max(ext, 1.0))


def _surely_not_planar(v: np.ndarray, extremes) -> bool:
    """True only where :func:`planar_mesh`'s full test must answer False, from the 6 extreme vertices alone.

    If every vertex lies within ``tol`` of one plane (what the full test
    accepts, up to its rounding), the determinant of any three edge vectors
    from one vertex is at most ``6 tol D^2 + 12 tol^2 D + 8 tol^3`` in
    magnitude, ``D`` the box's diagonal (multilinearity: the in-plane parts
    span a zero volume, each normal part is under ``2 tol``). A larger
    determinant among the tetrahedra of the vertices extreme along x, y and
    z proves the mesh is not planar, in O(V) instead of the face pass
    (a 655 k-face sphere costs about 0.1 s there). A mesh none of whose
    faces has an area (which hides and shadows nothing) is outside this
    claim: the face pass calls it planar.
    """
    if len(v) < 4:
        return False
    lo, hi, i_lo, i_hi = extremes
    ext = float((hi - lo).max())
    pts = v[np.unique(np.concatenate([i_lo, i_hi]))]
    if len(pts) < 4:
        return False
    tol = 1e-9 * max(ext, 1.0) + 1e-13 * ext  # the full test's tolerance, plus its rounding
    diag = float(np.sqrt(3.0)) * ext
    bound = 6 * tol * diag ** 2 + 12 * tol ** 2 * diag + 8 * tol ** 3 + 1e-13 * diag ** 3
    for quad in itertools.combinations(range(len(pts)), 4):
        a, b, c, d = pts[list(quad)]
        if abs(float(np.linalg.det(np.stack([b - a, c - a, d - a])))) > 2.0 * bound:
            return True
    return False


def _rays_meet_boxes(o, d, tmax, grow, boxes) -> np.ndarray:
    """Whether each ray ``o + t d``, 0 <= t <= tmax, meets one of the boxes grown by ``grow``, (N,) bool.

    ``boxes`` holds ``(lo, hi, skip)``: the box's corners and the rays
    (N,) bool that leave it out. The slab test in Dr.Jit, float32: the caller passes
    camera-relative coordinates and a ``grow`` that covers float32's
    rounding.
    """
    import drjit as dr

    from texval.reference.mitsuba_kit import from_np, opaque
    from texval.reference.variants import mitsuba

    mi = mitsuba()
    n = len(o)
    O = [from_np(mi.Float, o[:, c], np.float32) for c in range(3)]
    R = [dr.rcp(from_np(mi.Float, d[:, c], np.float32)) for c in range(3)]
    G = from_np(mi.Float, np.broadcast_to(np.asarray(grow, np.float32), (n,)), np.float32)
    dr.eval(*O, *R, G)
    tm = opaque(mi, mi.Float, tmax)
    met = dr.zeros(mi.Bool, n)
    # one box a kernel, its corners opaque: the same kernel for every box of every scene (compiled once, then
    # found in Dr.Jit's kernel cache), where literal corners made one kernel a scene
    for lo, hi, skip in boxes:
        lo_, hi_ = opaque(mi, mi.Point3f, lo), opaque(mi, mi.Point3f, hi)
        tn, tf = mi.Float(0.0), mi.Float(tm)
        for c in range(3):
            # the slab test; a zero direction gives +-inf (or NaN at the slab's face: then dr.minimum/maximum keep the other)
            t1 = (lo_[c] - G - O[c]) * R[c]
            t2 = (hi_[c] + G - O[c]) * R[c]
            tn = dr.maximum(tn, dr.minimum(t1, t2))
            tf = dr.minimum(tf, dr.maximum(t1, t2))
        met |= (tn <= tf) & ~from_np(mi.Bool, skip, bool)
        dr.eval(met)
    return met.numpy().astype(bool)


def adaptive_pixels(scene, lights, position, normal, object_id, vis, receivers, *, margin: int = ADAPTIVE_MARGIN):
    """The pixels whose V*_ss needs the K x K grid (the rest have V*_ss = V*), shape (H, W) bool.

    A pixel is flagged (then dilated by ``margin`` pixels) when any of:

    1. its 3 x 3 neighbourhood of pixel-centre values is not uniform: hit
       or miss, object id, geometric normal, and per light V* and the
       receiver mask; or it lies on the image's border (a plane's edge
       can cross a border pixel between its centre and the unseen
       neighbour);
    2. *thin casters*: for some light, the shadow ray of the pixel centre,
       from the surface point to the light (along the light's direction for
       a directional light), meets the bounding box of a shadow caster
       grown by the pixel's footprint radius r (the largest distance from
       the centre's surface point to those of its 8 neighbours). Every
       sub-sample's surface point lies within r of the centre's, and its
       shadow ray within r of the centre's (a point light's rays converge),
       so a caster of any size, even one that no centre ray hits, that
       could shadow a sub-sample is found. The pixel's own object is left
       out only when it is planar (a plane cannot shadow itself);
    3. *thin visible objects*: the camera ray through the pixel centre
       meets the bounding box of an object grown by the pixel's cone
       radius at the box's far corner (twice the half-diagonal of a pixel
       there), the pixel's own object left out when planar; an object
       seen by sub-samples but by no centre is found so.

    Where none holds, every sub-sample sees the centre's object, is a
    receiver exactly when the centre is, and no caster can reach its shadow
    ray except those that reach the centre's: V*_ss = V* and the weight is
    1 (0 with V*_ss NaN off receivers), as the full grid gives. The case
    this could still miss is a receiver or cone boundary (1) that enters a
    pixel between uniform centres without reaching them; the margin
    covers it on every library scene (tested against the full grid).

    Parameters
    ----------
    scene : Scene
    lights : list of int
        Delta lights.
    position : ndarray (H, W, 3) float64, world; NaN where nothing is seen
    normal : ndarray (H, W, 3)
    object_id : ndarray (H, W) int
    vis : dict of int -> ndarray (H, W)
        V* per light.
    receivers : dict of int -> ndarray (H, W) bool
    margin : int

    Returns
    -------
    ndarray (H, W) bool
    """
    h, w = object_id.shape
    valid = object_id >= 0
    need = _not_uniform(object_id) | _not_uniform(normal)
    # the image's border pixels: their neighbourhood beyond the border is unknown
    need[0, :] = need[-1, :] = need[:, 0] = need[:, -1] = True
    for i in lights:
        need |= _not_uniform(np.asarray(vis[i])) | _not_uniform(np.asarray(receivers[i]))
    objs = scene.objects
    extremes = [vertex_extremes(o.mesh.vertices) for o in objs]
    boxes = [(e[0], e[1]) for e in extremes]
    planar = [planar_mesh(o.mesh, e) for o, e in zip(objs, extremes)]
    # footprint radius: the largest distance to the neighbours' surface points
    p0 = [np.where(valid, position[..., c], 0.0) for c in range(3)]
    pads = [_edge_pad(c) for c in p0]
    vpad = _edge_pad(valid)
    r2 = np.zeros((h, w))
    for dy, dx in _OFFSETS:
        d2 = sum((_shifted(pc, dy, dx, h, w) - c) ** 2 for pc, c in zip(pads, p0))
        np.maximum(r2, np.where(_shifted(vpad, dy, dx, h, w) & valid, d2, 0.0), out=r2)
    lo_all = np.min([b[0] for b in boxes], axis=0) if boxes else np.zeros(3)
    hi_all = np.max([b[1] for b in boxes], axis=0) if boxes else np.ones(3)
    scale = max(float((hi_all - lo_all).max()), 1.0)
    r_fp = np.sqrt(r2) + 1e-5 * scale
    cam = scene.camera
    origin = np.asarray(cam.position, np.float64)
    slack = 1e-6 * scale + 1e-6 * float(np.abs(np.concatenate([lo_all, hi_all]) - np.concatenate([origin, origin])).max())
    sel = np.flatnonzero(valid.ravel() & ~need.ravel())
    casters = [(k, o) for k, o in enumerate(objs) if o.casts_shadows]
    if len(sel) and casters:
        p = position.reshape(-1, 3)[sel] - origin
        oid = object_id.ravel()[sel]
        r = r_fp.ravel()[sel] + slack
        for i in lights:
            lt = scene.lights[i]
            if not lt.casts_shadows:
                continue
            if lt.type == "directional":
                d = np.broadcast_to(-np.asarray(lt.direction, np.float64), p.shape)
                tmax = np.inf
            else:
                d = (np.asarray(lt.position, np.float64) - origin) - p
                tmax = 1.0
            boxes_c = [(boxes[k][0] - origin, boxes[k][1] - origin, (oid == o.index) & planar[k]) for k, o in casters]
            need.ravel()[sel[_rays_meet_boxes(p, d, tmax, r, boxes_c)]] = True
    # camera rays through the pixel centres, against every object's box grown by the pixel cone
    rgt, up, fwd = cam.basis()
    ty = np.tan(np.radians(cam.fov_y) / 2.0)
    tx = ty * w / h
    x = (2.0 * (np.arange(w) + 0.5) / w - 1.0) * tx
    y = (1.0 - 2.0 * (np.arange(h) + 0.5) / h) * ty
    dirs = fwd[None, None] + rgt[None, None] * x[None, :, None] + up[None, None] * y[:, None, None]
    cone = 2.0 * np.hypot(2.0 * tx / w, 2.0 * ty / h) * np.sqrt(1.0 + tx * tx + ty * ty)  # per unit distance, generous
    sel = np.flatnonzero(~need.ravel())
    if len(sel) and objs:
        d = dirs.reshape(-1, 3)[sel]
        oid = object_id.ravel()[sel]
        boxes_c = []
        for k, o in enumerate(objs):
            lo, hi = boxes[k][0] - origin, boxes[k][1] - origin
            far = float(np.linalg.norm(np.maximum(np.abs(lo), np.abs(hi))))
            g = cone * far + slack
            boxes_c.append((lo - g, hi + g, (oid == o.index) & planar[k]))
        need.ravel()[sel[_rays_meet_boxes(np.zeros_like(d), d, np.inf, 0.0, boxes_c)]] = True
    return _dilate(need, margin)


def subsample_index(need: np.ndarray, k: int) -> np.ndarray:
    """Flat indices in the K W x K H camera of the sub-samples of the pixels ``need``: shape (n K K,), pixel-major, then row b, column a."""
    j, i = np.nonzero(need)
    return subsample_index_of(j, i, need.shape[1], k)


#: Sub-samples traced in one kernel by :func:`traced_blocks` (bounds its memory: the 2048 x 2048 grid of K = 4 is 67 M).
CHUNK_SUBSAMPLES = 1 << 22


def subsample_index_of(rows: np.ndarray, cols: np.ndarray, w: int, k: int) -> np.ndarray:
    """:func:`subsample_index` of the pixels (``rows``, ``cols``) of a W-wide image, in that order."""
    b = np.arange(k)
    r = (np.asarray(rows)[:, None] * k + b[None, :])[:, :, None]
    c = (np.asarray(cols)[:, None] * k + b[None, :])[:, None, :]
    return (r * (w * k) + c).reshape(-1).astype(np.int64)


def traced_blocks(mi, scene, lights, origin, k: int, need: np.ndarray, object_centre: np.ndarray, *,
                  chunk: int = CHUNK_SUBSAMPLES) -> dict:
    """V*_ss and its weight for the pixels ``need`` from their K x K sub-samples, traced and counted in Dr.Jit.

    The sub-samples are the rays of :func:`subsample_index` (the K W x K H
    camera's pixel centres); each one's visible surface, object, V* (one
    ``ray_test``, or the transmittance through opacity maps) and receiver
    test (the contract's rule of :func:`texval.reference.render.receiver_mask`,
    in float64 as there) are computed in one kernel, and the counting rule
    of :func:`block_visibility` reduces each pixel's K*K lanes in a second
    (:func:`_pixel_sums`): only two numbers a pixel and light come back to
    numpy, where the sub-samples' arrays did (about 2 s of numpy work on
    the 4 x 4 grid of 512 x 512 pixels). ``llvm_ad_rgb`` only.

    Parameters
    ----------
    mi : module
    scene : Scene
        The scene at its own resolution.
    lights : list of int
        Delta lights.
    origin : ndarray, shape (3,)
        Camera-relative origin, float64.
    k : int
    need : ndarray (H, W) bool
        The pixels to trace.
    object_centre : ndarray (H, W) int
        The object seen at each pixel centre (-1: nothing).
    chunk : int
        Sub-samples a kernel.

    Returns
    -------
    dict of int -> (ndarray (n,) float32, ndarray (n,) float32)
        Per light, V*_ss (NaN where no sub-sample counts) and the weight,
        for the n pixels of ``need`` in ``np.nonzero`` order.
    """
    import drjit as dr

    from texval.reference.dr_rays import first_surface, transmittance
    from texval.reference.mitsuba_kit import ObjectIds, built_scene, camera_sensor, opaque, pixel_rays, shadow_scene
    from texval.reference.transparency import has_opacity, light_target

    hi = supersampled_scene(scene, k)
    kk = k * k
    h, w = object_centre.shape
    ms = built_scene(mi, hi, origin)
    casters = shadow_scene(mi, hi, origin, ms)
    sensor = camera_sensor(mi, hi, origin)
    ids = ObjectIds(mi, ms)
    lut = mi.Int32(ids.lut)
    receiving = mi.Bool(np.append(hi.receiver_objects(), False))
    opacity = has_opacity(scene)
    f64 = mi.Float64
    org = [dr.opaque(f64, float(v)) for v in np.asarray(origin, np.float64)]
    rows, cols = np.nonzero(need)
    centre_all = np.asarray(object_centre)[rows, cols].astype(np.int32)
    out = {i: (np.empty(len(rows), np.float32), np.empty(len(rows), np.float32)) for i in lights}
    per = max(1, chunk // kk)
    for a in range(0, len(rows), per):
        r, c = rows[a:a + per], cols[a:a + per]
        ray = pixel_rays(mi, sensor, hi.camera.width, hi.camera.height, subsample_index_of(r, c, w, k))
        si, _ = first_surface(mi, ms, ray, opacity=opacity)
        valid = si.is_valid()
        sid = dr.reinterpret_array(mi.UInt32, si.shape)
        vis = []
        for i in lights:
            lt = hi.lights[i]
            tgt = light_target(lt, origin)
            kw = ({"direction": opaque(mi, mi.Vector3f, -np.asarray(lt.direction))} if tgt is None
                  else {"target": opaque(mi, mi.Point3f, tgt)})
            if lt.casts_shadows and casters is not None:
                vis.append(transmittance(mi, casters, si, valid, opacity=opacity, **kw))
            else:
                vis.append(dr.select(valid, mi.Float(1.0), 0.0))
        # the ray-tracing kernel's outputs are the hits' own arrays (its code then depends on the scene's shapes
        # only, not on how they are used); the receiver rule and the counting run on them in kernels of their own
        pos, nrm32 = mi.Point3f(si.p), mi.Vector3f(si.n)
        dr.eval(valid, sid, pos, nrm32, *vis)
        # table sizes enter opaque: the registry ids of another build of the scene must not make another kernel
        oid = dr.select(valid, dr.gather(mi.Int32, lut, dr.minimum(sid, dr.opaque(mi.UInt32, len(ids.lut) - 1)), valid), -1)
        lane_pixel = dr.arange(mi.UInt32, len(r) * kk) // kk
        centre = dr.gather(mi.Int32, mi.Int32(centre_all[a:a + per]), lane_pixel)
        same = (oid == centre) & (centre >= 0)
        rec = valid & dr.gather(mi.Bool, receiving, dr.select(oid >= 0, mi.UInt32(oid), dr.opaque(mi.UInt32, len(hi.objects))),
                                valid)
        p = [f64(pos[q]) + org[q] for q in range(3)]
        nrm = [f64(nrm32[q]) for q in range(3)]
        lanes = []
        for i, v in zip(lights, vis):
            m = _receiver_lanes(mi, hi.lights[i], rec, p, nrm)
            lanes += [dr.select(m & same, v, -1.0)]  # -1: the sub-sample does not count
        dr.eval(*lanes)
        outs = []
        for x in lanes:
            outs += _pixel_sums(mi, x, kk)
        dr.eval(*outs)
        for q, i in enumerate(lights):
            n = to_np(outs[2 * q], np.int64)
            sm = to_np(outs[2 * q + 1], np.float64)
            with np.errstate(invalid="ignore", divide="ignore"):
                out[i][0][a:a + per] = np.where(n > 0, sm / np.maximum(n, 1), np.nan)
            out[i][1][a:a + per] = n / float(kk)
    return out


def _pixel_sums(mi, x, kk: int):
    """Per pixel of ``kk`` consecutive lanes of ``x`` (-1 where a lane does not count): the count and the float64 sum.

    The lanes are read by ``kk`` gathers in a fixed order, so the sums are
    the same on every run (atomic scatter-adds are not ordered), and the
    kernel is the same for every number of pixels (``dr.block_sum``
    compiled again whenever it changed, as it does with each light's
    adaptive set).
    """
    import drjit as dr

    n = dr.width(x) // kk
    base = dr.arange(mi.UInt32, n) * kk
    count = mi.UInt32(0)
    total = mi.Float64(0.0)
    for j in range(kk):
        v = dr.gather(mi.Float, x, base + j)
        use = v >= 0.0
        count += dr.select(use, mi.UInt32(1), 0)
        total += dr.select(use, mi.Float64(v), 0.0)
    return [count, total]


def _receiver_lanes(mi, light, rec, p, nrm):
    """The receiver rule of :func:`texval.reference.render.receiver_mask` on Dr.Jit lanes, float64 as there."""
    import drjit as dr

    f64 = mi.Float64
    if light.type == "directional":
        lv = [dr.opaque(f64, float(-x)) for x in np.asarray(light.direction, np.float64)]
    else:
        d = [dr.opaque(f64, float(x)) - pq for x, pq in zip(np.asarray(light.position, np.float64), p)]
        dist = dr.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        lv = [dq / dr.maximum(dist, 1e-300) for dq in d]
    m = rec & (nrm[0] * lv[0] + nrm[1] * lv[1] + nrm[2] * lv[2] > 0.0)
    if light.type == "spot":
        ax = [dr.opaque(f64, float(x)) for x in np.asarray(light.axis, np.float64)]
        m &= (-lv[0]) * ax[0] + (-lv[1]) * ax[1] + (-lv[2]) * ax[2] >= dr.opaque(f64, float(np.cos(np.radians(light.cutoff))))
    return m
