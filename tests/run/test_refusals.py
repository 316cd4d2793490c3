"""A refusal covers its technique, not the run; a library's failure inside a technique is one line.

Each scene here is written as TOML text, 64 x 64 pixels. The expectations are
independent of the code that makes a technique unsupported: the other
techniques' entries must equal those of a second scene without the part the
technique cannot handle (a light that does not change them: each light's
shadow entries read that light alone), run separately; the reasons must read
as sentences for users (no module names). The library failures are injected
by making the library call itself raise (moderngl, Mitsuba, flip-evaluator).
"""

from __future__ import annotations

import csv
import json
import math
import pickle

import pytest

from texval.cli import main

SPOT = """
[[lights]]
type = "spot"
position = [3.0, 5.5, 1.5]
look_at = [0.0, 0.0, 0.0]
cutoff = 45.0
intensity = [40.0, 40.0, 40.0]
"""
RECT = """
[[lights]]
type = "rect"
position = [-2.0, 4.0, 2.0]
look_at = [0.0, 0.0, 0.0]
size = [1.0, 0.8]
radiance = [20.0, 20.0, 20.0]
"""
SPHERE = """
[[lights]]
type = "sphere"
position = [-2.0, 4.0, 2.0]
radius = 0.3
radiance = [20.0, 20.0, 20.0]
"""
DIRECTIONAL = """
[[lights]]
type = "directional"
direction = [0.6, -1.0, -0.3]
irradiance = [2.0, 2.0, 2.0]
"""
POINT = """
[[lights]]
type = "point"
position = [-2.0, 3.0, 2.0]
intensity = [20.0, 20.0, 20.0]
"""


def scene_text(name: str, lights: str, *, mirror: bool = True) -> str:
    """spot_cube's floor, box and sphere at 64 x 64 (the sphere a mirror when ``mirror``) under ``lights``."""
    return f"""format = 1
name = "{name}"

[camera]
position = [0.0, 6.7, 7.9]
look_at = [0.0, 0.3, 0.0]
fov_y = 45.0
resolution = [64, 64]
{lights}
[materials.grey]
type = "diffuse"
albedo = [0.7, 0.7, 0.7]

[materials.chrome]
type = "mirror"

[[objects]]
shape = "plane"
size = [10.0, 10.0]
material = "grey"

[[objects]]
shape = "box"
size = [1.0, 1.0, 1.0]
translate = [-1.2, 0.5, 0.4]
rotate = [0.0, 25.0, 0.0]
material = "grey"

[[objects]]
shape = "sphere"
radius = 0.7
translate = [1.1, 0.7, -0.3]
material = "{'chrome' if mirror else 'grey'}"
"""


def write(tmp_path, name, lights, **kw):
    p = tmp_path / f"{name}.toml"
    p.write_text(scene_text(name, lights, **kw))
    return str(p)


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, [ln for ln in err.splitlines() if ln.strip()]


def metrics(entry: dict) -> dict:
    """An entry's numbers without its timings (wall clock)."""
    return {k: v for k, v in entry.items() if not k.endswith("_ms") and k != "timing_ms"}


def readable(reason: str) -> bool:
    """A sentence for users: words, no module or file names of texval."""
    return len(reason.split()) >= 6 and "texval." not in reason and ".py" not in reason and "_" not in reason.split("(")[0]


def light(result, i):
    (e,) = [x for x in result["lights"] if x["index"] == i]
    return e


