"""The Babylon.js backend: Babylon 9 (npm ``babylonjs``, UMD) in headless Chromium against the reference and analytic cases,
the shared page server's hardening, and setup.sh's lock check.

The rendering tests need Debian's ``chromium`` and ``node_modules`` (``npm ci``); CI has both after ``setup.sh``.
Only when one of them is missing are they skipped, with the reason. One browser session serves the whole module.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import textwrap
import threading
from dataclasses import replace
from functools import lru_cache
from http.server import ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest
from helpers import page_backend_missing
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage

import tolerances as tol
from tests.scenes.strategies import scene_docs, write_scene
from texval.errors import EnvironmentMissing, OptionError
from texval.rasterized.babylon import BabylonShadowConfig
from texval.rasterized.babylon.config import bias_metres

REPO = Path(__file__).resolve().parents[2]




MISSING = page_backend_missing("babylon")
needs_browser = pytest.mark.skipif(MISSING is not None, reason=f"babylon backend unavailable: {MISSING}")


@pytest.fixture(scope="module")
def babylon():
    if MISSING is not None:
        pytest.skip(f"babylon backend unavailable: {MISSING}")
    from texval.rasterized.babylon import BabylonRenderer

    with BabylonRenderer() as r:
        yield r


def small(sc, size=128):
    return replace(sc, camera=replace(sc.camera, resolution=(size, size)))


@lru_cache(maxsize=None)
def small_library(name: str, size: int = 128):
    from texval.scenes import load_scene

    return small(load_scene(name), size)


def scene_from(tmp_path, name, body):
    from texval.scenes import load_scene

    p = tmp_path / f"{name}.toml"
    p.write_text(textwrap.dedent(body))
    return load_scene(p)


def _cli(capsys, *args):
    from texval.cli import main

    rc = main(list(args))
    return rc, capsys.readouterr()


# -- same scene, same pixels ---------------------------------------------------------
@pytest.mark.parametrize("offset", [0.0, 1.0e6])
def test_camera_agreement(babylon, offset):
    """Babylon's camera puts the floor at the reference's primary hits within 1e-4 m (also 1000 km out), and its own
    interpolated positions lie within THREE_INTERPOLATION_PX of the pixel centres (SwiftShader's sub-pixel grid)."""
    from texval.reference import render_reference

    sc = small_library("spot_cube", 128)
    if offset:
        sc = sc.translated([offset, offset, -offset])
    ref = render_reference(sc, shaded=False, lights=[])
    ras = babylon.render(sc, BabylonShadowConfig(), lights=[])
    floor = (ref.object_id == 0) & (ras.object_id == 0)
    assert floor.sum() > 0.3 * floor.size
    err = np.abs(ras.position[floor] - ref.position[floor]).max()
    assert err < tol.POSITION_TOL_M, err
    ip = ras.meta["interpolated_position"]
    assert np.abs(ip[..., 1] - ref.position[..., 1])[floor].max() < tol.POSITION_TOL_M
    assert ras.meta["interpolated_offset_px"]["max"] < tol.THREE_INTERPOLATION_PX, ras.meta["interpolated_offset_px"]
    ids = ref.object_id
    same = (ndimage.maximum_filter(ids, size=3) == ids) & (ndimage.minimum_filter(ids, size=3) == ids)
    assert same.sum() > 0.9 * ids.size
    assert np.count_nonzero(ras.object_id[same] != ids[same]) == 0


# An L of two boxes on a floor, lit from +x and above, seen off-axis: no mirror maps it onto itself, so a mirrored
# image (x flipped, or a left-handed camera) moves the boxes and the shadow to the other side.
ASYM = """
format = 1
name = "asym"
[camera]
position = [1.5, 5.0, 7.0]
look_at = [-1.8, 0.0, 0.5]
fov_y = 45.0
resolution = [96, 80]
[[lights]]
type = "spot"
position = [4.0, 5.0, 1.0]
look_at = [0.0, 0.0, 0.0]
cutoff = 40.0
intensity = [40.0, 40.0, 40.0]
[materials.white]
type = "diffuse"
albedo = [0.8, 0.8, 0.8]
[[objects]]
shape = "plane"
size = [12.0, 12.0]
material = "white"
[[objects]]
shape = "box"
size = [2.0, 1.0, 0.6]
translate = [0.5, 0.5, 0.0]
material = "white"
[[objects]]
shape = "box"
size = [0.6, 1.8, 0.6]
translate = [-0.2, 0.9, -1.2]
material = "white"
"""


def test_handedness_on_an_asymmetric_scene(babylon, tmp_path):
    """Object ids equal the reference's away from edges, and so do the shadows (a mirrored image fails both:
    the mirrored id image is checked to disagree, so the scene can tell)."""
    from texval.reference import render_reference

    sc = scene_from(tmp_path, "asym", ASYM)
    ref = render_reference(sc, shaded=False)
    ras = babylon.render(sc, BabylonShadowConfig(resolution=1024, bias=0.005), lights=[0])
    ids = ref.object_id
    same = (ndimage.maximum_filter(ids, size=3) == ids) & (ndimage.minimum_filter(ids, size=3) == ids)
    assert np.count_nonzero(ras.object_id[same] != ids[same]) == 0
    boxes = same & (ids >= 1)
    assert boxes.sum() > 200
    mirrored = ras.object_id[:, ::-1]
    assert np.count_nonzero(mirrored[boxes] != ids[boxes]) > 0.5 * boxes.sum()
    rec = ref.lights[0].receivers
    vref = ref.lights[0].visibility > 0.5
    v = ras.light(0).visibility > 0.5
    assert (~vref[rec]).sum() > 100  # the scene has a shadow to place
    assert np.mean(v[rec] != vref[rec]) < 0.01
    assert np.mean(v[:, ::-1][rec] != vref[rec]) > 0.05


# -- the bias in metres, through Babylon ---------------------------------------------------
PLATE = """
format = 1
name = "plate"
[camera]
position = [5.0, 0.5, 0.3]
look_at = [0.0, 0.0, 0.0]
fov_y = 30.0
resolution = [64, 64]
[[lights]]
type = "{kind}"
{light}
[materials.white]
type = "diffuse"
albedo = [1.0, 1.0, 1.0]
[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "white"
[[objects]]
shape = "plane"
size = [1.0, 1.0]
translate = [0.0, 1.0, 0.0]
material = "white"
"""
LIGHTS = {
    "spot": 'position = [0.0, 4.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\ncutoff = 45.0\nintensity = [20.0, 20.0, 20.0]',
    "directional": 'direction = [0.0, -1.0, 0.0001]\nirradiance = [2.0, 2.0, 2.0]',
    "point": 'position = [0.0, 4.0, 0.0]\nintensity = [20.0, 20.0, 20.0]',
}


@pytest.mark.parametrize("kind", ["spot", "directional", "point"])
def test_bias_metres_flips_the_plate_shadow_at_its_height(babylon, tmp_path, kind):
    """A 1 m plate 1 m over a floor, the light straight above, the camera low enough to see the floor under it: the
    plate's shadow stays while the bias in metres (bias_metres, from the frame's own near and far) is 0.8 of the gap
    under the plate and is gone at 1.25 of it (the stored depth then lies beyond the floor). The gap is 1 m along the
    axis (spot, directional) and 1.00-1.01 m radially (point, within 0.35 m of the axis)."""
    sc = scene_from(tmp_path, f"plate_{kind}", PLATE.format(kind=kind, light=LIGHTS[kind]))
    probe = babylon.render(sc, BabylonShadowConfig(resolution=512, bias=0.0), lights=[0])
    view = probe.meta["light_views"][0]
    unit = float(bias_metres(1.0, kind, view["near"], view["far"]))
    under = (probe.object_id == 0) & (np.hypot(probe.position[..., 0], probe.position[..., 2]) < 0.35)
    assert under.sum() > 20
    for frac, shadowed in ((0.8, True), (1.25, False)):
        fr = babylon.render(sc, BabylonShadowConfig(resolution=512, bias=frac * 1.0 / unit), lights=[0])
        v = fr.light(0).visibility[under]
        assert np.mean(v < 0.5) == (1.0 if shadowed else 0.0), (kind, frac, np.mean(v < 0.5))
        assert float(np.median(fr.light(0).extra["bias_m"])) == pytest.approx(frac * 1.0, rel=1e-5)


def test_bias_metres_formula():
    """Linear depth: spot / directional (far - near), point (near + far); sign kept."""
    assert float(bias_metres(0.01, "spot", 2.0, 12.0)) == pytest.approx(0.1)
    assert float(bias_metres(-0.01, "directional", 1.0, 11.0)) == pytest.approx(-0.1)
    assert float(bias_metres(0.01, "point", 2.0, 12.0)) == pytest.approx(0.14)


# -- defaults, filters, light types ------------------------------------------------------------
@pytest.mark.parametrize("name", ["spot_cube", "directional_cube", "point_ring"])
def test_light_types_agree_with_the_reference(babylon, name):
    """At a bias of a few texels each light type's binary V matches the reference on >= 98 % of receivers; at
    Babylon's default bias (0.00005 of the depth range, sub-millimetre) the unfiltered map shows acne (> 5 %)."""
    from texval.reference import render_reference

    sc = small_library(name, 96)
    ref = render_reference(sc, shaded=False)
    rec = ref.lights[0].receivers
    vref = ref.lights[0].visibility > 0.5
    good = babylon.render(sc, BabylonShadowConfig(resolution=1024, bias=0.003), lights=[0]).light(0).visibility > 0.5
    assert np.mean(good[rec] == vref[rec]) >= 0.98
    raw = babylon.render(sc, BabylonShadowConfig(resolution=1024), lights=[0]).light(0).visibility > 0.5
    assert np.mean(raw[rec] & ~vref[rec]) < 0.02 and np.mean(~raw[rec] & vref[rec]) > 0.05


@pytest.mark.parametrize("name, filt", [("spot_cube", "pcf"), ("directional_cube", "pcss")])
def test_filters_give_fractional_edges_only_near_shadow_edges(babylon, name, filt):
    """PCF / PCSS: some V strictly between 0 and 1, nearly all of it within 6 pixels of the reference's shadow edge."""
    from texval.reference import render_reference

    sc = small_library(name, 96)
    ref = render_reference(sc, shaded=False)
    rec = ref.lights[0].receivers
    vref = ref.lights[0].visibility > 0.5
    v = babylon.render(sc, BabylonShadowConfig(resolution=1024, bias=0.003, filter=filt, light_size_uv=0.02), lights=[0]).light(0).visibility
    frac = rec & (v > 0.02) & (v < 0.98)
    assert frac.sum() > 10
    edge = ndimage.binary_dilation(vref != ndimage.binary_erosion(vref), iterations=6)
    assert np.mean(edge[frac]) > 0.9


# -- the command line --------------------------------------------------------------------------
@needs_browser
def test_cli_compare_end_to_end(capsys, tmp_path):
    """`texval compare --backend babylon --json` on a 96 x 96 spot_cube: the contract's keys, Babylon's version and
    settings, the bias in metres, and acne / leak under 1 % at a 3-texel bias."""
    from texval.scenes import library_path

    p = tmp_path / "small.toml"
    p.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [96, 96]"))
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "1024", "--babylon-bias", "0.005",
                   "--babylon-filter", "none", "--json")
    assert rc == 0, cap.err
    res = json.loads(cap.out)
    assert res["backend"] == "babylon" and res["versions"]["babylon"] == "9.31.0"
    assert res["settings"]["bias"] == 0.005 and res["settings"]["filter"] == "none" and res["settings"]["quality"] == "high"
    e = res["lights"][0]
    assert e["status"] == "ok"
    assert 0.01 < e["bias_m_median"] < 0.1  # 0.005 of a fitted depth range of a few metres
    assert e["acne_rate"] < 0.01 and e["leak_rate"] < 0.01
    assert {"technique", "startup", "raster"} <= set(res["timing_ms"])


