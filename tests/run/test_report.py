"""The HTML artifact report of a sweep (texval.reports.html / plots).

A synthetic sweep directory is generated in tmp_path: sweep.csv with 2
resolutions x 8 biases for one moderngl spot light plus pyrender rows whose
bias is ``fixed``, a summary.json with one disagreeing prediction, tiny PNGs
made with Pillow and images/index.json.
"""

from __future__ import annotations

import base64
import csv
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from texval.errors import TexvalError
from texval.run.report import build_report
from texval.reports.plots import pareto_front

COLUMNS = [
    "scene", "backend", "light", "light_type", "resolution", "bias", "slope_bias", "normal_offset", "filter",
    "depth_format", "acne_rate", "leak_rate", "boundary_error_px", "texel_world", "raster_ms", "aliasing_m_p95",
    "receiver_pixels",
]
RESOLUTIONS = (256, 512)
BIASES = [float(b) for b in np.logspace(-5, -1, 8)]
FORMULA = "b_crit = texel_world * tan(theta) / 2 (receiver slope theta)"
PLOTS_PER_SECTION = (
    "acne rate against bias",
    "leak rate against bias",
    "boundary error against resolution",
    "raster time against acne + leak rate",
    "raster time against boundary error",
)


def _png(path: Path, colour, size=(24, 16)) -> None:
    from PIL import Image

    a = np.zeros((size[1], size[0], 3), np.uint8)
    a[:] = colour
    a[::4, ::4] = (255, 255, 255)
    Image.fromarray(a).save(path, format="PNG")


def _critical(res: int) -> float:
    return 4e-3 * 256 / res


def make_sweep(d: Path, *, summary=True, images=True, index=True) -> dict:
    """Write a synthetic sweep into d; returns what was written."""
    d.mkdir(parents=True, exist_ok=True)
    rows = []
    for res in RESOLUTIONS:
        crit = _critical(res)
        for b in BIASES:
            acne = 0.4 * max(0.0, 1 - b / crit) ** 2 if b < crit else 0.0
            leak = min(0.5, 0.8 * b) if b > 10 * crit else 1e-4 * b / crit
            rows.append(
                {"scene": "spot_cube", "backend": "moderngl", "light": 0, "light_type": "spot", "resolution": res,
                 "bias": repr(b), "slope_bias": 0.0, "normal_offset": 0.0, "filter": "none", "depth_format": "d32f",
                 "acne_rate": acne, "leak_rate": leak, "boundary_error_px": 20.0 / res + 30 * b,
                 "texel_world": 1.7 / res, "raster_ms": 1.0 + res / 256 + (0.1 if b > 1e-3 else 0.0),
                 "aliasing_m_p95": 2.5 * 256 / res, "receiver_pixels": 190811}
            )
    for res in RESOLUTIONS:
        rows.append(
            {"scene": "spot_cube", "backend": "pyrender", "light": 0, "light_type": "spot", "resolution": res,
             "bias": "fixed", "slope_bias": 0.0, "normal_offset": 0.0, "filter": "none", "depth_format": "d24",
             "acne_rate": 0.02, "leak_rate": 0.003, "boundary_error_px": 0.9, "texel_world": 1.7 / res,
             "raster_ms": 3.0, "aliasing_m_p95": 2.5 * 256 / res, "receiver_pixels": 190811}
        )
    with open(d / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)

    entries = []
    for res in RESOLUTIONS:
        crit = min(b for b in BIASES if b >= _critical(res))
        pred = crit / (3.2 if res == 512 else 1.3)
        entries.append(
            {"backend": "moderngl", "light": 0, "light_type": "spot", "resolution": res, "slope_bias": 0.0,
             "normal_offset": 0.0, "filter": "none", "depth_format": "d32f", "critical_bias": crit,
             "predicted_critical_bias": pred, "prediction_ratio": crit / pred, "prediction_agrees": res != 512,
             "best": {"bias": crit, "acne_rate": 0.0, "leak_rate": 1e-4, "boundary_error_px": 20.0 / res + 30 * crit,
                      "raster_ms": 1.0 + res / 256}}
        )
        entries.append(
            {"backend": "pyrender", "light": 0, "light_type": "spot", "resolution": res, "slope_bias": 0.0,
             "normal_offset": 0.0, "filter": "none", "depth_format": "d24", "critical_bias": None,
             "predicted_critical_bias": pred, "prediction_ratio": None, "prediction_agrees": None,
             "best": {"bias": "fixed", "acne_rate": 0.02, "leak_rate": 0.003, "boundary_error_px": 0.9,
                      "raster_ms": 3.0}}
        )
    if summary:
        (d / "summary.json").write_text(
            json.dumps({"format": 1, "scene": "spot_cube", "entries": entries, "prediction_formula": FORMULA})
        )

    idx = []
    if images:
        img = d / "images"
        img.mkdir(exist_ok=True)
        for res in RESOLUTIONS:
            for which, col, b in (("low", (200, 30, 30), 1e-5), ("best", (90, 90, 90), _critical(res)),
                                  ("high", (30, 60, 220), 1e-1)):
                name = f"overlay_moderngl_L0_R{res}_{which}.png"
                _png(img / name, col)
                idx.append({"file": name, "kind": "overlay", "backend": "moderngl", "light": 0, "resolution": res,
                            "which": which, "bias": b, "caption": f"{which} bias overlay"})
            name = f"aliasing_moderngl_L0_R{res}.png"
            _png(img / name, (250, 200, 40))
            idx.append({"file": name, "kind": "aliasing", "backend": "moderngl", "light": 0, "resolution": res,
                        "caption": "Lloyd m(x)"})
        name = "prediction_moderngl_L0_R512.png"
        _png(img / name, (120, 0, 160))
        idx.append({"file": name, "kind": "prediction", "backend": "moderngl", "light": 0, "resolution": 512,
                    "caption": "measured > predicted"})
        if index:
            (img / "index.json").write_text(json.dumps(idx))
    return {"rows": rows, "entries": entries, "index": idx}


