"""The ibl technique through texval sweep: its rows equal compare's entries, a rerun computes nothing, the CSVs
round-trip through their schemas, and the report has its section."""

import json

import pytest

from test_ibl_technique import room
from texval.techniques.ibl.rows import IBL, IBL_NV

AXES = ["--cube-resolution", "16", "--ibl-samples", "4,8", "--reflection", "cube,sphere", "--reference-spp", "64", "--quiet"]


def _cli(capsys, *args):
    from texval.cli import main

    rc = main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err.strip().splitlines()


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A sweep of the small room (a glossy ball and a diffuse floor) into a directory, and its scene file."""
    from texval.cli import main

    d = tmp_path_factory.mktemp("ibl_sweep")
    room(d)  # writes r.toml
    out = d / "sw"
    assert main(["sweep", str(d / "r.toml"), "--out", str(out), *AXES]) == 0
    return d / "r.toml", out


def _units(out):
    return {p.name: json.loads(p.read_text()) for p in sorted((out / "units").glob("ibl_*.json"))}


def test_a_sweep_row_equals_compare_entry(swept):
    from texval.run.compare import compare
    from texval.scenes import load_scene_file
    from texval.techniques.ibl.config import IblConfig
    from texval.techniques.ibl.metrics import PARTS
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig

    path, out = swept
    rows = IBL.read(out / IBL.file)
    # the sphere map is left out of image-based lighting's units; two receivers x two sample counts
    assert {r["method"] for r in rows} == {"cube"} and len(rows) == 4
    res = compare(load_scene_file(path), configs={IblConfig: IblConfig(samples=8), ReflectionConfig: ReflectionConfig(cube_resolution=16),
                                                 RadianceConfig: RadianceConfig(reference_spp=64)})
    for e in res["ibl"]:
        (r,) = [r for r in rows if r["object"] == e["object"] and r["ibl_samples"] == 8]
        assert r["status"] == e["status"] == "ok"
        for k in (*PARTS, "receiver_pixels", "reference_noise", "significant_share", "reference_spp", "roughness"):
            assert r[k] == e[k], k
        nv = [b for b in IBL_NV.read(out / IBL_NV.file) if b["object"] == e["object"] and b["ibl_samples"] == 8]
        assert [(b["nv_min"], b["pixels"], b["split_sum_error"]) for b in nv] == \
               [(b["nv_min"], b["pixels"], b["split_sum_error"]) for b in e["by_nv"]]
    ball = next(r for r in rows if r["object"] == 2 and r["ibl_samples"] == 8)
    assert ball["technique_ms"] > 0 and ball["prefilter_ms"] > 0


def test_a_rerun_computes_nothing(swept, capsys, monkeypatch):
    import texval.reference.radiance_cache as rc
    import texval.techniques.ibl.evaluate as ev

    path, out = swept
    before = {n: (out / "units" / n).stat().st_mtime_ns for n in _units(out)}
    csv_bytes = (out / IBL.file).read_bytes()

    def refuse(*a, **k):
        raise AssertionError("a rerun computed something")

    monkeypatch.setattr(ev, "receiver_images", refuse)
    monkeypatch.setattr(ev, "capture_faces", refuse)
    monkeypatch.setattr(rc, "cached_radiance", refuse)
    rc_, _, err = _cli(capsys, "sweep", str(path), "--out", str(out), *AXES)
    assert rc_ == 0, err
    assert {n: (out / "units" / n).stat().st_mtime_ns for n in _units(out)} == before
    assert (out / IBL.file).read_bytes() == csv_bytes


def test_the_csvs_round_trip_through_their_schemas(swept):
    _, out = swept
    docs = _units(out)
    rows = IBL.read(out / IBL.file)
    assert len(rows) == len(docs)
    want = {(d["row"]["object"], d["row"]["ibl_samples"]): d["row"] for d in docs.values()}
    for r in rows:
        w = want[(r["object"], r["ibl_samples"])]
        assert {c: r[c] for c in IBL.names} == {c: w.get(c) for c in IBL.names}
    nv = IBL_NV.read(out / IBL_NV.file)
    assert len(nv) == sum(len(d["nv_rows"]) for d in docs.values())
    assert all(isinstance(b["pixels"], int) and isinstance(b["nv_min"], float) for b in nv)
    # the header is the schema's, in order
    assert (out / IBL.file).read_text().splitlines()[0].split(",") == IBL.names


def test_the_report_has_the_section(swept):
    _, out = swept
    html = (out / "report.html").read_text()
    assert 'id="ibl"' in html and "Speed against error" in html and "parts vs N.V, object 2" in html
    assert "reference | split sum | lobe" in html
    index = json.loads((out / "images" / "ibl_index.json").read_text())
    assert all((out / "images" / i["image"]).is_file() for i in index if i["image"])
