"""Dr.Jit building blocks of texval's own estimators (``llvm_ad_rgb``).

These functions trace and shade inside Dr.Jit only: they take and return
Dr.Jit arrays and never convert to numpy, so that an estimator built from
them (:mod:`texval.reference.area`, :mod:`texval.reference.direct_estimator`)
is traced into one kernel per pass (all pixels, or all pixels x a batch of
samples, in one wavefront) and evaluated once. Loops over layers and samples
are Dr.Jit's symbolic loops (:func:`drjit.while_loop`), so they stay in the
kernel. Coordinates are camera-relative (:mod:`texval.conventions`).

Pieces
------
:func:`rng`
    Independent per-lane streams: Mitsuba's PCG32 seeded, as Mitsuba's
    ``independent`` sampler does, with TEA of an opaque seed and the lane
    index, so a new seed reuses the compiled kernel.
:func:`first_surface` / :func:`walk_surface`
    The visible surface along camera rays through opacity maps: the first
    hit whose null transmission is at most 0.5 (the deterministic rule of
    :mod:`texval.reference.transparency`), or a hit passed with probability
    t = null transmission (stochastic, for radiance).
:func:`transmittance`
    Shadow transmittance ``T = prod (1 - opacity)`` along a segment or a
    direction through the shadow casters, the rule of
    :mod:`texval.reference.transparency`; a single ``ray_test`` when the
    scene has no opacity maps.
:class:`LightShape`
    A ``rect``, ``disk`` or ``sphere`` light in Dr.Jit: points on it from
    stratified samples and their weights for the ratio estimator of V*.
"""

from __future__ import annotations

import math

import numpy as np

from texval.reference.transparency import MAX_LAYERS, VISIBLE_TRANSMISSION


def rng(mi, n: int, seed: int, stream: int = 0, idx=None):
    """A ``mi.PCG32`` of width ``n``: lane i gets its own stream, seeded by ``(seed, stream, idx[i])``.

    ``idx`` (a ``UInt32`` array of width n, default ``0 .. n - 1``) names
    the lanes, so that work split into chunks can give every lane of every
    chunk its own stream. ``seed`` and ``stream`` enter as one opaque value:
    kernels traced with a different seed are the same kernel (no
    recompilation).
    """
    import drjit as dr

    if idx is None:
        idx = dr.arange(mi.UInt32, n)
    key, _ = mi.sample_tea_32(int(seed) & 0xFFFFFFFF, int(stream) & 0xFFFFFFFF)
    v0, v1 = mi.sample_tea_32(dr.opaque(mi.UInt32, int(key), n), idx)
    r = mi.PCG32(n)
    r.seed(mi.UInt64(v0), mi.UInt64(v1))
    return r


#: The most lanes (pixels x samples) one kernel of :func:`camera_pass` traces.
PASS_LANES = 1 << 22


