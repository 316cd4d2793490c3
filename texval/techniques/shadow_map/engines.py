"""The engines table of ``texval engines`` (:mod:`texval.run.engines` runs it): four rasterizers' shadows graded
artifact by artifact on the same pixels.

For each scene and each of its point-like lights (spot, directional, point),
every engine of :data:`ENGINES` is measured twice (``settings_kind``) by ``texval compare``
(:func:`texval.run.compare.compare`: the same reference, pixels, metrics):

``best``
    A documented sweep at ``resolution`` texels (default 2048): each
    engine's bias axis in its own units (:data:`BIAS_GRID`) crossed with its
    unfiltered and PCF lookups (:data:`FILTER_GRID`); the kept setting is the
    one with the least ``acne_rate + leak_rate``, ties broken by
    ``edge_mae`` (the rule of the sweep report's best bias). pyrender's
    shadows are fixed (one setting).
``defaults``
    Each engine out of the box: texval's moderngl defaults
    (:class:`~texval.techniques.shadow_map.config.ShadowMapConfig`),
    pyrender's fixed shadows, three.js's (mapSize 512, bias 0, PCF, its
    default shadow cameras: ``ThreejsShadowConfig.three_defaults``) and
    Babylon.js's (no filter, bias 0.00005, its default frusta:
    ``BabylonShadowConfig.babylon_defaults``; Babylon takes the map size as
    a required argument, so it gets three's 512).

Each cell holds ``acne_rate``, ``leak_rate``, ``boundary_error_px``,
``edge_mae`` and the technique time of the run (``timing_ms.technique``:
the depth passes and the lit frame of every light of the scene, warm; ms on
the machine that ran it, comparable only within one run). The driver writes
``DIR/engines.csv`` (:data:`COLUMNS`) and ``DIR/engines.html``
(:func:`page_html`). A light an engine cannot measure is a row with
``status`` ``unsupported`` and its reason.
"""

from __future__ import annotations

from texval.errors import OptionError

ENGINES = ("moderngl", "pyrender", "threejs", "babylon")
#: The bias axis of each engine's ``best`` sweep, in its own units: moderngl metres of light-space depth, three.js's
#: ``shadow.bias`` (window depth, negative toward the light), Babylon's ``ShadowGenerator.bias`` (normalised depth).
BIAS_GRID = {"moderngl": (0.005, 0.02, 0.05), "pyrender": (None,), "threejs": (-1e-4, -1e-3, -5e-3),
             "babylon": (5e-5, 1e-3, 5e-3)}
#: The filter axis of each engine's ``best`` sweep: its unfiltered and its PCF lookup.
FILTER_GRID = {"moderngl": ("none", "pcf3"), "pyrender": (None,), "threejs": ("basic", "pcf"), "babylon": ("none", "pcf")}
#: ``engines.csv``'s columns, in order.
COLUMNS = ("scene", "light", "light_type", "backend", "settings_kind", "resolution", "filter", "bias", "bias_m", "status", "reason",
           "acne_rate", "leak_rate", "boundary_error_px", "edge_mae", "technique_ms")
METRICS = ("acne_rate", "leak_rate", "boundary_error_px", "edge_mae")
POINT_LIKE = ("spot", "directional", "point")


def configs(backend: str, resolution: int, bias, filt, *, default: bool):
    """(technique configs, backend config, echo of the setting) of one run of ``backend``."""
    from texval.rasterized.babylon.config import BabylonShadowConfig
    from texval.rasterized.threejs.config import ThreejsShadowConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    if backend == "moderngl":
        cfg = ShadowMapConfig() if default else ShadowMapConfig(resolution=resolution, bias=bias, filter=filt)
        return {ShadowMapConfig: cfg}, None, (cfg.resolution, cfg.filter, cfg.bias)
    if backend == "pyrender":
        cfg = ShadowMapConfig() if default else ShadowMapConfig(resolution=resolution)
        return {ShadowMapConfig: cfg}, None, (cfg.resolution, "fixed", None)
    if backend == "threejs":
        bc = ThreejsShadowConfig.three_defaults() if default else ThreejsShadowConfig(resolution=resolution, bias=bias, shadow_type=filt)
        return {ShadowMapConfig: ShadowMapConfig(resolution=bc.resolution)}, bc, (bc.resolution, bc.shadow_type, bc.bias)
    bc = (BabylonShadowConfig.babylon_defaults(resolution=ThreejsShadowConfig.three_defaults().resolution) if default
          else BabylonShadowConfig(resolution=resolution, bias=bias, filter=filt))
    return {ShadowMapConfig: ShadowMapConfig(resolution=bc.resolution)}, bc, (bc.resolution, bc.filter, bc.bias)


