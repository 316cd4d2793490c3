"""The bias axis costs almost nothing: a 64-value sweep against one compare.

    .venv/bin/python benchmarks/bench_bias_axis.py [--scene spot_cube] [--resolution 2048] [--repeat 3]
                                                   [--rss-resolutions 256,512,1024,2048] [--skip-processes]

1. In one warm process: one ``texval compare`` (reference visibility, one
   frame, metrics) against one sweep of a 64-value bias axis at the same
   setting (reference, then the unit: a timed frame, the per-tap pass and
   64 evaluations). Target: ratio <= 1.5.
2. As whole processes with an empty reference cache: ``texval compare``
   against ``texval sweep --bias log:1e-5:1e-1:64``, and the peak RSS of
   sweeps of 64 and of 1024 bias values at four resolutions (memory must
   not grow with the number of bias values).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def in_process(scene_name, resolution, repeat):
    import numpy as np

    from texval.techniques.shadow_map.evaluate import build_result
    from texval.techniques.shadow_map.sweep import Unit, reference_payload, run_unit
    from texval.techniques.session import raster_settings as ShadowMapConfig
    from texval.rasterized.gl import gl_context
    from texval.rasterized.shadows import ShadowRenderer
    from texval.reference import render_reference
    from texval.scenes import load_scene

    sc = load_scene(scene_name)
    biases = [float(b) for b in np.geomspace(1e-5, 1e-1, 64)]
    unit = Unit("moderngl", 0, resolution, 0.0, 0.0, "none", "d24")
    cfg = unit.settings(ShadowMapConfig(), 0.02)  # the renderer's settings: the unit's map and the alpha test
    t_cmp, t_sw, t_unit1, t_unit64, t_bare = [], [], [], [], []
    with gl_context() as ctx:
        r = ShadowRenderer(ctx)
        ref = render_reference(sc, shaded=False)
        run_unit(sc, unit, biases, reference_payload(ref, 0), r, base=ShadowMapConfig(), images=False)  # warm-up
        build_result(sc, "moderngl", cfg, ref, r.render(sc, cfg), [0])
        for _ in range(repeat):
            t0 = time.perf_counter()
            ref = render_reference(sc, shaded=False)
            build_result(sc, "moderngl", cfg, ref, r.render(sc, cfg), [0])
            t_cmp.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ref = render_reference(sc, shaded=False)
            t1 = time.perf_counter()
            run_unit(sc, unit, biases, reference_payload(ref, 0), r, base=ShadowMapConfig(), images=False)
            t2 = time.perf_counter()
            t_sw.append(t2 - t0)
            t_unit64.append(t2 - t1)
            t0 = time.perf_counter()
            run_unit(sc, unit, biases[:1], reference_payload(ref, 0), r, base=ShadowMapConfig(), images=False)
            t_unit1.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ref = render_reference(sc, shaded=False)
            run_unit(sc, unit, biases, reference_payload(ref, 0), r, base=ShadowMapConfig(), images=False, analyses=False)
            t_bare.append(time.perf_counter() - t0)
        r.release()
    med = statistics.median
    print(f"in one process, {scene_name}, {resolution} texels, medians of {repeat}:")
    print(f"  compare (reference + frame + metrics)      {med(t_cmp) * 1e3:8.1f} ms")
    print(f"  sweep of 64 bias values (reference + unit) {med(t_sw) * 1e3:8.1f} ms   ratio {med(t_sw) / med(t_cmp):.2f} (target <= 1.5)")
    print(f"  the same without m(x) and the prediction   {med(t_bare) * 1e3:8.1f} ms   ratio {med(t_bare) / med(t_cmp):.2f}")
    print(f"  unit with 1 bias value / with 64           {med(t_unit1) * 1e3:8.1f} / {med(t_unit64) * 1e3:.1f} ms   ratio {med(t_unit64) / med(t_unit1):.2f}")


def child(cmd, env):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{p.stderr}")
    return wall, p


def rss_of(cmd, env):
    """Peak RSS (MB) of one command, measured with GNU time in a fresh process."""
    p = subprocess.run(["/usr/bin/time", "-f", "%M", *cmd], env=env, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(p.stderr)
    return int(p.stderr.strip().splitlines()[-1]) / 1024


def processes(scene_name, resolution, res="256,512,1024,2048"):
    tv = [sys.executable, "-m", "texval"]
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "TEXVAL_CACHE_DIR": os.path.join(tmp, "cache")}
        w_cmp, _ = child([*tv, "compare", scene_name, "--resolution", str(resolution)], env)
        env["TEXVAL_CACHE_DIR"] = os.path.join(tmp, "cache2")
        w_sw, _ = child([*tv, "sweep", scene_name, "--resolution", str(resolution), "--bias", "log:1e-5:1e-1:64", "--out", os.path.join(tmp, "s"), "--quiet"], env)
        print(f"whole processes, empty cache: compare {w_cmp:.2f} s, sweep of 64 biases {w_sw:.2f} s (ratio {w_sw / w_cmp:.2f}; the sweep also writes its report)")
        for n in (64, 1024):
            mb = rss_of([*tv, "sweep", scene_name, "--resolution", res, "--bias", f"log:1e-5:1e-1:{n}", "--out", os.path.join(tmp, f"m{n}"), "--quiet"], env)
            print(f"peak RSS, sweep of {n:4d} bias values at {res} texels: {mb:.0f} MB")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="spot_cube")
    ap.add_argument("--resolution", type=int, default=2048)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rss-resolutions", default="256,512,1024,2048", help="map resolutions of the peak-RSS sweeps")
    ap.add_argument("--skip-processes", action="store_true")
    a = ap.parse_args(argv)
    in_process(a.scene, a.resolution, a.repeat)
    if not a.skip_processes:
        processes(a.scene, a.resolution, a.rss_resolutions)


if __name__ == "__main__":
    main()
