"""The reports' image viewer in real Chromium (Playwright with the system Chromium), opened from disk.

The expectations come from the files ``texval compare --out`` writes, read here with OpenImageIO and PIL (the
visibility EXRs, the 8-bit overlay PNG), never from the page's own data: an acne pixel is one that is lit in
``reference_visibility_L0.exr``, shadowed in ``raster_visibility_L0.exr`` and red in ``overlay_L0.png``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys

from pathlib import Path

import numpy as np
import pytest

TEXVAL = [sys.executable, "-m", "texval"]


@pytest.fixture(scope="module")
def browser():
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("chromium not installed (setup.sh installs the Debian package)")
    # the thread's one sync Playwright, shared with the three.js and Babylon.js sessions that other tests keep open
    # (a second sync_playwright() in the thread raises)
    from texval.rasterized.threejs.session import acquire_playwright, release_playwright

    pw = acquire_playwright()
    try:
        b = pw.chromium.launch(executable_path=chromium, headless=True)
        yield b
        b.close()
    finally:
        release_playwright(pw)


@pytest.fixture(scope="module")
def compare_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("viewer") / "sc"
    # --reference-supersample 0: the edge metrics are not what these tests read; it saves the sub-pixel reference
    p = subprocess.run([*TEXVAL, "compare", "spot_cube", "--reference-supersample", "0", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return out


def open_page(browser, path):
    """A page on ``path`` with every console error and page error collected in ``page.errors``."""
    page = browser.new_page(viewport={"width": 1400, "height": 1000}, device_scale_factor=1)
    page.errors = []
    page.on("console", lambda m: page.errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: page.errors.append(f"page error: {e}"))
    page.goto(path.resolve().as_uri())
    page.wait_for_function("document.body.dataset.viewersReady !== undefined || !document.querySelector('.tv-viewer')",
                           timeout=20000)
    return page


def images_ok(page) -> tuple[int, int]:
    return tuple(page.evaluate("(() => { const a = Array.from(document.images);"
                               " return [a.filter(i => i.complete && i.naturalWidth > 0).length, a.length]; })()"))


def canvas_rgba(page, sel="#tv-shadow-L0 canvas.tv-canvas") -> np.ndarray:
    """The canvas' pixels (its backing store, PNG through ``toDataURL``: lossless)."""
    import base64
    import io

    from PIL import Image

    url = page.evaluate(f"document.querySelector({sel!r}).toDataURL('image/png')")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGBA"))


def known_acne(out):
    """An acne pixel (i, j) from the result files, and the arrays: V*, V (EXR) and the overlay (PNG)."""
    from PIL import Image

    from texval.kit.images import read_exr

    vs = read_exr(out / "reference_visibility_L0.exr")[0][..., 0]
    v = read_exr(out / "raster_visibility_L0.exr")[0][..., 0]
    ov = np.asarray(Image.open(out / "overlay_L0.png").convert("RGB"))
    red = (ov[..., 0] == 255) & (ov[..., 1] == 0) & (ov[..., 2] == 0)
    cand = np.argwhere(red & (vs == 1.0) & (v < 0.5))
    assert len(cand) > 0, "spot_cube at the default bias has acne (acne_rate > 0)"
    j, i = cand[len(cand) // 2]
    return int(i), int(j), vs, v


def point_at(page, i, j):
    """Move the mouse onto the centre of image pixel (i, j) at the whole-image zoom (the image centred, fitted)."""
    box = page.locator("#tv-shadow-L0 canvas.tv-canvas").bounding_box()
    w, h = page.evaluate("(() => { const c = document.querySelector('#tv-shadow-L0 canvas.tv-canvas'); return [c.width, c.height]; })()")
    z = min(w / 512, h / 512)
    ox, oy = round(w / 2 - 256 * z), round(h / 2 - 256 * z)
    # Chromium's mouse events carry whole CSS pixels: the whole pixel nearest the centre (z > 1: inside the pixel)
    page.mouse.move(round(box["x"] + ox + (i + 0.5) * z), round(box["y"] + oy + (j + 0.5) * z))


def srgb8(x):
    """The sRGB encoding of linear values in [0, 1], 8 bits (IEC 61966-2-1)."""
    x = np.clip(np.asarray(x, np.float64), 0, 1)
    return np.round(255 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)).astype(int)


