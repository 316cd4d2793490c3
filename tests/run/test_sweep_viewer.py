"""The sweep page's float viewer of a unit, in real Chromium (Playwright with the system Chromium), opened from disk.

For a small sweep of each of reflection_map, area_shadow, light_map and ibl: a click on a plot point and on a table row opens
the unit the point or the row names, and its viewer shows that unit's float images. The expectations come from the
files the sweep writes, read here with OpenImageIO (the unit's EXRs) and json (``units/KEY.json``, the unit's CSV
row), never from the page's own data.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest

from test_viewer import browser, open_page, point_at_in, srgb8  # noqa: F401 (browser: the module's Chromium fixture)

TEXVAL = [sys.executable, "-m", "texval"]


def _library(name: str, size: int) -> str:
    """A library scene's text at ``size`` x ``size`` pixels, its textures named by absolute path."""
    lib = resources.files("texval.scenes").joinpath("library")
    text = lib.joinpath(f"{name}.toml").read_text().replace("resolution = [512, 512]", f"resolution = [{size}, {size}]")
    return text.replace('"textures/', f'"{lib.joinpath("textures")}/')


def _sweep(d, scene_file, *args):
    out = d / "sw"
    p = subprocess.run([*TEXVAL, "sweep", str(scene_file), "--out", str(out), "--quiet", *args],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return out


#: Per technique: the plot the test clicks (its alt text), the CSV columns of its x and y axes, and the readout
#: rows with the EXR each prints (``{key}`` the unit's key, ``{n}`` its mirror, light or receiver).
CASES = {
    "reflect": {"plot": "error vs cube resolution", "x": "cube_resolution", "y": "mae", "n": "mirror",
                "images": [("reference (Mitsuba mirror), linear RGB W/(m² sr)", "images/reflect_reference_O{n}.exr"),
                           ("raster ({method} map), linear RGB W/(m² sr)", "images/{key}_raster.exr")]},
    "area": {"plot": "speed against error", "x": "visibility_mae", "y": "technique_ms", "n": "light",
             "images": [("V* (reference)", "images/area_reference_L{n}.exr"), ("V ({filter})", "images/{key}_V.exr")]},
    "lightmap": {"plot": "mean absolute error", "x": "lightmap_resolution", "y": "mae", "n": "filter",
                 "images": [("reference (Mitsuba), linear RGB W/(m² sr)", "images/lightmap_reference.exr"),
                            ("light-mapped ({filter}), linear RGB W/(m² sr)", "images/{key}_test.exr")]},
    "ibl": {"plot": "radiance MAE vs ibl_samples", "x": "ibl_samples", "y": "radiance_mae", "n": "object",
            "images": [("reference (Mitsuba), linear RGB W/(m² sr)", "images/ibl_reference_O{n}.exr"),
                       ("split sum, linear RGB W/(m² sr)", "images/{key}_split.exr"),
                       ("lobe over the capture, linear RGB W/(m² sr)", "images/{key}_lobe.exr")]},
}


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """Small sweeps (a few units each, tiny images): reflection maps, an area light, light maps, image-based lighting."""
    from tests.techniques.ibl.test_ibl_technique import room

    base = tmp_path_factory.mktemp("sweepview")
    dirs = {}
    (base / "rf").mkdir()
    (base / "rf" / "reflect.toml").write_text(_library("reflect_room", 64))
    dirs["reflect"] = _sweep(base / "rf", base / "rf" / "reflect.toml", "--reflection", "cube,box", "--cube-resolution", "16,32")
    (base / "ar").mkdir()
    (base / "ar" / "area.toml").write_text(_library("area_soft", 64))
    dirs["area"] = _sweep(base / "ar", base / "ar" / "area.toml", "--filter", "none,accumulate", "--light-samples", "4",
                          "--resolution", "256", "--reference-samples", "16")
    (base / "lm").mkdir()
    (base / "lm" / "lm.toml").write_text(_library("lightmap_room", 48))
    dirs["lightmap"] = _sweep(base / "lm", base / "lm" / "lm.toml", "--bias", "0.02", "--resolution", "256", "--lightmap-resolution",
                              "4,8", "--reference-spp", "64")
    (base / "ib").mkdir()
    room(base / "ib")  # a glossy ball and a diffuse floor: r.toml
    dirs["ibl"] = _sweep(base / "ib", base / "ib" / "r.toml", "--cube-resolution", "16", "--ibl-samples", "4,8", "--reflection",
                         "cube", "--reference-spp", "64")
    return dirs


def unit_doc(out, key) -> dict:
    return json.loads((out / "units" / f"{key}.json").read_text())


def unit_exrs(out, case, key) -> list:
    """(readout label, image (H, W, C)) of each image of unit ``key``, read from its EXRs."""
    from texval.kit.images import read_exr

    u = unit_doc(out, key)["unit"]
    return [(label.format(**u), read_exr(out / path.format(key=key, n=u[case["n"]]))[0]) for label, path in case["images"]]


def viewer_sel(key: str) -> str:
    return f'.tv-unit .tv-viewer[data-unit="{key}"]'


def wait_opened(page, key):
    page.wait_for_function(f"document.body.dataset.unitOpened === {json.dumps(key)}", timeout=20000)


def move_to_pixel(page, key, i, j, iw, ih):
    """The mouse onto the centre of image pixel (i, j) of unit ``key``'s viewer at the whole-image zoom."""
    point_at_in(page, None, i, j, iw, ih, root=viewer_sel(key))


def readout(page, key) -> dict:
    sel = viewer_sel(key) + " .tv-readout tr"
    return dict(page.evaluate(f"Array.from(document.querySelectorAll({sel!r})).map(r => [r.cells[0].innerText, r.cells[1].innerText])"))


def assert_readout_is_the_exrs(page, out, case, key):
    """At the 6 pixels where the unit's test image differs most from its reference (of those where it is not 0:
    off the receiver both units' images are 0), and at a pixel in the middle of the image, the readout prints the
    EXRs' values (half floats, printed to 4 digits)."""
    exrs = unit_exrs(out, case, key)
    ref, test = exrs[0][1], exrs[1][1]
    h, w = ref.shape[:2]
    diff = np.nan_to_num(np.where((test != 0).any(axis=2), np.abs(test - ref).mean(axis=2), -1.0), nan=-1.0)
    top = np.argsort(diff, axis=None)[::-1][:6]
    assert diff.flat[top[0]] > 0, "the unit's test image differs from its reference somewhere"
    for i, j in [(int(k % w), int(k // w)) for k in top] + [(w // 2, h // 2)]:
        move_to_pixel(page, key, i, j, w, h)
        r = readout(page, key)
        assert r["pixel (i, j)"] == f"({i}, {j})"
        for label, img in exrs:
            shown = [float(x) for x in r[label].split(", ")]
            assert shown == pytest.approx([float(x) for x in img[j, i]], rel=2e-3, abs=1e-6), (label, i, j)


@pytest.mark.parametrize("technique", list(CASES))
def test_a_plot_point_and_a_table_row_open_their_units_float_images(browser, sweeps, technique):  # noqa: F811
    out, case = sweeps[technique], CASES[technique]
    page = open_page(browser, out / "report.html")
    try:
        plot = page.locator(f'img.tv-plot[alt="{case["plot"]}"]')
        assert plot.count() == 1, f"the {technique} section has its plot {case['plot']!r}, clickable"
        pts = json.loads(plot.get_attribute("data-points"))
        assert len(pts) >= 2 and all(len(p["units"].split()) == 1 for p in pts)
        # each point is placed where its unit's row puts it: the points' order along x and y is their rows' order
        rows = [unit_doc(out, p["units"])["row"] for p in pts]
        for a in range(len(pts)):
            for b in range(len(pts)):
                for axis, col, sign in (("x", case["x"], 1), ("y", case["y"], -1)):
                    if rows[a][col] < rows[b][col]:
                        assert sign * (pts[b][axis] - pts[a][axis]) > 0, (axis, rows[a][col], rows[b][col])
        p = pts[-1]
        key = p["units"]
        plot.scroll_into_view_if_needed()
        box = plot.bounding_box()
        x, y = box["x"] + p["x"] * box["width"], box["y"] + p["y"] * box["height"]
        from PIL import Image

        # the place is on a drawn marker or curve: a coloured pixel within 3 px (the axes and grid are grey)
        shot = np.asarray(Image.open(io.BytesIO(page.screenshot(clip={"x": x - 3, "y": y - 3, "width": 7, "height": 7}))).convert("RGB"), int)
        assert (shot.max(axis=2) - shot.min(axis=2) > 80).any()
        page.mouse.click(x, y)
        wait_opened(page, key)
        assert page.locator(".tv-unit .tv-viewer").count() == 1
        assert_readout_is_the_exrs(page, out, case, key)

        # a row of the table of every unit, another unit's: its viewer replaces the first
        others = [k for k in page.eval_on_selector_all("tr.tv-unit-row[data-units]", "rs => rs.map(r => r.dataset.units)")
                  if k != key and k.split("_")[0] == key.split("_")[0] and len(k.split()) == 1]
        assert others
        row = page.locator(f'tr.tv-unit-row[data-units="{others[-1]}"]').last
        row.scroll_into_view_if_needed()
        row.click()
        wait_opened(page, others[-1])
        assert_readout_is_the_exrs(page, out, case, others[-1])
        assert page.errors == []
    finally:
        page.close()


def test_the_area_viewer_shows_v_from_the_units_exr_pixel_for_pixel(browser, sweeps):  # noqa: F811
    """At 1x zoom the canvas of the opened area unit's V (key 2) is the sRGB of the unit's V EXR, pixel for pixel
    (within one 8-bit level: the page holds half floats)."""
    import base64

    from PIL import Image

    out = sweeps["area"]
    page = open_page(browser, out / "report.html")
    try:
        row = page.locator("tr.tv-unit-row[data-units]").first
        key = row.get_attribute("data-units")
        row.click()
        wait_opened(page, key)
        (_, vs), (_, v) = unit_exrs(out, CASES["area"], key)
        page.locator(viewer_sel(key)).hover()
        page.keyboard.press("2")
        page.locator(viewer_sel(key) + " select.tv-zoom").select_option("1")
        url = page.evaluate(f"document.querySelector({viewer_sel(key) + ' canvas.tv-canvas'!r}).toDataURL('image/png')")
        c = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"), int)[..., 0]
        h, w = v.shape[:2]
        oy, ox = round(c.shape[0] / 2 - h / 2), round(c.shape[1] / 2 - w / 2)
        shown, want = c[oy:oy + h, ox:ox + w], srgb8(v[..., 0])
        assert np.abs(shown - want).max() <= 1 and (shown != want).mean() < 0.05
        assert not np.array_equal(srgb8(vs[..., 0]), want)  # V is not V*: the test can tell the images apart
        assert page.errors == []
    finally:
        page.close()


def test_a_missing_unit_script_says_so_in_the_panel(browser, sweeps, tmp_path):  # noqa: F811
    """Without its viewer/KEY.js (a report copied without the folder) the panel says which file is missing."""
    import shutil

    d = tmp_path / "copy"
    shutil.copytree(sweeps["area"], d)
    row_key = json.loads((d / "images" / "area_index.json").read_text())[0]["key"]
    (d / "viewer" / f"{row_key}.js").unlink()
    page = open_page(browser, d / "report.html")
    try:
        page.locator(f'tr.tv-unit-row[data-units="{row_key}"]').first.click()
        page.wait_for_function("document.body.dataset.unitOpened === 'error'", timeout=20000)
        assert f"viewer/{row_key}.js" in page.locator(viewer_sel(row_key)).inner_text()
    finally:
        page.close()


def test_one_method_or_setting_swept_gives_tables_not_one_point_plots(tmp_path):
    """Sections that fit the sweep: one area method and one image-based lighting setting give no speed plot of one
    point (a note and the table, whose row still opens the unit)."""
    from tests.techniques.ibl.test_ibl_technique import room

    (tmp_path / "ar").mkdir()
    (tmp_path / "ar" / "a.toml").write_text(_library("area_soft", 32))
    a = _sweep(tmp_path / "ar", tmp_path / "ar" / "a.toml", "--filter", "none", "--resolution", "256", "--reference-samples", "4")
    html = (a / "report.html").read_text()
    section = html[html.index('id="area-shadows"'):]
    assert 'class="tv-plot' not in section and "One method swept" in section
    assert section.count('class="tv-unit-row"') == 1
    (tmp_path / "ib").mkdir()
    room(tmp_path / "ib")
    b = _sweep(tmp_path / "ib", tmp_path / "ib" / "r.toml", "--cube-resolution", "16", "--ibl-samples", "4", "--reflection", "cube",
               "--reference-spp", "64")
    html = (b / "report.html").read_text()
    section = html[html.index('id="ibl"'):]
    assert "One setting swept" in section and 'alt="speed against error"' not in section
    assert "One receiver roughness at this setting" in section  # the diffuse floor has no roughness: one value
    assert 'alt="parts vs roughness"' not in section


@pytest.mark.parametrize("technique", ["reflect", "lightmap"])
def test_a_units_viewer_holds_the_flip_map_its_flip_mean_averaged(sweeps, technique):
    """The unit's viewer data (``viewer/KEY.js``, read here with json and the documented encoding) shows a FLIP image,
    whose scored pixels average to the unit row's ``flip_mean`` (the crop holds every scored pixel), in [0, 1]."""
    from texval.reports.viewer import decode

    out = sweeps[technique]
    keys = sorted(p.stem for p in (out / "viewer").glob(f"{technique}_*.js"))
    assert keys
    for key in keys:
        text = (out / "viewer" / f"{key}.js").read_text()
        doc = json.loads(text[text.index("] = ") + 4:].rstrip().rstrip(";"))
        labels = {im["label"]: im["data"] for im in doc["config"]["images"]}
        assert "FLIP" in labels, (key, sorted(labels))
        arr = {a["name"]: decode(a["b64"], a["dtype"], a["shape"]) for a in doc["arrays"]}[labels["FLIP"]].astype(np.float64)
        row = unit_doc(out, key)["row"]
        scored = arr[np.isfinite(arr)]
        assert scored.size and 0.0 <= scored.min() and scored.max() <= 1.0
        assert scored.mean() == pytest.approx(row["flip_mean"], rel=2e-3, abs=1e-4), key
