"""The reference visibility V* of an area light, estimated in Dr.Jit (``llvm_ad_rgb``).

Definition
    For a receiver point x with geometric normal n and an area light A,

        V*(x) = integral_A V(x, y) G(x, y) dA(y) / integral_A G(x, y) dA(y),
        G = max(0, cos theta_light) max(0, cos theta_surface) / |x - y|^2,

    the light-weighted visible fraction (for a diffuse receiver, the ratio
    of its shadowed to its unshadowed direct light), estimated with the
    *same* samples in numerator and denominator: the ratio estimator of
    Heitz, Hill and McGuire (2018). It is exactly 1 where no sample is
    blocked and exactly 0 where all are, so fully lit and fully shadowed
    receivers carry no noise. V is the shadow test toward y against the
    shadow casters only (``scene.ray_test``; through opacity maps, the
    transmittance T in [0, 1] of :mod:`texval.reference.transparency`). A
    light with ``casts_shadows = false``, or a scene without casters, has
    V* = 1 on its receivers.
Samples
    ``samples`` = N per pixel, default :data:`DEFAULT_SAMPLES`, in K =
    :data:`BATCHES` independent batches (fewer when N < 32: K = max(2,
    N // 2)) of n_b = ceil(N / K) samples; N is rounded up to K n_b, and
    the count used is reported. Within a batch the light's parameter
    square [0, 1)^2 is cut into an a x b grid (a b = n_b, as square as
    possible; 4 x 4 at the default) with one uniform point per cell
    (jittered stratification). The jitter is independent per cell, batch
    and pixel: a Cranley-Patterson rotation of one grid would move all
    cells together, and a shadow edge parallel to the grid (a box edge
    parallel to a rectangle light's side, the common case) would then
    switch whole rows of samples at once. Points on the light: see
    :class:`texval.reference.dr_rays.LightShape` (rect bilinear, disk
    concentric map, sphere uniform in the cone of its visible cap).
Standard error
    Each batch k gives X_k = sum V g and Y_k = sum g over its samples. V* =
    sum X_k / sum Y_k, and its variance is the delta-method variance of a
    ratio of means with the batches as the independent units,

        var(V*) = K / (K - 1) * sum_k (X_k - V* Y_k)^2 / (sum_k Y_k)^2,

    (Cochran 1977, sec. 6.4). Batches, not single samples, are the units
    because samples within a stratified batch are not independent: the
    per-sample variance would overstate the error of a stratified estimate.
    The error has K - 1 degrees of freedom (pass ``dof=batches - 1`` to the
    z-tests of :mod:`texval.compare.noise`). It is 0 where V* is exactly 0
    or 1.
Unshadowed radiance U* (``estimate(..., unshadowed=True)``)
    The same samples without V, turned into radiance toward the camera:

        U*(x) = integral_A f(x, w_i, w_o) cos(theta_s) L_e cos(theta_l) / |x - y|^2 dA(y),

    f cos(theta_s) Mitsuba's ``bsdf.eval`` of the receiver's own material
    (shading normal, glossy lobes and textures as Mitsuba shades them; the
    visibility scene's BSDFs are plain ``diffuse``, so a second scene with
    the real ones gives the BSDF at the same hits; through an opacity map
    the ``mask`` BSDF's opacity factor is divided out, as the rasterizer
    draws the visible surface opaque), L_e the light's
    radiance. Estimated as (1 / N) sum f cos(theta_s) L_e m, m the sample's
    measure: A cos(theta_l) / d^2 for ``rect`` and ``disk`` (uniform by
    area), the visible cap's solid angle for ``sphere``; its standard error
    from the K batches as the mean of independent batch means. For a
    diffuse receiver V* U* is the ratio estimate of the shadowed radiance
    itself (f is constant over the light, so the weights of V* are those of
    U*); for a glossy one it is Heitz et al.'s product of the unshadowed
    radiance and the light-weighted visibility.
Receivers
    Pixels whose centre sees a ``diffuse`` or ``glossy`` surface (the
    contract's receiver materials) that gets ``sum_k Y_k > 0``: some sample
    of the light lies in front of its geometric tangent plane and, for a
    ``rect`` or ``disk``, on the light's emitting side. Where none does
    (the receiver faces away from the light, lies behind it, or inside a
    sphere light) no light arrives, V* is undefined, and the pixel is not a
    receiver: its V* and standard error are reported as 0 and every metric
    leaves it out.
Pixels and points
    The same primary rays as the rest of the reference
    (:func:`texval.reference.render.pixel_rays`, pixel centres) and the same
    scene construction, so positions, normals and object ids agree bit for
    bit with :func:`texval.reference.render.render_reference`; through
    opacity maps the visible surface is the first hit with opacity >= 0.5.
Cost
    One kernel per chunk of at most :data:`MAX_LANES` lanes (pixels x K
    batches; a 512 x 512 view is one chunk): each lane loops over its n_b
    samples (a Dr.Jit symbolic loop: sample the light, test the shadow
    ray, accumulate), then block sums give V* and its error. Nothing goes
    through numpy between those Dr.Jit calls; ``python
    benchmarks/bench_area_estimator.py`` compares the cost with Mitsuba's
    ``direct`` integrator at the same samples per pixel.

References
----------
.. [1] E. Heitz, S. Hill and M. McGuire, "Combining Analytic Direct
   Illumination and Stochastic Shadows", I3D 2018.
.. [2] W. G. Cochran, Sampling Techniques, 3rd ed., Wiley 1977, ch. 6
   (the ratio estimator and its variance).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from texval.reference.mitsuba_kit import to_np
from texval.errors import OptionError, TexvalError
from texval.scenes.model import Scene, is_area_light

#: Samples per pixel of V* unless asked otherwise (``--reference-samples``).
DEFAULT_SAMPLES = 256

#: Independent batches of an estimate (15 degrees of freedom for its error).
BATCHES = 16

#: Most lanes (pixels x batches) traced in one kernel.
MAX_LANES = 1 << 22


def sample_plan(samples: int) -> tuple[int, int, tuple[int, int]]:
    """``(batches K, samples per batch n_b, grid (a, b))`` for ``samples`` per pixel (see the module docstring).

    Raises
    ------
    OptionError
        ``samples`` is not an integer >= 2 (``--reference-samples``).
    """
    from texval.scenes.area import grid_shape

    if isinstance(samples, bool) or int(samples) != samples or samples < 2:
        raise OptionError("--reference-samples", f"must be an integer >= 2 (light samples per pixel), got {samples!r}")
    n = int(samples)
    k = BATCHES if n >= 2 * BATCHES else max(2, n // 2)
    nb = -(-n // k)
    return k, nb, grid_shape(nb)


@dataclass(frozen=True, eq=False)
class AreaVisibility:
    """V* of one area light at every pixel centre.

    Attributes
    ----------
    index : int
        The light's index in the scene.
    visibility : ndarray, shape (H, W), float32
        V* in [0, 1] on receivers, 0 elsewhere.
    stderr : ndarray, shape (H, W), float32
        Its standard error (0 where V* is exactly 0 or 1, and off receivers).
    receivers : ndarray, shape (H, W), bool
    samples : int
        Light samples per pixel used (``batches * per_batch``).
    batches : int
        Independent batches; the error has ``batches - 1`` degrees of freedom.
    timing_ms : float
        Wall time of the estimate (primary rays excluded).
    unshadowed : ndarray, shape (H, W, 3), float32, or None
        U*, the light's unshadowed radiance toward the camera, W/(m^2 sr)
        (module docstring; 0 off receivers), when asked for.
    unshadowed_stderr : ndarray, shape (H, W, 3), float32, or None
        Its standard error (``batches - 1`` degrees of freedom).
    """

    index: int
    visibility: np.ndarray
    stderr: np.ndarray
    receivers: np.ndarray
    samples: int
    batches: int
    timing_ms: float
    unshadowed: np.ndarray | None = None
    unshadowed_stderr: np.ndarray | None = None


class AreaEstimator:
    """The Mitsuba scenes and the pixels' surface points, built once for any number of area lights.

    Parameters
    ----------
    mi : module
        Mitsuba, ``llvm_ad_rgb``.
    scene : Scene
    origin : array_like, shape (3,), optional
        Camera-relative origin (default: the camera position).

    Attributes
    ----------
    position : ndarray (H, W, 3) float64, world space, NaN where nothing is seen
    normal : ndarray (H, W, 3) float32, geometric normals
    object_id : ndarray (H, W) int32, -1 where nothing is seen
    primary_ms : float
        Time of the scene build and the primary rays.
    """

    def __init__(self, mi, scene: Scene, origin=None):
        import drjit as dr

        from texval.reference.dr_rays import first_surface
        from texval.reference.mitsuba_kit import built_scene, camera_sensor, from_np, pixel_rays
        from texval.reference.transparency import ObjectIds, has_opacity

        t0 = time.perf_counter()
        self.mi, self.scene = mi, scene
        self.origin = scene.camera.position if origin is None else np.asarray(origin, np.float64)
        self.opacity = has_opacity(scene)
        # the scene construction of render_reference's visibility passes: real
        # BSDFs (masks) only where opacity maps need them
        ms = built_scene(mi, scene, self.origin)  # shared with the other passes (real BSDFs: ray queries ignore them)
        casters = [o.index for o in scene.objects if o.casts_shadows]
        if len(casters) == len(scene.objects):
            self.casters = ms
        elif casters:
            self.casters = built_scene(mi, scene, self.origin, objects=casters)
        else:
            self.casters = None
        w, h = scene.camera.width, scene.camera.height
        self.w, self.h = w, h
        si, t_null = first_surface(mi, ms, pixel_rays(mi, camera_sensor(mi, scene, self.origin), w, h), opacity=self.opacity)
        # a mask BSDF's eval carries the opacity factor 1 - t; the visible surface is drawn opaque (U* divides it out)
        self._unmask = dr.rcp(dr.maximum(1.0 - t_null, 1e-12))
        ids = ObjectIds(mi, ms)
        lut = from_np(mi.Int32, ids.lut, np.int32)
        valid = si.is_valid()
        oid = dr.select(valid, dr.gather(mi.Int32, lut, dr.minimum(ids.raw(si), len(ids.lut) - 1)), -1)
        receiving = from_np(mi.Bool, scene.receiver_objects(), bool)
        self.receiving = valid & dr.gather(mi.Bool, receiving, mi.UInt32(dr.maximum(oid, 0)))
        dr.eval(si, oid, self.receiving, self._unmask)
        self.si = si
        valid_np = to_np(valid, bool)
        p = to_np(si.p, np.float64).T + self.origin
        p[~valid_np] = np.nan
        n = to_np(si.n, np.float32).T.copy()
        n[~valid_np] = 0.0
        self.position = p.reshape(h, w, 3)
        self.normal = n.reshape(h, w, 3)
        self.object_id = to_np(oid, np.int32).reshape(h, w)
        self.primary_ms = (time.perf_counter() - t0) * 1e3
        self._shading_si = si  # the shared scene has the real BSDFs

    def shading_si(self):
        """The pixels' surface interactions with the real BSDFs (U*'s ``bsdf.eval``): those of the shared scene."""
        return self._shading_si

    def estimate(self, index: int, *, samples: int = DEFAULT_SAMPLES, seed: int = 0, unshadowed: bool = False) -> AreaVisibility:
        """V* of area light ``index`` and its standard error (see the module docstring); with ``unshadowed``, U* too.

        Raises
        ------
        TexvalError
            ``index`` is not an area light of the scene.
        OptionError
            ``samples`` below 2.
        """
        import drjit as dr

        from texval.reference.dr_rays import LightShape, rng, transmittance

        mi, scene = self.mi, self.scene
        if not 0 <= index < len(scene.lights) or not is_area_light(scene.lights[index]):
            kind = scene.lights[index].type if 0 <= index < len(scene.lights) else "no such light"
            raise TexvalError(f"light {index} of scene {scene.name!r} ({kind}) is not an area light (rect, disk or sphere)")
        light = scene.lights[index]
        K, nb, (a, b) = sample_plan(samples)
        t0 = time.perf_counter()
        shape = LightShape(mi, light, self.origin)
        shadows = light.casts_shadows and self.casters is not None
        npix = self.w * self.h
        per_chunk = max(1, MAX_LANES // K)
        vis = np.zeros(npix, np.float32)
        err = np.zeros(npix, np.float32)
        rec = np.zeros(npix, bool)
        if unshadowed:
            ssi_all = self.shading_si()
            Le = mi.Color3f(*[float(v) for v in light.radiance])
            U_out = np.zeros((npix, 3), np.float32)
            U_err = np.zeros((npix, 3), np.float32)
        for start in range(0, npix, per_chunk):
            m = min(per_chunk, npix - start)
            n = m * K
            lane = dr.arange(mi.UInt32, n)
            local = lane // K
            pix = local + dr.opaque(mi.UInt32, start)
            si = dr.gather(mi.SurfaceInteraction3f, self.si, pix)
            active = dr.gather(mi.Bool, self.receiving, pix)
            sampler = rng(mi, n, seed, 1 + index, idx=pix * K + lane % K)
            ssi = dr.gather(mi.SurfaceInteraction3f, ssi_all, pix) if unshadowed else None
            unmask = dr.gather(mi.Float, self._unmask, pix) if unshadowed else None

            def cond(j, X, Y, U, sampler):
                return j < nb

            def body(j, X, Y, U, sampler):
                u0 = (mi.Float(j % a) + sampler.next_float32()) / a
                u1 = (mi.Float(j // a) + sampler.next_float32()) / b
                y, g = shape.sample(si.p, si.n, u0, u1)
                live = active & (g > 0.0)
                if shadows:
                    T = transmittance(mi, self.casters, si, live, target=y, opacity=self.opacity)
                else:
                    T = dr.select(live, 1.0, 0.0)
                X += dr.select(live, T * g, 0.0)
                Y += dr.select(live, g, 0.0)
                if unshadowed:
                    wo = ssi.to_local(dr.normalize(y - si.p))
                    f = ssi.bsdf().eval(mi.BSDFContext(), ssi, wo, live) * unmask
                    U += dr.select(live, f * Le * shape.measure(si.p, y), 0.0)
                return j + 1, X, Y, U, sampler

            state = (mi.UInt32(0), dr.zeros(mi.Float, n), dr.zeros(mi.Float, n), dr.zeros(mi.Color3f, n), sampler)
            _, X, Y, U, _ = dr.while_loop(state, cond, body, labels=("j", "X", "Y", "U", "sampler"),
                                          label="texval_area_visibility")
            dr.eval(X, Y, U)  # the one kernel that traces; the block sums below only read its output
            SX, SY = dr.block_sum(X, K), dr.block_sum(Y, K)
            lit = SY > 0.0
            R = dr.select(lit, dr.clip(SX / SY, 0.0, 1.0), 0.0)
            e2 = dr.block_sum(dr.square(X - dr.gather(mi.Float, R, local) * Y), K)
            var = dr.select(lit, e2 * (K / (K - 1.0)) / dr.square(SY), 0.0)
            dr.eval(R, var, lit)
            vis[start : start + m] = to_np(R, np.float32)
            err[start : start + m] = np.sqrt(np.maximum(to_np(var, np.float64), 0.0))
            rec[start : start + m] = to_np(lit, bool)
            if unshadowed:
                # batch means U_k = U / n_b; U* their mean, its variance sum (U_k - U*)^2 / (K (K - 1))
                Uk = U / float(nb)
                Um = mi.Color3f(*[dr.block_sum(Uk[c], K) / K for c in range(3)])
                dev = Uk - dr.gather(mi.Color3f, Um, local)
                Uv = mi.Color3f(*[dr.block_sum(dr.square(dev[c]), K) / (K * (K - 1.0)) for c in range(3)])
                Um, Uv = dr.select(lit, Um, 0.0), dr.select(lit, Uv, 0.0)
                dr.eval(Um, Uv)
                U_out[start : start + m] = to_np(Um, np.float32).T
                U_err[start : start + m] = np.sqrt(np.maximum(to_np(Uv, np.float64).T, 0.0))
        t = (time.perf_counter() - t0) * 1e3
        hw = (self.h, self.w)
        return AreaVisibility(
            index=index,
            visibility=vis.reshape(hw),
            stderr=err.reshape(hw),
            receivers=rec.reshape(hw),
            samples=K * nb,
            batches=K,
            timing_ms=t,
            unshadowed=U_out.reshape(*hw, 3) if unshadowed else None,
            unshadowed_stderr=U_err.reshape(*hw, 3) if unshadowed else None,
        )


def area_visibility(scene: Scene, light_index: int, *, samples: int = DEFAULT_SAMPLES, seed: int = 0) -> AreaVisibility:
    """V* of one area light at every pixel centre, with its standard error.

    Parameters
    ----------
    scene : Scene
    light_index : int
        An area light (``rect``, ``disk`` or ``sphere``) of the scene.
    samples : int
        Light samples per pixel (rounded up to a multiple of the batch
        count, see :func:`sample_plan`).
    seed : int
        Different seeds give independent estimates.

    Returns
    -------
    AreaVisibility
        ``visibility`` (V*), ``stderr``, ``receivers``, ``samples``,
        ``batches``, ``timing_ms``. :func:`texval.reference.render_reference`
        folds the same into each area light's ``LightFrame``.

    Raises
    ------
    TexvalError
        Not an area light, or the ``scalar_rgb`` variant (no vectorised
        ray queries: install libllvm19).
    """
    from texval.reference.variants import mitsuba, variant

    mi = mitsuba()
    if variant() != "llvm_ad_rgb":
        raise TexvalError(
            f"light {light_index}: the area-light reference needs vectorised ray queries (llvm_ad_rgb); "
            "install libllvm19"
        )
    return AreaEstimator(mi, scene).estimate(light_index, samples=samples, seed=seed)
