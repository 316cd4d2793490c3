"""Radiance of receivers from their surroundings in lit scenes: image-based lighting's reference (``llvm_ad_rgb``).

A probe capture holds, along each direction, what the first surface there
sends toward the probe: its emission plus the direct light of the scene's
delta lights (point, spot, directional) with their shadows
(:meth:`texval.rasterized.reflections.ReflectionRenderer.capture_cube`,
the capture of the lit mirror room). Image-based lighting lights a receiver
with that capture, and the receiver's own direct light from those lights
is the shading techniques' (the line :mod:`texval.techniques.ibl` draws).
So the reference of a receiver point x seen along -wo is

    L(x, wo) = L_e(x) + integral over wi of f(x, wi, wo) cos L_s(h(x, wi) -> x) dwi

    L_s(h -> x) = L_e(h) + sum over every delta light j of f(h, l_j, x - h) cos E_j V_j

with h the first surface along wi (the receiver itself included, as in the
scene: a concave receiver sees itself, its capture does not), L_e the
emissive surfaces' radiance (front side), f cos Mitsuba's BSDF ``eval`` of
each material, E_j the light's deterministic ``sample_direction`` weight and
V_j one exact shadow ray against the shadow-casting objects. That is one
bounce, what a capture holds: light the emissive surfaces send onto other
surfaces, and further bounces, are in neither (the rasterizer's model, in
which only the scene's lights light surfaces). The receiver's direct light
from the scene's lights is left out.

Estimator, per camera sample (uniform over the pixel, box filter), one
Dr.Jit kernel per pass and chunk, as :mod:`texval.reference.direct_estimator`:

1. the camera ray's first surface x (no opacity maps: the technique refuses
   them) and its emission;
2. the emission part of the integral as Mitsuba's ``direct`` integrator
   computes it in the scene without its lights: one emitter sample of the
   emissive surfaces (``sample_emitter_direction`` with a visibility test)
   and one BSDF sample, combined with the power heuristic; in a scene
   without lights this is the reference the technique has always used;
3. the lit part from the same BSDF sample: at its hit h, every delta light's
   direct light toward x (``bsdf.eval`` at h with ``wi = x - h``, the
   light's weight and its shadow ray), weighted by the BSDF sample's weight
   (f cos / pdf at x). BSDF sampling is the estimator of choice there: the
   lit surfaces are no emitters Mitsuba could sample, and the lobes of
   glossy receivers are what the integrand follows.

Mitsuba's ``path`` integrator with ``max_depth`` 3 minus ``max_depth`` 2
computes the lit part exactly in a scene of delta lights and non-emissive
surfaces (no emissive surface lights h there); ``tests/reference/test_lit_surroundings.py``
checks the estimator against that difference and its emission part against
``direct`` without the lights.
"""

from __future__ import annotations

import time

import numpy as np

from texval.scenes.model import Scene, is_area_light

INTEGRATOR = "texval_lit_surroundings"
NOTE = ("radiance of the receivers from their surroundings, one bounce as a probe capture holds it: the emissive "
        "surfaces (one emitter and one BSDF sample, power heuristic, as Mitsuba's direct integrator) and the surfaces "
        "the scene's lights light directly (the same BSDF sample, every light evaluated at its hit with one exact "
        "shadow ray); the receivers' own direct light from the lights is left out")


