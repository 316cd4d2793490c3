"""The FLIP maps ``compare --out`` writes: the maps the metrics averaged, checked against flip-evaluator itself.

``{technique}_flip.exr`` (radiance techniques, ``flip_mean``) must equal, on the scored pixels, a full-image
HDR-FLIP that this test runs itself on the two EXRs the metric read (``radiance_reference.exr`` and
``{technique}_raster.exr``: the metric's inputs as written, float32 both), and its finite pixels' mean must be
``flip_mean``; ``flip_mirror_O{k}.exr`` (reflections) the same with ``{reference,raster}_mirror_O{k}.exr``.
``edge_flip_L{i}.exr`` (shadow maps, ``edge_flip``) is taken on crops around the edge band of the
light's unshadowed radiance times V*_ss and times V, which ``compare --out`` does not write: the file's mean must be
``edge_flip`` and its pixels the band (receivers within 2 px of a reference boundary, found here with scipy from
the visibility EXRs), and :func:`texval.compare.shadow.edge_flip`'s map must equal flip-evaluator's full-image map
on synthetic images.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

TEXVAL = [sys.executable, "-m", "texval"]


def run_compare(out, scene):
    p = subprocess.run([*TEXVAL, "compare", scene, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads((out / "result.json").read_text())


@pytest.fixture(scope="module")
def specular(tmp_path_factory):
    out = tmp_path_factory.mktemp("flip") / "st"
    return out, run_compare(out, "specular_tiles")


@pytest.fixture(scope="module")
def spot(tmp_path_factory):
    out = tmp_path_factory.mktemp("flip") / "sc"
    return out, run_compare(out, "spot_cube")


def full_flip(ref, test, exposure=None):
    """flip-evaluator's HDR map of two linear images, called directly (FLIP's own exposure range, or ``exposure``)."""
    import flip_evaluator

    params = {} if exposure is None else {"startExposure": exposure["start"], "stopExposure": exposure["stop"]}
    err, _, _ = flip_evaluator.evaluate(np.ascontiguousarray(np.clip(ref, 0, None), np.float32),
                                        np.ascontiguousarray(np.clip(test, 0, None), np.float32), "HDR",
                                        inputsRGB=False, applyMagma=False, parameters=params)
    return np.asarray(err, np.float64).reshape(ref.shape[:2])


@pytest.fixture(scope="module")
def mirror(tmp_path_factory):
    out = tmp_path_factory.mktemp("flip") / "rr"
    return out, run_compare(out, "reflect_room")


def check_image_flip(out, e, flip_file, ref_file, test_file):
    """``flip_file`` is flip-evaluator's map of the two written EXRs on the entry's pixels; its mean is ``flip_mean``."""
    from texval.kit.images import read_exr

    assert e["flip_exposure"]["rule"] == "flip"  # FLIP chooses its own range: the direct call below does the same
    f, attrs = read_exr(out / flip_file)
    assert f.shape[2] == 1 and "flip_mean" in attrs["image"]
    f = f[..., 0]
    ref = read_exr(out / ref_file)[0][..., :3]
    ras = read_exr(out / test_file)[0][..., :3]
    want = full_flip(ref, ras)
    scored = np.isfinite(f)
    assert scored.sum() == e["pixels"] > 1000
    assert np.abs(f[scored] - want[scored]).max() < 1e-6
    assert float(np.mean(f[scored], dtype=np.float64)) == pytest.approx(e["flip_mean"], rel=1e-6)
    assert want[scored].std() > 1e-3  # not a flat map: a transposed or shifted one differs


def test_radiance_flip_map_is_flip_of_the_written_images_and_averages_to_flip_mean(specular):
    out, result = specular
    e = next(x for x in result["images"] if x["technique"] == "specular_map")
    check_image_flip(out, e, "specular_map_flip.exr", "radiance_reference.exr", "specular_map_raster.exr")


def test_mirror_flip_map_is_flip_of_the_written_images_and_averages_to_flip_mean(mirror):
    out, result = mirror
    (e,) = [x for x in result["reflectors"] if x["status"] == "ok"]
    k = e["object"]
    check_image_flip(out, e, f"flip_mirror_O{k}.exr", f"reference_mirror_O{k}.exr", f"raster_mirror_O{k}.exr")
    assert f"tv-mirror-O{k}" in (out / "report.html").read_text()


def test_edge_flip_map_is_the_edge_band_and_averages_to_edge_flip(spot):
    from scipy import ndimage

    from texval.kit.images import read_exr

    out, result = spot
    e = result["lights"][0]
    assert e["edge_flip"] is not None and e["edge_flip"] > 0
    f = read_exr(out / "edge_flip_L0.exr")[0][..., 0]
    band = np.isfinite(f)
    assert band.sum() == e["edge_pixels"]
    assert float(np.mean(f[band], dtype=np.float64)) == pytest.approx(e["edge_flip"], rel=1e-6)
    assert np.all((f[band] >= 0) & (f[band] <= 1))
    # the band, independently: receivers within 2 px (Euclidean, pixel centres) of a lit receiver with a shadowed
    # receiver as a 4-neighbour
    vs = read_exr(out / "reference_visibility_L0.exr")[0][..., 0]
    rec = np.load(out / "pixels_L0.npz")["receivers"].astype(bool)
    lit, dark = np.pad(rec & (vs >= 0.5), 1), np.pad(rec & (vs < 0.5), 1)
    near = dark[:-2, 1:-1] | dark[2:, 1:-1] | dark[1:-1, :-2] | dark[1:-1, 2:]
    edge = lit[1:-1, 1:-1] & near
    dist = ndimage.distance_transform_edt(~edge)
    assert np.array_equal(band, rec & (dist <= 2.0))


def test_edge_flip_keeps_flip_evaluators_full_map_on_the_band():
    """edge_flip's map (crops around the band) equals flip-evaluator on the whole images, on the band."""
    from texval.compare.images import flip_exposure
    from texval.compare.shadow import edge_flip

    rng = np.random.default_rng(3)
    h, w = 96, 160
    rad = 0.2 + rng.random((h, w, 3)) * 2.0
    yy, xx = np.mgrid[:h, :w]
    vref = (xx + 0.3 * yy < 80).astype(np.float64)
    v = (xx + 0.3 * yy < 83).astype(np.float64)
    rec = np.ones((h, w), bool)
    maps: dict = {}
    mean = edge_flip(rad * vref[..., None], rad * v[..., None], mask=rec, v_ref=vref > 0.5, maps=maps)
    f = maps["flip"]
    band = np.isfinite(f)
    assert 100 < band.sum() < h * w // 4
    want = full_flip(rad * vref[..., None], rad * v[..., None], flip_exposure(rad * vref[..., None]))
    assert np.abs(f[band] - want[band]).max() < 1e-6
    assert f[band].mean() == pytest.approx(mean, rel=1e-12)


def test_no_map_where_the_metric_is_null(specular):
    """specular_tiles' light has no shadow edge on its receivers (edge_flip 0, FLIP not run): no edge map, and the
    viewer says why."""
    out, result = specular
    e = result["lights"][0]
    assert e["edge_flip"] == 0.0 and e["edge_pixels"] == 0
    assert not (out / "edge_flip_L0.exr").exists()
    html = (out / "report.html").read_text()
    assert "No edge FLIP map: the edge band is empty" in html
    man = json.loads((out / ".texval-manifest.json").read_text())["files"]
    assert "specular_map_flip.exr" in man and "edge_flip_L0.exr" not in man
