"""Light maps: planes and meshes with texture coordinates and a plain diffuse material, baked by Mitsuba.

Only with ``--lightmap-resolution R`` (texels per metre,
:class:`~texval.techniques.light_map.config.LightmapConfig`): every
light-mappable object (:func:`texval.reference.lightmap.lightmappable`) is
baked (irradiance at each texel centre, exact shadows, cached) and drawn as
albedo x map / pi with ``--lightmap-filter``; the other objects keep the
session's dynamic shadow-mapped frame. The ``images`` entry (``technique:
"lightmap"``) adds ``edge_mae`` (within 3 px of a reference shadow edge),
the bake's cost and ``bake_frame_ratio`` (the bake in frames of dynamic
shadow mapping). ``texval sweep --lightmap-resolution LIST
--lightmap-filter LIST`` writes ``lightmap.csv`` (:mod:`.sweep`).
"""

from __future__ import annotations

from texval.errors import OptionError
from texval.kit.options import flag
from texval.techniques.base import BenchCase, Contribution, TechniqueBase
from texval.techniques.light_map.config import LightmapConfig
from texval.techniques.radiance import RadianceConfig

NO_OBJECT = "has no object to light-map (a plane or mesh with texture coordinates and a diffuse material without opacity)"


class LightMap(TechniqueBase):
    name = "light_map"
    title = "Light maps"
    result_key = "images"
    entry_technique = "lightmap"
    configs = (LightmapConfig, RadianceConfig)
    entry_id = "technique"
    absent = "no textured technique"
    entry_label = "technique"
    sweep_csv = "lightmap.csv"
    bench_tolerances = {"mae": {"abs": 2e-4, "rel": 0.25}, "edge_mae": {"abs": 0.002, "rel": 0.25}}

    def requires(self, **variant):
        """A light map (the baked irradiance texture) in the shading pass."""
        from texval.rasterized.capabilities import Requirement

        return Requirement((("map", "light-map"),))

    def objects(self, scene) -> list[int]:
        from texval.reference.lightmap import lightmappable

        return lightmappable(scene)

    def check(self, session) -> None:
        if session.config(LightmapConfig).resolution is not None and not self.objects(session.scene):
            raise OptionError(flag(LightmapConfig, "resolution"), f"scene {session.scene.name!r} {NO_OBJECT}")

    def applies(self, session) -> bool:
        return session.config(LightmapConfig).resolution is not None

    def unsupported_reason(self, session) -> str | None:
        """An area light: the bake lights the maps with point, spot and directional lights only."""
        from texval.scenes.model import is_area_light

        area = [(i, lt.type) for i, lt in enumerate(session.scene.lights) if is_area_light(lt)]
        if not area:
            return None
        which = ", ".join(f"{i} ({t})" for i, t in area)
        return (f"light maps are baked from point, spot and directional lights only, and light{'s' if len(area) > 1 else ''} "
                f"{which} of scene {session.scene.name!r} {'are area lights' if len(area) > 1 else 'is an area light'}")

    def measure(self, session, cfg=None):
        from texval.techniques.light_map.evaluate import lightmap_test

        cfg = cfg or session.config(LightmapConfig)
        ref = session.reference()
        ras = session.raster(warm=not session.entry().self_warming)
        frame_ms = float(ras.timing_ms["technique"])
        return lightmap_test(session.renderer(), session.scene, ref, ras, self.objects(session.scene), cfg, frame_ms,
                             say=session.say, use_cache=session.use_cache)

    def prepare(self, session) -> None:
        from texval.techniques.radiance import shared, unsupported

        if unsupported(session, self, self.objects(session.scene)) is not None:
            return
        shaded, reg, extra, images = self.measure(session)
        session.resource(("light_map", "measure"), lambda: (extra, images))
        shared(session).register(self.name, shaded, reg)

    def compare(self, session) -> Contribution:
        from texval.techniques.light_map.evaluate import write_lightmap_images
        from texval.techniques.radiance import finish_entry, shared, unsupported, write_images

        scene = session.scene
        objs = self.objects(scene)
        settings = {"lightmap": session.config(LightmapConfig).to_dict()}
        u = unsupported(session, self, objs)
        if u is not None:
            return Contribution(entries={"images": [u]}, settings=settings)
        sh = shared(session)
        rad = sh.reference()
        img, mask = sh.tests[self.name]
        extra, images = session.resource(("light_map", "measure"), None)
        maps: dict = {}  # the FLIP map flip_mean averages, for write_images
        e = finish_entry(self.entry_technique, objs, rad, img, mask, extra, maps)

        def write(d, result):
            sh.write_reference(d, scene, result)
            write_images(d, scene, result, e, rad, img, mask, maps)
            write_lightmap_images(d, result, images)

        return Contribution(entries={"images": [e]}, settings=settings, timing_ms=sh.timing(), write=write)

    def summary_tables(self, result: dict) -> list:
        from texval.techniques.radiance import SUMMARY_COLUMNS, SUMMARY_TITLE, summary_rows

        rows = summary_rows(result, self.entry_technique, _notes)
        return [(SUMMARY_TITLE, SUMMARY_COLUMNS, rows)] if rows else []

    def compare_section(self, out, result) -> str:
        from texval.techniques.radiance_report import technique_section

        return "\n".join(technique_section(out, e, result) for e in result.get("images", []) if e["technique"] == self.entry_technique)

    # -- sweep (texval.techniques.light_map.sweep) ------------------------------------
    def units(self, session) -> list:
        from texval.techniques.light_map.sweep import units

        return units(self, session)

    def depends(self, session, unit) -> dict:
        from texval.techniques.light_map.sweep import depends

        return depends(session, unit)

    def payloads(self, session, units) -> dict:
        from texval.techniques.light_map.sweep import payloads

        return payloads(self, session, units)

    def run_unit(self, session, unit, payload):
        from texval.techniques.light_map.sweep import run_unit

        return run_unit(self, session, unit, payload)

    def sweep_files(self, session, units) -> list:
        return ["lightmap.csv", "images/lightmap_index.json"] if units else []

    def write_outputs(self, session, store, units) -> None:
        from texval.techniques.light_map.sweep import write_lightmap_csv

        write_lightmap_csv(store, units)

    def sweep_section(self, out_dir, page) -> str:
        from texval.techniques.light_map.report import lightmap_section

        return lightmap_section(out_dir)

    # -- bench ---------------------------------------------------------------------
    def bench_cases(self) -> list:
        return [BenchCase(self.name, f"lightmap_room/light_map/R{r:g}/bilinear/spp=64", "lightmap_room",
                          {"config": {"resolution": r, "filter": "bilinear"}, "reference_spp": 64}, quick=True)
                for r in (8.0, 32.0)]

    def bench_measure(self, session, repeat: int):
        import statistics

        cfg = session.config(LightmapConfig)
        runs = [self.measure(session, cfg) for _ in range(max(1, repeat))]
        shaded, reg, extra, _ = runs[-1]
        ms = statistics.median(r[2]["raster_ms"] for r in runs)
        return shaded, reg, {"edge_mask": extra["edge_mask"]}, ms, ms

    def bench_run(self, session, case, repeat: int) -> dict:
        from texval.techniques.radiance import radiance_bench

        return radiance_bench(self, session, case, repeat)


def _notes(e, g) -> str:
    return (f"{g(e['lightmap_resolution'])} texels/m {e['lightmap_filter']}; edge mae {g(e['edge_mae'])}; "
            f"bake {g(e['bake_ms'], '.1f')} ms = {g(e['bake_frame_ratio'], '.3g')} frames")


TECHNIQUE = LightMap()
