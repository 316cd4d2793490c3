"""The command line: results, files, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tolerances as tol
from texval.cli import main

TEXVAL = [sys.executable, "-m", "texval"]


def run(*args, env=None, timeout=300):
    return subprocess.run([*TEXVAL, *args], capture_output=True, text=True, env=env, timeout=timeout)


def assert_one_line_error(p, *needles):
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("texval: error:")
    assert "Traceback" not in p.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.mark.parametrize(
    "args,needles",
    [
        (["compare", "spot_cube", "--filter", "pcf7"], ["--filter", "pcf7"]),
        (["compare", "spot_cube", "--depth-format", "d16"], ["--depth-format"]),
        (["compare", "spot_cube", "--resolution", "0"], ["--resolution"]),
        (["compare", "spot_cube", "--resolution", "abc"], ["--resolution"]),
        (["compare", "spot_cube", "--bias", "nan"], ["--bias"]),
        (["compare", "spot_cube", "--normal-offset", "-1"], ["--normal-offset"]),
        (["compare", "spot_cube", "--light", "3"], ["--light"]),
        (["compare", "spot_cube", "--backend", "vulkan"], ["--backend"]),
        (["compare", "spot_cube", "--bogus"], ["--bogus"]),
        (["compare", "no_such_scene"], ["no_such_scene"]),
        (["compare", "/nonexistent/scene.toml"], ["/nonexistent/scene.toml"]),
    ],
)
def test_bad_input_one_line_exit_2(args, needles):
    p = run(*args)
    assert_one_line_error(p, *needles)


def test_scene_error_names_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        'format = 1\nname = "bad"\n[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\nfov_y = 45.0\nresolution = [64, 64]\n'
        '[materials.m]\ntype = "diffuse"\nalbedo = [0.5, 0.5, 0.5]\n'
        '[[objects]]\nshape = "plane"\nsize = [1.0, 1.0]\nmaterial = "m"\nrotat = [0, 0, 0]\n'
    )
    p = run("compare", str(f))
    assert_one_line_error(p, str(f), "objects[0].rotat", "rotate")


#: Modules that must not load for --help (each costs 0.3-3 s to import here).
HEAVY_MODULES = ("mitsuba", "drjit", "moderngl", "colour", "OpenImageIO", "matplotlib", "trimesh", "scipy", "skimage",
                 "dask", "distributed", "pyrender", "flip_evaluator")


def test_help_imports_no_heavy_module():
    code = ("import sys; from texval.cli import main; main(['--help']); "
            f"heavy = [m for m in {HEAVY_MODULES!r} if m in sys.modules]; print(heavy)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]", p.stdout


def test_help_is_fast():
    """`texval --help` in a fresh interpreter, the best of three, within tol.HELP_MAX_S."""
    import time

    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        p = subprocess.run([*TEXVAL, "--help"], capture_output=True, text=True, timeout=60)
        best = min(best, time.perf_counter() - t0)
        assert p.returncode == 0 and "compare" in p.stdout, p.stderr
    assert best <= tol.HELP_MAX_S, best


def test_compare_json_and_out(tmp_path):
    out = tmp_path / "o"
    p = run("compare", "spot_cube", "--resolution", "1024", "--bias", "0.03", "--filter", "pcf3", "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)  # nothing but the JSON on stdout
    assert res["format"] == 1 and res["scene"] == "spot_cube" and res["backend"] == "moderngl"
    assert res["settings"]["resolution"] == 1024 and res["settings"]["bias"] == 0.03 and res["settings"]["filter"] == "pcf3"
    assert {"slope_bias", "normal_offset", "depth_format"} <= set(res["settings"])
    light = res["lights"][0]
    for k in ("index", "type", "status", "receiver_pixels", "texel_world", "acne_rate", "leak_rate", "boundary_error_px"):
        assert k in light
    assert set(res["timing_ms"]) >= {"reference", "raster"}
    assert res["versions"]["variant"] in ("llvm_ad_rgb", "scalar_rgb")
    assert json.loads((out / "result.json").read_text()) == res
    for f in ("reference_shaded.exr", "raster_shaded.exr", "reference_visibility_L0.exr", "raster_visibility_L0.exr",
              "reference_shaded.png", "raster_shaded.png", "overlay_L0.png"):
        assert (out / f).stat().st_size > 0, f
    from texval.kit.images import read_exr

    img, attrs = read_exr(out / "raster_visibility_L0.exr")
    assert img.dtype == np.float32 and img.shape[:2] == (512, 512)
    assert attrs["scene"] == "spot_cube"
    assert json.loads(attrs["settings"])["bias"] == 0.03
    assert json.loads(attrs["versions"])["variant"] == res["versions"]["variant"]
    assert "progress" not in p.stdout and "reference" in p.stderr  # progress on stderr
    # a shadow-only scene gets its report too: the light's numbers, the shaded images and the overlay, embedded
    html = (out / "report.html").read_text()
    assert 'id="shadows"' in html and f"{light['acne_rate']:.3g}" in html and "filter pcf3" in html
    assert html.count('src="data:image/png;base64,') == 3


def test_scenes_lists_library(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for n in ("spot_cube", "directional_cube", "point_ring", "grazing", "thin_caster"):
        assert n in out


def test_missing_egl_names_packages(monkeypatch):
    import moderngl

    from texval.errors import EnvironmentMissing
    from texval.rasterized.gl import gl_context

    def fail(**kw):
        raise Exception("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    with pytest.raises(EnvironmentMissing, match="libegl1.*libegl-mesa0"):
        with gl_context():
            pass


def test_no_llvm_falls_back_to_scalar_with_warning(tmp_path):
    """Without a libLLVM >= 16 texval warns, names libllvm19, and uses scalar_rgb."""
    code = (
        "import warnings, texval.reference.variants as v\n"
        "v.find_llvm = lambda: None\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    print(v.variant())\n"
        "    print([str(x.message) for x in w])\n"
    )
    env = {k: val for k, val in os.environ.items() if k != "TEXVAL_VARIANT"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines()[0] == "scalar_rgb"
    assert "libllvm19" in p.stdout


def test_scalar_variant_matches_llvm(reference):
    """The scalar_rgb fallback's visibility (aov + direct renders) matches llvm_ad_rgb's ray tests."""
    code = (
        "import numpy as np, sys\n"
        "from texval.scenes import load_scene\n"
        "from texval.reference import render_reference\n"
        "from texval.reference.variants import variant\n"
        "assert variant() == 'scalar_rgb'\n"
        "f = render_reference(load_scene('spot_cube'), shaded=False)\n"
        "np.savez(sys.argv[1], v=f.light(0).visibility, r=f.light(0).receivers, i=f.object_id, p=f.position)\n"
    )
    out = Path(os.environ.get("TMPDIR", "/tmp")) / f"scalar_{os.getpid()}.npz"
    env = {**os.environ, "TEXVAL_VARIANT": "scalar_rgb"}
    p = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    s = np.load(out)
    out.unlink()
    ref = reference("spot_cube")
    assert np.array_equal(s["i"], ref.object_id)
    both = s["r"] & ref.light(0).receivers
    assert both.sum() > 0.99 * ref.light(0).receivers.sum()
    differ = np.count_nonzero((s["v"] > 0.5)[both] != (ref.light(0).visibility > 0.5)[both]) / both.sum()
    assert differ <= tol.VARIANT_MAX_DIFF_SHARE, differ


# -- help panels ------------------------------------------------------------------------------------------------------

#: The help's sections of compare, in order: the general options, each technique's panels (registry order, a panel
#: where its first option is), the backend with options of its own, then the output options.
COMPARE_PANELS = ["Arguments", "Options", "Shadow maps", "Moment maps", "Cascades", "Reflection maps", "Radiance techniques",
                  "Opacity maps", "Light maps", "Area-light shadows", "Image-based lighting", "three.js", "Babylon.js",
                  "Output"]
#: Options that belong to no technique or backend.
GENERAL_OPTIONS = {"--backend", "--light", "--camera", "--view-resolution", "--help"}
#: A sample of each panel's options, written out here (not read from the configs' metadata).
PANEL_OF = {"--resolution": "Shadow maps", "--bias": "Shadow maps", "--bias-mode": "Shadow maps", "--shimmer": "Shadow maps",
            "--filter-radius": "Moment maps", "--evsm-exponents": "Moment maps", "--msm-moment-bias": "Moment maps",
            "--cascades": "Cascades", "--split": "Cascades", "--cascade-bias": "Cascades", "--reflection": "Reflection maps",
            "--proxy-box": "Reflection maps", "--reference-spp": "Radiance techniques", "--alpha-threshold": "Opacity maps",
            "--lightmap-filter": "Light maps", "--light-samples": "Area-light shadows", "--pcss-pattern": "Area-light shadows",
            "--threejs-bias": "three.js", "--threejs-frustum": "three.js", "--ibl-samples": "Image-based lighting",
            "--irradiance": "Image-based lighting", "--babylon-filter": "Babylon.js", "--babylon-bias": "Babylon.js",
            "--out": "Output", "--json": "Output",
            "--verbose": "Output", "--backend": "Options"}


def help_sections(capsys, *argv) -> dict:
    """{section title: [its flags]} of ``texval ARGV --help``, in order (the first flag of each entry, or --long)."""
    assert main([*argv, "--help"]) == 0
    text = capsys.readouterr().out
    out: dict = {}
    title = None
    for line in text.splitlines():
        if line and not line.startswith(" ") and line.endswith(":"):
            title = line[:-1]
            out[title] = []
        elif title is not None and line.startswith("  -"):
            flags = [w.rstrip(",") for w in line.split() if w.startswith("-")]
            out[title].append(next((f for f in flags if f.startswith("--")), flags[0]))
    return out


def generated_flags(mode):
    from texval.kit.options import options
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import option_groups

    classes = [*option_groups(), *(b.config_class() for b in BACKENDS.values() if b.config is not None)]
    keep = (lambda o: o.compare) if mode == "compare" else (lambda o: o.sweep is not None)
    return [o.flag for c in classes for _, o in options(c) if not o.shared and keep(o)]


def test_compare_help_groups_options_by_technique(capsys):
    s = help_sections(capsys, "compare")
    assert list(s) == COMPARE_PANELS
    where = {f: t for t, fs in s.items() for f in fs}
    assert sum(len(fs) for fs in s.values()) == len(where)  # each option once
    for flag, panel in PANEL_OF.items():
        assert where[flag] == panel, flag
    assert set(s["Options"]) == GENERAL_OPTIONS  # none left ungrouped but the general ones
    generated = generated_flags("compare")
    assert len(generated) > 40 and set(generated) <= set(where) - set(s["Options"]) - set(s["Output"])


def test_sweep_and_score_help_group_their_options(capsys):
    s = help_sections(capsys, "sweep")
    assert [t for t in COMPARE_PANELS if t in s] == list(s) and {"Shadow maps", "Cascades", "three.js", "Output"} <= set(s)
    where = {f: t for t, fs in s.items() for f in fs}
    for flag in generated_flags("sweep"):
        assert where[flag] not in ("Options", "Output"), flag
    assert where["--cascades"] == "Cascades" and where["--threejs-shadow-type"] == "three.js" and where["--resolution"] == "Shadow maps"
    assert set(s["Output"]) == {"--out", "--quiet", "--verbose"}
    sc = help_sections(capsys, "score")
    assert list(sc) == ["Arguments", "Options", "Output"] and set(sc["Output"]) == {"--json", "--out", "--verbose"}


def test_new_technique_options_get_their_own_panel(monkeypatch):
    """A technique added to the registry gets a panel named after its title, with no list in the command line."""
    from dataclasses import dataclass, field

    from texval import cli
    from texval.kit.options import option
    from texval.techniques import registry

    @dataclass(frozen=True)
    class TinyConfig:
        strength: float = field(default=1.0, metadata=option("--tiny-strength", "How strong."))

    class Tiny:
        name, title, configs = "tiny", "Tiny maps", (TinyConfig,)

    monkeypatch.setattr(registry, "TECHNIQUES", (*registry.TECHNIQUES, Tiny))
    params, where = cli._generated("compare")
    panels = {p.name: p.default.rich_help_panel for p in params}
    assert panels["tiny_strength"] == "Tiny maps" and where["tiny_strength"][0] is TinyConfig
    assert panels["bias"] == "Shadow maps" and panels["cascades"] == "Cascades"


# -- the settings that differ from their defaults ---------------------------------------------------------------------

def raster_settings_dict(**changed) -> dict:
    from texval.kit.options import Combined
    from texval.techniques.opacity_map.config import OpacityMapConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    shadow = {k: v for k, v in changed.items() if k not in ("alpha_threshold", "shadow_alpha")}
    alpha = {k: v for k, v in changed.items() if k in ("alpha_threshold", "shadow_alpha")}
    return {**Combined(ShadowMapConfig(**shadow), OpacityMapConfig(**alpha)).to_dict(), "reference_supersample": 4, "shimmer": "auto"}


def test_setting_rows_are_the_changed_fields():
    from texval.run.report import setting_rows

    res = {"backend": "moderngl", "settings": raster_settings_dict(bias=0.05, filter="pcf3")}
    assert setting_rows(res) == [("bias", 0.02, 0.05), ("filter", "none", "pcf3")]
    every = setting_rows(res, every=True)
    assert [k for k, _, _ in every] == list(res["settings"]) and all(v == res["settings"][k] for k, _, v in every)
    assert setting_rows({"backend": "moderngl", "settings": raster_settings_dict()}) == []
    # a bool is not the number 1; a tuple default equals the list JSON gives back; a nested config is one row per key
    res = {"backend": "moderngl", "settings": {**raster_settings_dict(shadow_alpha=False, cascades=3),
                                               "evsm_exponents": [40.0, 5.0], "lightmap": {"resolution": 32.0, "filter": "bilinear",
                                                                                                      "alpha_threshold": 0.5},
                                               "area_maps": {"0": {"bias": 0.02}}},
           "reflection_settings": {"method": "box", "cube_resolution": 256, "probe": None, "proxy_box": None, "lighting": {}}}
    assert setting_rows(res) == [("cascades", 1, 3), ("shadow_alpha", True, False), ("lightmap.resolution", None, 32.0),
                                 ("reflection_settings.method", "cube", "box")]
    assert setting_rows({"backend": "moderngl", "settings": {"shadow_alpha": 1, "cascades": 1.0}}) == [("shadow_alpha", True, 1)]
    keys = [k for k, _, _ in setting_rows(res, every=True)]
    assert "area_maps" in keys and "reflection_settings.lighting" in keys and "lightmap.filter" in keys  # derived: -v only


def test_setting_rows_use_the_backends_own_defaults():
    """three.js's bias defaults to 0 (its own config); the forward renderer's to 0.02."""
    from texval.run.report import setting_rows

    res = {"backend": "threejs", "settings": {"resolution": 2048, "shadow_type": "vsm", "bias": 0.0, "alpha_threshold": 0.5}}
    assert setting_rows(res) == [("shadow_type", "pcf", "vsm")]
    assert setting_rows({**res, "backend": "moderngl"}) == [("bias", 0.02, 0.0)]


def test_report_header_table_and_details():
    import re

    from texval.run.report import compare_header

    res = {"backend": "moderngl", "settings": raster_settings_dict(bias=0.05, filter="pcf3"), "versions": {"texval": "9.9", "variant": "v1"},
           "timing_ms": {"reference": 12.25, "raster": 3.0}}
    html = compare_header(res)
    head, details = html.split("<details", 1)
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", head)
    assert cells == ["bias", "0.02", "0.05", "filter", "none", "pcf3"]
    assert len(re.findall(r"<tr><td", details)) == len(res["settings"]) and "msm_moment_bias" in details
    assert "<td>40,5</td><td>40,5</td>" in details and "<td>on</td><td>on</td>" in details and "3e-05" in details
    assert "texval 9.9" in html and "variant v1" in html and "reference 12.2" in html and "raster 3.0" in html
    assert "every setting at its default" in compare_header({**res, "settings": raster_settings_dict()})


def test_compare_terminal_table_and_verbose(capsys):
    """compare's table lists the changed settings, -v every one; --json is the same with and without -v."""
    args = ["compare", "spot_cube", "--resolution", "256", "--bias", "0.03"]
    assert main([*args, "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main([*args, "--json", "-v"]) == 0
    verbose = json.loads(capsys.readouterr().out)

    def untimed(x):
        if isinstance(x, dict):
            return {k: untimed(v) for k, v in x.items() if not k.endswith("_ms")}  # timings (timing_ms, depth_pass_ms)
        return [untimed(v) for v in x] if isinstance(x, list) else x

    assert untimed(plain) == untimed(verbose) and len(plain["settings"]) >= 20

    def setting_lines(out):
        return [ln.split("│")[1:4] for ln in out.splitlines() if ln.startswith("│") and ln.count("│") == 4]

    from texval.cli import _print_summary

    _print_summary({**plain, "timing_ms": {}})
    rows = [[c.strip() for c in r] for r in setting_lines(capsys.readouterr().out)]
    assert rows == [["resolution", "2048", "256"], ["bias", "0.02", "0.03"]]
    assert main([*args, "-v"]) == 0
    rows = [r[0].strip() for r in setting_lines(capsys.readouterr().out)]
    assert rows == list(plain["settings"])


@pytest.mark.parametrize("count,level", [(0, "WARNING"), (1, "WARNING"), (2, "DEBUG"), (3, "DEBUG")])
def test_verbose_count_sets_logging(monkeypatch, count, level):
    """-v lists every setting and keeps the log quiet; -vv turns on debug logging."""
    import logging

    from texval import cli

    got = {}
    monkeypatch.setattr(logging, "basicConfig", lambda **kw: got.update(kw))
    cli._setup_logging(count)
    assert got["level"] == getattr(logging, level)
