"""Area-light shadows: hard maps from the light's centre, PCSS and accumulated maps, graded against V*.

``texval compare`` scores each area light (``rect``, ``disk``) that casts
shadows, or the one ``--light`` names, against the reference's V* (the
light-weighted visible fraction, ``--reference-samples`` per pixel, with its
standard error), on the receivers the reference decides. The shadow map's
``--filter`` picks the technique: ``none``, ``pcf3``, ``pcf5``, ``hw`` or
``depth-bilinear`` (a hard map from the light's centre), ``pcss`` or
``accumulate`` (:mod:`.passes`). The entries go into the result's ``lights``
list beside the delta lights', ordered by light index (:mod:`.metrics` lists
their keys, the radiance error split into its visibility and shading parts
among them); their
settings are :class:`~texval.techniques.area_shadow.config.AreaShadowConfig`'s
fields plus what each light's maps used (``settings.area_maps``).

Refused before anything renders (one line, exit 2): ``pcss`` or
``accumulate`` with a delta light to measure (they need a light with an
extent); ``--bias-mode receiver-plane`` or ``adaptive`` with
``--pcss-receiver-plane off`` or ``--accumulate-receiver-plane off``
(the taps cannot be compared with both the plane and the receiver's depth); a moment-map filter or cascades when only area lights are measured
(with delta lights too, those use them and the area lights' entries are
``unsupported`` with the reason); the same
filters in ``texval sweep`` (:meth:`AreaShadow.check_sweep`), whose area-light
units are :mod:`.sweep`'s. pyrender and three.js
report area lights ``unsupported`` with the reason (their capabilities lack area maps).
Sphere lights are unsupported in moderngl too (the maps need the light's
plane).
"""

from __future__ import annotations

from texval.errors import OptionError
from texval.techniques.area_shadow.config import AREA_TYPES, HARD_FILTERS, SOFT_FILTERS, AreaShadowConfig, requirement
from texval.techniques.base import BenchCase, Contribution, TechniqueBase

#: (scene, filter, resolution, light samples, quick) of the bench.
SUITE = [("area_soft", "pcss", 1024, 64, True), ("area_soft", "accumulate", 1024, 16, False)]


def area_lights(session) -> list[int]:
    """The area lights to measure: every area light that casts shadows, or ``--light`` when it names one."""
    from texval.scenes.model import is_area_light

    lights = session.scene.lights
    if session.light is not None:
        return [session.light] if 0 <= session.light < len(lights) and is_area_light(lights[session.light]) else []
    return [i for i, lt in enumerate(lights) if lt.casts_shadows and is_area_light(lt)]



def forward_settings(session):
    """The forward renderer's settings (moderngl's and pyrender's: the filter and bias mode these checks read), or
    None for a backend with its own config (three.js, Babylon.js), whose ``filter`` names that engine's own filters
    (Babylon's ``pcss`` is not the area lights' ``pcss``); such a backend reports area lights through its capabilities."""
    return None if session.entry().config is not None else session.raster_settings()

