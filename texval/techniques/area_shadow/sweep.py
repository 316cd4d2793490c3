"""Area lights in ``texval sweep``: ``--filter`` x ``--resolution`` x ``--light-samples`` x the PCSS tap counts.

One unit per area light x resolution x filter (the shadow map's axes, read
by their field names ``filter`` and ``resolution`` from whichever option
group declares them) x, for ``accumulate``, each ``--light-samples`` and,
for ``pcss``, each ``--pcss-blocker-taps`` x ``--pcss-filter-taps`` (the other
filters take one value of these). The bias is the shadow map's default
(:data:`texval.rasterized.config.DEFAULT_BIAS`), or each value of a given
``--bias`` axis. The reference V* (``--reference-samples``, cached) is
computed once (:meth:`payloads`); each unit renders one warm frame and is
scored with :func:`texval.techniques.area_shadow.metrics.area_metrics`, as
``texval compare`` scores it: a unit's row equals ``compare``'s entry.
Only backends that support the light (moderngl) get units.

``area.csv`` columns: :data:`COLUMNS`; the report section plots technique
time against visibility MAE with the Pareto front.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from texval.techniques.area_shadow.config import SOFT_FILTERS, AreaShadowConfig, requirement
from texval.reports.viewer import UNIT_SCRIPT
from texval.techniques.area_shadow.rows import AREA

#: ``area.csv``'s columns, in order (:data:`texval.techniques.area_shadow.rows.AREA`).
COLUMNS = AREA.names


@dataclass(frozen=True)
class AreaUnit:
    backend: str
    light: int
    resolution: int
    bias: float
    filter: str
    light_samples: int
    pcss_blocker_taps: int
    pcss_filter_taps: int

    def key(self) -> str:
        k = f"area_{self.backend}_L{self.light}_R{self.resolution}_b{self.bias:g}_{self.filter}"
        if self.filter == "accumulate":
            k += f"_N{self.light_samples}"
        if self.filter == "pcss":
            k += f"_t{self.pcss_blocker_taps}x{self.pcss_filter_taps}"
        return k


def axis_values(session, name):
    """The sweep axis of field ``name`` from whichever option group declares it (None when none does)."""
    for axes in session.axes_by_group.values():
        v = axes.get(name)
        if isinstance(v, tuple):
            return v
    return None


def reference_samples_of(session) -> int:
    v = session.axes(AreaShadowConfig).get("reference_samples")
    return AreaShadowConfig(reference_samples=int(v)).reference_samples if v is not None else AreaShadowConfig().reference_samples


def units(session, lights) -> list[AreaUnit]:
    from texval.rasterized.config import DEFAULT_BIAS

    d = AreaShadowConfig()
    mine = session.axes(AreaShadowConfig)
    out = []
    for b in session.backends:
        for i in lights:
            if not session.entry(b).check(requirement(session.scene.lights[i].type)):
                continue
            for r in axis_values(session, "resolution") or (2048,):
                for bias in axis_values(session, "bias") or (DEFAULT_BIAS,):
                    for f in axis_values(session, "filter") or ("none",):
                        ns = (mine.get("light_samples") or (d.light_samples,)) if f == "accumulate" else (d.light_samples,)
                        bt = (mine.get("pcss_blocker_taps") or (d.pcss_blocker_taps,)) if f == "pcss" else (d.pcss_blocker_taps,)
                        ft = (mine.get("pcss_filter_taps") or (d.pcss_filter_taps,)) if f == "pcss" else (d.pcss_filter_taps,)
                        out += [AreaUnit(b, i, int(r), float(bias), f, int(n), int(x), int(y)) for n in ns for x in bt for y in ft]
    return out


def depends(session, unit: AreaUnit) -> dict:
    base = {k: v for k, v in session.raster_settings(unit.backend).to_dict().items()
            if k not in ("resolution", "bias", "filter")}
    return {"kind": "area_shadow", "unit": asdict(unit),
            "settings": {"reference_samples": reference_samples_of(session), "raster": base,
                         "area": {k: v for k, v in AreaShadowConfig().to_dict().items()
                                  if k not in ("light_samples", "pcss_blocker_taps", "pcss_filter_taps", "reference_samples")}}}


def payloads(session, units) -> dict:
    """V* of the units' lights (through the reference cache), once."""
    if not units:
        return {}
    lights = sorted({u.light for u in units})
    n = reference_samples_of(session)
    session.say(f"area lights: reference V* at {n} samples/pixel")
    ref = session.reference(lights=lights, shaded=False, options={"reference_samples": n})
    per = {i: {"light": ref.light(i)} for i in lights}
    return {u.key(): per[u.light] for u in units}


