"""glTF 2.0 scenes: reading, writing, the round trip, bad files, the scene cache.

The glTF files here are built by hand (:class:`GltfDoc`), not by texval's
writer, and the expectations come from the glTF specification and from
independent code: scipy's rotations, trimesh's glTF reader, the sRGB formula
written out, Mitsuba's render of a textured quad.
"""

from __future__ import annotations

import base64
import io
import json
import logging
import math
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image
from scipy.spatial.transform import Rotation

from texval.cli import main
from texval.conventions import SPOT_BEAM_FRACTION
from texval.errors import SceneError
from texval.scenes import library_names, load_scene, load_scene_file
from texval.scenes.gltf import read_gltf, scene_alpha_cutoff, write_glb
from tolerances import GLTF_FACE_NORMAL_TOL, GLTF_FLOAT32_TOL, GLTF_FLOAT64_TOL, GLTF_POSITION_TOL_M
import tolerances as tol

FLOAT, UINT, USHORT, UBYTE = 5126, 5125, 5123, 5121


# ---------------------------------------------------------------------------
# a hand-made glTF document


def col_major(m) -> list:
    return [float(x) for x in np.asarray(m, np.float64).T.reshape(-1)]


def look_matrix(position, forward, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """A node matrix whose -z is ``forward`` and +y the true up (glTF cameras and lights)."""
    f = np.asarray(forward, float) / np.linalg.norm(forward)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-9:
        r = np.cross(f, [1.0, 0.0, 0.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, position
    return m


def png_bytes(pixels: np.ndarray) -> bytes:
    buf = io.BytesIO()
    px = np.asarray(pixels, np.uint8)
    Image.fromarray(px[:, :, 0] if px.shape[2] == 1 else px).save(buf, format="PNG")
    return buf.getvalue()


class GltfDoc:
    """A glTF document assembled by hand, written as .gltf (data URI or external .bin) or .glb."""

    def __init__(self):
        self.doc = {
            "asset": {"version": "2.0"},
            "scene": 0,
            "scenes": [{"nodes": []}],
            "nodes": [],
            "meshes": [],
            "accessors": [],
            "bufferViews": [],
            "buffers": [],
            "materials": [],
        }
        self.bin = bytearray()
        self.files: dict[str, bytes] = {}

    def view(self, data: bytes) -> int:
        while len(self.bin) % 4:
            self.bin.append(0)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)})
        self.bin += data
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, arr, ctype=FLOAT, type_=None, normalized=None) -> int:
        arr = np.asarray(arr)
        dtype = {FLOAT: "<f4", UINT: "<u4", USHORT: "<u2", UBYTE: "<u1"}[ctype]
        n = 1 if arr.ndim == 1 else arr.shape[1]
        acc = {
            "bufferView": self.view(np.ascontiguousarray(arr, dtype=dtype).tobytes()),
            "componentType": ctype,
            "count": int(arr.shape[0]),
            "type": type_ or {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}[n],
        }
        if normalized is not None:
            acc["normalized"] = normalized
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def mesh(self, positions, faces=None, normals=None, uvs=None, material=None, mode=None) -> int:
        attrs = {"POSITION": self.accessor(positions)}
        pos32 = np.asarray(positions, np.float32)
        self.doc["accessors"][-1].update(min=[float(x) for x in pos32.min(axis=0)], max=[float(x) for x in pos32.max(axis=0)])
        if normals is not None:
            attrs["NORMAL"] = self.accessor(normals)
        if uvs is not None:
            attrs["TEXCOORD_0"] = self.accessor(uvs)
        prim = {"attributes": attrs}
        if faces is not None:
            prim["indices"] = self.accessor(np.asarray(faces).reshape(-1), UINT)
        if material is not None:
            prim["material"] = material
        if mode is not None:
            prim["mode"] = mode
        self.doc["meshes"].append({"primitives": [prim]})
        return len(self.doc["meshes"]) - 1

    def node(self, parent=None, **kw) -> int:
        self.doc["nodes"].append(kw)
        i = len(self.doc["nodes"]) - 1
        if parent is None:
            self.doc["scenes"][0]["nodes"].append(i)
        else:
            self.doc["nodes"][parent].setdefault("children", []).append(i)
        return i

    def material(self, **kw) -> int:
        self.doc["materials"].append(kw)
        return len(self.doc["materials"]) - 1

    def camera(self, matrix, yfov_deg=45.0, znear=0.1, zfar=None, resolution=(64, 64), parent=None, name=None) -> int:
        persp = {"yfov": math.radians(yfov_deg), "znear": znear, "aspectRatio": resolution[0] / resolution[1]}
        if zfar is not None:
            persp["zfar"] = zfar
        cam = {"type": "perspective", "perspective": persp, "extras": {"resolution": list(resolution)}}
        if name:
            cam["name"] = name
        self.doc.setdefault("cameras", []).append(cam)
        return self.node(parent, camera=len(self.doc["cameras"]) - 1, matrix=col_major(matrix))

    def light(self, type_, parent=None, node=None, **props) -> int:
        lights = self.doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})["lights"]
        lights.append({"type": type_, **props})
        used = self.doc.setdefault("extensionsUsed", [])
        if "KHR_lights_punctual" not in used:
            used.append("KHR_lights_punctual")
        return self.node(parent, extensions={"KHR_lights_punctual": {"light": len(lights) - 1}}, **(node or {}))

    def image(self, pixels, how="bufferView") -> int:
        data = png_bytes(pixels)
        im = self.doc.setdefault("images", [])
        if how == "bufferView":
            im.append({"bufferView": self.view(data), "mimeType": "image/png"})
        elif how == "datauri":
            im.append({"uri": "data:image/png;base64," + base64.b64encode(data).decode()})
        else:
            name = f"image {len(im)}.png"
            self.files[name] = data
            im.append({"uri": name.replace(" ", "%20")})
        self.doc.setdefault("textures", []).append({"source": len(im) - 1})
        return len(self.doc["textures"]) - 1

    def write(self, path: Path, container: str = "datauri") -> Path:
        path = Path(path)
        for name, data in self.files.items():
            (path.parent / name).write_bytes(data)
        doc = json.loads(json.dumps(self.doc))
        blob = bytes(self.bin)
        if container == "glb":
            doc["buffers"] = [{"byteLength": len(blob)}]
            js = json.dumps(doc).encode()
            js += b" " * (-len(js) % 4)
            blob += b"\0" * (-len(blob) % 4)
            body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
            path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
            return path
        if container == "external":
            (path.parent / f"{path.stem}.bin").write_bytes(blob)
            doc["buffers"] = [{"uri": f"{path.stem}.bin", "byteLength": len(blob)}]
        else:
            doc["buffers"] = [{"uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(), "byteLength": len(blob)}]
        path.write_text(json.dumps(doc))
        return path


FLOOR = np.array([[-2.0, 0.0, 2.0], [2.0, 0.0, 2.0], [2.0, 0.0, -2.0], [-2.0, 0.0, -2.0]])
FLOOR_FACES = np.array([[0, 1, 2], [0, 2, 3]])


def base_doc() -> GltfDoc:
    """A valid little scene: a floor, a camera, a spot light straight down."""
    g = GltfDoc()
    mat = g.material(name="floor", pbrMetallicRoughness={"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0})
    mesh = g.mesh(FLOOR, FLOOR_FACES, normals=np.tile([0.0, 1.0, 0.0], (4, 1)),
                  uvs=[[0, 0], [1, 0], [1, 1], [0, 1]], material=mat)
    g.node(mesh=mesh, name="floor")
    g.camera(look_matrix([0.0, 3.0, 5.0], [0.0, -3.0, -5.0]), name="main")
    g.light("spot", node={"matrix": col_major(look_matrix([0.0, 4.0, 0.0], [0.0, -1.0, 0.0], up=(0.0, 0.0, -1.0)))},
            intensity=683.0 * 10.0, spot={"outerConeAngle": math.radians(40.0), "innerConeAngle": math.radians(40.0 * (1 - 1e-5))})
    return g


# ---------------------------------------------------------------------------
# 1. the round trip TOML -> glb -> model, for every library scene


def glb_json(path: Path) -> dict:
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20 : 20 + n])


def same_value(a, b, tol):
    """Constants, textures, or a constant against a uniform texture."""
    from texval.scenes.model import Texture

    if a is None or b is None:
        assert a is None and b is None
        return
    da = np.asarray(a.data if isinstance(a, Texture) else a, np.float64)
    db = np.asarray(b.data if isinstance(b, Texture) else b, np.float64)
    if isinstance(a, Texture) and isinstance(b, Texture):
        assert da.shape == db.shape
    np.testing.assert_allclose(np.broadcast_to(db, np.broadcast_shapes(da.shape, db.shape)), np.broadcast_to(da, np.broadcast_shapes(da.shape, db.shape)), atol=tol, rtol=0)


def basis(cam):
    return np.stack(cam.basis())


#: Library scenes with area lights: KHR_lights_punctual has no area lights, so
#: these cannot be written (test_area_light_scene_refused).
AREA_LIGHT_SCENES = ("area_soft", "area_cube")


@pytest.mark.parametrize("name", [n for n in library_names() if n not in AREA_LIGHT_SCENES])
def test_round_trip_library(name, tmp_path):
    """TOML -> glb -> model: the same triangles (1e-6 m), camera, lights and materials;
    the triangles also against trimesh's glTF reader, the lights and camera against
    the file's own JSON read by hand."""
    a = load_scene(name)
    path = write_glb(a, tmp_path / f"{name}.glb")
    b, warnings = read_gltf(path)
    assert warnings == []
    assert b.name == a.name and b.description == a.description

    # geometry: same objects in the same order, the same triangles
    assert len(b.objects) == len(a.objects)
    worst = 0.0
    for oa, ob in zip(a.objects, b.objects):
        assert ob.index == oa.index and ob.material == oa.material and ob.casts_shadows == oa.casts_shadows
        np.testing.assert_array_equal(ob.mesh.faces, oa.mesh.faces)
        err = float(np.abs(ob.mesh.vertices - oa.mesh.vertices).max())
        worst = max(worst, err)
        assert err <= GLTF_POSITION_TOL_M
        np.testing.assert_allclose(ob.mesh.normals, oa.mesh.normals, atol=GLTF_FLOAT32_TOL, rtol=0)
        assert (ob.mesh.uvs is None) == (oa.mesh.uvs is None)
        if oa.mesh.uvs is not None:
            np.testing.assert_allclose(ob.mesh.uvs, oa.mesh.uvs, atol=GLTF_FLOAT32_TOL, rtol=0)
        np.testing.assert_allclose(ob.transform, oa.transform, atol=GLTF_FLOAT64_TOL, rtol=0)
    print(f"{name}: largest vertex difference {worst:.3g} m")

    # trimesh, an independent glTF reader, sees the same world-space triangles
    tm = trimesh.load(str(path), force="scene", process=False)
    seen = {}
    for node in tm.graph.nodes_geometry:
        m, gname = tm.graph[node]
        geom = tm.geometry[gname]
        seen[node] = (np.asarray(geom.vertices) @ m[:3, :3].T + m[:3, 3])[np.asarray(geom.faces)]
    assert len(seen) == len(a.objects)
    for oa in a.objects:
        tri = seen[f"objects[{oa.index}]"]
        np.testing.assert_allclose(tri, oa.mesh.vertices[oa.mesh.faces], atol=GLTF_POSITION_TOL_M, rtol=0)
    # trimesh's camera: the same eye, view direction (-z) and field of view
    np.testing.assert_allclose(tm.camera_transform[:3, 3], a.camera.position, atol=GLTF_FLOAT64_TOL)
    fwd = (a.camera.look_at - a.camera.position) / np.linalg.norm(a.camera.look_at - a.camera.position)
    np.testing.assert_allclose(tm.camera_transform[:3, :3] @ [0, 0, -1], fwd, atol=GLTF_FLOAT64_TOL)
    assert tm.camera.fov[1] == pytest.approx(a.camera.fov_y, abs=1e-9)

    # camera
    ca, cb = a.camera, b.camera
    np.testing.assert_array_equal(cb.position, ca.position)
    np.testing.assert_allclose(basis(cb), basis(ca), atol=GLTF_FLOAT64_TOL)
    assert cb.resolution == ca.resolution
    for k in ("fov_y", "near", "far"):
        assert getattr(cb, k) == pytest.approx(getattr(ca, k), rel=GLTF_FLOAT64_TOL)

    # lights, from the model and straight from the file's JSON
    doc = glb_json(path)
    assert len(b.lights) == len(a.lights)
    klights = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    lnodes = [n for n in doc["nodes"] if "KHR_lights_punctual" in n.get("extensions", {})]
    assert len(klights) == len(lnodes) == len(a.lights)
    for la, lb, kl, node in zip(a.lights, b.lights, klights, lnodes):
        assert lb.type == la.type == kl["type"] and lb.casts_shadows == la.casts_shadows
        m = np.asarray(node["matrix"], float).reshape(4, 4).T
        rgb = np.asarray(kl.get("color", [1, 1, 1])) * kl.get("intensity", 1.0) / 683.0
        if la.type == "directional":
            np.testing.assert_allclose(lb.direction, la.direction, atol=GLTF_FLOAT64_TOL)
            np.testing.assert_allclose(lb.irradiance, la.irradiance, rtol=GLTF_FLOAT64_TOL)
            np.testing.assert_allclose(rgb, la.irradiance, rtol=GLTF_FLOAT64_TOL)  # lux / 683 = W/m^2
            np.testing.assert_allclose(m[:3, :3] @ [0, 0, -1], la.direction, atol=GLTF_FLOAT64_TOL)
            continue
        np.testing.assert_array_equal(lb.position, la.position)
        np.testing.assert_allclose(m[:3, 3], la.position, atol=0)
        np.testing.assert_allclose(lb.intensity, la.intensity, rtol=GLTF_FLOAT64_TOL)
        np.testing.assert_allclose(rgb, la.intensity, rtol=GLTF_FLOAT64_TOL)  # candela / 683 = W/sr
        if la.type == "spot":
            np.testing.assert_allclose(lb.axis, la.axis, atol=GLTF_FLOAT64_TOL)
            np.testing.assert_allclose(m[:3, :3] @ [0, 0, -1], la.axis, atol=GLTF_FLOAT64_TOL)
            assert lb.cutoff == pytest.approx(la.cutoff, rel=GLTF_FLOAT64_TOL)
            assert kl["spot"]["outerConeAngle"] == pytest.approx(math.radians(la.cutoff), rel=1e-15)
            assert kl["spot"]["innerConeAngle"] < kl["spot"]["outerConeAngle"]

    # materials: all of them are representable, so they come back
    assert set(b.materials) == set(a.materials)
    for k, ma in a.materials.items():
        mb = b.materials[k]
        assert mb.type == ma.type
        for attr in ("albedo", "radiance", "specular", "opacity"):
            same_value(getattr(ma, attr), getattr(mb, attr), GLTF_FLOAT32_TOL)
        if ma.roughness is None:
            assert mb.roughness is None
        else:
            assert mb.roughness == pytest.approx(ma.roughness, rel=GLTF_FLOAT64_TOL)
        if ma.opacity is not None:
            assert mb.alpha_cutoff == (0.5 if ma.alpha_cutoff is None else ma.alpha_cutoff)
    # everything embedded: the file alone holds the scene
    assert set(b.files()) == {path.resolve()}


SKEWED = """format = 1
name = "skewed"
[camera]
position = [0.0, 3.0, 6.0]
look_at = [0.0, 0.5, 0.0]
fov_y = 40.0
resolution = [64, 48]
[[lights]]
type = "point"
position = [1.0, 4.0, 2.0]
intensity = [5.0, 4.0, 3.0]
[[lights]]
type = "directional"
direction = [0.3, -1.0, 0.2]
irradiance = [1.5, 1.5, 1.5]
[materials.g]
type = "glossy"
albedo = [0.3, 0.6, 0.9]
specular = 0.4
roughness = 0.09
[materials.e]
type = "emissive"
radiance = [3.0, 2.0, 0.5]
[[objects]]
shape = "sphere"
radius = 0.5
subdivisions = 2
scale = [2.0, 0.5, 1.0]
rotate = [30.0, 40.0, 50.0]
translate = [0.0, 1.0, 0.0]
material = "g"
[[objects]]
shape = "box"
size = [1.0, 0.2, 0.6]
scale = [0.5, 3.0, 1.5]
rotate = [10.0, -70.0, 20.0]
translate = [1.5, 0.4, -0.5]
material = "e"
"""


def test_round_trip_non_uniform_scale(tmp_path):
    """Non-uniform scales (normals need the inverse transpose both ways), point and
    directional lights, a constant glossy and an emissive above 1 (emissive strength)."""
    f = tmp_path / "skewed.toml"
    f.write_text(SKEWED)
    a = load_scene_file(f)
    path = write_glb(a, tmp_path / "skewed.glb")
    b, w = read_gltf(path)
    assert w == []
    for oa, ob in zip(a.objects, b.objects):
        assert float(np.abs(ob.mesh.vertices - oa.mesh.vertices).max()) <= GLTF_POSITION_TOL_M
        np.testing.assert_allclose(ob.mesh.normals, oa.mesh.normals, atol=GLTF_FLOAT32_TOL)
    g, e = b.materials["g"], b.materials["e"]
    assert g.type == "glossy" and g.specular[0] == pytest.approx(0.4) and g.roughness == pytest.approx(0.09, rel=1e-12)
    np.testing.assert_allclose(g.albedo, [0.3, 0.6, 0.9], rtol=1e-15)
    assert e.type == "emissive"
    np.testing.assert_allclose(e.radiance, [3.0, 2.0, 0.5], rtol=1e-15)
    doc = glb_json(path)
    assert doc["materials"][1]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] == 3.0
    assert "KHR_materials_emissive_strength" in doc["extensionsUsed"]
    np.testing.assert_allclose(b.lights[0].intensity, [5.0, 4.0, 3.0], rtol=1e-15)
    np.testing.assert_allclose(b.lights[1].direction, a.lights[1].direction, atol=1e-15)


def test_round_trip_flags_and_far_translation(tmp_path):
    """casts_shadows survives, and 50 km out the triangles keep 1e-6 m (object-space storage)."""
    from dataclasses import replace

    a = load_scene("spot_cube")
    objs = tuple(replace(o, casts_shadows=(o.index != 1)) for o in a.objects)
    lights = tuple(replace(lt, casts_shadows=False) for lt in a.lights)
    a = replace(a, objects=objs, lights=lights).translated([5.0e4, 0.0, -3.0e4])
    b, _ = read_gltf(write_glb(a, tmp_path / "far.glb"))
    assert [o.casts_shadows for o in b.objects] == [True, False, True]
    assert [lt.casts_shadows for lt in b.lights] == [False]
    for oa, ob in zip(a.objects, b.objects):
        assert float(np.abs(ob.mesh.vertices - oa.mesh.vertices).max()) <= GLTF_POSITION_TOL_M
    np.testing.assert_array_equal(b.lights[0].position, a.lights[0].position)


# ---------------------------------------------------------------------------
# 2. a glTF version of spot_cube, by hand, with nested transforms


def toml_matrix(translate=(0, 0, 0), rotate=(0, 0, 0), scale=(1, 1, 1)) -> np.ndarray:
    """Format 1's T * Rz * Ry * Rx * S, from scipy (extrinsic x, then y, then z)."""
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", rotate, degrees=True).as_matrix() @ np.diag(np.broadcast_to(scale, 3))
    m[:3, 3] = translate
    return m


def trs_of(m) -> dict:
    """A glTF TRS node dict for a matrix with positive scale and no shear."""
    lin = m[:3, :3]
    s = np.linalg.norm(lin, axis=0)
    q = Rotation.from_matrix(lin / s).as_quat()  # [x, y, z, w], glTF's order
    return {"translation": [float(x) for x in m[:3, 3]], "rotation": [float(x) for x in q], "scale": [float(x) for x in s]}


def spot_cube_gltf(tmp_path, container="glb") -> Path:
    """spot_cube.toml rebuilt by hand: world (TRS) -> group (matrix) -> one TRS node per object;
    camera and light placed under the group too."""
    toml = load_scene("spot_cube")  # only for the fitted znear below
    g = GltfDoc()
    grey = g.material(name="grey", pbrMetallicRoughness={"baseColorFactor": [0.7, 0.7, 0.7, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0})
    world = np.eye(4)
    world[:3, :3] = Rotation.from_euler("y", 30, degrees=True).as_matrix()
    world[:3, 3] = [1.0, -0.5, 2.0]
    group = np.eye(4)
    group[:3, :3] = Rotation.from_euler("x", -12, degrees=True).as_matrix()
    group[:3, 3] = [0.3, 0.2, -0.7]
    parent = world @ group
    inv = np.linalg.inv(parent)
    n_world = g.node(name="world", **trs_of(world))
    n_group = g.node(n_world, name="group", matrix=col_major(group))

    plane = np.array([[-5.0, 0.0, 5.0], [5.0, 0.0, 5.0], [5.0, 0.0, -5.0], [-5.0, 0.0, -5.0]])
    m_plane = g.mesh(plane, [[0, 1, 2], [0, 2, 3]], material=grey)
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    m_box = g.mesh(np.asarray(box.vertices), np.asarray(box.faces), material=grey)
    ico = trimesh.creation.icosphere(subdivisions=4, radius=0.7)
    v = np.asarray(ico.vertices)
    m_sphere = g.mesh(v, np.asarray(ico.faces), normals=v / np.linalg.norm(v, axis=1, keepdims=True), material=grey)
    for mesh, m in (
        (m_plane, toml_matrix()),
        (m_box, toml_matrix([-1.2, 0.5, 0.4], [0.0, 25.0, 0.0])),
        (m_sphere, toml_matrix([1.1, 0.7, -0.3])),
    ):
        g.node(n_group, mesh=mesh, **trs_of(inv @ m))
    cam = look_matrix([0.0, 6.7, 7.9], np.array([0.0, 0.3, 0.0]) - [0.0, 6.7, 7.9])
    g.camera(inv @ cam, yfov_deg=45.0, znear=toml.camera.near, resolution=(512, 512), parent=n_group)
    light = look_matrix([3.0, 5.5, 1.5], -np.array([3.0, 5.5, 1.5]))
    g.light("spot", parent=n_group, node={"matrix": col_major(inv @ light)}, intensity=40.0 * 683.0,
            spot={"outerConeAngle": math.radians(45.0), "innerConeAngle": math.radians(45.0)})  # a hard cone, as three.js writes it
    return g.write(tmp_path / f"spot_cube.{'glb' if container == 'glb' else 'gltf'}", container)


@pytest.mark.parametrize("container", ["glb", "datauri", "external"])
def test_hand_built_spot_cube_matches_toml(tmp_path, container):
    a = load_scene("spot_cube")
    path = spot_cube_gltf(tmp_path, container)
    b, warnings = read_gltf(path)
    assert warnings == [
        f"{path}: extensions.KHR_lights_punctual.lights[0].spot.innerConeAngle: spot light 0: innerConeAngle equals "
        "outerConeAngle (45 degrees), which exporters write for a hard-edged cone (three.js's penumbra 0): read as "
        "texval's hard cone"
    ]
    assert len(b.objects) == 3
    for oa, ob in zip(a.objects, b.objects):
        ta, tb = oa.mesh.vertices[oa.mesh.faces], ob.mesh.vertices[ob.mesh.faces]
        assert ta.shape == tb.shape
        assert float(np.abs(ta - tb).max()) <= GLTF_POSITION_TOL_M
        np.testing.assert_allclose(ob.mesh.face_normals(), oa.mesh.face_normals(), atol=GLTF_FACE_NORMAL_TOL)
        np.testing.assert_allclose(ob.mesh.normals[ob.mesh.faces], oa.mesh.normals[oa.mesh.faces], atol=GLTF_FLOAT32_TOL)
        np.testing.assert_allclose(ob.transform, oa.transform, atol=1e-12)
    ca, cb = a.camera, b.camera
    np.testing.assert_allclose(cb.position, ca.position, atol=1e-12)
    np.testing.assert_allclose(basis(cb), basis(ca), atol=1e-12)
    assert cb.resolution == (512, 512) and cb.fov_y == pytest.approx(45.0, rel=1e-14)
    assert cb.near == pytest.approx(ca.near, rel=1e-14)
    assert cb.far == pytest.approx(ca.far, rel=1e-6)  # fitted to the same bounds (zfar left out)
    (la,), (lb,) = a.lights, b.lights
    assert lb.type == "spot"
    np.testing.assert_allclose(lb.position, la.position, atol=1e-12)
    np.testing.assert_allclose(lb.axis, la.axis, atol=1e-12)
    assert lb.cutoff == pytest.approx(45.0, rel=1e-14) and lb.inner_cutoff == pytest.approx(45.0, rel=1e-14)
    np.testing.assert_allclose(lb.intensity, la.intensity, rtol=1e-14)
    assert b.materials["grey"].type == "diffuse"
    np.testing.assert_allclose(b.materials["grey"].albedo, [0.7, 0.7, 0.7], rtol=0)


def test_hand_built_spot_cube_same_shadow_metrics(tmp_path):
    """The hand-built glTF spot_cube gives the TOML version's shadow metrics (texval compare);
    measured identical: acne 0.000366, leak 0.00236, boundary 0.109 px on 186,938 receivers."""
    from helpers import compare
    from helpers import ShadowMapConfig

    cfg = ShadowMapConfig(resolution=2048, bias=0.02)
    ra = compare(load_scene("spot_cube"), config=cfg)
    rb = compare(load_scene(spot_cube_gltf(tmp_path)), config=cfg)
    (la,), (lb,) = ra["lights"], rb["lights"]
    print({k: (la[k], lb[k]) for k in ("acne_rate", "leak_rate", "boundary_error_px", "receiver_pixels") if k in la})
    assert lb["receiver_pixels"] == pytest.approx(la["receiver_pixels"], abs=tol.GLTF_TWIN_RECEIVER_PIXELS)
    for k in ("acne_rate", "leak_rate"):
        assert lb[k] == pytest.approx(la[k], abs=tol.GLTF_TWIN_RATE_ABS)
    assert lb["boundary_error_px"] == pytest.approx(la["boundary_error_px"], abs=tol.GLTF_TWIN_BOUNDARY_PX)


# ---------------------------------------------------------------------------
# 3. transforms: TRS against matrices (hypothesis), strips and fans, mirroring


quats = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.2).map(lambda q: np.asarray(q) / np.linalg.norm(q))
vec3 = st.tuples(*[st.floats(-20, 20)] * 3).map(np.asarray)
scales = st.tuples(*[st.floats(0.2, 3.0)] * 3).map(np.asarray)
signs = st.tuples(*[st.sampled_from([1.0, -1.0])] * 3).map(np.asarray)


def scipy_trs(t, q, s) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(q).as_matrix() @ np.diag(s)
    m[:3, 3] = t
    return m


TRIANGLE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(t1=vec3, q1=quats, s1=scales, t2=vec3, q2=quats, s2=scales, mirror=signs)
def test_trs_nesting_matches_matrices(tmp_path_factory, t1, q1, s1, t2, q2, s2, mirror):
    """parent TRS x child TRS (with mirroring scales) = one node with the product matrix
    (from scipy), and flat shading keeps the normal the transform gives the face."""
    tmp = tmp_path_factory.mktemp("trs")
    expected = scipy_trs(t1, q1, s1) @ scipy_trs(t2, q2, s2 * mirror)
    docs = []
    for nested in (True, False):
        g = base_doc()
        mesh = g.mesh(TRIANGLE, material=0)
        if nested:
            p = g.node(translation=list(t1), rotation=list(q1), scale=list(s1))
            g.node(p, mesh=mesh, translation=list(t2), rotation=list(q2), scale=list(s2 * mirror))
        else:
            g.node(mesh=mesh, matrix=col_major(expected))
        docs.append(read_gltf(g.write(tmp / f"n{int(nested)}.gltf"))[0])
    want = TRIANGLE @ expected[:3, :3].T + expected[:3, 3]
    n_want = np.linalg.inv(expected[:3, :3]).T @ [0.0, 0.0, 1.0]
    n_want /= np.linalg.norm(n_want)
    for sc in docs:
        obj = sc.objects[1]
        tri = obj.mesh.vertices[obj.mesh.faces[0]]
        assert sorted(map(tuple, np.round(tri, 5))) == sorted(map(tuple, np.round(want, 5)))
        np.testing.assert_allclose(obj.mesh.face_normals()[0], n_want, atol=1e-6)
        np.testing.assert_allclose(obj.mesh.normals, np.tile(n_want, (3, 1)), atol=1e-6)
        np.testing.assert_allclose(obj.transform, expected, atol=1e-9)


def test_strip_and_fan_triangles(tmp_path):
    """Mode 5 and 6 follow the specification's vertex order; both give the quad with consistent winding."""
    quad = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    for mode, order, want in (
        (5, [0, 1, 2, 3], [[0, 1, 2], [1, 3, 2]]),  # strip: {v_i, v_i+(1+i%2), v_i+(2-i%2)}
        (6, [0, 1, 3, 2], [[1, 3, 0], [3, 2, 0]]),  # fan: {v_i+1, v_i+2, v_0}
    ):
        g = base_doc()
        g.node(mesh=g.mesh(quad, order, mode=mode, material=0))
        sc, _ = read_gltf(g.write(tmp_path / f"m{mode}.gltf"))
        obj = sc.objects[1]
        tris = obj.mesh.vertices[obj.mesh.faces]
        np.testing.assert_allclose(tris, quad[np.asarray(want)], atol=1e-12)
        np.testing.assert_allclose(obj.mesh.face_normals(), [[0, 0, 1], [0, 0, 1]], atol=1e-12)


def test_points_and_lines_are_skipped_with_a_warning(tmp_path, caplog):
    g = base_doc()
    g.node(mesh=g.mesh(TRIANGLE, mode=1))
    with caplog.at_level(logging.WARNING):
        sc, warnings = read_gltf(g.write(tmp_path / "lines.gltf"))
    assert len(sc.objects) == 1
    assert warnings == [f"{tmp_path / 'lines.gltf'}: meshes[1].primitives[0].mode: lines (mode 1) are not surfaces: skipped"]
    assert warnings[0] in caplog.text


# ---------------------------------------------------------------------------
# 4. textures, materials, units


QUADRANTS = np.zeros((4, 4, 3), np.uint8)
QUADRANTS[:2, :2] = [255, 0, 0]  # top-left red
QUADRANTS[:2, 2:] = [0, 255, 0]  # top-right green
QUADRANTS[2:, :2] = [0, 0, 255]  # bottom-left blue
QUADRANTS[2:, 2:] = [255, 255, 255]  # bottom-right white


def textured_wall(tmp_path, how="bufferView") -> Path:
    """An emissive quad facing a camera, glTF UV (0, 0) at its top-left corner (the
    image's top-left, per the specification), lit by nothing else."""
    g = GltfDoc()
    tex = g.image(QUADRANTS, how)
    mat = g.material(pbrMetallicRoughness={"baseColorFactor": [0, 0, 0, 1]}, emissiveFactor=[1, 1, 1], emissiveTexture={"index": tex})
    quad = np.array([[-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0]])  # TL, TR, BR, BL
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    g.node(mesh=g.mesh(quad, [[0, 3, 2], [0, 2, 1]], uvs=uv, material=mat))  # counter-clockwise from +z
    g.camera(look_matrix([0.0, 0.0, 2.0], [0.0, 0.0, -1.0]), yfov_deg=60.0, resolution=(16, 16))
    return g.write(tmp_path / "wall.gltf")


@pytest.mark.parametrize("how", ["bufferView", "datauri", "file"])
def test_uv_convention_model(tmp_path, how):
    """glTF UV (0, 0) is the image's top-left; format 1 puts v = 1 at image row 0."""
    sc, _ = read_gltf(textured_wall(tmp_path, how))
    obj = sc.objects[0]
    mat = sc.materials[obj.material]
    tl = np.flatnonzero(np.all(np.isclose(obj.mesh.vertices, [-1.0, 1.0, 0.0]), axis=1))
    np.testing.assert_allclose(obj.mesh.uvs[tl], [[0.0, 1.0]] * len(tl))
    np.testing.assert_allclose(mat.radiance.data[0, 0], [1.0, 0.0, 0.0])  # row 0, column 0: red
    np.testing.assert_allclose(mat.radiance.data[-1, 0], [0.0, 0.0, 1.0])
    expect = (tmp_path / "image 0.png").resolve() if how == "file" else (tmp_path / "wall.gltf").resolve()
    assert mat.radiance.path == expect
    assert expect in sc.files()


def test_uv_convention_rendered(tmp_path):
    """End to end: Mitsuba's render of the glTF wall shows the image the right way up."""
    from texval.reference import render_direct

    sc = load_scene(textured_wall(tmp_path))
    img = render_direct(sc)
    corners = {"red": img[3, 3], "green": img[3, 12], "blue": img[12, 3], "white": img[12, 12]}
    assert np.argmax(corners["red"]) == 0 and corners["red"][0] > 0.9 and corners["red"][1:].max() < 0.05
    assert np.argmax(corners["green"]) == 1 and corners["green"][1] > 0.9
    assert np.argmax(corners["blue"]) == 2 and corners["blue"][2] > 0.9
    assert corners["white"].min() > 0.9


def srgb_decode(c8):
    c = c8 / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def material_scene(tmp_path, mat: dict, tex_pixels=None, tex_key=None, name="m.gltf"):
    g = base_doc()
    if tex_pixels is not None:
        t = g.image(tex_pixels)
        target = mat.setdefault("pbrMetallicRoughness", {}) if tex_key != "emissiveTexture" else mat
        target[tex_key] = {"index": t}
    g.doc["materials"][0] = mat
    return read_gltf(g.write(tmp_path / name))


def test_material_mapping(tmp_path):
    def one(mat, **kw):
        sc, w = material_scene(tmp_path, mat, **kw)
        return sc.materials[sc.objects[0].material], w

    m, _ = one({"name": "d", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1], "metallicFactor": 0.0, "roughnessFactor": 0.3}})
    assert m.type == "diffuse" and m.name == "d"
    np.testing.assert_array_equal(m.albedo, [0.2, 0.4, 0.6])
    m, w = one({"pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 0.0}})
    assert m.type == "mirror" and w == [] and m.name == "material_0"
    m, w = one({"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.5, 1], "metallicFactor": 1.0, "roughnessFactor": 0.0}})
    assert m.type == "mirror" and "tint is dropped" in w[0]
    m, _ = one({"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0.3, "roughnessFactor": 0.5}})
    assert m.type == "glossy" and m.specular[0] == 0.3 and m.roughness == 0.25
    np.testing.assert_array_equal(m.albedo, [0.8, 0.8, 0.8])
    m, _ = one({})  # glTF's defaults: white, metallic 1, roughness 1
    assert m.type == "glossy" and m.specular[0] == 1.0 and m.roughness == 1.0
    # metallic-roughness texture: blue is the specular map (times metallicFactor), green the roughness
    mr = np.zeros((2, 2, 3), np.uint8)
    mr[..., 1] = 128
    mr[..., 2] = [[0, 64], [128, 255]]
    m, _ = one({"pbrMetallicRoughness": {"metallicFactor": 0.5, "roughnessFactor": 1.0}}, tex_pixels=mr, tex_key="metallicRoughnessTexture")
    assert m.type == "glossy" and m.roughness == pytest.approx((128 / 255) ** 2, rel=1e-6)
    np.testing.assert_allclose(m.specular.data[..., 0], 0.5 * np.array([[0, 64], [128, 255]]) / 255.0, rtol=1e-6)
    assert m.specular.kind == "data"
    # a base colour texture is sRGB-decoded and multiplied by the factor
    px = np.full((2, 2, 3), 128, np.uint8)
    m, _ = one({"pbrMetallicRoughness": {"baseColorFactor": [0.5, 1, 1, 1], "metallicFactor": 0.0}}, tex_pixels=px, tex_key="baseColorTexture")
    np.testing.assert_allclose(m.albedo.data[0, 0], srgb_decode(128.0) * np.array([0.5, 1, 1]), rtol=1e-6)
    # emission: factor x strength (unconverted), texture sRGB-decoded
    m, _ = one({"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}, "emissiveFactor": [1, 0.5, 0.25],
                "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}}})
    assert m.type == "emissive"
    np.testing.assert_array_equal(m.radiance, [4.0, 2.0, 1.0])


def test_alpha_mask(tmp_path):
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[..., :3] = 255
    rgba[..., 3] = [[0, 100], [200, 255]]
    mat = {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0}, "alphaMode": "MASK", "alphaCutoff": 0.3}
    sc, _ = material_scene(tmp_path, mat, tex_pixels=rgba, tex_key="baseColorTexture")
    m = sc.materials[sc.objects[0].material]
    assert m.type == "diffuse" and m.alpha_cutoff == 0.3 and scene_alpha_cutoff(sc) == 0.3
    np.testing.assert_allclose(m.opacity.data[..., 0], np.array([[0, 100], [200, 255]]) / 255.0, rtol=1e-6)  # linear
    np.testing.assert_array_equal(m.albedo, [0.5, 0.5, 0.5])  # a white texture carries only alpha
    # OPAQUE ignores alpha; BLEND with alpha 1 everywhere is opaque
    for mode in ("OPAQUE", "BLEND"):
        sc, _ = material_scene(tmp_path, {"pbrMetallicRoughness": {"metallicFactor": 0.0}, "alphaMode": mode}, name=f"{mode}.gltf")
        assert sc.materials[sc.objects[0].material].opacity is None and scene_alpha_cutoff(sc) is None


def test_alpha_cutoffs_that_differ_need_a_choice(tmp_path):
    g = base_doc()
    g.doc["materials"][0].update(alphaMode="MASK", alphaCutoff=0.25)
    g.doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"][3] = 0.5
    m2 = g.material(pbrMetallicRoughness={"metallicFactor": 0.0, "baseColorFactor": [1, 1, 1, 0.5]}, alphaMode="MASK", alphaCutoff=0.75)
    g.node(mesh=g.mesh(FLOOR + [0, 1, 0], FLOOR_FACES, uvs=[[0, 0], [1, 0], [1, 1], [0, 1]], material=m2))
    sc, _ = read_gltf(g.write(tmp_path / "two.gltf"))
    with pytest.raises(SceneError, match=r"alpha cutoffs differ .*--alpha-threshold"):
        scene_alpha_cutoff(sc)


def test_light_units_and_types(tmp_path):
    """candela and lux / 683 per channel (texval.conventions); directional along the node's -z."""
    g = base_doc()
    g.light("point", node={"translation": [1.0, 2.0, 3.0]}, color=[1.0, 0.5, 0.0], intensity=683.0 * 3.0)
    g.light("directional", node={"rotation": list(Rotation.from_euler("x", -90, degrees=True).as_quat())}, intensity=683.0 * 2.0)
    sc, _ = read_gltf(g.write(tmp_path / "lights.gltf"))
    spot, point, sun = sc.lights
    np.testing.assert_allclose(spot.intensity, [10.0, 10.0, 10.0], rtol=1e-15)
    assert spot.cutoff == pytest.approx(40.0) and spot.inner_cutoff == pytest.approx(40.0 * (1 - 1e-5), rel=1e-14)
    np.testing.assert_allclose(spot.axis, [0.0, -1.0, 0.0], atol=1e-15)
    assert point.type == "point"
    np.testing.assert_array_equal(point.position, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(point.intensity, [3.0, 1.5, 0.0], rtol=1e-15)
    assert sun.type == "directional"
    np.testing.assert_allclose(sun.direction, [0.0, -1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(sun.irradiance, [2.0, 2.0, 2.0], rtol=1e-15)


def spot_cones(tmp_path, inner_deg, outer_deg=40.0, name=None):
    g = base_doc()
    light = g.doc["extensions"]["KHR_lights_punctual"]["lights"][0]
    light["spot"] = {"outerConeAngle": math.radians(outer_deg)}
    if inner_deg is not None:
        light["spot"]["innerConeAngle"] = math.radians(inner_deg)
    if name:
        light["name"] = name
    return read_gltf(g.write(tmp_path / "cones.gltf"))


def test_spot_equal_cones_are_a_hard_cone_with_one_note(tmp_path):
    """innerConeAngle == outerConeAngle (three.js's penumbra 0) is texval's hard cone: one note, the outer angle."""
    sc, w = spot_cones(tmp_path, 40.0, name="key")
    (spot,) = sc.lights
    assert spot.cutoff == pytest.approx(40.0, rel=1e-14) and spot.inner_cutoff == pytest.approx(40.0, rel=1e-14)
    assert len(w) == 1 and f"{L0}.spot.innerConeAngle: spot light 'key': innerConeAngle equals outerConeAngle (40 degrees)" in w[0]
    # equal to float32 rounding (an exporter storing one angle as float32) is equal too; a real excess is an error
    f32 = float(np.float32(math.radians(40.0)))
    assert f32 < math.radians(40.0)  # inner (float64) above outer (float32) by the rounding
    g = base_doc()
    g.doc["extensions"]["KHR_lights_punctual"]["lights"][0]["spot"] = {"outerConeAngle": f32, "innerConeAngle": math.radians(40.0)}
    sc, w = read_gltf(g.write(tmp_path / "f32.gltf"))
    (spot,) = sc.lights
    assert len(w) == 1 and "equals outerConeAngle" in w[0] and spot.cutoff == pytest.approx(40.0, rel=1e-7)
    with pytest.raises(SceneError, match=r"spot\.innerConeAngle: must be in \[0, 0\.69813"):
        spot_cones(tmp_path, 40.0 * (1 + 1e-5))


def test_spot_soft_edge_is_named_in_a_warning(tmp_path):
    """inner < outer: the smooth falloff is approximated by the hard cone at the outer angle, and said so."""
    sc, w = spot_cones(tmp_path, 30.0)
    (spot,) = sc.lights
    assert spot.cutoff == pytest.approx(40.0) and spot.inner_cutoff == pytest.approx(30.0)
    assert w == [f"{tmp_path / 'cones.gltf'}: {L0}.spot.innerConeAngle: spot light 0: the smooth falloff from "
                 "innerConeAngle (30 degrees) to outerConeAngle (40 degrees) is not modelled: approximated by a hard "
                 "cone at 40 degrees (full intensity inside, none outside)"]
    # glTF's default innerConeAngle is 0: the softest edge
    w = spot_cones(tmp_path, None, name="lamp")[1]
    assert len(w) == 1 and "spot light 'lamp': the smooth falloff from innerConeAngle (0 degrees)" in w[0]
    # the band texval itself writes (and gives Mitsuba) is a hard edge: silent on either side of its bound
    assert spot_cones(tmp_path, 40.0 * SPOT_BEAM_FRACTION)[1] == []
    assert len(spot_cones(tmp_path, 40.0 * SPOT_BEAM_FRACTION * (1 - 1e-6))[1]) == 1


def test_range_covering_the_scene_is_accepted_with_a_warning(tmp_path):
    """A range that covers every vertex is read as none, with the suggested window's value at the farthest vertex."""
    g = base_doc()
    g.doc["extensions"]["KHR_lights_punctual"]["lights"][0]["range"] = 6.0
    sc, w = read_gltf(g.write(tmp_path / "range.gltf"))
    assert len(sc.lights) == 1 and len(w) == 1
    # the floor's corners (+-2, 0, +-2) are sqrt(24) m from the light at (0, 4, 0): 1 - (24/36)^2 = 5/9
    assert f"{L0}.range: spot light 0: range 6 m covers the scene" in w[0]
    assert "is 0.556 at the farthest vertex, 4.899 m away" in w[0]


def test_other_light_attributes_are_named_in_a_warning(tmp_path):
    """Keys outside KHR_lights_punctual, a light's own extensions and a spot block on a point light: ignored, named."""
    g = base_doc()
    spot = g.doc["extensions"]["KHR_lights_punctual"]["lights"][0]
    spot.update(decay=1.0, extensions={"EXT_light_ies": {}})
    spot["spot"]["penumbra"] = 0.2
    g.light("point", node={"translation": [1.0, 2.0, 3.0]}, name="bulb", spot={"outerConeAngle": 0.5})
    g.light("directional", range=5.0)
    sc, w = read_gltf(g.write(tmp_path / "extra.gltf"))
    assert [lt.type for lt in sc.lights] == ["spot", "point", "directional"]
    L1, L2 = L0.replace("[0]", "[1]"), L0.replace("[0]", "[2]")
    got = [line.split(": ", 1)[1] for line in w]
    assert got == [
        f"{L0}: spot light 0: decay is not part of KHR_lights_punctual: ignored",
        f"{L0}.extensions: spot light 0: light extensions are not read: EXT_light_ies",
        f"{L0}.spot: spot light 0: penumbra is not part of KHR_lights_punctual's spot: ignored",
        f"{L1}.spot: point light 'bulb': cone angles apply to spot lights only: ignored",
        f"{L2}.range: directional light 2: range is not defined for directional lights: ignored",
    ]


def test_camera_choice_and_resolution(tmp_path):
    g = base_doc()
    g.camera(look_matrix([0.0, 8.0, 0.1], [0.0, -1.0, 0.0]), name="top", resolution=(80, 40))
    del g.doc["cameras"][0]["extras"]
    g.doc["cameras"][0]["perspective"]["aspectRatio"] = 1.5
    p = g.write(tmp_path / "cams.gltf")
    first = read_gltf(p)[0].camera
    np.testing.assert_allclose(first.position, [0.0, 3.0, 5.0])
    assert first.resolution == (768, 512)  # 512 high at aspect 1.5
    assert read_gltf(p, view_resolution="300,200")[0].camera.resolution == (300, 200)
    for arg in ("top", 1, "1"):
        cam = read_gltf(p, camera=arg)[0].camera
        np.testing.assert_allclose(cam.position, [0.0, 8.0, 0.1])
        assert cam.resolution == (80, 40)
    assert read_gltf(p, camera="main")[0].camera.position[2] == 5.0
    with pytest.raises(SceneError, match=r"cameras\[0\]\.perspective\.aspectRatio: is 1.5, but the view resolution 100x100"):
        read_gltf(p, view_resolution=(100, 100))


def test_optional_unsupported_extension_warns(tmp_path, caplog):
    g = base_doc()
    g.doc["extensionsUsed"].append("KHR_materials_clearcoat")
    with caplog.at_level(logging.WARNING):
        sc, w = read_gltf(g.write(tmp_path / "ext.gltf"))
    assert len(sc.objects) == 1
    assert w == [f"{tmp_path / 'ext.gltf'}: extensionsUsed[1]: extension 'KHR_materials_clearcoat' is not supported: what it adds is ignored"]
    assert "KHR_materials_clearcoat" in caplog.text


# ---------------------------------------------------------------------------
# 5. bad glTF: one line naming the file and the JSON path, exit 2


def _set(path, value):
    def f(g):
        d = g.doc
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return f


def _no_camera(g):
    for n in g.doc["nodes"]:
        n.pop("camera", None)
    del g.doc["cameras"]


def _no_lights(g):
    del g.doc["extensions"]
    g.doc["extensionsUsed"].remove("KHR_lights_punctual")
    g.doc["nodes"][2].pop("extensions")


def _cycle(g):
    g.doc["nodes"][0]["children"] = [1]
    g.doc["nodes"][1]["children"] = [0]


def _two_parents(g):
    g.doc["nodes"][0]["children"] = [1]


def _emissive_lit(g):
    g.doc["materials"][0]["emissiveFactor"] = [1.0, 1.0, 1.0]


def _lines_only(g):
    g.doc["meshes"][0]["primitives"][0]["mode"] = 1


def _bad_texcoord(g):
    t = g.image(QUADRANTS)
    g.doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": t, "texCoord": 1}


def _missing_image(g):
    g.doc["images"] = [{"uri": "nope.png"}]
    g.doc["textures"] = [{"source": 0}]
    g.doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}


def _both_matrix_and_trs(g):
    g.doc["nodes"][0]["matrix"] = col_major(np.eye(4))
    g.doc["nodes"][0]["translation"] = [0.0, 1.0, 0.0]


def _index_out_of_range(g):
    g.doc["meshes"][0]["primitives"][0]["indices"] = g.accessor(np.array([0, 1, 9, 0, 2, 3]), UINT)


def _skin(g):
    g.doc["nodes"][0]["skin"] = 0


P0 = "meshes[0].primitives[0]"
L0 = "extensions.KHR_lights_punctual.lights[0]"
BAD = [
    # (id, mutation, container, CLI extra, JSON path, what the message says)
    ("json_syntax", None, "text", [], None, "JSON syntax error: Expecting"),
    ("missing_buffer_file", "rm_bin", "external", [], "buffers[0].uri", "buffer file not found"),
    ("bad_data_uri", _set(["buffers"], [{"uri": "data:application/octet-stream;base64,@@@", "byteLength": 12}]), "datauri_raw", [], "buffers[0].uri", "bad base64"),
    ("accessor_missing", _set(["meshes", 0, "primitives", 0, "attributes", "POSITION"], 7), "datauri", [], f"{P0}.attributes.POSITION", "accessor 7 does not exist"),
    ("accessor_out_of_range", _set(["accessors", 0, "count"], 40), "datauri", [], "accessors[0].count", "40 elements of 12 bytes"),
    ("accessor_wrong_type", _set(["accessors", 0, "type"], "VEC2"), "datauri", [], f"{P0}.attributes.POSITION", "accessor 0 is VEC2 of FLOAT, but POSITION must be VEC3 of FLOAT"),
    ("accessor_count_not_int", _set(["accessors", 0, "count"], 4.5), "datauri", [], "accessors[0].count", "must be an integer, got a number"),
    ("indices_float", _set(["accessors", 3, "componentType"], FLOAT), "datauri", [], f"{P0}.indices", "is SCALAR of FLOAT, but indices must be SCALAR of UNSIGNED_BYTE"),
    ("index_out_of_range", _index_out_of_range, "datauri", [], f"{P0}.indices", "index 9 (at 2) is out of range: POSITION has 4 vertices"),
    ("indices_not_triangles", _set(["accessors", 3, "count"], 5), "datauri", [], f"{P0}.indices", "5 vertices do not make whole triangles"),
    ("bufferview_past_buffer", _set(["bufferViews", 0, "byteLength"], 10**6), "datauri", [], "bufferViews[0].byteLength", "run past the end of buffer 0"),
    ("no_camera", _no_camera, "datauri", [], "cameras", "no camera"),
    ("unknown_camera_name", None, "datauri", ["--camera", "nope"], "cameras", "no camera named 'nope' (the file has 1 camera: 0 'main')"),
    ("camera_index_out_of_range", None, "datauri", ["--camera", "3"], "cameras", "camera 3 does not exist"),
    ("orthographic_camera", _set(["cameras", 0], {"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}}), "datauri", [], "cameras[0].type", "orthographic cameras are not supported"),
    ("aspect_mismatch", _set(["cameras", 0, "perspective", "aspectRatio"], 2.0), "datauri", [], "cameras[0].perspective.aspectRatio", "but the view resolution 64x64"),
    ("node_cycle", _cycle, "datauri", [], "nodes[1].children[0]", "node 0 is its own ancestor"),
    ("node_two_parents", _two_parents, "datauri", [], "scenes[0].nodes[1]", "node 1 is already in the hierarchy"),
    ("node_missing", _set(["scenes", 0, "nodes"], [0, 9]), "datauri", [], "scenes[0].nodes[1]", "node 9 does not exist"),
    ("matrix_and_trs", _both_matrix_and_trs, "datauri", [], "nodes[0]", "has both matrix and translation"),
    ("quaternion_not_unit", _set(["nodes", 0, "rotation"], [0.0, 0.0, 0.0, 2.0]), "datauri", [], "nodes[0].rotation", "unit quaternion"),
    ("skin", _skin, "datauri", [], "nodes[0].skin", "skinned meshes are not supported"),
    ("no_triangles", _lines_only, "datauri", [], "scenes[0]", "holds no triangles"),
    ("required_extension", _set(["extensionsRequired"], ["KHR_draco_mesh_compression"]), "datauri", [], "extensionsRequired[0]", "requires extension 'KHR_draco_mesh_compression', which texval does not support"),
    ("emissive_and_lit", _emissive_lit, "datauri", [], "materials[0].emissiveFactor", "baseColorFactor [0.5, 0.5, 0.5] is not black"),
    ("blend", _set(["materials", 0, "alphaMode"], "BLEND"), "blend", [], "materials[0].alphaMode", "BLEND (alpha blending) is not supported"),
    ("partial_mirror", _set(["materials", 0, "pbrMetallicRoughness"], {"metallicFactor": 0.5, "roughnessFactor": 0.0}), "datauri", [], "materials[0].pbrMetallicRoughness.roughnessFactor", "partial mirror"),
    ("texcoord_1", _bad_texcoord, "datauri", [], "materials[0].pbrMetallicRoughness.baseColorTexture.texCoord", "only TEXCOORD_0"),
    ("missing_image_file", _missing_image, "datauri", [], "images[0].uri", "image file not found"),
    ("range_too_short", _set(["extensions", "KHR_lights_punctual", "lights", 0, "range"], 1.0), "datauri", [], f"{L0}.range", "format 1 lights have no range"),
    ("spot_inner_above_outer", _set(["extensions", "KHR_lights_punctual", "lights", 0, "spot", "innerConeAngle"], math.radians(41.0)), "datauri", [], f"{L0}.spot.innerConeAngle", "must be in [0, 0.69813"),
    ("spot_cone_90", _set(["extensions", "KHR_lights_punctual", "lights", 0, "spot", "outerConeAngle"], math.pi / 2), "datauri", [], f"{L0}.spot.outerConeAngle", "below pi/2"),
    ("glb_truncated", None, "glb_cut", [], None, "GLB file truncated"),
]


def test_a_scene_without_lights_loads_black_with_one_note(tmp_path, caplog):
    """No light and no emissive material: valid, as a TOML scene without lights is (exporters often drop lights);
    it loads with no lights and one warning naming the key, and renders black."""
    from texval.scenes import load_scene

    g = base_doc()
    _no_lights(g)
    path = g.write(tmp_path / "dark.gltf", "datauri")
    with caplog.at_level("WARNING", logger="texval"):
        scene = load_scene(path)
    assert scene.lights == ()
    notes = [r.getMessage() for r in caplog.records if "KHR_lights_punctual" in r.getMessage()]
    assert len(notes) == 1 and "no light" in notes[0] and "dark.gltf" in notes[0]


def test_bad_table_is_large_enough():
    assert len(BAD) >= 10


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_gltf_one_line(tmp_path, capsys, case):
    ident, mutate, container, extra, key, what = case
    g = base_doc()
    if container == "blend":
        g.doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"][3] = 0.5
    if callable(mutate):
        mutate(g)
    path = tmp_path / ("bad.glb" if container.startswith("glb") else "bad.gltf")
    if container == "text":
        path.write_text('{"asset": {"version": "2.0"},\n  "nodes": [}')
    elif container == "glb_cut":
        raw = g.write(path, "glb").read_bytes()
        path.write_bytes(raw[:-10])
    elif container == "datauri_raw":
        doc = dict(g.doc)
        path.write_text(json.dumps(doc))
    else:
        g.write(path, "external" if container == "external" else "datauri")
        if mutate == "rm_bin":
            (tmp_path / "bad.bin").unlink()
    out = tmp_path / "out.glb"
    rc = main(["scenes", "--format", "gltf", str(path), str(out), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    errors = [line for line in err if line.startswith("texval: error:")]
    assert len(errors) == 1 and errors[0] == err[-1], err
    line = errors[0]
    head = f"texval: error: {path}: " + (f"{key}: " if key else "")
    assert line.startswith(head), line
    assert what in line, line
    assert not out.exists()


def test_bad_gltf_through_load_scene(tmp_path):
    g = base_doc()
    _set(["meshes", 0, "primitives", 0, "attributes", "POSITION"], 7)(g)
    p = g.write(tmp_path / "scene.gltf")
    with pytest.raises(SceneError) as e:
        load_scene(str(p))
    assert e.value.key == "meshes[0].primitives[0].attributes.POSITION"
    assert str(e.value) == f"{p}: meshes[0].primitives[0].attributes.POSITION: accessor 7 does not exist (the file has 4 accessors)"


def test_camera_option_refused_for_toml():
    from texval.errors import OptionError

    with pytest.raises(OptionError, match="--camera"):
        load_scene("spot_cube", camera="main")


# ---------------------------------------------------------------------------
# 6. the command line and the scene cache


def test_cli_scenes_format_gltf(tmp_path, capsys):
    out = tmp_path / "spot_cube.glb"
    assert main(["scenes", "--format", "gltf", "spot_cube", str(out)]) == 0
    assert "wrote" in capsys.readouterr().err
    sc = load_scene(str(out))
    assert sc.name == "spot_cube" and len(sc.objects) == 3
    assert main(["scenes", "--format", "obj", "spot_cube", str(tmp_path / "x.obj")]) == 2
    assert "option --format: must be gltf" in capsys.readouterr().err
    assert main(["scenes", "--format", "gltf", "spot_cube"]) == 2
    assert main(["scenes"]) == 0
    assert "spot_cube" in capsys.readouterr().out


def test_scene_cache_keys_gltf(tmp_path, monkeypatch, caplog):
    """A cached glTF scene is reused only for the same bytes, external buffer and image,
    camera and view resolution; its warnings come back on a hit."""
    import texval.scenes.gltf.read as reader

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("TEXVAL_SCENE_CACHE", raising=False)
    g = base_doc()
    t = g.image(QUADRANTS, "file")
    g.doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": t}
    g.doc["extensionsUsed"].append("EXT_unknown")
    g.camera(look_matrix([0.0, 9.0, 0.1], [0.0, -1.0, 0.0]), name="top", resolution=(32, 32))
    p = g.write(tmp_path / "c.gltf", "external")
    calls = []
    real = reader.read_gltf

    def counting(*a, **kw):
        calls.append(kw)
        return real(*a, **kw)

    monkeypatch.setattr(reader, "read_gltf", counting)
    a = load_scene_file(p)
    with caplog.at_level(logging.WARNING):
        b = load_scene_file(p)
    assert len(calls) == 1 and "EXT_unknown" in caplog.text  # a hit, and the warning again
    np.testing.assert_array_equal(b.objects[0].mesh.vertices, a.objects[0].mesh.vertices)
    # the camera and view-resolution arguments are part of the key
    top = load_scene_file(p, camera="top")
    assert len(calls) == 2 and top.camera.position[1] == 9.0
    assert load_scene_file(p, camera="1").camera.position[1] == 9.0 and len(calls) == 3
    assert load_scene_file(p).camera.position[1] == 3.0 and len(calls) == 3
    # a changed external buffer is noticed
    binf = tmp_path / "c.bin"
    raw = bytearray(binf.read_bytes())
    raw[0:4] = struct.pack("<f", -3.0)  # x of vertex 0
    binf.write_bytes(bytes(raw))
    c = load_scene_file(p)
    assert len(calls) == 4 and c.objects[0].mesh.vertices[:, 0].min() == -3.0
    # a changed external image is noticed
    (tmp_path / "image 0.png").write_bytes(png_bytes(np.full((4, 4, 3), 255, np.uint8)))
    d = load_scene_file(p)
    assert len(calls) == 5
    np.testing.assert_array_equal(d.materials["floor"].albedo, [0.5, 0.5, 0.5])


@pytest.mark.parametrize("name", AREA_LIGHT_SCENES)
def test_area_light_scene_refused(name, tmp_path):
    """A scene with an area light is refused by the glb writer with the light's key, and nothing is written."""
    sc = load_scene(name)
    with pytest.raises(SceneError, match=r"lights\[0\]: rect lights cannot be written to glTF"):
        write_glb(sc, tmp_path / "x.glb")
    assert not (tmp_path / "x.glb").exists()


# ---------------------------------------------------------------------------
# one vocabulary: the same fault gives the same words from the TOML and the glTF reader

from test_scenes import DEL  # noqa: E402
from test_scenes import base as toml_base  # noqa: E402
from test_scenes import mutate as toml_mutate  # noqa: E402
from test_scenes import write as toml_write  # noqa: E402


def _del(path):
    def mutate(g):
        t = g.doc
        for k in path[:-1]:
            t = t[k]
        del t[path[-1]]
    return mutate


YFOV = ["cameras", 0, "perspective", "yfov"]
SAME_FAULT = [
    # (id, TOML path, TOML value, TOML key, glTF mutation, glTF key, the whole message both readers give)
    ("string_for_number", ("camera", "fov_y"), "wide", "camera.fov_y",
     _set(YFOV, "wide"), "cameras[0].perspective.yfov", "must be a number, got a string"),
    ("missing_key", ("camera", "fov_y"), DEL, "camera.fov_y",
     _del(YFOV), "cameras[0].perspective.yfov", "required key is missing"),
    ("negative_distance", ("camera", "near"), -1.5, "camera.near",
     _set(["cameras", 0, "perspective", "znear"], -1.5), "cameras[0].perspective.znear", "must be in (0, inf), got -1.5"),
    ("short_array", ("camera", "position"), [0.0, 1.0], "camera.position",
     _set(["nodes", 0, "translation"], [0.0, 1.0]), "nodes[0].translation", "must be 3 numbers, got an array of 2"),
    ("string_in_array", ("camera", "position"), [0.0, "up", 1.0], "camera.position",
     _set(["nodes", 0, "translation"], [0.0, "up", 1.0]), "nodes[0].translation", "must be 3 numbers, got a string at index 1"),
    ("infinite_in_array", ("camera", "position"), [math.inf, 0.0, 1.0], "camera.position",
     _set(["nodes", 0, "translation"], [10**400, 0.0, 1.0]), "nodes[0].translation", "must be finite, got inf at index 0"),
    ("number_for_integer", ("objects", 2, "subdivisions"), 2.5, "objects[2].subdivisions",
     _set(["accessors", 0, "count"], 2.5), "accessors[0].count", "must be an integer, got a number"),
    ("integer_for_boolean", ("lights", 0, "casts_shadows"), 1, "lights[0].casts_shadows",
     _set(["nodes", 0, "extras"], {"texval": {"casts_shadows": 1}}), "nodes[0].extras.texval.casts_shadows",
     "must be true or false, got an integer"),
    ("negative_in_array", ("lights", 1, "intensity"), [1.0, -2.0, 1.0], "lights[1].intensity",
     _set(["extensions", "KHR_lights_punctual", "lights", 0, "color"], [1.0, -2.0, 1.0]), f"{L0}.color",
     None),  # the bounds differ ([0, inf) against [0, 1]): the words around them do not
]


def _toml_fault(tmp_path, where, value):
    d = toml_mutate(toml_base(), where, value)
    f = toml_write(tmp_path, d)
    with pytest.raises(SceneError) as ei:
        load_scene_file(f)
    return ei.value


def _gltf_fault(tmp_path, mutation):
    g = base_doc()
    mutation(g)
    with pytest.raises(SceneError) as ei:
        read_gltf(g.write(tmp_path / "bad.gltf"))
    return ei.value


@pytest.mark.parametrize("case", SAME_FAULT, ids=[c[0] for c in SAME_FAULT])
def test_same_fault_same_words_in_toml_and_gltf(tmp_path, case):
    ident, where, value, tkey, mutation, gkey, words = case
    t = _toml_fault(tmp_path, where, value)
    g = _gltf_fault(tmp_path, mutation)
    assert (t.key, g.key) == (tkey, gkey), (str(t), str(g))
    if words is None:
        assert t.message == "every value must be in [0, inf), got -2 at index 1", str(t)
        assert g.message == "every value must be in [0, 1], got -2 at index 1", str(g)
    else:
        assert t.message == words, str(t)
        assert g.message == words, str(g)


def test_unknown_name_same_words_in_toml_and_gltf(tmp_path):
    """An unknown light type: the same sentence, each listing its own types, each with the nearest."""
    t = _toml_fault(tmp_path, ("lights", 0, "type"), "spto")
    g = _gltf_fault(tmp_path, _set(["extensions", "KHR_lights_punctual", "lights", 0, "type"], "spto"))
    assert t.message == (
        "unknown light type 'spto' (one of 'spot', 'point', 'directional', 'rect', 'disk', 'sphere'); did you mean 'spot'?"
    )
    assert g.message == "unknown light type 'spto' (one of 'spot', 'point', 'directional'); did you mean 'spot'?"


def test_mapping_fault_names_the_format_word(tmp_path):
    """A mapping is 'a table' in TOML and 'a JSON object' in glTF, in the same sentence."""
    t = _toml_fault(tmp_path, ("camera",), 3)
    g = _gltf_fault(tmp_path, _set(["cameras", 0, "perspective"], 3))
    assert (t.key, t.message) == ("camera", "must be a table, got an integer")
    assert (g.key, g.message) == ("cameras[0].perspective", "must be a JSON object, got an integer")
    t = _toml_fault(tmp_path, ("camera", "fov_y"), {"a": 1.0})
    g = _gltf_fault(tmp_path, _set(YFOV, {"a": 1.0}))
    assert t.message == "must be a number, got a table"
    assert g.message == "must be a number, got a JSON object"


def test_one_glb_reader_for_scenes_and_mesh_files(tmp_path):
    """A truncated GLB is refused with the same container words as a glTF scene and as a TOML mesh file."""
    g = base_doc()
    raw = g.write(tmp_path / "whole.glb", "glb").read_bytes()
    cut = tmp_path / "cut.glb"
    cut.write_bytes(raw[:-10])
    expected = f"GLB file truncated: its header says {len(raw)} bytes, the file has {len(raw) - 10}"
    with pytest.raises(SceneError) as ei:
        read_gltf(cut)
    assert (ei.value.key, ei.value.message) == ("", expected)
    d = toml_base()
    d["objects"].append({"shape": "mesh", "file": "cut.glb", "material": "grey"})
    with pytest.raises(SceneError) as ei:
        load_scene_file(toml_write(tmp_path, d))
    assert ei.value.key == "objects[3].file"
    assert ei.value.message == f"cannot read mesh file {cut}: {expected}"
    # the whole file is read by both (and its normals are found through the same chunks)
    d["objects"][-1]["file"] = "whole.glb"
    s = load_scene_file(toml_write(tmp_path, d))
    np.testing.assert_allclose(s.objects[-1].mesh.normals, np.tile([0.0, 1.0, 0.0], (4, 1)), atol=0)