@needs_browser
def test_pcss_on_a_spot_light_is_unsupported_with_its_reason(capsys, tmp_path):
    """Babylon's PCSS on a spot light with texval's fitted frustum fades every shadow (V near 1): the light's entry is
    unsupported with the reason (never a full leak reported as a measurement); PCF on the same light is measured, and
    so is PCSS with Babylon's default frustum, whose depth range its penumbra formula assumes (against the reference:
    no full leak)."""
    from texval.scenes import library_path

    p = tmp_path / "small.toml"
    p.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [48, 48]"))
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "512", "--babylon-filter", "pcss",
                   "--json")
    assert rc == 0, cap.err
    e = json.loads(cap.out)["lights"][0]
    assert e["status"] == "unsupported" and "PCSS" in e["reason"] and "spot" in e["reason"], e
    assert "acne_rate" not in e
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "512", "--babylon-filter", "pcf",
                   "--json")
    assert rc == 0 and json.loads(cap.out)["lights"][0]["status"] == "ok", cap.err
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "512", "--babylon-filter", "pcss",
                   "--babylon-frustum", "default", "--json")
    e = json.loads(cap.out)["lights"][0]
    assert rc == 0 and e["status"] == "ok", cap.err
    assert e["leak_rate"] <= tol.BABYLON_PCSS_DEFAULT_FRUSTUM_LEAK_MAX, e


