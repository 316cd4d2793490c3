"""texval sweep: one-pass bias axis, identity with compare, exact properties,
analytic predictions, cache, resume after a kill, and Dask."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tolerances as tol

from texval.kit.axes import parse_axis
from helpers import build_result
from texval.techniques.shadow_map.sweep import Unit, lit_count_needed, reference_payload, run_unit
from texval.errors import OptionError
from helpers import ShadowMapConfig

LIBRARY = ["spot_cube", "directional_cube", "point_ring", "grazing", "thin_caster"]


def test_parse_axis():
    assert parse_axis("--bias", "0,1e-4,1e-3") == [0.0, 1e-4, 1e-3]
    v = parse_axis("--bias", "log:1e-5:1e-1:5")
    assert v[0] == pytest.approx(1e-5) and v[-1] == pytest.approx(1e-1) and len(v) == 5
    assert np.allclose(np.diff(np.log10(v)), 1.0)
    assert parse_axis("--bias", "lin:0:0.1:11")[1] == pytest.approx(0.01)
    assert parse_axis("--resolution", "256,512", int) == [256, 512]
    assert parse_axis("--filter", "none,pcf3", str, ("none", "pcf3")) == ["none", "pcf3"]
    for bad in ("", "log:0:1:3", "log:1:2", "lin:0:1:0", "1,,2", "abc", "1,1", "nan"):
        with pytest.raises(OptionError, match="--bias"):
            parse_axis("--bias", bad)
    with pytest.raises(OptionError, match="--resolution"):
        parse_axis("--resolution", "256.5", int)
    with pytest.raises(OptionError, match="pcf9"):
        parse_axis("--filter", "pcf9", str, ("none", "pcf3"))


def test_lit_count_needed():
    assert lit_count_needed(1) == 1
    assert lit_count_needed(4) == 2
    assert lit_count_needed(9) == 5
    assert lit_count_needed(25) == 13


@pytest.mark.parametrize("filt", ["none", "pcf3", "pcf5", "depth-bilinear", "hw"])
@pytest.mark.parametrize("name", ["spot_cube", "point_ring"])
def test_sweep_rows_equal_compare(renderer, scene, reference, name, filt):
    """Every sweep row is exactly what texval compare --bias B gives."""
    sc = scene(name)
    ref = reference(name)
    biases = [0.0, 1e-3, 4e-3, 0.0125, 0.05]
    unit = Unit("moderngl", 0, 512, 0.0, 0.0, filt, "d24")
    rows = run_unit(sc, unit, biases, reference_payload(ref, 0), renderer, base=ShadowMapConfig(), images=False)["rows"]
    for row in rows:
        cfg = unit.settings(ShadowMapConfig(), row["bias"])
        res = build_result(sc, "moderngl", cfg, ref, renderer.render(sc, cfg, lights=[0]), [0])["lights"][0]
        for k in ("acne_rate", "leak_rate", "boundary_error_px", "texel_world", "receiver_pixels"):
            assert row[k] == res[k], (row["bias"], k, row[k], res[k])


@pytest.mark.parametrize("name", LIBRARY)
def test_monotone_along_bias(renderer, scene, reference, name):
    """With filter none, acne never rises and leaks never fall as the bias grows."""
    biases = [float(b) for b in np.geomspace(1e-5, 0.3, 48)]
    unit = Unit("moderngl", 0, 1024, 0.0, 0.0, "none", "d24")
    rows = run_unit(scene(name), unit, biases, reference_payload(reference(name), 0), renderer, base=ShadowMapConfig(), images=False)["rows"]
    acne = [r["acne_rate"] for r in rows]
    leak = [r["leak_rate"] for r in rows]
    assert all(a >= b for a, b in zip(acne, acne[1:]))
    assert all(a <= b for a, b in zip(leak, leak[1:]))
    assert acne[0] > acne[-1]


@pytest.mark.parametrize("resolution", [256, 512, 1024, 2048])
def test_grazing_prediction(renderer, scene, reference, resolution):
    """On grazing, the predicted acne curve follows the measured one, and the critical biases agree within 2x.

    At 256 texels a texel is stretched 9.6x along the light on the floor
    (55 cm), so the far ends of the shadows are displaced by more than the
    contract's 2 px band and count as acne at any bias: the measured acne
    floors at about 0.002 and the contract's critical bias (acne <= 0.001)
    does not exist there. The curve test still covers that resolution.
    """
    biases = [float(b) for b in np.geomspace(1e-4, 1.0, 96)]
    unit = Unit("moderngl", 0, resolution, 0.0, 0.0, "none", "d24")
    res = run_unit(scene("grazing"), unit, biases, reference_payload(reference("grazing"), 0), renderer, base=ShadowMapConfig(), images=False)
    gap = max(abs(r["acne_rate"] - r["predicted_acne_rate"]) for r in res["rows"])
    assert gap <= tol.PREDICTED_CURVE_MAX_GAP, gap
    s = res["summary"]
    assert s["predicted_critical_bias"] is not None
    if resolution == 256:
        assert s["critical_bias"] is None and min(r["acne_rate"] for r in res["rows"]) < tol.GRAZING_256_ACNE_FLOOR_MAX
    else:
        assert 1 / tol.PREDICTION_AGREEMENT <= s["critical_bias"] / s["predicted_critical_bias"] <= tol.PREDICTION_AGREEMENT, s


def test_too_much_bias_is_where_the_leak_clearly_grew():
    """Twice the best bias's leak rate and two percentage points more; the largest bias when it never gets there."""
    from texval.techniques.shadow_map.sweep import too_much_bias

    def rows(leaks, acne=None):
        acne = acne or [0.5, 0.02] + [0.0] * (len(leaks) - 2)
        return [{"bias": 0.01 * (i + 1), "acne_rate": a, "leak_rate": l} for i, (a, l) in enumerate(zip(acne, leaks))]

    # best bias 0.03 (least acne + leak), leak 0.01 there: 'clearly' needs >= 0.03 (2x is 0.02, +0.02 is 0.03)
    r = rows([0.0, 0.0, 0.01, 0.015, 0.025, 0.029, 0.031, 0.2])
    assert too_much_bias(r) == (0.07, True)
    # a leak that doubles but stays within two points is not 'clearly' more
    assert too_much_bias(rows([0.0, 0.0, 0.002, 0.003, 0.004, 0.005, 0.0059, 0.006])) == (0.08, False)
    # a leak already high at the best bias must double
    assert too_much_bias(rows([0.2, 0.2, 0.2, 0.3, 0.39, 0.41]))[0] == 0.06


