"""``texval bench``: the regression benchmark, over the cases of every technique.

Each technique contributes cases (:meth:`Technique.bench_cases`: library
scenes x a few settings, some marked ``quick`` for CI) and measures them
itself (:meth:`Technique.bench_run`: its result entries, scored with the
same code as ``texval compare``, and its frame time). Times are compared as
*ratios to a calibration step measured in the same run* (the reference's
exact-visibility time of the same scene,
:func:`texval.reference.render_reference`), never as absolute seconds, so a
baseline made on one machine holds on another.

A case fails when an error metric of one of its entries worsens by more
than the technique's tolerance (:attr:`Technique.bench_tolerances`: new >
old x (1 + rel) + abs), or when its time ratio worsens by more than
:data:`TIME_RATIO_TOLERANCE` (2x). ``texval bench`` then exits 1 and names
the case.

Timing is the noisy half, so three rules keep a slow frame from failing a
run that has no regression:

- the calibration is measured right before each case (the median of
  ``repeat`` reference frames), not once per scene, so a change in the
  machine's load between a scene's cases reaches both sides of the ratio;
- a case whose time ratio is over the limit is measured again, with a fresh
  calibration, up to :data:`TIME_CONFIRM_ATTEMPTS` more times, and fails only
  if every attempt is over (the kept result is the attempt with the lowest
  ratio; ``time_ratio_attempts`` lists them all). A real slow-down repeats;
  a burst of load does not;
- the limit is 2x: the ratio of a llvmpipe frame to a Mitsuba frame also
  moves between machines (CI, on a machine other than the one that made the
  baseline, measured ``directional_cube`` at 2.08 against 1.57, 1.32x, and
  ``reflect_room`` cube at 0.93 against 0.60 in one run, while the sphere and
  box cases beside it stayed within 1.03x). The regressions the time check
  is for (a lost warm-up, a recompile or readback per frame, a loop gone
  quadratic) cost several times the frame. The baseline is ``benchmarks/baseline.json`` and changes only with
``--update-baseline``. Each case also records ``technique_ms`` (what a
renderer using the technique pays, as ``timing_ms.technique``) and its
ratio ``technique_ratio``, reported but not checked.

Configuration knobs through which a worse default shows up as a regression:
``TEXVAL_DEFAULT_BIAS`` (the shadow cases whose bias is ``default``) and
``TEXVAL_DEFAULT_CUBE_RESOLUTION`` (the reflection cases whose cube
resolution is ``default``).
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

from texval import __version__
from texval.errors import OptionError, TexvalError

BENCH_FORMAT = 1

#: A time ratio (raster / reference, same run) may grow by at most this factor (module docstring: why 2).
TIME_RATIO_TOLERANCE = 2.0

#: How many more times a case over the time limit is measured before it counts as a regression.
TIME_CONFIRM_ATTEMPTS = 2


def all_cases() -> list:
    from texval.techniques.registry import TECHNIQUES

    return [c for t in TECHNIQUES for c in t.bench_cases()]


def select(quick: bool, only: str | None = None):
    cases = [c for c in all_cases() if c.quick] if quick else all_cases()
    if only:
        cases = [c for c in cases if only in c.name]
        if not cases:
            raise OptionError("--case", f"no case matches {only!r}")
    return cases


def _median_time(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), out


def _configs(technique, case):
    """The option groups of a case: the technique's configs with the fields of ``case.settings["config"]``."""
    import dataclasses

    given = case.settings.get("config", {})
    out = {}
    for cls in technique.configs:
        names = {f.name for f in dataclasses.fields(cls)}
        out[cls] = cls(**{k: v for k, v in given.items() if k in names})
    return out


def run_suite(cases, *, repeat: int = 3, progress=None) -> dict:
    """Measure ``cases``; returns the results document (see :func:`compare_to_baseline`)."""
    from texval.reference import render_reference, versions
    from texval.scenes import load_scene
    from texval.techniques.registry import technique
    from texval.techniques.session import Session

    from texval.rasterized.gl import gl_context

    say = progress or (lambda m: None)
    results = []
    scenes, calib, sessions = {}, {}, {}
    with gl_context() as ctx:
        try:
            for case in cases:
                t = technique(case.technique)
                if case.scene not in scenes:
                    sc = load_scene(case.scene)
                    scenes[case.scene] = sc
                    render_reference(sc, shaded=False)  # warm-up (JIT)
                    sessions[case.scene] = Session(sc, ctx=ctx)
                sc = scenes[case.scene]
                # the calibration right before the case (module docstring)
                calib[case.scene], _ = _median_time(lambda: render_reference(sc, shaded=False), repeat)
                s = sessions[case.scene]
                s.configs = _configs(t, case)
                r = t.bench_run(s, case, repeat)
                ms = float(r["raster_ms"])
                results.append({
                    "case": case.name, "technique": t.name, "scene": case.scene, **r.get("extra", {}),
                    "raster_ms": round(ms, 3), "technique_ms": round(float(r["technique_ms"]), 3),
                    "reference_ms": round(calib[case.scene], 3),
                    "time_ratio": ms / calib[case.scene], "technique_ratio": float(r["technique_ms"]) / calib[case.scene],
                    t.result_key: r["entries"],
                })
                say(f"{case.name}: {ms:.1f} ms")
        finally:
            for sess in sessions.values():
                sess.close()
    return {
        "format": BENCH_FORMAT,
        "versions": {"texval": __version__, **versions()},
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        **{k: v for t in _techniques() for k, v in t.bench_info().items()},
        # "metrics": the first technique's tolerances, flat as the format always had them; "techniques": every one's
        "tolerances": {"metrics": _techniques()[0].bench_tolerances, "time_ratio": TIME_RATIO_TOLERANCE,
                       "techniques": {t.name: t.bench_tolerances for t in _techniques()}},
        "results": results,
    }