def test_cli_options_belong_to_their_backend(capsys):
    rc, cap = _cli(capsys, "compare", "spot_cube", "--babylon-bias", "1e-4")
    assert rc == 2 and "option --babylon-bias" in cap.err
    rc, cap = _cli(capsys, "compare", "spot_cube", "--backend", "babylon", "--babylon-filter", "vsm")
    assert rc == 2 and "option --babylon-filter" in cap.err


def test_missing_chromium_is_one_line_exit_3(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("TEXVAL_CHROMIUM", str(tmp_path / "no-such-chromium"))
    rc, cap = _cli(capsys, "compare", "spot_cube", "--backend", "babylon")
    assert rc == EnvironmentMissing.exit_code == 3  # the machine, not the input (texval.errors), as for three.js
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("texval: error:") and "chromium" in lines[0]


@pytest.mark.parametrize("stale", [False, True])
def test_missing_or_stale_babylon_is_one_line_exit_3(monkeypatch, capsys, tmp_path, stale):
    nm = tmp_path / "node_modules"
    if stale:
        (nm / "babylonjs").mkdir(parents=True)
        (nm / "babylonjs" / "babylon.js").write_text("")
        (nm / "babylonjs" / "package.json").write_text(json.dumps({"version": "8.0.0"}))
    monkeypatch.setenv("TEXVAL_NODE_MODULES", str(nm))
    rc, cap = _cli(capsys, "compare", "spot_cube", "--backend", "babylon")
    assert rc == EnvironmentMissing.exit_code == 3  # the machine, not the input (texval.errors), as for three.js
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("texval: error:") and "npm ci" in lines[0]
    assert ("node_modules is stale" in lines[0]) == stale


def test_config_validation_names_the_flag():
    for kw, flag in (({"filter": "vsm"}, "--babylon-filter"), ({"quality": "ultra"}, "--babylon-quality"),
                     ({"bias": float("nan")}, "--babylon-bias"), ({"depth_scale": 0.0}, "--babylon-depth-scale"),
                     ({"resolution": 0}, "--resolution")):
        with pytest.raises(OptionError, match=flag):
            BabylonShadowConfig(**kw)
    d = BabylonShadowConfig.babylon_defaults()
    assert (d.filter, d.quality, d.bias, d.depth_scale, d.frustum) == ("none", "high", 0.00005, 50.0, "default")


def test_capabilities_give_the_support_of_each_technique():
    from texval.rasterized.backends import backend
    from texval.techniques.registry import technique
    from texval.techniques.support import support

    b = backend("babylon")
    for lt in ("spot", "directional", "point"):
        assert support(technique("shadow_map"), b, light=lt)
    assert support(technique("reflection_map"), b, method="cube") and support(technique("reflection_map"), b, method="box")
    for tech, keys in (("shadow_map", {"light": "area"}), ("reflection_map", {"method": "sphere"}), ("light_map", {}),
                       ("specular_map", {})):
        s = support(technique(tech), b, **keys)
        assert not s and s.reason


# -- the shared page server ----------------------------------------------------------------------
@pytest.fixture()
def page_server(tmp_path):
    from texval.rasterized.threejs import session as srv

    (tmp_path / "page").mkdir()
    (tmp_path / "page" / "index.html").write_text("<html></html>")
    (tmp_path / "lib").mkdir()
    store = srv.ResultStore()
    store.max_body = 1000
    server = ThreadingHTTPServer(("127.0.0.1", 0), srv.request_handler(store, "tok", tmp_path / "page", tmp_path / "lib", lib_prefix="babylon"))
    server.daemon_threads = True
    t = threading.Thread(target=server.serve_forever, daemon=True)
    t.start()
    yield store, server.server_address[1]
    server.shutdown()
    server.server_close()


def _post_headers_only(port, path, length):
    """Send a POST's headers announcing ``length`` body bytes and none of the body; the status line, or None on timeout."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(f"POST {path} HTTP/1.1\r\nHost: x\r\nContent-Length: {length}\r\n\r\n".encode())
        try:
            return s.recv(200).split(b"\r\n", 1)[0].decode()
        except socket.timeout:
            return None


def test_server_refuses_before_reading_the_body(page_server):
    """A wrong token or path, and a Content-Length over the cap, are answered at once, without the body (a server
    that read it first would wait for the 10^9 bytes and time out); a right one under the cap is stored."""
    store, port = page_server
    assert _post_headers_only(port, "/result/wrong/x", 10**9).split()[1] == "404"
    assert _post_headers_only(port, "/elsewhere", 10**9).split()[1] == "404"
    assert _post_headers_only(port, "/result/tok/x", 1001).split()[1] == "413"
    assert _post_headers_only(port, "/result/tok/x", 10**9).split()[1] == "413"
    assert store.results == {}
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(b"POST /result/tok/x HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n" + b"\1" * 1000)
        assert s.recv(200).split()[1] == b"200"
    assert store.results == {"x": b"\1" * 1000}


def test_readback_cap_is_the_largest_readback():
    """Three RGBA float32 images of the view (the G-buffer) fit the cap exactly; one byte more does not."""
    from texval.rasterized.threejs.session import readback_cap

    assert readback_cap(96, 80) == 3 * 96 * 80 * 4 * 4


@needs_browser
def test_session_sets_the_cap_from_the_loaded_view(babylon):
    sc = small_library("spot_cube", 64)
    babylon.render(sc, BabylonShadowConfig(), lights=[])
    assert babylon.session.store.max_body == 3 * 64 * 64 * 16


# -- setup.sh's lock check ----------------------------------------------------------------------
def _npm_block() -> str:
    text = (REPO / "setup.sh").read_text()
    start = text.index("lock_sum=")
    return text[start: text.index("\nfi\n", start) + 4]


def test_setup_reinstalls_when_any_locked_package_changes(tmp_path):
    """The npm block of setup.sh runs npm ci on a fresh tree, not again for the same lock, and again when only
    babylonjs's entry changes (three's version untouched)."""
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    (bin_ / "npm").write_text("#!/bin/sh\necho ci >> calls\nmkdir -p node_modules && cp package-lock.json node_modules/.package-lock.json\n")
    (bin_ / "npm").chmod(0o755)
    work = tmp_path / "w"
    work.mkdir()
    lock = (REPO / "package-lock.json").read_text()
    (work / "package-lock.json").write_text(lock)
    script = "set -euo pipefail\n" + _npm_block()
    env = {**os.environ, "PATH": f"{bin_}:{os.environ['PATH']}"}

    def run():
        subprocess.run(["bash", "-c", script], cwd=work, env=env, check=True, capture_output=True)
        return (work / "calls").read_text().count("ci") if (work / "calls").exists() else 0

    assert run() == 1
    assert run() == 1
    (work / "package-lock.json").write_text(lock.replace('"version": "9.31.0"', '"version": "9.31.1"'))
    assert run() == 2


@needs_browser
def test_three_and_babylon_sessions_share_one_thread(babylon):
    """A three.js and a Babylon.js session in one thread (a mixed sweep): Playwright's one sync instance per thread is
    shared, and both render; the last session to close stops it."""
    from texval.rasterized.threejs import ThreejsRenderer, ThreejsShadowConfig
    from texval.rasterized.threejs import session as three_session

    sc = small_library("spot_cube", 32)
    with ThreejsRenderer() as t:
        a = t.render(sc, ThreejsShadowConfig(), lights=[0])
    b = babylon.render(sc, BabylonShadowConfig(), lights=[0])
    assert np.array_equal(a.object_id >= 0, b.object_id >= 0)
    entry = three_session._PLAYWRIGHT[threading.get_ident()]
    assert entry[1] >= 2


@needs_browser
def test_cutout_casters_are_unsupported(capsys, tmp_path):
    """A scene with opacity maps (fence): every light is unsupported with the reason, not measured as solid casters."""
    import shutil

    from texval.scenes import library_path

    lib = library_path("fence").parent
    shutil.copytree(lib / "textures", tmp_path / "textures")
    p = tmp_path / "fence.toml"
    text = library_path("fence").read_text()
    import re

    p.write_text(re.sub(r"resolution = \[\d+, \d+\]", "resolution = [48, 48]", text))
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--json")
    assert rc == 0, cap.err
    lights = json.loads(cap.out)["lights"]
    assert lights and all(e["status"] == "unsupported" and "opacity" in e["reason"] for e in lights)


@needs_browser
def test_cli_sweep_row_equals_compare_and_rerun_computes_nothing(capsys, tmp_path):
    """`texval sweep --backend babylon` over two Babylon biases on a 96 x 96 spot_cube: Babylon's columns, the row at
    0.005 equal to `texval compare` at that bias (a second path), the row's metre bias equal to compare's
    bias_m_median; acne at Babylon's default bias 5e-5 far above acne at 0.005; a rerun writes no new unit."""
    import csv

    from texval.scenes import library_path

    p = tmp_path / "small.toml"
    p.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [96, 96]"))
    out = tmp_path / "sw"
    args = ["sweep", str(p), "--out", str(out), "--backend", "babylon", "--resolution", "1024", "--babylon-bias", "5e-5,0.005", "--quiet"]
    rc, cap = _cli(capsys, *args)
    assert rc == 0, cap.err
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {"babylon_filter", "babylon_bias", "babylon_quality"} <= set(rows[0])
    assert [float(r["babylon_bias"]) for r in rows] == [5e-5, 0.005]
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "1024", "--babylon-bias", "0.005", "--json")
    assert rc == 0, cap.err
    e = json.loads(cap.out)["lights"][0]
    for k in ("acne_rate", "leak_rate", "boundary_error_px"):
        assert float(rows[1][k]) == pytest.approx(e[k], abs=1e-12), k
    assert float(rows[1]["bias"]) == pytest.approx(e["bias_m_median"], rel=1e-6)
    assert float(rows[0]["acne_rate"]) > 0.1 > 0.01 > float(rows[1]["acne_rate"])
    units = {u.name: u.stat().st_mtime_ns for u in (out / "units").glob("*.json")}
    assert len(units) == 2
    rc, cap = _cli(capsys, *args)
    assert rc == 0, cap.err
    assert {u.name: u.stat().st_mtime_ns for u in (out / "units").glob("*.json")} == units


