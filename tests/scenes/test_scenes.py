"""Tests of scene format 1: the loader, its error rules, geometry, textures,
near/far fitting, the library and Scene.translated."""

from __future__ import annotations

import copy
import json
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texval.errors import SceneError
from texval.scenes import (
    DirectionalLight,
    PointLight,
    Scene,
    SpotLight,
    library_names,
    library_path,
    load_scene,
)
from texval.scenes.images import read_image_pillow
from texval.scenes.loader import (
    fit_near_far,
    load_scene_file,
    object_to_world,
    rotation_matrix,
    transform_geometry,
)

# --------------------------------------------------------------------------
# helpers: a tiny TOML writer and a base scene


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _val(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_val(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _is_aot(v) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _emit(d: dict, prefix: str, out: list[str]) -> None:
    for k, v in d.items():
        if not isinstance(v, dict) and not _is_aot(v):
            out.append(f"{_key(k)} = {_val(v)}")
    for k, v in d.items():
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if isinstance(v, dict):
            out.append(f"\n[{name}]")
            _emit(v, name, out)
        elif _is_aot(v):
            for x in v:
                out.append(f"\n[[{name}]]")
                for kk, vv in x.items():
                    out.append(f"{_key(kk)} = {_val(vv)}")


def dumps(d: dict) -> str:
    out: list[str] = []
    _emit(d, "", out)
    return "\n".join(out) + "\n"


def base() -> dict:
    return {
        "format": 1,
        "name": "t",
        "description": "test scene",
        "camera": {
            "position": [0.0, 3.0, 5.0],
            "look_at": [0.0, 0.0, 0.0],
            "fov_y": 45.0,
            "resolution": [32, 24],
        },
        "lights": [
            {"type": "spot", "position": [1.0, 4.0, 1.0], "look_at": [0.0, 0.0, 0.0], "cutoff": 30.0, "intensity": [5.0, 5.0, 5.0]},
            {"type": "point", "position": [0.0, 2.0, 0.0], "intensity": [1.0, 1.0, 1.0]},
            {"type": "directional", "direction": [0.0, -2.0, 0.0], "irradiance": [1.0, 1.0, 1.0]},
        ],
        "materials": {"grey": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},
        "objects": [
            {"shape": "plane", "size": [4.0, 4.0], "material": "grey"},
            {"shape": "box", "size": [1.0, 1.0, 1.0], "material": "grey", "translate": [0.0, 0.5, 0.0]},
            {"shape": "sphere", "radius": 0.5, "subdivisions": 1, "material": "grey", "translate": [1.0, 0.5, 0.0]},
        ],
    }


def write(tmp_path, d, name="scene.toml"):
    p = tmp_path / name
    p.write_text(dumps(d) if isinstance(d, dict) else d)
    return p


def load(tmp_path, d):
    return load_scene_file(write(tmp_path, d))


DEL = object()


def mutate(d, path, value):
    t = d
    for k in path[:-1]:
        t = t[k]
    if value is DEL:
        del t[path[-1]]
    elif isinstance(t, list) and path[-1] == len(t):
        t.append(value)
    else:
        t[path[-1]] = value
    return d


def _png(path, arr):
    from PIL import Image

    Image.fromarray(np.asarray(arr, dtype=np.uint8)).save(path)
    return path


def test_base_scene_loads(tmp_path):
    s = load(tmp_path, base())
    assert s.name == "t" and s.description == "test scene"
    assert [o.shape for o in s.objects] == ["plane", "box", "sphere"]
    assert [o.index for o in s.objects] == [0, 1, 2]
    assert isinstance(s.lights[0], SpotLight)
    assert isinstance(s.lights[1], PointLight)
    assert isinstance(s.lights[2], DirectionalLight)
    np.testing.assert_allclose(s.lights[2].direction, [0.0, -1.0, 0.0])
    assert s.camera.resolution == (32, 24)
    np.testing.assert_array_equal(s.camera.up, [0.0, 1.0, 0.0])
    for o in s.objects:
        assert o.mesh.vertices.dtype == np.float64
        assert o.mesh.normals.dtype == np.float64
        assert o.transform.dtype == np.float64
    assert s.source == (tmp_path / "scene.toml").resolve()


# --------------------------------------------------------------------------
# error rules: each names the file and the key path

ERRORS = [
    # top level
    ("format missing", ("format",), DEL, "format"),
    ("format 2", ("format",), 2, "format"),
    ("format string", ("format",), "1", "format"),
    ("format bool", ("format",), True, "format"),
    ("format float", ("format",), 1.0, "format"),
    ("name missing", ("name",), DEL, "name"),
    ("name bad chars", ("name",), "Spot Cube", "name"),
    ("name empty", ("name",), "", "name"),
    ("name not string", ("name",), 3, "name"),
    ("description not string", ("description",), 3, "description"),
    ("description two lines", ("description",), "a\nb", "description"),
    ("unknown top key", ("objets",), [], "objets"),
    # camera
    ("camera missing", ("camera",), DEL, "camera"),
    ("camera not table", ("camera",), 3, "camera"),
    ("camera position missing", ("camera", "position"), DEL, "camera.position"),
    ("camera position short", ("camera", "position"), [0.0, 1.0], "camera.position"),
    ("camera position nan", ("camera", "position"), [0.0, math.nan, 1.0], "camera.position"),
    ("camera position inf", ("camera", "position"), [0.0, math.inf, 1.0], "camera.position"),
    ("camera position string", ("camera", "position"), "origin", "camera.position"),
    ("camera position bool", ("camera", "position"), [True, 1.0, 1.0], "camera.position"),
    ("camera look_at missing", ("camera", "look_at"), DEL, "camera.look_at"),
    ("camera look_at == position", ("camera", "look_at"), [0.0, 3.0, 5.0], "camera.look_at"),
    ("camera up zero", ("camera", "up"), [0.0, 0.0, 0.0], "camera.up"),
    ("camera up parallel", ("camera", "up"), [0.0, -3.0, -5.0], "camera.up"),
    ("camera up nan", ("camera", "up"), [0.0, math.nan, 0.0], "camera.up"),
    ("fov missing", ("camera", "fov_y"), DEL, "camera.fov_y"),
    ("fov 1", ("camera", "fov_y"), 1.0, "camera.fov_y"),
    ("fov 179", ("camera", "fov_y"), 179, "camera.fov_y"),
    ("fov 0.5", ("camera", "fov_y"), 0.5, "camera.fov_y"),
    ("fov 200", ("camera", "fov_y"), 200.0, "camera.fov_y"),
    ("fov nan", ("camera", "fov_y"), math.nan, "camera.fov_y"),
    ("fov inf", ("camera", "fov_y"), math.inf, "camera.fov_y"),
    ("fov string", ("camera", "fov_y"), "45", "camera.fov_y"),
    ("resolution missing", ("camera", "resolution"), DEL, "camera.resolution"),
    ("resolution zero", ("camera", "resolution"), [0, 10], "camera.resolution"),
    ("resolution too big", ("camera", "resolution"), [10, 8193], "camera.resolution"),
    ("resolution floats", ("camera", "resolution"), [512.0, 512.0], "camera.resolution"),
    ("resolution one", ("camera", "resolution"), [512], "camera.resolution"),
    ("resolution negative", ("camera", "resolution"), [-1, 10], "camera.resolution"),
    ("near zero", ("camera", "near"), 0.0, "camera.near"),
    ("near negative", ("camera", "near"), -1.0, "camera.near"),
    ("near nan", ("camera", "near"), math.nan, "camera.near"),
    ("far negative", ("camera", "far"), -1.0, "camera.far"),
    ("far inf", ("camera", "far"), math.inf, "camera.far"),
    ("unknown camera key", ("camera", "fovy"), 45.0, "camera.fovy"),
    # lights
    ("lights not array", ("lights",), 3, "lights"),
    ("light not table", ("lights", 0), 3, "lights[0]"),
    ("light type missing", ("lights", 0, "type"), DEL, "lights[0].type"),
    ("light type unknown", ("lights", 0, "type"), "sun", "lights[0].type"),
    ("spot position missing", ("lights", 0, "position"), DEL, "lights[0].position"),
    ("spot look_at missing", ("lights", 0, "look_at"), DEL, "lights[0].look_at"),
    ("spot look_at == position", ("lights", 0, "look_at"), [1.0, 4.0, 1.0], "lights[0].look_at"),
    ("spot cutoff missing", ("lights", 0, "cutoff"), DEL, "lights[0].cutoff"),
    ("spot cutoff 0", ("lights", 0, "cutoff"), 0.0, "lights[0].cutoff"),
    ("spot cutoff 90", ("lights", 0, "cutoff"), 90.0, "lights[0].cutoff"),
    ("spot cutoff nan", ("lights", 0, "cutoff"), math.nan, "lights[0].cutoff"),
    ("spot intensity negative", ("lights", 0, "intensity"), [1.0, -1.0, 1.0], "lights[0].intensity"),
    ("spot intensity nan", ("lights", 0, "intensity"), [1.0, math.nan, 1.0], "lights[0].intensity"),
    ("spot intensity scalar", ("lights", 0, "intensity"), 5.0, "lights[0].intensity"),
    ("spot casts_shadows not bool", ("lights", 0, "casts_shadows"), 1, "lights[0].casts_shadows"),
    ("point intensity missing", ("lights", 1, "intensity"), DEL, "lights[1].intensity"),
    ("point position inf", ("lights", 1, "position"), [0.0, math.inf, 0.0], "lights[1].position"),
    ("point with cutoff", ("lights", 1, "cutoff"), 30.0, "lights[1].cutoff"),
    ("directional zero", ("lights", 2, "direction"), [0.0, 0.0, 0.0], "lights[2].direction"),
    ("directional nan", ("lights", 2, "direction"), [0.0, math.nan, 0.0], "lights[2].direction"),
    ("directional missing", ("lights", 2, "direction"), DEL, "lights[2].direction"),
    ("irradiance missing", ("lights", 2, "irradiance"), DEL, "lights[2].irradiance"),
    ("unknown light key", ("lights", 0, "cutof"), 30.0, "lights[0].cutof"),
    # materials
    ("materials missing", ("materials",), DEL, "materials"),
    ("materials not table", ("materials",), 3, "materials"),
    ("material not table", ("materials", "grey"), 3, "materials.grey"),
    ("material type missing", ("materials", "grey", "type"), DEL, "materials.grey.type"),
    ("material type unknown", ("materials", "grey", "type"), "lambert", "materials.grey.type"),
    ("albedo missing", ("materials", "grey", "albedo"), DEL, "materials.grey.albedo"),
    ("albedo > 1", ("materials", "grey", "albedo"), [0.5, 1.5, 0.5], "materials.grey.albedo"),
    ("albedo < 0", ("materials", "grey", "albedo"), [0.5, -0.1, 0.5], "materials.grey.albedo"),
    ("albedo short", ("materials", "grey", "albedo"), [0.5, 0.5], "materials.grey.albedo"),
    ("albedo nan", ("materials", "grey", "albedo"), [0.5, math.nan, 0.5], "materials.grey.albedo"),
    ("albedo scalar", ("materials", "grey", "albedo"), 0.5, "materials.grey.albedo"),
    ("albedo missing texture", ("materials", "grey", "albedo"), "missing.png", "materials.grey.albedo"),
    ("albedo empty path", ("materials", "grey", "albedo"), "", "materials.grey.albedo"),
    ("opacity missing texture", ("materials", "grey", "opacity"), "missing.png", "materials.grey.opacity"),
    ("opacity not path", ("materials", "grey", "opacity"), 0.5, "materials.grey.opacity"),
    ("diffuse with roughness", ("materials", "grey", "roughness"), 0.5, "materials.grey.roughness"),
    ("unknown material key", ("materials", "grey", "albedos"), [0.5, 0.5, 0.5], "materials.grey.albedos"),
    ("emissive radiance missing", ("materials", "glow"), {"type": "emissive"}, "materials.glow.radiance"),
    ("emissive radiance negative", ("materials", "glow"), {"type": "emissive", "radiance": [1.0, -1.0, 1.0]}, "materials.glow.radiance"),
    ("emissive radiance inf", ("materials", "glow"), {"type": "emissive", "radiance": [1.0, math.inf, 1.0]}, "materials.glow.radiance"),
    ("mirror with albedo", ("materials", "m"), {"type": "mirror", "albedo": [1.0, 1.0, 1.0]}, "materials.m.albedo"),
    ("glossy roughness 0", ("materials", "g"), {"type": "glossy", "albedo": [0.5, 0.5, 0.5], "specular": 0.5, "roughness": 0.0}, "materials.g.roughness"),
    ("glossy roughness > 1", ("materials", "g"), {"type": "glossy", "albedo": [0.5, 0.5, 0.5], "specular": 0.5, "roughness": 1.5}, "materials.g.roughness"),
    ("glossy roughness missing", ("materials", "g"), {"type": "glossy", "albedo": [0.5, 0.5, 0.5], "specular": 0.5}, "materials.g.roughness"),
    ("glossy specular > 1", ("materials", "g"), {"type": "glossy", "albedo": [0.5, 0.5, 0.5], "specular": 1.5, "roughness": 0.3}, "materials.g.specular"),
    ("glossy specular array", ("materials", "g"), {"type": "glossy", "albedo": [0.5, 0.5, 0.5], "specular": [0.5], "roughness": 0.3}, "materials.g.specular"),
    ("glossy specular missing tex", ("materials", "g"), {"type": "glossy", "albedo": [0.5, 0.5, 0.5], "specular": "nope.png", "roughness": 0.3}, "materials.g.specular"),
    # objects
    ("objects missing", ("objects",), DEL, "objects"),
    ("objects empty", ("objects",), [], "objects"),
    ("objects not array", ("objects",), 3, "objects"),
    ("object not table", ("objects", 1), 3, "objects[1]"),
    ("shape missing", ("objects", 1, "shape"), DEL, "objects[1].shape"),
    ("shape unknown", ("objects", 1, "shape"), "cube", "objects[1].shape"),
    ("material missing", ("objects", 1, "material"), DEL, "objects[1].material"),
    ("material undefined", ("objects", 1, "material"), "gray", "objects[1].material"),
    ("material not string", ("objects", 1, "material"), 3, "objects[1].material"),
    ("translate nan", ("objects", 1, "translate"), [0.0, math.nan, 0.0], "objects[1].translate"),
    ("translate short", ("objects", 1, "translate"), [0.0, 1.0], "objects[1].translate"),
    ("rotate short", ("objects", 1, "rotate"), [0.0, 1.0], "objects[1].rotate"),
    ("rotate inf", ("objects", 1, "rotate"), [0.0, math.inf, 0.0], "objects[1].rotate"),
    ("scale zero", ("objects", 1, "scale"), 0.0, "objects[1].scale"),
    ("scale negative", ("objects", 1, "scale"), [1.0, -1.0, 1.0], "objects[1].scale"),
    ("scale two", ("objects", 1, "scale"), [1.0, 2.0], "objects[1].scale"),
    ("scale nan", ("objects", 1, "scale"), [math.nan], "objects[1].scale"),
    ("scale string", ("objects", 1, "scale"), "big", "objects[1].scale"),
    ("casts_shadows not bool", ("objects", 1, "casts_shadows"), "yes", "objects[1].casts_shadows"),
    ("box size missing", ("objects", 1, "size"), DEL, "objects[1].size"),
    ("box size negative", ("objects", 1, "size"), [1.0, -1.0, 1.0], "objects[1].size"),
    ("box size zero", ("objects", 1, "size"), [1.0, 0.0, 1.0], "objects[1].size"),
    ("plane size three", ("objects", 0, "size"), [1.0, 1.0, 1.0], "objects[0].size"),
    ("plane size nan", ("objects", 0, "size"), [1.0, math.nan], "objects[0].size"),
    ("sphere radius zero", ("objects", 2, "radius"), 0.0, "objects[2].radius"),
    ("sphere radius missing", ("objects", 2, "radius"), DEL, "objects[2].radius"),
    ("sphere subdivisions negative", ("objects", 2, "subdivisions"), -1, "objects[2].subdivisions"),
    ("sphere subdivisions float", ("objects", 2, "subdivisions"), 2.0, "objects[2].subdivisions"),
    ("sphere subdivisions huge", ("objects", 2, "subdivisions"), 20, "objects[2].subdivisions"),
    ("sphere with size", ("objects", 2, "size"), [1.0, 1.0, 1.0], "objects[2].size"),
    ("mesh file missing", ("objects", 3), {"shape": "mesh", "file": "nope.ply", "material": "grey"}, "objects[3].file"),
    ("mesh file key missing", ("objects", 3), {"shape": "mesh", "material": "grey"}, "objects[3].file"),
    ("unknown object key", ("objects", 2, "rotat"), [0.0, 1.0, 0.0], "objects[2].rotat"),
]


@pytest.mark.parametrize("path,value,key", [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS])
def test_error_rules(tmp_path, path, value, key):
    d = mutate(base(), path, value if value is DEL else copy.deepcopy(value))
    f = write(tmp_path, d)
    with pytest.raises(SceneError) as ei:
        load_scene_file(f)
    err = ei.value
    assert err.key == key, str(err)
    assert err.file == str(f)
    assert str(err).startswith(f"{f}: {key}: ")
    assert err.message


def test_unknown_key_suggests_nearest(tmp_path):
    d = base()
    d["objects"][2]["rotat"] = [0.0, 10.0, 0.0]
    with pytest.raises(SceneError) as ei:
        load(tmp_path, d)
    assert str(ei.value).endswith("objects[2].rotat: unknown key; did you mean 'rotate'?")

    d = base()
    d["camera"]["fovy"] = 40.0
    with pytest.raises(SceneError, match=r"camera\.fovy: unknown key; did you mean 'fov_y'\?"):
        load(tmp_path, d)

    d = base()
    d["materials"]["grey"]["albdo"] = [0.5, 0.5, 0.5]
    del d["materials"]["grey"]["albedo"]
    with pytest.raises(SceneError, match=r"materials\.grey\.albdo: unknown key; did you mean 'albedo'\?"):
        load(tmp_path, d)

    d = base()
    d["lights"][0]["tpye"] = d["lights"][0].pop("type")
    with pytest.raises(SceneError, match=r"lights\[0\]\.tpye: unknown key; did you mean 'type'\?"):
        load(tmp_path, d)

    d = base()
    d["objects"][1]["shap"] = d["objects"][1].pop("shape")
    with pytest.raises(SceneError, match=r"objects\[1\]\.shap: unknown key; did you mean 'shape'\?"):
        load(tmp_path, d)

    d = base()
    d["objets"] = d.pop("objects")
    with pytest.raises(SceneError, match=r"objets: unknown key; did you mean 'objects'\?"):
        load(tmp_path, d)


def test_undefined_material_suggests(tmp_path):
    d = base()
    d["objects"][0]["material"] = "gray"
    with pytest.raises(SceneError, match=r"objects\[0\]\.material: material 'gray' is not defined; did you mean 'grey'"):
        load(tmp_path, d)


def test_toml_syntax_error_names_file_and_line(tmp_path):
    text = dumps(base()).replace('name = "t"', 'name = "t\nbroken = [1, 2')
    f = write(tmp_path, text)
    with pytest.raises(SceneError) as ei:
        load_scene_file(f)
    assert str(f) in str(ei.value)
    assert re.search(r"line \d+", str(ei.value))
    assert ei.value.key == ""


def test_missing_scene_file(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        load_scene_file(tmp_path / "nope.toml")


@pytest.mark.parametrize("shape_obj", [
    {"shape": "box", "size": [1.0, 1.0, 1.0], "material": "tex"},
    {"shape": "sphere", "radius": 1.0, "material": "tex"},
])
@pytest.mark.parametrize("tex_key", ["albedo", "opacity"])
def test_textured_material_on_box_or_sphere(tmp_path, shape_obj, tex_key):
    _png(tmp_path / "t.png", np.full((2, 2, 3), 100))
    d = base()
    d["materials"]["tex"] = {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}
    d["materials"]["tex"][tex_key] = "t.png"
    d["objects"].append(dict(shape_obj))
    with pytest.raises(SceneError) as ei:
        load(tmp_path, d)
    assert ei.value.key == "objects[3].material"
    assert "texture coordinates" in str(ei.value)


def test_textured_material_on_mesh_without_uvs(tmp_path):
    _write_ply(tmp_path / "m.ply", normals=False)
    _png(tmp_path / "t.png", np.full((2, 2, 3), 100))
    d = base()
    d["materials"]["tex"] = {"type": "diffuse", "albedo": "t.png"}
    d["objects"].append({"shape": "mesh", "file": "m.ply", "material": "tex"})
    with pytest.raises(SceneError) as ei:
        load(tmp_path, d)
    assert ei.value.key == "objects[3].material"


def test_mesh_unsupported_suffix(tmp_path):
    (tmp_path / "m.stl").write_text("solid x\nendsolid x\n")
    d = base()
    d["objects"].append({"shape": "mesh", "file": "m.stl", "material": "grey"})
    with pytest.raises(SceneError) as ei:
        load(tmp_path, d)
    assert ei.value.key == "objects[3].file"


def test_library_name_unknown_lists_names():
    with pytest.raises(SceneError) as ei:
        load_scene("no_such_scene")
    for n in library_names():
        assert n in str(ei.value)
    with pytest.raises(SceneError):
        library_path("no_such_scene")


# --------------------------------------------------------------------------
# library


LIBRARY = ["directional_cube", "grazing", "point_ring", "spot_cube", "thin_caster"]


def test_library_names():
    assert set(LIBRARY) <= set(library_names())


@pytest.mark.parametrize("name", LIBRARY)
def test_library_scene_loads(name):
    s = load_scene(name)
    assert s.name == name
    assert s.description
    assert s.camera.resolution == (512, 512)
    assert len(s.lights) >= 1
    assert 0 < s.camera.near < s.camera.far
    # every object is in front of the camera and the floor is in view
    r, u, f = s.camera.basis()
    floor = s.objects[0]
    assert floor.shape == "plane"
    c = floor.mesh.vertices.mean(axis=0)
    assert (c - s.camera.position) @ f > 0
    # the scene via path gives the same thing
    s2 = load_scene(library_path(name))
    np.testing.assert_array_equal(s2.bounds, s.bounds)
    assert load_scene(str(library_path(name))).name == name


def test_spot_cube_matches_example():
    s = load_scene("spot_cube")
    np.testing.assert_array_equal(s.camera.position, [0.0, 6.7, 7.9])
    (light,) = s.lights
    assert isinstance(light, SpotLight) and light.cutoff == 45.0
    np.testing.assert_array_equal(light.position, [3.0, 5.5, 1.5])
    assert [o.shape for o in s.objects] == ["plane", "box", "sphere"]
    np.testing.assert_allclose(s.objects[2].mesh.vertices.mean(axis=0), [1.1, 0.7, -0.3], atol=1e-9)


def test_library_light_geometry():
    g = load_scene("grazing")
    (d,) = [light for light in g.lights if isinstance(light, DirectionalLight)]
    assert math.degrees(math.acos(-d.direction[1])) > 80
    dc = load_scene("directional_cube")
    (d,) = dc.lights
    assert 45 <= math.degrees(math.acos(-d.direction[1])) <= 60
    pr = load_scene("point_ring")
    (p,) = pr.lights
    assert isinstance(p, PointLight) and p.position[1] < 2
    tc = load_scene("thin_caster")
    plate = tc.objects[1]
    assert plate.shape == "box"
    ext = plate.mesh.vertices.max(axis=0) - plate.mesh.vertices.min(axis=0)
    assert ext[1] == pytest.approx(0.03)
    assert plate.mesh.vertices[:, 1].min() == pytest.approx(0.06)


# --------------------------------------------------------------------------
# transforms


def test_transform_order_hand_computed(tmp_path):
    d = base()
    d["objects"] = [
        {
            "shape": "plane",
            "size": [2.0, 4.0],
            "material": "grey",
            "translate": [10.0, 20.0, 30.0],
            "rotate": [90.0, 90.0, 90.0],
            "scale": [2.0, 3.0, 4.0],
        }
    ]
    d["camera"]["position"] = [0.0, 0.0, 100.0]
    d["camera"]["look_at"] = [10.0, 20.0, 30.0]
    s = load(tmp_path, d)
    o = s.objects[0]
    # (0, 1, 0): S -> (0, 3, 0); Rx90 -> (0, 0, 3); Ry90 -> (3, 0, 0); Rz90 -> (0, 3, 0); T -> (10, 23, 30)
    np.testing.assert_allclose(o.transform @ [0.0, 1.0, 0.0, 1.0], [10.0, 23.0, 30.0, 1.0], atol=1e-12)
    # corner (1, 0, 2): S -> (2, 0, 8); Rx90 -> (2, -8, 0); Ry90 -> (0, -8, -2); Rz90 -> (8, 0, -2); T
    dist = np.linalg.norm(o.mesh.vertices - [18.0, 20.0, 28.0], axis=1)
    assert dist.min() < 1e-12
    # the normal +y: Rx90 -> +z; Ry90 -> +x; Rz90 -> +y
    np.testing.assert_allclose(o.mesh.normals, np.tile([0.0, 1.0, 0.0], (6, 1)), atol=1e-12)
    np.testing.assert_allclose(o.mesh.face_normals(), np.tile([0.0, 1.0, 0.0], (2, 1)), atol=1e-12)


def test_transform_matrix_explicit():
    m = object_to_world([1.0, 2.0, 3.0], [30.0, 40.0, 50.0], [2.0, 3.0, 4.0])

    def rx(a):
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    t = np.eye(4)
    t[:3, 3] = [1, 2, 3]
    r = np.eye(4)
    r[:3, :3] = rz(50) @ ry(40) @ rx(30)
    sc = np.diag([2.0, 3.0, 4.0, 1.0])
    np.testing.assert_allclose(m, t @ r @ sc, atol=1e-14)
    # scalar scale
    np.testing.assert_allclose(object_to_world(scale=2.0)[:3, :3], 2 * np.eye(3))


def test_scale_forms(tmp_path):
    for scale in (2.0, 2, [2.0], [2.0, 2.0, 2.0]):
        d = base()
        d["objects"][1]["scale"] = scale
        s = load(tmp_path, d)
        ext = np.ptp(s.objects[1].mesh.vertices, axis=0)
        np.testing.assert_allclose(ext, [2.0, 2.0, 2.0])


def test_nonuniform_scale_normals(tmp_path):
    d = base()
    d["objects"][1].update(scale=[1.0, 3.0, 0.5], rotate=[20.0, 35.0, -10.0])
    d["objects"][2].update(scale=[1.0, 2.0, 1.0], rotate=[0.0, 0.0, 30.0], translate=[0.0, 0.0, 0.0])
    s = load(tmp_path, d)
    box = s.objects[1].mesh
    # flat: every corner carries the (world) face normal
    np.testing.assert_allclose(box.normals[box.faces], np.repeat(box.face_normals()[:, None], 3, axis=1), atol=1e-12)
    sph = s.objects[2].mesh
    np.testing.assert_allclose(np.linalg.norm(sph.normals, axis=1), 1.0)
    # ellipsoid normal: inverse transpose of the unit sphere normal
    m = s.objects[2].transform[:3, :3]
    p_obj = sph.vertices @ np.linalg.inv(m).T
    n_exp = p_obj @ np.linalg.inv(m)
    n_exp /= np.linalg.norm(n_exp, axis=1, keepdims=True)
    np.testing.assert_allclose(sph.normals, n_exp, atol=1e-12)


def test_negative_determinant_keeps_winding():
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    f = np.array([[0, 1, 2]])
    n = np.array([[0.0, 0.0, 1.0]] * 3)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    v2, f2, n2 = transform_geometry(mirror, v, f, n)
    t = v2[f2[0]]
    g = np.cross(t[1] - t[0], t[2] - t[0])
    assert g @ n2[0] > 0
    np.testing.assert_allclose(n2, [[0.0, 0.0, -1.0]] * 3)


angles = st.floats(-720.0, 720.0, allow_nan=False, allow_infinity=False)
scales = st.floats(0.05, 20.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.tuples(angles, angles, angles))
def test_rotation_orthonormal(rot):
    r = rotation_matrix(rot)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(angles, angles, angles),
    st.tuples(scales, scales, scales),
    st.tuples(*[st.floats(-1e3, 1e3, allow_nan=False)] * 3),
    st.booleans(),
)
def test_flat_normals_stay_perpendicular(rot, scale, trans, mirror):
    m = object_to_world(trans, rot, scale)
    if mirror:
        m = m @ np.diag([-1.0, 1.0, 1.0, 1.0])
    rng = np.random.default_rng(0)
    v = rng.normal(size=(12, 3))
    f = np.arange(12).reshape(4, 3)
    t = v[f]
    fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    n = np.repeat(fn, 3, axis=0)
    v2, f2, n2 = transform_geometry(m, v, f, n)
    np.testing.assert_allclose(np.linalg.norm(n2, axis=1), 1.0, atol=1e-12)
    t2 = v2[f2]
    e1 = t2[:, 1] - t2[:, 0]
    e2 = t2[:, 2] - t2[:, 0]
    nf = n2[f2[:, 0]]
    scale_len = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    assert np.all(np.abs((nf * e1).sum(1)) <= 1e-9 * np.linalg.norm(e1, axis=1))
    assert np.all(np.abs((nf * e2).sum(1)) <= 1e-9 * np.linalg.norm(e2, axis=1))
    g = np.cross(e1, e2)
    assert np.all((g * nf).sum(1) > 0.5 * np.linalg.norm(g, axis=1) - 1e-12 * scale_len)


# --------------------------------------------------------------------------
# shapes: uv, flat vs smooth, winding


def test_plane_uv_convention(tmp_path):
    d = base()
    d["objects"][0].update(size=[2.0, 4.0], translate=[5.0, 1.0, -3.0], rotate=[0.0, 30.0, 0.0])
    s = load(tmp_path, d)
    m = s.objects[0].mesh
    assert m.vertices.shape == (6, 3) and m.faces.shape == (2, 3)
    local = (m.vertices - s.objects[0].transform[:3, 3]) @ s.objects[0].transform[:3, :3]  # inverse rotation
    np.testing.assert_allclose(m.uvs[:, 0], local[:, 0] / 2.0 + 0.5, atol=1e-12)
    np.testing.assert_allclose(m.uvs[:, 1], 0.5 - local[:, 2] / 4.0, atol=1e-12)
    # the corner at +x, -z is (u, v) = (1, 1)
    k = np.flatnonzero((local[:, 0] > 0) & (local[:, 2] < 0))
    np.testing.assert_allclose(m.uvs[k], [[1.0, 1.0]] * len(k))
    assert s.objects[1].mesh.uvs is None and s.objects[2].mesh.uvs is None


def test_flat_and_smooth_normals(tmp_path):
    s = load(tmp_path, base())
    plane, box, sphere = (o.mesh for o in s.objects)
    np.testing.assert_allclose(plane.face_normals(), [[0.0, 1.0, 0.0]] * 2)
    np.testing.assert_allclose(plane.normals, [[0.0, 1.0, 0.0]] * 6)
    # box: unwelded, outward, CCW
    assert box.vertices.shape == (36, 3) and box.faces.shape == (12, 3)
    assert len(np.unique(box.faces)) == 36
    np.testing.assert_allclose(box.normals[box.faces], np.repeat(box.face_normals()[:, None], 3, axis=1), atol=1e-15)
    centre = np.array([0.0, 0.5, 0.0])
    tc = box.vertices[box.faces].mean(axis=1)
    assert np.all(((tc - centre) * box.face_normals()).sum(1) > 0)
    # sphere: welded, smooth normals = normalised position, outward winding
    c = np.array([1.0, 0.5, 0.0])
    np.testing.assert_allclose(sphere.normals, (sphere.vertices - c) / 0.5, atol=1e-12)
    assert len(sphere.vertices) < 3 * len(sphere.faces)
    tc = sphere.vertices[sphere.faces].mean(axis=1)
    assert np.all(((tc - c) * sphere.face_normals()).sum(1) > 0)
    assert sphere.faces.shape == (20 * 4, 3)  # subdivisions = 1


def test_sphere_default_subdivisions(tmp_path):
    d = base()
    del d["objects"][2]["subdivisions"]
    s = load(tmp_path, d)
    assert s.objects[2].mesh.faces.shape == (20 * 4**4, 3)


def test_casts_shadows_flags(tmp_path):
    d = base()
    d["objects"][1]["casts_shadows"] = False
    d["lights"][0]["casts_shadows"] = False
    s = load(tmp_path, d)
    assert s.objects[1].casts_shadows is False and s.objects[0].casts_shadows is True
    assert s.lights[0].casts_shadows is False and s.lights[1].casts_shadows is True


# --------------------------------------------------------------------------
# mesh files

_TRI_V = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
_TRI_F = np.array([[0, 1, 2], [0, 2, 3]])
_TRI_N = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.8, 0.6], [0.6, 0.8, 0.0]])


