"""Image-based lighting of lit surroundings: the lit capture against the lit-surroundings reference.

A small glossy sphere at the centre of a closed room of diffuse walls lit by
a point light (a box casts its shadow on them) and one emissive panel (the
technique runs where a scene has emissive surroundings): seen from the sphere,
the room is nearly the same from every point of it (parallax of the order
of radius / wall distance = 0.075), so the lobe integrated over texval's lit
capture must equal Mitsuba's lit-surroundings reference to a few per cent.
Each part is independent: the capture is moderngl's drawing of the walls lit
with shadow maps, the reference Mitsuba's BSDF-sampled estimate with exact
shadow rays. Planted bugs that made it fail: the capture drawn without the
lights (``maps=()`` in ``_images``: capture_error = the whole radiance); the
reference with the receiver's own direct light added (``self._lit(si, valid)``
in ``pass_image``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import tolerances as tol
from texval.scenes import load_scene_file


def lit_room(tmp_path, *, extra_light: str = "", name: str = "lit_room"):
    walls = []
    for i, (t, r) in enumerate((("[0.0, -2.0, 0.0]", "[0.0, 0.0, 0.0]"), ("[0.0, 2.0, 0.0]", "[180.0, 0.0, 0.0]"),
                                ("[-2.0, 0.0, 0.0]", "[0.0, 0.0, -90.0]"), ("[2.0, 0.0, 0.0]", "[0.0, 0.0, 90.0]"),
                                ("[0.0, 0.0, -2.0]", "[90.0, 0.0, 0.0]"), ("[0.0, 0.0, 2.0]", "[-90.0, 0.0, 0.0]"))):
        walls.append(f'[[objects]]\nshape = "plane"\nsize = [4.0, 4.0]\ntranslate = {t}\nrotate = {r}\nmaterial = "wall{i % 3}"\n')
    text = f'''format = 1
name = "{name}"
[camera]
position = [0.0, 0.15, 0.75]
look_at = [0.0, 0.0, 0.0]
fov_y = 28.0
resolution = [32, 32]
[[lights]]
type = "point"
position = [1.2, 1.5, 1.0]
intensity = [20.0, 18.0, 16.0]
{extra_light}
[materials.wall0]
type = "diffuse"
albedo = [0.7, 0.7, 0.7]
[materials.wall1]
type = "diffuse"
albedo = [0.8, 0.4, 0.2]
[materials.wall2]
type = "diffuse"
albedo = [0.2, 0.5, 0.8]
[materials.ball]
type = "glossy"
albedo = [0.5, 0.5, 0.5]
specular = 0.7
roughness = 0.3
[materials.block]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[materials.panel]
type = "emissive"
radiance = [0.6, 0.6, 0.8]
{"".join(walls)}
[[objects]]
shape = "sphere"
radius = 0.15
subdivisions = 5
material = "ball"
[[objects]]
shape = "box"
size = [0.4, 0.4, 0.4]
translate = [1.3, 1.0, -0.6]
material = "block"
[[objects]]
shape = "plane"
size = [1.0, 1.0]
translate = [-1.99, 0.3, -0.5]
rotate = [0.0, 0.0, -90.0]
material = "panel"
'''
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return load_scene_file(p)


def run(scene, backend="moderngl", out=None):
    from texval.run.compare import compare
    from texval.techniques.ibl.config import IblConfig
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig

    return compare(scene, backend=backend, out=out, configs={IblConfig: IblConfig(samples=64),
                                                             ReflectionConfig: ReflectionConfig(cube_resolution=64),
                                                             RadianceConfig: RadianceConfig(reference_spp=256)})


def test_lit_capture_equals_the_lit_reference_without_parallax(tmp_path):
    """The ball's mean lobe radiance over the lit capture equals its mean reference radiance within
    :data:`tolerances.IBL_LIT_MEAN_REL`, and the per-pixel error is the reference's noise (the MAE of a noisy
    reference holds its noise: about 0.8 standard errors)."""
    from texval.kit.images import read_exr
    from texval.reference.lit_surroundings import INTEGRATOR
    from texval.techniques.ibl.metrics import LIT_INTEGRATOR

    res = json.loads(json.dumps(run(lit_room(tmp_path), out=tmp_path / "out"), allow_nan=False))
    assert LIT_INTEGRATOR == INTEGRATOR
    ball = next(e for e in res["ibl"] if e["material"] == "ball")
    assert ball["status"] == "ok" and ball["receiver_pixels"] > 300
    assert ball["reference_integrator"] == INTEGRATOR and "left out" in ball["reference_note"]
    assert res["settings"]["ibl"]["lighting"]["lights"] == [0]
    k = ball["object"]
    ref = np.asarray(read_exr(tmp_path / "out" / "ibl_reference.exr")[0], np.float64)[..., :3]
    lobe = np.asarray(read_exr(tmp_path / "out" / f"ibl_lobe_O{k}.exr")[0], np.float64)[..., :3]
    on = lobe.sum(axis=-1) > 0
    mean_ref, mean_lobe = ref[on].mean(), lobe[on].mean()
    assert mean_ref > 0.2  # lit walls, not only the dim panel
    assert abs(mean_lobe - mean_ref) / mean_ref < tol.IBL_LIT_MEAN_REL, (mean_lobe, mean_ref)
    assert ball["capture_error"] < tol.IBL_LIT_NOISE_FACTOR * ball["reference_noise"], ball
    assert ball["significant_share"] < tol.IBL_LIT_SIGNIFICANT_MAX, ball


def test_lit_scenes_on_other_backends_and_area_lights_are_unsupported(tmp_path):
    from texval.techniques.ibl import lit_reason, scene_reason

    sc = lit_room(tmp_path)
    assert lit_reason(sc, "moderngl") is None and scene_reason(sc, "moderngl") is None
    why = lit_reason(sc, "threejs")
    assert "moderngl" in why and "emission only" in why
    area = lit_room(tmp_path, name="area", extra_light='[[lights]]\ntype = "rect"\nposition = [0.0, 1.9, 0.0]\n'
                    'look_at = [0.0, 0.0, 0.0]\nsize = [0.5, 0.5]\nradiance = [5.0, 5.0, 5.0]\n')
    assert "area light(s) 1" in scene_reason(area, "moderngl")
    res = run(area)
    assert res["ibl"] and all(e["status"] == "unsupported" and "area light" in e["reason"] for e in res["ibl"])


def test_glossy_room_lit_is_the_lit_variant_of_glossy_room():
    """Same camera, floor and spheres as glossy_room (geometry and materials); one point light; the walls and the
    ceiling diffuse but one emissive wall; the technique measures its receivers on moderngl."""
    from texval.scenes import load_scene
    from texval.techniques.ibl import scene_reason
    from texval.techniques.ibl.evaluate import receivers

    a, b = load_scene("glossy_room"), load_scene("glossy_room_lit")
    assert (a.camera.position == b.camera.position).all() and a.camera.resolution == b.camera.resolution
    assert len(a.objects) == len(b.objects)
    for oa, ob in zip(a.objects, b.objects):
        assert (oa.transform == ob.transform).all() and oa.shape == ob.shape
        if oa.material == "floor" or oa.material.startswith("sphere"):
            ma, mb = a.materials[oa.material], b.materials[ob.material]
            assert (ma.type, ma.roughness) == (mb.type, mb.roughness)
            assert np.array_equal(ma.albedo, mb.albedo) and np.array_equal(ma.specular, mb.specular)
    assert [lt.type for lt in b.lights] == ["point"]
    kinds = [b.material_of(o).type for o in b.objects]
    assert kinds.count("emissive") == 1 and kinds.count("diffuse") == 4
    assert scene_reason(b, "moderngl") is None and set(range(6, 10)) <= set(receivers(b))
