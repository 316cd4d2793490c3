"""A technique is its folder plus one registry line, and the support matrix is computed from requirements and capabilities.

The tiny technique below lives in this module (its "folder"): a config whose
field declares its option, a requirement in the rasterized layer's words, and
a ``compare`` that measures each object's surface area. It is added to the
registry by replacing the registry's tuple (the one line); nothing in
``texval/rasterized``, ``texval/run``, ``texval/cli.py`` or
``texval/techniques/session.py`` knows it. The command line is rebuilt from the
registry (``importlib.reload``) as it is at start-up.
"""

from __future__ import annotations

import importlib
import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np
import pytest

from texval.kit.options import option
from texval.rasterized.capabilities import Requirement
from texval.techniques.base import Contribution, TechniqueBase


@dataclass(frozen=True)
class TinyConfig:
    """Settings of the tiny technique: ``tiny_gain`` scales the areas it reports."""

    tiny_gain: float = field(default=1.0, metadata=option("--tiny-gain", "Tiny: scale of the reported areas."))

    def to_dict(self) -> dict:
        return asdict(self)


class Tiny(TechniqueBase):
    """Each object's surface area (m^2) times ``--tiny-gain``, where the backend has 2D shadow maps of the light type."""

    name = "tiny_area"
    title = "Tiny areas"
    result_key = "tiny"
    configs = (TinyConfig,)
    entry_id = "object"
    entry_label = "object"

    def variants(self) -> tuple:
        return ({"light": "spot"}, {"light": "sphere"})

    def requires(self, light: str = "spot", **settings):
        return Requirement((("light", light), ("map", "shadow-2d")))

    def applies(self, session) -> bool:
        return bool(session.scene.objects)

    def unsupported_reason(self, session) -> str | None:
        from texval.techniques.support import support

        s = support(self, session.entry(), light="spot")
        return None if s else s.reason

    def unsupported_entries(self, session, reason: str) -> list:
        return [{"object": o.index, "status": "unsupported", "reason": reason} for o in session.scene.objects]

    def compare(self, session) -> Contribution:
        cfg = session.config(TinyConfig)
        out = []
        for o in session.scene.objects:
            v, f = o.mesh.vertices, o.mesh.faces
            area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum()
            out.append({"object": o.index, "status": "ok", "area_m2": float(area) * cfg.tiny_gain})
        return Contribution(entries={"tiny": self.tagged(out)}, settings=cfg.to_dict())


TINY = Tiny()


@pytest.fixture()
def with_tiny(monkeypatch):
    """The registry with the tiny technique appended (the one line), and the command line rebuilt from it."""
    import texval.cli
    from texval.techniques import registry

    monkeypatch.setattr(registry, "TECHNIQUES", (*registry.TECHNIQUES, TINY))
    cli = importlib.reload(texval.cli)
    yield cli
    monkeypatch.undo()
    importlib.reload(texval.cli)


def _run(cli, capsys, *args):
    rc = cli.main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _matrix(cli, capsys, name):
    rc, out, err = _run(cli, capsys, "techniques")
    assert rc == 0, err
    rows = [line.split(None, 3) for line in out.splitlines() if line.startswith(name + " ")]
    return {(b, v): s for _, b, v, s in rows}


def test_the_support_row_of_a_new_technique_is_computed_from_its_requirements(with_tiny, capsys):
    from texval.rasterized.backends import BACKENDS

    got = _matrix(with_tiny, capsys, "tiny_area")
    for b in BACKENDS.values():
        caps = b.capabilities()  # the expectation read straight off the declared sets
        for light in ("spot", "sphere"):
            has = light in caps.lights and "shadow-2d" in caps.maps
            want = "yes" if has else f"no: {caps.missing[('light', light)]}"
            assert got[(b.name, light)].strip() == want, (b.name, light, got)
    assert got[("moderngl", "sphere")].startswith("no: texval's area-light maps are perspective maps")
    assert got[("pyrender", "spot")] == "yes" and "pyrender has no area lights" in got[("pyrender", "sphere")]


def test_a_capability_removed_from_a_backend_flips_the_rows_that_need_it(with_tiny, capsys, monkeypatch):
    """Planted: moderngl without 2D shadow maps. The tiny technique's and the shadow map's spot rows say no, with
    the planted reason; the cube-map row (point lights) and the reflections are untouched."""
    from texval.rasterized import backends

    before = {**_matrix(with_tiny, capsys, "tiny_area"), **{("sm",) + k: v for k, v in _matrix(with_tiny, capsys, "shadow_map").items()}}
    assert before[("moderngl", "spot")] == "yes" and before[("sm", "moderngl", "spot")] == "yes"
    planted = backends.MODERNGL_CAPABILITIES.without("map", "shadow-2d", "planted: this moderngl makes no 2D shadow maps")
    monkeypatch.setattr(backends, "MODERNGL_CAPABILITIES", planted)
    tiny, sm = _matrix(with_tiny, capsys, "tiny_area"), _matrix(with_tiny, capsys, "shadow_map")
    assert tiny[("moderngl", "spot")] == "no: planted: this moderngl makes no 2D shadow maps"
    assert sm[("moderngl", "spot")] == sm[("moderngl", "directional")] == "no: planted: this moderngl makes no 2D shadow maps"
    assert sm[("moderngl", "point")] == "yes" and sm[("pyrender", "spot")] == "yes"
    # and compare marks the technique's entries unsupported with that reason, the other techniques unchanged
    rc, out, err = _run(with_tiny, capsys, "compare", "spot_cube", "--json")
    assert rc == 0, err
    res = json.loads(out)
    assert [e["status"] for e in res["tiny"]] == ["unsupported"] * 3
    assert {e["reason"] for e in res["tiny"]} == {"planted: this moderngl makes no 2D shadow maps"}
    assert res["lights"][0]["status"] == "ok" and res["lights"][0]["technique"] == "shadow_map"


def test_compare_runs_a_registered_technique_under_its_own_key_with_its_own_option_panel(with_tiny, capsys):
    rc, out, err = _run(with_tiny, capsys, "compare", "--help")
    assert rc == 0, err
    assert "Tiny areas" in out and "--tiny-gain" in out
    assert out.index("Tiny areas") < out.index("--tiny-gain")  # the option sits in the technique's panel
    rc, out, err = _run(with_tiny, capsys, "compare", "spot_cube", "--json", "--tiny-gain", "2")
    assert rc == 0, err
    res = json.loads(out)
    assert res["settings"]["tiny_gain"] == 2.0
    entries = res["tiny"]
    assert [e["object"] for e in entries] == [0, 1, 2] and all(e["technique"] == "tiny_area" for e in entries)
    # the floor is 10 m x 10 m and the box a unit cube (exact triangles); the sphere of radius 0.7 is tessellated
    assert entries[0]["area_m2"] == pytest.approx(2 * 100.0, rel=1e-12)
    assert entries[1]["area_m2"] == pytest.approx(2 * 6.0, rel=1e-12)
    assert entries[2]["area_m2"] == pytest.approx(2 * 4 * math.pi * 0.7**2, rel=0.01)
    assert entries[2]["area_m2"] < 2 * 4 * math.pi * 0.7**2  # inscribed triangles are smaller than the sphere
    assert [e["technique"] for e in res["lights"]] == ["shadow_map"]
