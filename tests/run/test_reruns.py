"""Reruns into a used --out: a sweep's outputs equal a fresh run of the command just given, and a compare
directory holds exactly its run's outputs (texval removes only what it wrote itself)."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path


from texval.cli import main
from texval.kit.outputs import MANIFEST_NAME

LIBRARY = Path(__file__).resolve().parents[2] / "texval" / "scenes" / "library"
#: Columns and keys that are timings: they differ between any two runs.
TIMING_KEYS = {"raster_ms", "reference_ms", "capture_ms", "bake_ms", "frame_ms", "bake_frame_ratio", "technique_ms"}


def sweep(out, scene, *args) -> None:
    assert main(["sweep", str(scene), "--out", str(out), "--quiet", *args]) == 0


def _rows(path: Path):
    if not path.exists():
        return None
    with open(path) as fh:
        return [{k: v for k, v in r.items() if k not in TIMING_KEYS} for r in csv.DictReader(fh)]


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _files(d: Path, ignore=()) -> list[str]:
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file() and p.name != MANIFEST_NAME and p.name not in ignore)


def sweep_outputs(d: Path, ignore=()) -> dict:
    """Everything a sweep shows, timings aside: the CSVs, the summary, the image index and the set of files."""
    return {
        "sweep.csv": _rows(d / "sweep.csv"),
        "reflect.csv": _rows(d / "reflect.csv"),
        "lightmap.csv": _rows(d / "lightmap.csv"),
        "summary.json": _strip(json.loads((d / "summary.json").read_text())),
        "index.json": json.loads((d / "images" / "index.json").read_text()),
        "files": _files(d, ignore),
    }


def scene_copy(tmp_path: Path, name: str, side: int, subs=()) -> Path:
    """A library scene written to tmp_path at side x side pixels, its texture paths made absolute, with regex ``subs``."""
    text = (LIBRARY / f"{name}.toml").read_text()
    text = text.replace('"textures/', f'"{LIBRARY}/textures/')
    text = re.sub(r"resolution = \[\d+, \d+\]", f"resolution = [{side}, {side}]", text, count=1)
    for pat, rep in subs:
        text, n = re.subn(pat, rep, text, count=1)
        assert n == 1, pat
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    return f


def test_sweep_other_bias_axis_equals_fresh_run(tmp_path):
    """A sweep into a DIR used with another bias axis gives exactly the fresh run's sweep.csv and summary.json."""
    used, fresh = tmp_path / "used", tmp_path / "fresh"
    sweep(used, "spot_cube", "--bias", "0.001,0.1", "--resolution", "256")
    before = sweep_outputs(used)
    sweep(used, "spot_cube", "--bias", "0.02", "--resolution", "256")
    sweep(fresh, "spot_cube", "--bias", "0.02", "--resolution", "256")
    assert [float(r["bias"]) for r in _rows(used / "sweep.csv")] == [0.02]
    assert sweep_outputs(used) == sweep_outputs(fresh)
    assert before["sweep.csv"] != sweep_outputs(fresh)["sweep.csv"]


def test_sweep_changed_scene_file_equals_fresh_run(tmp_path):
    """Editing the scene file (the light moves) between two sweeps into one DIR: the second equals a fresh run."""
    used, fresh = tmp_path / "used", tmp_path / "fresh"
    src = tmp_path / "src"
    src.mkdir()
    f = scene_copy(src, "spot_cube", 256)
    args = ("--bias", "0.01,0.05", "--resolution", "256")
    sweep(used, f, *args)
    before = sweep_outputs(used)
    f.write_text(f.read_text().replace("position = [3.0, 5.5, 1.5]", "position = [2.0, 5.0, 2.5]"))
    sweep(used, f, *args)
    sweep(fresh, f, *args)
    assert sweep_outputs(used) == sweep_outputs(fresh)
    assert before["sweep.csv"] != sweep_outputs(fresh)["sweep.csv"]  # the edit changes the numbers


