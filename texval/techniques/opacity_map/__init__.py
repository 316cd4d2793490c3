"""Opacity maps: every object whose material has an ``opacity`` map, its coverage and its cut-out shadows.

The rasterizer alpha-tests at ``--alpha-threshold`` in the G-buffer and
lighting passes and, with ``--shadow-alpha on``, in the depth pass
(:class:`~texval.techniques.opacity_map.config.OpacityMapConfig`). The
``images`` entry adds ``coverage_error`` (the share of the cut-out objects'
silhouette whose visible surface differs from the reference's), ``shadows``
(per light, acne and leak rates on the receivers behind cut-out casters)
and ``counterpart`` (the same with ``shadow_alpha`` flipped: the classic
bug, solid shadows). Scored pixels: the cut-out objects' full silhouette and
the receivers behind them, eroded by one pixel.
"""

from __future__ import annotations

import numpy as np

from texval.techniques.base import BenchCase, Contribution, TechniqueBase
from texval.techniques.opacity_map.config import OpacityMapConfig
from texval.techniques.radiance import RadianceConfig


class OpacityMap(TechniqueBase):
    name = "opacity_map"
    title = "Opacity maps"
    result_key = "images"
    entry_technique = "opacity_map"
    configs = (OpacityMapConfig, RadianceConfig)
    entry_id = "technique"
    absent = "no textured technique"
    entry_label = "technique"
    bench_tolerances = {"coverage_error": {"abs": 0.001, "rel": 0.25}, "acne_rate": {"abs": 0.0005, "rel": 0.25},
                        "leak_rate": {"abs": 0.001, "rel": 0.25}}

    def requires(self, **variant):
        """Opacity maps that cut out surfaces in the shaded image (not only in the shadow maps)."""
        from texval.rasterized.capabilities import Requirement

        return Requirement((("map", "opacity"),))

    def objects(self, scene) -> list[int]:
        return [o.index for o in scene.objects if scene.material_of(o).opacity is not None]

    def applies(self, session) -> bool:
        return bool(self.objects(session.scene))

    def measure(self, session):
        """The cut-out objects' coverage and shadows on the session's frames: (test image, mask, extra keys, images)."""
        from texval.techniques.radiance import eroded, light_shadow_entries

        scene = session.scene
        objs = self.objects(scene)
        ref = session.reference()
        settings = session.raster_settings()
        ras = session.raster(warm=not session.entry().self_warming)
        other = session.raster(settings.with_(shadow_alpha=not settings.shadow_alpha))
        solid = session.renderer().gbuffer(scene, settings.with_(alpha_threshold=0.0))[2]
        footprint = np.isin(solid, objs) | np.isin(ref.object_id, objs)
        behind = np.zeros(footprint.shape, bool)
        for lf in ref.lights:
            behind |= lf.receivers & lf.extra["cutout_shadowed"]
        lights = session.lights
        extra = {
            "alpha_threshold": settings.alpha_threshold,
            "shadow_alpha": settings.shadow_alpha,
            "coverage_error": _coverage_error(ref.object_id, ras.object_id, footprint) if footprint.any() else None,
            **({} if footprint.any() else {"coverage_error_reason": "no cut-out object is in the view"}),
            "footprint_pixels": int(footprint.sum()),
            "shadows": light_shadow_entries(scene, ref, ras, lights),
            "counterpart": {"shadow_alpha": not settings.shadow_alpha, "shadows": light_shadow_entries(scene, ref, other, lights)},
        }
        images = {
            "raster": ras.shaded, "counterpart": other.shaded,
            "visibility": {lf.index: lf.visibility for lf in ras.lights},
            "counterpart_visibility": {lf.index: lf.visibility for lf in other.lights},
            "reference_visibility": {lf.index: lf.visibility for lf in ref.lights},
            "behind": {lf.index: lf.receivers & lf.extra["cutout_shadowed"] for lf in ref.lights},
            "footprint": footprint, "ref_ids": ref.object_id, "ras_ids": ras.object_id,
        }
        return ras.shaded, eroded(footprint | behind), extra, images

    def prepare(self, session) -> None:
        from texval.techniques.radiance import shared, unsupported

        if unsupported(session, self, self.objects(session.scene)) is not None:
            return
        img, mask, extra, images = self.measure(session)
        session.resource(("opacity_map", "measure"), lambda: (extra, images))
        shared(session).register(self.name, img, mask)

    def compare(self, session) -> Contribution:
        from texval.techniques.radiance import finish_entry, shared, unsupported, write_images

        scene = session.scene
        objs = self.objects(scene)
        u = unsupported(session, self, objs)
        if u is not None:
            return Contribution(entries={"images": [u]})
        sh = shared(session)
        rad = sh.reference()
        img, mask = sh.tests[self.name]
        extra, images = session.resource(("opacity_map", "measure"), None)
        maps: dict = {}  # the FLIP map flip_mean averages, for write_images
        e = finish_entry(self.entry_technique, objs, rad, img, mask, extra, maps)

        def write(d, result):
            sh.write_reference(d, scene, result)
            write_images(d, scene, result, e, rad, img, mask, maps)
            write_opacity_images(d, result, images, rad)

        return Contribution(entries={"images": [e]}, timing_ms=sh.timing(), write=write)

    def summary_tables(self, result: dict) -> list:
        from texval.techniques.radiance import SUMMARY_COLUMNS, SUMMARY_TITLE, summary_rows

        rows = summary_rows(result, self.entry_technique, _notes)
        return [(SUMMARY_TITLE, SUMMARY_COLUMNS, rows)] if rows else []

    def compare_section(self, out, result) -> str:
        from texval.techniques.radiance_report import technique_section

        return "\n".join(technique_section(out, e, result) for e in result.get("images", []) if e["technique"] == self.entry_technique)

    def bench_cases(self) -> list:
        return [BenchCase(self.name, "fence/opacity_map/shadow-alpha=on", "fence", {"config": {"shadow_alpha": True}}, quick=True),
                BenchCase(self.name, "fence/opacity_map/shadow-alpha=off", "fence", {"config": {"shadow_alpha": False}})]

    def bench_run(self, session, case, repeat: int) -> dict:
        """Coverage and cut-out shadows (no radiance reference: the transparent estimator is the slow part)."""
        import statistics

        ms = []
        ras = None
        session.raster(warm=True)  # compilation outside the timing
        for _ in range(repeat):
            ras = session.renderer().render(session.scene, session.raster_settings(), lights=session.lights)
            ms.append(float(ras.timing_ms["frame"]))
        _, _, extra, _ = self.measure(session)
        shadows = extra["shadows"]
        entry = {"technique": self.entry_technique, "status": "ok", "coverage_error": extra["coverage_error"],
                 "acne_rate": max((x["acne_rate"] for x in shadows), default=0.0),
                 "leak_rate": max((x["leak_rate"] for x in shadows), default=0.0)}
        return {"entries": [entry], "raster_ms": statistics.median(ms),
                "technique_ms": float(ras.timing_ms.get("technique", ras.timing_ms["frame"]))}