# -- a rect light and a mirror ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def rect_mirror(tmp_path_factory):
    """``with``: spot (0) + rect (1) + mirror; ``without``: the same without the rect light; compare results of both."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    d = tmp_path_factory.mktemp("rect_mirror")
    a, b = write(d, "rect_mirror", SPOT + RECT), write(d, "spot_mirror", SPOT)
    got = {}
    for key, path, extra in (("with", a, ["--out", str(d / "out_a"), "--cube-resolution", "64"]), ("without", b, [])):
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            rc = main(["compare", path, "--json", *extra])
        got[key] = (rc, json.loads(out.getvalue()) if rc == 0 else None, err.getvalue().splitlines())
    return d, a, b, got


def test_rect_light_and_mirror_compare_runs_the_other_techniques(rect_mirror):
    d, _, _, got = rect_mirror
    rc, res, err = got["with"]
    assert rc == 0, err
    assert not any("Traceback" in ln for ln in err)
    (r,) = res["reflectors"]
    assert r["object"] == 2 and r["status"] == "unsupported" and "mae" not in r, r
    assert "light 1 (rect)" in r["reason"] and "area light" in r["reason"] and readable(r["reason"]), r["reason"]
    # the spot light's shadows: exactly those of the scene without the rect light
    rc_b, res_b, err_b = got["without"]
    assert rc_b == 0, err_b
    assert light(res, 0)["status"] == "ok"
    assert metrics(light(res, 0)) == metrics(light(res_b, 0))
    # without the area light the same mirror is measured: the refusal is the rect light's, not the mirror's
    (rb,) = res_b["reflectors"]
    assert rb["status"] == "ok" and rb["pixels"] > 0 and math.isfinite(rb["mae"])
    # the rect light's own technique ran
    e1 = light(res, 1)
    assert e1["status"] == "ok" and e1["type"] == "rect" and 0.0 <= e1["visibility_mae"] < 0.5 and e1["penumbra_pixels"] > 0


def test_rect_light_and_mirror_note_line_and_report(rect_mirror):
    d, _, _, got = rect_mirror
    rc, res, err = got["with"]
    notes = [ln for ln in err if ln.startswith("texval: note: reflection maps: unsupported: ")]
    assert len(notes) == 1, err
    # the option given for the unsupported technique alone is named as not used (not an error: exit 0)
    assert notes[0].endswith("(--cube-resolution 64 given, not used)"), notes
    assert res["reflection_settings"]["cube_resolution"] == 64
    on_disk = json.loads((d / "out_a" / "result.json").read_text())
    assert on_disk["reflectors"] == res["reflectors"]
    import html as html_lib

    html = (d / "out_a" / "report.html").read_text()
    reason = res["reflectors"][0]["reason"]
    assert "'" in reason and "'" not in html.split("unsupported: ", 1)[1].split("<", 1)[0]  # escaped in the page
    assert "unsupported: " + reason in html_lib.unescape(html)
    assert "Area-light shadows" in html or "area" in html.lower()


def test_rect_light_and_mirror_summary_table(rect_mirror, capsys):
    _, a, _, _ = rect_mirror
    rc, out, err = run(capsys, "compare", a)
    assert rc == 0, err
    assert "unsupported: reflection maps" in out and "light 1 (rect)" in out, out  # the table wraps long cells


def test_rect_light_and_mirror_sweep(rect_mirror, capsys, caplog):
    d, a, b, _ = rect_mirror
    args = ["--bias", "0.01,0.1", "--resolution", "256", "--reflection", "cube", "--cube-resolution", "64", "--quiet"]
    rc, _, err = run(capsys, "sweep", a, "--out", str(d / "sw_a"), *args)
    assert rc == 0, err
    notes = [r.getMessage() for r in caplog.records if r.levelname == "WARNING" and "note: reflection maps: unsupported: " in r.getMessage()]
    assert len(notes) == 1, caplog.records
    rc, _, err = run(capsys, "sweep", b, "--out", str(d / "sw_b"), *args)
    assert rc == 0, err
    for name in ("sweep.json", "summary.json"):
        (u,) = json.loads((d / "sw_a" / name).read_text())["unsupported"]
        assert u["technique"] == "reflection_map" and "light 1 (rect)" in u["reason"] and readable(u["reason"]), (name, u)
        assert json.loads((d / "sw_b" / name).read_text()).get("unsupported", []) == []
    assert "Not measured on this scene" in (d / "sw_a" / "report.html").read_text()
    assert "Not measured on this scene" not in (d / "sw_b" / "report.html").read_text()
    assert not (d / "sw_a" / "reflect.csv").exists() and (d / "sw_b" / "reflect.csv").is_file()
    assert (d / "sw_a" / "area.csv").is_file()

    def rows(p):
        with open(p, newline="") as f:
            return [{k: v for k, v in r.items() if k not in ("scene", "raster_ms") and not k.endswith("_ms")}
                    for r in csv.DictReader(f) if r["light"] == "0"]

    ra, rb = rows(d / "sw_a" / "sweep.csv"), rows(d / "sw_b" / "sweep.csv")
    assert len(ra) == 2 and ra == rb


def test_rect_light_and_mirror_score(rect_mirror, capsys):
    d, a, _, got = rect_mirror
    v = d / "out_a" / "raster_visibility_L0.exr"
    rc, out, err = run(capsys, "score", a, "--visibility", f"0={v}", "--json")
    assert rc == 0, err
    (e,) = json.loads(out)["lights"]
    ref = light(got["with"][1], 0)
    for k in ("receiver_pixels", "acne_rate", "leak_rate", "boundary_error_px", "edge_mae"):
        assert e[k] == ref[k], k


def test_nothing_to_sweep_names_the_reasons(tmp_path, capsys):
    """A sweep whose only technique is unsupported has nothing to run: one line with the reason, exit 2; compare
    still writes its result (the reflectors unsupported, exit 0)."""
    p = write(tmp_path, "mirror_rect", RECT.replace("radiance =", "casts_shadows = false\nradiance ="))
    rc, _, err = run(capsys, "sweep", p, "--out", str(tmp_path / "sw"), "--quiet")
    assert rc == 2, err
    assert err[-1].startswith("texval: error: scene 'mirror_rect': nothing to sweep: Reflection maps: reflection maps are "
                              "measured with point, spot and directional lights only"), err
    rc, out, err = run(capsys, "compare", p, "--json")
    assert rc == 0, err
    (r,) = json.loads(out)["reflectors"]
    assert r["status"] == "unsupported"


def test_cascades_with_a_rect_light_measure_the_directional_light(tmp_path, capsys):
    """--cascades is for the directional light: the rect light's entry is unsupported, the directional light's equals
    that of the scene without the rect light; with only the rect light the option is bad input (exit 2)."""
    a = write(tmp_path, "dir_rect", DIRECTIONAL + RECT, mirror=False)
    b = write(tmp_path, "dir_only", DIRECTIONAL, mirror=False)
    rc, out, err = run(capsys, "compare", a, "--cascades", "2", "--json")
    assert rc == 0, err
    res = json.loads(out)
    e1 = light(res, 1)
    assert e1["status"] == "unsupported" and "visibility_mae" not in e1
    assert e1["reason"].startswith("cascaded maps are for directional lights, and light 1 (rect) is an area light"), e1
    assert [ln for ln in err if ln.startswith("texval: note: area-light shadows: unsupported: cascaded maps")], err
    rc, out_b, err_b = run(capsys, "compare", b, "--cascades", "2", "--json")
    assert rc == 0, err_b
    e0 = light(res, 0)
    assert e0["status"] == "ok" and len(e0["cascades"]) == 2
    assert metrics(e0) == metrics(light(json.loads(out_b), 0))
    c = write(tmp_path, "rect_alone", RECT, mirror=False)
    rc, _, err = run(capsys, "compare", c, "--cascades", "2")
    assert rc == 2 and err[-1].startswith("texval: error: option --cascades: cascaded maps are for directional lights"), err


def test_mirror_in_a_scene_with_opacity_maps(tmp_path, capsys):
    """The mirror reference cannot see through opacity maps: the reflectors are unsupported (the whole run was
    refused before), and the shadows and the opacity map are measured."""
    from pathlib import Path

    lib = Path(__file__).resolve().parents[2] / "texval/scenes/library"
    base = (lib / "fence.toml").read_text().replace("resolution = [512, 512]", "resolution = [64, 64]")
    base = base.replace('"textures/', f'"{lib}/textures/').replace('name = "fence"', 'name = "{name}"')

    def mirror_at(z):
        return (f'\n[materials.chrome]\ntype = "mirror"\n\n[[objects]]\nshape = "sphere"\nradius = 0.3\n'
                f'translate = [0.0, 0.3, {z}]\nmaterial = "chrome"\n')

    a = tmp_path / "fence_mirror.toml"
    a.write_text(base.replace("{name}", "fence_mirror") + mirror_at(-1.6))
    rc, out, err = run(capsys, "compare", str(a), "--json", "--reference-spp", "64")
    assert rc == 0, err
    res = json.loads(out)
    (r,) = res["reflectors"]
    assert r["status"] == "unsupported" and "opacity maps" in r["reason"] and readable(r["reason"]), r
    assert light(res, 0)["status"] == "ok" and light(res, 0)["receiver_pixels"] > 0
    (img,) = res["images"]
    assert img["technique"] == "opacity_map" and img["status"] == "ok" and math.isfinite(img["mae"])


def test_sweep_unit_that_turns_out_unsupported(tmp_path, capsys, monkeypatch):
    """A unit that raises Unsupported while it runs: the technique's other units are skipped, its reason is in
    sweep.json and summary.json, and the shadow units run as they do alone."""
    import texval.techniques.reflection_map.sweep as reflect_sweep
    from texval.errors import Unsupported

    calls = []

    def refuse(*a, **kw):
        calls.append(1)
        raise Unsupported("this capture cannot be measured on this scene for a reason given in one sentence")

    monkeypatch.setattr(reflect_sweep, "run_unit", refuse)
    p = write(tmp_path, "unit_refused", SPOT)
    args = ["--bias", "0.01", "--resolution", "256", "--reflection", "cube,sphere", "--cube-resolution", "64", "--quiet"]
    rc, _, err = run(capsys, "sweep", p, "--out", str(tmp_path / "sw"), *args)
    assert rc == 0, err
    assert len(calls) == 1  # the second reflection unit did not run
    for name in ("sweep.json", "summary.json"):
        (u,) = json.loads((tmp_path / "sw" / name).read_text())["unsupported"]
        assert u["technique"] == "reflection_map" and u["reason"].startswith("this capture cannot"), (name, u)
    with open(tmp_path / "sw" / "sweep.csv", newline="") as f:
        assert [r["light"] for r in csv.DictReader(f)] == ["0"]


def test_cluster_unit_that_turns_out_unsupported(tmp_path, capsys, monkeypatch):
    """The same on the cluster path: the worker's task returns the Unsupported in the result's place (it would
    otherwise end the sweep as a worker's traceback), and the client marks the technique as the in-process loop does.
    The cluster is replaced by a loop that runs each job through the worker's own task in this process."""
    import texval.run.cluster as cluster
    import texval.techniques.reflection_map.sweep as reflect_sweep
    from texval.errors import Unsupported

    def refuse(*a, **kw):
        raise Unsupported("this capture cannot be measured on this scene for a reason given in one sentence")

    def local_cluster(address, scene, jobs, backends):
        assert address == "tcp://127.0.0.1:1"
        for name, unit, payload in jobs:
            yield cluster.unit_task(scene, name, unit, payload, backends)

    monkeypatch.setattr(reflect_sweep, "run_unit", refuse)
    monkeypatch.setattr(cluster, "run_on_cluster", local_cluster)
    p = write(tmp_path, "unit_refused_cluster", SPOT)
    args = ["--bias", "0.01", "--resolution", "256", "--reflection", "cube,sphere", "--cube-resolution", "64", "--quiet",
            "--scheduler", "tcp://127.0.0.1:1"]
    rc, _, err = run(capsys, "sweep", p, "--out", str(tmp_path / "sw"), *args)
    assert rc == 0, err
    for name in ("sweep.json", "summary.json"):
        (u,) = json.loads((tmp_path / "sw" / name).read_text())["unsupported"]
        assert u["technique"] == "reflection_map" and u["reason"].startswith("this capture cannot"), (name, u)
    with open(tmp_path / "sw" / "sweep.csv", newline="") as f:
        assert [r["light"] for r in csv.DictReader(f)] == ["0"]


# -- a sphere light with a light map ---------------------------------------------------------------


def test_sphere_light_with_light_map(tmp_path, capsys):
    a = write(tmp_path, "sphere_lm", SPOT + SPHERE, mirror=False)
    b = write(tmp_path, "spot_lm", SPOT, mirror=False)
    rc, out, err = run(capsys, "compare", a, "--lightmap-resolution", "4", "--reference-spp", "64", "--json")
    assert rc == 0, err
    res = json.loads(out)
    (img,) = res["images"]
    assert img["technique"] == "lightmap" and img["status"] == "unsupported" and "mae" not in img
    assert "light 1 (sphere)" in img["reason"] and readable(img["reason"]), img["reason"]
    assert [ln for ln in err if ln.startswith("texval: note: light maps: unsupported: ")], err
    # the sphere light's shadows: unsupported by moderngl's area-light maps (moderngl's capabilities give the reason)
    s1 = light(res, 1)
    assert s1["status"] == "unsupported" and "sphere" in s1["reason"] and readable(s1["reason"])
    rc, out_b, err_b = run(capsys, "compare", b, "--lightmap-resolution", "4", "--reference-spp", "64", "--json")
    assert rc == 0, err_b
    res_b = json.loads(out_b)
    assert metrics(light(res, 0)) == metrics(light(res_b, 0))
    (img_b,) = res_b["images"]
    assert img_b["status"] == "ok" and math.isfinite(img_b["mae"])  # the bake runs without the sphere light


# -- a backend without a feature -------------------------------------------------------------------


def test_backend_without_point_shadows(tmp_path, capsys):
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import technique
    from texval.techniques.support import support

    a = write(tmp_path, "spot_point", SPOT + POINT, mirror=False)
    b = write(tmp_path, "spot_only", SPOT, mirror=False)
    rc, out, err = run(capsys, "compare", a, "--backend", "pyrender", "--json")
    assert rc == 0, err
    res = json.loads(out)
    e1 = light(res, 1)
    assert e1["status"] == "unsupported" and e1["reason"] == support(technique("shadow_map"), BACKENDS["pyrender"], light="point").reason
    assert e1["technique"] == "shadow_map"
    assert readable(e1["reason"]) and "receiver_pixels" not in e1
    rc, out_b, err_b = run(capsys, "compare", b, "--backend", "pyrender", "--json")
    assert rc == 0, err_b
    e0, e0_b = light(res, 0), light(json.loads(out_b), 0)
    assert e0["status"] == "ok" and e0["receiver_pixels"] > 0
    assert metrics(e0) == metrics(e0_b)


# -- a library's failure inside a technique --------------------------------------------------------


def one_error_line(err):
    assert not any("Traceback" in ln for ln in err), err
    errors = [ln for ln in err if ln.startswith("texval: error: ")]
    assert len(errors) == 1 and err[-1] == errors[0], err
    return errors[0]


def test_moderngl_failure_is_one_line(tmp_path, capsys, monkeypatch):
    import moderngl

    p = write(tmp_path, "gl_fails", SPOT, mirror=False)

    def fail(self, *a, **kw):
        raise moderngl.Error("cannot create the depth texture\n(out of memory)")

    monkeypatch.setattr(moderngl.Context, "depth_texture", fail)
    rc, _, err = run(capsys, "compare", p)
    assert rc == 1, err
    line = one_error_line(err)
    assert line == ("texval: error: gl_fails: shadow_map: moderngl raster frame: moderngl.Error: "
                    "cannot create the depth texture (out of memory)"), line


def test_mitsuba_failure_is_one_line(tmp_path, capsys, monkeypatch):
    from texval.reference.variants import mitsuba

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))  # no cached reference to load instead
    p = write(tmp_path, "mi_fails", SPOT, mirror=False)
    mi = mitsuba()

    def fail(*a, **kw):
        raise RuntimeError("[xml.cpp:123] Could not instantiate shape")

    monkeypatch.setattr(mi, "load_dict", fail)
    rc, _, err = run(capsys, "compare", p)
    assert rc == 1, err
    assert one_error_line(err) == ("texval: error: mi_fails: shadow_map: reference: RuntimeError: "
                                   "[xml.cpp:123] Could not instantiate shape")


