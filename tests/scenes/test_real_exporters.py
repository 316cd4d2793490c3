"""Files written by real glTF exporters load and measure like the same scene written as TOML.

Two exporters, each a small scene (a floor, a group holding a box and a sphere,
one light, a named camera) at a small view, so each test takes seconds:

* three.js r187 (the version texval pins in ``package-lock.json``): the scene
  is built in node by ``tests/scenes/threejs_export_glb.mjs`` and written by
  three's own ``GLTFExporter`` (binary). three writes ``innerConeAngle ==
  outerConeAngle`` for the hard-edged ``SpotLight`` (penumbra 0), which the
  reader takes as texval's hard cone with one note line.
* trimesh: ``trimesh.exchange.gltf.export_glb``. trimesh has no light of its
  own in glTF, so the test gives it one the way trimesh's exporter carries
  extensions: ``scene.metadata["gltf_extensions"]`` becomes the file's
  top-level ``extensions`` (the ``KHR_lights_punctual`` light list) and a
  graph edge's ``metadata["gltf_extensions"]`` becomes that node's
  ``extensions`` (the node that places the light). No JSON is patched.

Each file's ``texval compare`` result is checked against the result of its
twin, a format-1 TOML file written here by hand from the scene's numbers (not
from the glTF file nor through the glTF reader): the same receivers, acne,
leak, boundary error and edge-band errors, within one silhouette pixel
(float32 vertices in the file; ``tests/tolerances.py``; measured: equal). The
two scene models are compared too, since the shadow metrics depend on
visibility only: the light in texval's units (three's candela and trimesh's
lux over 683 lm/W), the camera, the albedos and each object's bounds.

node is required, not optional: CI installs it (``setup.sh``), so a missing
node or ``node_modules/three`` fails these tests rather than skipping them.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from texval.cli import main
from tolerances import (
    REAL_EXPORTER_BOUNDARY_TOL_PX,
    REAL_EXPORTER_MIN_BOUNDARY_PIXELS,
    REAL_EXPORTER_PIXEL_FLIPS,
    REAL_EXPORTER_RATE_TOL,
)

HERE = Path(__file__).resolve().parent
EXPORT_SCRIPT = HERE / "threejs_export_glb.mjs"
SHADOW_MAP = "512"
METRICS = ("receiver_pixels", "acne_rate", "leak_rate", "boundary_error_px", "boundary_pixels")
EDGE_METRICS = ("edge_pixels", "edge_mae", "edge_flip", "texel_world")


def ry(deg: float) -> np.ndarray:
    """Rotation about +y by ``deg`` degrees (right-handed, as three's ``rotation.y`` and format 1's ``rotate``)."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def toml_vec(v) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def compare_json(args: list[str], capsys, caplog) -> tuple[dict, list[str]]:
    """``texval compare ARGS --json``: the result and the warnings logged (the lines the CLI prints)."""
    capsys.readouterr()
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        rc = main(["compare", *args, "--resolution", SHADOW_MAP, "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out), [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]


def shadow_metrics(result: dict) -> dict:
    (light,) = result["lights"]
    assert light["status"] == "ok"
    return {k: light[k] for k in METRICS + EDGE_METRICS}


def assert_same_metrics(got: dict, twin: dict) -> None:
    print({k: (got[k], twin[k]) for k in METRICS + EDGE_METRICS})
    # the views see receivers and shadow edges: the equality is not vacuous, and the
    # boundary mean is over enough pixels for its tolerance (tests/tolerances.py)
    assert got["receiver_pixels"] > 5000 and got["boundary_pixels"] >= REAL_EXPORTER_MIN_BOUNDARY_PIXELS
    for k in ("receiver_pixels", "boundary_pixels"):
        assert abs(got[k] - twin[k]) <= REAL_EXPORTER_PIXEL_FLIPS, k
    for k in ("acne_rate", "leak_rate"):
        assert got[k] == pytest.approx(twin[k], abs=REAL_EXPORTER_RATE_TOL), k
    assert got["boundary_error_px"] == pytest.approx(twin["boundary_error_px"], abs=REAL_EXPORTER_BOUNDARY_TOL_PX)
    # the edge band's means of values in [0, 1]: one flipped pixel moves them by at most 2/(n - 1)
    n = twin["edge_pixels"]
    assert n > 100 and abs(got["edge_pixels"] - n) <= REAL_EXPORTER_PIXEL_FLIPS
    for k in ("edge_mae", "edge_flip"):
        assert got[k] == pytest.approx(twin[k], abs=2.0 * REAL_EXPORTER_PIXEL_FLIPS / (n - 1)), k
    assert got["texel_world"] == pytest.approx(twin["texel_world"], rel=1e-6)  # the same light frustum


def assert_same_model(glb: Path, toml: Path, **options) -> None:
    """The two files' scene models: the same light in texval's units, camera, albedos and triangles.

    The shadow metrics depend on visibility only, so a light's intensity (a
    candela or lux conversion) is checked here.
    """
    from texval.scenes import load_scene

    a, b = load_scene(str(glb), **options), load_scene(str(toml))
    (la,), (lb,) = a.lights, b.lights
    assert la.type == lb.type
    for k in ("intensity", "irradiance", "position", "direction"):
        if hasattr(lb, k):
            np.testing.assert_allclose(getattr(la, k), getattr(lb, k), rtol=1e-12, atol=1e-12, err_msg=k)
    if lb.type == "spot":
        np.testing.assert_allclose(la.axis, lb.axis, atol=1e-12)
        assert la.cutoff == pytest.approx(lb.cutoff, rel=1e-12)
    ca, cb = a.camera, b.camera
    assert ca.resolution == cb.resolution
    np.testing.assert_allclose(np.stack(ca.basis()), np.stack(cb.basis()), atol=1e-12)
    np.testing.assert_allclose(ca.position, cb.position, atol=1e-12)
    assert ca.fov_y == pytest.approx(cb.fov_y, rel=1e-12)
    assert (ca.near, ca.far) == pytest.approx((cb.near, cb.far), rel=1e-6)
    assert len(a.objects) == len(b.objects)
    for oa, ob in zip(a.objects, b.objects):
        np.testing.assert_allclose(a.materials[oa.material].albedo, b.materials[ob.material].albedo, rtol=1e-6)
        assert oa.mesh.faces.shape == ob.mesh.faces.shape
        # the same surface: each file's triangles cover the same bounds (their order may differ)
        for f in (np.min, np.max):
            np.testing.assert_allclose(f(oa.mesh.vertices, axis=0), f(ob.mesh.vertices, axis=0), atol=1e-6)


# ---------------------------------------------------------------------------
# three.js


#: The three.js scene, in three's terms (metres, degrees, candela): the node
#: script builds it, :func:`threejs_twin_toml` writes it as format 1.
THREE_SPEC = {
    "name": "three_export",
    "albedo": [0.6, 0.6, 0.6],
    "floor": {"size": 16.0, "albedo": [0.5, 0.5, 0.5]},
    "group": {"position": [0.3, 0.0, -0.2], "rotate_y": 30.0},
    "box": {"size": 1.0, "position": [-1.1, 0.5, 0.3], "rotate_y": 25.0},
    "sphere": {"radius": 0.6, "width_segments": 32, "height_segments": 16, "position": [1.0, 0.6, -0.2]},
    # 27320 cd = 40 W/sr at 683 lm/W (texval.conventions)
    "spot": {"intensity_cd": 27320.0, "angle": 60.0, "position": [3.5, 3.0, 2.5], "target": [0.0, 0.0, 0.0]},
    "camera": {"name": "main", "fov_y": 40.0, "resolution": [128, 96], "near": 0.1, "far": 50.0,
               "position": [0.0, 5.0, 6.0], "look_at": [0.0, 0.3, 0.0]},
}


def three_sphere_obj(path: Path, radius: float, width_segments: int, height_segments: int) -> Path:
    """three's ``SphereGeometry`` (r187, full sphere) written out in numpy as an OBJ with its normals.

    Rings from the +y pole (theta = 0) to the -y pole, vertex (-r_ring cos phi,
    y, r_ring sin phi), normal = the normalised position; each quad (a, b, c,
    d) gives (a, b, d) and (b, c, d), the pole rows only the one that is not
    degenerate.
    """
    grid, verts = [], []
    for iy in range(height_segments + 1):
        theta = iy / height_segments * math.pi
        y = radius * math.cos(theta)
        ring = math.sqrt(radius * radius - y * y)
        row = []
        for ix in range(width_segments + 1):
            phi = ix / width_segments * 2.0 * math.pi
            row.append(len(verts))
            verts.append((-ring * math.cos(phi), y, ring * math.sin(phi)))
        grid.append(row)
    faces = []
    for iy in range(height_segments):
        for ix in range(width_segments):
            a, b, c, d = grid[iy][ix + 1], grid[iy][ix], grid[iy + 1][ix], grid[iy + 1][ix + 1]
            if iy != 0:
                faces.append((a, b, d))
            if iy != height_segments - 1:
                faces.append((b, c, d))
    v = np.asarray(verts)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in v] + [f"vn {x:.17g} {y:.17g} {z:.17g}" for x, y, z in n]
    lines += ["f " + " ".join(f"{i + 1}//{i + 1}" for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def threejs_twin_toml(tmp: Path, spec: dict) -> Path:
    """The three.js scene as format 1: the group's transform composed by hand onto its children."""
    g_pos, g_rot = np.asarray(spec["group"]["position"]), ry(spec["group"]["rotate_y"])
    box, sph, spot, cam = spec["box"], spec["sphere"], spec["spot"], spec["camera"]
    three_sphere_obj(tmp / "sphere.obj", sph["radius"], sph["width_segments"], sph["height_segments"])
    watts = spot["intensity_cd"] / 683.0
    text = f"""\
format = 1
name = "{spec['name']}_twin"

[camera]
position = {toml_vec(cam['position'])}
look_at = {toml_vec(cam['look_at'])}
fov_y = {float(cam['fov_y'])!r}
resolution = [{cam['resolution'][0]}, {cam['resolution'][1]}]
near = {float(cam['near'])!r}
far = {float(cam['far'])!r}

[[lights]]
type = "spot"
position = {toml_vec(spot['position'])}
look_at = {toml_vec(spot['target'])}
cutoff = {float(spot['angle'])!r}
intensity = {toml_vec([watts] * 3)}

[materials.floor]
type = "diffuse"
albedo = {toml_vec(spec['floor']['albedo'])}

[materials.grey]
type = "diffuse"
albedo = {toml_vec(spec['albedo'])}

[[objects]]
shape = "plane"
size = {toml_vec([spec['floor']['size']] * 2)}
material = "floor"

[[objects]]
shape = "box"
size = {toml_vec([box['size']] * 3)}
material = "grey"
translate = {toml_vec(g_pos + g_rot @ box['position'])}
rotate = {toml_vec([0.0, spec['group']['rotate_y'] + box['rotate_y'], 0.0])}

[[objects]]
shape = "mesh"
file = "sphere.obj"
material = "grey"
translate = {toml_vec(g_pos + g_rot @ sph['position'])}
rotate = {toml_vec([0.0, spec['group']['rotate_y'], 0.0])}
"""
    p = tmp / "twin.toml"
    p.write_text(text)
    return p


def threejs_glb(tmp: Path, spec: dict) -> Path:
    """Run the node script: three's GLTFExporter writes ``three.glb``. No node or three is a failure."""
    from texval.rasterized.threejs.session import find_three

    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not on PATH: setup.sh installs it (Debian's nodejs); this test needs it")
    three = find_three().parent  # EnvironmentMissing (run `npm ci`) when three is missing or not the pinned one
    (tmp / "spec.json").write_text(json.dumps(spec))
    out = tmp / "three.glb"
    done = subprocess.run([node, str(EXPORT_SCRIPT), str(tmp / "spec.json"), str(out), str(three)],
                          capture_output=True, text=True, timeout=60, cwd=HERE)
    assert done.returncode == 0, done.stderr
    assert "THREE.GLTFExporter" not in done.stderr, done.stderr  # three warned (a light direction or decay lost)
    assert done.stdout.rstrip().endswith("three r187)"), done.stdout  # the pinned three ran
    return out


def test_threejs_gltf_exporter_glb_measures_like_its_toml_twin(tmp_path, capsys, caplog):
    """three.js's GLTFExporter .glb: one note for the hard cone, and the TOML twin's shadow metrics."""
    glb = threejs_glb(tmp_path, THREE_SPEC)
    doc_light = _glb_json(glb)["extensions"]["KHR_lights_punctual"]["lights"][0]
    assert doc_light["spot"]["innerConeAngle"] == doc_light["spot"]["outerConeAngle"]  # what three writes
    w, h = THREE_SPEC["camera"]["resolution"]
    got, warned = compare_json([str(glb), "--camera", "main", "--view-resolution", f"{w},{h}"], capsys, caplog)
    # one note line, and nothing else approximated
    assert len(warned) == 1 and "innerConeAngle equals outerConeAngle" in warned[0], warned
    assert "spot light 'key'" in warned[0] and "hard" in warned[0]
    toml = threejs_twin_toml(tmp_path, THREE_SPEC)
    twin, twin_warned = compare_json([str(toml)], capsys, caplog)
    assert twin_warned == []
    assert_same_model(glb, toml, camera="main", view_resolution=(w, h))
    assert_same_metrics(shadow_metrics(got), shadow_metrics(twin))


def _glb_json(path: Path) -> dict:
    raw = path.read_bytes()
    n = int.from_bytes(raw[12:16], "little")
    return json.loads(raw[20 : 20 + n])


# ---------------------------------------------------------------------------
# trimesh


#: The trimesh scene (metres, degrees, lux). trimesh writes no lights of its
#: own: the directional light goes in through its exporter's extension hooks.
TRIMESH_SPEC = {
    "name": "trimesh_export",
    "albedo": 0.6,
    "floor": {"size": 10.0},
    "group": {"position": [0.3, 0.0, -0.2], "rotate_y": 30.0},
    "box": {"size": 1.0, "position": [-1.1, 0.5, 0.3], "rotate_y": 25.0},
    "sphere": {"radius": 0.6, "subdivisions": 4, "position": [1.0, 0.6, -0.2]},
    # 1366 lx = 2 W/m^2 at 683 lm/W (texval.conventions)
    "sun": {"illuminance_lux": 1366.0, "direction": [-0.6, -0.7, -0.4]},
    "camera": {"name": "main", "fov_y": 50.0, "resolution": [128, 128], "near": 0.05,
               "position": [0.0, 5.0, 6.0], "look_at": [0.0, 0.3, 0.0]},
}


def frame(position, forward) -> np.ndarray:
    """A node matrix whose -z is ``forward`` and +y the true up (glTF's cameras and lights)."""
    f = np.asarray(forward, float) / np.linalg.norm(forward)
    r = np.cross(f, [0.0, 1.0, 0.0])
    r /= np.linalg.norm(r)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, np.cross(r, f), -f, position
    return m


def trs(position, rotate_y=0.0) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = ry(rotate_y), position
    return m


def trimesh_glb(tmp: Path, spec: dict) -> Path:
    """``trimesh.exchange.gltf.export_glb`` of the scene, with the light through trimesh's extension hooks."""
    import trimesh
    from trimesh.visual.material import PBRMaterial

    def diffuse(mesh, name):
        grey = float(spec["albedo"])
        mat = PBRMaterial(name=name, baseColorFactor=[grey, grey, grey, 1.0], metallicFactor=0.0, roughnessFactor=1.0)
        mesh.visual = trimesh.visual.TextureVisuals(material=mat)
        return mesh

    half = spec["floor"]["size"] / 2.0
    floor = trimesh.Trimesh([[-half, 0, half], [half, 0, half], [half, 0, -half], [-half, 0, -half]],
                            [[0, 1, 2], [0, 2, 3]], process=False)
    box = trimesh.creation.box(extents=[spec["box"]["size"]] * 3)
    box.unmerge_vertices()  # flat shading: one normal per face corner, as format 1's box
    s = spec["sphere"]
    sphere = trimesh.creation.icosphere(subdivisions=s["subdivisions"], radius=s["radius"])
    sphere.vertex_normals = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)

    sc = trimesh.Scene(base_frame="world")
    sc.add_geometry(diffuse(floor, "floor"), node_name="floor", geom_name="floor")
    sc.graph.update(frame_to="group", frame_from="world", matrix=trs(spec["group"]["position"], spec["group"]["rotate_y"]))
    sc.add_geometry(diffuse(box, "box"), node_name="box", geom_name="box", parent_node_name="group",
                    transform=trs(spec["box"]["position"], spec["box"]["rotate_y"]))
    sc.add_geometry(diffuse(sphere, "sphere"), node_name="sphere", geom_name="sphere", parent_node_name="group",
                    transform=trs(s["position"]))
    c = spec["camera"]
    fov = float(c["fov_y"])
    # trimesh writes aspectRatio = fov[0] / fov[1] (a ratio of angles, not of tangents):
    # only a square view gives the file the aspect ratio of its pixels
    assert c["resolution"][0] == c["resolution"][1]
    sc.camera = trimesh.scene.Camera(name=c["name"], resolution=c["resolution"], fov=(fov, fov), z_near=c["near"])
    sc.camera_transform = frame(c["position"], np.subtract(c["look_at"], c["position"]))
    sun = spec["sun"]
    sc.graph.update(frame_to="sun", frame_from="world", matrix=frame([0.0, 0.0, 0.0], sun["direction"]),
                    metadata={"gltf_extensions": {"KHR_lights_punctual": {"light": 0}}})
    sc.metadata["gltf_extensions"] = {"KHR_lights_punctual": {"lights": [
        {"name": "sun", "type": "directional", "intensity": sun["illuminance_lux"]}]}}
    out = tmp / "trimesh.glb"
    out.write_bytes(trimesh.exchange.gltf.export_glb(sc, include_normals=True))
    return out


def trimesh_twin_toml(tmp: Path, spec: dict) -> Path:
    """The trimesh scene as format 1 (its icosphere is format 1's sphere)."""
    g_pos, g_rot = np.asarray(spec["group"]["position"]), ry(spec["group"]["rotate_y"])
    box, sph, sun, cam = spec["box"], spec["sphere"], spec["sun"], spec["camera"]
    grey = toml_vec([spec["albedo"]] * 3)
    text = f"""\
format = 1
name = "{spec['name']}_twin"

[camera]
position = {toml_vec(cam['position'])}
look_at = {toml_vec(cam['look_at'])}
fov_y = {float(cam['fov_y'])!r}
resolution = [{cam['resolution'][0]}, {cam['resolution'][1]}]
near = {float(cam['near'])!r}

[[lights]]
type = "directional"
direction = {toml_vec(sun['direction'])}
irradiance = {toml_vec([sun['illuminance_lux'] / 683.0] * 3)}

[materials.floor]
type = "diffuse"
albedo = {grey}

[materials.box]
type = "diffuse"
albedo = {grey}

[materials.sphere]
type = "diffuse"
albedo = {grey}

[[objects]]
shape = "plane"
size = {toml_vec([spec['floor']['size']] * 2)}
material = "floor"

[[objects]]
shape = "box"
size = {toml_vec([box['size']] * 3)}
material = "box"
translate = {toml_vec(g_pos + g_rot @ box['position'])}
rotate = {toml_vec([0.0, spec['group']['rotate_y'] + box['rotate_y'], 0.0])}

[[objects]]
shape = "sphere"
radius = {float(sph['radius'])!r}
subdivisions = {int(sph['subdivisions'])}
material = "sphere"
translate = {toml_vec(g_pos + g_rot @ sph['position'])}
rotate = {toml_vec([0.0, spec['group']['rotate_y'], 0.0])}
"""
    p = tmp / "twin.toml"
    p.write_text(text)
    return p


def test_trimesh_glb_measures_like_its_toml_twin(tmp_path, capsys, caplog):
    """trimesh's .glb (meshes, a camera, a directional light through its extension hooks): no warning,
    and the TOML twin's shadow metrics."""
    glb = trimesh_glb(tmp_path, TRIMESH_SPEC)
    doc = _glb_json(glb)
    assert doc["asset"]["generator"].startswith("https://github.com/mikedh/trimesh")
    assert "zfar" not in doc["cameras"][0]["perspective"]  # far is fitted to the scene, as the twin's
    w, h = TRIMESH_SPEC["camera"]["resolution"]
    got, warned = compare_json([str(glb), "--camera", "main", "--view-resolution", f"{w},{h}"], capsys, caplog)
    assert warned == []
    toml = trimesh_twin_toml(tmp_path, TRIMESH_SPEC)
    twin, twin_warned = compare_json([str(toml)], capsys, caplog)
    assert twin_warned == []
    assert_same_model(glb, toml, camera="main", view_resolution=(w, h))
    assert_same_metrics(shadow_metrics(got), shadow_metrics(twin))