def _notes(e, g) -> str:
    sh = "; ".join(f"L{s_['light']} acne {g(s_['acne_rate'])} leak {g(s_['leak_rate'])}" for s_ in e["shadows"])
    cp = "; ".join(f"L{s_['light']} acne {g(s_['acne_rate'])} leak {g(s_['leak_rate'])}" for s_ in e["counterpart"]["shadows"])
    return (f"coverage error {g(e['coverage_error'])}; behind cut-outs, shadow-alpha {'on' if e['shadow_alpha'] else 'off'}: {sh}"
            f" | {'on' if e['counterpart']['shadow_alpha'] else 'off'}: {cp}")


def _coverage_error(ref_ids, ras_ids, footprint) -> float:
    from texval.techniques.radiance import coverage_error

    return coverage_error(ref_ids, ras_ids, footprint)


def write_opacity_images(out, result: dict, im: dict, reference) -> list:
    """The overlays of the shadows behind the cut-outs (``--shadow-alpha`` on and off) and the coverage image."""
    from texval.kit.images import exposure, overlay, write_png
    from texval.techniques.radiance import opacity_error_masks

    ex = exposure(reference.mean, float64=True)
    files = []
    for which in ("visibility", "counterpart_visibility"):
        for i, v in im[which].items():
            m = opacity_error_masks(im["reference_visibility"][i], v, im["behind"][i])
            on = result["settings"]["shadow_alpha"] if which == "visibility" else not result["settings"]["shadow_alpha"]
            base = im["raster"] if which == "visibility" else im["counterpart"]
            files.append(write_png(out / f"opacity_shadow_alpha_{'on' if on else 'off'}_L{i}.png",
                                   overlay(np.nan_to_num(base), m["acne"], m["leak"], exposure=ex)))
    cov = np.zeros(im["footprint"].shape + (3,), np.uint8)
    cov[im["footprint"]] = (70, 70, 70)
    cov[im["footprint"] & (im["ref_ids"] != im["ras_ids"])] = (255, 60, 200)
    files.append(write_png(out / "opacity_coverage.png", cov))
    return files


TECHNIQUE = OpacityMap()