class AreaShadow(TechniqueBase):
    name = "area_shadow"
    title = "Area-light shadows"
    result_key = "lights"
    configs = (AreaShadowConfig,)
    entry_id = "index"
    entry_label = "light"
    absent = "no area light"
    sweep_csv = "area.csv"
    bench_tolerances = {
        "visibility_mae": {"abs": 0.002, "rel": 0.25},
        "penumbra_width_error_px": {"abs": 0.5, "rel": 0.25},
    }

    def variants(self) -> tuple:
        return tuple({"light": t} for t in AREA_TYPES)

    def requires(self, light: str = "rect", filter: str | None = None, **settings):
        return requirement(light, filter)

    def check(self, session) -> None:
        delta = session.lights  # validates --light
        area = area_lights(session)
        filt = getattr(forward_settings(session), "filter", None)
        sc = session.scene
        if filt in SOFT_FILTERS:
            if delta:
                i = delta[0]
                hint = f"; measure an area light with --light ({', '.join(map(str, area))})" if area else ""
                raise OptionError("--filter", f"{filt} is for area lights, and light {i} ({sc.lights[i].type}) of scene "
                                              f"{sc.name!r} is not one{hint}")
            if not area:
                raise OptionError("--filter", f"{filt} is for area lights, and scene {sc.name!r} has none that casts shadows")
        mode = getattr(forward_settings(session), "bias_mode", "constant")
        if filt in SOFT_FILTERS and mode != "constant":
            cfg = session.config(AreaShadowConfig)
            own = {"pcss": ("pcss_receiver_plane", "--pcss-receiver-plane"),
                   "accumulate": ("accumulate_receiver_plane", "--accumulate-receiver-plane")}[filt]
            if not getattr(cfg, own[0]):
                raise OptionError("--bias-mode", f"{mode} compares each {filt} tap with the receiver's plane, and {own[1]} off "
                                                 "compares it with the receiver's own depth: give one of them")
        refused = self.settings_refusal(session)
        if refused is not None and not delta:  # no technique in the run takes the option: bad input
            raise OptionError(*refused)

    def settings_refusal(self, session) -> tuple[str, str] | None:
        """``(flag, reason)`` when the forward renderer's settings are for delta lights only (cascades, a moment
        filter) and an area light is measured, else None: an error when no delta light is measured, else the area
        lights' entries are ``unsupported`` with the reason and the delta lights use the settings."""
        area = area_lights(session)
        if not area:
            return None
        rs = forward_settings(session)
        filt = getattr(rs, "filter", None)
        i, kind = area[0], session.scene.lights[area[0]].type
        if getattr(rs, "cascades", 1) > 1:
            return "--cascades", f"cascaded maps are for directional lights, and light {i} ({kind}) is an area light"
        if filt is not None and filt not in HARD_FILTERS + SOFT_FILTERS:
            return "--filter", f"light {i} ({kind}) is an area light: it takes {', '.join(HARD_FILTERS + SOFT_FILTERS)}, not {filt}"
        return None

    def unsupported_reason(self, session) -> str | None:
        refused = self.settings_refusal(session)
        return None if refused is None else f"{refused[1]} ({refused[0]} applies to the other lights)"

    def check_sweep(self, session) -> None:
        """Refuse the soft filters on the axis when a delta light is swept, and a moment filter with an area light."""
        from texval.techniques.area_shadow.sweep import axis_values, soft_filters

        sc = session.scene
        soft = soft_filters(session)
        delta = session.lights
        if soft and delta:
            raise OptionError("--filter", f"{soft[0]} is for area lights, and light {delta[0]} ({sc.lights[delta[0]].type}) of scene "
                                          f"{sc.name!r} is not one (sweep an area light with --light)")
        area = area_lights(session)
        bad = [f for f in (axis_values(session, "filter") or ()) if f not in HARD_FILTERS + SOFT_FILTERS]
        if area and bad:
            raise OptionError("--filter", f"light {area[0]} ({sc.lights[area[0]].type}) is an area light: it takes "
                                          f"{', '.join(HARD_FILTERS + SOFT_FILTERS)}, not {bad[0]}")

    # -- sweep (texval.techniques.area_shadow.sweep) -------------------------------------
    def units(self, session) -> list:
        from texval.techniques.area_shadow.sweep import units

        return units(session, area_lights(session))

    def depends(self, session, unit) -> dict:
        from texval.techniques.area_shadow.sweep import depends

        return depends(session, unit)

    def payloads(self, session, units) -> dict:
        from texval.techniques.area_shadow.sweep import payloads

        return payloads(session, units)

    def run_unit(self, session, unit, payload):
        from texval.techniques.area_shadow.sweep import run_unit

        return run_unit(session, unit, payload)

    def sweep_files(self, session, units) -> list:
        return ["area.csv", "images/area_index.json"] if units else []

    def write_outputs(self, session, store, units) -> None:
        from texval.techniques.area_shadow.sweep import write_outputs

        write_outputs(store, units)

    def sweep_section(self, out_dir, page) -> str:
        from texval.techniques.area_shadow.sweep import sweep_section

        return sweep_section(out_dir)

    def applies(self, session) -> bool:
        return bool(area_lights(session))

    def unsupported_entries(self, session, reason: str) -> list:
        sc = session.scene
        return self.tagged([{"index": i, "type": sc.lights[i].type, "status": "unsupported", "reason": reason} for i in area_lights(session)])

    def compare(self, session) -> Contribution:
        from texval.techniques.area_shadow.evaluate import evaluate, write_outputs

        got = evaluate(session, area_lights(session))
        cfg = session.config(AreaShadowConfig)

        def write(d, result):
            write_outputs(d, session.scene, result, got["frames"], cfg)

        tm = got["timing_ms"]
        defaults = {k: tm[f"area_{k}"] for k in ("reference", "raster", "technique") if f"area_{k}" in tm}
        return Contribution(entries={"lights": self.tagged(got["entries"])}, settings={**cfg.to_dict(), "area_maps": got["settings"]},
                            timing_ms=tm, timing_defaults=defaults, write=write if got["frames"] else None)

    def compare_section(self, out, result) -> str:
        from texval.techniques.area_shadow.report import compare_section

        return compare_section(out, result)

    def summary_tables(self, result: dict) -> list:
        rows = []
        for e in result.get("lights", []):
            if e.get("technique") != self.name or e.get("status") != "ok":
                continue
            f = lambda x: "-" if x is None else f"{x:.4g}"  # noqa: E731
            rows.append([str(e["index"]), e["type"], e["filter"], f(e["visibility_mae"]), str(e["penumbra_pixels"]),
                         f(e["penumbra_width_error_px"]), f(e["penumbra_width_signed_error_px"]), f(e["significant_share"]),
                         f(e["acne_rate"]), f(e["leak_rate"]), f(e["reference_noise"]), f(e.get("radiance_mae")),
                         f(e.get("radiance_error_visibility")), f(e.get("radiance_error_shading")), f(e["timing_ms"]["technique"])])
        if not rows:
            return []
        cols = ["light", "type", "filter", "visibility_mae", "penumbra px", "width err px", "signed", "significant",
                "acne", "leak", "ref noise", "radiance mae", "visibility part", "shading part", "technique ms"]
        return [(f"{result['scene']} - {result['backend']} - area lights", cols, rows)]

    # -- bench ---------------------------------------------------------------------
    def bench_cases(self) -> list:
        return [BenchCase(self.name, f"{sc}/moderngl/R{r}/{f}" + (f"/N{n}" if f == "accumulate" else ""), sc,
                          {"backend": "moderngl", "config": {"light_samples": n}, "resolution": r, "filter": f}, quick=q)
                for sc, f, r, n, q in SUITE]

    def bench_run(self, session, case, repeat: int) -> dict:
        import statistics

        from texval.techniques.area_shadow.evaluate import evaluate

        st = case.settings
        base = session.raster_settings(st["backend"]).with_(resolution=st["resolution"], filter=st["filter"])
        lights = area_lights(session)
        times, tech = [], []
        got = None
        for _ in range(repeat):
            got = evaluate(session, lights, settings=base)
            times.append(got["timing_ms"]["area_raster"])
            tech.append(got["timing_ms"]["area_technique"])
        return {"entries": got["entries"], "raster_ms": statistics.median(times), "technique_ms": statistics.median(tech),
                "extra": {"backend": st["backend"], "resolution": st["resolution"], "filter": st["filter"]}}


TECHNIQUE = AreaShadow()