def _imgs(text: str) -> list[tuple[str, str]]:
    """(src, alt) of every <img> tag."""
    out = []
    for tag in re.findall(r"<img\b[^>]*>", text):
        src = re.search(r'\bsrc="([^"]*)"', tag)
        alt = re.search(r'\balt="([^"]*)"', tag)
        out.append((src.group(1) if src else "", alt.group(1) if alt else ""))
    return out


def _assert_self_contained(text: str) -> None:
    low = text.lower()
    for bad in ('src="http', "src='http", 'href="http', "file:", "<link", "url(", "@import", "<iframe"):
        assert bad not in low, bad
    for src, _ in _imgs(text):
        assert src.startswith("data:image/png;base64,"), src[:60]


def test_report_has_every_plot_and_image_embedded(tmp_path):
    made = make_sweep(tmp_path / "sw")
    out = build_report(tmp_path / "sw")
    assert out == tmp_path / "sw" / "report.html"
    assert out.is_file()
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".report")] == []  # no temp file left
    text = out.read_text(encoding="utf-8")
    _assert_self_contained(text)

    imgs = _imgs(text)
    # every image decodes as a PNG
    for src, alt in imgs:
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == b"\x89PNG\r\n\x1a\n", alt
    # five plots per backend and light
    alts = [a for _, a in imgs]
    for backend in ("moderngl", "pyrender"):
        for p in PLOTS_PER_SECTION:
            assert f"{p}, light 0 (spot), {backend}" in alts, (p, backend)
    # every index entry embedded, with its exact bytes
    srcs = {s for s, _ in imgs}
    for e in made["index"]:
        data = (tmp_path / "sw" / "images" / e["file"]).read_bytes()
        assert "data:image/png;base64," + base64.b64encode(data).decode() in srcs, e["file"]
    assert len(imgs) == 2 * len(PLOTS_PER_SECTION) + len(made["index"])

    # header, settings line, tables
    assert "spot_cube" in text
    assert "bias: 8 values 1e-05 .. 0.1 m, log-spaced; fixed" in text
    assert "resolution: 256, 512 texels" in text
    assert "fixed" in text and "pyrender" in text
    # overlay captions give the bias
    assert "R=512, too much bias: bias = 0.1 m" in text
    assert "acne" in text and "leaks" in text
    # the prediction warning names light, resolution and ratio; its image is inside the warning
    assert 'class="warn"' in text
    assert "Prediction disagrees</strong> for moderngl light 0, R=512, filter none, d32f" in text
    assert "ratio <strong>3.2</strong>" in text
    warn = text[text.index("Prediction disagrees</strong> for moderngl"):]
    warn = warn[: warn.index("</div></div>")]
    assert "where they disagree" in warn and "prediction_moderngl_L0_R512.png" in warn
    assert FORMULA in text
    # the load-time image check script
    assert "naturalWidth" in text and "dataset.imagesOk" in text


