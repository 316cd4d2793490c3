"""Where the reference's time goes: texval's reference beside bare Mitsuba ray queries for the same rays.

For each scene, in one run, side by side:

bare Mitsuba (``llvm_ad_rgb``)
    One ``mi.load_dict`` of the scene (scene build), the pixel-centre rays
    (ray generation), ``ray_intersect`` plus one ``ray_test`` per light
    (traversal) and the hits' arrays to numpy (readback), for 1 ray a
    pixel and for the K x K sub-pixel grid of V*_ss. In a scene with
    opacity maps the same rays walk the masks, in two symbolic loops of
    plain Mitsuba calls: camera rays pass hits whose null transmission
    exceeds 0.5, shadow rays multiply the null transmissions they pass
    (one ``ray_test`` would treat a cut-out texel as solid: not the rays
    the reference must trace).
texval
    ``render_reference`` of the same scene: ``visibility`` (1 a pixel),
    ``supersample`` (V*_ss: adaptive and full grid) and ``caster_count``,
    each as the ratio to the bare queries of the same rays; the Mitsuba
    scene builds it made (one a process: :func:`texval.reference.mitsuba_kit.built_scene`).

Kernel compilation is measured as the difference between a fresh process
whose Dr.Jit kernel cache (``DRJIT_CACHE_DIR``) is an empty folder (cache
off: every kernel compiled) and a fresh process whose kernel cache holds
the kernels (cache on); each process measures its first call (cold) and
then the median of ``--repeat`` calls (warm, kernels in memory).

``--compare`` also times ``texval compare SCENE --json`` as whole processes:
with an empty reference cache (cold) and again on that cache (warm), with
each one's peak resident memory. ``--compare-repeat N`` takes N such pairs,
each beside a fresh process's first call of the bare queries (a big scene's
single runs vary by 20 % on a shared machine), and prints the medians.
``--big N,S`` adds a generated scene (not in the library) of a spot light
over a floor and N icospheres of subdivision S, written to a temporary
folder; ``--big-only`` leaves the library scenes out.

Only ratios measured in one run mean anything on a shared machine; the load
average is printed with them. ``--tiny`` runs a 32 x 32 view of spot_cube
with K = 2 and one repeat (the test suite runs it so the benchmark stays
runnable).

Usage::

    python benchmarks/bench_reference_limit.py [SCENE ...] [--size 512] [--k 4] [--repeat 3] [--compare]
        [--compare-repeat N] [--big N,S [--big-only]] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def _ms(t0):
    return (time.perf_counter() - t0) * 1e3


def _scene(name, size):
    from dataclasses import replace

    from texval.scenes import load_scene

    sc = load_scene(name)
    cam = sc.camera
    h = int(size)
    w = max(1, round(cam.width * h / cam.height))
    return replace(sc, camera=replace(cam, resolution=(w, h)))


def _bare(mi, sc, k):
    """Bare Mitsuba: build, ray generation, traversal, readback (ms) for 1 and K x K rays a pixel."""
    import drjit as dr
    import numpy as np

    from texval.reference.convert import sensor_dict, to_mitsuba_dict
    from texval.scenes.model import is_area_light

    origin = sc.camera.position
    out = {}
    t0 = time.perf_counter()
    ms = mi.load_dict(to_mitsuba_dict(mi, sc, origin, lights=False, sensor=False))
    out["build"] = _ms(t0)
    lights = [lt for lt in sc.lights if not is_area_light(lt) and lt.casts_shadows]
    masks = any(sc.material_of(o).opacity is not None for o in sc.objects)
    for tag, kk in (("1", 1), ("grid", k)):
        cam = sc.camera
        w, h = cam.width * kk, cam.height * kk
        t0 = time.perf_counter()
        d = sensor_dict(mi, sc, origin)
        d["film"]["width"], d["film"]["height"] = w, h
        sensor = mi.load_dict(d)
        idx = dr.arange(mi.UInt32, w * h)
        film = mi.Point2f((mi.Float(idx % w) + 0.5) / w, (mi.Float(idx // w) + 0.5) / h)
        ray, _ = sensor.sample_ray(0.0, 0.5, film, mi.Point2f(0.5, 0.5))
        dr.eval(ray)
        out[f"raygen_{tag}"] = _ms(t0)
        t0 = time.perf_counter()
        if masks:
            si, valid, occ = _bare_walk(mi, ms, ray, lights, origin)
        else:
            si = ms.ray_intersect(ray)
            valid = si.is_valid()
            occ = []
            for lt in lights:
                if lt.type == "directional":
                    sr = si.spawn_ray(mi.Vector3f(*[float(x) for x in -lt.direction]))
                else:
                    sr = si.spawn_ray_to(mi.Point3f(*[float(x) for x in lt.position - origin]))
                occ.append(ms.ray_test(sr, valid))
        dr.eval(si.p, si.n, valid, *occ)
        out[f"traverse_{tag}"] = _ms(t0)
        t0 = time.perf_counter()
        valid.numpy(), si.p.numpy().astype(np.float64).T, si.n.numpy().T  # numpy(): one buffer copy each
        for o in occ:
            o.numpy()
        out[f"readback_{tag}"] = _ms(t0)
        out[f"total_{tag}"] = out[f"raygen_{tag}"] + out[f"traverse_{tag}"] + out[f"readback_{tag}"]
    return out


def _bare_walk(mi, ms, ray, lights, origin, max_layers=16):
    """The same rays through opacity maps, in plain Mitsuba: each camera ray passes hits of null transmission
    above 0.5 (at most ``max_layers``), then each shadow ray multiplies the null transmissions it passes (T)."""
    import drjit as dr

    flags = mi.RayFlags.Minimal | mi.RayFlags.UV

    def null_t(si, a):
        return dr.select(a, si.bsdf().eval_null_transmission(si, a)[0], 0.0)

    def surface(ray, k, act):
        si = ms.ray_intersect(ray, flags, False, act)
        hit = act & si.is_valid()
        go = hit & (null_t(si, hit) > 0.5) & (k + 1 < max_layers)
        nxt = si.spawn_ray(ray.d)
        nxt.maxt = dr.maximum(ray.maxt - si.t, 0.0)
        return dr.select(go, nxt, ray), k + 1, go

    ray, _, _ = dr.while_loop((ray, mi.UInt32(0), mi.Bool(True)), lambda r, k, a: a, surface)
    si = ms.ray_intersect(ray)
    valid = si.is_valid()
    Ts = []
    for lt in lights:
        if lt.type == "directional":
            d = mi.Vector3f(*[float(x) for x in -lt.direction])
            spawn = lambda x, d=d: x.spawn_ray(d)  # noqa: E731
        else:
            p = mi.Point3f(*[float(x) for x in lt.position - origin])
            spawn = lambda x, p=p: x.spawn_ray_to(p)  # noqa: E731

        def shadow(r, T, k, act, spawn=spawn):
            s2 = ms.ray_intersect(r, flags, False, act)
            hit = act & s2.is_valid()
            T = dr.select(hit, T * null_t(s2, hit), T)
            go = hit & (T > 0.0) & (k + 1 < max_layers)
            return dr.select(go, spawn(s2), r), T, k + 1, go

        _, T, _, _ = dr.while_loop((spawn(si), mi.Float(1.0), mi.UInt32(0), mi.Bool(valid)), lambda r, T, k, a: a, shadow)
        Ts.append(dr.select(valid, T, 0.0))
    return si, valid, Ts


def _texval(sc, k):
    """texval's reference of ``sc``: its timings, its Mitsuba scene builds, the pixels adaptive V*_ss traced.

    Works on older versions of texval too (no ``adaptive`` argument: the
    full grid only), so that the same benchmark gives the table before a change.
    """
    import inspect

    from texval.reference import mitsuba_kit
    from texval.reference import render as rr
    from texval.reference.variants import mitsuba

    mi = mitsuba()
    builds = {"n": 0}
    load = mi.load_dict

    def counting(d, *a, **kw):
        if isinstance(d, dict) and d.get("type") == "scene":
            builds["n"] += 1
        return load(d, *a, **kw)

    has_adaptive = "adaptive" in inspect.signature(rr.render_reference).parameters
    release = getattr(mitsuba_kit, "release_scenes", lambda: None)
    release()
    mi.load_dict = counting
    try:
        kw = {"adaptive": True} if has_adaptive else {}
        t0 = time.perf_counter()
        fr = rr.render_reference(sc, shaded=False, supersample=k, depth_complexity=True, **kw)
        out = {"total_adaptive": _ms(t0), "visibility": fr.timing_ms["visibility"],
               "supersample_adaptive": fr.timing_ms.get("supersample", 0.0) if has_adaptive else None,
               "caster_count": fr.timing_ms.get("caster_count", 0.0), "builds": builds["n"]}
        stats = getattr(rr, "SUPERSAMPLE_STATS", {})
        out["traced"], out["pixels"] = stats.get("traced"), stats.get("pixels")
        fr = rr.render_reference(sc, shaded=False, supersample=k, depth_complexity=False,
                                 **({"adaptive": False} if has_adaptive else {}))
        out["supersample_full"] = fr.timing_ms.get("supersample", 0.0)
    finally:
        mi.load_dict = load
    release()
    from texval.reference.convert import to_mitsuba_dict

    t0 = time.perf_counter()
    mi.load_dict(to_mitsuba_dict(mi, sc, sc.camera.position, lights=False, sensor=False))
    out["build"] = _ms(t0)
    return out


def child(name, size, k, repeat):
    """One process: the first (cold) call, then the median of ``repeat`` warm calls, bare and texval."""
    from texval.reference.variants import mitsuba

    t0 = time.perf_counter()
    mi = mitsuba()
    res = {"import_ms": _ms(t0)}
    sc = _scene(name, size)
    res["first"] = {"bare": _bare(mi, sc, k), "texval": _texval(sc, k)}
    runs = [{"bare": _bare(mi, sc, k), "texval": _texval(sc, k)} for _ in range(max(1, repeat))]
    res["warm"] = {side: {key: (statistics.median(r[side][key] for r in runs)
                                if isinstance(runs[0][side][key], (int, float)) else None) for key in runs[0][side]}
                   for side in ("bare", "texval")}
    return res


def _run_child(name, size, k, repeat, kernel_dir):
    env = {**os.environ, "DRJIT_CACHE_DIR": kernel_dir}
    cmd = [sys.executable, __file__, "--child", name, "--size", str(size), "--k", str(k), "--repeat", str(repeat)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def _compare(name, size_note):
    """``texval compare NAME --json`` as processes, with an empty cache (cold) and again (warm): wall ms and peak memory."""
    env = {**os.environ}
    with tempfile.TemporaryDirectory() as tmp:
        env["TEXVAL_CACHE_DIR"] = tmp
        cmd = [sys.executable, "-m", "texval", "compare", name, "--json"]
        runs = [_peak_rss_kb(cmd, env) for _ in range(2)]
    (cold, cold_kb), (warm, warm_kb) = runs
    return {"cold_ms": cold, "warm_ms": warm, "cold_over_warm": cold / warm, "cold_peak_mb": cold_kb / 1024,
            "warm_peak_mb": warm_kb / 1024}


def _peak_rss_kb(cmd, env):
    """Wall ms and the peak resident memory (KB) of a child process (``resource.getrusage`` of the children)."""
    import resource

    code = ("import resource, subprocess, sys, time; t0 = time.perf_counter(); "
            "subprocess.run(sys.argv[1:], check=True, capture_output=True); "
            "print((time.perf_counter() - t0) * 1e3, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    r = subprocess.run([sys.executable, "-c", code, *cmd], capture_output=True, text=True, env=env, check=True)
    ms, kb = r.stdout.split()
    return float(ms), int(kb)


def big_scene(folder, n=32, subdivisions=7, size=512):
    """A TOML scene of a spot light over a floor and ``n`` icospheres of ``subdivisions`` (32 of 7: 10.5 M triangles)."""
    from pathlib import Path

    lines = ['format = 1', f'name = "big_{n}_{subdivisions}"', 'description = "floor and icospheres under a spot light"', '',
             '[camera]', 'position = [0.0, 7.0, 9.0]', 'look_at = [0.0, 0.0, 0.0]', 'fov_y = 45.0',
             f'resolution = [{size}, {size}]', '', '[[lights]]', 'type = "spot"', 'position = [2.0, 8.0, 3.0]',
             'look_at = [0.0, 0.0, 0.0]', 'cutoff = 50.0', 'intensity = [60.0, 60.0, 60.0]', '',
             '[materials.grey]', 'type = "diffuse"', 'albedo = [0.7, 0.7, 0.7]', '',
             '[[objects]]', 'shape = "plane"', 'size = [14.0, 14.0]', 'material = "grey"']
    cols = 8
    for i in range(n):
        x, z = (i % cols - (cols - 1) / 2) * 1.3, (i // cols - (n // cols - 1) / 2) * 1.3
        lines += ['', '[[objects]]', 'shape = "sphere"', 'radius = 0.5', f'subdivisions = {subdivisions}',
                  f'translate = [{x:.3f}, 0.6, {z:.3f}]', 'material = "grey"']
    p = Path(folder) / f"big_{n}_{subdivisions}.toml"
    p.write_text("\n".join(lines) + "\n")
    return str(p)


def _sub(a, b):
    return None if a is None or b is None else a - b


def _table(name, size, k, off, on):
    b_off, t_off = off["first"]["bare"], off["first"]["texval"]
    b_on, t_on = on["first"]["bare"], on["first"]["texval"]
    bw, tw = on["warm"]["bare"], on["warm"]["texval"]
    rows = [
        ("scene build (one load_dict)", b_on["build"], t_on["build"], bw["build"], tw["build"]),
        ("ray generation, 1 a pixel", b_on["raygen_1"], None, bw["raygen_1"], None),
        (f"ray generation, {k}x{k}", b_on["raygen_grid"], None, bw["raygen_grid"], None),
        ("kernel compilation (cache off - on), 1 a pixel", b_off["traverse_1"] - b_on["traverse_1"],
         t_off["visibility"] - t_on["visibility"], None, None),
        (f"kernel compilation (cache off - on), {k}x{k}", b_off["traverse_grid"] - b_on["traverse_grid"],
         _sub(t_off["supersample_adaptive"], t_on["supersample_adaptive"]), None, None),
        ("traversal, 1 a pixel", b_on["traverse_1"], None, bw["traverse_1"], None),
        (f"traversal, {k}x{k}", b_on["traverse_grid"], None, bw["traverse_grid"], None),
        ("readback to numpy, 1 a pixel", b_on["readback_1"], None, bw["readback_1"], None),
        (f"readback to numpy, {k}x{k}", b_on["readback_grid"], None, bw["readback_grid"], None),
        ("primary + shadow, 1 a pixel (texval: visibility)", b_on["build"] + b_on["total_1"], t_on["visibility"],
         bw["build"] + bw["total_1"], tw["visibility"]),
        (f"{k}x{k} grid, full (texval: supersample)", b_on["total_grid"], t_on["supersample_full"], bw["total_grid"],
         tw["supersample_full"]),
        (f"{k}x{k} grid, adaptive (texval: supersample)", b_on["total_grid"], t_on["supersample_adaptive"], bw["total_grid"],
         tw["supersample_adaptive"]),
        ("caster counting (bare: 1 a pixel)", b_on["total_1"], t_on["caster_count"], bw["total_1"], tw["caster_count"]),
    ]
    print(f"\n{name} {size} px high, K={k}: texval built {t_on['builds']} Mitsuba scene(s) for visibility, V*_ss and "
          f"caster counts; adaptive V*_ss traced {t_on['traced']} of {t_on['pixels']} pixels")
    print(f"{'stage':52s} {'bare cold':>10s} {'texval cold':>12s} {'ratio':>6s} {'bare warm':>10s} {'texval warm':>12s} {'ratio':>6s}")

    def f(x):
        return f"{x:10.1f}" if x is not None else " " * 10

    def r(a, b):
        return f"{b / a:6.2f}" if (a and b is not None and a > 0) else " " * 6

    for lab, bc, tc, bwv, twv in rows:
        print(f"{lab:52s} {f(bc)} {f(tc):>12s} {r(bc, tc)} {f(bwv)} {f(twv):>12s} {r(bwv, twv)}")
    bare_full = b_on["build"] + b_on["total_1"] + b_on["total_grid"]
    ref_full = t_on["visibility"] + t_on["supersample_full"] + t_on["caster_count"]
    targets = {"reference_full_over_bare": ref_full / bare_full}
    msg = f"targets (cold process, kernel cache on): reference* with the full grid / bare = {ref_full / bare_full:.2f} (target <= 2)"
    if t_on["supersample_adaptive"] is not None:
        ref_adapt = t_on["visibility"] + t_on["supersample_adaptive"] + t_on["caster_count"]
        targets["reference_adaptive_over_bare"] = ref_adapt / bare_full
        msg += f"; adaptive / bare = {ref_adapt / bare_full:.2f} (target <= 1.5)"
    print(msg)
    return targets


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=["spot_cube", "grazing", "fence"])
    ap.add_argument("--size", type=int, default=512, help="view height in pixels (width keeps the aspect)")
    ap.add_argument("--k", type=int, default=4, help="K of the K x K grid")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--compare", action="store_true", help="also time whole texval compare processes, cold and warm")
    ap.add_argument("--compare-repeat", type=int, default=1, metavar="N",
                    help="with --compare: N pairs of (cold and warm compare, a fresh bare first call), and their medians")
    ap.add_argument("--tiny", action="store_true", help="32 px spot_cube, K=2, one repeat (smoke test)")
    ap.add_argument("--json", help="write the measurements to this file")
    ap.add_argument("--big-only", action="store_true", help="with --big: leave the library scenes out")
    ap.add_argument("--big", metavar="N,S", help="also a generated scene of N icospheres of subdivision S (32,7: 10.5 M triangles)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.child, a.size, a.k, a.repeat)))
        return 0
    if a.tiny:
        a.scenes, a.size, a.k, a.repeat = ["spot_cube"], 32, 2, 1
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (only ratios within this run mean anything)")
    result = {}
    with tempfile.TemporaryDirectory() as warm_dir, tempfile.TemporaryDirectory() as scene_dir:
        if a.big:
            n, sub = (int(v) for v in a.big.split(","))
            a.scenes = ([] if a.big_only else list(a.scenes)) + [big_scene(scene_dir, n, sub, a.size)]
        for name in a.scenes:
            with tempfile.TemporaryDirectory() as cold_dir:
                off = _run_child(name, a.size, a.k, a.repeat, cold_dir)
            _run_child(name, a.size, a.k, 1, warm_dir)  # fills the kernel cache
            on = _run_child(name, a.size, a.k, a.repeat, warm_dir)
            result[name] = {"kernel_cache_off": off, "kernel_cache_on": on, "targets": _table(name, a.size, a.k, off, on)}
            if a.compare:
                pairs = []
                for r in range(a.compare_repeat):
                    if r:  # another first call of the bare queries, next to this pair's compare processes
                        on = _run_child(name, a.size, a.k, 1, warm_dir)
                    c = _compare(name, a.size)
                    b = on["first"]["bare"]
                    c["bare_ms"] = b["build"] + b["total_1"] + b["total_grid"] + on["import_ms"]
                    c["cold_over_bare"] = c["cold_ms"] / c["bare_ms"]
                    pairs.append(c)
                    print(f"texval compare {name} --json as a process: cold {c['cold_ms']:.0f} ms ({c['cold_peak_mb']:.0f} MB peak), "
                          f"warm {c['warm_ms']:.0f} ms ({c['warm_peak_mb']:.0f} MB), cold / warm = {c['cold_over_warm']:.2f} (target <= 2)")
                    print(f"  cold compare / (Mitsuba import + one scene build + bare 1 and {a.k}x{a.k} ray queries, "
                          f"{c['bare_ms']:.0f} ms) = {c['cold_over_bare']:.2f} (target <= 2 on the 10.5 M-triangle scene)")
                result[name]["compare"] = pairs[0] if len(pairs) == 1 else pairs
                if len(pairs) > 1:
                    for key, what in (("cold_over_warm", "cold / warm"), ("cold_over_bare", "cold compare / bare")):
                        v = sorted(c[key] for c in pairs)
                        print(f"  {what} over {len(v)} pairs: median {statistics.median(v):.2f} (min {v[0]:.2f}, max {v[-1]:.2f})")
    print(f"load average {os.getloadavg()[0]:.2f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
