"""Reflection maps: one ``reflectors`` entry per mirror object (cube, sphere or box-projected cube maps).

For each mirror object the Mitsuba reference (ideal mirrors at the pixel
centres, :func:`texval.reference.mirrors.render_mirror_reference`) is
compared on the pixels both renderers see as that mirror with the backend's
reflection map of ``--reflection`` (moderngl's
:class:`~texval.rasterized.reflections.ReflectionRenderer`, lit by the
scene's lights with the main view's shadow maps; three.js's ``CubeCamera``;
Babylon.js's ``ReflectionProbe``, cube or box-projected, on emissive scenes).
The result adds ``reflection_settings`` (the config and how the capture is
lit) and ``reflectors``; ``timing_ms`` adds ``reflection_reference`` and
``reflection_raster`` (sums over the mirrors). ``texval sweep`` crosses
``--reflection``, ``--cube-resolution`` and ``--probe`` (:mod:`.sweep`,
``reflect.csv``). A box-method capture point outside the proxy box is
refused before anything renders (:meth:`ReflectionMap.check`). A scene with
an area light has its reflectors ``unsupported`` (the mirror reference and
the capture are lit by point, spot and directional lights only:
:meth:`ReflectionMap.unsupported_reason`), and so does a scene with opacity
maps (the mirror reference's rays do not pass through them); the other
techniques run.
"""

from __future__ import annotations

import os

from texval.errors import OptionError
from texval.techniques.base import BenchCase, Contribution, TechniqueBase
from texval.techniques.reflection_map.config import DEFAULT_CUBE_RESOLUTION, METHODS, ReflectionConfig, requirement
from texval.techniques.support import supports_any


def default_cube_resolution() -> int:
    """:data:`DEFAULT_CUBE_RESOLUTION`, or ``TEXVAL_DEFAULT_CUBE_RESOLUTION`` when set (the bench's regression knob)."""
    text = os.environ.get("TEXVAL_DEFAULT_CUBE_RESOLUTION")
    if text is None:
        return DEFAULT_CUBE_RESOLUTION
    try:
        return int(text)
    except ValueError:
        raise OptionError("TEXVAL_DEFAULT_CUBE_RESOLUTION", f"{text!r} is not an integer") from None


