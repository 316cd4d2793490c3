"""moderngl against pyrender, side by side in one run.

    .venv/bin/python benchmarks/bench_backends.py [--resolution 2048] [--repeat 5] [--scenes A,B] [--json]

For each library scene with spot or directional lights: both backends'
frame times at the same view and shadow-map resolution, alternated and
medians kept, their ratio, and each backend's error at its best available
setting: for moderngl the bias (64 values, log 1e-5..0.3, filter none) with
the least acne_rate + leak_rate; for pyrender its only setting (fixed bias).
Targets: moderngl <= 0.5 x pyrender's frame time, and a lower acne + leak.
"""

from __future__ import annotations

import argparse
import json
import statistics


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=2048)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scenes", default=None, help="comma list of library scenes (default: every one with spot or directional lights)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    import numpy as np

    from texval.techniques.shadow_map.evaluate import build_result
    from texval.techniques.shadow_map.sweep import Unit, reference_payload, run_unit
    from texval.techniques.session import raster_settings as ShadowMapConfig
    from texval.rasterized.gl import gl_context
    from texval.rasterized.pyrender_backend import PyrenderRenderer
    from texval.rasterized.shadows import ShadowRenderer
    from texval.reference import render_reference
    from texval.scenes import library_names, load_scene

    biases = [float(b) for b in np.geomspace(1e-5, 0.3, 64)]
    rows = []
    with gl_context() as ctx:
        mgl = ShadowRenderer(ctx)
        pyr = PyrenderRenderer()
        for name in (a.scenes.split(",") if a.scenes else library_names()):
            sc = load_scene(name)
            lights = [i for i, lt in enumerate(sc.lights) if lt.casts_shadows and lt.type in ("spot", "directional")]
            if not lights:
                continue
            ref = render_reference(sc, shaded=False)
            cfg = ShadowMapConfig(resolution=a.resolution)
            mgl.render(sc, cfg, lights=lights)
            pyr.render(sc, cfg, lights=lights)
            t_m, t_mt, t_p = [], [], []
            for _ in range(a.repeat):
                fm = mgl.render(sc, cfg, lights=lights)
                t_m.append(fm.timing_ms["frame"])
                t_mt.append(fm.timing_ms["technique"])
                fp = pyr.render(sc, cfg, lights=lights)
                t_p.append(fp.timing_ms["frame"])
            pres = build_result(sc, "pyrender", cfg, ref, fp, lights)["lights"]
            for i, pl in zip(lights, pres):
                unit = Unit("moderngl", i, a.resolution, 0.0, 0.0, "none", "d24")
                best = run_unit(sc, unit, biases, reference_payload(ref, i), mgl, base=ShadowMapConfig(), images=False)["summary"]["best"]
                rows.append({
                    "scene": name, "light": i, "type": sc.lights[i].type,
                    "moderngl_ms": statistics.median(t_m), "pyrender_ms": statistics.median(t_p),
                    "time_ratio": statistics.median([m / p for m, p in zip(t_m, t_p)]),
                    "moderngl_technique_ms": statistics.median(t_mt),
                    "technique_ratio": statistics.median([m / p for m, p in zip(t_mt, t_p)]),
                    "moderngl_best_bias": best["bias"], "moderngl_acne": best["acne_rate"], "moderngl_leak": best["leak_rate"],
                    "moderngl_boundary_px": best["boundary_error_px"],
                    "pyrender_acne": pl["acne_rate"], "pyrender_leak": pl["leak_rate"], "pyrender_boundary_px": pl["boundary_error_px"],
                })
        pyr.release()
        mgl.release()
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"view 512x512, shadow map {a.resolution}, {a.repeat} alternating frames, medians; errors at each backend's best setting")
    print("mgl frame = texval's whole moderngl frame (scoring G-buffer and float read-backs included);")
    print("mgl tech = its depth + lighting passes with the read-back of the result (+ G-buffer for directional fitting)")
    hdr = f"{'scene':<18}{'light':>6}{'mgl frame':>10}{'mgl tech':>9}{'pyr ms':>9}{'frame/pyr':>10}{'tech/pyr':>9}{'mgl bias':>10}{'mgl acne+leak':>15}{'pyr acne+leak':>15}{'mgl bnd':>9}{'pyr bnd':>9}"
    print(hdr)
    for r in rows:
        print(f"{r['scene']:<18}{r['light']:>6}{r['moderngl_ms']:>10.1f}{r['moderngl_technique_ms']:>9.1f}{r['pyrender_ms']:>9.1f}{r['time_ratio']:>10.2f}{r['technique_ratio']:>9.2f}"
              f"{r['moderngl_best_bias']:>10.3g}{r['moderngl_acne'] + r['moderngl_leak']:>15.5f}{r['pyrender_acne'] + r['pyrender_leak']:>15.5f}"
              f"{r['moderngl_boundary_px']:>9.3f}{r['pyrender_boundary_px']:>9.3f}")
    ok_f = all(r["time_ratio"] <= 0.5 for r in rows)
    ok_t = all(r["technique_ratio"] <= 0.5 for r in rows)
    ok_e = all(r["moderngl_acne"] + r["moderngl_leak"] < r["pyrender_acne"] + r["pyrender_leak"] for r in rows)
    print(f"targets: moderngl <= 0.5 x pyrender time: whole frame {'met' if ok_f else 'NOT met'}, technique {'met' if ok_t else 'NOT met'}; "
          f"lower acne + leak: {'met' if ok_e else 'NOT met'}")


if __name__ == "__main__":
    main()
