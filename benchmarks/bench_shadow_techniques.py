"""The shadow techniques engines ship, measured: filtered edges, bias modes, moment-map light bleeding, cascades.

    .venv/bin/python benchmarks/bench_shadow_techniques.py [edges] [bias] [bleeding] [cascades]
                                                           [--view PIXELS] [--max-resolution TEXELS]

(all four parts without arguments). Prints markdown tables; numbers are the
``texval compare`` light-entry keys, computed through the same
``build_result`` path, with each renderer warmed once per program variant so
that ``technique_ms`` (``timing_ms.technique`` of the frame) excludes shader
compilation. ``--view`` renders every scene at a square view of that many
pixels and ``--max-resolution`` caps every shadow-map resolution (a quick run;
the README's tables are at the scenes' own views and the resolutions given).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

#: A working bias per scene and resolution: about 1.2 x the measured critical
#: bias of the README's table (so acne does not confound the edge grades).
EDGE_BIAS = {("spot_cube", 512): 0.05, ("spot_cube", 2048): 0.014, ("grazing", 512): 0.19, ("grazing", 2048): 0.045}

#: What a run renders: the view (None: the scene's own) and the largest map resolution (None: as given).
SIZES = {"view": None, "max_resolution": None}


def cell(x, spec: str) -> str:
    """``x`` formatted by ``spec``, or ``-`` where a metric is undefined (None: nothing to measure at this view)."""
    return "-" if x is None else format(x, spec)


def ShadowMapConfig(**kw):  # noqa: N802 - reads like the config it is
    """The forward renderer's settings, with the map resolution capped at ``--max-resolution``."""
    from texval.techniques.session import raster_settings

    if SIZES["max_resolution"] is not None and "resolution" in kw:
        kw["resolution"] = min(kw["resolution"], SIZES["max_resolution"])
    return raster_settings(**kw)


def load_scene(name):
    """A library scene, at the ``--view`` square view when one is given."""
    from texval.scenes import load_scene as load

    sc = load(name)
    if SIZES["view"] is None:
        return sc
    return dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(SIZES["view"], SIZES["view"])))


def render_reference(scene, **kw):
    """The reference as ``texval compare`` grades with it: V*_ss on the default sub-pixel grid and the caster counts."""
    from texval.reference import render_reference as render
    from texval.reference.supersample import DEFAULT_SUPERSAMPLE

    kw.setdefault("supersample", DEFAULT_SUPERSAMPLE)
    kw.setdefault("depth_complexity", True)
    return render(scene, **kw)


def entry(r, sc, ref, cfg, light=0, repeat=1):
    from texval.techniques.shadow_map.evaluate import build_result

    frame = r.render(sc, cfg, lights=[light])  # warm-up (compilation)
    times = []
    for _ in range(repeat):
        frame = r.render(sc, cfg, lights=[light])
        times.append(frame.timing_ms["technique"])
    e = build_result(sc, "moderngl", cfg, ref, frame, [light])["lights"][0]
    e["technique_ms"] = float(np.median(times))
    e["resolution"] = cfg.resolution
    return e, frame