@pytest.mark.parametrize("name", ["spot_cube", "directional_cube", "point_ring", "grazing", "thin_caster", "fence",
                                  "lightmap_room"])
def test_default_bias_axis_reaches_peter_panning(renderer, scene, reference, name):
    """The default axis (log:1e-5:TOP:64, TOP from the predicted critical bias at the lowest resolution) reaches a
    bias where the leak rate has clearly grown, on every library scene with a shadow-casting light, at 256 texels.

    Its prediction (from the reference alone, no GL) equals the sweep unit's (fitted to the rasterizer's G-buffer).
    """
    from texval.techniques.shadow_map.sweep import DEFAULT_BIAS_TOP_FACTOR, default_bias_axis, too_much_bias

    sc, ref = scene(name), reference(name)
    lights = [i for i, lt in enumerate(sc.lights) if lt.casts_shadows]
    biases, record = default_bias_axis(sc, ref, lights, [2048, 256, 512])
    assert record["derived"] and record["resolution"] == 256 and len(biases) == 64
    assert biases[0] == pytest.approx(1e-5) and record["spec"].startswith("log:1e-05:")
    top = max(v for v in record["predicted_critical_bias"].values())
    assert biases[-1] >= DEFAULT_BIAS_TOP_FACTOR * top
    for li in lights:
        res = run_unit(sc, Unit("moderngl", li, 256, 0.0, 0.0, "none", "d24"), biases, reference_payload(ref, li), renderer, base=ShadowMapConfig(),
                       images=True)
        assert res["summary"]["predicted_critical_bias"] == pytest.approx(record["predicted_critical_bias"][str(li)],
                                                                         rel=tol.PREDICTION_FIT_RTOL)
        bias, grown = too_much_bias(res["rows"])
        assert grown, (name, li, bias)
        # the report's "too much bias" overlay is that bias, and it says the leak grew
        (high,) = [e for _, e, _ in res["images"] if e["kind"] == "overlay" and e["which"] == "high"]
        assert high["bias"] == bias and high["leak_grew"] is True and high["filter"] == "none"