def _write_ply(path, normals: bool):
    props = "property float x\nproperty float y\nproperty float z\n"
    if normals:
        props += "property float nx\nproperty float ny\nproperty float nz\n"
    lines = ["ply", "format ascii 1.0", f"element vertex {len(_TRI_V)}", props.rstrip("\n"),
             f"element face {len(_TRI_F)}", "property list uchar int vertex_indices", "end_header"]
    for v, n in zip(_TRI_V, _TRI_N):
        lines.append(" ".join(f"{x:g}" for x in (list(v) + (list(n) if normals else []))))
    for f in _TRI_F:
        lines.append("3 " + " ".join(str(i) for i in f))
    path.write_text("\n".join(lines) + "\n")
    return path


def _mesh_scene(tmp_path, file, material="grey", **extra):
    d = base()
    d["objects"] = [{"shape": "mesh", "file": file, "material": material, **extra}]
    return load(tmp_path, d)


def test_ply_without_normals_is_flat(tmp_path):
    _write_ply(tmp_path / "m.ply", normals=False)
    s = _mesh_scene(tmp_path, "m.ply", translate=[0.0, 1.0, 0.0])
    m = s.objects[0].mesh
    assert m.vertices.shape == (6, 3)
    np.testing.assert_allclose(m.normals, [[0.0, 1.0, 0.0]] * 6, atol=1e-12)
    np.testing.assert_allclose(m.face_normals(), [[0.0, 1.0, 0.0]] * 2, atol=1e-12)
    assert m.uvs is None
    assert s.mesh_files == ((tmp_path / "m.ply").resolve(),)
    assert (tmp_path / "m.ply").resolve() in s.files()