def plan(resolution: int) -> list[tuple]:
    """Every run of one scene: (backend, setting kind, bias, filter)."""
    runs = []
    for b in ENGINES:
        runs += [(b, "best", bias, f) for f in FILTER_GRID[b] for bias in BIAS_GRID[b]]
        runs.append((b, "defaults", None, None))
    return runs


def keep(result: dict) -> dict:
    """What the engines table keeps of one compare result (the driver stores it per run)."""
    return {"lights": result["lights"], "technique_ms": result["timing_ms"].get("technique")}


def _score(e: dict) -> tuple:
    acne, leak, edge = e.get("acne_rate"), e.get("leak_rate"), e.get("edge_mae")
    return (acne + leak if acne is not None and leak is not None else float("inf"), edge if edge is not None else float("inf"))


def rows_of_scene(scene, run, resolution: int) -> tuple[list[dict], int]:
    """The table's rows of one scene (best and defaults per engine and light) and how many runs were computed.

    ``run(scene, backend, configs, backend_config, echo)`` is the driver's: it returns :func:`keep` of the compare of
    those settings (or the kept one of an earlier run) with ``echo`` and ``reused`` added.
    """
    lights = [(i, lt.type) for i, lt in enumerate(scene.lights) if lt.type in POINT_LIKE and lt.casts_shadows]
    if not lights:
        raise OptionError("SCENES", f"scene {scene.name!r} has no shadow-casting spot, directional or point light")
    cells: dict = {}
    computed = 0
    for backend, kind, bias, filt in plan(resolution):
        cfgs, bc, echo = configs(backend, resolution, bias, filt, default=kind == "defaults")
        doc = run(scene, backend, cfgs, bc, echo)
        computed += not doc["reused"]
        for i, lt in lights:
            e = next((x for x in doc["lights"] if x.get("index") == i), None)
            if e is None:
                continue
            old = cells.get((i, backend, kind))
            ok = e.get("status") == "ok"
            if old is None or (ok and (old[0].get("status") != "ok" or _score(e) < _score(old[0]))):
                cells[(i, backend, kind)] = (e, doc)
    rows = []
    for i, lt in lights:
        for backend in ENGINES:
            for kind in ("best", "defaults"):
                e, doc = cells[(i, backend, kind)]
                res, filt, bias = doc["echo"]
                rows.append({"scene": scene.name, "light": i, "light_type": lt, "backend": backend, "settings_kind": kind,
                             "resolution": res, "filter": filt, "bias": bias,
                             "bias_m": e.get("bias_m_median", bias if backend == "moderngl" else None),
                             "status": e.get("status"), "reason": e.get("reason"),
                             **{k: e.get(k) for k in METRICS}, "technique_ms": doc.get("technique_ms")})
    return rows, computed


def page_html(rows, resolution, size) -> str:
    """The report page: one table per scene and light, the engines' rows best and default side by side."""
    from texval.kit.html import g
    from texval.reports.render import page, render

    def cell(v, fmt="{:.4f}"):
        return "-" if v is None else (fmt.format(v) if isinstance(v, float) else str(v))

    tables = {}
    for r in rows:
        t = tables.setdefault((r["scene"], r["light"], r["light_type"]), [])
        if r["status"] != "ok":
            t.append([r["backend"], r["settings_kind"], cell(r["resolution"]), cell(r["filter"]), g(r["bias"]) if r["bias"] is not None else "-",
                      f"unsupported: {r['reason']}", "", "", "", "", ""])
            continue
        t.append([r["backend"], r["settings_kind"], cell(r["resolution"]), cell(r["filter"]), g(r["bias"]) if r["bias"] is not None else "-",
                  cell(r["bias_m"], "{:.4g}"), cell(r["acne_rate"]), cell(r["leak_rate"]), cell(r["boundary_error_px"], "{:.3f}"),
                  cell(r["edge_mae"]), cell(r["technique_ms"], "{:.1f}")])
    body = render("engines_table.html.j2", resolution=resolution, size=size,
                  tables=[{"scene": s, "light": i, "light_type": lt, "rows": t} for (s, i, lt), t in tables.items()])
    return page("texval engines", [body])
