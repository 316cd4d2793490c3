"""The bias-mode, cascade and moment-map report sections on hand-made rows: the numbers they show are the rows' (critical bias, best row, L)."""

from __future__ import annotations

import re

from texval.reports import plots
from texval.techniques.shadow_map.report_engines import best, critical, engine_sections, split_l


class NoImages:
    index: list = []

    def select(self, **match):
        return []


def row(mode, bias, acne, leak, **kw):
    return {"backend": "moderngl", "light": 0, "light_type": "directional", "resolution": 1024, "bias": bias,
            "acne_rate": acne, "leak_rate": leak, "filter": "none", "bias_mode": mode, "cascades": 1.0, "split": "practical:0.5",
            "cascade_fit": "tight", "cascade_blend": 0.0, "cascade_bias": "scaled", "filter_radius": 2.0,
            "light_bleeding_reduction": 0.0, "slope_bias": 0.0, "normal_offset": 0.0, "depth_format": "d24",
            "boundary_error_px": 0.1, "aliasing_m_p95": 3.0, "edge_mae": 0.05, "acne_mean": acne, **kw}


def text(html):
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", re.sub(r'<img[^>]*>', "", html)))


def test_bias_modes_table_shows_each_modes_critical_bias_and_its_leak():
    rows = [row("constant", 1e-5, 0.5, 0.001), row("constant", 1e-4, 0.4, 0.002), row("constant", 1e-3, 0.0005, 0.003),
            row("receiver-plane", 1e-5, 0.1, 0.004), row("receiver-plane", 1e-4, 0.0005, 0.005),
            row("receiver-plane", 1e-3, 0.0, 0.006)]
    t = text(engine_sections(rows, [], NoImages(), plots))
    assert "Bias modes side by side" in t
    assert "none · constant 0.001 m — 0.003 0.0005" in t, t
    assert "none · receiver-plane 0.0001 m — 0.005 0.0005" in t, t
    # the summary entries' prediction beside the measured critical bias, or why there is none
    keys = {k: rows[0][k] for k in ("backend", "light", "resolution", "filter", "cascades", "split", "cascade_fit", "cascade_blend",
                                    "cascade_bias", "filter_radius", "light_bleeding_reduction", "slope_bias", "normal_offset",
                                    "depth_format")}
    entries = [{**keys, "bias_mode": "constant", "predicted_critical_bias": 0.0012, "prediction": "predicted"},
               {**keys, "bias_mode": "receiver-plane", "predicted_critical_bias": None, "prediction": "not predicted: why"}]
    t = text(engine_sections(rows, entries, NoImages(), plots))
    assert "none · constant 0.001 m 0.0012 m 0.003 0.0005" in t, t
    assert "none · receiver-plane 0.0001 m not predicted: why 0.005 0.0005" in t, t
    assert critical([r for r in rows if r["bias_mode"] == "constant"])["bias"] == 1e-3
    # one mode only: no side-by-side section
    assert "Bias modes side by side" not in text(engine_sections(rows[:3], [], NoImages(), plots))


def test_cascade_table_and_shimmer_from_the_best_rows():
    rows = []
    for split, leak in (("uniform", 0.5), ("practical:0.9", 0.1), ("log", 0.3)):
        rows += [row("constant", 0.05, 0.0, leak, cascades=4.0, split=split, aliasing_m_p95=10 * leak),
                 row("constant", 0.5, 0.0, leak + 0.2, cascades=4.0, split=split)]
    entries = [{"backend": "moderngl", "light": 0, "resolution": 1024, "filter": "none", "cascades": 4, "split": "log",
                "cascade_fit": "stable", "shimmer": {"bias": 0.05, "shimmer_rate": 0.0057, "reference_shimmer_rate": 0.0078,
                                                     "shimmer_excess_rate": 0.012}}]
    t = text(engine_sections(rows, entries, NoImages(), plots))
    assert "Cascaded shadow maps" in t and "Shimmer" in t and "0.0057 0.0078 0.012" in t, t
    assert "none 4 cascades practical:0.9 tight 1024 1 0 0.1" in t, t  # its best row: bias 0.05, m(x) 10 x 0.1
    assert best([r for r in rows if r["split"] == "log"])["bias"] == 0.05
    assert (split_l("uniform"), split_l("log"), split_l("practical:0.25"), split_l("stable")) == (0.0, 1.0, 0.25, None)