class ReflectionMap(TechniqueBase):
    name = "reflection_map"
    title = "Reflection maps"
    result_key = "reflectors"
    configs = (ReflectionConfig,)
    entry_id = "object"
    entry_label = "object"
    sweep_csv = "reflect.csv"
    absent = sweep_absent = "no mirror object"
    bench_tolerances = {"mae": {"abs": 5e-4, "rel": 0.25}, "parallax_error_deg_mean": {"abs": 0.2, "rel": 0.25}}

    def variants(self) -> tuple:
        return tuple({"method": m} for m in METHODS)

    def requires(self, method: str = "cube", **settings):
        return requirement(method)

    def check(self, session) -> None:
        mirrors = session.scene.mirror_objects()
        if mirrors:
            from texval.rasterized.reflections import check_probes

            check_probes(session.scene, session.config(ReflectionConfig), mirrors)  # before anything renders or is written

    def applies(self, session) -> bool:
        return bool(session.scene.mirror_objects())

    def unsupported_reason(self, session) -> str | None:
        from texval.reference.transparency import has_opacity
        from texval.scenes.model import is_area_light

        area = [(i, lt.type) for i, lt in enumerate(session.scene.lights) if is_area_light(lt)]
        if not area:
            if has_opacity(session.scene):
                from texval.reference.mirrors import OPACITY_REASON

                return OPACITY_REASON.format(scene=session.scene.name)
            return None
        which = ", ".join(f"{i} ({t})" for i, t in area)
        return (f"reflection maps are measured with point, spot and directional lights only, and light{'s' if len(area) > 1 else ''} "
                f"{which} of scene {session.scene.name!r} {'are area lights' if len(area) > 1 else 'is an area light'} "
                "(the mirror reference and the capture do not light the surroundings with area lights)")

    def unsupported(self, session, reason: str) -> Contribution:
        rcfg = session.config(ReflectionConfig)
        return Contribution(entries={"reflection_settings": rcfg.to_dict(), "reflectors": self.unsupported_entries(session, reason)})

    def unsupported_entries(self, session, reason: str) -> list:
        method = session.config(ReflectionConfig).method
        return [{"object": k, "method": method, "status": "unsupported", "reason": reason} for k in session.scene.mirror_objects()]

    def compare(self, session) -> Contribution:
        from texval.rasterized.reflections import capture_lighting
        from texval.techniques.reflection_map.evaluate import run_reflections, write_reflection_images
        from texval.techniques.reflection_map.sweep import reflection_renderer

        scene = session.scene
        mirrors = scene.mirror_objects()
        rcfg = session.config(ReflectionConfig)
        settings = session.raster_settings()
        entries = {"reflection_settings": {**rcfg.to_dict(), "lighting": capture_lighting(scene, settings)}}
        sup = session.entry().check(self.requires(method=rcfg.method))
        if not sup:
            entries["reflectors"] = [{"object": k, "method": rcfg.method, "status": "unsupported", "reason": sup.reason} for k in mirrors]
            return Contribution(entries=entries)
        maps: dict = {}  # per mirror, the FLIP map flip_mean averages (write_reflection_images writes it)
        session.say(f"reflections: {len(mirrors)} mirror object(s), method {rcfg.method}, cube maps of {rcfg.cube_resolution} texels")
        if session.backend == "moderngl":
            items = run_reflections(scene, rcfg, renderer=reflection_renderer(session), mirrors=mirrors, shadow=settings,
                                    maps=maps)
        else:
            renderer = session.renderer()
            # a backend may refuse a scene or setting its reflections cannot stand for (babylon: lit scenes, an off-centre box probe)
            why = renderer.reflection_unsupported(scene, rcfg) if hasattr(renderer, "reflection_unsupported") else None
            if why is not None:
                entries["reflectors"] = [{"object": k, "method": rcfg.method, "status": "unsupported", "reason": why} for k in mirrors]
                return Contribution(entries=entries)
            items = run_reflections(scene, rcfg, renderer=renderer, mirrors=mirrors, maps=maps)
        entries["reflectors"] = [{**e, "status": "ok"} for e, _, _ in items]
        rr = round(sum(e["timing_ms"]["reference"] for e, _, _ in items), 3)
        ra = round(sum(e["timing_ms"]["raster"] for e, _, _ in items), 3)

        def write(d, result):
            attrs = {"scene": scene.name, "versions": result["versions"], "backend": result["backend"]}
            write_reflection_images(d, scene, attrs, items, maps)

        return Contribution(entries=entries, timing_ms={"reflection_reference": rr, "reflection_raster": ra},
                            timing_defaults={"reference": rr, "raster": ra}, write=write)

    def compare_section(self, out, result) -> str:
        from texval.techniques.reflection_map.report import compare_section

        return compare_section(out, result)

    # -- sweep ---------------------------------------------------------------------
    def check_sweep(self, session) -> None:
        if any(supports_any(self, session.entry(b)) for b in session.backends):
            self.units(session)  # validates the probe axis

    def units(self, session) -> list:
        from texval.techniques.reflection_map.sweep import reflect_units, reflection_shadow

        if not any(supports_any(self, session.entry(b)) for b in session.backends):
            return []
        axes = session.axes(ReflectionConfig)
        return reflect_units(session.scene, axes.get("method") or ("cube", "sphere", "box"), axes.get("cube_resolution") or (256,),
                             axes.get("probe") or (None,), reflection_shadow(session))

    def depends(self, session, unit) -> dict:
        from texval.techniques.reflection_map.sweep import depends

        return depends(session, unit)

    def payloads(self, session, units) -> dict:
        from texval.techniques.reflection_map.sweep import payloads

        return payloads(session, units)

    def run_unit(self, session, unit, payload):
        from texval.techniques.reflection_map.sweep import run_unit

        return run_unit(session, unit, payload)

    def sweep_files(self, session, units) -> list:
        return ["reflect.csv", "images/reflect_index.json"] if units else []

    def write_outputs(self, session, store, units) -> None:
        from texval.techniques.reflection_map.sweep import write_reflect_csv

        write_reflect_csv(store, units)

    def sweep_section(self, out_dir, page) -> str:
        from texval.techniques.reflection_map.report import reflection_section

        return reflection_section(out_dir)

    def summary_tables(self, result: dict) -> list:
        if not result.get("reflectors"):
            return []
        rs = dict(result.get("reflection_settings") or {})
        lit = rs.pop("lighting", None) or {}
        sm = lit.get("shadow_map")
        title = f"reflections ({rs.get('method')})" + (
            f"; capture lit by {len(lit['lights'])} light(s), shadow maps {sm['resolution']} texels, bias {sm['bias']:g}, filter {sm['filter']}"
            if sm else "")

        def f(x, fmt=".4f"):
            return "-" if x is None else format(x, fmt)

        rows = []
        for e in result["reflectors"]:
            if e["status"] != "ok":
                rows.append([str(e["object"]), e["method"], f"unsupported: {e['reason']}", *[""] * 8])
                continue
            rows.append([str(e["object"]), e["method"], "ok", str(e["pixels"]),
                         f"{f(e['parallax_error_deg_mean'], '.2f')} / {f(e['parallax_error_deg_p95'], '.2f')}",
                         f(e["mae"]), f(e["flip_mean"]), f(e["delta_e2000_mean"], ".2f"), str(e["self_reflection_pixels"]),
                         f(e["self_reflection_mae"]), f(e["other_mae"])])
        cols = ["object", "method", "status", "pixels", "parallax mean/p95 (deg)", "mae", "flip", "dE2000", "self px", "self mae", "other mae"]
        return [(title, cols, rows)]

    # -- bench ---------------------------------------------------------------------
    def bench_info(self) -> dict:
        return {"default_cube_resolution": default_cube_resolution()}

    def bench_cases(self) -> list:
        """cube, sphere and box on ``reflect_room`` (an emissive room); box on ``reflect_room_offset``, moderngl's and
        Babylon.js's (``settings["backend"]``, default moderngl)."""
        cases = [BenchCase(self.name, f"reflect_room/reflection_map/{m}/cube=default", "reflect_room",
                           {"method": m, "cube_resolution": "default"}, quick=True) for m in ("cube", "sphere", "box")]
        cases.append(BenchCase(self.name, "reflect_room_offset/reflection_map/box/cube=default", "reflect_room_offset",
                               {"method": "box", "cube_resolution": "default"}))
        # Babylon.js's ReflectionProbe, box-projected through the room's box (its capture at the box's centre)
        cases.append(BenchCase(self.name, "reflect_room_offset/reflection_map/box/cube=default/babylon", "reflect_room_offset",
                               {"method": "box", "cube_resolution": "default", "backend": "babylon"}))
        return cases

    def bench_run(self, session, case, repeat: int) -> dict:
        import statistics

        from texval.reference.mirrors import render_mirror_reference
        from texval.techniques.reflection_map.evaluate import reflector_entry
        from texval.techniques.reflection_map.sweep import reflection_renderer

        scene = session.scene
        c = case.settings["cube_resolution"]
        rcfg = ReflectionConfig(method=case.settings["method"], cube_resolution=default_cube_resolution() if c == "default" else int(c))
        settings = session.raster_settings() if scene.lights else None
        backend = case.settings.get("backend", "moderngl")
        if backend == "moderngl":
            r = reflection_renderer(session)

            def render(k):
                return r.render(scene, rcfg, k, settings)
        else:  # a browser backend compiles untimed inside each render_reflection
            b = session.renderer(backend)

            def render(k):
                return b.render_reflection(scene, rcfg, k)
        refs = session.resource(("reflection_map", "bench_refs"), dict)
        entries, ms, tms = [], [], []
        for k in scene.mirror_objects():
            if k not in refs:
                refs[k] = render_mirror_reference(scene, k)
            render(k)  # compilation outside the timing
            frames = [render(k) for _ in range(repeat)]
            e = reflector_entry(scene, k, refs[k], frames[-1])
            ms.append(statistics.median(f.timing_ms["frame"] for f in frames))
            tms.append(e["timing_ms"]["technique"])
            entries.append({"object": k, "status": "ok", "method": e["method"], "cube_resolution": rcfg.cube_resolution,
                            **{key: e[key] for key in ("pixels", "mae", "parallax_error_deg_mean", "parallax_error_deg_p95")}})
        return {"entries": entries, "raster_ms": sum(ms), "technique_ms": sum(tms)}


TECHNIQUE = ReflectionMap()
