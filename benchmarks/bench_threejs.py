"""three.js's shadows on the library scenes: its defaults, a few settings, and its critical shadow.bias.

    python benchmarks/bench_threejs.py [--scenes spot_cube,point_ring,directional_cube,grazing] [--out FILE.json]
                                       [--critical SCENES] [--resolutions 512,2048] [--max-resolution TEXELS]

Per scene and setting: acne, leak, boundary error (texval's shadow metrics
against the reference at 512 x 512), ``timing_ms.technique`` (median of
three warm frames) and the session's start-up. ``--critical`` scans three's
``shadow.bias`` (negative, log-spaced) with both faces in the map
(``shadow_side double``: at three's default side closed objects never
self-shadow) and reports the smallest ``|bias|`` with acne <= 0.001, with
its median metre equivalent at the receivers beside it.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

SETTINGS = {
    "three defaults": dict(resolution=512, shadow_type="pcf", bias=0.0, normal_bias=0.0, frustum="default"),
    "fitted pcf 512": dict(resolution=512),
    "fitted pcf 2048": dict(resolution=2048),
    "fitted basic 2048": dict(resolution=2048, shadow_type="basic"),
    "fitted vsm 2048": dict(resolution=2048, shadow_type="vsm"),
    "double 2048 bias 0": dict(resolution=2048, shadow_side="double"),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="spot_cube,point_ring,directional_cube,grazing")
    ap.add_argument("--critical", default="spot_cube,grazing", help="scenes for the critical-bias scan ('' for none)")
    ap.add_argument("--resolutions", default="512,2048")
    ap.add_argument("--max-resolution", type=int, default=None, help="cap of the settings' map resolutions (a quick run)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)

    from texval.techniques.shadow_map.evaluate import build_result
    from texval.rasterized.threejs import ThreejsRenderer, ThreejsShadowConfig
    from texval.reference import render_reference
    from texval.scenes import load_scene

    rows, crit = [], []
    with ThreejsRenderer() as r:
        startup = r.session.startup_ms
        print(f"start-up {startup:.0f} ms ({r.session.info['gl_renderer']}, Chromium {r.session.info['browser']})", file=sys.stderr)
        for name in a.scenes.split(","):
            sc = load_scene(name)
            lights = [i for i, lt in enumerate(sc.lights) if lt.casts_shadows]
            ref = render_reference(sc, lights=lights, shaded=False)
            for label, kw in SETTINGS.items():
                if a.max_resolution is not None:
                    kw = {**kw, "resolution": min(kw["resolution"], a.max_resolution)}
                cfg = ThreejsShadowConfig(**kw)
                ras = r.render(sc, cfg, lights=lights)
                res = build_result(sc, "threejs", cfg, ref, ras, lights)
                for e in res["lights"]:
                    row = {"scene": name, "setting": label, **kw, "light": e["index"], "type": e["type"], "status": e["status"],
                           "technique_ms": ras.timing_ms["technique"], "frame_ms": ras.timing_ms["frame"]}
                    if e["status"] == "ok":
                        row.update({k: e[k] for k in ("acne_rate", "leak_rate", "boundary_error_px", "texel_world")})
                    else:
                        row["reason"] = e["reason"]
                    rows.append(row)
                    print(json.dumps(row), file=sys.stderr)
        for name in [s for s in a.critical.split(",") if s]:
            sc = load_scene(name)
            ref = render_reference(sc, lights=[0], shaded=False)
            for R in (int(x) for x in a.resolutions.split(",")):
                found = None
                for b in -np.logspace(-7, -1, 25):
                    cfg = ThreejsShadowConfig(resolution=R, shadow_side="double", bias=float(b))
                    ras = r.render(sc, cfg, lights=[0])
                    e = build_result(sc, "threejs", cfg, ref, ras, [0])["lights"][0]
                    if e["acne_rate"] <= 0.001:
                        found = {"scene": name, "resolution": R, "critical_bias": float(b), "bias_m_median": e["bias_m_median"],
                                 "acne_rate": e["acne_rate"], "leak_rate": e["leak_rate"], "boundary_error_px": e["boundary_error_px"],
                                 "texel_world": e["texel_world"]}
                        break
                crit.append(found or {"scene": name, "resolution": R, "critical_bias": None})
                print(json.dumps(crit[-1]), file=sys.stderr)
    doc = {"startup_ms": startup, "rows": rows, "critical": crit}
    print("| scene | setting | light | acne | leak | boundary px | technique ms |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for x in rows:
        if x["status"] != "ok":
            print(f"| {x['scene']} | {x['setting']} | {x['type']} | unsupported | | | |")
            continue
        print(f"| {x['scene']} | {x['setting']} | {x['type']} | {x['acne_rate']:.4f} | {x['leak_rate']:.4f} | {x['boundary_error_px']:.3f} | {x['technique_ms']:.1f} |")
    print("\n| scene | R | critical shadow.bias | metres (median) | leak at it |")
    print("| --- | --- | --- | --- | --- |")
    for c in crit:
        if c["critical_bias"] is None:
            print(f"| {c['scene']} | {c['resolution']} | none in the scan | | |")
        else:
            print(f"| {c['scene']} | {c['resolution']} | {c['critical_bias']:.3g} | {c['bias_m_median']:.4f} | {c['leak_rate']:.4f} |")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(doc, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