def _techniques():
    from texval.techniques.registry import TECHNIQUES

    return TECHNIQUES


def time_regressed(result: dict, base: dict | None) -> bool:
    """Whether ``result``'s time ratio is over :data:`TIME_RATIO_TOLERANCE` x the baseline case ``base``'s."""
    return base is not None and result["time_ratio"] > base["time_ratio"] * TIME_RATIO_TOLERANCE


def confirm_time_regressions(doc: dict, baseline: dict, cases, *, repeat: int, attempts: int = TIME_CONFIRM_ATTEMPTS,
                             progress=None) -> dict:
    """``doc`` with every case over the time limit measured again, up to ``attempts`` more times.

    Each attempt is a fresh :func:`run_suite` of the case alone (its own
    calibration). The case keeps the attempt with the lowest time ratio, and
    ``time_ratio_attempts`` records every attempt's ratio in order; a case
    still over the limit after all attempts is a regression for
    :func:`compare_to_baseline`. Cases within the limit are left as measured.
    """
    base = {r["case"]: r for r in baseline.get("results", [])}
    by_name = {c.name: c for c in cases}
    say = progress or (lambda m: None)
    results = []
    for r in doc["results"]:
        b = base.get(r["case"])
        tries = [r]
        while time_regressed(tries[-1], b) and len(tries) <= attempts and r["case"] in by_name:
            say(f"{r['case']}: time ratio {tries[-1]['time_ratio']:.3f} over {TIME_RATIO_TOLERANCE:g} x baseline "
                f"{b['time_ratio']:.3f}; measuring again ({len(tries)} of {attempts})")
            tries.append(run_suite([by_name[r["case"]]], repeat=repeat)["results"][0])
        if len(tries) > 1:
            best = min(tries, key=lambda x: x["time_ratio"])
            r = {**best, "time_ratio_attempts": [x["time_ratio"] for x in tries]}
        results.append(r)
    return {**doc, "results": results}


def compare_to_baseline(current: dict, baseline: dict) -> list[str]:
    """Regressions of ``current`` against ``baseline``: one message per failing case and quantity."""
    from texval.techniques.registry import technique

    base = {r["case"]: r for r in baseline.get("results", [])}
    problems = []
    for r in current["results"]:
        b = base.get(r["case"])
        if b is None:
            continue
        if time_regressed(r, b):
            tries = r.get("time_ratio_attempts")
            also = f" (best of {len(tries)} attempts: {', '.join(f'{x:.3f}' for x in tries)})" if tries else ""
            problems.append(
                f"{r['case']}: time ratio raster/reference {r['time_ratio']:.3f} > {TIME_RATIO_TOLERANCE:g} x baseline "
                f"{b['time_ratio']:.3f}{also}"
            )
        t = technique(r["technique"])
        idk = t.entry_id
        bentries = {e[idk]: e for e in b.get(t.result_key, [])}
        for e in r.get(t.result_key, []):
            be = bentries.get(e[idk])
            if be is None or be.get("status") != "ok":
                continue
            if e.get("status") != "ok":
                problems.append(f"{r['case']}: {t.entry_label} {e[idk]} is {e.get('status')} (baseline ok)")
                continue
            for k, tol in t.bench_tolerances.items():
                if be.get(k) is None or e.get(k) is None:
                    continue
                limit = be[k] * (1 + tol["rel"]) + tol["abs"]
                if e[k] > limit:
                    problems.append(f"{r['case']}: {t.entry_label} {e[idk]} {k} {e[k]:.5f} > allowed {limit:.5f} (baseline {be[k]:.5f})")
    return problems


def merge_baseline(baseline: dict | None, current: dict) -> dict:
    """The baseline after ``--update-baseline``: this run's cases replace theirs, the other cases are kept.

    The run's top-level keys (versions, machine, default bias, tolerances)
    replace the old ones; ``results`` holds the baseline's cases that were
    not measured, then every measured case as measured now.
    """
    base = baseline or {}
    measured = {r["case"] for r in current["results"]}
    merged = {**base, **{k: v for k, v in current.items() if k != "results"}}
    merged["results"] = [r for r in base.get("results", []) if r["case"] not in measured] + list(current["results"])
    return merged


def missing_cases(current: dict, baseline: dict) -> list[str]:
    names = {r["case"] for r in baseline.get("results", [])}
    return [r["case"] for r in current["results"] if r["case"] not in names]


def load_baseline(path: Path) -> dict:
    import json

    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise TexvalError(f"{path}: no baseline; run texval bench --update-baseline first") from None
    except json.JSONDecodeError as exc:
        raise TexvalError(f"{path}: not valid JSON ({exc})") from None


def write_json(path: Path, doc: dict) -> None:
    from texval.kit.io import write_json as write

    write(path, doc, mkdir=True)


def rows(doc: dict, baseline: dict | None) -> list[list[str]]:
    """The bench table: case, entry, metrics, raster ms, reference ms, ratio, baseline ratio."""
    from texval.techniques.registry import technique

    bres = {r["case"]: r for r in (baseline or {}).get("results", [])}
    out = []
    for r in doc["results"]:
        t = technique(r["technique"])
        br = bres.get(r["case"])
        for e in r.get(t.result_key, []):
            metrics = e.get("status") if e.get("status") != "ok" else ", ".join(
                f"{k} {e[k]:.5g}" for k in t.bench_tolerances if e.get(k) is not None)
            out.append([r["case"], f"{t.entry_label} {e[t.entry_id]}", metrics, f"{r['raster_ms']:.1f}", f"{r['reference_ms']:.1f}",
                        f"{r['time_ratio']:.2f}", f"{br['time_ratio']:.2f}" if br else "new"])
    return out