# -- reflections ---------------------------------------------------------------------
@needs_browser
def test_cube_and_box_reflections_match_moderngl(babylon, gl_ctx):
    """Babylon's ReflectionProbe mirror against texval's own cube map of the same capture point (cube, and box projection
    through the cube texture's bounding box): the same lookup, nearly the same pixels. Babylon's own invertZ (what its
    probe sets in a right-handed scene) mirrors the reflection in z: the correction texval applies is needed."""
    from texval.compare.images import mae
    from texval.rasterized.reflections import ReflectionRenderer
    from texval.techniques.reflection_map.config import ReflectionConfig

    sc = small_library("reflect_room", 128)
    k = sc.mirror_objects()[0]
    r = ReflectionRenderer(gl_ctx)
    try:
        for method in ("cube", "box"):
            b = babylon.render_reflection(sc, ReflectionConfig(method=method, cube_resolution=128), k)
            assert b.meta["cube_texture_type"] in (1, 2) and b.meta["cube_gamma_space"] is False  # float, linear
            g = r.render(sc, ReflectionConfig(method=method, cube_resolution=128, probe=tuple(b.capture)), k)
            mask = b.mirror_mask & g.mirror_mask
            assert mask.sum() > 500
            assert np.count_nonzero(b.mirror_mask != g.mirror_mask) <= 0.02 * mask.sum()
            assert mae(g.image, b.image, mask=mask) <= tol.BABYLON_MIRROR_VS_MODERNGL_MAE, method
        own = babylon.render_reflection(sc, ReflectionConfig(method="cube", cube_resolution=128), k, babylon_invert_z=True)
        g = r.render(sc, ReflectionConfig(method="cube", cube_resolution=128, probe=tuple(own.capture)), k)
        assert mae(g.image, own.image, mask=own.mirror_mask & g.mirror_mask) >= tol.BABYLON_INVERT_Z_MAE_MIN
    finally:
        r.release()


