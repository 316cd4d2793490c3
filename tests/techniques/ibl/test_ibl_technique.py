"""The ibl technique through texval compare: its entries, strict JSON, refusals and degenerate scenes."""

import json

import numpy as np
import pytest

from texval.errors import OptionError
from texval.scenes import load_scene_file
from texval.techniques.ibl.config import IblConfig

ROOM = '''format = 1
name = "{name}"
[camera]
position = [0.0, 0.0, 1.9]
look_at = [0.0, 0.0, 0.0]
fov_y = 40.0
resolution = [{res}, {res}]
[materials.wall]
type = "emissive"
radiance = [{L}, {L}, {L}]
[materials.ball]
type = "{kind}"
albedo = [0.5, 0.5, 0.5]
specular = 0.7
roughness = 0.3
[materials.dark]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[[objects]]
shape = "plane"
size = [4.0, 4.0]
translate = [0.0, 0.0, -2.0]
rotate = [90.0, 0.0, 0.0]
material = "wall"
[[objects]]
shape = "plane"
size = [4.0, 4.0]
translate = [0.0, -2.0, 0.0]
material = "dark"
[[objects]]
shape = "sphere"
radius = {radius}
subdivisions = 4
material = "ball"
{extra}'''


def room(tmp_path, *, name="r", res=24, L=1.0, kind="glossy", radius=0.6, extra=""):
    p = tmp_path / f"{name}.toml"
    p.write_text(ROOM.format(name=name, res=res, L=L, kind=kind, radius=radius, extra=extra))
    return load_scene_file(p)


def run(scene, method="cube", **kw):
    from texval.run.compare import compare
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig

    return compare(scene, configs={IblConfig: IblConfig(samples=8, **kw),
                                   ReflectionConfig: ReflectionConfig(cube_resolution=16, method=method),
                                   RadianceConfig: RadianceConfig(reference_spp=64)})


def strict(obj):
    return json.loads(json.dumps(obj, allow_nan=False))


def test_config_refuses_bad_values():
    with pytest.raises(OptionError, match="--ibl-samples"):
        IblConfig(samples=0)
    with pytest.raises(OptionError, match="--ibl-lod"):
        IblConfig(lod="quadratic")
    with pytest.raises(OptionError, match="--irradiance"):
        IblConfig(irradiance="sh4")
    with pytest.raises(OptionError, match="--ibl"):
        IblConfig(mode="exact")
    assert IblConfig().to_dict() == {"ibl": "split-sum", "ibl_samples": 64, "ibl_lod": "filament", "irradiance": "sh9",
                                  "ibl_filtered": "off", "ibl_fis_lod_bias": 0.0}
    with pytest.raises(OptionError, match="--ibl-filtered"):
        IblConfig(filtered="yes")


def test_entries_of_a_glossy_and_a_diffuse_receiver(tmp_path):
    res = strict(run(room(tmp_path)))
    es = {e["object"]: e for e in res["ibl"]}
    assert set(es) == {1, 2}
    ball, floor = es[2], es[1]
    assert ball["status"] == "ok" and ball["roughness"] == 0.3 and ball["receiver_pixels"] > 50
    for p in ("radiance_mae", "split_sum_error", "capture_error", "lod_error", "irradiance_error"):
        assert ball[p] is not None and 0 <= ball[p] < 0.5
    assert 0 <= ball["significant_share"] <= 1 and ball["reference_noise"] >= 0
    assert sum(b["pixels"] for b in ball["by_nv"]) == ball["receiver_pixels"]
    assert sum(b["pixels"] for b in ball["by_roughness"]) == ball["receiver_pixels"]
    assert floor["roughness"] is None and floor["split_sum_error"] is None and floor["split_sum_error_reason"]
    assert floor["settings"]["ibl"] == "split-sum"


def test_black_surroundings_give_zero_error(tmp_path):
    res = strict(run(room(tmp_path, L=0.0)))
    ball = next(e for e in res["ibl"] if e["object"] == 2)
    assert ball["status"] == "ok" and ball["radiance_mae"] == 0.0 and ball["capture_error"] == 0.0


def test_blinding_surroundings_stay_finite(tmp_path):
    res = strict(run(room(tmp_path, L=1e6)))
    ball = next(e for e in res["ibl"] if e["object"] == 2)
    assert ball["status"] == "ok" and np.isfinite(ball["radiance_mae"])