def edges(r):
    print("\n## edge_mae / edge_flip (bias: ~1.2x the critical bias)\n")
    print("| scene | texels | bias | filter | acne | leak | boundary px | edge_mae | edge_flip |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in ("spot_cube", "grazing"):
        sc = load_scene(name)
        ref = render_reference(sc, shaded=False)
        for R in (512, 2048):
            b = EDGE_BIAS[(name, R)]
            for f in ("none", "pcf3", "pcf5", "hw", "vsm", "msm"):
                e, _ = entry(r, sc, ref, ShadowMapConfig(resolution=R, bias=b, filter=f))
                print(f"| {name} | {e['resolution']} | {b:g} | {f} | {cell(e['acne_rate'], '.5f')} | {cell(e['leak_rate'], '.5f')} | {cell(e['boundary_error_px'], '.3f')} "
                      f"| {cell(e['edge_mae'], '.4f')} | {cell(e['edge_flip'], '.4f')} |")


def bias_modes(r):
    from texval.techniques.shadow_map.sweep import ThresholdCounter, critical_values

    print("\n## grazing: acne and leak against bias per mode (filter none; one pass per map, the sweep's method)\n")
    sc = load_scene("grazing")
    ref = render_reference(sc, shaded=False, supersample=0)
    rl = ref.light(0)
    vref = rl.visibility > 0.5
    biases = [0.0, 1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.02, 0.033, 0.05, 0.07, 0.1]
    light = sc.lights[0]
    print("| texels | mode | " + " | ".join(f"{b:g}" for b in biases) + " | bias for acne <= 0.001 |")
    print("| --- | --- | " + " | ".join("---" for _ in biases) + " | --- |")
    for R in (1024, 2048):
        for mode in ("constant", "receiver-plane", "adaptive"):
            cfg = ShadowMapConfig(resolution=R, bias=0.0, bias_mode=mode)
            gpos, gnrm, gid, _ = r.gbuffer(sc, cfg)
            lv = r.fit(sc, light, cfg, gpos, gnrm, gid)
            tex, _ = r.depth_pass(sc, light, lv, cfg)
            _, taps = r.light_pass(sc, light, lv, tex, cfg, taps=True)
            tex.release()
            c = ThresholdCounter(critical_values(taps, gid >= 0), vref, rl.receivers)
            fine = np.unique(np.r_[np.geomspace(1e-6, 0.2, 400), 0.0])
            crit = next((b for b in fine if c.metrics(b)["acne_rate"] <= 0.001), None)
            cells = []
            for b in biases:
                m = c.metrics(b)
                cells.append(f"{cell(m['acne_rate'], '.4f')} / {cell(m['leak_rate'], '.4f')}")
            crit_s = f"{crit:.3g}" if crit is not None else "none"
            print(f"| {cfg.resolution} | {mode} | " + " | ".join(cells) + f" | {crit_s} |")
    print("\n(cells: acne_rate / leak_rate)\n")
    print("| texels | filter | mode | bias | acne_rate | acne_mean | leak_rate | boundary px |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    ref4 = render_reference(sc, shaded=False)
    for R in (1024, 2048):
        for b in (0.02, 0.045):
            for mode in ("constant", "receiver-plane", "adaptive"):
                e, _ = entry(r, sc, ref4, ShadowMapConfig(resolution=R, bias=b, filter="pcf5", bias_mode=mode))
                print(f"| {e['resolution']} | pcf5 | {mode} | {b:g} | {cell(e['acne_rate'], '.5f')} | {cell(e['acne_mean'], '.5f')} | {cell(e['leak_rate'], '.5f')} | {cell(e['boundary_error_px'], '.3f')} |")


def bleeding(r):
    print("\n## stacked: light bleeding (2048 texels, bias 0.02)\n")
    sc = load_scene("stacked")
    ref = render_reference(sc, shaded=False)
    print("| filter | radius | bleeding mean | rate | mean, 1 caster | mean, 2+ casters | rate, 2+ | edge_mae | technique ms |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for f in ("pcf3", "vsm", "evsm", "msm"):
        for radius in ((2.0, 8.0) if f != "pcf3" else (None,)):
            kw = {} if radius is None else {"filter_radius": radius}
            e, _ = entry(r, sc, ref, ShadowMapConfig(resolution=2048, bias=0.02, filter=f, **kw), repeat=3)
            by = e["light_bleeding_by_casters"]
            print(f"| {f} | {'-' if radius is None else f'{radius:g}'} | {cell(e['light_bleeding_mean'], '.5f')} | {cell(e['light_bleeding_rate'], '.5f')} "
                  f"| {cell(by['1']['mean'], '.5f')} | {cell(by['2+']['mean'], '.5f')} | {cell(by['2+']['rate'], '.5f')} | {cell(e['edge_mae'], '.4f')} | {cell(e['technique_ms'], '.1f')} |")
    print(f"\n(receiver pixels inside shadows: one caster {by['1']['pixels']}, two or more {by['2+']['pixels']})")


def cascades(r):
    from texval.techniques.shadow_map.evaluate import shimmer

    print("\n## outdoor: one 2048 map against 4 cascades of 1024 (bias 0.05, filter none)\n")
    sc = load_scene("outdoor")
    ref = render_reference(sc, shaded=False)
    print("| maps | split | fit | texel_world (first) | m(x) p95 | acne | leak | boundary px | seam error (elsewhere) | technique ms |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = [(1, 2048, "-", "tight")] + [(4, 1024, s, "tight") for s in ("uniform", "log", "practical:0.25", "practical:0.5", "practical:0.75", "practical:0.9")]
    rows += [(4, 1024, "practical:0.75", "stable")]
    for n, R, split, fit in rows:
        cfg = ShadowMapConfig(resolution=R, bias=0.05, cascades=n, split=split if n > 1 else "practical:0.5", cascade_fit=fit)
        e, _ = entry(r, sc, ref, cfg)
        tw = e["cascades"][0]["texel_world"] if n > 1 else e["texel_world"]
        seam = f"{cell(e['cascade_seam_error_rate'], '.4f')} ({cell(e['cascade_seam_error_rate_elsewhere'], '.4f')})" if n > 1 else "-"
        print(f"| {n} x {e['resolution']} | {split} | {fit} | {cell(tw, '.4f')} | {cell(e['aliasing_m_p95'], '.2f')} | {cell(e['acne_rate'], '.4f')} | {cell(e['leak_rate'], '.4f')} "
              f"| {cell(e['boundary_error_px'], '.3f')} | {seam} | {cell(e['technique_ms'], '.1f')} |")
    print("\n### shimmer: the camera moved 1 cm sideways (4 x 1024, practical:0.75)\n")
    print("| fit | bias | shimmer_rate | reference_shimmer_rate | shimmer_excess_rate |")
    print("| --- | --- | --- | --- | --- |")
    ref0 = render_reference(sc, lights=[0], shaded=False, supersample=0, depth_complexity=False)
    for b in (0.05, 0.5):
        for fit in ("tight", "stable"):
            cfg = ShadowMapConfig(resolution=1024, bias=b, cascades=4, split="practical:0.75", cascade_fit=fit)
            s = shimmer(sc, cfg, 0, renderer=r, ref=ref0)
            print(f"| {fit} | {b:g} | {cell(s['shimmer_rate'], '.4f')} | {cell(s['reference_shimmer_rate'], '.4f')} | {cell(s['shimmer_excess_rate'], '.4f')} |")


PARTS = {"edges": edges, "bias": bias_modes, "bleeding": bleeding, "cascades": cascades}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", metavar="PART", help=f"parts to run, of {', '.join(PARTS)} (default: all)")
    ap.add_argument("--view", type=int, default=None, help="square view in pixels (default: each scene's own)")
    ap.add_argument("--max-resolution", type=int, default=None, help="cap of every shadow-map resolution, texels")
    a = ap.parse_args(argv)
    unknown = [p for p in a.parts if p not in PARTS]
    if unknown:
        ap.error(f"unknown part {unknown[0]!r}: the parts are {', '.join(PARTS)}")
    SIZES.update(view=a.view, max_resolution=a.max_resolution)

    from texval.rasterized.gl import gl_context
    from texval.rasterized.shadows import ShadowRenderer

    with gl_context() as ctx:
        r = ShadowRenderer(ctx)
        t0 = time.perf_counter()
        for p in a.parts or list(PARTS):
            PARTS[p](r)
        r.release()
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
