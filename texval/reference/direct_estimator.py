"""texval's own direct-light estimator in Dr.Jit: opacity maps and area lights (``llvm_ad_rgb``).

Mitsuba's ``direct`` integrator is the radiance reference of ordinary
scenes. It is wrong for two kinds: through opacity maps its shadow rays
use ``ray_test``, so cut-outs cast solid shadows, and it stops at a
``mask`` BSDF instead of continuing through its null lobe; and with area
lights it would draw the light's shape and let it block other rays, while
in format 1 an area light lights the scene but is not drawn. This
estimator does what ``direct`` does, with Mitsuba's own ray queries,
BSDFs and emitters, on scenes that keep the area lights' shapes apart
(:func:`texval.reference.convert.area_light_scene`).

Per camera sample (uniform over the pixel, box filter), in one Dr.Jit
kernel per pass and chunk (all pixels x the pass's samples in one
wavefront; :mod:`texval.reference.dr_rays`):

1. The camera ray's surface: the first hit, or through opacity maps each
   hit passed with probability t, its null transmission (unbiased for the
   mask's blend; the surface found is weighted by ``1 / (1 - t)``, which
   undoes the opacity factor in the mask BSDF's ``eval`` and ``sample``,
   as the rasterizer draws the alpha-tested surface opaque). Emission of
   the emissive surfaces hit (front side) is added at every hit visited.
2. Each delta light (spot, point, directional), exactly: ``bsdf.eval``
   (cosine included) times the emitter's deterministic
   ``sample_direction`` weight times T, the shadow transmittance toward the
   light (:func:`texval.reference.dr_rays.transmittance`; 1 for a light
   with ``casts_shadows = false``).
3. Each area light, as Mitsuba's ``direct`` with one emitter and one BSDF
   sample, combined with the power heuristic: the light's own ``area``
   emitter on its tessellated shape samples a point (``sample_direction``,
   area sampling of the mesh, one-sided), weighted by ``bsdf.eval`` and T
   toward that point; and ``bsdf.sample`` draws a direction, whose ray is
   intersected with the light's shape alone, weighted by the emitter's
   ``eval`` and T toward the hit, with the emitter's ``pdf_direction`` for
   the heuristic. Delta lobes (mirrors, the mask's null lobe) get no area
   light: a mirror would show the light, which is not drawn.

Emissive objects are seen but light nothing (the rasterizer's model: only
the scene's lights do). Every light is evaluated separately, never by
random emitter selection.
"""

from __future__ import annotations

import time

import numpy as np

from texval.scenes.model import Scene, is_area_light


def needs_own_estimator(scene: Scene) -> bool:
    """Whether Mitsuba's ``direct`` integrator is wrong for ``scene``: opacity maps or area lights."""
    from texval.reference.transparency import has_opacity

    return has_opacity(scene) or any(is_area_light(lt) for lt in scene.lights)