def test_one_pixel_view_and_unseen_receiver(tmp_path):
    res = strict(run(room(tmp_path, res=1, radius=0.05)))
    for e in res["ibl"]:
        if e["receiver_pixels"] == 0:
            assert e["radiance_mae"] is None and e["radiance_mae_reason"]
            assert all(b["pixels"] == 0 and b["capture_error"] is None for b in e["by_nv"])


def test_no_emitter_no_receiver_and_lights(tmp_path):
    from texval.techniques.ibl import TECHNIQUE

    class S:
        def __init__(self, scene):
            self.scene = scene
            self.backend = "moderngl"

        def config(self, cls):
            return cls()

        def entry(self):
            from texval.rasterized.backends import backend

            return backend(self.backend)

    def tiny(name, wall, ball):
        p = tmp_path / f"{name}.toml"
        p.write_text(f'''format = 1
name = "{name}"
[camera]
position = [0.0, 0.0, 1.9]
look_at = [0.0, 0.0, 0.0]
fov_y = 40.0
resolution = [4, 4]
[materials.wall]
{wall}
[materials.ball]
{ball}
[[objects]]
shape = "plane"
size = [4.0, 4.0]
translate = [0.0, 0.0, -2.0]
rotate = [90.0, 0.0, 0.0]
material = "wall"
[[objects]]
shape = "sphere"
radius = 0.5
material = "ball"
''')
        return load_scene_file(p)

    emissive = 'type = "emissive"\nradiance = [1.0, 1.0, 1.0]'
    glossy = 'type = "glossy"\nalbedo = [0.5, 0.5, 0.5]\nspecular = 1.0\nroughness = 0.3'
    assert TECHNIQUE.applies(S(tiny("yes", emissive, glossy)))
    assert not TECHNIQUE.applies(S(tiny("mirror", emissive, 'type = "mirror"')))  # no receiver
    assert not TECHNIQUE.applies(S(tiny("dark", 'type = "diffuse"\nalbedo = [0.5, 0.5, 0.5]', glossy)))  # no emitter
    # lit surroundings are measured on moderngl (tests/techniques/ibl/test_ibl_lit.py), not on three.js's peer
    lit = room(tmp_path, name="l", extra='[[lights]]\ntype = "point"\nposition = [0.0, 1.0, 1.0]\nintensity = [1.0, 1.0, 1.0]\n')
    assert TECHNIQUE.unsupported_reason(S(lit)) is None
    three = S(lit)
    three.backend = "threejs"
    assert "emission only" in TECHNIQUE.unsupported_reason(three)


def test_lobe_mode_grades_the_lobe(tmp_path):
    scene = room(tmp_path)
    a = strict(run(scene))
    b = strict(run(scene, mode="lobe"))
    ea = next(e for e in a["ibl"] if e["object"] == 2)
    eb = next(e for e in b["ibl"] if e["object"] == 2)
    assert eb["radiance_mae"] == pytest.approx(eb["capture_error"])
    assert ea["capture_error"] == pytest.approx(eb["capture_error"])


def test_box_projection_runs_and_sphere_maps_are_refused(tmp_path):
    scene = room(tmp_path)
    box = strict(run(scene, method="box"))
    cube = strict(run(scene))
    eb = next(e for e in box["ibl"] if e["object"] == 2)
    ec = next(e for e in cube["ibl"] if e["object"] == 2)
    assert eb["status"] == "ok" and eb["settings"]["method"] == "box"
    # the diffuse parts do not use the projection, the lobe does
    assert eb["irradiance_error"] == pytest.approx(ec["irradiance_error"])
    assert eb["capture_error"] != pytest.approx(ec["capture_error"], rel=1e-6)
    sph = strict(run(scene, method="sphere"))
    assert all(e["status"] == "unsupported" and "sphere" in e["reason"] for e in sph["ibl"])


def test_compare_writes_the_images_and_the_report_section(tmp_path):
    from texval.run.compare import compare
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig

    out = tmp_path / "out"
    compare(room(tmp_path), out=out, configs={IblConfig: IblConfig(samples=8), ReflectionConfig: ReflectionConfig(cube_resolution=16),
                                              RadianceConfig: RadianceConfig(reference_spp=64)})
    for name in ("ibl_split_O2.png", "ibl_lobe_O2.png", "ibl_error_O2.png", "ibl_split_O2.exr"):
        assert (out / name).is_file(), name
    html = (out / "report.html").read_text()
    assert 'id="ibl"' in html and "split sum" in html
    res = json.loads((out / "result.json").read_text())
    assert res["settings"]["ibl"]["ibl_samples"] == 8
