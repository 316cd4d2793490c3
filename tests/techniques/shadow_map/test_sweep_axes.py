"""The bias-mode, cascade and moment-map settings as sweep axes: rows equal renders, unit keys hold every setting, reruns recompute.

The second method each time is ``texval compare``'s own path: a full render
at the row's bias scored by :func:`texval.techniques.shadow_map.entry.light_entry` (with the
fractional keys of :func:`texval.techniques.shadow_map.grading.graded_keys`).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import pytest

import tolerances as tol
from helpers import ShadowMapConfig, build_result, sweep
from texval.techniques.shadow_map.sweep import TECHNIQUE_AXES, TECHNIQUE_COLUMNS, Unit, applicable, reference_payload, run_unit

CASES = {
    "receiver-plane": dict(filter="pcf3", bias_mode="receiver-plane"),
    "cascades": dict(filter="pcf3", cascades=3, split="log", cascade_fit="stable", cascade_bias="constant"),
    "cascades-blend": dict(filter="none", cascades=3, cascade_blend=0.3),
    # on stacked: overlapping casters, where the moment maps bleed (light_bleeding by depth complexity is not 0)
    "vsm": dict(filter="vsm", filter_radius=3.0, light_bleeding_reduction=0.2, scene="stacked"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_technique_axis_rows_equal_compare(renderer, scene, graded_reference, case):
    """Each row (contract metrics exactly, fractional keys to summation order) is the render at its bias."""
    name = CASES[case].get("scene", "directional_cube")
    sc = scene(name)
    ref = graded_reference(name)
    unit = Unit("moderngl", 0, 512, 0.0, 0.0, CASES[case]["filter"], "d24",
                **{k: v for k, v in CASES[case].items() if k not in ("filter", "scene")})
    biases = [2e-3, 0.02]
    out = run_unit(sc, unit, biases, reference_payload(ref, 0), renderer, base=ShadowMapConfig(), images=False)
    for row in out["rows"]:
        cfg = unit.settings(ShadowMapConfig(), row["bias"])
        e = build_result(sc, "moderngl", cfg, ref, renderer.render(sc, cfg, lights=[0]), [0])["lights"][0]
        for k in ("acne_rate", "leak_rate", "boundary_error_px", "texel_world", "receiver_pixels"):
            assert row[k] == e[k], (case, row["bias"], k, row[k], e[k])
        for k in ("acne_mean", "light_bleeding_mean", "light_bleeding_rate", "edge_mae"):
            assert row[k] == pytest.approx(e[k], rel=tol.GRADED_SWEEP_REL, abs=1e-12), (case, row["bias"], k)
        for name, col in (("1", "casters_1"), ("2+", "casters_2plus")):
            for k in ("mean", "rate"):
                assert row[f"light_bleeding_{k}_{col}"] == pytest.approx(e["light_bleeding_by_casters"][name][k],
                                                                        rel=tol.GRADED_SWEEP_REL, abs=1e-12), (case, name, k)
        for k in TECHNIQUE_AXES:
            assert row[k] == getattr(cfg, k), k
        if unit.cascades > 1:
            # the row's m(x) is over each pixel's own cascade, as the light entry's
            assert row["aliasing_m_p95"] == pytest.approx(e["aliasing_m_p95"], rel=1e-6)
    assert out["summary"]["prediction"].startswith("not predicted")
    if case == "vsm":
        assert out["rows"][0]["light_bleeding_mean_casters_2plus"] > 0 and out["rows"][0]["light_bleeding_mean_casters_1"] > 0


def test_unit_keys_hold_every_setting():
    base = Unit("moderngl", 0, 512, 0.0, 0.0, "vsm", "d24", cascades=1)
    # the defaults keep the key the sweep had before these axes (earlier sweep directories stay valid)
    assert Unit("moderngl", 0, 512, 0.0, 0.0, "none", "d24").key() == "moderngl_L0_R512_s0_n0_none_d24"
    changed = {"bias_mode": "adaptive", "cascades": 4, "split": "uniform", "cascade_fit": "stable", "cascade_blend": 0.1,
               "cascade_bias": "constant", "filter_radius": 5.0, "light_bleeding_reduction": 0.3}
    assert set(changed) == set(TECHNIQUE_AXES)
    keys = {base.key()}
    for k, v in changed.items():
        u = dataclasses.replace(base, **{k: v})
        assert u.key() not in keys, k
        keys.add(u.key())
    # settings that do not apply are held at their defaults: one map, one unit
    d = applicable({"filter": "pcf3", "cascades": 1, "split": "log", "filter_radius": 5.0}, "directional")
    assert d["split"] == "practical:0.5" and d["filter_radius"] == 2.0
    assert applicable({"filter": "none", "cascades": 4}, "spot")["cascades"] == 1
    assert applicable({"filter": "none", "cascades": 4, "split": "log"}, "directional")["split"] == "log"


def _units(out):
    return sorted(p.name for p in (out / "units").glob("*.json"))


def test_rerun_with_another_value_of_a_new_axis_recomputes(tmp_path, monkeypatch, scene):
    """A rerun with another --split recomputes, and the CSV holds exactly the new rows; the same run again computes nothing."""
    import csv

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "s"
    sweep(scene("directional_cube"), out, bias=(0.01, 0.03), resolution=(256,), cascades=(3,), split=("log",))
    first = _units(out)
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert {r["split"] for r in rows} == {"log"} and {r["cascades"] for r in rows} == {"3"} and len(rows) == 2
    said = []
    sweep(scene("directional_cube"), out, bias=(0.01, 0.03), resolution=(256,), cascades=(3,), split=("uniform",),
          progress=lambda d, t, m: said.append((d, t, m)))
    assert said[0][:2] == (0, 1), said[0]  # nothing reused: the unit was computed for the new value
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [r["split"] for r in rows] == ["uniform", "uniform"] and sorted(float(r["bias"]) for r in rows) == [0.01, 0.03]
    assert not set(first) & set(_units(out)), "the log unit must be gone"
    summary = json.loads((out / "summary.json").read_text())
    assert [e["split"] for e in summary["entries"]] == ["uniform"]
    said.clear()
    sweep(scene("directional_cube"), out, bias=(0.01, 0.03), resolution=(256,), cascades=(3,), split=("uniform",),
          progress=lambda d, t, m: said.append((d, t, m)))
    assert said[0][:2] == (1, 1), said
    assert "cascade_blend" in TECHNIQUE_COLUMNS


@pytest.mark.parametrize("name, axes, flag", [
    ("spot_cube", {"cascades": (1, 4)}, "--cascades"),
    ("grazing", {"bias_mode": ("constant", "receiver-plane"), "filter": ("none", "vsm")}, "--bias-mode"),
    ("directional_cube", {"split": ("log",)}, "--split"),
    ("directional_cube", {"filter_radius": (1.0, 4.0)}, "--filter-radius"),
])
def test_sweep_refuses_axes_that_apply_to_nothing(scene, name, axes, flag):
    from texval.errors import OptionError
    from texval.techniques.session import Session
    from texval.techniques.shadow_map import TECHNIQUE
    from texval.techniques.shadow_map.config import ShadowMapConfig as Shadow

    with Session(scene(name), backends=("moderngl",), axes={Shadow: dict(axes)}) as s:
        with pytest.raises(OptionError, match=f"^option {flag}:"):
            TECHNIQUE.check_sweep(s)


def test_sweep_refusal_is_one_line_exit_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "texval", "sweep", "spot_cube", "--cascades", "1,4", "--out", str(tmp_path / "o"),
                        "--quiet"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip() == ("texval: error: option --cascades: applies to directional lights only; the swept lights of "
                                "scene 'spot_cube' are spot"), p.stderr
    assert not (tmp_path / "o" / "sweep.csv").exists()


def test_sweep_reference_supersample_is_in_every_units_depends(scene):
    """--reference-supersample of a sweep (0: no edge_mae) changes what a unit depends on, so units are redone."""
    from texval.errors import OptionError
    from texval.techniques.session import Session
    from texval.techniques.shadow_map import TECHNIQUE
    from texval.techniques.shadow_map.config import ShadowMapConfig as Shadow
    from texval.techniques.shadow_map.config import ShadowReferenceConfig

    deps = {}
    for k in (None, 0, 2):
        axes = {Shadow: {"bias": (0.02,), "resolution": (256,)}, ShadowReferenceConfig: {"reference_supersample": k}}
        with Session(scene("spot_cube"), backends=("moderngl",), axes=axes) as s:
            (u,) = TECHNIQUE.units(s)
            deps[k] = TECHNIQUE.depends(s, u)
    assert deps[None]["settings"]["reference"]["supersample"] == 4
    assert len({repr(d) for d in deps.values()}) == 3
    with Session(scene("spot_cube"), backends=("moderngl",), axes={ShadowReferenceConfig: {"reference_supersample": 9}}) as s:
        with pytest.raises(OptionError, match="^option --reference-supersample:"):
            TECHNIQUE.check_sweep(s)