@needs_browser
def test_box_reflection_against_the_reference(babylon):
    """reflect_room_offset (the mirror off the room's centre) against Mitsuba's ideal mirror: Babylon's box projection
    through the room's box is exact up to resolution, its plain cube map is off by parallax (the bounds of texval's own
    box and cube maps on the same scene)."""
    from texval.reference.mirrors import render_mirror_reference
    from texval.techniques.reflection_map.config import ReflectionConfig
    from texval.techniques.reflection_map.evaluate import reflector_entry

    sc = small_library("reflect_room_offset", 128)
    k = sc.mirror_objects()[0]
    ref = render_mirror_reference(sc, k)
    e = {m: reflector_entry(sc, k, ref, babylon.render_reflection(sc, ReflectionConfig(method=m, cube_resolution=256), k))
         for m in ("cube", "box")}
    assert e["box"]["mae"] <= tol.BOX_ROOM_MAE_MAX and e["box"]["parallax_error_deg_mean"] <= tol.BOX_ROOM_PARALLAX_MAX_DEG, e["box"]
    assert e["cube"]["mae"] >= tol.CUBE_ROOM_MAE_MIN and e["cube"]["parallax_error_deg_mean"] >= tol.CUBE_ROOM_PARALLAX_MIN_DEG, e["cube"]
    assert np.allclose(e["box"]["capture"], [0.0, 2.0, 0.0], rtol=0.0, atol=1e-12)  # the proxy box's (the room's) centre, where Babylon's lookup starts