def run_unit(session, unit: AreaUnit, payload):
    import time

    from texval.techniques.area_shadow.metrics import area_metrics
    from texval.techniques.area_shadow.passes import render_area
    from texval.techniques.base import UnitResult

    scene = session.scene
    rl = payload["light"]
    settings = session.raster_settings(unit.backend).with_(resolution=unit.resolution, bias=unit.bias, filter=unit.filter)
    cfg = replace(AreaShadowConfig(), light_samples=unit.light_samples, pcss_blocker_taps=unit.pcss_blocker_taps,
                  pcss_filter_taps=unit.pcss_filter_taps, reference_samples=int(rl.extra["samples"]))
    r = session.renderer(unit.backend)
    render_area(r, scene, unit.light, settings, replace(cfg, light_samples=1) if unit.filter == "accumulate" else cfg)  # warm-up
    t0 = time.perf_counter()
    ras = render_area(r, scene, unit.light, settings, cfg)
    raster_ms = (time.perf_counter() - t0) * 1e3
    m = area_metrics(rl.visibility, rl.extra["stderr"], rl.extra["batches"], ras["visibility"], rl.receivers,
                     smoothing=cfg.penumbra_smoothing, alpha=cfg.significance, samples=int(rl.extra["samples"]))
    row = {"scene": scene.name, "backend": unit.backend, "light": unit.light, "light_type": scene.lights[unit.light].type,
           "resolution": unit.resolution, "bias": unit.bias, "filter": unit.filter,
           "light_samples": unit.light_samples if unit.filter == "accumulate" else "",
           "pcss_blocker_taps": unit.pcss_blocker_taps if unit.filter == "pcss" else "",
           "pcss_filter_taps": unit.pcss_filter_taps if unit.filter == "pcss" else "",
           **{k: m[k] for k in COLUMNS if k in m}, "reference_samples": int(rl.extra["samples"]),
           "technique_ms": round(float(ras["timing_ms"]["technique"]), 3), "raster_ms": round(raster_ms, 3)}
    files = viewer_files(unit, rl, ras["visibility"])
    script = UNIT_SCRIPT.format(key=unit.key())
    return UnitResult({"unit": asdict(unit), "row": row, "key": unit.key(), "viewer": script if script in files else None}, files)


#: The unit's float images (EXR): V* of its light (every unit of that light writes the same bytes) and its V, both 0
#: off the receivers, as ``compare --out`` writes them.
REFERENCE_EXR, RASTER_EXR = "images/area_reference_L{light}.exr", "images/{key}_V.exr"


def viewer_files(unit: AreaUnit, rl, v) -> dict:
    """The EXRs of the unit's viewer and its data (:func:`texval.reports.viewer.unit_files`): V*, V and V - V*."""
    import numpy as np

    from texval.reports.viewer import unit_files

    rec = np.asarray(rl.receivers, bool)
    vs = np.where(rec, np.nan_to_num(rl.visibility, nan=0.0), 0.0)
    return unit_files(unit.key(), f"area light {unit.light}, {_label(asdict(unit))}",
                      [("V* (reference)", REFERENCE_EXR.format(light=unit.light), vs),
                       (f"V ({unit.filter})", RASTER_EXR.format(key=unit.key()), np.where(rec, np.nan_to_num(v, nan=0.0), 0.0))],
                      kind="unit", error_label="V - V*", error_unit="V - V* (blue: darker than the reference; 0 off the receivers)")


def write_outputs(store, units) -> None:
    store.write_unit_csv(units, AREA.file, AREA.names, "area_index.json", ("unit", "key", "viewer"))


def soft_filters(session) -> list[str]:
    return [f for f in (axis_values(session, "filter") or ()) if f in SOFT_FILTERS]


def _label(r: dict) -> str:
    """A method's name in the sweep report: its filter, sample counts and resolution."""
    extra = {"accumulate": f" N={r['light_samples']}", "pcss": f" {r['pcss_blocker_taps']}/{r['pcss_filter_taps']} taps"}
    return f"{r['filter']}{extra.get(r['filter'], '')} R{r['resolution']}"


#: The fields that tell the units of one area sweep apart (its CSV rows' identity).
UNIT_FIELDS = ("backend", "light", "resolution", "bias", "filter", "light_samples", "pcss_blocker_taps", "pcss_filter_taps")


def _light_part(light: int, lr: list[dict], key) -> dict:
    """One area light of the sweep report: the speed-against-error plot (none for one method: its table says it all)
    and the table of methods; each point and row opens its unit (``key``: row -> unit key)."""
    from texval.kit.html import g
    from texval.reports.plots import figure_png, pareto_front, speed_vs_error_figure, unit_points

    ms, err = [r["technique_ms"] for r in lr], [r["visibility_mae"] for r in lr]
    front = pareto_front(ms, err)
    filters = sorted({r["filter"] for r in lr})
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
    groups = [{"label": f, "color": palette[k % len(palette)],
               "error": [r["visibility_mae"] for r in lr if r["filter"] == f],
               "ms": [r["technique_ms"] for r in lr if r["filter"] == f]} for k, f in enumerate(filters)]

    def text(r):
        return f"light {light}, {_label(r)}: visibility MAE {g(r['visibility_mae'])}, {g(r['technique_ms'])} ms"

    png = points = None
    if len(lr) > 1:
        fig = speed_vs_error_figure(f"light {light}: technique time against visibility MAE", "visibility MAE", groups,
                                    [(err[k], ms[k]) for k in front])
        png = figure_png(fig)
        points = unit_points(fig, [(r["visibility_mae"], r["technique_ms"], key(r), text(r)) for r in lr if key(r)])
    rows = [{"cells": [_label(r), g(r["visibility_mae"]), g(r["penumbra_width_error_px"]), g(r["significant_share"]),
                       g(r["technique_ms"]), "yes" if k in front else ""], "units": key(r), "text": text(r)}
            for k, r in enumerate(lr)]
    return {"light": light, "light_type": lr[0]["light_type"], "png": png, "points": points, "rows": rows}


def sweep_section(out_dir) -> str:
    """The sweep report's area-light section from ``area.csv`` ("" when the sweep has none)."""
    import json

    from texval.reports.render import render
    from texval.reports.viewer import unit_keys

    path = out_dir / AREA.file
    if not path.is_file():
        return ""
    rows = AREA.read(path)
    index_path = out_dir / "images" / "area_index.json"
    key = unit_keys(json.loads(index_path.read_text()) if index_path.is_file() else [], UNIT_FIELDS)
    lights = [_light_part(light, [r for r in rows if r["light"] == light], key) for light in sorted({r["light"] for r in rows})]
    return render("area_sweep.html.j2", lights=lights)
