"""The sweep report's header: the options given other values than their defaults, the versions and the timings."""

from __future__ import annotations

import csv
import html
import json
import re
from importlib import metadata
from pathlib import Path

from texval.cli import main


def _tables(page: str) -> list[list[list[str]]]:
    """The cells of every ``<table>`` of ``page``, as text."""
    out = []
    for t in re.findall(r"<table.*?</table>", page, re.S):
        rows = []
        for tr in re.findall(r"<tr.*?</tr>", t, re.S):
            rows.append([html.unescape(re.sub(r"<[^>]+>", "", c)).strip() for c in re.findall(r"<t[dh][^>]*>.*?</t[dh]>", tr, re.S)])
        out.append(rows)
    return out


def _header(page: str) -> str:
    start = page.index('id="settings"')
    end = page.index("</p>", page.index("timing over the CSV rows", start))
    return page[start:end]


def test_sweep_header_shows_the_options_given_the_versions_and_the_timings(tmp_path):
    out = tmp_path / "s"
    args = ["sweep", "spot_cube", "--out", str(out), "--quiet", "--resolution", "256", "--bias", "0.01,0.05",
            "--filter", "none,pcf3"]
    assert main(args) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    head = _header(page)
    changed, every = _tables(head)[:2]
    # exactly the options this command gave, with the values it gave (the sweep's default --resolution is an axis)
    assert changed[0] == ["option", "default", "values swept"]
    assert {r[0]: r[2] for r in changed[1:]} == {"--resolution": "256", "--bias": "0.01,0.05", "--filter": "none,pcf3"}
    assert len(every) - 1 == len(json.loads((out / "sweep.json").read_text())["settings"]) > 20
    assert "versions:" in head and f"mitsuba {metadata.version('mitsuba')}" in head
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4  # 2 filters x 2 biases, one resolution
    # the technique time of the rows, as the CSV records it: median and largest
    ms = sorted(float(r["technique_ms"]) for r in rows)
    m = re.search(r"sweep\.csv technique_ms ([0-9.]+) / ([0-9.]+)", head)
    assert m is not None
    assert abs(float(m.group(1)) - (ms[1] + ms[2]) / 2) < 0.06 and abs(float(m.group(2)) - ms[-1]) < 0.06
    # a rerun computes nothing and writes the same sweep.json (the header is not a property of the run)
    first = (out / "sweep.json").read_bytes()
    assert main(args) == 0
    assert (out / "sweep.json").read_bytes() == first
    assert _header((out / "report.html").read_text(encoding="utf-8")) == head
