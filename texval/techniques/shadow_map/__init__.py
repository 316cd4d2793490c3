"""Shadow maps: the contract's ``lights`` entries, the sweep over the bias axis, the regression cases.

``texval compare`` scores each light that casts shadows (or ``--light``) on
the reference's receiver pixels against one warm raster frame
(:mod:`.evaluate`; directional lights with cascades also get
``shimmer_rate``, ``--shimmer``); ``texval sweep`` crosses backend x light x
resolution x slope bias x normal offset x filter x depth format x bias mode x
cascade settings x moment prefilter, each unit evaluating the whole bias
axis from one map (:mod:`.sweep`), and writes ``sweep.csv``,
``summary.json`` and the images of :mod:`.report` (the engine techniques' sections:
:mod:`.report_engines`); ``texval bench`` runs :data:`SUITE` and
:data:`SUITE_ENGINES`; ``texval score`` grades an engine's ``--visibility I=FILE``
images (and shows its ``--shaded FILE``) with the same entry code
(:func:`texval.techniques.shadow_map.evaluate.external_frame`).
"""

from __future__ import annotations

import os
from dataclasses import asdict, replace

from texval.errors import OptionError
from texval.techniques.base import BenchCase, Contribution, TechniqueBase
from texval.techniques.shadow_map.config import DEFAULT_BIAS, LIGHT_MAPS, ShadowMapConfig, ShadowReferenceConfig, requirement

#: The reference settings of the shadow units (:func:`texval.reference.cache.cached_reference`).
SHADOW_REFERENCE = {"shaded": True, "spp": 1, "origin": "camera"}

#: (scene, backend, resolution, bias, filter, quick): ``bias`` a float, "default" (:func:`default_bias`) or "fixed" (pyrender).
SUITE = [
    ("spot_cube", "moderngl", 2048, "default", "none", True),
    ("spot_cube", "moderngl", 1024, 0.04, "pcf3", False),
    ("spot_cube", "pyrender", 2048, "fixed", "pyrender", True),
    ("directional_cube", "moderngl", 2048, "default", "none", True),
    ("directional_cube", "moderngl", 2048, 0.02, "hw", False),
    ("directional_cube", "pyrender", 2048, "fixed", "pyrender", False),
    ("point_ring", "moderngl", 2048, "default", "none", True),
    ("point_ring", "moderngl", 1024, 0.04, "pcf3", False),
    ("grazing", "moderngl", 2048, 0.06, "none", False),
    ("grazing", "pyrender", 2048, "fixed", "pyrender", False),
    ("thin_caster", "moderngl", 2048, "default", "none", False),
    ("thin_caster", "pyrender", 2048, "fixed", "pyrender", False),
]
#: The techniques engines ship (bias modes, cascades, moment maps): (scene, backend, resolution, bias, filter, quick, further settings of ShadowMapConfig).
SUITE_ENGINES = [
    ("outdoor", "moderngl", 1024, 0.05, "none", False, {"cascades": 4, "split": "practical:0.75"}),
    ("grazing", "moderngl", 1024, 1e-4, "none", False, {"bias_mode": "receiver-plane"}),
    ("stacked", "moderngl", 1024, 0.02, "vsm", True, {"filter_radius": 2.0}),
]

#: Cases of backends with their own settings: (scene, backend, resolution, that backend's settings, quick). three.js:
#: its out-of-the-box settings (frustum "default": three's shadow cameras; 512 texels, PCF, bias 0) in the quick set, its
#: fitted maps, and both faces in the map at about its critical shadow.bias (docs/backends/threejs.md).
OWN_SUITE = [
    ("spot_cube", "threejs", 512, {"frustum": "default"}, True),
    ("spot_cube", "threejs", 2048, {"shadow_side": "double", "bias": -0.0015}, False),
    ("point_ring", "threejs", 1024, {}, False),
    ("directional_cube", "threejs", 2048, {}, False),
    ("grazing", "threejs", 2048, {"shadow_side": "double", "bias": -0.0046}, False),
    # Babylon.js's out-of-the-box ShadowGenerator (no filter, bias 0.00005, its own light frusta) at 512 texels
    ("spot_cube", "babylon", 512, {"frustum": "default"}, True),
    # Babylon.js's PCSS (contact hardening) on a directional light (on spot lights it is unsupported) and its
    # CascadedShadowGenerator on outdoor's long view
    ("directional_cube", "babylon", 2048, {"filter": "pcss", "bias": 0.001}, False),
    ("outdoor", "babylon", 1024, {"cascades": 4, "bias": 0.0005}, False),
]