def test_ply_flat_not_trimesh_computed(tmp_path):
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=1)
    ico.export(tmp_path / "ico.ply")  # positions and faces only
    assert b"nx" not in (tmp_path / "ico.ply").read_bytes()[:400]
    m = _mesh_scene(tmp_path, "ico.ply").objects[0].mesh
    assert m.vertices.shape == (3 * len(ico.faces), 3)
    np.testing.assert_allclose(m.normals[m.faces], np.repeat(m.face_normals()[:, None], 3, axis=1), atol=1e-12)


def test_ply_with_normals_is_smooth(tmp_path):
    _write_ply(tmp_path / "m.ply", normals=True)
    s = _mesh_scene(tmp_path, "m.ply", rotate=[0.0, 90.0, 0.0])
    m = s.objects[0].mesh
    assert m.vertices.shape == (4, 3)
    r = rotation_matrix([0.0, 90.0, 0.0])
    np.testing.assert_allclose(m.normals, _TRI_N @ r.T, atol=1e-6)
    np.testing.assert_allclose(m.vertices, _TRI_V @ r.T, atol=1e-12)


def test_obj_with_normals_and_uvs(tmp_path):
    text = "\n".join(
        [f"v {x:g} {y:g} {z:g}" for x, y, z in _TRI_V]
        + ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
        + [f"vn {x:g} {y:g} {z:g}" for x, y, z in _TRI_N]
        + ["f 1/1/1 2/2/2 3/3/3", "f 1/1/1 3/3/3 4/4/4"]
    )
    (tmp_path / "m.obj").write_text(text + "\n")
    _png(tmp_path / "t.png", np.full((2, 2, 3), 200))
    d = base()
    d["materials"]["tex"] = {"type": "diffuse", "albedo": "t.png"}
    d["objects"] = [{"shape": "mesh", "file": "m.obj", "material": "tex"}]
    s = load(tmp_path, d)
    m = s.objects[0].mesh
    assert m.vertices.shape == (4, 3)
    order = [int(np.argmin(np.linalg.norm(_TRI_V - v, axis=1))) for v in m.vertices]
    np.testing.assert_allclose(m.normals, _TRI_N[order], atol=1e-6)
    np.testing.assert_allclose(m.uvs, np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)[order])
    assert m.face_normals()[:, 1].min() > 0.99  # CCW seen from +y