def camera_pass(mi, scene, origin, seed: int, spp: int, radiance, *, max_lanes: int = PASS_LANES) -> np.ndarray:
    """One pass of a Monte Carlo estimator over ``scene``'s camera: the mean of ``spp`` samples per pixel, (H*W, 3) float64.

    Each lane is one sample of one pixel: its sampler (:func:`rng`, stream 0, indexed by pixel and sample), a
    uniform point in the pixel and the camera ray through it (:func:`texval.reference.mitsuba_kit.camera_sensor`,
    camera-relative to ``origin``). ``radiance(ray, sampler)`` gives the lane's estimate (``mi.Color3f``); a
    non-finite one counts as 0. Pixels are traced in chunks of at most ``max_lanes`` lanes, each chunk one kernel
    for the three channels and one for their per-pixel sums.
    """
    import drjit as dr

    from texval.reference.mitsuba_kit import camera_sensor, to_np

    w, h = scene.camera.width, scene.camera.height
    npix = w * h
    spp = int(spp)
    per_chunk = max(1, max_lanes // spp)
    sensor = camera_sensor(mi, scene, origin)
    out = np.zeros((npix, 3))
    for start in range(0, npix, per_chunk):
        m = min(per_chunk, npix - start)
        n = m * spp
        lane = dr.arange(mi.UInt32, n)
        pix = lane // spp + dr.opaque(mi.UInt32, start)
        sampler = rng(mi, n, seed, 0, idx=pix * spp + lane % spp)
        film = mi.Point2f((mi.Float(pix % w) + sampler.next_float32()) / w, (mi.Float(pix // w) + sampler.next_float32()) / h)
        ray, _ = sensor.sample_ray(0.0, 0.5, film, mi.Point2f(0.5, 0.5))
        L = radiance(ray, sampler)
        L = dr.select(dr.isfinite(L), L, 0.0)
        dr.eval(L)  # one kernel for the three channels (each block sum would otherwise trace its own)
        acc = mi.Color3f(dr.block_sum(L.x, spp), dr.block_sum(L.y, spp), dr.block_sum(L.z, spp)) / spp
        dr.eval(acc)
        out[start : start + m] = to_np(acc, np.float64).T
    return out


def _null_t(si, active):
    """First channel of the BSDF's null transmission at the hits (0 for ordinary BSDFs)."""
    import drjit as dr

    return dr.select(active, si.bsdf().eval_null_transmission(si, active)[0], 0.0)


def first_surface(mi, ms, ray, *, opacity: bool, max_layers: int = MAX_LAYERS):
    """The visible surface along ``ray``: ``(si, t)``, t its null transmission.

    With ``opacity`` the ray passes hits whose null transmission exceeds
    :data:`~texval.reference.transparency.VISIBLE_TRANSMISSION` (re-spawned
    past each along the same direction with Mitsuba's offset, ``maxt``
    shortened), at most ``max_layers`` hits; the last ray is intersected
    again with every ray flag, as :func:`texval.reference.transparency.primary_surface`
    does without ``rng``.
    """
    import drjit as dr

    if not opacity:
        si = ms.ray_intersect(ray)
        return si, dr.zeros(mi.Float, dr.width(si.t))
    flags = mi.RayFlags.Minimal | mi.RayFlags.UV
    k = mi.UInt32(0)
    act = mi.Bool(True)

    def cond(ray, k, act):
        return act

    def body(ray, k, act):
        si = ms.ray_intersect(ray, flags, False, act)
        valid = act & si.is_valid()
        t = _null_t(si, valid)
        go = valid & (t > VISIBLE_TRANSMISSION) & (k + 1 < max_layers)
        nxt = si.spawn_ray(ray.d)
        nxt.maxt = dr.maximum(ray.maxt - si.t, 0.0)
        ray = dr.select(go, nxt, ray)
        return ray, k + 1, go

    ray, k, act = dr.while_loop((ray, k, act), cond, body, labels=("ray", "k", "act"), label="texval_first_surface")
    si = ms.ray_intersect(ray)
    return si, _null_t(si, si.is_valid())


def walk_surface(mi, ms, ray, sampler, *, opacity: bool, emission: bool, max_layers: int = MAX_LAYERS):
    """A camera ray's surface for radiance: ``(si, t, emitted)``.

    Without ``opacity``: the first hit. With it: each hit is passed with
    probability t, its null transmission (Russian-roulette style, unbiased
    for the ``mask`` BSDF's blend), at most ``max_layers`` hits. ``emitted``
    (``mi.Color3f``) is the front-side emission of the emissive surfaces
    hit along the way, the surface found included (Mitsuba's path
    semantics: a null-lobe continuation has weight 1), zero unless
    ``emission``. ``t`` is the null transmission of the surface found: the
    caller divides its BSDF by ``1 - t``.
    """
    import drjit as dr

    zero = dr.zeros(mi.Color3f, dr.width(ray.o))
    if not opacity:
        si = ms.ray_intersect(ray)
        valid = si.is_valid()
        em = si.emitter(ms).eval(si, valid) if emission else zero
        return si, dr.zeros(mi.Float, dr.width(si.t)), dr.select(valid, em, 0.0)
    k = mi.UInt32(0)
    act = mi.Bool(True)
    acc = mi.Color3f(zero)

    def cond(ray, k, act, acc, sampler):
        return act

    def body(ray, k, act, acc, sampler):
        si = ms.ray_intersect(ray, mi.RayFlags.All, False, act)
        valid = act & si.is_valid()
        if emission:
            acc += dr.select(valid, si.emitter(ms).eval(si, valid), 0.0)
        t = _null_t(si, valid)
        go = valid & (sampler.next_float32() < t) & (k + 1 < max_layers)
        nxt = si.spawn_ray(ray.d)
        nxt.maxt = dr.maximum(ray.maxt - si.t, 0.0)
        ray = dr.select(go, nxt, ray)
        return ray, k + 1, go, acc, sampler

    ray, k, act, acc, sampler = dr.while_loop(
        (ray, k, act, acc, sampler), cond, body, labels=("ray", "k", "act", "acc", "sampler"), label="texval_walk_surface"
    )
    si = ms.ray_intersect(ray)
    return si, _null_t(si, si.is_valid()), acc


def transmittance(mi, casters, it, active, *, target=None, direction=None, opacity: bool, max_layers: int = MAX_LAYERS):
    """Shadow transmittance from interactions ``it`` toward a point or along a direction.

    Parameters
    ----------
    mi : module
    casters : mitsuba.Scene
        The shadow casters (real BSDFs where ``opacity``).
    it : mitsuba.Interaction3f or SurfaceInteraction3f
        Receiver points with their geometric normals (Mitsuba's ray offset).
    active : drjit Bool
    target : mitsuba.Point3f, optional
        The end of each segment (``spawn_ray_to``: the ray stops just short of it).
    direction : mitsuba.Vector3f, optional
        For a directional light: an unbounded ray.
    opacity : bool
        False: one ``ray_test`` (T is 0 or 1). True: the ray walks through
        the casters, ``T *= t`` at each hit, until it hits nothing, T is 0
        or ``max_layers`` hits were taken.

    Returns
    -------
    drjit Float
        T in [0, 1]; 0 where not ``active``.
    """
    import drjit as dr

    def spawn(x):
        return x.spawn_ray_to(target) if direction is None else x.spawn_ray(direction)

    ray = spawn(it)
    if not opacity:
        return dr.select(active & ~casters.ray_test(ray, active), 1.0, 0.0)
    T = mi.Float(1.0)
    k = mi.UInt32(0)
    act = mi.Bool(active)

    def cond(ray, T, k, act):
        return act

    def body(ray, T, k, act):
        si = casters.ray_intersect(ray, mi.RayFlags.Minimal | mi.RayFlags.UV, False, act)
        hit = act & si.is_valid()
        T = dr.select(hit, T * _null_t(si, hit), T)
        go = hit & (T > 0.0) & (k + 1 < max_layers)
        ray = dr.select(go, spawn(si), ray)
        return ray, T, k + 1, go

    ray, T, k, act = dr.while_loop((ray, T, k, act), cond, body, labels=("ray", "T", "k", "act"), label="texval_transmittance")
    return dr.select(active, dr.clip(T, 0.0, 1.0), 0.0)


def transmittance_and_cut(mi, casters, it, active, cut_lut, *, target=None, direction=None,
                          max_layers: int = MAX_LAYERS):
    """:func:`transmittance` through opacity maps, and whether the walk hit a listed shape.

    The same walk as :func:`transmittance` with ``opacity`` (``T *= t`` at
    each hit until a miss, T = 0 or ``max_layers`` hits), the rule of
    :func:`texval.reference.transparency.transmittance`, kept in one
    symbolic loop instead of a numpy round trip per layer.

    Parameters
    ----------
    cut_lut : drjit Bool
        Indexed by the shapes' registry ids (``si.shape`` reinterpreted as
        ``UInt32``): True for the shapes whose hits count (the objects with
        opacity maps).

    Returns
    -------
    T : drjit Float
        In [0, 1]; 0 where not ``active``.
    cut : drjit Bool
        The walk hit at least one shape of ``cut_lut``, its opaque texels
        included.
    """
    import drjit as dr

    def spawn(x):
        return x.spawn_ray_to(target) if direction is None else x.spawn_ray(direction)

    ray = spawn(it)
    T = mi.Float(1.0)
    k = mi.UInt32(0)
    act = mi.Bool(active)
    cut = mi.Bool(False)

    def cond(ray, T, k, act, cut):
        return act

    def body(ray, T, k, act, cut):
        si = casters.ray_intersect(ray, mi.RayFlags.Minimal | mi.RayFlags.UV, False, act)
        hit = act & si.is_valid()
        sid = dr.reinterpret_array(mi.UInt32, si.shape)
        cut = cut | (hit & dr.gather(mi.Bool, cut_lut, sid, hit))
        T = dr.select(hit, T * _null_t(si, hit), T)
        go = hit & (T > 0.0) & (k + 1 < max_layers)
        ray = dr.select(go, spawn(si), ray)
        return ray, T, k + 1, go, cut

    ray, T, k, act, cut = dr.while_loop((ray, T, k, act, cut), cond, body, labels=("ray", "T", "k", "act", "cut"),
                                        label="texval_transmittance_cut")
    return dr.select(active, dr.clip(T, 0.0, 1.0), 0.0), active & cut


class LightShape:
    """An area light in Dr.Jit, camera-relative: points on it and the V* ratio weights.

    :meth:`sample` maps a point ``u`` of [0, 1)^2 to a point y on the light
    seen from a receiver point p with geometric normal n and returns the
    weight g of the ratio estimator ``V* = sum V g / sum g``:

    ``rect``
        y = c + (u0 - 1/2) w x + (u1 - 1/2) h y (uniform by area), and
        g = G = cos(theta_light) cos(theta_surface) / d^2, both cosines
        clamped at 0 (the area pdf is constant and cancels in the ratio).
    ``disk``
        y = c + r (s x + t y), (s, t) Mitsuba's concentric map of u to the
        unit disk (``mi.warp.square_to_uniform_disk_concentric``, Shirley
        and Chiu's low-distortion map), uniform by area; g = G as for ``rect``.
    ``sphere``
        A direction uniform in the cone of the sphere's visible cap seen
        from p (half-angle asin(r / |c - p|)), y its first hit on the
        sphere; the solid-angle pdf is constant per pixel, and G dA =
        cos(theta_surface) d(omega) over the visible cap, so g =
        cos(theta_surface) clamped at 0. A receiver inside the sphere gets
        g = 0.

    Both integrals of V* cover the exact shape: the tessellated mesh that
    Mitsuba's emitter uses (:mod:`texval.scenes.area`) differs from it by
    less than 3e-4 of the radius.
    """

    def __init__(self, mi, light, origin):
        self.mi = mi
        self.type = light.type
        off = np.asarray(origin, np.float64)
        self.c = [float(v) for v in np.asarray(light.position, np.float64) - off]
        if light.type == "sphere":
            self.radius = float(light.radius)
        else:
            x, y, z = light.frame()
            self.x, self.y, self.z = ([float(v) for v in a] for a in (x, y, z))
            self.area = float(light.area)  # the exact shape's (the samples cover it, not the tessellation)
            if light.type == "rect":
                self.w, self.h = (float(v) for v in light.size)
            else:
                self.radius = float(light.radius)

    def measure(self, p, y):
        """The measure of one sample for an unshadowed radiance integral (``Float``): U = mean of f cos L_e ``measure``.

        ``rect`` / ``disk`` (uniform by area): A cos(theta_light) / d^2 (0
        behind the light); ``sphere`` (uniform in the visible cap's cone):
        the cone's solid angle 2 pi (1 - cos alpha), 0 inside the sphere.
        """
        import drjit as dr

        mi = self.mi
        c = mi.Point3f(*self.c)
        if self.type == "sphere":
            d2 = dr.squared_norm(c - p)
            r2 = self.radius * self.radius
            s2 = dr.minimum(r2 / d2, 1.0)
            omc = s2 / (1.0 + dr.sqrt(dr.maximum(1.0 - s2, 0.0)))
            return dr.select(d2 > r2, 2.0 * math.pi * omc, 0.0)
        d = y - p
        d2 = dr.squared_norm(d)
        cl = -dr.dot(mi.Vector3f(*self.z), d)  # |d| cos(theta_light)
        return dr.select(cl > 0.0, self.area * cl / (d2 * dr.sqrt(d2)), 0.0)

    def sample(self, p, n, u0, u1):
        """``(y, g)``: a point on the light (``mi.Point3f``) and its ratio weight (``Float``, >= 0)."""
        import drjit as dr

        mi = self.mi
        c = mi.Point3f(*self.c)
        if self.type == "sphere":
            a = c - p
            d2 = dr.squared_norm(a)
            r2 = self.radius * self.radius
            outside = d2 > r2
            dist = dr.sqrt(d2)
            axis = a / dist
            s2 = dr.minimum(r2 / d2, 1.0)  # sin^2 of the cone's half-angle
            omc = s2 / (1.0 + dr.sqrt(dr.maximum(1.0 - s2, 0.0)))  # 1 - cos, without cancellation
            x = u0 * omc
            cos_t = 1.0 - x
            sin_t = dr.sqrt(dr.maximum(x * (2.0 - x), 0.0))
            phi = 2.0 * math.pi * u1
            frame = mi.Frame3f(axis)
            w = frame.to_world(mi.Vector3f(sin_t * dr.cos(phi), sin_t * dr.sin(phi), cos_t))
            b = dr.dot(w, a)
            disc = dr.maximum(r2 - (d2 - b * b), 0.0)
            t = b - dr.sqrt(disc)
            y = p + w * t
            g = dr.select(outside, dr.maximum(dr.dot(n, w), 0.0), 0.0)
            return y, g
        ex, ey, ez = mi.Vector3f(*self.x), mi.Vector3f(*self.y), mi.Vector3f(*self.z)
        if self.type == "rect":
            s = (u0 - 0.5) * self.w
            t = (u1 - 0.5) * self.h
        else:
            q = mi.warp.square_to_uniform_disk_concentric(mi.Point2f(u0, u1))
            s, t = q.x * self.radius, q.y * self.radius
        y = c + ex * s + ey * t
        d = y - p
        d2 = dr.squared_norm(d)
        cl = -dr.dot(ez, d)
        cs = dr.dot(n, d)
        g = dr.select((cl > 0.0) & (cs > 0.0), cl * cs / (d2 * d2), 0.0)
        return y, g