def test_report_without_optional_files_notes_them(tmp_path):
    d = tmp_path / "sw"
    make_sweep(d, summary=False, images=False)
    text = build_report(d).read_text(encoding="utf-8")
    _assert_self_contained(text)
    assert "summary.json is missing" in text
    assert "images/ is missing" in text
    assert 'class="warn"' not in text
    # critical bias derived from sweep.csv still appears in the best-settings table
    crit = min(b for b in BIASES if b >= _critical(256))
    assert f"{crit:.3g} m" in text


def test_report_missing_index_and_missing_image(tmp_path):
    d = tmp_path / "sw"
    made = make_sweep(d, index=False)
    text = build_report(d).read_text(encoding="utf-8")
    assert "images/index.json is missing" in text
    # placed from file names: all images still there
    assert len(_imgs(text)) == 2 * len(PLOTS_PER_SECTION) + len(made["index"])

    idx = made["index"] + [{"file": "overlay_moderngl_L0_R256_gone.png", "kind": "overlay", "backend": "moderngl",
                            "light": 0, "resolution": 256, "which": "best", "bias": 1e-3, "caption": "x"},
                           {"file": "../sweep.csv", "kind": "aliasing", "backend": "moderngl", "light": 0,
                            "resolution": 256, "caption": "escape"}]
    (d / "images" / "index.json").write_text(json.dumps(idx))
    text = build_report(d).read_text(encoding="utf-8")
    assert "overlay_moderngl_L0_R256_gone.png listed in index.json is missing" in text
    assert "not a file name in images/" in text
    _assert_self_contained(text)


def test_missing_sweep_csv_raises_naming_dir(tmp_path):
    d = tmp_path / "empty_sweep"
    d.mkdir()
    with pytest.raises(TexvalError, match="no sweep.csv") as ei:
        build_report(d)
    assert str(d) in str(ei.value)
    assert not (d / "report.html").exists()


def test_bad_csv_header_raises(tmp_path):
    (tmp_path / "sweep.csv").write_text("scene,backend\nx,moderngl\n")
    with pytest.raises(TexvalError, match="missing column"):
        build_report(tmp_path)


def test_pareto_front_known_set():
    times = [1.0, 2.0, 3.0, 1.5, 2.5, 4.0, 1.0, 3.0, float("nan"), 0.5]
    errors = [0.5, 0.3, 0.1, 0.6, 0.3, 0.1, 0.5, 0.05, 0.0, 0.9]
    # 9: fastest; 0 (dup 6 dropped); 1 beats 4 (same error, faster); 7 beats 2 and 5; 3 dominated by 0; 8 NaN
    assert pareto_front(times, errors) == [9, 0, 1, 7]
    assert pareto_front([], []) == []
    assert pareto_front([1.0], [None]) == []
    assert pareto_front([3, 2, 1], [1, 2, 3]) == [2, 1, 0]  # all on the front, ordered by time
    with pytest.raises(ValueError):
        pareto_front([1.0], [])


def _brute_front(times, errors):
    idx = []
    for i, (t, e) in enumerate(zip(times, errors)):
        dominated = any(
            (t2 <= t and e2 <= e and (t2 < t or e2 < e)) or (t2 == t and e2 == e and j < i)
            for j, (t2, e2) in enumerate(zip(times, errors))
            if j != i
        )
        if not dominated:
            idx.append(i)
    return sorted(idx, key=lambda i: (times[i], errors[i]))


def test_pareto_front_matches_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 40))
        t = [float(x) for x in rng.integers(0, 8, n)]
        e = [float(x) for x in rng.integers(0, 8, n)]
        assert pareto_front(t, e) == _brute_front(t, e)