def test_reflections_refused_where_babylon_cannot_stand_for_them():
    """Lit scenes, a box probe off the proxy box's centre and sphere maps are refused with their reasons, before any
    rendering (no browser needed)."""
    from texval.rasterized.babylon.renderer import BabylonRenderer
    from texval.scenes import load_scene
    from texval.techniques.reflection_map.config import ReflectionConfig

    r = BabylonRenderer()
    lit = load_scene("reflect_lit_room")
    assert "emissive surroundings only" in r.reflection_unsupported(lit, ReflectionConfig(method="cube"))
    room = load_scene("reflect_room_offset")
    assert r.reflection_unsupported(room, ReflectionConfig(method="box")) is None
    assert r.reflection_unsupported(room, ReflectionConfig(method="box", probe=(0.0, 2.0, 0.0))) is None
    assert "centre" in r.reflection_unsupported(room, ReflectionConfig(method="box", probe=(2.0, 2.0, 1.0)))
    assert "sphere" in r.reflection_unsupported(room, ReflectionConfig(method="sphere"))
    with pytest.raises(OptionError, match="--reflection"):
        r.render_reflection(room, ReflectionConfig(method="sphere"), room.mirror_objects()[0])


@needs_browser
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
          derandomize=True)
@given(doc=scene_docs(), method=st.sampled_from(["cube", "box"]), drop_lights=st.booleans())
def test_generated_mirror_scenes(babylon, tmp_path_factory, doc, method, drop_lights):
    """Generated format-1 scenes (tests/scenes/strategies.py) through Babylon's reflections: a scene with lights or a
    setting Babylon cannot stand for is refused with its reason (never rendered); otherwise every mirror renders,
    its pixels are the G-buffer's, and its radiance is finite and non-negative (NaN nowhere)."""
    from texval.scenes import load_scene
    from texval.techniques.reflection_map.config import ReflectionConfig

    # every drawn scene gets a mirror sphere where the camera looks, and an emissive backdrop plane behind it
    mats = {**doc["materials"], "gen_mirror": {"type": "mirror"}, "gen_glow": {"type": "emissive", "radiance": [0.8, 0.4, 0.2]}}
    objs = [*doc["objects"], {"shape": "sphere", "radius": 0.5, "translate": doc["camera"]["look_at"], "material": "gen_mirror"},
            {"shape": "plane", "size": [30.0, 30.0], "translate": [0.0, -1.5, 0.0], "material": "gen_glow"}]
    doc = {**doc, "materials": mats, "objects": objs, "lights": [] if drop_lights else doc["lights"]}
    sc = load_scene(write_scene(doc, tmp_path_factory.mktemp("gen")))
    cfg = ReflectionConfig(method=method, cube_resolution=16)
    why = babylon.reflection_unsupported(sc, cfg)
    if sc.lights:
        assert why and "emissive" in why
        return
    assert why is None
    rendered = []
    for k in sc.mirror_objects():
        fr = babylon.render_reflection(sc, cfg, k)
        rendered.append(k)
        assert fr.mirror_mask.shape == (sc.camera.height, sc.camera.width)
        px = fr.image[fr.mirror_mask]
        assert np.all(np.isfinite(px)) and np.all(px >= 0.0)
        assert np.all(np.isfinite(fr.lookup_dir[fr.mirror_mask]) | ~np.isfinite(fr.reflected[fr.mirror_mask]))
    assert rendered


