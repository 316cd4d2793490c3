"""``texval score`` and ``texval export`` through the command line.

The expectations are independent of the code under test: the reference's own
V* scores exactly nothing; injected errors are counted against sets computed
here with plain numpy and scipy (boundary pixels, the 2 px band), not with
:mod:`texval.compare.shadow`; ``compare``'s own raster V written to a file
scores the numbers ``compare`` reported; ``view.json``'s matrices put
Mitsuba's primary hits on the pixel centres. Scenes are small copies of
``spot_cube`` (160 x 120, not square: a transposed image is refused).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from texval.cli import main

ROOT = Path(__file__).resolve().parents[2]
W, H = 160, 120

#: The shadow keys ``score`` and ``compare`` must agree on exactly (the others need texval's own shadow map:
#: texel_world, aliasing_m_p95, depth_pass_ms, and edge_flip, which reads the raster's unshadowed radiance).
SHARED_KEYS = ("receiver_pixels", "acne_rate", "leak_rate", "boundary_error_px", "boundary_pixels", "edge_pixels",
               "edge_mae", "acne_mean", "light_bleeding_mean", "light_bleeding_rate", "light_bleeding_pixels",
               "light_bleeding_by_casters")


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """``one``: spot_cube at 160 x 120; ``two``: the same with a directional light added (light 1)."""
    d = tmp_path_factory.mktemp("scenes")
    text = (ROOT / "texval/scenes/library/spot_cube.toml").read_text()
    assert "resolution = [512, 512]" in text
    one = text.replace("resolution = [512, 512]", f"resolution = [{W}, {H}]")
    two = one.replace("[materials.grey]", '[[lights]]\ntype = "directional"\ndirection = [0.6, -1.0, -0.3]\n'
                                          'irradiance = [1.0, 1.0, 1.0]\n\n[materials.grey]')
    (d / "one.toml").write_text(one)
    (d / "two.toml").write_text(two)
    return {"one": str(d / "one.toml"), "two": str(d / "two.toml")}


def cli(capsys, *args):
    """(exit code, stdout, stderr) of ``texval ARGS`` in this process."""
    capsys.readouterr()
    rc = main([str(a) for a in args])
    c = capsys.readouterr()
    return rc, c.out, c.err


def one_line_error(rc, err, *names):
    assert rc == 2, err
    lines = [l for l in err.splitlines() if l.startswith("texval: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in names:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def reference(scenes):
    """The pixel-centre reference of ``one`` (V*, receivers): what the expectations are computed from."""
    from texval.reference import render_reference
    from texval.scenes import load_scene

    return render_reference(load_scene(scenes["one"]), shaded=False, supersample=0, depth_complexity=False)


def far_from_edges(vref, rec, margin=2.0):
    """Receiver pixels more than ``margin`` px from the lit side of a shadow edge, computed here (contract's words):
    boundary pixels are lit receivers with a 4-neighbour shadowed receiver; distances are Euclidean."""
    from scipy.ndimage import distance_transform_edt

    lit, dark = rec & vref, rec & ~vref
    pad = np.pad(dark, 1)
    near_dark = pad[:-2, 1:-1] | pad[2:, 1:-1] | pad[1:-1, :-2] | pad[1:-1, 2:]
    boundary = lit & near_dark
    assert boundary.sum() > 20
    return rec & (distance_transform_edt(~boundary) > margin)


def write_v(path, v):
    from texval.kit.images import write_exr

    write_exr(path, np.asarray(v, np.float32))
    return path


def write_png16(path, q):
    import OpenImageIO as oiio

    q = np.ascontiguousarray(q.astype(np.uint16)[..., None])  # (H, W, 1): OpenImageIO misreads a 2-D array
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), oiio.ImageSpec(q.shape[1], q.shape[0], 1, oiio.UINT16))
    assert out.write_image(q)
    out.close()
    return path


def test_reference_visibility_scores_zero(scenes, reference, tmp_path, capsys):
    """The reference's own V* (NaN on the background, as an engine that sees nothing there writes) scores 0 on every
    error key; the result is compare's shape with backend external and the file's digests."""
    import hashlib

    rl = reference.light(0)
    v = np.where(reference.object_id >= 0, rl.visibility, np.nan)
    f = write_v(tmp_path / "Vstar.exr", v)
    rc, out, err = cli(capsys, "score", scenes["one"], "--visibility", f"0={f}", "--json", "--out", tmp_path / "o")
    assert rc == 0, err
    res = json.loads(out)
    assert res["format"] == 1 and res["backend"] == "external" and res["scene"] == "spot_cube"
    e = res["lights"][0]
    assert e["status"] == "ok" and e["receiver_pixels"] == int(rl.receivers.sum()) > 1000
    for k in ("acne_rate", "leak_rate", "boundary_error_px", "acne_mean", "light_bleeding_rate", "light_bleeding_mean"):
        assert e[k] == 0, (k, e[k])
    assert e["texel_world"] is None and e["depth_pass_ms"] is None and e["visibility_file"] == "Vstar.exr"
    (rec,) = res["inputs"]
    assert rec["option"] == "--visibility" and rec["key"] == 0 and rec["file"] == "Vstar.exr"
    data = f.read_bytes()
    assert rec["sha256"] == hashlib.sha256(data).hexdigest() and rec["blake2b"] == hashlib.blake2b(data).hexdigest()
    assert rec["bytes"] == len(data)
    o = tmp_path / "o"
    assert json.loads((o / "result.json").read_text()) == res
    for name in ("reference_shaded.exr", "reference_visibility_L0.exr", "raster_visibility_L0.exr", "overlay_L0.png", "report.html"):
        assert (o / name).stat().st_size > 0, name
    html = (o / "report.html").read_text()
    assert "<h1>texval score: spot_cube (external)</h1>" in html and "Vstar.exr" in html


def test_injected_false_shadows_and_leaks_are_counted_exactly(scenes, reference, tmp_path, capsys):
    """k false shadows (V = 0 on lit receivers away from edges), m leaks (V = 1 on shadowed receivers away from
    edges) and j NaN on shadowed receivers (no surface seen: lit, so leaks too), with garbage off the receivers:
    acne_rate = k / lit-far, leak_rate = (m + j) / shadowed, boundary error 0. The same V as a 16-bit PNG, and
    the PNG's stated encoding (q / 65535, no sRGB curve) at the 0.5 threshold."""
    rl = reference.light(0)
    vref, rec = rl.visibility > 0.5, rl.receivers
    far = far_from_edges(vref, rec)
    rng = np.random.default_rng(12)
    lit_far, dark_far = np.argwhere(far & vref), np.argwhere(far & ~vref)
    assert len(lit_far) > 500 and len(dark_far) > 100
    k, m, j = 37, 11, 5
    pick_lit = lit_far[rng.choice(len(lit_far), k + 8, replace=False)]
    pick_dark = dark_far[rng.choice(len(dark_far), m + j, replace=False)]
    v = vref.astype(np.float32)
    v[~rec] = rng.uniform(0, 1, (~rec).sum())  # off the receivers: never scored
    v[tuple(pick_lit[:k].T)] = 0.0
    v[tuple(pick_dark[:m].T)] = 1.0
    v[tuple(pick_dark[m:].T)] = np.nan
    exp_acne, exp_leak = k / int((far & vref).sum()), (m + j) / int((rec & ~vref).sum())
    exp_bleed = (m + j) / int((far & ~vref).sum())

    f = write_v(tmp_path / "V.exr", v)
    rc, out, err = cli(capsys, "score", scenes["one"], "--visibility", f"0={f}", "--json")
    assert rc == 0, err
    e = json.loads(out)["lights"][0]
    print(f"injected k={k} m={m} j={j}: acne {e['acne_rate']} (expected {exp_acne}), leak {e['leak_rate']} (expected {exp_leak})")
    assert e["acne_rate"] == pytest.approx(exp_acne, rel=1e-12) and e["leak_rate"] == pytest.approx(exp_leak, rel=1e-12)
    assert e["boundary_error_px"] == 0 and e["light_bleeding_rate"] == pytest.approx(exp_bleed, rel=1e-12)
    assert e["acne_mean"] == pytest.approx(exp_acne, rel=1e-12)  # V = 0: each counts 1 - V = 1

    # 16-bit PNG: q / 65535; eight more lit pixels at q = 32767 (< 0.5: acne) and 32768 (>= 0.5: lit) alternately
    q = np.where(np.isnan(v), 65535, np.round(np.nan_to_num(v) * 65535)).astype(np.uint16)  # PNG has no NaN: 1 = lit
    q[tuple(pick_dark[m:].T)] = 65535
    extra = pick_lit[k:]
    q[tuple(extra[0::2].T)] = 32767
    q[tuple(extra[1::2].T)] = 32768
    p = write_png16(tmp_path / "V.png", q)
    rc, out, err = cli(capsys, "score", scenes["one"], "--visibility", f"0={p}", "--json")
    assert rc == 0, err
    e = json.loads(out)["lights"][0]
    assert e["acne_rate"] == pytest.approx((k + 4) / int((far & vref).sum()), rel=1e-12)
    assert e["leak_rate"] == pytest.approx(exp_leak, rel=1e-12)


#: 16-bit codes at both ends of the scale and around its middle: the ends tell q / 65535 from the wrong scales
#: that agree with it at mid-scale (q / 65536, (q >> 8) / 255, q / 65536 rounded), the middle the 0.5 threshold.
PNG16_CODES = np.array([0, 1, 2, 255, 256, 257, 32767, 32768, 65280, 65534, 65535], np.uint16)


@pytest.mark.parametrize("kind", ["scalar", "rgb"])
def test_png16_codes_decode_to_q_over_65535_at_both_ends(tmp_path, kind):
    """Every code of :data:`PNG16_CODES` reads back as q / 65535 (float64 here): 65535 is exactly 1, 0 exactly 0,
    1 is 1/65535 (1/65536 and q >> 8 give 0.99998, 1.5e-5 and 0 at the ends)."""
    import OpenImageIO as oiio

    from texval.kit.images import read_input_image

    q = np.resize(PNG16_CODES, (H, W))
    c = 1 if kind == "scalar" else 3
    qq = np.ascontiguousarray(np.repeat(q[..., None], c, axis=2))
    path = tmp_path / f"codes_{kind}.png"
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), oiio.ImageSpec(W, H, c, oiio.UINT16))
    assert out.write_image(qq)
    out.close()
    v = read_input_image(path, "option --visibility: 0=codes.png", size=(W, H), kind=kind)
    v0 = v if kind == "scalar" else v[..., 1]
    assert v.dtype == np.float32
    ones, zeros = q == 65535, q == 0
    assert (v0[ones] == 1.0).all() and (v0[zeros] == 0.0).all()
    # float32 of q / 65535: one rounding (2^-24 relative); the wrong scales are off by 1.5e-5 relative or more
    np.testing.assert_allclose(v0, q / 65535.0, rtol=2**-23, atol=0)
    assert v0[q == 1].max() == pytest.approx(1 / 65535, rel=2**-23)


