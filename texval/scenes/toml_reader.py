"""The TOML reader of scene format 1 (public through :mod:`texval.scenes.loader`).

:func:`load_scene_file` reads one TOML file (see ``scene-format.md``),
validates every key before anything is built, triangulates the objects in
world space (float64) and reads the textures. A file that breaks a rule is
refused with a :class:`~texval.errors.SceneError` naming the file, the key
path (``objects[2].rotate``, ``lights[0].cutoff``, ``materials.grey.albedo``,
``camera.fov_y``) and what was wrong. Nothing is ever silently fixed.

Geometry (before the object's transform):

* ``plane``: rectangle ``size = [sx, sz]`` in the xz plane centred at the
  origin, normal +y, two triangles; ``u = x / sx + 0.5`` (along +x),
  ``v = 0.5 - z / sz`` (along -z).
* ``box``: trimesh's ``creation.box``, flat shaded.
* ``sphere``: trimesh's ``creation.icosphere``, smooth normals (the
  normalised vertex position). Both are built by
  :mod:`texval.scenes.primitives`, which gives trimesh's arrays bit for bit
  without importing trimesh.
* ``mesh``: PLY, OBJ, glTF or GLB through trimesh (``process=False``, the
  file's node transforms applied). The file's UVs are kept; its vertex
  normals are used only when the file really has them (PLY ``nx/ny/nz``
  vertex properties, OBJ ``vn`` lines, glTF ``NORMAL`` attributes),
  otherwise the mesh is flat shaded.

Flat-shaded geometry is stored unwelded (one vertex per face corner with the
face normal). Faces are counter-clockwise seen from the front. The
object-to-world matrix is ``T * Rz * Ry * Rx * S``; normals are transformed
with the inverse transpose and renormalised, and a transform with negative
determinant has its winding flipped so that the geometric normal keeps
pointing to the front.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tomllib
from pathlib import Path

import numpy as np

from texval.scenes.geometry import fit_near_far, meshes_box, object_to_world, transform_geometry, unweld
from texval.scenes.images import read_texture
from texval.scenes.meshes import MESH_SUFFIXES, load_mesh_file
from texval.scenes.model import (
    Camera,
    DirectionalLight,
    DiskLight,
    Material,
    Mesh,
    PointLight,
    RectLight,
    Scene,
    SceneObject,
    SphereLight,
    SpotLight,
    Texture,
)
from texval.scenes.validate import Checker, is_number, quoted, sub_key

__all__ = ["TomlReader", "load_scene_file", "FORMAT", "MAX_SUBDIVISIONS"]

FORMAT = 1
MAX_SUBDIVISIONS = 8
_NAME_RE = re.compile(r"[a-z0-9_-]+")

_TOP_KEYS = ("format", "name", "description", "camera", "lights", "materials", "objects")
_CAMERA_KEYS = ("position", "look_at", "up", "fov_y", "resolution", "near", "far")
_LIGHT_KEYS = {
    "spot": ("type", "position", "look_at", "cutoff", "intensity", "casts_shadows"),
    "point": ("type", "position", "intensity", "casts_shadows"),
    "directional": ("type", "direction", "irradiance", "casts_shadows"),
    "rect": ("type", "position", "look_at", "size", "radiance", "casts_shadows"),
    "disk": ("type", "position", "look_at", "radius", "radiance", "casts_shadows"),
    "sphere": ("type", "position", "radius", "radiance", "casts_shadows"),
}
_MATERIAL_KEYS = {
    "diffuse": ("type", "albedo", "opacity"),
    "mirror": ("type", "opacity"),
    "emissive": ("type", "radiance", "opacity"),
    "glossy": ("type", "albedo", "specular", "roughness", "opacity"),
}
_OBJECT_COMMON = ("shape", "material", "translate", "rotate", "scale", "casts_shadows")
_SHAPE_KEYS = {
    "plane": ("size",),
    "box": ("size",),
    "sphere": ("radius", "subdivisions"),
    "mesh": ("file",),
}


def _union(*groups) -> tuple[str, ...]:
    out: list[str] = []
    for g in groups:
        for k in g:
            if k not in out:
                out.append(k)
    return tuple(out)


# --------------------------------------------------------------------------
# the reader


class TomlReader(Checker):
    """One TOML scene file of format 1: ``TomlReader(path).read()``."""

    # -- values of format 1 ------------------------------------------------------

    def ranged(self, v, key, lo=None, hi=None, lo_open=True, hi_open=True) -> float:
        """A number in an interval, open at both ends unless told."""
        return self.number(v, key, lo, hi, lo_open, hi_open)

    def vec(self, v, key, n=3, lo=None, hi=None, lo_open=True, hi_open=True, what=None) -> np.ndarray:
        """``n`` numbers in an interval, open at both ends unless told."""
        return self.numbers(v, key, n, lo, hi, lo_open, hi_open, what)

    def direction(self, v, key) -> np.ndarray:
        d = self.vec(v, key)
        length = float(np.linalg.norm(d))
        if length == 0.0 or not np.all(np.isfinite(d / length)):
            self.fail(key, "must not have zero length")
        return d

    def file_path(self, v, key, what="file") -> Path:
        s = self.string(v, key)
        if not s:
            self.fail(key, f"must name a {what}, got an empty string")
        p = Path(s)
        if not p.is_absolute():
            p = self.base / p
        if not p.is_file():
            self.fail(key, f"{what} not found: {p}")
        return p

    # -- sections ------------------------------------------------------------

    def camera(self, tbl) -> dict:
        tbl = self.table(tbl, "camera")
        self.keys(tbl, "camera", _CAMERA_KEYS, ("position", "look_at", "fov_y", "resolution"))
        pos = self.vec(tbl["position"], "camera.position")
        look = self.vec(tbl["look_at"], "camera.look_at")
        if np.linalg.norm(look - pos) == 0.0:
            self.fail("camera.look_at", "must not equal camera.position")
        up = self.direction(tbl["up"], "camera.up") if "up" in tbl else np.array([0.0, 1.0, 0.0])
        f = (look - pos) / np.linalg.norm(look - pos)
        u = up / np.linalg.norm(up)
        if np.linalg.norm(np.cross(f, u)) < 1e-9:
            self.fail("camera.up", "must not be parallel to the view direction (look_at - position)")
        fov = self.ranged(tbl["fov_y"], "camera.fov_y", 1.0, 179.0)
        res = tbl["resolution"]
        if not isinstance(res, list) or len(res) != 2:
            self.fail("camera.resolution", f"must be 2 integers [width, height], got {self.tname(res)}")
        w = self.integer(res[0], "camera.resolution", 1, 8192)
        h = self.integer(res[1], "camera.resolution", 1, 8192)
        near = self.ranged(tbl["near"], "camera.near", 0.0) if "near" in tbl else None
        far = self.ranged(tbl["far"], "camera.far", 0.0) if "far" in tbl else None
        if near is not None and far is not None and not near < far:
            self.fail("camera.far", f"must be greater than camera.near ({near:g}), got {far:g}")
        return dict(position=pos, look_at=look, up=up, fov_y=fov, resolution=(w, h), near=near, far=far)

    def kind(self, tbl, prefix, tkey, options, what, common=()):
        """Validate the discriminating key (``type`` or ``shape``)."""
        if tkey not in tbl:
            self.keys(tbl, prefix, _union(common, (tkey,), *options.values()))
            self.fail(sub_key(prefix, tkey), "required key is missing")
        t = self.choice(tbl[tkey], sub_key(prefix, tkey), options, what)
        return t

    def light(self, tbl, key):
        tbl = self.table(tbl, key)
        t = self.kind(tbl, key, "type", _LIGHT_KEYS, "light type")
        known = _LIGHT_KEYS[t]
        self.keys(tbl, key, known, [k for k in known if k not in ("type", "casts_shadows")], f" for a {t} light")
        cs = self.boolean(tbl["casts_shadows"], f"{key}.casts_shadows") if "casts_shadows" in tbl else True
        if t == "spot":
            pos = self.vec(tbl["position"], f"{key}.position")
            look = self.vec(tbl["look_at"], f"{key}.look_at")
            if np.linalg.norm(look - pos) == 0.0:
                self.fail(f"{key}.look_at", f"must not equal {key}.position")
            cutoff = self.ranged(tbl["cutoff"], f"{key}.cutoff", 0.0, 90.0)
            inten = self.vec(tbl["intensity"], f"{key}.intensity", lo=0.0, lo_open=False)
            return SpotLight(position=pos, look_at=look, cutoff=cutoff, intensity=inten, casts_shadows=cs)
        if t == "point":
            pos = self.vec(tbl["position"], f"{key}.position")
            inten = self.vec(tbl["intensity"], f"{key}.intensity", lo=0.0, lo_open=False)
            return PointLight(position=pos, intensity=inten, casts_shadows=cs)
        if t in ("rect", "disk", "sphere"):
            return self.area_light(tbl, key, t, cs)
        d = self.direction(tbl["direction"], f"{key}.direction")
        irr = self.vec(tbl["irradiance"], f"{key}.irradiance", lo=0.0, lo_open=False)
        return DirectionalLight(direction=d, irradiance=irr, casts_shadows=cs)

    def area_light(self, tbl, key, t, cs):
        """A ``rect``, ``disk`` or ``sphere`` light (keys already checked)."""
        pos = self.vec(tbl["position"], f"{key}.position")
        rad = self.vec(tbl["radiance"], f"{key}.radiance", lo=0.0, lo_open=False, what="3 numbers >= 0 (W/(m^2 sr))")
        if t == "sphere":
            r = self.ranged(tbl["radius"], f"{key}.radius", 0.0)
            return SphereLight(position=pos, radius=r, radiance=rad, casts_shadows=cs)
        look = self.vec(tbl["look_at"], f"{key}.look_at")
        with np.errstate(over="ignore"):
            dist = float(np.linalg.norm(look - pos))
        if dist == 0.0:
            self.fail(f"{key}.look_at", f"must not equal {key}.position (it sets the {t} light's emitting side)")
        if not math.isfinite(dist):
            self.fail(f"{key}.look_at", f"is too far from {key}.position: their distance overflows")
        if t == "rect":
            size = self.vec(tbl["size"], f"{key}.size", 2, lo=0.0, what="2 positive numbers [w, h] (metres)")
            return RectLight(position=pos, look_at=look, size=size, radiance=rad, casts_shadows=cs)
        r = self.ranged(tbl["radius"], f"{key}.radius", 0.0)
        return DiskLight(position=pos, look_at=look, radius=r, radiance=rad, casts_shadows=cs)

    def material_spec(self, name, tbl) -> dict:
        key = sub_key("materials", name)
        tbl = self.table(tbl, key)
        t = self.kind(tbl, key, "type", _MATERIAL_KEYS, "material type")
        known = _MATERIAL_KEYS[t]
        self.keys(tbl, key, known, [k for k in known if k not in ("type", "opacity")], f" for a {t} material")
        spec = {"name": name, "type": t}
        if "albedo" in tbl:
            spec["albedo"] = self.color_or_texture(
                tbl["albedo"], f"{key}.albedo", lo=0.0, hi=1.0, hi_open=False, what="3 numbers in [0, 1] or a texture path"
            )
        if "radiance" in tbl:
            spec["radiance"] = self.color_or_texture(
                tbl["radiance"], f"{key}.radiance", lo=0.0, hi=None, hi_open=True, what="3 numbers >= 0 or a texture path"
            )
        if "specular" in tbl:
            v = tbl["specular"]
            k = f"{key}.specular"
            if isinstance(v, str):
                spec["specular"] = ("texture", self.file_path(v, k, "texture file"))
            elif is_number(v):
                spec["specular"] = np.array([self.ranged(v, k, 0.0, 1.0, False, False)])
            else:
                self.fail(k, f"must be a number in [0, 1] or a texture path, got {self.tname(v)}")
        if "roughness" in tbl:
            spec["roughness"] = self.ranged(tbl["roughness"], f"{key}.roughness", 0.0, 1.0, True, False)
        if "opacity" in tbl:
            v = tbl["opacity"]
            k = f"{key}.opacity"
            if not isinstance(v, str):
                self.fail(k, f"must be a texture path, got {self.tname(v)}")
            spec["opacity"] = ("texture", self.file_path(v, k, "texture file"))
        return spec

    def color_or_texture(self, v, key, lo, hi, hi_open, what):
        if isinstance(v, str):
            return ("texture", self.file_path(v, key, "texture file"))
        if not isinstance(v, list):
            self.fail(key, f"must be {what}, got {self.tname(v)}")
        return self.vec(v, key, 3, lo=lo, hi=hi, lo_open=False, hi_open=hi_open, what=what)

    def object_spec(self, i, tbl, materials: dict) -> dict:
        key = f"objects[{i}]"
        tbl = self.table(tbl, key)
        shape = self.kind(tbl, key, "shape", _SHAPE_KEYS, "shape", _OBJECT_COMMON)
        known = _union(_OBJECT_COMMON, _SHAPE_KEYS[shape])
        required = ["material"] + ([k for k in _SHAPE_KEYS[shape] if k != "subdivisions"])
        self.keys(tbl, key, known, required, f" for a {shape}")
        spec = {"index": i, "shape": shape}
        mat = self.string(tbl["material"], f"{key}.material")
        if mat not in materials:
            close = difflib.get_close_matches(mat, list(materials), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f" (defined: {quoted(materials) or 'none'})"
            self.fail(f"{key}.material", f"material '{mat}' is not defined{hint}")
        spec["material"] = mat
        spec["translate"] = self.vec(tbl["translate"], f"{key}.translate") if "translate" in tbl else np.zeros(3)
        spec["rotate"] = self.vec(tbl["rotate"], f"{key}.rotate") if "rotate" in tbl else np.zeros(3)
        if "scale" in tbl:
            s = tbl["scale"]
            k = f"{key}.scale"
            if is_number(s):
                spec["scale"] = np.full(3, self.ranged(s, k, 0.0))
            elif isinstance(s, list) and len(s) in (1, 3):
                arr = self.vec(s, k, len(s), lo=0.0, what="1 or 3 positive numbers")
                spec["scale"] = np.broadcast_to(arr, (3,)).copy()
            else:
                self.fail(k, f"must be 1 or 3 positive numbers, got {self.tname(s)}")
        else:
            spec["scale"] = np.ones(3)
        spec["casts_shadows"] = self.boolean(tbl["casts_shadows"], f"{key}.casts_shadows") if "casts_shadows" in tbl else True
        if shape == "plane":
            spec["size"] = self.vec(tbl["size"], f"{key}.size", 2, lo=0.0, what="2 positive numbers [sx, sz]")
        elif shape == "box":
            spec["size"] = self.vec(tbl["size"], f"{key}.size", 3, lo=0.0, what="3 positive numbers [sx, sy, sz]")
        elif shape == "sphere":
            spec["radius"] = self.ranged(tbl["radius"], f"{key}.radius", 0.0)
            spec["subdivisions"] = (
                self.integer(tbl["subdivisions"], f"{key}.subdivisions", 0, MAX_SUBDIVISIONS) if "subdivisions" in tbl else 4
            )
        else:
            p = self.file_path(tbl["file"], f"{key}.file", "mesh file")
            if p.suffix.lower() not in MESH_SUFFIXES:
                self.fail(f"{key}.file", f"unsupported mesh file type '{p.suffix}' (one of {quoted(MESH_SUFFIXES)})")
            spec["file"] = p
        return spec

    # -- whole file ------------------------------------------------------------

    def read(self) -> Scene:
        raw = self.read_bytes()
        try:
            doc = tomllib.loads(raw.decode("utf-8"))
        except UnicodeDecodeError as e:
            self.fail("", f"not UTF-8 text: {e}")
        except tomllib.TOMLDecodeError as e:
            self.fail("", f"TOML syntax error: {e}")
        self.keys(doc, "", _TOP_KEYS, ("format", "name", "camera", "materials", "objects"))
        name, description = self.header(doc)
        cam = self.camera(doc["camera"])

        lights_raw = doc.get("lights", [])
        if not isinstance(lights_raw, list):
            self.fail("lights", f"must be an array of tables ([[lights]]), got {self.tname(lights_raw)}")
        lights = tuple(self.light(t, f"lights[{i}]") for i, t in enumerate(lights_raw))

        mats_raw = self.table(doc["materials"], "materials")
        mat_specs = {n: self.material_spec(n, t) for n, t in mats_raw.items()}

        objs_raw = doc["objects"]
        if not isinstance(objs_raw, list):
            self.fail("objects", f"must be an array of tables ([[objects]]), got {self.tname(objs_raw)}")
        if not objs_raw:
            self.fail("objects", "must hold at least one object")
        obj_specs = [self.object_spec(i, t, mat_specs) for i, t in enumerate(objs_raw)]

        for o in obj_specs:
            textured = self._textured_keys(mat_specs[o["material"]])
            if textured and o["shape"] in ("box", "sphere"):
                self.fail(
                    f"objects[{o['index']}].material",
                    f"material '{o['material']}' is textured ({', '.join(textured)}), but a {o['shape']} has no "
                    "texture coordinates in format 1",
                )

        # -- build ---------------------------------------------------------
        materials = {n: self._material(s) for n, s in mat_specs.items()}
        objects, mesh_files = self.build_objects(obj_specs, mat_specs)
        return Scene(
            name=name,
            description=description,
            source=self.path.resolve(),
            camera=self.fitted_camera(cam, objects),
            lights=lights,
            materials=materials,
            objects=tuple(objects),
            mesh_files=tuple(dict.fromkeys(mesh_files)),
        )

    def header(self, doc) -> tuple[str, str]:
        """``(name, description)``, the format checked."""
        fmt = doc["format"]
        self.integer(fmt, "format")
        if fmt != FORMAT:
            self.fail("format", f"unsupported format {fmt}; this version of texval reads format {FORMAT}")
        name = self.string(doc["name"], "name")
        if not _NAME_RE.fullmatch(name):
            self.fail("name", f"must match [a-z0-9_-]+, got {name!r}")
        description = self.string(doc["description"], "description") if "description" in doc else ""
        if "\n" in description or "\r" in description:
            self.fail("description", "must be one line")
        return name, description

    def build_objects(self, obj_specs, mat_specs) -> tuple[list[SceneObject], list[Path]]:
        """The triangulated objects and the mesh files they read."""
        objects = []
        mesh_files = []
        for o in obj_specs:
            mesh = self._mesh(o)
            if mesh.uvs is None and self._textured_keys(mat_specs[o["material"]]):
                self.fail(
                    f"objects[{o['index']}].material",
                    f"material '{o['material']}' is textured, but mesh file {o['file']} has no texture coordinates",
                )
            if o["shape"] == "mesh":
                mesh_files.append(o["file"].resolve())
            objects.append(
                SceneObject(
                    index=o["index"],
                    shape=o["shape"],
                    material=o["material"],
                    mesh=mesh,
                    transform=o["matrix"],
                    casts_shadows=o["casts_shadows"],
                )
            )
        return objects, mesh_files

    def fitted_camera(self, cam, objects) -> Camera:
        """The camera, ``near``/``far`` fitted to the objects where the file leaves them out."""
        # the bounds of each object, then of those (the same extremes, without concatenating every vertex)
        bounds = meshes_box([ob.mesh.vertices for ob in objects])
        fwd = (cam["look_at"] - cam["position"]) / np.linalg.norm(cam["look_at"] - cam["position"])
        near, far = fit_near_far(bounds, cam["position"], fwd, cam["near"], cam["far"])
        if not near < far:
            if cam["near"] is not None:
                self.fail("camera.near", f"must be less than the fitted far distance ({far:g}), got {near:g}")
            self.fail("camera.far", f"must be greater than the fitted near distance ({near:g}), got {far:g}")
        return Camera(
            position=cam["position"],
            look_at=cam["look_at"],
            up=cam["up"],
            fov_y=cam["fov_y"],
            resolution=cam["resolution"],
            near=near,
            far=far,
        )

    @staticmethod
    def _textured_keys(spec) -> list[str]:
        return [k for k in ("albedo", "radiance", "specular", "opacity") if isinstance(spec.get(k), tuple)]

    def _texture(self, path: Path, kind: str, key: str, lo, hi) -> Texture:
        try:
            tex = read_texture(path, kind)
        except Exception as e:
            self.fail(key, f"cannot read texture {path}: {e}")
        d = tex.data
        if not np.all(np.isfinite(d)):
            self.fail(key, f"texture {path} holds NaN or infinite values")
        if d.min() < lo or (hi is not None and d.max() > hi):
            rng = f"[{lo:g}, {hi:g}]" if hi is not None else f">= {lo:g}"
            self.fail(key, f"texture {path} has values outside {rng} (min {d.min():g}, max {d.max():g})")
        return tex

    def _material(self, spec) -> Material:
        key = sub_key("materials", spec["name"])
        kw = {}
        limits = {"albedo": ("color", 0.0, 1.0), "radiance": ("color", 0.0, None), "specular": ("data", 0.0, 1.0), "opacity": ("data", 0.0, 1.0)}
        for k, (kind, lo, hi) in limits.items():
            v = spec.get(k)
            if isinstance(v, tuple):
                kw[k] = self._texture(v[1], kind, f"{key}.{k}", lo, hi)
            elif v is not None:
                kw[k] = v
        return Material(name=spec["name"], type=spec["type"], roughness=spec.get("roughness"), **kw)

    def _mesh(self, o) -> Mesh:
        from texval.scenes import primitives

        key = f"objects[{o['index']}]"
        uv = None
        if o["shape"] == "plane":
            sx, sz = o["size"]
            v = np.array([[-sx / 2, 0.0, sz / 2], [sx / 2, 0.0, sz / 2], [sx / 2, 0.0, -sz / 2], [-sx / 2, 0.0, -sz / 2]])
            f = np.array([[0, 1, 2], [0, 2, 3]])
            uv = np.stack([v[:, 0] / sx + 0.5, 0.5 - v[:, 2] / sz], axis=1)
            v, f, n, uv, _ = unweld(v, f, uv)
        elif o["shape"] == "box":
            bv, bf = primitives.box(o["size"])
            v, f, n, _, _ = unweld(bv, bf, None)
        elif o["shape"] == "sphere":
            # the unit icosphere, scaled here: trimesh's own radius scaling re-normalises the scaled vertices,
            # which is 0/0 = NaN for radii below about 1e-20 (a 1e-30 m sphere became NaN vertices)
            unit, f = primitives.icosphere(o["subdivisions"])
            n = unit / np.linalg.norm(unit, axis=1, keepdims=True)
            v = n * o["radius"]
        else:

            def fail(message):
                self.fail(f"{key}.file", message)

            v, f, n, uv = load_mesh_file(o["file"], fail)
        m = object_to_world(o["translate"], o["rotate"], o["scale"])
        o["matrix"] = m
        v, f, n = transform_geometry(m, v, f, n)
        return Mesh(vertices=v, faces=f, normals=n, uvs=uv)


def load_scene_file(path: str | os.PathLike) -> Scene:
    """Read, validate and triangulate one scene file of format 1.

    Every key is validated before anything is built; any breach raises
    :class:`~texval.errors.SceneError` with the file, the key path and what
    was wrong (a TOML syntax error names the line). Paths in the file are
    relative to the file.

    When the camera leaves ``near`` and/or ``far`` out they are fitted to the
    bounds of the triangulated scene (see :func:`fit_near_far`): ``far`` is
    1.01 times the largest depth along the view direction of the 8 corners
    of the scene's bounding box (at least 1e-3) and ``near`` is
    ``max(1e-3 * far, 0.5 * smallest corner depth)``, the second term only
    when that depth is positive. When only one of them is given the other is
    fitted (a fitted ``near`` uses the given ``far``) and ``near < far`` is
    then checked, with an error naming the given key.
    """
    return TomlReader(Path(path)).read()