# -- the engines table ---------------------------------------------------------------------------
@needs_browser
def test_cli_engines_table(capsys, tmp_path, monkeypatch):
    """`texval engines` on a 24-pixel spot_cube with one bias and one filter per engine: one best and one default row per
    engine, the best row is what `texval compare` measures at that setting, the page names the scene, and a rerun
    computes nothing."""
    import csv

    from texval.techniques.shadow_map import engines as eng

    monkeypatch.setattr(eng, "BIAS_GRID", {"moderngl": (0.02,), "pyrender": (None,), "threejs": (-1e-3,), "babylon": (1e-3,)})
    monkeypatch.setattr(eng, "FILTER_GRID", {"moderngl": ("pcf3",), "pyrender": (None,), "threejs": ("pcf",), "babylon": ("pcf",)})
    out = tmp_path / "eng"
    rc, cap = _cli(capsys, "engines", "spot_cube", "--out", str(out), "--texels", "256", "--size", "24")
    assert rc == 0, cap.err
    assert "(8 runs computed)" in cap.out
    rows = list(csv.DictReader((out / "engines.csv").open()))
    assert [(r["backend"], r["settings_kind"]) for r in rows] == [(b, k) for b in eng.ENGINES for k in ("best", "defaults")]
    assert all(r["status"] == "ok" and r["light_type"] == "spot" for r in rows)
    babylon_best = next(r for r in rows if r["backend"] == "babylon" and r["settings_kind"] == "best")
    assert (babylon_best["resolution"], babylon_best["filter"], float(babylon_best["bias"])) == ("256", "pcf", 1e-3)
    three_default = next(r for r in rows if r["backend"] == "threejs" and r["settings_kind"] == "defaults")
    assert (three_default["resolution"], three_default["filter"], float(three_default["bias"])) == ("512", "pcf", 0.0)
    p = tmp_path / "small.toml"
    from texval.scenes import library_path

    p.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [24, 24]"))
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "256", "--babylon-bias", "1e-3",
                   "--babylon-filter", "pcf", "--json")
    e = json.loads(cap.out)["lights"][0]
    for k in ("acne_rate", "leak_rate", "boundary_error_px", "edge_mae"):
        assert float(babylon_best[k]) == pytest.approx(e[k], rel=1e-9, abs=1e-12), k
    assert "spot_cube, light 0 (spot)" in (out / "engines.html").read_text()
    rc, cap = _cli(capsys, "engines", "spot_cube", "--out", str(out), "--texels", "256", "--size", "24")
    assert rc == 0 and "(0 runs computed)" in cap.out
    rc, cap = _cli(capsys, "engines", "spot_cube", "--out", str(out), "--texels", "0")
    assert rc == 2 and "--texels" in cap.err and "Traceback" not in cap.err