def test_flip_failure_is_one_line(tmp_path, capsys, monkeypatch):
    import flip_evaluator

    p = write(tmp_path, "flip_fails", SPOT, mirror=False)

    def fail(*a, **kw):
        raise RuntimeError("flip: bad image")

    monkeypatch.setattr(flip_evaluator, "evaluate", fail)
    rc, _, err = run(capsys, "compare", p)
    assert rc == 1, err
    assert one_error_line(err) == "texval: error: flip_fails: shadow_map: metrics: RuntimeError: flip: bad image"


def test_failure_in_a_sweep_unit_is_one_line(tmp_path, capsys, monkeypatch):
    import moderngl

    p = write(tmp_path, "sweep_fails", SPOT, mirror=False)

    def fail(self, *a, **kw):
        raise moderngl.Error("context lost")

    monkeypatch.setattr(moderngl.Context, "depth_texture", fail)
    rc, _, err = run(capsys, "sweep", p, "--out", str(tmp_path / "sw"), "--bias", "0.01", "--resolution", "256", "--quiet")
    assert rc == 1, err
    line = one_error_line(err)
    assert line.startswith("texval: error: sweep_fails: shadow_map: unit ") and line.endswith(": moderngl.Error: context lost"), line


def test_guard_leaves_texval_errors_and_bugs_alone():
    from texval.errors import OptionError, TechniqueFailure, Unsupported
    from texval.scenes import load_scene
    from texval.techniques.session import Session

    s = Session(load_scene("spot_cube"))
    for exc in (OptionError("--x", "bad"), Unsupported("no"), KeyError("k"), TypeError("t"), ZeroDivisionError("z")):
        with pytest.raises(type(exc)):
            with s.guard("shadow_map", "evaluation"):
                raise exc
    with pytest.raises(TechniqueFailure) as info:
        with s.guard("shadow_map", "evaluation"):
            with s.step("depth pass"):
                raise ValueError("bad  shape\n  (3, 4)")
    assert str(info.value) == "spot_cube: shadow_map: depth pass: ValueError: bad shape (3, 4)"
    with pytest.raises(TechniqueFailure) as later:  # a failure handled inside a step names no step afterwards
        with s.guard("reflection_map", "evaluation"):
            try:
                with s.step("capture"):
                    raise RuntimeError("handled")
            except RuntimeError:
                pass
            with s.step("mirror reference"):
                with s.step("shadow rays"):
                    raise RuntimeError("not handled")
    assert str(later.value) == "spot_cube: reflection_map: shadow rays: RuntimeError: not handled"
    assert s.technique is None
    back = pickle.loads(pickle.dumps(info.value))  # a Dask worker's failure comes back whole
    assert str(back) == str(info.value) and back.exit_code == 1 and back.step == "depth pass"