class DirectEstimator:
    """The Mitsuba scenes of :func:`render_own_direct`, built once.

    Parameters
    ----------
    mi : module
        Mitsuba, ``llvm_ad_rgb``.
    scene : Scene
    """

    def __init__(self, mi, scene: Scene):
        from texval.reference.convert import area_light_scene
        from texval.reference.mitsuba_kit import built_scene
        from texval.reference.transparency import has_opacity

        self.mi, self.scene = mi, scene
        self.origin = scene.camera.position
        self.opacity = has_opacity(scene)
        self.emission = any(scene.material_of(o).type == "emissive" for o in scene.objects)
        delta = [i for i, lt in enumerate(scene.lights) if not is_area_light(lt)]
        self.ms = built_scene(mi, scene, self.origin)  # shared: real BSDFs, the delta lights' emitters light{i}
        casters = [o.index for o in scene.objects if o.casts_shadows]
        if len(casters) == len(scene.objects):
            self.casters = self.ms
        elif casters:
            self.casters = built_scene(mi, scene, self.origin, objects=casters)
        else:
            self.casters = None
        byid = {e.id(): e for e in self.ms.emitters()}
        self.delta = [(scene.lights[i], byid[f"light{i}"]) for i in delta]
        self.area = []
        for lt in scene.lights:
            if is_area_light(lt):
                ls = area_light_scene(mi, lt, self.origin)
                self.area.append((lt, ls, ls.emitters()[0]))

    def _shade(self, si, valid, sampler):
        """Direct light at the surfaces ``si`` (Color3f), before the ``1 / (1 - t)`` scale."""
        import drjit as dr

        from texval.reference.dr_rays import transmittance

        mi = self.mi
        bsdf = si.bsdf()
        ctx = mi.BSDFContext()
        out = dr.zeros(mi.Color3f, dr.width(valid))
        for lt, em in self.delta:
            ds, wt = em.sample_direction(si, mi.Point2f(0.5, 0.5), valid)
            c = bsdf.eval(ctx, si, si.to_local(ds.d), valid) * wt
            live = valid & (dr.max(c) > 0.0)
            if lt.casts_shadows and self.casters is not None:
                if lt.type == "directional":
                    kw = {"direction": mi.Vector3f(*[float(x) for x in -np.asarray(lt.direction)])}
                else:
                    kw = {"target": mi.Point3f(*[float(x) for x in np.asarray(lt.position) - self.origin])}
                c = c * transmittance(mi, self.casters, si, live, opacity=self.opacity, **kw)
            out += dr.select(live, c, 0.0)
        for lt, ls, em in self.area:
            shadows = lt.casts_shadows and self.casters is not None
            # emitter sampling
            ds, wt = em.sample_direction(si, mi.Point2f(sampler.next_float32(), sampler.next_float32()), valid)
            wo = si.to_local(ds.d)
            f = bsdf.eval(ctx, si, wo, valid)
            pdf_b = bsdf.pdf(ctx, si, wo, valid)
            c = f * wt
            live = valid & (ds.pdf > 0.0) & (dr.max(c) > 0.0)
            if shadows:
                c = c * transmittance(mi, self.casters, si, live, target=ds.p, opacity=self.opacity)
            mis = dr.square(ds.pdf) / (dr.square(ds.pdf) + dr.square(pdf_b))
            out += dr.select(live, c * mis, 0.0)
            # BSDF sampling, toward this light's shape only
            bs, bw = bsdf.sample(ctx, si, sampler.next_float32(), mi.Point2f(sampler.next_float32(), sampler.next_float32()), valid)
            smooth = valid & (bs.pdf > 0.0) & ~mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
            sil = ls.ray_intersect(si.spawn_ray(si.to_world(bs.wo)), smooth)
            hit = smooth & sil.is_valid()
            le = em.eval(sil, hit)
            pdf_e = em.pdf_direction(si, mi.DirectionSample3f(ls, sil, si), hit)
            c = bw * le
            hit &= dr.max(c) > 0.0
            if shadows:
                c = c * transmittance(mi, self.casters, si, hit, target=sil.p, opacity=self.opacity)
            mis = dr.square(bs.pdf) / (dr.square(bs.pdf) + dr.square(pdf_e))
            out += dr.select(hit, c * mis, 0.0)
        return out

    def pass_image(self, seed: int, spp: int) -> np.ndarray:
        """One pass: the mean of ``spp`` samples per pixel, radiance (H*W, 3) float64 (:func:`~texval.reference.dr_rays.camera_pass`)."""
        import drjit as dr

        from texval.reference.dr_rays import camera_pass, walk_surface

        mi = self.mi

        def radiance(ray, sampler):
            si, t, emitted = walk_surface(mi, self.ms, ray, sampler, opacity=self.opacity, emission=self.emission)
            valid = si.is_valid()
            scale = dr.select(valid, 1.0 / dr.maximum(1.0 - t, 1e-12), 0.0)
            return emitted + self._shade(si, valid, sampler) * scale

        return camera_pass(mi, self.scene, self.origin, seed, spp, radiance)


def render_own_direct(scene: Scene, *, spp_per_pass: int = 16, passes: int = 8, seed0: int = 0):
    """Direct-light radiance of ``scene`` with this module's estimator, and the variance of its mean.

    Parameters
    ----------
    scene : Scene
        Any scene (also one Mitsuba's ``direct`` handles, to test the two
        against each other).
    spp_per_pass : int
        Camera samples per pixel and pass.
    passes : int
        K >= 2 independent passes (seeds ``seed0 .. seed0 + K - 1``),
        combined by :func:`texval.reference.passes.reference_with_variance`.
    seed0 : int

    Returns
    -------
    mean, var_of_mean : ndarray (H, W, 3), float64
    spp : int
        Samples per pixel in ``mean``.
    timing_ms : float
    """
    from texval.reference.passes import reference_with_variance
    from texval.reference.variants import mitsuba

    t0 = time.perf_counter()
    est = DirectEstimator(mitsuba(), scene)
    w, h = scene.camera.width, scene.camera.height

    def one(seed):
        return est.pass_image(seed, spp_per_pass).reshape(h, w, 3), int(spp_per_pass)

    mean, var, spp = reference_with_variance(one, passes, seed0=seed0)
    return mean, var, spp, (time.perf_counter() - t0) * 1e3