def assert_blocks_of_32(canvas, image, i, j, background=32):
    """``canvas`` (H, W) grey shows ``image`` at 32 screen pixels per image pixel, pixel (i, j) in the block at the
    centre: the block's corner is searched, then every canvas pixel must be the sRGB of its image pixel."""
    h, w = canvas.shape
    ih, iw = image.shape
    grey = srgb8(image)

    def predicted(s, n, along, centre):  # image index of each screen position, the block at `centre` starting at s
        return centre + np.floor((np.arange(n) - s) / 32).astype(int)

    def best(n, centre, line, pick):
        scores = []
        for s in range(n // 2 - 31, n // 2 + 1):
            k = predicted(s, n, None, centre)
            inside = (k >= 0) & (k < (iw if pick == "x" else ih))
            want = np.full(n, background)
            want[inside] = grey[j, k[inside]] if pick == "x" else grey[k[inside], i]
            scores.append(((want == line).sum(), s))
        return max(scores)

    (_, sx), (_, sy) = best(w, i, canvas[h // 2], "x"), best(h, j, canvas[:, w // 2], "y")
    cols, rows = predicted(sx, w, None, i), predicted(sy, h, None, j)
    want = np.full((h, w), background)
    ok = ((cols >= 0) & (cols < iw))[None, :] & ((rows >= 0) & (rows < ih))[:, None]
    want[ok] = grey[np.clip(rows, 0, ih - 1)[:, None], np.clip(cols, 0, iw - 1)[None, :]][ok]
    assert np.array_equal(canvas, want), f"{(canvas != want).sum()} of {canvas.size} screen pixels differ"
    assert len(np.unique(grey[np.clip(rows, 0, ih - 1)][:, np.clip(cols, 0, iw - 1)])) > 1  # not a flat patch


def readout(page) -> dict:
    rows = page.evaluate("Array.from(document.querySelectorAll('#tv-shadow-L0 .tv-readout tr'))"
                         ".map(r => [r.cells[0].innerText, r.cells[1].innerText])")
    return dict(rows)


def test_compare_report_viewer_reads_out_the_acne_pixel_flips_and_zooms(browser, compare_dir):
    page = open_page(browser, compare_dir / "report.html")
    try:
        assert page.evaluate("document.body.dataset.viewersReady") == "1"
        ok, n = images_ok(page)
        assert n >= 3 and ok == n  # the static figures are there too
        i, j, vs, v = known_acne(compare_dir)
        page.locator("#tv-shadow-L0").scroll_into_view_if_needed()
        point_at(page, i, j)
        r = readout(page)
        assert r["pixel (i, j)"] == f"({i}, {j})"
        assert r["class"].startswith("acne")
        assert r["V* (reference visibility)"] == "1" and float(r["V (test visibility)"]) == pytest.approx(float(v[j, i]), abs=1e-3)
        assert float(r["error V - V*"]) == pytest.approx(float(v[j, i] - vs[j, i]), abs=1e-3)
        assert r["receiver"] == "yes"
        from texval.kit.images import read_exr

        rgb = read_exr(compare_dir / "reference_shaded.exr")[0][j, i]
        shown = [float(x) for x in r["reference, linear RGB W/(m² sr)"].split(", ")]
        assert shown == pytest.approx([float(x) for x in rgb], rel=2e-3, abs=1e-6)  # half floats, printed to 4 digits
        # the distance the page prints is scipy's exact transform of the reference boundary, derived here from V*:
        # a lit receiver with a shadowed receiver as a 4-neighbour
        from scipy import ndimage

        rec = np.load(compare_dir / "pixels_L0.npz")["receivers"].astype(bool)
        dark = np.pad(rec & (vs < 0.5), 1)
        near = dark[:-2, 1:-1] | dark[2:, 1:-1] | dark[1:-1, :-2] | dark[1:-1, 2:]
        dist = ndimage.distance_transform_edt(~(rec & (vs >= 0.5) & near))[j, i]
        assert float(r["class"].split(", ")[1].split(" px")[0]) == pytest.approx(float(dist), rel=1e-3)

        # flip: choose V* then V, Space goes back to V*: the canvas changes and comes back
        page.keyboard.press("4")
        a = canvas_rgba(page)
        page.keyboard.press("5")
        b = canvas_rgba(page)
        assert (a != b).any(axis=2).sum() > 100
        page.keyboard.press(" ")
        assert page.locator("#tv-shadow-L0").get_attribute("data-image") == "4"
        assert np.array_equal(canvas_rgba(page), a)

        # zoom to 32x on an acne pixel (the next-acne key centres it) and show V: the canvas is V read from the
        # EXR, each image pixel a 32 x 32 block of screen pixels (nearest neighbour), at the right place
        page.keyboard.press("a")
        i, j = map(int, readout(page)["pixel (i, j)"].strip("()").split(", "))
        page.keyboard.press("5")
        page.keyboard.press("Escape")  # unpinned: no frame drawn around the pixel
        page.locator("#tv-shadow-L0 select.tv-zoom").select_option("32")
        assert page.locator("#tv-shadow-L0").get_attribute("data-zoom") == "32"
        c = canvas_rgba(page)[..., 0].astype(int)
        assert_blocks_of_32(c, v, i, j)
        assert page.errors == []
    finally:
        page.close()


def test_next_acne_key_steps_through_the_acne_pixels(browser, compare_dir):
    page = open_page(browser, compare_dir / "report.html")
    try:
        from texval.kit.images import read_exr

        vs = read_exr(compare_dir / "reference_visibility_L0.exr")[0][..., 0]
        v = read_exr(compare_dir / "raster_visibility_L0.exr")[0][..., 0]
        page.locator("#tv-shadow-L0").hover()
        seen = set()
        for _ in range(3):
            page.keyboard.press("a")
            r = readout(page)
            i, j = map(int, r["pixel (i, j)"].strip("()").split(", "))
            assert r["class"].startswith("acne") and vs[j, i] == 1.0 and v[j, i] < 0.5
            seen.add((i, j))
        assert len(seen) == 3
        page.keyboard.press("l")
        r = readout(page)
        i, j = map(int, r["pixel (i, j)"].strip("()").split(", "))
        assert r["class"].startswith("leak") and vs[j, i] == 0.0 and v[j, i] >= 0.5
        assert page.errors == []
    finally:
        page.close()


def test_half_float_blocks_round_trip():
    from texval.reports.viewer import decode, encode

    x = np.array([[0.0, 1.0, -2.5, np.nan], [1e-5, 7e4, -7e4, 0.333]], np.float32)
    y = decode(encode(x, "f2"), "f2", x.shape)
    assert y.dtype == np.float16
    assert np.isnan(y[0, 3]) and y[1, 1] == 65504 and y[1, 2] == -65504  # beyond the half range: clamped, not inf
    assert np.allclose(y[~np.isnan(x)][[0, 1, 2, 3, 6]], x[~np.isnan(x)][[0, 1, 2, 3, 6]], rtol=1e-3)
    m = (np.arange(12).reshape(3, 4) % 3).astype(np.int16) - 1
    assert np.array_equal(decode(encode(m, "i2"), "i2", m.shape), m)


# -- the sweep page: a click on a plot point or a table row opens that map's images ---------------------------------

SWEEP_BIASES = (0.005, 0.05)


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("viewer") / "sw"
    p = subprocess.run([*TEXVAL, "sweep", "spot_cube", "--out", str(out), "--quiet", "--resolution", "512",
                        "--bias", ",".join(map(str, SWEEP_BIASES))], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return out


def test_sweep_report_click_on_a_plot_point_opens_its_overlay(browser, sweep_dir):
    import base64
    import json

    index = json.loads((sweep_dir / "images" / "index.json").read_text())
    (low,) = [e["file"] for e in index if e["kind"] == "overlay" and e["bias"] == SWEEP_BIASES[0]]
    page = open_page(browser, sweep_dir / "report.html")
    try:
        ok, n = images_ok(page)
        assert n > 5 and ok == n
        plot = page.locator("img.tv-plot").first  # the acne rate against bias
        plot.scroll_into_view_if_needed()
        pts = [p for p in json.loads(plot.get_attribute("data-points")) if float(p["bias"]) == SWEEP_BIASES[0]]
        assert len(pts) == 1
        box = plot.bounding_box()
        x, y = box["x"] + pts[0]["x"] * box["width"], box["y"] + pts[0]["y"] * box["height"]
        # the place is on the plotted curve: R=512's colour (tab10 blue) within 3 px of it in the picture
        from PIL import Image
        import io

        shot = np.asarray(Image.open(io.BytesIO(page.screenshot(clip={"x": x - 3, "y": y - 3, "width": 7, "height": 7}))).convert("RGB"), int)
        assert (np.abs(shot - [0x1F, 0x77, 0xB4]).sum(axis=2) < 60).any()
        page.mouse.click(x, y)
        hit = page.locator(".tv-unit figure.tv-hit")
        assert hit.count() == 1
        assert hit.locator("small").inner_text() == low
        src = hit.locator("img").get_attribute("src")
        assert base64.b64decode(src.split(",", 1)[1]) == (sweep_dir / "images" / low).read_bytes()
        # every point of every plot (rates and speed) opens the overlay at its bias
        plots = page.locator("img.tv-plot").all()
        assert len(plots) == 4
        for plot in plots:
            for p in json.loads(plot.get_attribute("data-points")):
                plot.scroll_into_view_if_needed()
                box = plot.bounding_box()  # the panel a click opens scrolls the page
                page.mouse.click(box["x"] + p["x"] * box["width"], box["y"] + p["y"] * box["height"])
                want = {e["file"] for e in index if e["kind"] == "overlay" and e["bias"] == float(p["bias"])}
                panel = plot.locator("xpath=ancestor::div[contains(@class, 'plots')]/following-sibling::div[1]")
                got = set(panel.locator("figure.tv-hit small").all_inner_texts())
                assert got and got <= want, (p, got, want)
        # a row of the best-settings table opens the best bias's overlay
        page.locator("tr.tv-unit-row").first.click()
        best = json.loads((sweep_dir / "summary.json").read_text())["entries"][0]["best"]["bias"]
        want = [e["file"] for e in index if e["kind"] == "overlay" and e["bias"] == best]
        hits = page.locator("table.tv-units + div.tv-unit figure.tv-hit small").all_inner_texts()
        assert hits and set(hits) <= set(want), (hits, want)  # the best bias may also be the "too much" one
        assert page.locator("table.tv-units + div.tv-unit figure").count() == 3  # the map's three overlays, once each
        assert page.errors == []
    finally:
        page.close()


def test_sweep_overlay_opens_in_the_float_viewer_with_the_kept_overlays_classes(browser, sweep_dir):
    """A click on a bias's point opens, under the overlays, the float viewer of that bias's overlay
    (``viewer/KEY.js``, the index entry's ``viewer``): its overlay image at 1x is the kept PNG's classes pixel for
    pixel (red acne, blue leak), and the readout of a red pixel says acne, V* 1, V 0, of a blue one leak, V* 0, V 1."""
    import base64
    import io
    import json

    from PIL import Image

    index = json.loads((sweep_dir / "images" / "index.json").read_text())
    page = open_page(browser, sweep_dir / "report.html")
    try:
        seen = set()
        for bias in SWEEP_BIASES:
            entries = {Path(e["viewer"]).stem: e for e in index if e["kind"] == "overlay" and e["bias"] == bias}
            assert entries  # one entry, or two where the best bias is also the "too much" one
            plot = page.locator("img.tv-plot").first
            plot.scroll_into_view_if_needed()
            (p,) = [p for p in json.loads(plot.get_attribute("data-points")) if float(p["bias"]) == bias]
            box = plot.bounding_box()
            page.mouse.click(box["x"] + p["x"] * box["width"], box["y"] + p["y"] * box["height"])
            page.wait_for_function(f"{json.dumps(list(entries))}.includes(document.body.dataset.unitViewer)", timeout=20000)
            key = page.evaluate("document.body.dataset.unitViewer")
            png = np.asarray(Image.open(sweep_dir / "images" / entries[key]["file"]).convert("RGB"), int)
            masks = {"acne": (png == [255, 0, 0]).all(axis=2), "leak": (png == [0, 63, 255]).all(axis=2)}  # overlay()'s 8 bits
            vid = f'.tv-unit .tv-viewer[data-unit="{key}"]'
            root = page.locator(vid)
            root.scroll_into_view_if_needed()
            labels = page.evaluate(f"Array.from(document.querySelectorAll({vid + ' .tv-bar button'!r})).map(b => b.innerText)")
            k = next(n + 1 for n, t in enumerate(labels) if t.endswith("overlay"))
            root.hover()
            page.keyboard.press(str(k))
            root.locator("select.tv-zoom").select_option("1")
            url = page.evaluate(f"document.querySelector({vid + ' canvas.tv-canvas'!r}).toDataURL('image/png')")
            c = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"), int)
            h, w = png.shape[:2]
            oy, ox = round(c.shape[0] / 2 - h / 2), round(c.shape[1] / 2 - w / 2)
            shown = c[max(oy, 0):oy + h, max(ox, 0):ox + w]
            crop = (slice(max(-oy, 0), max(-oy, 0) + shown.shape[0]), slice(max(-ox, 0), max(-ox, 0) + shown.shape[1]))
            assert np.array_equal((shown == [255, 0, 0]).all(axis=2), masks["acne"][crop])
            assert np.array_equal((shown == [0, 64, 255]).all(axis=2), masks["leak"][crop])  # the viewer's leak colour
            root.locator("select.tv-zoom").select_option("fit")
            for cls, vs, v in (("acne", "1", "0"), ("leak", "0", "1")):
                ys, xs = np.nonzero(masks[cls])
                if not len(ys):
                    continue
                seen.add(cls)
                j, i = int(ys[len(ys) // 2]), int(xs[len(xs) // 2])
                point_at_in(page, f"tv-unit-{key}", i, j, w, h)
                r = readout_of(page, f"tv-unit-{key}")
                assert r["pixel (i, j)"] == f"({i}, {j})"
                assert r["class"].startswith(cls) and r["V* (reference visibility)"] == vs and r["V (test visibility)"] == v
        assert seen == {"acne", "leak"}
        assert page.errors == []
    finally:
        page.close()


def test_one_bias_sweep_shows_one_overlay_and_a_table(sweep_dir, tmp_path):
    """A sweep of one bias value: one overlay per map (not three copies) and the rates as a table, not a plot."""
    import csv
    import json

    from texval.run.report import build_report

    d = tmp_path / "one"
    shutil.copytree(sweep_dir, d)
    with open(d / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    keep = [r for r in rows if float(r["bias"]) == SWEEP_BIASES[1]]
    with open(d / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(keep)
    index = json.loads((d / "images" / "index.json").read_text())
    for e in index:
        if e["kind"] == "overlay":
            e["bias"] = SWEEP_BIASES[1]  # what a one-bias sweep writes: low, best and high at the same bias
    (d / "images" / "index.json").write_text(json.dumps(index))
    (d / "summary.json").unlink()
    html = build_report(d).read_text()
    section = html[html.index("<h3>2. Error overlays"):html.index("<h3>3.")]
    assert section.count("<figure") == 1 and "the only bias swept" in section
    rates = html[html.index("<h3>1. Acne"):html.index("<h3>2.")]
    assert 'class="tv-plot"' not in rates and rates.count('class="tv-unit-row"') == 1
    boundary = html[html.index("<h3>3. Boundary"):html.index("<h3>4.")]
    assert "<table>" in boundary and "data:image/png" not in boundary
    # the full multi-value sweep keeps its plots and its three overlays
    full = (sweep_dir / "report.html").read_text()
    assert full[full.index("<h3>2. Error overlays"):full.index("<h3>3.")].count("<figure") == 3
    assert full[full.index("<h3>1. Acne"):full.index("<h3>2.")].count('class="tv-plot"') == 2


def test_compare_report_without_javascript_still_shows_every_image(browser, compare_dir):
    ctx = browser.new_context(java_script_enabled=False)
    try:
        page = ctx.new_page()
        page.goto((compare_dir / "report.html").resolve().as_uri())
        page.wait_for_load_state("load")
        ok, n = page.evaluate("[Array.from(document.images).filter(i => i.complete && i.naturalWidth > 0).length,"
                              " document.images.length]")  # Playwright's own evaluate runs with the page's scripts off
        assert n >= 3 and ok == n
        assert page.locator("table").count() >= 2
        assert "it needs JavaScript" in page.locator("#tv-shadow-L0").inner_text()
    finally:
        ctx.close()


def test_exr_viewer_on_degenerate_images(tmp_path):
    """An all-NaN reference still gives a viewer with finite scales (strict JSON); a missing EXR gives none."""
    import json
    import re

    from texval.kit.images import write_exr
    from texval.reports.viewer import exr_viewer

    write_exr(tmp_path / "a.exr", np.full((4, 5, 3), np.nan, np.float32))
    write_exr(tmp_path / "b.exr", np.zeros((4, 5, 3), np.float32))
    html = str(exr_viewer("tv-x", "t", [("a", tmp_path / "a.exr"), ("b", tmp_path / "b.exr")]))
    cfg = json.loads(re.search(r'<script type="application/json" id="tv-x-config">(.*?)</script>', html).group(1))
    assert cfg["exposure"] == 1.0 and cfg["images"][2]["range"] == 1.0 and (cfg["width"], cfg["height"]) == (5, 4)
    assert exr_viewer("tv-x", "t", [("a", tmp_path / "a.exr"), ("b", tmp_path / "gone.exr")]) == ""


# -- FLIP maps in the viewer, and the score report's viewer ---------------------------------------------------------

def point_at_in(page, vid, i, j, iw, ih, *, root=None):
    """:func:`point_at` for viewer ``vid`` (or the viewer the CSS selector ``root`` finds) showing an ``iw`` x ``ih``
    image at the whole-image zoom."""
    sel = f"{root or '#' + vid} canvas.tv-canvas"
    page.locator(sel).scroll_into_view_if_needed()
    box = page.locator(sel).bounding_box()
    w, h = page.evaluate(f"(() => {{ const c = document.querySelector({sel!r}); return [c.width, c.height]; }})()")
    z = min(w / iw, h / ih)
    ox, oy = round(w / 2 - iw / 2 * z), round(h / 2 - ih / 2 * z)
    page.mouse.move(round(box["x"] + ox + (i + 0.5) * z), round(box["y"] + oy + (j + 0.5) * z))


def readout_of(page, vid) -> dict:
    return dict(page.evaluate(f"Array.from(document.querySelectorAll('#{vid} .tv-readout tr'))"
                              ".map(r => [r.cells[0].innerText, r.cells[1].innerText])"))


def buttons(page, vid) -> list:
    return page.evaluate(f"Array.from(document.querySelectorAll('#{vid} .tv-bar button')).map(b => b.innerText)")


@pytest.fixture(scope="module")
def flip_dirs(tmp_path_factory):
    """``compare --out`` of specular_tiles (a radiance FLIP map) and of spot_cube with its sub-pixel reference (edge_flip)."""
    base = tmp_path_factory.mktemp("viewer")
    dirs = {}
    for scene in ("specular_tiles", "spot_cube"):
        dirs[scene] = base / scene
        p = subprocess.run([*TEXVAL, "compare", scene, "--out", str(dirs[scene])], capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr[-3000:]
    return dirs


@pytest.mark.parametrize("scene, vid, key, file", [("specular_tiles", "tv-specular_map", "4", "specular_map_flip.exr"),
                                                   ("spot_cube", "tv-shadow-L0", "7", "edge_flip_L0.exr")])
def test_flip_map_has_a_key_and_reads_out_the_written_map(browser, flip_dirs, scene, vid, key, file):
    """The FLIP map is the image of its key (the canvas changes from the image before it), and the readout prints
    the EXR's value at a scored pixel."""
    from texval.kit.images import read_exr

    out = flip_dirs[scene]
    f = read_exr(out / file)[0][..., 0]
    h, w = f.shape
    page = open_page(browser, out / "report.html")
    try:
        page.locator(f"#{vid}").scroll_into_view_if_needed()
        page.locator(f"#{vid}").hover()
        assert "FLIP" in buttons(page, vid)[int(key) - 1]
        page.keyboard.press(str(int(key) - 1))
        before = canvas_rgba(page, f"#{vid} canvas.tv-canvas")
        page.keyboard.press(key)
        assert page.locator(f"#{vid}").get_attribute("data-image") == key
        after = canvas_rgba(page, f"#{vid} canvas.tv-canvas")
        assert (before != after).any(axis=2).sum() > 100
        ys, xs = np.nonzero(np.isfinite(f) & (f > 0.05))
        j, i = int(ys[len(ys) // 2]), int(xs[len(xs) // 2])
        point_at_in(page, vid, i, j, w, h)
        r = readout_of(page, vid)
        assert r["pixel (i, j)"] == f"({i}, {j})"
        label = "edge FLIP" if vid.startswith("tv-shadow") else "FLIP"
        assert float(r[label]) == pytest.approx(float(f[j, i]), rel=2e-3)  # half floats, printed to 4 digits
        assert page.errors == []
    finally:
        page.close()


def test_viewer_says_why_there_is_no_flip_map(compare_dir):
    """compare_dir has no sub-pixel reference (--reference-supersample 0): edge_flip is null, no map is written
    and the viewer says why, with the result's reason."""
    import json

    e = json.loads((compare_dir / "result.json").read_text())["lights"][0]
    assert e["edge_flip"] is None and not (compare_dir / "edge_flip_L0.exr").exists()
    assert f"No edge FLIP map: {e['edge_flip_reason']}." in (compare_dir / "report.html").read_text()


def test_score_report_viewer_reads_out_an_injected_acne_pixel(browser, tmp_path):
    """``texval export`` then ``texval score`` of the exported scene with a V made here from the reference's V*
    (lit receivers far from the edges set to 0 in one block): the score report's viewer loads with no console error
    and reads out one of those pixels as acne with its V* and V."""
    from pathlib import Path

    from scipy import ndimage

    from texval.kit.images import write_exr
    from texval.reference import render_reference
    from texval.scenes import load_scene

    root = Path(__file__).resolve().parents[2]
    text = (root / "texval/scenes/library/spot_cube.toml").read_text()
    (tmp_path / "small.toml").write_text(text.replace("resolution = [512, 512]", "resolution = [160, 120]"))
    p = subprocess.run([*TEXVAL, "export", str(tmp_path / "small.toml"), str(tmp_path / "x")], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    glb = tmp_path / "x" / "scene.glb"
    ref = render_reference(load_scene(glb), shaded=False, supersample=0, depth_complexity=False)
    rl = ref.light(0)
    vs, rec = rl.visibility, rl.receivers
    lit = rec & (vs > 0.5)
    far = ndimage.distance_transform_edt(lit) > 6  # lit receivers more than 6 px from anything else
    ys, xs = np.nonzero(far)
    j0, i0 = int(ys[len(ys) // 2]), int(xs[len(xs) // 2])
    v = np.where(ref.object_id >= 0, vs, np.nan).astype(np.float32)
    v[j0 - 1:j0 + 2, i0 - 1:i0 + 2] = 0.0
    write_exr(tmp_path / "V0.exr", v)
    p = subprocess.run([*TEXVAL, "score", str(glb), "--visibility", f"0={tmp_path / 'V0.exr'}", "--out",
                        str(tmp_path / "s")], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    page = open_page(browser, tmp_path / "s" / "report.html")
    try:
        assert page.evaluate("document.body.dataset.viewersReady") == "1"
        page.locator("#tv-shadow-L0").scroll_into_view_if_needed()
        point_at_in(page, "tv-shadow-L0", i0, j0, 160, 120)
        r = readout_of(page, "tv-shadow-L0")
        assert r["pixel (i, j)"] == f"({i0}, {j0})"
        assert r["class"].startswith("acne") and r["receiver"] == "yes"
        assert r["V* (reference visibility)"] == "1" and r["V (test visibility)"] == "0"
        assert page.errors == []
    finally:
        page.close()


def test_pyrender_and_engine_overlays_of_the_sweep_have_their_float_viewer(tmp_path):
    """A backend's single frame (pyrender's fixed bias) gets the float viewer the moderngl overlays have: its index
    entry names ``viewer/KEY.js``, whose class image (read here with json and the documented encoding) marks acne
    and leak exactly where the kept 8-bit overlay PNG is red and blue, and whose V is darker than lit on acne and
    brighter than shadowed on leak (pyrender's V is a shading ratio, fractional)."""
    import json

    from PIL import Image

    from texval.reports.viewer import decode

    out = tmp_path / "sw"
    p = subprocess.run([*TEXVAL, "sweep", "spot_cube", "--out", str(out), "--quiet", "--backend", "moderngl,pyrender",
                        "--resolution", "512", "--bias", "0.005,0.05"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    index = json.loads((out / "images" / "index.json").read_text())
    (entry,) = [e for e in index if e["kind"] == "overlay" and e["backend"] == "pyrender"]
    assert entry.get("viewer"), entry
    text = (out / entry["viewer"]).read_text()
    doc = json.loads(text[text.index("] = ") + 4:].rstrip().rstrip(";"))
    arrays = {a["name"]: decode(a["b64"], a["dtype"], a["shape"]) for a in doc["arrays"]}
    png = np.asarray(Image.open(out / "images" / entry["file"]).convert("RGB"), int)
    acne, leak = (png == [255, 0, 0]).all(axis=2), (png == [0, 63, 255]).all(axis=2)
    assert acne.any() or leak.any()
    cls = arrays["class"]
    assert cls.shape == acne.shape
    from texval.techniques.shadow_map.viewer import ACNE, LEAK

    assert np.array_equal(cls == ACNE, acne) and np.array_equal(cls == LEAK, leak)
    v = arrays["v"].astype(np.float64)
    assert np.all((v >= 0) & (v <= 1)) and np.all(v[acne] < 1.0) and np.all(v[leak] > 0.0)
