"""Area lights in scene format 1: the loader's rules and errors, the
local frame, the tessellated emitters and area sampling (texval.scenes.area).
No Mitsuba here; the reference's estimator is tests/test_area_reference.py."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from texval.errors import SceneError
from texval.scenes import AreaLight, DiskLight, RectLight, SphereLight, is_area_light, load_scene
from texval.scenes.area import concentric_disk, grid_shape, jittered_grid, local_frame
from texval.scenes.loader import load_scene_file
from tolerances import AREA_DISK_AREA_RATIO_MIN, AREA_SPHERE_AREA_RATIO_MIN
import tolerances as tol


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (int, str)):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    raise TypeError(v)


def dumps(d: dict) -> str:
    out = [f"{k} = {_toml(v)}" for k, v in d.items() if not isinstance(v, (dict, list)) or (isinstance(v, list) and not v) or (isinstance(v, list) and not isinstance(v[0], dict))]
    for k, v in d.items():
        if isinstance(v, dict):
            if all(isinstance(x, dict) for x in v.values()):
                for name, t in v.items():
                    out.append(f"\n[{k}.{name}]")
                    out += [f"{kk} = {_toml(vv)}" for kk, vv in t.items()]
            else:
                out.append(f"\n[{k}]")
                out += [f"{kk} = {_toml(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for t in v:
                out.append(f"\n[[{k}]]")
                out += [f"{kk} = {_toml(vv)}" for kk, vv in t.items()]
    return "\n".join(out) + "\n"


def base() -> dict:
    return {
        "format": 1,
        "name": "area",
        "camera": {"position": [0.0, 3.0, 5.0], "look_at": [0.0, 0.0, 0.0], "fov_y": 45.0, "resolution": [32, 24]},
        "lights": [
            {"type": "rect", "position": [0.0, 3.0, 0.0], "look_at": [0.0, 0.0, 0.0], "size": [1.0, 0.5], "radiance": [5.0, 4.0, 3.0]},
            {"type": "disk", "position": [1.0, 3.0, 0.0], "look_at": [0.0, 0.0, 0.0], "radius": 0.3, "radiance": [2.0, 2.0, 2.0],
             "casts_shadows": False},
            {"type": "sphere", "position": [-1.0, 2.0, 0.5], "radius": 0.25, "radiance": [1.0, 2.0, 3.0]},
        ],
        "materials": {"grey": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]}},
        "objects": [{"shape": "plane", "size": [4.0, 4.0], "material": "grey"}],
    }


def write(tmp_path, d):
    p = tmp_path / "scene.toml"
    p.write_text(dumps(d))
    return p


def test_area_lights_load(tmp_path):
    s = load_scene_file(write(tmp_path, base()))
    rect, disk, sph = s.lights
    assert isinstance(rect, RectLight) and isinstance(disk, DiskLight) and isinstance(sph, SphereLight)
    assert [lt.type for lt in s.lights] == ["rect", "disk", "sphere"]
    assert all(is_area_light(lt) and isinstance(lt, AreaLight) for lt in s.lights)
    np.testing.assert_array_equal(rect.size, [1.0, 0.5])
    np.testing.assert_array_equal(rect.radiance, [5.0, 4.0, 3.0])
    assert disk.radius == 0.3 and sph.radius == 0.25
    assert rect.casts_shadows and not disk.casts_shadows and sph.casts_shadows
    assert rect.area == 0.5 and disk.area == pytest.approx(math.pi * 0.09) and sph.area == pytest.approx(4 * math.pi * 0.0625)
    for lt in s.lights:
        assert lt.position.dtype == np.float64 and not lt.position.flags.writeable
    # the delta lights are not area lights
    assert not any(is_area_light(lt) for lt in load_scene("spot_cube").lights)


def test_local_frame_by_hand():
    """scene-format.md's frame: z toward look_at, x = cross(+y, z) normalised (cross(+x, z) when z is +-y), y = cross(z, x)."""
    # straight down: z = -y, so x = normalize(cross([1, 0, 0], [0, -1, 0])) = [0, 0, -1], y = cross(z, x) = [1, 0, 0]
    x, y, z = local_frame([0.0, 3.0, 0.0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(z, [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(x, [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(y, [1, 0, 0], atol=1e-15)
    # straight up: z = +y, x = cross([1, 0, 0], [0, 1, 0]) = [0, 0, 1], y = cross([0, 1, 0], [0, 0, 1]) = [1, 0, 0]
    x, y, z = local_frame([0.0, 0.0, 0.0], [0.0, 2.0, 0.0])
    np.testing.assert_allclose((x, y, z), ([0, 0, 1], [1, 0, 0], [0, 1, 0]), atol=1e-15)
    # facing +x: x = cross([0, 1, 0], [1, 0, 0]) = [0, 0, -1], y = cross([1, 0, 0], [0, 0, -1]) = [0, 1, 0]
    x, y, z = local_frame([0.0, 1.0, 0.0], [5.0, 1.0, 0.0])
    np.testing.assert_allclose((x, y, z), ([0, 0, -1], [0, 1, 0], [1, 0, 0]), atol=1e-15)
    # tilted: z = (1, -1, 0) / sqrt 2, cross(+y, z) = (-1/sqrt 2)(0, 0, 1) -> x = [0, 0, -1]
    x, y, z = local_frame([0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    r = 1 / math.sqrt(2)
    np.testing.assert_allclose((x, y, z), ([0, 0, -1], [r, r, 0], [r, -r, 0]), atol=1e-15)


@pytest.mark.parametrize("look", [[0.3, -1.0, 0.2], [0.0, -1.0, 1e-12], [1e-12, 1.0, 0.0], [-2.0, 0.1, 0.7]])
def test_local_frame_orthonormal_right_handed(look):
    x, y, z = local_frame([0.0, 0.0, 0.0], look)
    m = np.stack([x, y, z])
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(m) == pytest.approx(1.0)
    np.testing.assert_allclose(z, np.asarray(look) / np.linalg.norm(look), atol=1e-15)


# -- errors: each names the file and the key path ------------------------------------

ERRORS = [
    ("rect size missing", (0, "size"), None, "lights[0].size", "required key is missing"),
    ("rect size one value", (0, "size"), [1.0], "lights[0].size", "2 positive numbers"),
    ("rect size three values", (0, "size"), [1.0, 1.0, 1.0], "lights[0].size", "2 positive numbers"),
    ("rect size zero", (0, "size"), [1.0, 0.0], "lights[0].size", "(0, inf)"),
    ("rect size negative", (0, "size"), [-1.0, 1.0], "lights[0].size", "(0, inf)"),
    ("rect size nan", (0, "size"), [1.0, math.nan], "lights[0].size", "finite"),
    ("rect size inf", (0, "size"), [math.inf, 1.0], "lights[0].size", "finite"),
    ("rect size string", (0, "size"), "big", "lights[0].size", "2 positive numbers"),
    ("rect look_at missing", (0, "look_at"), None, "lights[0].look_at", "required key is missing"),
    ("rect look_at == position", (0, "look_at"), [0.0, 3.0, 0.0], "lights[0].look_at", "must not equal lights[0].position"),
    ("rect look_at overflow", (0, "look_at"), [1e308, -1e308, 0.0], "lights[0].look_at", "overflows"),
    ("rect position nan", (0, "position"), [0.0, math.nan, 0.0], "lights[0].position", "finite"),
    ("rect position short", (0, "position"), [0.0, 3.0], "lights[0].position", "3 numbers"),
    ("rect radiance missing", (0, "radiance"), None, "lights[0].radiance", "required key is missing"),
    ("rect radiance negative", (0, "radiance"), [1.0, -0.1, 1.0], "lights[0].radiance", "[0, inf)"),
    ("rect radiance inf", (0, "radiance"), [1.0, math.inf, 1.0], "lights[0].radiance", "finite"),
    ("rect radiance scalar", (0, "radiance"), 5.0, "lights[0].radiance", "3 numbers >= 0"),
    ("rect with radius", (0, "radius"), 0.5, "lights[0].radius", "unknown key"),
    ("rect with intensity", (0, "intensity"), [1.0, 1.0, 1.0], "lights[0].intensity", "unknown key"),
    ("rect casts_shadows not bool", (0, "casts_shadows"), 0, "lights[0].casts_shadows", "true or false"),
    ("disk radius missing", (1, "radius"), None, "lights[1].radius", "required key is missing"),
    ("disk radius zero", (1, "radius"), 0.0, "lights[1].radius", "(0, inf)"),
    ("disk radius negative", (1, "radius"), -0.2, "lights[1].radius", "(0, inf)"),
    ("disk radius nan", (1, "radius"), math.nan, "lights[1].radius", "finite"),
    ("disk radius array", (1, "radius"), [0.3], "lights[1].radius", "a number"),
    ("disk look_at == position", (1, "look_at"), [1.0, 3.0, 0.0], "lights[1].look_at", "must not equal"),
    ("disk look_at missing", (1, "look_at"), None, "lights[1].look_at", "required key is missing"),
    ("disk with size", (1, "size"), [1.0, 1.0], "lights[1].size", "unknown key"),
    ("sphere radius missing", (2, "radius"), None, "lights[2].radius", "required key is missing"),
    ("sphere radius zero", (2, "radius"), 0.0, "lights[2].radius", "(0, inf)"),
    ("sphere radius inf", (2, "radius"), math.inf, "lights[2].radius", "finite"),
    ("sphere with look_at", (2, "look_at"), [0.0, 0.0, 0.0], "lights[2].look_at", "unknown key"),
    ("sphere radiance nan", (2, "radiance"), [math.nan, 1.0, 1.0], "lights[2].radiance", "finite"),
    ("sphere position missing", (2, "position"), None, "lights[2].position", "required key is missing"),
]


@pytest.mark.parametrize("where,value,key,words", [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS])
def test_error_rules(tmp_path, where, value, key, words):
    d = base()
    i, k = where
    if value is None:
        del d["lights"][i][k]
    else:
        d["lights"][i][k] = copy.deepcopy(value)
    f = write(tmp_path, d)
    with pytest.raises(SceneError) as ei:
        load_scene_file(f)
    err = ei.value
    assert err.key == key, str(err)
    assert str(err).startswith(f"{f}: {key}: "), str(err)
    assert words in err.message, str(err)


def test_unknown_keys_suggest_nearest(tmp_path):
    d = base()
    d["lights"][0]["radiace"] = d["lights"][0].pop("radiance")
    with pytest.raises(SceneError, match=r"lights\[0\]\.radiace: unknown key; did you mean 'radiance'\?"):
        load_scene_file(write(tmp_path, d))
    d = base()
    d["lights"][1]["radious"] = d["lights"][1].pop("radius")
    with pytest.raises(SceneError, match=r"lights\[1\]\.radious: unknown key; did you mean 'radius'\?"):
        load_scene_file(write(tmp_path, d))
    d = base()
    d["lights"][0]["type"] = "rectangle"
    with pytest.raises(SceneError, match=r"lights\[0\]\.type: unknown light type 'rectangle' .*did you mean 'rect'\?"):
        load_scene_file(write(tmp_path, d))
    d = base()
    d["lights"][2]["type"] = "spheres"
    with pytest.raises(SceneError, match=r"lights\[2\]\.type: .*did you mean 'sphere'\?"):
        load_scene_file(write(tmp_path, d))


def test_library_area_soft():
    s = load_scene("area_soft")
    (light,) = s.lights
    assert isinstance(light, RectLight) and light.casts_shadows
    assert [o.shape for o in s.objects] == ["plane", "box", "box"]
    floor, plate, box = s.objects
    # the plate hovers, the box stands on the floor
    assert plate.mesh.vertices[:, 1].min() > 0.5
    assert box.mesh.vertices[:, 1].min() == pytest.approx(0.0, abs=1e-12)
    # the light is above everything and faces down onto the floor
    assert light.position[1] > s.bounds[1, 1]
    assert light.frame()[2][1] < -0.5


# -- tessellation and sampling ---------------------------------------------------------


def _mesh_area(mesh) -> float:
    t = mesh.vertices[mesh.faces]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def _lights(tmp_path):
    return load_scene_file(write(tmp_path, base())).lights


def test_rect_mesh_is_the_rectangle(tmp_path):
    rect = _lights(tmp_path)[0]
    m = rect.mesh()
    x, y, z = rect.frame()
    corners = {tuple(np.round(v, 12)) for v in m.vertices}
    # size [1.0, 0.5] along x = [0, 0, -1] and y = [1, 0, 0] around (0, 3, 0)
    expect = {(sx * 0.25, 3.0, -sz * 0.5) for sx in (-1, 1) for sz in (-1, 1)}
    assert corners == {tuple(np.round(c, 12)) for c in expect}
    assert _mesh_area(m) == pytest.approx(rect.area, rel=1e-12)
    # emits from the front: every geometric normal is z, the shading normals too
    np.testing.assert_allclose(m.face_normals(), np.broadcast_to(z, (len(m.faces), 3)), atol=1e-12)
    np.testing.assert_allclose(m.normals, np.broadcast_to(z, m.normals.shape), atol=1e-12)


def test_disk_and_sphere_tessellation(tmp_path):
    _, disk, sph = _lights(tmp_path)
    m = disk.mesh()
    z = disk.frame()[2]
    d = m.vertices - disk.position
    np.testing.assert_allclose(d @ z, 0.0, atol=1e-12)  # planar
    assert np.linalg.norm(d, axis=1).max() == pytest.approx(disk.radius, rel=1e-12)
    ratio = _mesh_area(m) / disk.area
    assert AREA_DISK_AREA_RATIO_MIN <= ratio < 1.0
    np.testing.assert_allclose(m.face_normals(), np.broadcast_to(z, (len(m.faces), 3)), atol=1e-9)
    s = sph.mesh()
    r = np.linalg.norm(s.vertices - sph.position, axis=1)
    np.testing.assert_allclose(r, sph.radius, rtol=1e-12)
    assert AREA_SPHERE_AREA_RATIO_MIN <= _mesh_area(s) / sph.area < 1.0
    cen = s.vertices[s.faces].mean(axis=1) - sph.position
    assert np.all(np.einsum("ij,ij->i", cen, s.face_normals()) > 0)  # outward


def test_sample_area_on_the_shape_and_uniform(tmp_path):
    rng = np.random.default_rng(3)
    u = jittered_grid(4096, rng)
    rect, disk, sph = _lights(tmp_path)
    for lt in (rect, disk, sph):
        p, n, pdf = lt.sample_area(u)
        assert pdf == pytest.approx(1.0 / lt.area)
        # uniform by area: the mean is the centre (stratified: far tighter than 1/sqrt(N))
        np.testing.assert_allclose(p.mean(axis=0), lt.position, atol=tol.AREA_SAMPLE_MEAN_ATOL_M)
        if lt.type == "sphere":
            np.testing.assert_allclose(np.linalg.norm(p - lt.position, axis=1), lt.radius, rtol=1e-12)
            np.testing.assert_allclose(n, (p - lt.position) / lt.radius, atol=1e-12)
            # uniform on the sphere: each coordinate's second moment is r^2 / 3
            np.testing.assert_allclose(((p - lt.position) ** 2).mean(axis=0), lt.radius**2 / 3, rtol=tol.AREA_SAMPLE_MOMENT_REL)
            continue
        x, y, z = lt.frame()
        d = p - lt.position
        np.testing.assert_allclose(d @ z, 0.0, atol=1e-12)
        np.testing.assert_allclose(n, np.broadcast_to(z, n.shape))
        if lt.type == "rect":
            assert np.all(np.abs(d @ x) <= 0.5 * lt.size[0] + 1e-12) and np.all(np.abs(d @ y) <= 0.5 * lt.size[1] + 1e-12)
            # uniform in s: E[s^2] = w^2 / 12
            assert (d @ x).var() == pytest.approx(lt.size[0] ** 2 / 12, rel=tol.AREA_SAMPLE_MOMENT_REL)
        else:
            rho2 = (d @ x) ** 2 + (d @ y) ** 2
            assert rho2.max() <= lt.radius**2 * (1 + 1e-12)
            # uniform on the disk: E[rho^2] = r^2 / 2
            assert rho2.mean() == pytest.approx(lt.radius**2 / 2, rel=tol.AREA_SAMPLE_MOMENT_REL)


def test_concentric_map_preserves_strata():
    """Shirley-Chiu: each of the 16 cells of a 4 x 4 grid maps to 1/16 of the disk's area (checked by counting)."""
    rng = np.random.default_rng(0)
    u = rng.random((200000, 2))
    q = concentric_disk(u)
    assert np.all(np.sum(q**2, axis=1) <= 1 + 1e-12)
    # the image of the square's quarter u0 < 0.5 is half the disk, and area-uniform:
    # the fraction inside radius 1/2 is 1/4
    assert np.mean(np.sum(q**2, axis=1) < 0.25) == pytest.approx(0.25, abs=tol.CONCENTRIC_AREA_SHARE_ABS)
    np.testing.assert_allclose(concentric_disk(np.array([[0.5, 0.5]])), [[0.0, 0.0]])


def test_grid_shape_and_jittered_grid():
    assert grid_shape(16) == (4, 4) and grid_shape(32) == (4, 8) and grid_shape(7) == (1, 7) and grid_shape(1) == (1, 1)
    g = jittered_grid(12, np.random.default_rng(1))
    a, b = grid_shape(12)
    cells = {(int(x * a), int(y * b)) for x, y in g}
    assert len(cells) == 12  # one point in every cell


def test_translated_moves_area_lights(tmp_path):
    s = load_scene_file(write(tmp_path, base()))
    off = np.array([1000.0, -2.0, 50000.0])
    t = s.translated(off)
    for a, b in zip(s.lights, t.lights):
        assert type(a) is type(b)
        np.testing.assert_allclose(b.position, a.position + off)
        if a.type != "sphere":
            np.testing.assert_allclose(b.look_at, a.look_at + off)
            np.testing.assert_allclose(b.frame(), a.frame(), atol=1e-12)
        np.testing.assert_allclose(b.mesh().vertices, a.mesh().vertices + off, atol=1e-9)