def test_sweep_changed_resolution_axis_equals_fresh_run(tmp_path):
    """Another resolution axis: only the new units are shown; texval's stale unit files go, a user's file stays."""
    used, fresh = tmp_path / "used", tmp_path / "fresh"
    sweep(used, "spot_cube", "--bias", "0.02", "--resolution", "256")
    (used / "notes.txt").write_text("mine\n")
    (used / "images" / "my_plot.png").write_bytes(b"not texval's")
    sweep(used, "spot_cube", "--bias", "0.02", "--resolution", "512")
    sweep(fresh, "spot_cube", "--bias", "0.02", "--resolution", "512")
    assert sweep_outputs(used, ignore=("notes.txt", "my_plot.png")) == sweep_outputs(fresh)
    assert {r["resolution"] for r in _rows(used / "sweep.csv")} == {"512"}
    assert not list((used / "units").glob("*R256*")) and not list((used / "images").glob("*R256*"))
    assert (used / "notes.txt").read_text() == "mine\n"
    assert (used / "images" / "my_plot.png").read_bytes() == b"not texval's"


def test_sweep_changed_code_fingerprint_equals_fresh_run(tmp_path, monkeypatch):
    """Units computed by other code are not reused: "edit" the code (the acne band and the fingerprint) between runs."""
    import texval.techniques.shadow_map.sweep as sweep_mod
    import texval.kit.fingerprint as fp

    used, fresh = tmp_path / "used", tmp_path / "fresh"
    args = ("--bias", "0.005,0.02", "--resolution", "256")
    sweep(used, "spot_cube", *args)
    before = sweep_outputs(used)
    # the edit: the sweep's acne band widened from 2 to 6 px; its code fingerprint changes with it
    from texval.compare import shadow

    def wide_band(v_ref, *, mask, boundary_distance=None):
        return shadow.metric_sets(v_ref, mask=mask, boundary_distance=boundary_distance, margin=6.0)

    monkeypatch.setattr(sweep_mod, "metric_sets", wide_band)
    monkeypatch.setattr(fp, "code_fingerprint", lambda: "edited-code")
    sweep(used, "spot_cube", *args)
    sweep(fresh, "spot_cube", *args)
    assert sweep_outputs(used) == sweep_outputs(fresh)
    assert before["sweep.csv"] != sweep_outputs(fresh)["sweep.csv"]


def test_sweep_reused_units_are_not_recomputed(tmp_path):
    """The same command again reuses every unit file untouched (the resume path still works); a sub-axis
    reuses its units too and shows only them, exactly as a fresh run."""
    out, fresh = tmp_path / "s", tmp_path / "fresh"
    args = ("--bias", "0.01,0.02", "--resolution", "256,512")
    sweep(out, "spot_cube", *args)
    mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "units").glob("*.json")}
    assert len(mtimes) == 2
    sweep(out, "spot_cube", *args)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "units").glob("*.json")} == mtimes
    sweep(out, "spot_cube", "--bias", "0.01,0.02", "--resolution", "256")
    (kept,) = [n for n in mtimes if "_R256_" in n]
    assert {p.name: p.stat().st_mtime_ns for p in (out / "units").glob("*.json")} == {kept: mtimes[kept]}
    sweep(fresh, "spot_cube", "--bias", "0.01,0.02", "--resolution", "256")
    assert sweep_outputs(out) == sweep_outputs(fresh)


def test_reflection_sweep_changed_scene_equals_fresh_run(tmp_path):
    """Reflection units: a wall of the room changes colour between two sweeps into one DIR."""
    used, fresh = tmp_path / "used", tmp_path / "fresh"
    src = tmp_path / "src"
    src.mkdir()
    f = scene_copy(src, "reflect_room", 96)
    args = ("--reflection", "cube", "--cube-resolution", "32")
    sweep(used, f, *args)
    before = sweep_outputs(used)
    text = f.read_text()
    f.write_text(re.sub(r'(\[materials\.wall_pz\]\ntype = "emissive"\nradiance = )"[^"]+"', r"\1[0.9, 0.1, 0.1]", text))
    assert f.read_text() != text
    sweep(used, f, *args)
    sweep(fresh, f, *args)
    assert sweep_outputs(used) == sweep_outputs(fresh)
    assert before["reflect.csv"] != sweep_outputs(fresh)["reflect.csv"]