class LitSurroundings:
    """The Mitsuba scenes of :func:`render_lit_surroundings`, built once.

    Parameters
    ----------
    mi : module
        Mitsuba, ``llvm_ad_rgb``.
    scene : Scene
        Delta lights only (area lights raise ValueError), no opacity maps.
    """

    def __init__(self, mi, scene: Scene):
        from texval.reference.convert import to_mitsuba_dict
        from texval.reference.mitsuba_kit import built_scene
        from texval.reference.transparency import has_opacity

        if any(is_area_light(lt) for lt in scene.lights):
            raise ValueError(f"scene {scene.name!r} has area lights: the lit-surroundings reference takes delta lights only")
        if has_opacity(scene):
            raise ValueError(f"scene {scene.name!r} has opacity maps: the lit-surroundings reference does not pass them")
        self.mi, self.scene = mi, scene
        self.origin = scene.camera.position
        self.emission = any(scene.material_of(o).type == "emissive" for o in scene.objects)
        # the scene without its lights: rays, BSDFs and the emissive surfaces' emitters (sample_emitter_direction
        # then samples the emissive surfaces only); the delta lights' emitters come from the shared scene
        self.ms = mi.load_dict(to_mitsuba_dict(mi, scene, self.origin, lights=False, sensor=False, area_lights=True))
        full = built_scene(mi, scene, self.origin)
        byid = {e.id(): e for e in full.emitters()}
        self.lights = [(lt, byid[f"light{i}"]) for i, lt in enumerate(scene.lights)]
        casters = [o.index for o in scene.objects if o.casts_shadows]
        if len(casters) == len(scene.objects):
            self.casters = self.ms
        else:
            self.casters = built_scene(mi, scene, self.origin, objects=casters) if casters else None

    def _lit(self, si2, active):
        """Every delta light's direct light at the surfaces ``si2`` toward their ray's origin (Color3f)."""
        import drjit as dr

        from texval.reference.dr_rays import transmittance

        mi = self.mi
        bsdf = si2.bsdf()
        ctx = mi.BSDFContext()
        out = dr.zeros(mi.Color3f, dr.width(active))
        for lt, em in self.lights:
            ds, wt = em.sample_direction(si2, mi.Point2f(0.5, 0.5), active)
            c = bsdf.eval(ctx, si2, si2.to_local(ds.d), active) * wt  # includes the cosine at h
            live = active & (ds.pdf > 0.0) & (dr.max(c) > 0.0)
            if lt.casts_shadows and self.casters is not None:
                if lt.type == "directional":
                    kw = {"direction": mi.Vector3f(*[float(x) for x in -np.asarray(lt.direction)])}
                else:
                    kw = {"target": mi.Point3f(*[float(x) for x in np.asarray(lt.position) - self.origin])}
                c = c * transmittance(mi, self.casters, si2, live, opacity=False, **kw)
            out += dr.select(live, c, 0.0)
        return out

    def _sample(self, si, valid, sampler):
        """The surroundings' radiance reflected at ``si`` toward the camera, one emitter and one BSDF sample (Color3f)."""
        import drjit as dr

        mi = self.mi
        bsdf = si.bsdf()
        ctx = mi.BSDFContext()
        out = dr.zeros(mi.Color3f, dr.width(valid))
        if self.emission:  # emitter sampling of the emissive surfaces
            ds, wt = self.ms.sample_emitter_direction(si, mi.Point2f(sampler.next_float32(), sampler.next_float32()), True, valid)
            wo = si.to_local(ds.d)
            f = bsdf.eval(ctx, si, wo, valid)
            pdf_b = bsdf.pdf(ctx, si, wo, valid)
            live = valid & (ds.pdf > 0.0)
            mis = dr.square(ds.pdf) / (dr.square(ds.pdf) + dr.square(pdf_b))
            out += dr.select(live, f * wt * mis, 0.0)
        bs, bw = bsdf.sample(ctx, si, sampler.next_float32(), mi.Point2f(sampler.next_float32(), sampler.next_float32()), valid)
        ok = valid & (bs.pdf > 0.0)
        si2 = self.ms.ray_intersect(si.spawn_ray(si.to_world(bs.wo)), ok)
        hit = ok & si2.is_valid()
        if self.emission:
            le = si2.emitter(self.ms, hit).eval(si2, hit)
            delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
            pdf_e = dr.select(delta, 0.0, self.ms.pdf_emitter_direction(si, mi.DirectionSample3f(self.ms, si2, si), hit & ~delta))
            mis = dr.select(delta, 1.0, dr.square(bs.pdf) / (dr.square(bs.pdf) + dr.square(pdf_e)))
            out += dr.select(hit, bw * le * mis, 0.0)
        if self.lights:
            out += dr.select(hit, bw * self._lit(si2, hit), 0.0)
        return out

    def pass_image(self, seed: int, spp: int) -> np.ndarray:
        """One pass: the mean of ``spp`` samples per pixel, radiance (H*W, 3) float64 (:func:`~texval.reference.dr_rays.camera_pass`)."""
        from texval.reference.dr_rays import camera_pass

        def radiance(ray, sampler):
            si = self.ms.ray_intersect(ray)
            valid = si.is_valid()
            return si.emitter(self.ms, valid).eval(si, valid) + self._sample(si, valid, sampler)

        return camera_pass(self.mi, self.scene, self.origin, seed, spp, radiance)


def render_lit_surroundings(scene: Scene, *, spp_per_pass: int = 16, passes: int = 8, seed0: int = 0):
    """The lit-surroundings reference of ``scene`` (module docstring) as a :class:`~texval.reference.radiance.RadianceReference`.

    Parameters
    ----------
    scene : Scene
        Delta lights only, no opacity maps.
    spp_per_pass : int
        Camera samples per pixel and pass, >= 1.
    passes : int
        K >= 2 independent passes (seeds ``seed0 .. seed0 + K - 1``).
    seed0 : int

    Raises
    ------
    TexvalError
        In the ``scalar_rgb`` variant (no vectorised ray queries).
    """
    from texval.errors import TexvalError
    from texval.reference.passes import reference_with_variance
    from texval.reference.radiance import RadianceReference
    from texval.reference.variants import mitsuba, versions

    if int(spp_per_pass) != spp_per_pass or spp_per_pass < 1:
        raise ValueError(f"spp_per_pass must be an integer >= 1, got {spp_per_pass}")
    mi = mitsuba()
    var = versions()["variant"]
    if var == "scalar_rgb":
        raise TexvalError("the lit-surroundings reference needs vectorised ray queries; install libllvm19 for the "
                          "llvm_ad_rgb variant")
    t0 = time.perf_counter()
    est = LitSurroundings(mi, scene)
    w, h = scene.camera.width, scene.camera.height

    def one(seed):
        return est.pass_image(seed, spp_per_pass).reshape(h, w, 3), int(spp_per_pass)

    mean, v, spp = reference_with_variance(one, passes, seed0=seed0)
    return RadianceReference(mean=mean.astype(np.float32), var_of_mean=v.astype(np.float32), spp=int(spp), passes=int(passes),
                             integrator=INTEGRATOR, note=NOTE, variant=var, timing_ms=(time.perf_counter() - t0) * 1e3)
