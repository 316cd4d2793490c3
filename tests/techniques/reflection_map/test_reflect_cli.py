"""Reflections through texval compare and texval sweep: contract keys, files, resume."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest

import tolerances as tol

CONTRACT_KEYS = {"object", "method", "pixels", "parallax_error_deg_mean", "parallax_error_deg_p95", "mae",
                 "flip_mean", "delta_e2000_mean", "self_reflection_pixels"}


def texval(*args, env=None):
    return subprocess.run([sys.executable, "-m", "texval", *args], capture_output=True, text=True, env=env, timeout=600)


@pytest.mark.parametrize("method", ["cube", "sphere", "box"])
def test_compare_reflectors(tmp_path, method):
    out = tmp_path / method
    p = texval("compare", "reflect_room", "--reflection", method, "--cube-resolution", "128", "--json", "--out", str(out))
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert res["lights"] == [] and res["reflection_settings"]["method"] == method
    (e,) = res["reflectors"]
    assert CONTRACT_KEYS <= set(e) and e["status"] == "ok" and e["method"] == method and e["pixels"] > 10000
    if method == "box":
        assert e["mae"] < tol.BOX_ROOM_MAE_MAX and e["parallax_error_deg_mean"] < tol.BOX_ROOM_PARALLAX_MAX_DEG
    else:
        assert e["mae"] > tol.CUBE_ROOM_MAE_MIN and e["parallax_error_deg_mean"] > tol.CUBE_ROOM_PARALLAX_MIN_DEG
    for f in ("reference_mirror_O6.exr", "raster_mirror_O6.exr", "error_mirror_O6.png", "self_reflection_O6.png", "result.json"):
        assert (out / f).stat().st_size > 0, f
    assert {"reflection_reference", "reflection_raster", "reference", "raster"} <= set(res["timing_ms"])
    # the report: the reflector's numbers and its four images, embedded
    html = (out / "report.html").read_text()
    assert 'id="reflections"' in html and f"{e['mae']:.3g}" in html and f"raster ({method} map)" in html
    assert html.count('src="data:image/png;base64,') == 4
    # the error map carries its colour bar: taller than the view
    from PIL import Image

    assert Image.open(out / "error_mirror_O6.png").size[1] > Image.open(out / "reference_mirror_O6.png").size[1]


def test_compare_reflection_option_errors():
    for args, opt in ((["--reflection", "paraboloid"], "--reflection"), (["--cube-resolution", "0"], "--cube-resolution"),
                      (["--probe", "1,2"], "--probe"), (["--reflection", "cube", "--proxy-box", "0,0,0,1,1,1"], "--proxy-box")):
        p = texval("compare", "reflect_room", *args)
        assert p.returncode == 2 and p.stderr.strip().startswith("texval: error: option " + opt), p.stderr


@pytest.mark.parametrize(
    "args, option",
    [
        (["compare", "reflect_room", "--reflection", "box", "--probe", "5,2,0"], "--probe"),
        (["compare", "reflect_room", "--reflection", "box", "--proxy-box", "1,0,1,4,4,4"], "--proxy-box"),
        (["sweep", "reflect_room", "--reflection", "cube,box", "--probe", "center;0,9,0", "--quiet"], "--probe"),
    ],
)
def test_box_probe_outside_proxy_box_refused(tmp_path, args, option):
    """Box projection is undefined for a capture point outside the proxy box:
    one line, exit 2, before anything renders or is written."""
    out = tmp_path / "out"
    p = texval(*args, "--out", str(out))
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"texval: error: option {option}: "), p.stderr
    assert "box projection is undefined" in lines[0]
    assert not out.exists()


def test_mirror_reference_refuses_scalar_rgb(tmp_path):
    """The mirror reference needs vectorised ray queries: scalar_rgb is refused with one line, exit 2."""
    env = {**os.environ, "TEXVAL_VARIANT": "scalar_rgb", "TEXVAL_CACHE_DIR": str(tmp_path / "cache")}
    p = texval("compare", "reflect_room", "--reflection", "cube", "--cube-resolution", "16", env=env)
    assert p.returncode == 2, p.stderr
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("texval: error: ") and "llvm_ad_rgb" in last and "Traceback" not in p.stderr


def test_pyrender_reflectors_unsupported():
    p = texval("compare", "reflect_room", "--backend", "pyrender", "--json")
    assert p.returncode == 0, p.stderr
    (e,) = json.loads(p.stdout)["reflectors"]
    assert e["status"] == "unsupported" and "pyrender" in e["reason"]


@pytest.mark.slow  # 30 s: a reflection sweep, killed and resumed
def test_sweep_reflect_csv_and_resume(tmp_path):
    env = {**os.environ, "TEXVAL_CACHE_DIR": str(tmp_path / "cache")}
    out = tmp_path / "s"
    args = ["sweep", "reflect_room", "--out", str(out), "--quiet", "--reflection", "cube,box", "--cube-resolution", "64,128",
            "--probe", "center;0.5,2,0"]
    p = texval(*args, env=env)
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(open(out / "reflect.csv")))
    assert len(rows) == 8
    assert {r["method"] for r in rows} == {"cube", "box"}
    off = {float(r["probe_offset"]) for r in rows}
    assert min(off) == 0.0 and max(off) == pytest.approx(0.5)
    html = (out / "report.html").read_text()
    assert "Reflection mapping" in html and "self-reflection mask" in html
    # resume: remove two units and the CSV rows come back identical, the others untouched
    units = sorted((out / "units").glob("reflect_*.json"))
    keep = {u.name: u.stat().st_mtime_ns for u in units[2:]}
    for u in units[:2]:
        u.unlink()
    p = texval(*args, env=env)
    assert p.returncode == 0, p.stderr
    again = list(csv.DictReader(open(out / "reflect.csv")))
    drop = ("raster_ms", "reference_ms", "capture_ms", "technique_ms")
    strip = lambda rs: sorted(str({k: v for k, v in r.items() if k not in drop}) for r in rs)  # noqa: E731
    assert strip(again) == strip(rows)
    for name, m in keep.items():
        assert (out / "units" / name).stat().st_mtime_ns == m
