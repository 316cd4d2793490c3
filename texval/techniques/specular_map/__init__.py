"""Specular maps: every ``glossy`` object, judged on radiance against the noisy reference.

The lighting pass evaluates f = (1 - s) albedo / pi + s f_ggx (``brdf.glsl``),
with s from the specular map; the test image is the session's shadow-mapped
frame (shared with the shadow technique), scored on the pixels where both
renderers see a glossy object, eroded by one pixel
(:func:`texval.techniques.radiance.region`). The entry's keys are
:func:`texval.techniques.radiance.image_entry`'s.
"""

from __future__ import annotations

from texval.techniques.base import BenchCase, Contribution, TechniqueBase
from texval.techniques.radiance import RadianceConfig


class SpecularMap(TechniqueBase):
    name = "specular_map"
    title = "Specular maps"
    result_key = "images"
    entry_technique = "specular_map"
    configs = (RadianceConfig,)
    entry_id = "technique"
    absent = "no textured technique"
    entry_label = "technique"
    bench_tolerances = {"mae": {"abs": 2e-4, "rel": 0.25}, "significant_share": {"abs": 0.01, "rel": 0.25}}

    def requires(self, **variant):
        """Specular maps on the scene format's glossy BRDF."""
        from texval.rasterized.capabilities import Requirement

        return Requirement((("map", "specular"),))

    def objects(self, scene) -> list[int]:
        return [o.index for o in scene.objects if scene.material_of(o).type == "glossy"]

    def applies(self, session) -> bool:
        return bool(self.objects(session.scene))

    def prepare(self, session) -> None:
        from texval.techniques.radiance import region, shared, unsupported

        if unsupported(session, self, self.objects(session.scene)) is not None:
            return
        ref = session.reference()
        ras = session.raster(warm=not session.entry().self_warming)
        shared(session).register(self.name, ras.shaded, region(ref.object_id, ras.object_id, self.objects(session.scene)))

    def compare(self, session) -> Contribution:
        from texval.techniques.radiance import finish_entry, shared, unsupported, write_images

        objs = self.objects(session.scene)
        u = unsupported(session, self, objs)
        if u is not None:
            return Contribution(entries={"images": [u]})
        sh = shared(session)
        rad = sh.reference()
        img, mask = sh.tests[self.name]
        maps: dict = {}  # the FLIP map flip_mean averages, for write_images
        e = finish_entry(self.entry_technique, objs, rad, img, mask, {}, maps)

        def write(d, result):
            sh.write_reference(d, session.scene, result)
            write_images(d, session.scene, result, e, rad, img, mask, maps)

        return Contribution(entries={"images": [e]}, timing_ms=sh.timing(), write=write)

    def summary_tables(self, result: dict) -> list:
        from texval.techniques.radiance import SUMMARY_COLUMNS, SUMMARY_TITLE, summary_rows

        rows = summary_rows(result, self.entry_technique, None)
        return [(SUMMARY_TITLE, SUMMARY_COLUMNS, rows)] if rows else []

    def compare_section(self, out, result) -> str:
        from texval.techniques.radiance_report import technique_section

        return "\n".join(technique_section(out, e, result) for e in result.get("images", []) if e["technique"] == self.entry_technique)

    def bench_cases(self) -> list:
        return [BenchCase(self.name, "specular_tiles/specular_map/spp=128", "specular_tiles", {"reference_spp": 128}, quick=True)]

    def bench_measure(self, session, repeat: int):
        """The frame (warm, ``repeat`` times) and its scored pixels: (image, mask, extra, raster ms, technique ms)."""
        import statistics

        from texval.techniques.radiance import region

        ref = session.reference()
        session.raster(warm=True)
        frames = [session.renderer().render(session.scene, session.raster_settings(), lights=session.lights) for _ in range(repeat)]
        ras = frames[-1]
        mask = region(ref.object_id, ras.object_id, self.objects(session.scene))
        return (ras.shaded, mask, {}, statistics.median(f.timing_ms["frame"] for f in frames),
                statistics.median(f.timing_ms["technique"] for f in frames))

    def bench_run(self, session, case, repeat: int) -> dict:
        from texval.techniques.radiance import radiance_bench

        return radiance_bench(self, session, case, repeat)


TECHNIQUE = SpecularMap()
