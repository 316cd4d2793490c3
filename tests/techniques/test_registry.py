"""The registry and the protocol: every technique is a complete plugin, and the CLI keeps every option of the contract."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

from texval.techniques.base import Technique
from texval.techniques.registry import TECHNIQUES, option_groups

#: Options of the results contract (README.md, "Commands"), which must keep their names.
CONTRACT_COMPARE = ["--backend", "--light", "--resolution", "--bias", "--slope-bias", "--normal-offset", "--filter",
                    "--depth-format", "--out", "--json", "--reflection", "--cube-resolution", "--probe", "--proxy-box",
                    "--threejs-shadow-type", "--threejs-bias", "--threejs-normal-bias", "--threejs-radius",
                    "--threejs-blur-samples", "--threejs-shadow-side", "--threejs-frustum", "--alpha-threshold",
                    "--shadow-alpha", "--lightmap-resolution", "--lightmap-filter", "--reference-spp", "--camera",
                    "--view-resolution"]
CONTRACT_SWEEP = ["--bias", "--resolution", "--slope-bias", "--normal-offset", "--filter", "--backend", "--out", "--scheduler",
                  "--reflection", "--cube-resolution", "--probe", "--lightmap-resolution", "--lightmap-filter", "--reference-spp",
                  "--threejs-shadow-type", "--threejs-bias", "--threejs-normal-bias", "--threejs-radius", "--threejs-blur-samples",
                  "--threejs-shadow-side", "--threejs-frustum"]


def test_every_technique_follows_the_protocol():
    names = [t.name for t in TECHNIQUES]
    assert names == ["shadow_map", "reflection_map", "specular_map", "opacity_map", "light_map", "area_shadow", "ibl"]
    for t in TECHNIQUES:
        assert isinstance(t, Technique), t.name
        assert t.result_key in ("lights", "reflectors", "images", "ibl") and t.title
        assert t.bench_cases() and all(c.technique == t.name for c in t.bench_cases())
        for k, tol in t.bench_tolerances.items():
            assert set(tol) == {"abs", "rel"}, (t.name, k)
    assert [t.entry_technique for t in TECHNIQUES if t.result_key == "images"] == ["specular_map", "opacity_map", "lightmap"]


def test_configs_are_frozen_and_their_flags_unique():
    from texval.kit.options import options

    flags = []
    for cls in option_groups():
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, cls
        flags += [o.flag for _, o in options(cls)]
    assert len(flags) == len(set(flags)), flags


def _help(cmd):
    p = subprocess.run([sys.executable, "-m", "texval", cmd, "--help"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return " " + " ".join(p.stdout.split()) + " "


def test_generated_cli_keeps_the_contracts_options():
    compare, sweep = _help("compare"), _help("sweep")
    for f in CONTRACT_COMPARE:
        assert f" {f} " in compare, f
    for f in CONTRACT_SWEEP:
        assert f" {f} " in sweep, f
    assert "[default: 2048]" in compare and "[default: 256,512,1024,2048]" in sweep and "[default: cube,sphere,box]" in sweep