def test_obj_without_normals_is_flat(tmp_path):
    text = "\n".join([f"v {x:g} {y:g} {z:g}" for x, y, z in _TRI_V] + ["f 1 2 3", "f 1 3 4"])
    (tmp_path / "m.obj").write_text(text + "\n")
    m = _mesh_scene(tmp_path, "m.obj").objects[0].mesh
    assert m.vertices.shape == (6, 3)
    np.testing.assert_allclose(m.normals, [[0.0, 1.0, 0.0]] * 6, atol=1e-12)


def test_obj_partial_normals_is_an_error(tmp_path):
    text = "\n".join(
        [f"v {x:g} {y:g} {z:g}" for x, y, z in _TRI_V] + ["vn 0 1 0", "f 1//1 2//1 3//1", "f 1 3 4"]
    )
    (tmp_path / "m.obj").write_text(text + "\n")
    with pytest.raises(SceneError) as ei:
        _mesh_scene(tmp_path, "m.obj")
    assert ei.value.key == "objects[0].file"


def test_glb_node_transform_and_normals(tmp_path):
    import trimesh

    flat = trimesh.Trimesh(_TRI_V, _TRI_F, process=False)
    smooth = trimesh.Trimesh(_TRI_V, _TRI_F, vertex_normals=_TRI_N, process=False)
    sc = trimesh.Scene()
    node_t = np.eye(4)
    node_t[:3, 3] = [0.0, 2.0, 0.0]
    sc.add_geometry(smooth, node_name="a", geom_name="a", transform=node_t)
    sc.export(tmp_path / "smooth.glb")
    sc2 = trimesh.Scene()
    sc2.add_geometry(flat, node_name="b", geom_name="b", transform=node_t)
    sc2.export(tmp_path / "flat.glb")

    m = _mesh_scene(tmp_path, "smooth.glb", translate=[1.0, 0.0, 0.0]).objects[0].mesh
    assert m.vertices.shape == (4, 3)
    order = [int(np.argmin(np.linalg.norm(_TRI_V + [1.0, 2.0, 0.0] - v, axis=1))) for v in m.vertices]
    np.testing.assert_allclose(m.vertices, _TRI_V[order] + [1.0, 2.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(m.normals, _TRI_N[order], atol=1e-6)

    m = _mesh_scene(tmp_path, "flat.glb").objects[0].mesh
    assert m.vertices.shape == (6, 3)
    np.testing.assert_allclose(m.vertices[:, 1], 2.0, atol=1e-6)
    np.testing.assert_allclose(m.normals, [[0.0, 1.0, 0.0]] * 6, atol=1e-6)


def test_glb_uvs(tmp_path):
    import trimesh
    from trimesh.visual import TextureVisuals

    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    mesh = trimesh.Trimesh(_TRI_V, _TRI_F, process=False, visual=TextureVisuals(uv=uv))
    mesh.export(tmp_path / "uv.glb")
    m = _mesh_scene(tmp_path, "uv.glb").objects[0].mesh
    assert m.uvs is not None
    # flat: unwelded corners keep their uv (v = 1 at -z, as for planes)
    np.testing.assert_allclose(m.uvs[:, 1], -m.vertices[:, 2], atol=1e-6)
    np.testing.assert_allclose(m.uvs[:, 0], m.vertices[:, 0], atol=1e-6)


def test_corrupt_mesh_file(tmp_path):
    (tmp_path / "bad.glb").write_bytes(b"not a glb at all")
    with pytest.raises(SceneError) as ei:
        _mesh_scene(tmp_path, "bad.glb")
    assert ei.value.key == "objects[0].file"


# --------------------------------------------------------------------------
# textures


def test_srgb_decoding_and_orientation(tmp_path):
    img = np.zeros((2, 3, 3), np.uint8)
    img[0] = [255, 0, 0]  # top row red
    img[1] = [128, 128, 128]
    _png(tmp_path / "a.png", img)
    d = base()
    d["materials"]["grey"]["albedo"] = "a.png"
    s = load(tmp_path, d.copy() | {"objects": [d["objects"][0]]})
    tex = s.materials["grey"].albedo
    assert tex.kind == "color" and tex.data.dtype == np.float32
    assert tex.data.shape == (2, 3, 3)
    np.testing.assert_allclose(tex.data[0, 0], [1.0, 0.0, 0.0], atol=1e-6)
    x = 128 / 255
    expected = ((x + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(tex.data[1, 1], [expected] * 3, atol=1e-5)
    assert tex.path == (tmp_path / "a.png")
    assert tex.path in s.files()


def test_rgba_colour_texture_not_premultiplied(tmp_path):
    img = np.zeros((1, 1, 4), np.uint8)
    img[..., :3] = 255
    img[..., 3] = 128
    _png(tmp_path / "ra.png", img)
    d = base()
    d["materials"]["grey"]["albedo"] = "ra.png"
    d["objects"] = [d["objects"][0]]
    tex = load(tmp_path, d).materials["grey"].albedo
    assert tex.data.shape == (1, 1, 3)
    np.testing.assert_allclose(tex.data, 1.0, atol=1e-6)


def test_grey_colour_texture_expands(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((2, 2), 64, np.uint8), mode="L").save(tmp_path / "g.png")
    d = base()
    d["materials"]["grey"]["albedo"] = "g.png"
    d["objects"] = [d["objects"][0]]
    tex = load(tmp_path, d).materials["grey"].albedo
    assert tex.data.shape == (2, 2, 3)


def test_data_textures_linear_channel0(tmp_path):
    img = np.zeros((2, 2, 4), np.uint8)
    img[..., 0] = 128
    img[..., 1] = 10
    img[..., 3] = 255
    _png(tmp_path / "o.png", img)
    _png(tmp_path / "s.png", img[..., :3])
    d = base()
    d["materials"]["g"] = {"type": "glossy", "albedo": [0.5, 0.5, 0.5], "specular": "s.png", "roughness": 0.3, "opacity": "o.png"}
    d["objects"] = [{"shape": "plane", "size": [1.0, 1.0], "material": "g"}]
    m = load(tmp_path, d).materials["g"]
    for tex in (m.opacity, m.specular):
        assert tex.kind == "data"
        assert tex.data.shape == (2, 2, 1)
        np.testing.assert_allclose(tex.data, 128 / 255, atol=1e-6)
    assert m.roughness == 0.3


def test_float_texture_is_linear(tmp_path):
    import OpenImageIO as oiio

    data = np.array([[[0.25, 2.0, 0.5]]], np.float32)
    out = oiio.ImageOutput.create(str(tmp_path / "e.exr"))
    out.open(str(tmp_path / "e.exr"), oiio.ImageSpec(1, 1, 3, oiio.FLOAT))
    out.write_image(data)
    out.close()
    d = base()
    d["materials"]["glow"] = {"type": "emissive", "radiance": "e.exr"}
    d["objects"] = [{"shape": "plane", "size": [1.0, 1.0], "material": "glow"}]
    m = load(tmp_path, d).materials["glow"]
    np.testing.assert_allclose(m.radiance.data, data)
    # as an albedo, 2.0 is out of range
    d["materials"]["glow"] = {"type": "diffuse", "albedo": "e.exr"}
    with pytest.raises(SceneError) as ei:
        load(tmp_path, d)
    assert ei.value.key == "materials.glow.albedo"


def test_nan_texture_is_an_error(tmp_path):
    import OpenImageIO as oiio

    data = np.array([[[np.nan]]], np.float32)
    out = oiio.ImageOutput.create(str(tmp_path / "n.exr"))
    out.open(str(tmp_path / "n.exr"), oiio.ImageSpec(1, 1, 1, oiio.FLOAT))
    out.write_image(data)
    out.close()
    d = base()
    d["materials"]["grey"]["opacity"] = "n.exr"
    d["objects"] = [d["objects"][0]]
    with pytest.raises(SceneError) as ei:
        load(tmp_path, d)
    assert ei.value.key == "materials.grey.opacity"


def test_unreadable_texture(tmp_path):
    (tmp_path / "x.png").write_bytes(b"garbage")
    d = base()
    d["materials"]["grey"]["albedo"] = "x.png"
    d["objects"] = [d["objects"][0]]
    with pytest.raises(SceneError) as ei:
        load(tmp_path, d)
    assert ei.value.key == "materials.grey.albedo"


def test_pillow_fallback_matches(tmp_path):
    img = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4) * 10
    _png(tmp_path / "p.png", img)
    data, is8 = read_image_pillow(tmp_path / "p.png")
    assert is8
    np.testing.assert_allclose(data, img / 255.0, atol=1e-7)


def test_constant_values(tmp_path):
    d = base()
    d["materials"]["g"] = {"type": "glossy", "albedo": [0.1, 0.2, 0.3], "specular": 0.25, "roughness": 1}
    d["materials"]["m"] = {"type": "mirror"}
    d["materials"]["e"] = {"type": "emissive", "radiance": [10, 20, 30]}
    s = load(tmp_path, d)
    g = s.materials["g"]
    np.testing.assert_array_equal(g.specular, [0.25])
    assert g.roughness == 1.0
    assert s.materials["m"].type == "mirror"
    np.testing.assert_array_equal(s.materials["e"].radiance, [10.0, 20.0, 30.0])


# --------------------------------------------------------------------------
# near / far


def _box_scene(**camera):
    d = base()
    d["camera"] = {"position": [0.0, 0.0, 10.0], "look_at": [0.0, 0.0, 0.0], "fov_y": 40.0, "resolution": [8, 8], **camera}
    d["objects"] = [{"shape": "box", "size": [2.0, 2.0, 2.0], "material": "grey"}]
    return d


def test_near_far_fitted(tmp_path):
    c = load(tmp_path, _box_scene()).camera
    assert c.far == pytest.approx(1.01 * 11.0)
    assert c.near == pytest.approx(4.5)


def test_near_far_given(tmp_path):
    c = load(tmp_path, _box_scene(near=0.5, far=100.0)).camera
    assert (c.near, c.far) == (0.5, 100.0)
    c = load(tmp_path, _box_scene(near=1.0)).camera
    assert c.near == 1.0 and c.far == pytest.approx(11.11)
    c = load(tmp_path, _box_scene(far=50.0)).camera
    assert c.far == 50.0 and c.near == pytest.approx(4.5)


def test_near_far_only_one_given_conflict(tmp_path):
    with pytest.raises(SceneError) as ei:
        load(tmp_path, _box_scene(near=20.0))
    assert ei.value.key == "camera.near"
    with pytest.raises(SceneError) as ei:
        load(tmp_path, _box_scene(far=3.0))
    assert ei.value.key == "camera.far"
    with pytest.raises(SceneError) as ei:
        load(tmp_path, _box_scene(near=5.0, far=5.0))
    assert ei.value.key == "camera.far"


def test_near_far_camera_inside():
    near, far = fit_near_far(np.array([[-5.0, -5.0, -5.0], [5.0, 5.0, 5.0]]), [0.0, 0.0, 0.0], [0.0, 0.0, -1.0])
    assert far == pytest.approx(5.05)
    assert near == pytest.approx(1e-3 * 5.05)
    near, far = fit_near_far(np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]), [0.0, 0.0, 10.0], [0.0, 0.0, 1.0])
    assert far == 1e-3 and near == pytest.approx(1e-6)


# --------------------------------------------------------------------------
# translated


def test_translated(tmp_path):
    s = load(tmp_path, base())
    off = np.array([1e5, -2e5, 3e5])
    t = s.translated(off)
    assert isinstance(t, Scene) and t.name == s.name
    np.testing.assert_array_equal(t.camera.position, s.camera.position + off)
    np.testing.assert_array_equal(t.camera.look_at, s.camera.look_at + off)
    np.testing.assert_array_equal(t.camera.up, s.camera.up)
    assert (t.camera.near, t.camera.far) == (s.camera.near, s.camera.far)
    np.testing.assert_array_equal(t.lights[0].position, s.lights[0].position + off)
    np.testing.assert_array_equal(t.lights[0].look_at, s.lights[0].look_at + off)
    assert t.lights[0].cutoff == s.lights[0].cutoff
    np.testing.assert_array_equal(t.lights[1].position, s.lights[1].position + off)
    np.testing.assert_array_equal(t.lights[2].direction, s.lights[2].direction)
    for a, b in zip(s.objects, t.objects):
        np.testing.assert_array_equal(b.mesh.vertices, a.mesh.vertices + off)
        np.testing.assert_array_equal(b.mesh.normals, a.mesh.normals)
        np.testing.assert_array_equal(b.mesh.faces, a.mesh.faces)
        np.testing.assert_allclose(b.transform[:3, 3], a.transform[:3, 3] + off)
        np.testing.assert_array_equal(b.transform[:3, :3], a.transform[:3, :3])
        assert b.index == a.index and b.material == a.material
        assert not b.mesh.vertices.flags.writeable
    np.testing.assert_allclose(t.bounds, s.bounds + off)
    assert t.lights[0].type == "spot"
    # the original is untouched
    np.testing.assert_array_equal(s.objects[0].mesh.vertices.mean(axis=0), [0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        s.translated([1.0, 2.0])


def test_import_is_light():
    import subprocess
    import sys

    code = "import sys, texval.scenes; print('trimesh' in sys.modules, 'colour' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