def test_report_in_headless_chromium(tmp_path):
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("chromium not installed")
    d = tmp_path / "sw"
    make_sweep(d)
    report = build_report(d)
    n_img = len(_imgs(report.read_text(encoding="utf-8")))
    base = [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
            "--no-first-run", "--hide-scrollbars", f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=5000"]
    url = report.resolve().as_uri()
    p = subprocess.run([*base, "--dump-dom", url], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr[-2000:]
    assert f'data-images-ok="{n_img}/{n_img}"' in p.stdout, (n_img, re.findall(r"data-images-ok=\"[^\"]*\"", p.stdout))
    assert f"[images {n_img}/{n_img}]" in p.stdout

    shot = tmp_path / "shot.png"
    p = subprocess.run([*base, f"--screenshot={shot}", "--window-size=1400,3000", url],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr[-2000:]
    assert shot.is_file()
    from PIL import Image

    a = np.asarray(Image.open(shot).convert("L"), np.float64)
    assert a.shape == (3000, 1400)
    assert a.std() > 10, a.std()
    assert math.isfinite(a.mean()) and a.mean() > 100  # a white page with content, not a black frame


def _legend_outside(fig) -> bool:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    ax = fig.axes[0]
    leg = ax.get_legend()
    return leg is not None and leg.get_window_extent().x0 >= ax.get_window_extent().x1


def test_rate_plot_shows_bias_zero_with_the_legend_outside():
    """Bias 0 (a plain map) is drawn at the left edge of a symlog axis, not dropped; the legend is right of the axes."""
    from texval.reports.plots import rate_vs_bias_figure

    curves = [{"label": "R=256", "color": "C0", "bias": [0.0, 1e-3, 1e-2, 0.1], "rate": [0.5, 0.3, 0.01, 0.0]},
              {"label": "R=2048", "color": "C1", "bias": [0.0, 1e-3, 1e-2, 0.1], "rate": [0.5, 0.02, 0.0, 0.0]}]
    fig = rate_vs_bias_figure("acne", "acne rate", curves, markers=[{"color": "C0", "critical": 0.1, "predicted": 0.05}],
                              threshold=1e-3)
    ax = fig.axes[0]
    assert ax.get_xscale() == "symlog"
    for line, c in zip(ax.get_lines(), curves):
        assert list(line.get_xdata()) == c["bias"]  # every point, bias 0 included
    lo, hi = ax.get_xlim()
    assert lo < 0.0 and hi >= 0.1
    assert _legend_outside(fig)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:2] == ["R=256", "R=2048"] and max(len(t) for t in labels) <= 20
    # without bias 0 the axis stays logarithmic
    pos = [{**c, "bias": c["bias"][1:], "rate": c["rate"][1:]} for c in curves]
    assert rate_vs_bias_figure("acne", "acne rate", pos).axes[0].get_xscale() == "log"


def _png_pixels(png: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.int16)


@pytest.mark.parametrize("ys", [[0.052, 0.024, 0.032, 0.034], [0.5, 0.2, 0.3, 0.4], [1.2e5, 3.3e4, 5e4, 9e4]])
def test_the_y_label_lies_inside_the_plot(ys):
    """The y axis's label is drawn whole inside the PNG, also where wide tick labels (a log axis within one decade,
    whose minor ticks read 5x10^-2) leave the fixed margin too narrow: its pixels are those that change when the
    label is emptied, and they lie off the left column; the clickable points move with the margin."""
    from texval.reports.plots import figure_png, line_figure, point_positions

    def fig(label):
        return line_figure("radiance MAE against ibl_samples", "GGX samples (log2)", label,
                           [("a", [4, 8], ys[:2], "C0"), ("b", [4, 8], ys[2:], "C1")], logx=True, logy=True)

    with_label, without = _png_pixels(figure_png(fig("MAE (linear radiance)"))), _png_pixels(figure_png(fig("")))
    assert with_label.shape == without.shape
    cols = np.nonzero((np.abs(with_label - without).max(axis=2) > 40).any(axis=0))[0]
    assert cols.size >= 5, "the label is drawn"
    assert cols.min() >= 2, f"the label reaches the left edge: column {cols.min()}"
    # a point's place, read before the PNG is drawn, is on its drawn marker: a coloured pixel near it (the axes and
    # the grid are grey)
    f = fig("MAE (linear radiance)")
    where = point_positions(f, [4, 8], ys[:2])
    img = _png_pixels(figure_png(f))
    h, w = img.shape[:2]
    for x, y in where:
        px, py = round(x * w), round(y * h)
        patch = img[py - 3: py + 4, px - 3: px + 4]
        assert (patch.max(axis=2) - patch.min(axis=2) > 80).any(), (px, py)


def test_boundary_plot_legend_outside():
    from texval.reports.plots import boundary_vs_resolution_figure

    fig = boundary_vs_resolution_figure("b", [{"label": "best bias", "color": "C0", "resolution": [256, 512, 1024],
                                                "error": [0.7, 0.4, 0.2]}])
    assert _legend_outside(fig)


def test_banners_name_filter_and_resolution(tmp_path):
    """Every prediction banner and overlay caption says which map (resolution and filter) it concerns."""
    d = tmp_path / "sw"
    made = make_sweep(d)
    text = build_report(d).read_text(encoding="utf-8")
    assert "R=256, filter none, d32f: the prediction agrees within a factor 2" in text
    assert "R=512, filter none, d32f" in text[text.index("Prediction disagrees"):]
    # pyrender's entries have no measured critical bias: the note names the map
    assert "R=256, filter none: prediction not checked" in text
    # overlay captions name the map too, with and without setting keys in the index
    idx = [{**e, "filter": "pcf3", "slope_bias": 0.0, "normal_offset": 0.0, "depth_format": "d24"}
           if e["kind"] == "overlay" else e for e in made["index"]]
    (d / "images" / "index.json").write_text(json.dumps(idx))
    text = build_report(d).read_text(encoding="utf-8")
    assert "R=512, filter pcf3, too much bias: bias = 0.1 m" in text


def test_error_map_colour_bar_keeps_the_map_and_shows_the_scale():
    from matplotlib import colormaps

    from texval.kit.images import RADIANCE_ERROR_LABEL, with_colorbar

    heat = np.zeros((40, 768, 3), np.uint8)
    heat[:, :, 1] = 77
    out = with_colorbar(heat, 0.25, RADIANCE_ERROR_LABEL, columns=(512, 768))
    assert out.shape[1] == 768 and out.shape[0] > 40
    assert np.array_equal(out[:40], heat)  # the map's pixels are untouched
    strip = out[40:]
    assert (strip[:, :512] == 255).all()  # white under the other tiles
    # the bar runs through magma from its low end to its high end, left to right
    lut = (np.asarray(colormaps["magma"](np.linspace(0, 1, 256)))[:, :3] * 255).astype(int)
    rows = strip[:, 512:].astype(int)
    colourful = np.array([(np.abs(r - 255).sum(-1) > 60).sum() for r in rows])
    bar_rows = np.flatnonzero(colourful >= 0.9 * colourful.max())  # the bar, its frame lines included
    row = rows[bar_rows[len(bar_rows) // 2]]
    px = row[np.abs(row - 255).sum(-1) > 60][2:-2]  # without the frame's left and right edges
    idx = np.abs(px[:, None, :] - lut[None]).sum(-1).argmin(1)
    assert idx[0] < 15 and idx[-1] > 240, (idx[0], idx[-1])
    assert np.all(np.diff(idx) >= -2)  # non-decreasing, up to rounding


HOSTILE = "<b>&\"'"
#: HOSTILE as the templates' autoescape writes it: the text must appear so, never raw.
HOSTILE_ESCAPED = "&lt;b&gt;&amp;&#34;&#39;"


def _hostile_result() -> dict:
    light = {"index": 0, "type": "spot", "status": "ok", "receiver_pixels": 100, "texel_world": 0.01, "acne_rate": 0.0,
             "leak_rate": 0.01, "boundary_error_px": 0.5}
    area = {"index": 1, "type": "rect", "status": "ok", "filter": HOSTILE, "visibility_mae": 0.01, "penumbra_pixels": 3,
            "penumbra_width_error_px": 0.2, "penumbra_width_signed_error_px": 0.1, "significant_share": 0.0,
            "acne_rate": 0.0, "leak_rate": 0.0, "reference_noise": 0.001, "timing_ms": {"technique": 1.0}}
    unsupported = {"index": 2, "type": "point", "status": "unsupported", "reason": HOSTILE}
    return {"format": 1, "scene": HOSTILE, "backend": HOSTILE, "settings": {"filter": HOSTILE, "resolution": 256},
            "lights": [light, area, unsupported], "timing_ms": {}, "versions": {"texval": HOSTILE}}


def _assert_escaped(text: str, at_least: int) -> None:
    body = text.split("<body>", 1)[1]
    assert HOSTILE not in text
    assert "&\"'" not in body and "<b>&lt;" not in body.replace("<li><b>&lt;", "")
    assert body.count(HOSTILE_ESCAPED) >= at_least


def test_html_metacharacters_are_escaped_in_every_report(tmp_path):
    """A scene, backend, filter and reason spelled with HTML metacharacters reach both pages as text."""
    from texval.run.report import compare_report

    c = tmp_path / "compare"
    c.mkdir()
    text = compare_report(c, _hostile_result()).read_text()
    # the heading, the title, the settings line's JSON (quotes escaped), the area filter (table, caption), the reason
    _assert_escaped(text, at_least=5)
    assert f"<title>texval compare: {HOSTILE_ESCAPED}</title>" in text
    assert f"unsupported: {HOSTILE_ESCAPED}" in text

    s = tmp_path / "sweep"
    made = make_sweep(s, images=False)
    rows = [{**r, "backend": HOSTILE if r["backend"] == "pyrender" else r["backend"], "scene": HOSTILE}
            for r in made["rows"]]
    with open(s / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    doc = json.loads((s / "summary.json").read_text())
    doc["scene"] = HOSTILE
    (s / "summary.json").write_text(json.dumps(doc))
    (s / "sweep.json").write_text(json.dumps({"unsupported": [{"technique": "x", "title": HOSTILE, "reason": HOSTILE}]}))
    from texval.techniques.area_shadow.rows import AREA

    AREA.write(s / "area.csv", [{"scene": HOSTILE, "backend": "moderngl", "light": 1, "light_type": HOSTILE, "resolution": 256,
                                 "filter": HOSTILE, "visibility_mae": 0.01, "technique_ms": 2.0}])
    text = build_report(s).read_text()
    _assert_escaped(text, at_least=4)
    assert f"<h1>Shadow-map bias sweep: {HOSTILE_ESCAPED}</h1>" in text
    assert f"<li><b>{HOSTILE_ESCAPED}</b>: unsupported: {HOSTILE_ESCAPED}</li>" in text
    assert f"Light 0 (spot) — {HOSTILE_ESCAPED}</h2>" in text  # the pyrender section's heading
    assert f"<h3>light 1 ({HOSTILE_ESCAPED})</h3>" in text and f"<td class=l>{HOSTILE_ESCAPED} R256</td>" in text  # area.csv


def test_every_template_compiles_and_an_undefined_name_is_an_error():
    """The templates ship as package data, all compile, escape by default and refuse a name they were not given."""
    import jinja2

    from texval.reports.render import environment, render

    env = environment()
    names = env.list_templates()
    assert "page.html.j2" in names and "shadow_sweep_section.html.j2" in names and len(names) >= 20
    for n in names:
        env.get_template(n)
    assert env.autoescape is True
    with pytest.raises(jinja2.UndefinedError):
        render("run_compare_head.html.j2", command="compare", scene="s")  # no backend
    assert str(render("run_compare_head.html.j2", command="compare", scene="<i>", backend="b")) == \
        "<h1>texval compare: &lt;i&gt; (b)</h1>"


@pytest.mark.parametrize("biases", [[0.005, 0.02, 0.05], [0.004, 0.07], [0.004, 0.009], [0.001, 0.01, 0.1, 1.0]])
def test_no_two_tick_labels_overlap(biases):
    """A log bias axis of about a decade labels its minor ticks (3x10^-2, 4x10^-2, ...), whose wide labels ran into
    each other (0.004..0.07) or touched (0.005..0.05, a sweep's report): in the drawn figure two neighbouring tick
    labels of an axis are 2 px apart or more, and at least two stay drawn. The boxes are measured here with
    matplotlib's own text extents of the labels the PNG draws."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from texval.reports.plots import figure_png, rate_vs_bias_figure

    curves = [{"label": "R=512", "color": "C0", "bias": biases, "rate": [0.1 / (1 + k) for k in range(len(biases))]}]
    fig = rate_vs_bias_figure("acne", "acne rate", curves, threshold=1e-3)
    figure_png(fig)
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw_without_rendering()
    ax = fig.axes[0]
    for axis, lo, hi in ((ax.xaxis, "x0", "x1"), (ax.yaxis, "y0", "y1")):
        view = sorted(axis.get_view_interval())
        labels = [(t.label1.get_window_extent(renderer), t.label1.get_text())
                  for ticks, locs in ((axis.get_major_ticks, axis.get_majorticklocs()), (axis.get_minor_ticks, axis.get_minorticklocs()))
                  for t, loc in zip(ticks(len(locs)), locs)
                  if view[0] * (1 - 1e-9) <= loc <= view[1] * (1 + 1e-9) and t.label1.get_visible() and t.label1.get_text()]
        labels.sort(key=lambda b: getattr(b[0], lo))
        assert len(labels) >= 2, [t for _, t in labels]
        for (a, ta), (b, tb) in zip(labels, labels[1:]):
            assert getattr(a, hi) + 2 <= getattr(b, lo), f"{axis.axis_name}: {ta!r} runs into {tb!r}"