def test_lightmap_sweep_other_reference_spp_equals_fresh_run(tmp_path):
    """Light-map units depend on the radiance reference's samples, which are not part of the unit's name."""
    used, fresh = tmp_path / "used", tmp_path / "fresh"
    src = tmp_path / "src"
    src.mkdir()
    f = scene_copy(src, "lightmap_room", 96)
    args = ("--bias", "0.02", "--resolution", "256", "--lightmap-resolution", "4")
    sweep(used, f, *args, "--reference-spp", "64")
    before = sweep_outputs(used)
    sweep(used, f, *args, "--reference-spp", "128")
    sweep(fresh, f, *args, "--reference-spp", "128")
    assert sweep_outputs(used) == sweep_outputs(fresh)
    assert [r["reference_spp"] for r in _rows(used / "lightmap.csv")] == ["128"]
    assert before["lightmap.csv"] != sweep_outputs(fresh)["lightmap.csv"]


# -- compare --out ---------------------------------------------------------------------

TWO_SPOTS = """format = 1
name = "two_spots"
[camera]
position = [0.0, 6.0, 7.0]
look_at = [0.0, 0.3, 0.0]
fov_y = 45.0
resolution = [96, 96]
[[lights]]
type = "spot"
position = [3.0, 5.5, 1.5]
look_at = [0.0, 0.0, 0.0]
cutoff = 45.0
intensity = [40.0, 40.0, 40.0]
[[lights]]
type = "spot"
position = [-3.0, 5.0, 1.0]
look_at = [0.0, 0.0, 0.0]
cutoff = 40.0
intensity = [20.0, 30.0, 40.0]
[materials.grey]
type = "diffuse"
albedo = [0.7, 0.7, 0.7]
[[objects]]
shape = "plane"
size = [10.0, 10.0]
material = "grey"
[[objects]]
shape = "box"
size = [1.0, 1.0, 1.0]
translate = [0.0, 0.5, 0.0]
material = "grey"
"""


def test_compare_into_used_out_holds_exactly_this_run(tmp_path):
    """A 2-light compare then a 1-light compare into one DIR: no overlay_L1.png is left, the user's files survive,
    and the manifest lists exactly the files of this run (the same names a fresh run writes)."""
    scene = tmp_path / "two_spots.toml"
    scene.write_text(TWO_SPOTS)
    used, fresh = tmp_path / "used", tmp_path / "fresh"
    assert main(["compare", str(scene), "--out", str(used), "--resolution", "512"]) == 0
    assert (used / "overlay_L1.png").is_file() and (used / "raster_visibility_L1.exr").is_file()
    (used / "notes.txt").write_text("mine\n")  # never written by texval
    (used / "reference_visibility_L1.png").write_bytes(b"edited by the user")  # texval's file, changed since
    assert main(["compare", str(scene), "--out", str(used), "--resolution", "512", "--light", "0"]) == 0
    assert main(["compare", str(scene), "--out", str(fresh), "--resolution", "512", "--light", "0"]) == 0
    assert not (used / "overlay_L1.png").exists()
    assert not (used / "raster_visibility_L1.exr").exists()
    assert (used / "notes.txt").read_text() == "mine\n"
    assert (used / "reference_visibility_L1.png").read_bytes() == b"edited by the user"
    manifest = json.loads((used / MANIFEST_NAME).read_text())
    listed = sorted(manifest["files"])
    assert listed == _files(used, ignore=("notes.txt", "reference_visibility_L1.png"))
    assert listed == _files(fresh)
    assert [e["index"] for e in json.loads((used / "result.json").read_text())["lights"]] == [0]
    assert not [p for p in used.iterdir() if p.name.startswith(".texval-staging")]