# -- cascades ----------------------------------------------------------------------------------------
@needs_browser
def test_cascades_on_outdoor_against_the_reference(capsys, tmp_path):
    """outdoor (a low sun over a long fence) through `compare --backend babylon`: Babylon's CascadedShadowGenerator
    has finer texels near the camera and fewer errors against the reference than its plain ShadowGenerator at the same
    map size, each at its better of two biases; its settings are echoed; ESM with cascades and cascades on a spot light
    are unsupported with their reasons."""
    from texval.scenes import library_path

    p = tmp_path / "outdoor.toml"
    p.write_text(library_path("outdoor").read_text().replace("resolution = [640, 360]", "resolution = [128, 96]"))
    best, texel = {}, {}
    for cascades in (1, 4):
        for bias in ("5e-4", "2e-3"):
            rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "1024", "--babylon-cascades",
                           str(cascades), "--babylon-bias", bias, "--json")
            assert rc == 0, cap.err
            res = json.loads(cap.out)
            e = res["lights"][0]
            assert e["status"] == "ok" and res["settings"]["cascades"] == cascades
            best[cascades] = min(best.get(cascades, 2.0), e["acne_rate"] + e["leak_rate"])
            texel[cascades] = e["texel_world"]
    assert best[4] <= best[1] - tol.BABYLON_CASCADE_GAIN_MIN, best
    assert texel[1] >= tol.BABYLON_CASCADE_TEXEL_RATIO_MIN * texel[4], texel
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--resolution", "512", "--babylon-cascades", "3",
                   "--babylon-lambda", "0.9", "--babylon-stabilize", "on", "--babylon-cascade-blend", "0", "--babylon-depth-bounds",
                   "auto", "--json")
    assert rc == 0, cap.err
    res = json.loads(cap.out)
    assert res["lights"][0]["status"] == "ok"
    assert {k: res["settings"][k] for k in ("cascades", "cascade_lambda", "stabilize", "cascade_blend", "depth_bounds")} == {
        "cascades": 3, "cascade_lambda": 0.9, "stabilize": "on", "cascade_blend": 0.0, "depth_bounds": "auto"}
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--babylon-cascades", "2", "--babylon-filter", "esm", "--json")
    e = json.loads(cap.out)["lights"][0]
    assert e["status"] == "unsupported" and "esm" in e["reason"]
    q = tmp_path / "spot.toml"
    q.write_text(library_path("spot_cube").read_text().replace("resolution = [512, 512]", "resolution = [32, 32]"))
    rc, cap = _cli(capsys, "compare", str(q), "--backend", "babylon", "--babylon-cascades", "2", "--json")
    e = json.loads(cap.out)["lights"][0]
    assert e["status"] == "unsupported" and "directional lights only" in e["reason"]
    rc, cap = _cli(capsys, "compare", str(q), "--backend", "babylon", "--babylon-cascades", "5")
    assert rc == 2 and "--babylon-cascades" in cap.err


@needs_browser
def test_cli_reflections_end_to_end(capsys, tmp_path):
    """`texval compare --backend babylon --reflection box` on a 64 x 64 reflect_room_offset: the reflector is graded
    (box projection near exact); with a light in the room the reflector is unsupported with the reason."""
    from texval.scenes import library_path

    lib = library_path("reflect_room_offset")
    text = lib.read_text().replace("resolution = [512, 512]", "resolution = [64, 64]").replace('"textures/', f'"{lib.parent}/textures/')
    p = tmp_path / "room.toml"
    p.write_text(text)
    rc, cap = _cli(capsys, "compare", str(p), "--backend", "babylon", "--reflection", "box", "--cube-resolution", "128", "--json")
    assert rc == 0, cap.err
    e = json.loads(cap.out)["reflectors"][0]
    assert e["status"] == "ok" and e["method"] == "box" and e["mae"] <= tol.BOX_ROOM_MAE_MAX, e
    q = tmp_path / "lit.toml"  # the same room with a point light: Babylon's capture would miss its light
    q.write_text(text.replace("[materials.floor]", '[[lights]]\ntype = "point"\nposition = [0.0, 3.0, 0.0]\nintensity = [5.0, 5.0, 5.0]\n\n[materials.floor]'))
    rc, cap = _cli(capsys, "compare", str(q), "--backend", "babylon", "--reflection", "cube", "--json")
    assert rc == 0, cap.err
    e = json.loads(cap.out)["reflectors"][0]
    assert e["status"] == "unsupported" and "emissive surroundings only" in e["reason"], e