def own_case_name(scene, backend, resolution, settings) -> str:
    text = ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted(settings.items())) or "texval-defaults"
    return f"{scene}/{backend}/R{resolution}/{text}"


def default_bias() -> float:
    """:data:`DEFAULT_BIAS`, or ``TEXVAL_DEFAULT_BIAS`` when set (the bench's regression knob)."""
    text = os.environ.get("TEXVAL_DEFAULT_BIAS")
    if text is None:
        return DEFAULT_BIAS
    try:
        v = float(text)
    except ValueError:
        raise OptionError("TEXVAL_DEFAULT_BIAS", f"{text!r} is not a number") from None
    if not (v == v and abs(v) != float("inf")):
        raise OptionError("TEXVAL_DEFAULT_BIAS", f"{text!r} is not a finite number")
    return v


def case_name(scene, backend, resolution, bias, filt, more=None) -> str:
    b = bias if isinstance(bias, str) else f"{bias:g}"
    tail = "".join(f"/{k}={v:g}" if isinstance(v, float) else f"/{k}={v}" for k, v in (more or {}).items())
    return f"{scene}/{backend}/R{resolution}/bias={b}/{filt}{tail}"


def setting_text(e: dict) -> str:
    """The bias-mode, cascade and moment-map settings of a summary entry that differ from their defaults, as a short text (" receiver-plane")."""
    d = ShadowMapConfig()
    parts = []
    if e.get("bias_mode", d.bias_mode) != d.bias_mode:
        parts.append(str(e["bias_mode"]))
    if (e.get("cascades") or 1) > 1:
        parts.append(f"{e['cascades']} cascades {e.get('split')} {e.get('cascade_fit')} blend {e.get('cascade_blend'):g} "
                     f"bias {e.get('cascade_bias')}")
    if e.get("filter") in ("vsm", "evsm", "msm"):
        parts.append(f"radius {e.get('filter_radius', d.filter_radius):g} A {e.get('light_bleeding_reduction', 0.0):g}")
    return "".join(f" {p}" for p in parts)