def test_sweep_damaged_unit_is_recomputed_and_equals_fresh_run(tmp_path, caplog):
    """A digit changed in a unit's numbers (the JSON still parses) or a byte of an image it wrote: the unit is
    one warning and computed again, never reused, and the outputs equal a fresh run's."""
    import logging

    out, fresh = tmp_path / "s", tmp_path / "fresh"
    scene = scene_copy(tmp_path, "spot_cube", 96)
    args = ("--bias", "0.01,0.02", "--resolution", "256")
    sweep(fresh, scene, *args)
    for damage in ("number", "image"):
        sweep(out, scene, *args)
        unit = sorted((out / "units").glob("*.json"))[0]
        doc = json.loads(unit.read_text())
        if damage == "number":
            row = doc["row"] if "row" in doc else doc["rows"][0]
            k = next(k for k, v in row.items() if isinstance(v, float) and v not in (0.0, 1.0) and k not in TIMING_KEYS)
            row[k] = row[k] * 1.5
            unit.write_text(json.dumps(doc) + "\n")
        else:
            img = out / next(f for f in doc["files"] if f.endswith(".png"))
            b = bytearray(img.read_bytes())
            b[len(b) // 2] ^= 0xFF
            img.write_bytes(bytes(b))
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            sweep(out, scene, *args)
        warned = [r.getMessage() for r in caplog.records if "damaged unit ignored" in r.getMessage()]
        assert len(warned) == 1 and unit.name in warned[0], (damage, warned)
        assert sweep_outputs(out) == sweep_outputs(fresh), damage
        assert json.loads(unit.read_text())["sha256"] != doc.get("sha256") or damage == "image"


def _plot_widths(report: Path) -> list[int]:
    """The pixel widths of the report's plots, read from their PNG headers (IHDR)."""
    import base64
    import struct

    pngs = re.findall(r'<img class="tv-plot[^"]*" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', report.read_text())
    return [struct.unpack(">I", base64.b64decode(p)[16:20])[0] for p in pngs]


def test_sweep_rerun_after_a_report_change_rebuilds_the_report_and_computes_nothing(tmp_path, monkeypatch):
    """Every unit current, but the report built by other pages (a texval update that changed only the report): the
    rerun rebuilds report.html with the new pages and reuses every unit file; without a change it keeps the report."""
    import texval.kit.fingerprint as fp
    import texval.reports.plots as plots

    out = tmp_path / "s"
    args = ("--bias", "0.005,0.02", "--resolution", "256")
    sweep(out, "spot_cube", *args)
    units = {p.name: p.stat().st_mtime_ns for p in (out / "units").glob("*.json")}
    widths = _plot_widths(out / "report.html")
    assert widths and set(widths) == {round(plots.FIGSIZE[0] * plots.DPI)}
    built = (out / "report.html").stat().st_mtime_ns
    sweep(out, "spot_cube", *args)
    assert (out / "report.html").stat().st_mtime_ns == built, "nothing changed: the report is kept"
    # the edit: the plots' size (presentation only, so the computing fingerprint and every unit stay current)
    code = fp.code_fingerprint()
    monkeypatch.setattr(plots, "FIGSIZE", (6.0, 3.0))
    monkeypatch.setattr(fp, "report_fingerprint", lambda: "edited-report")
    sweep(out, "spot_cube", *args)
    assert fp.code_fingerprint() == code
    assert {p.name: p.stat().st_mtime_ns for p in (out / "units").glob("*.json")} == units
    assert set(_plot_widths(out / "report.html")) == {600}
    assert json.loads((out / "sweep.json").read_text())["report_code"] == "edited-report"


def test_the_fingerprints_follow_their_files(tmp_path):
    """The computing fingerprint follows the Python, the shaders and the web engines' page scripts, not the report's
    own scripts; the report fingerprint follows both (a copy of the package, one file edited at a time)."""
    import shutil

    import texval.kit.fingerprint as fp

    root = tmp_path / "texval"
    shutil.copytree(fp.PACKAGE, root, ignore=shutil.ignore_patterns("__pycache__"))
    prints = [(fp.code_fingerprint(root), fp.report_fingerprint(root))]
    assert prints[0] == (fp.code_fingerprint(), fp.report_fingerprint())  # the copy is the package
    for rel in ("rasterized/threejs/page/texval_three.js", "rasterized/babylon/page/texval_babylon.js",
                "rasterized/glsl/light.frag", "reference/render.py", "reports/static/viewer.js",
                "reports/templates/ibl_sweep.html.j2", "reports/plots.py"):
        f = root / rel
        assert f.is_file(), rel
        f.write_bytes(f.read_bytes() + b"\n")
        fp.code_fingerprint.cache_clear()
        fp.report_fingerprint.cache_clear()
        prints.append((fp.code_fingerprint(root), fp.report_fingerprint(root)))
    code, report = zip(*prints)
    computing = 4  # the first four edits compute; the last three only present
    assert len(set(code[: computing + 1])) == computing + 1 and len(set(code[computing:])) == 1
    assert len(set(report)) == len(prints)