# -- sweeps through the command line -------------------------------------------------

def run_sweep(out, *extra, env=None, scene="spot_cube"):
    cmd = [sys.executable, "-m", "texval", "sweep", scene, "--out", str(out), "--quiet", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)


def read_rows(path, drop=("raster_ms", "technique_ms")):
    with open(path) as fh:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(fh)]


@pytest.fixture
def cache_env(tmp_path):
    env = {**os.environ, "TEXVAL_CACHE_DIR": str(tmp_path / "cache")}
    return env


def test_sweep_outputs_and_cli_errors(tmp_path, cache_env):
    out = tmp_path / "s"
    p = run_sweep(out, "--bias", "1e-3,1e-2,5e-2", "--resolution", "256,512", env=cache_env)
    assert p.returncode == 0, p.stderr
    rows = read_rows(out / "sweep.csv", drop=())
    assert len(rows) == 6
    from texval.techniques.shadow_map.sweep import CONTRACT_COLUMNS

    assert list(rows[0])[: len(CONTRACT_COLUMNS)] == CONTRACT_COLUMNS
    assert "aliasing_m_p95" in rows[0] and float(rows[0]["aliasing_m_p95"]) > 0
    summary = json.loads((out / "summary.json").read_text())
    assert {e["resolution"] for e in summary["entries"]} == {256, 512}
    for e in summary["entries"]:
        assert {"critical_bias", "predicted_critical_bias", "best"} <= set(e)
    assert (out / "report.html").stat().st_size > 10000
    assert summary["bias_axis"] == {"spec": "1e-3,1e-2,5e-2", "derived": False}
    # without --bias: the derived default axis, recorded
    p = run_sweep(tmp_path / "d", "--resolution", "256", env=cache_env)
    assert p.returncode == 0, p.stderr
    axis = json.loads((tmp_path / "d" / "summary.json").read_text())["bias_axis"]
    biases = sorted(float(r["bias"]) for r in read_rows(tmp_path / "d" / "sweep.csv"))
    assert axis["derived"] is True and len(biases) == 64
    assert axis["spec"] == f"log:1e-05:{biases[-1]:g}:64" and biases[-1] >= 10 * axis["predicted_critical_bias"]["0"]
    bad = run_sweep(tmp_path / "b", "--bias", "log:0:1:3", env=cache_env)
    assert bad.returncode == 2 and bad.stderr.strip().startswith("texval: error: option --bias")
    assert "Traceback" not in bad.stderr


CACHE_TIMING = """
import sys, time
from texval.scenes import load_scene
from texval.reference.cache import cached_reference
scene = load_scene("spot_cube")
t0 = time.perf_counter()
frame, hit = cached_reference(scene, shaded=True)
print(hit, time.perf_counter() - t0, "mitsuba" in sys.modules)
"""


def test_reference_cache_speedup(cache_env):
    """A second sweep process gets the reference from the cache faster (tolerances.CACHE_SPEEDUP_MIN), without starting Mitsuba."""
    runs = []
    for _ in range(2):
        p = subprocess.run([sys.executable, "-c", CACHE_TIMING], capture_output=True, text=True, env=cache_env, timeout=300)
        assert p.returncode == 0, p.stderr
        hit, secs, mitsuba_loaded = p.stdout.split()
        runs.append((hit == "True", float(secs), mitsuba_loaded == "True"))
    (hit1, t_miss, _), (hit2, t_hit, mi2) = runs
    assert (hit1, hit2) == (False, True)
    assert not mi2
    assert t_miss / t_hit >= tol.CACHE_SPEEDUP_MIN, runs