class ShadowMap(TechniqueBase):
    name = "shadow_map"
    title = "Shadow maps"
    result_key = "lights"
    configs = (ShadowMapConfig, ShadowReferenceConfig)
    entry_id = "index"
    entry_label = "light"
    sweep_csv = "sweep.csv"
    always = True
    absent = sweep_absent = "no light that casts shadows"
    score_options = ("--visibility", "--shaded")
    #: Allowed worsening per bench metric: new <= old * (1 + rel) + abs.
    bench_tolerances = {
        "acne_rate": {"abs": 0.0005, "rel": 0.25},
        "leak_rate": {"abs": 0.001, "rel": 0.25},
        "boundary_error_px": {"abs": 0.05, "rel": 0.25},
        # the moment maps' regression: light inside shadows (vsm R=2 on stacked at 1024 texels: about 1e-3)
        "light_bleeding_mean": {"abs": 0.0005, "rel": 0.25},
    }

    def variants(self) -> tuple:
        return tuple({"light": t} for t in (*LIGHT_MAPS, "area"))

    def requires(self, light: str = "spot", **settings):
        return requirement(light, **settings)

    def check(self, session) -> None:
        session.lights  # noqa: B018 - checks --light
        # the fractional keys (edge_mae, edge_flip, light bleeding by depth complexity) need the reference's
        # sub-pixel grid and caster counts
        grading = session.config(ShadowReferenceConfig)
        session.reference_options.update(supersample=grading.reference_supersample, depth_complexity=True)
        if grading.shimmer == "on" and session.backend != "moderngl":
            raise OptionError("--shimmer", f"on is measured with moderngl only, not {session.backend}")
        if grading.shimmer == "on" and not any(session.scene.lights[i].type == "directional" for i in session.lights):
            raise OptionError("--shimmer", f"on applies to directional lights; scene {session.scene.name!r} measures none")

    def select_lights(self, scene, light: int | None) -> list[int]:
        """Every delta light that casts shadows, or just ``light`` (:func:`texval.techniques.shadow_map.lights.select_lights`)."""
        from texval.techniques.shadow_map.lights import select_lights

        return select_lights(scene, light)

    def applies(self, session) -> bool:
        return bool(session.lights)  # every result has "lights" all the same (always), empty without one

    def unsupported_entries(self, session, reason: str) -> list:
        sc = session.scene
        return self.tagged([{"index": i, "type": sc.lights[i].type, "status": "unsupported", "reason": reason} for i in session.lights])

    def engines_table(self):
        """The engines table of ``texval engines`` (:mod:`.engines`)."""
        from texval.techniques.shadow_map import engines

        return engines

    def compare(self, session) -> Contribution:
        from texval.techniques.shadow_map.evaluate import add_shimmer, entries, frames, timing, write_outputs

        if not session.lights:
            return Contribution(entries={"lights": []})
        ref, ras = frames(session)
        maps: dict = {}  # per light, the FLIP map edge_flip averages (written by write_outputs)
        with session.step("metrics"):  # the step a library's failure names (flip-evaluator, scipy)
            lights = entries(session, ref, ras, maps)
        with session.step("shimmer"):
            shimmer_ms = add_shimmer(session, lights, ref, ras)

        def write(d, result):
            write_outputs(d, session.scene, result, ref, ras, maps)

        versions = {k: v for k, v in ras.meta.get("versions", {}).items() if k in ("three", "babylon")}
        tm = timing(ref, ras)
        for k in ("supersample", "caster_count"):  # the reference's extra passes for the fractional keys
            if k in ref.timing_ms:
                tm[f"reference_{k}"] = round(float(ref.timing_ms[k]), 3)
        settings = ras.meta.get("settings")
        if settings is None:
            settings = session.raster_settings().to_dict()
        if shimmer_ms is not None:
            tm["shimmer"] = round(shimmer_ms, 3)
        grading = session.config(ShadowReferenceConfig)
        settings = {**settings, "reference_supersample": grading.reference_supersample, "shimmer": grading.shimmer}
        return Contribution(entries={"lights": self.tagged(lights)}, timing_ms=tm, versions=versions, settings_replace=settings,
                            write=write)

    # -- score (images rendered elsewhere) ---------------------------------------
    def check_score(self, session, inputs) -> None:
        """The lights of the ``--visibility`` images (each once, in range, casting shadows, not an area light) and
        every image read and checked (size, channels, values), before the reference renders."""
        from texval.kit.images import read_input_image
        from texval.scenes.model import is_area_light
        from texval.techniques.shadow_map.evaluate import read_visibility

        sc = session.scene
        vis = [x for x in inputs if x.option == "--visibility"]
        if not vis:
            raise OptionError("--visibility", "give at least one image: --visibility I=FILE (light I's V, 1 = lit)")
        seen = {}
        for x in vis:
            if not 0 <= x.key < len(sc.lights):
                raise OptionError("--visibility", f"{x.text}: scene {sc.name!r} has {len(sc.lights)} light(s) "
                                                  f"(0 to {len(sc.lights) - 1}); {x.key} is out of range")
            if x.key in seen:
                raise OptionError("--visibility", f"{x.text}: light {x.key} already has an image ({seen[x.key]})")
            seen[x.key] = x.text
            lt = sc.lights[x.key]
            if not lt.casts_shadows:
                raise OptionError("--visibility", f"{x.text}: light {x.key} of scene {sc.name!r} has casts_shadows = false")
            if is_area_light(lt):
                raise OptionError("--visibility", f"{x.text}: light {x.key} ({lt.type}) is an area light: texval does not "
                                                  "grade area-light shadows yet")
        images = {x.key: read_visibility(x.where, x.path, sc) for x in vis}
        shaded = None
        for x in inputs:
            if x.option == "--shaded":
                shaded = read_input_image(x.path, x.where, size=(sc.camera.width, sc.camera.height), kind="rgb")
        session.resource(("shadow_map", "score_inputs"), lambda: {"visibility": images, "shaded": shaded,
                                                                  "files": {x.key: x.path.name for x in vis}})
        session.reference_options.update(supersample=session.config(ShadowReferenceConfig).reference_supersample,
                                         depth_complexity=True)

    def score(self, session, inputs) -> Contribution:
        """The ``lights`` entries of the given images, scored by :func:`texval.techniques.shadow_map.entry.light_entry` (as ``compare``)."""
        from texval.techniques.shadow_map.entry import light_entry
        from texval.techniques.shadow_map.evaluate import external_frame, write_outputs

        given = session.resource(("shadow_map", "score_inputs"), lambda: None)
        lights = sorted(given["visibility"])
        session.say(f"reference: exact visibility for {len(lights)} light(s) at "
                    f"{session.scene.camera.width}x{session.scene.camera.height}")
        ref = session.reference(lights=lights)
        ras = external_frame(ref, given["visibility"], given["shaded"])
        maps: dict = {i: {} for i in lights}  # per light, the FLIP map edge_flip averages (written by write_outputs)
        entries = [{**light_entry(session.scene, ref, ras, i, maps[i]), "visibility_file": given["files"][i]} for i in lights]

        def write(d, result):
            write_outputs(d, session.scene, result, ref, ras, maps)

        tm = {"reference": round(float(ref.timing_ms["visibility"]), 3)}
        for k in ("supersample", "caster_count"):
            if k in ref.timing_ms:
                tm[f"reference_{k}"] = round(float(ref.timing_ms[k]), 3)
        settings = {"reference_supersample": session.config(ShadowReferenceConfig).reference_supersample}
        return Contribution(entries={"lights": self.tagged(entries)}, timing_ms=tm, settings_replace=settings, write=write)

    def compare_section(self, out, result) -> str:
        from texval.techniques.shadow_map.report import compare_section

        return compare_section(out, result)

    # -- sweep ---------------------------------------------------------------------
    def _unit_lights(self, session) -> list[int]:
        return session.lights  # the delta lights (area lights are area_shadow's units)

    def units(self, session) -> list:
        """Every unit; pyrender gets one per light and resolution (its bias, filter and depth are fixed); a backend with
        its own config (three.js) one per light, resolution and combination of its config's sweep axes (one frame each).

        The technique axes (bias mode, cascades, moment prefilter) cross the
        others; a setting that does not apply to a light or filter is held at
        its default (:func:`texval.techniques.shadow_map.sweep.applicable`),
        so that no map is rendered twice under two names.
        """
        import itertools

        from texval.kit.options import options
        from texval.techniques.shadow_map.sweep import PYRENDER_FILTER, TECHNIQUE_AXES, Unit, applicable, own_filter_label

        axes = session.axes(ShadowMapConfig)
        d = ShadowMapConfig()
        lights = self._unit_lights(session)
        res = axes.get("resolution") or (d.resolution,)
        names = ("slope_bias", "normal_offset", "filter", "depth_format", *TECHNIQUE_AXES)
        values = [axes.get(n) or (getattr(d, n),) for n in names]
        out = []
        for b in session.backends:
            own = session.entry(b).config_class()
            if own is not None:
                own_axes, own_default = session.axes(own), own()
                own_names = [f.name for f, o in options(own) if o.sweep == "axis" and not o.shared]
                for own_values in itertools.product(*[own_axes.get(n) or (getattr(own_default, n),) for n in own_names]):
                    st = tuple(zip(own_names, own_values))
                    out += [Unit(b, l, r, 0.0, 0.0, own_filter_label(b, st), "n/a", backend_settings=st)
                            for l in lights for r in res]
                continue
            if b == "pyrender":
                out += [Unit(b, l, r, 0.0, 0.0, PYRENDER_FILTER, "fixed") for l in lights for r in res]
                continue
            for l in lights:
                lt = session.scene.lights[l].type
                for r in res:
                    for combo in itertools.product(*values):
                        u = Unit(b, l, r, **applicable(dict(zip(names, combo)), lt))
                        if u not in out:
                            out.append(u)
        return out

    def check_sweep(self, session) -> None:
        """Refuse, before anything renders, axes that combine into a map the renderer cannot make, or that apply to no light."""
        from texval.kit.options import flag
        from texval.techniques.shadow_map.sweep import CASCADE_AXES, MOMENT_AXES

        axes = session.axes(ShadowMapConfig)
        d = ShadowMapConfig()
        self.reference_supersample(session)  # OptionError naming --reference-supersample
        for u in self.units(session):
            if u.backend != "pyrender" and not u.backend_settings:  # a backend config's unit has no map of ours
                u.config(d.bias)  # OptionError naming the option (a bias mode with a moment map, cascades with vsm, ...)
        lights = self._unit_lights(session)
        directional = [l for l in lights if session.scene.lights[l].type == "directional"]
        given = {k for k, v in axes.items() if v is not None and tuple(v) != (getattr(d, k),)}
        for k in ("cascades", *CASCADE_AXES):
            if k in given and not directional:
                raise OptionError(flag(ShadowMapConfig, k), f"applies to directional lights only; the swept lights of scene "
                                  f"{session.scene.name!r} are {', '.join(sorted({session.scene.lights[l].type for l in lights}))}")
        for k in CASCADE_AXES:
            if k in given and not any(c > 1 for c in (axes.get("cascades") or (d.cascades,))):
                raise OptionError(flag(ShadowMapConfig, k), "applies to cascaded maps only: give --cascades above 1")
        from texval.rasterized.config import MOMENT_FILTERS

        for k in MOMENT_AXES:
            if k in given and not any(f in MOMENT_FILTERS for f in (axes.get("filter") or (d.filter,))):
                raise OptionError(flag(ShadowMapConfig, k), f"applies to the moment maps only: give --filter {'|'.join(MOMENT_FILTERS)}")

    def bias_axis(self, session, units) -> tuple[list, dict]:
        """The bias axis and its record (``summary.json``'s ``bias_axis``): the given one, or the default derived from the reference."""
        def make():
            from texval.kit.axes import parse_axis
            from texval.techniques.shadow_map.sweep import DEFAULT_BIAS_COUNT, DEFAULT_BIAS_START, DEFAULT_BIAS_TOP_MIN, default_bias_axis

            biases = session.axes(ShadowMapConfig).get("bias")
            if biases is not None:
                text = session.axis_texts.get(ShadowMapConfig, {}).get("bias")
                return [float(b) for b in biases], ({"spec": text, "derived": False} if text is not None
                                                    else {"derived": False, "values": len(biases)})
            axis_units = [u for u in units if not u.backend_settings]  # a backend's own bias is one of its axes
            if axis_units:
                unit_lights = sorted({u.light for u in axis_units})
                ref = self.reference(session, unit_lights)
                axis, record = default_bias_axis(session.scene, ref, unit_lights,
                                                 session.axes(ShadowMapConfig).get("resolution") or (ShadowMapConfig().resolution,),
                                                 {u.bias_mode for u in axis_units})
                return [float(b) for b in axis], record
            text = f"log:{DEFAULT_BIAS_START:g}:{DEFAULT_BIAS_TOP_MIN:g}:{DEFAULT_BIAS_COUNT}"
            return [float(b) for b in parse_axis("--bias", text)], {"spec": text, "derived": False, "rule": "no shadow units"}

        return session.resource(("shadow_map", "bias_axis"), make)

    def reference_supersample(self, session) -> int:
        """K of the sweep reference's V*_ss grid: ``--reference-supersample`` of the sweep, else the default."""
        v = session.axes(ShadowReferenceConfig).get("reference_supersample")
        if v is None:
            return session.config(ShadowReferenceConfig).reference_supersample
        return ShadowReferenceConfig(reference_supersample=v).reference_supersample

    def reference(self, session, unit_lights):
        """The units' reference (through the cache), with V*_ss on the K x K grid of ``--reference-supersample`` and the
        caster counts along each shadow ray (light bleeding by depth complexity)."""
        k = self.reference_supersample(session)

        def make():
            from texval.reference.cache import cached_reference

            return cached_reference(session.scene, lights=list(unit_lights), shaded=SHADOW_REFERENCE["shaded"],
                                    spp=SHADOW_REFERENCE["spp"], use_cache=session.use_cache, supersample=k,
                                    depth_complexity=True)[0]

        return session.resource(("shadow_map", "reference", tuple(unit_lights), k), make)

    def depends(self, session, unit) -> dict:
        biases, _ = self.bias_axis(session, self.units(session))
        settings = {"reference": {**SHADOW_REFERENCE,
                                  "supersample": self.reference_supersample(session), "depth_complexity": True}}
        # pyrender's bias is fixed and a backend config's bias is in its unit: those units do not depend on the bias axis
        if unit.backend != "pyrender" and not unit.backend_settings:
            settings["biases"] = biases
        return {"kind": "shadow", "unit": asdict(unit), "settings": settings}

    def payloads(self, session, units) -> dict:
        from texval.techniques.shadow_map.sweep import reference_payload

        if not units:
            return {}
        biases, _ = self.bias_axis(session, self.units(session))
        ref = self.reference(session, sorted({u.light for u in self.units(session)}))
        # the shimmer of cascaded units needs the reference with the camera moved sideways
        shimmering = sorted({u.light for u in units if u.cascades > 1 and u.backend != "pyrender"})
        moved = self.moved_reference(session, shimmering) if shimmering else None
        per_light = {l: {"ref": reference_payload(ref, l, moved if l in shimmering else None), "biases": biases}
                     for l in sorted({u.light for u in units})}
        return {u.key(): per_light[u.light] for u in units}

    def moved_reference(self, session, lights):
        """The reference of ``lights`` with the camera moved 1 cm sideways (through the cache), for the cascades' shimmer."""
        from texval.techniques.shadow_map.cascade_metrics import SHIMMER_STEP_M
        from texval.techniques.shadow_map.evaluate import moved_camera
        from texval.reference.cache import cached_reference

        return cached_reference(moved_camera(session.scene, SHIMMER_STEP_M), lights=list(lights), shaded=False, spp=1,
                                use_cache=session.use_cache)[0]

    def run_unit(self, session, unit, payload):
        from texval.techniques.base import UnitResult
        from texval.techniques.shadow_map.sweep import run_unit

        result = run_unit(session.scene, unit, payload["biases"], payload["ref"], self._renderer(session, unit.backend),
                          base=session.raster_settings(unit.backend))
        images, files = result.pop("images"), result.pop("files", {})
        doc = {"unit": result["unit"], "rows": result["rows"], "summary": result["summary"], "images": [e for _, e, _ in images]}
        return UnitResult(doc, {**{f"images/{name}": png for name, _, png in images}, **files})

    def _renderer(self, session, backend):
        r = session.renderer(backend)
        if not hasattr(r, "warmed"):
            r.warmed = set()
        return r

    def sweep_files(self, session, units) -> list:
        return ["sweep.csv", "summary.json", "images/index.json"]

    def write_outputs(self, session, store, units) -> None:
        """Rebuild sweep.csv, summary.json and images/index.json from the matching unit files."""
        from texval.techniques.shadow_map.predict import ACNE_TARGET, PREDICTION_FORMULA, RESIDUAL_FORMULA
        from texval.kit.io import write_json
        from texval.techniques.shadow_map.rows import SWEEP
        from texval.techniques.shadow_map.sweep import (
            AGREEMENT_FACTOR,
            TOO_MUCH_LEAK_FACTOR,
            TOO_MUCH_LEAK_GROWTH,
            backend_columns,
            own_config_entries,
        )

        out = store.out
        rows, entries, index, own = [], [], [], []
        for u in units:
            d = store.load(u.key())
            if d is None:
                continue
            rows += d["rows"]
            if u.backend_settings:  # one frame per unit: merged into one entry per map below
                own.append(d)
            else:
                entries.append(d["summary"])
            index += d["images"]
        entries += own_config_entries(own)
        SWEEP.write(out / "sweep.csv", rows, extra=backend_columns())
        scene = session.scene
        _, record = self.bias_axis(session, units)
        summary = {
            "format": 1, "scene": scene.name, "description": scene.description, "acne_target": ACNE_TARGET,
            "agreement_factor": AGREEMENT_FACTOR, "prediction_formula": PREDICTION_FORMULA + " " + RESIDUAL_FORMULA, "bias_axis": record,
            "too_much_bias_rule": {"leak_factor": TOO_MUCH_LEAK_FACTOR, "leak_growth": TOO_MUCH_LEAK_GROWTH},
            "units_done": sum(1 for u in units if store.done(u.key())), "units_total": len(units), "entries": entries,
        }
        write_json(out / "summary.json", summary)
        (out / "images").mkdir(exist_ok=True)
        write_json(out / "images" / "index.json", index)

    def sweep_section(self, out_dir, page) -> str:
        from texval.techniques.shadow_map.report import sweep_section

        return sweep_section(out_dir, page)

    def sweep_summary(self, out_dir) -> list[str]:
        """The command line's lines about a finished sweep (one per map)."""
        import json

        def num(x):
            return "-" if x is None else (f"{x:.3g}" if isinstance(x, float) else str(x))

        lines = []
        for e in json.loads((out_dir / "summary.json").read_text())["entries"]:
            head = f"texval: {e['backend']} light {e['light']} R={e['resolution']} {e['filter']}{setting_text(e)}: "
            if e.get("status") == "unsupported":
                lines.append(head + f"unsupported ({e.get('reason', '')})")
                continue
            if "critical_backend_bias" in e:
                lines.append(head + f"critical bias {num(e['critical_backend_bias'])} ({num(e['critical_bias'])} m), best bias "
                             f"{num(e['best']['backend_bias'])} ({num(e['best']['bias'])} m): acne {e['best']['acne_rate']:.4g}, "
                             f"leak {e['best']['leak_rate']:.4g} ({e['biases']} values)")
                continue
            lines.append(head + f"critical bias {num(e['critical_bias'])} (predicted {num(e['predicted_critical_bias'])}), "
                         f"best bias {num(e['best']['bias'])}: acne {e['best']['acne_rate']:.4g}, leak {e['best']['leak_rate']:.4g}")
        return lines

    def summary_tables(self, result: dict) -> list:
        rows = []
        for e in result.get("lights", []):
            if e["status"] != "ok":
                rows.append([str(e["index"]), e["type"], f"unsupported: {e['reason']}", "", "", "", "", ""])
                continue
            tw = "-" if e["texel_world"] is None else f"{e['texel_world']:.3g}"  # None: an image rendered elsewhere
            rows.append([str(e["index"]), e["type"], "ok", str(e["receiver_pixels"]), tw,
                         f"{e['acne_rate']:.5f}", f"{e['leak_rate']:.5f}", f"{e['boundary_error_px']:.3f}"])
        if not rows:
            return []
        cols = ["light", "type", "status", "receivers", "texel_world", "acne_rate", "leak_rate", "boundary_error_px"]
        return [(f"{result['scene']} - {result['backend']} - shadow maps", cols, rows)]

    # -- bench ---------------------------------------------------------------------
    def bench_info(self) -> dict:
        return {"default_bias": default_bias()}

    def bench_cases(self) -> list:
        return [BenchCase(self.name, case_name(sc, b, r, bias, f), sc,
                          {"backend": b, "resolution": r, "bias": bias, "filter": f}, quick=q)
                for sc, b, r, bias, f, q in SUITE] + [
            BenchCase(self.name, own_case_name(sc, b, r, st), sc, {"backend": b, "resolution": r, "backend_settings": st}, quick=q)
            for sc, b, r, st, q in OWN_SUITE] + [
            BenchCase(self.name, case_name(sc, b, r, bias, f, more), sc,
                      {"backend": b, "resolution": r, "bias": bias, "filter": f, "shadow": more}, quick=q)
            for sc, b, r, bias, f, q, more in SUITE_ENGINES]

    def bench_run(self, session, case, repeat: int) -> dict:
        import statistics

        from texval.techniques.shadow_map.entry import light_entry

        st = case.settings
        sc = session.scene
        if "backend_settings" in st:  # a backend with its own config (OWN_SUITE)
            settings = session.backend_settings(st["backend"], resolution=st["resolution"], **st["backend_settings"])
            extra = {"backend": st["backend"], "resolution": st["resolution"], **{f"{st['backend']}_{k}": v for k, v in
                                                                                    settings.to_dict().items() if k != "resolution"}}
        else:
            bias = default_bias() if st["bias"] == "default" else (0.0 if st["bias"] == "fixed" else float(st["bias"]))
            filt = "none" if st["backend"] == "pyrender" else st["filter"]
            cfg = replace(session.config(ShadowMapConfig), resolution=st["resolution"], bias=bias, filter=filt, **st.get("shadow", {}))
            settings = session.raster_settings(st["backend"]).with_(**{k: v for k, v in cfg.to_dict().items() if k != "cull"})
            extra = {"backend": st["backend"], "resolution": st["resolution"], "bias": bias if st["bias"] != "fixed" else "fixed",
                     "filter": st["filter"], **st.get("shadow", {})}
        lights = [i for i, lt in enumerate(sc.lights) if lt.casts_shadows]
        # the pixel-centre reference alone (no sub-pixel grid or caster counts): its cost is the calibration's
        ref = session.reference(lights=lights, shaded=False, options={})
        r = session.renderer(st["backend"])
        r.render(sc, settings, lights=lights)  # warm-up (shader compilation)
        frames = [r.render(sc, settings, lights=lights) for _ in range(repeat)]
        ms = statistics.median(f.timing_ms["frame"] for f in frames)
        tms = statistics.median(f.timing_ms.get("technique", f.timing_ms["frame"]) for f in frames)
        return {"entries": [light_entry(sc, ref, frames[-1], i) for i in lights], "raster_ms": ms, "technique_ms": tms,
                "extra": extra}


TECHNIQUE = ShadowMap()