def test_png16_ends_through_score(scenes, reference, tmp_path, capsys):
    """A V of 16-bit codes 65535 on the lit receivers and 1 in the shadows: acne_mean is exactly 0 (every lit pixel
    is V = 1, not 65535/65536), and light_bleeding_mean, the mean V over the shadows away from edges, is 1/65535
    (not 1/65536, nor 0 as with q >> 8); with 0 in the shadows it is exactly 0."""
    rl = reference.light(0)
    vref, rec = rl.visibility > 0.5, rl.receivers
    for dark_code, expected in ((1, 1 / 65535), (0, 0.0), (65534 // 2, (65534 // 2) / 65535)):
        q = np.where(vref, 65535, dark_code).astype(np.uint16)
        p = write_png16(tmp_path / f"V{dark_code}.png", q)
        rc, out, err = cli(capsys, "score", scenes["one"], "--visibility", f"0={p}", "--json")
        assert rc == 0, err
        e = json.loads(out)["lights"][0]
        assert e["acne_mean"] == 0.0 and e["acne_rate"] == 0.0 and e["leak_rate"] == 0.0
        assert e["light_bleeding_pixels"] > 100
        assert e["light_bleeding_mean"] == pytest.approx(expected, rel=1e-9, abs=0), dark_code
        assert e["light_bleeding_rate"] == 0.0  # 32767 / 65535 < 0.5


def test_score_equals_compare(scenes, reference, tmp_path, capsys):
    """compare's raster V, as compare --out writes it (raster_visibility_L{i}.exr, as another engine would), scored
    for both lights of ``two`` gives compare's numbers exactly; a bias where both acne and leaks are non-zero.
    The file holds V as scored: 1 where nothing was rasterized (the background of the view)."""
    from texval.kit.images import read_exr

    rc, out, err = cli(capsys, "compare", scenes["two"], "--resolution", "512", "--bias", "0.005", "--json", "--out", tmp_path / "c")
    assert rc == 0, err
    comp = json.loads(out)
    c = tmp_path / "c"
    v0, _ = read_exr(c / "raster_visibility_L0.exr")
    background = reference.object_id < 0  # the same camera as ``one``
    assert background.sum() > 1000 and np.all(v0[..., 0][background] == 1.0)
    rc, out, err = cli(capsys, "score", scenes["two"], "--visibility", f"1={c / 'raster_visibility_L1.exr'}",
                       "--visibility", f"0={c / 'raster_visibility_L0.exr'}", "--shaded", c / "raster_shaded.exr",
                       "--json", "--out", tmp_path / "s")
    assert rc == 0, err
    sc = json.loads(out)
    assert [e["index"] for e in sc["lights"]] == [0, 1] == [e["index"] for e in comp["lights"]]
    for a, b in zip(comp["lights"], sc["lights"]):
        print(f"light {a['index']}: compare acne {a['acne_rate']} leak {a['leak_rate']} boundary {a['boundary_error_px']}; "
              f"score acne {b['acne_rate']} leak {b['leak_rate']} boundary {b['boundary_error_px']}")
        assert a["acne_rate"] > 0 and a["leak_rate"] > 0  # the equality below is not 0 == 0
        for k in SHARED_KEYS:
            assert a[k] == b[k], (a["index"], k, a[k], b[k])
    assert [x["option"] for x in sc["inputs"]] == ["--visibility", "--visibility", "--shaded"]
    assert (tmp_path / "s" / "raster_shaded.png").is_file() and "raster (external), shaded" in (tmp_path / "s" / "report.html").read_text()


def test_score_bad_inputs_exit_2_naming_the_file_or_option(scenes, tmp_path, capsys):
    """Each bad input: exit 2, one line naming the option and the file (or value), before the reference renders."""
    good = np.ones((H, W), np.float32)
    write_v(tmp_path / "ok.exr", good)
    write_v(tmp_path / "size.exr", np.ones((W, H), np.float32))  # transposed
    write_v(tmp_path / "two_ch.exr", np.ones((H, W, 2), np.float32))
    rgb = np.ones((H, W, 3), np.float32)
    rgb[5, 7, 1] = 0.0
    write_v(tmp_path / "rgb_unequal.exr", rgb)
    write_v(tmp_path / "range.exr", np.full((H, W), 1.5, np.float32))
    write_v(tmp_path / "inf.exr", np.where(np.arange(W) == 3, np.inf, 1.0).astype(np.float32)[None].repeat(H, 0))
    from texval.kit.images import write_png

    write_png(tmp_path / "eight.png", np.full((H, W), 255, np.uint8))
    (tmp_path / "V.tif").write_bytes(b"x")
    cases = [
        (["--visibility", f"0={tmp_path / 'size.exr'}"], ["--visibility", "size.exr", "120 x 160", "160 x 120"]),
        (["--visibility", f"0={tmp_path / 'two_ch.exr'}"], ["--visibility", "two_ch.exr", "2 channel"]),
        (["--visibility", f"0={tmp_path / 'rgb_unequal.exr'}"], ["--visibility", "rgb_unequal.exr", "differ"]),
        (["--visibility", f"0={tmp_path / 'missing.exr'}"], ["--visibility", "missing.exr", "no such file"]),
        (["--visibility", f"0:{tmp_path / 'ok.exr'}"], ["--visibility", "not I=FILE"]),
        (["--visibility", f"a={tmp_path / 'ok.exr'}"], ["--visibility", "'a' is not an integer"]),
        (["--visibility", f"3={tmp_path / 'ok.exr'}"], ["--visibility", "3=", "out of range"]),
        (["--visibility", f"0={tmp_path / 'ok.exr'}", "--visibility", f"0={tmp_path / 'ok.exr'}"], ["--visibility", "already"]),
        (["--visibility", f"0={tmp_path / 'range.exr'}"], ["--visibility", "range.exr", "outside [0, 1]"]),
        (["--visibility", f"0={tmp_path / 'inf.exr'}"], ["--visibility", "inf.exr", "infinite"]),
        (["--visibility", f"0={tmp_path / 'eight.png'}"], ["--visibility", "eight.png", "uint8 PNG", "16-bit"]),
        (["--visibility", f"0={tmp_path / 'V.tif'}"], ["--visibility", "V.tif", "neither"]),
        (["--visibility", f"0={tmp_path / 'ok.exr'}", "--shaded", tmp_path / "ok.exr"], ["--shaded", "ok.exr", "1 channel"]),
        (["--shaded", tmp_path / "ok.exr"], ["--visibility", "at least one"]),
    ]
    for args, names in cases:
        rc, out, err = cli(capsys, "score", scenes["one"], *args)
        line = one_line_error(rc, err, *names)
        assert "reference:" not in err, line  # refused before the reference rendered
        print(line)
    assert len(cases) >= 10


def test_export_cli_writes_what_an_engine_needs(scenes, reference, tmp_path, capsys):
    """texval export SCENE DIR: scene.glb, view.json whose matrices put Mitsuba's primary hits on the pixel centres
    of the 160 x 120 view, README.txt with the score convention; the glb exported again (a glTF scene with
    --view-resolution) gives the same matrices; a DIR that is a file is one line, exit 2."""
    rc, out, err = cli(capsys, "export", scenes["one"], tmp_path / "x")
    assert rc == 0, err
    x = tmp_path / "x"
    assert sorted(p.name for p in x.iterdir()) == ["README.txt", "scene.glb", "view.json"]
    view = json.loads((x / "view.json").read_text())
    assert view["resolution"] == [W, H]
    V, P = np.array(view["view_matrix"]), np.array(view["projection_matrix"])
    assert V.shape == P.shape == (4, 4)
    valid = reference.object_id >= 0
    jj, ii = np.nonzero(valid)
    pts = np.concatenate([reference.position[valid], np.ones((valid.sum(), 1))], axis=1)
    clip = pts @ (P @ V).T
    ndc = clip[:, :3] / clip[:, 3:]
    px, py = (ndc[:, 0] + 1) / 2 * W, (1 - ndc[:, 1]) / 2 * H
    from tests.tolerances import EXPORT_PIXEL_CENTRE_TOL_PX

    assert np.hypot(px - (ii + 0.5), py - (jj + 0.5)).max() < EXPORT_PIXEL_CENTRE_TOL_PX
    text = (x / "README.txt").read_text()
    assert f"{W} x {H}" in text and "NaN" in text and "q / 65535" in text and "--visibility 0=V0.exr" in text
    rc, out, err = cli(capsys, "export", x / "scene.glb", tmp_path / "y", "--camera", "0", "--view-resolution", "320,240")
    assert rc == 0, err
    again = json.loads((tmp_path / "y" / "view.json").read_text())
    assert again["resolution"] == [W, H]  # the glb's extras.resolution wins over --view-resolution
    np.testing.assert_allclose(again["view_matrix"], view["view_matrix"], atol=1e-12)
    np.testing.assert_allclose(again["projection_matrix"], view["projection_matrix"], atol=1e-12)
    (tmp_path / "file").write_text("")
    one_line_error(*cli(capsys, "export", scenes["one"], tmp_path / "file")[::2], "DIR")
    one_line_error(*cli(capsys, "export", x / "scene.glb", tmp_path / "z", "--camera", "nope")[::2], "scene.glb", "nope")