def test_reference_cache_hit_and_corrupt_entries(tmp_path, cache_env, scene, monkeypatch):
    """Cached frames equal fresh ones; truncated or altered entries are detected and recomputed."""
    import texval.reference.cache as cache

    monkeypatch.setenv("TEXVAL_CACHE_DIR", cache_env["TEXVAL_CACHE_DIR"])
    sc = scene("spot_cube")
    f1, hit1 = cache.cached_reference(sc, shaded=True)
    f2, hit2 = cache.cached_reference(sc, shaded=True)
    assert (hit1, hit2) == (False, True)
    assert np.array_equal(f1.light(0).visibility, f2.light(0).visibility)
    assert np.array_equal(f1.light(0).receivers, f2.light(0).receivers)
    assert np.array_equal(f1.position, f2.position, equal_nan=True)
    entries = list((Path(cache_env["TEXVAL_CACHE_DIR"]) / "reference").glob("*.npz"))
    assert len(entries) == 1
    data = entries[0].read_bytes()
    entries[0].write_bytes(data[: len(data) // 2])  # truncated
    f3, hit3 = cache.cached_reference(sc, shaded=True)
    assert hit3 is False and np.array_equal(f3.light(0).visibility, f1.light(0).visibility)
    raw = bytearray(entries[0].read_bytes())  # bytes changed inside an array: digest mismatch
    npy = raw.find(b"\x93NUMPY", raw.find(b"L0_visibility.npy"))
    start = npy + 10 + int.from_bytes(raw[npy + 8 : npy + 10], "little")
    raw[start + 4000 : start + 4010] = b"\x07" * 10
    entries[0].write_bytes(bytes(raw))
    with pytest.raises(cache.CorruptEntry):
        cache.load_frame(entries[0])
    _, hit4 = cache.cached_reference(sc, shaded=True)
    assert hit4 is False
    _, hit5 = cache.cached_reference(sc, shaded=True)
    assert hit5 is True
    assert cache.scene_digest(sc.translated([1.0, 0.0, 0.0])) != cache.scene_digest(sc)


def test_concurrent_sweeps_share_cache(tmp_path, cache_env):
    """Two sweeps started together on one cache both finish with identical results."""
    args = ("--bias", "1e-3,1e-2", "--resolution", "256")
    cmds = [[sys.executable, "-m", "texval", "sweep", "spot_cube", "--out", str(tmp_path / f"c{i}"), "--quiet", *args] for i in range(2)]
    procs = [subprocess.Popen(c, env=cache_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in cmds]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    assert read_rows(tmp_path / "c0" / "sweep.csv") == read_rows(tmp_path / "c1" / "sweep.csv")
    entries = list((Path(cache_env["TEXVAL_CACHE_DIR"]) / "reference").glob("*"))
    assert len([e for e in entries if e.suffix == ".npz"]) == 1
    assert not [e for e in entries if e.name.endswith(".tmp")]


@pytest.mark.slow  # 32 s: a sweep killed mid-run, then resumed
def test_resume_after_kill(tmp_path, cache_env):
    """Kill a real sweep midway; the restarted sweep loses no row and writes none twice."""
    out = tmp_path / "r"
    args = ["--bias", "log:1e-4:1e-1:8", "--resolution", "256,512,1024,2048", "--filter", "none,pcf3"]
    cmd = [sys.executable, "-m", "texval", "sweep", "spot_cube", "--out", str(out), "--quiet", *args]
    p = subprocess.Popen(cmd, env=cache_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600
    while time.time() < deadline:
        done = list((out / "units").glob("*.json")) if (out / "units").exists() else []
        if len(done) >= 2:
            break
        if p.poll() is not None:
            pytest.fail("the sweep finished before it could be killed")
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    finished = {f.name for f in (out / "units").glob("*.json")}
    assert 2 <= len(finished) < 8
    before = read_rows(out / "sweep.csv", drop=())
    # the unit files are the record; sweep.csv is rebuilt from them after each
    # unit, so a kill between a unit's file and that rebuild leaves the CSV one
    # unit behind (the restart rebuilds it)
    assert len(before) in (8 * len(finished), 8 * (len(finished) - 1))
    mtimes = {f.name: f.stat().st_mtime_ns for f in (out / "units").glob("*.json")}
    p2 = run_sweep(out, *args, env=cache_env)
    assert p2.returncode == 0, p2.stderr
    after = read_rows(out / "sweep.csv", drop=())
    assert len(after) == 64
    keys = [(r["resolution"], r["filter"], r["bias"]) for r in after]
    assert len(set(keys)) == 64  # none twice
    for r in before:  # nothing finished lost or rewritten
        assert r in after
    for name, m in mtimes.items():
        assert (out / "units" / name).stat().st_mtime_ns == m
    # identical to an uninterrupted sweep (timings aside)
    fresh = tmp_path / "fresh"
    p3 = run_sweep(fresh, *args, env=cache_env)
    assert p3.returncode == 0, p3.stderr
    assert sorted(map(str, read_rows(fresh / "sweep.csv"))) == sorted(map(str, read_rows(out / "sweep.csv")))


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


DASK = pytest.mark.skipif(shutil.which("dask") is None and not (Path(sys.executable).parent / "dask").exists(), reason="dask CLI missing")


@contextlib.contextmanager
def dask_cluster(cache_env, workers=2):
    """A scheduler and ``workers`` one-thread workers on 127.0.0.1; yields (address, env)."""
    dask = str(Path(sys.executable).parent / "dask")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**cache_env, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(workers):
            procs.append(subprocess.Popen([dask, "worker", addr, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                                           "--no-dashboard", "--memory-limit", "4GB"],
                                          env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(addr, timeout=60) as c:
            c.wait_for_workers(workers, timeout=120)
        yield addr, env
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


@DASK
@pytest.mark.slow  # 40 s: a two-worker cluster's start and a sweep on it
def test_dask_cluster_matches_in_process(tmp_path, cache_env):
    """A scheduler and two workers on 127.0.0.1 give the same CSV as the in-process sweep."""
    with dask_cluster(cache_env) as (addr, env):
        args = ["--bias", "1e-3,1e-2,5e-2", "--resolution", "256,512", "--filter", "none,pcf3"]
        pd = run_sweep(tmp_path / "dask", *args, "--scheduler", addr, env=env)
        assert pd.returncode == 0, pd.stderr
        pi = run_sweep(tmp_path / "local", *args, env=env)
        assert pi.returncode == 0, pi.stderr
        a = read_rows(tmp_path / "dask" / "sweep.csv")
        b = read_rows(tmp_path / "local" / "sweep.csv")
        assert len(a) == 12 and a == b


@DASK
@pytest.mark.slow
def test_dask_cluster_runs_threejs_units(tmp_path, cache_env):
    """three.js units on two workers (each starts its own browser once) give the in-process sweep's rows."""
    from texval.rasterized.threejs.session import find_chromium, find_three
    from texval.scenes import library_path

    try:
        find_chromium()
        find_three()
    except Exception as exc:  # noqa: BLE001 - the environment's reason
        pytest.skip(str(exc))
    scene = tmp_path / "small.toml"
    scene.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [128, 128]"))
    with dask_cluster(cache_env) as (addr, env):
        args = ["--backend", "moderngl,threejs", "--bias", "1e-2", "--resolution", "512", "--threejs-shadow-side", "double",
                "--threejs-bias", "0,-0.002,-0.005"]
        pd = run_sweep(tmp_path / "dask", *args, "--scheduler", addr, env=env, scene=str(scene))
        assert pd.returncode == 0, pd.stderr
        pi = run_sweep(tmp_path / "local", *args, env=env, scene=str(scene))
        assert pi.returncode == 0, pi.stderr
        a = read_rows(tmp_path / "dask" / "sweep.csv")
        b = read_rows(tmp_path / "local" / "sweep.csv")
        assert len(a) == 4 and sorted(map(str, a)) == sorted(map(str, b))
        assert sum(r["backend"] == "threejs" for r in a) == 3


@DASK
@pytest.mark.slow
def test_dask_cluster_runs_babylon_units(tmp_path, cache_env):
    """Babylon.js units on two workers (each starts its own browser once) give the in-process sweep's rows."""
    from texval.rasterized.babylon.session import find_babylon, find_chromium
    from texval.scenes import library_path

    try:
        find_chromium()
        find_babylon()
    except Exception as exc:  # noqa: BLE001 - the environment's reason
        pytest.skip(str(exc))
    scene = tmp_path / "small.toml"
    scene.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [96, 96]"))
    with dask_cluster(cache_env) as (addr, env):
        args = ["--backend", "moderngl,babylon", "--bias", "1e-2", "--resolution", "512", "--babylon-bias", "5e-5,1e-3,5e-3",
                "--babylon-filter", "pcf"]
        pd = run_sweep(tmp_path / "dask", *args, "--scheduler", addr, env=env, scene=str(scene))
        assert pd.returncode == 0, pd.stderr
        pi = run_sweep(tmp_path / "local", *args, env=env, scene=str(scene))
        assert pi.returncode == 0, pi.stderr
        a = read_rows(tmp_path / "dask" / "sweep.csv")
        b = read_rows(tmp_path / "local" / "sweep.csv")
        assert len(a) == 4 and sorted(map(str, a)) == sorted(map(str, b))
        assert sum(r["backend"] == "babylon" for r in a) == 3


@DASK
@pytest.mark.slow  # about 60 s: a two-worker cluster's start and a lit ibl sweep on it
def test_dask_cluster_runs_ibl_units(tmp_path, cache_env):
    """Image-based lighting units of the lit glossy room (lit capture, lit-surroundings reference) on two workers
    give the in-process sweep's ibl.csv and ibl_nv.csv rows (timings aside)."""
    from texval.scenes import library_path

    scene = tmp_path / "small.toml"
    lib = library_path("glossy_room_lit")
    scene.write_text(lib.read_text().replace("resolution = [256, 256]", "resolution = [40, 40]")
                     .replace('"textures/', f'"{lib.parent}/textures/'))
    args = ["--cube-resolution", "16", "--ibl-samples", "4,8", "--reflection", "cube", "--reference-spp", "64", "--resolution", "512"]

    def rows(path):
        return sorted(map(str, read_rows(path, drop=())), key=str) if path.name == "ibl_nv.csv" else sorted(
            str({k: v for k, v in r.items() if not k.endswith("_ms")}) for r in read_rows(path, drop=()))

    with dask_cluster(cache_env) as (addr, env):
        pd = run_sweep(tmp_path / "dask", *args, "--scheduler", addr, env=env, scene=str(scene))
        assert pd.returncode == 0, pd.stderr
        pi = run_sweep(tmp_path / "local", *args, env=env, scene=str(scene))
        assert pi.returncode == 0, pi.stderr
    a, b = rows(tmp_path / "dask" / "ibl.csv"), rows(tmp_path / "local" / "ibl.csv")
    assert len(a) == 2 * 9 and a == b  # 9 receivers (floor, ceiling, 3 walls, 4 spheres) x 2 sample counts
    ok = [r for r in read_rows(tmp_path / "dask" / "ibl.csv", drop=()) if r["status"] == "ok" and r["radiance_mae"]]
    assert len(ok) >= 2 * 5 and all(float(r["radiance_mae"]) > 0 for r in ok)
    assert rows(tmp_path / "dask" / "ibl_nv.csv") == rows(tmp_path / "local" / "ibl_nv.csv")
