"""The opacity scenes' direct estimator as it was before the Dr.Jit one, kept as a second method for tests.

It drives Mitsuba's ray queries from numpy: each layer of every primary and
shadow ray is a separate Dr.Jit launch, with numpy compaction in between
(about 38 s for ``fence`` at 512 x 512 and 128 spp). The production
estimator is :mod:`texval.reference.direct_estimator` (one Dr.Jit kernel
per pass); ``tests/test_direct_estimator.py`` checks that the two agree
statistically, and ``benchmarks/bench_area_estimator.py --old`` times this
one. The code is unchanged apart from its name and imports.
"""

from __future__ import annotations

import numpy as np

from texval.reference.transparency import (
    ObjectIds,
    light_target,
    make_ray,
    opacity_objects,
    primary_surface,
    shadow_rays,
    transmittance,
)
from texval.scenes.model import Scene


class NumpyEstimator:
    """The numpy-driven estimator texval used before the Dr.Jit one (state: the Mitsuba scenes, built once)."""

    def __init__(self, mi, scene: Scene):
        from texval.reference.convert import to_mitsuba_dict

        self.mi, self.scene = mi, scene
        self.origin = scene.camera.position
        self.ms = mi.load_dict(to_mitsuba_dict(mi, scene, self.origin, lights=True, sensor=True))
        casters = [o.index for o in scene.objects if o.casts_shadows]
        if len(casters) == len(scene.objects):
            self.shadow_scene = self.ms
        elif casters:
            self.shadow_scene = mi.load_dict(
                to_mitsuba_dict(mi, scene, self.origin, objects=casters, lights=False, sensor=False)
            )
        else:
            self.shadow_scene = None
        self.shadow_ids = None if self.shadow_scene is None else ObjectIds(mi, self.shadow_scene)
        self.opq = opacity_objects(scene)
        byid = {e.id(): e for e in self.ms.emitters()}
        self.lights = [(lt, byid[f"light{i}"]) for i, lt in enumerate(scene.lights)]

    def sample(self, rng, m: int = 1) -> np.ndarray:
        """``m`` samples per pixel at uniform positions: their sum, radiance (H*W, 3) float64."""
        mi, scene = self.mi, self.scene
        w, h = scene.camera.width, scene.camera.height
        npix = w * h
        n = npix * m
        k = np.tile(np.arange(npix), m)
        u = rng.random((2, n))
        film = mi.Point2f(
            mi.Float(((k % w + u[0]) / w).astype(np.float32)), mi.Float(((k // w + u[1]) / h).astype(np.float32))
        )
        ray, _ = self.ms.sensors()[0].sample_ray(0.0, 0.5, film, mi.Point2f(0.5, 0.5))
        o = np.array(ray.o, dtype=np.float32).T
        d = np.array(ray.d, dtype=np.float32).T
        maxt = np.broadcast_to(np.array(ray.maxt, dtype=np.float32), (n,))
        # emission is added at every hit visited (Mitsuba's path semantics: a
        # null-lobe continuation carries weight 1, and the emitter of the
        # shape is independent of its mask)
        emitted = np.zeros((n, 3))
        fo, fd, fm, trans = primary_surface(mi, self.ms, o, d, maxt, rng=rng, emission=emitted)
        si = self.ms.ray_intersect(make_ray(mi, fo, fd, fm))
        valid_dr = si.is_valid()
        valid = np.array(valid_dr, dtype=bool)
        out = emitted
        if not valid.any():
            return out.reshape(m, npix, 3).sum(axis=0)
        bsdf = si.bsdf()
        ctx = mi.BSDFContext()
        scale = np.where(valid, 1.0 / np.maximum(1.0 - trans.astype(np.float64), 1e-12), 0.0)
        sel = np.flatnonzero(valid)
        for lt, em in self.lights:
            ds, wt = em.sample_direction(si, mi.Point2f(0.5, 0.5), valid_dr)
            f = bsdf.eval(ctx, si, si.to_local(ds.d), valid_dr)
            c = np.array(f, dtype=np.float64).T * np.array(wt, dtype=np.float64).T
            c = np.where(np.isfinite(c), c, 0.0)
            if lt.casts_shadows and self.shadow_scene is not None:
                live = sel[np.any(c[sel] > 0, axis=1)]
                T = np.zeros(n)
                if len(live):
                    so, sd, sm = shadow_rays(mi, si, lt, self.origin)
                    T[live], _ = transmittance(
                        mi, self.shadow_scene, so[live], sd[live], sm[live], light_target(lt, self.origin),
                        ids=self.shadow_ids,
                    )
                c *= T[:, None]
            out += c * scale[:, None]
        return out.reshape(m, npix, 3).sum(axis=0)


def render_numpy_direct(scene: Scene, *, spp_per_pass: int, passes: int, seed0: int = 0):
    """``(mean, var_of_mean, spp)`` of the old estimator, passes combined as before."""
    from texval.reference.passes import reference_with_variance
    from texval.reference.variants import mitsuba

    mi = mitsuba()
    est = NumpyEstimator(mi, scene)
    w, h = scene.camera.width, scene.camera.height
    spp = int(spp_per_pass)
    batch = max(1, (1 << 20) // (w * h))

    def one(seed):
        rng = np.random.default_rng(seed)
        acc = np.zeros((w * h, 3))
        done = 0
        while done < spp:
            m = min(spp - done, batch)
            acc += est.sample(rng, m)
            done += m
        return (acc / spp).reshape(h, w, 3), spp

    return reference_with_variance(one, passes, seed0=seed0)
