"""The glTF node hierarchy, its meshes and primitives, and the whole file as a :class:`~texval.scenes.model.Scene`."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from texval.scenes.geometry import transform_geometry
from texval.scenes.gltf.container import FLOAT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT
from texval.scenes.gltf.lights import LightCameraReader, parse_camera, parse_view_resolution
from texval.scenes.gltf.materials import MaterialReader
from texval.scenes.model import Mesh, Scene, SceneObject
from texval.scenes.validate import is_number

__all__ = ["GltfReader", "SUPPORTED_EXTENSIONS", "quaternion_matrix"]

#: Extensions texval reads; any other in ``extensionsRequired`` is an error.
SUPPORTED_EXTENSIONS = ("KHR_lights_punctual", "KHR_materials_emissive_strength")
_NAME_RE = re.compile(r"[a-z0-9_-]+")


def quaternion_matrix(q) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``[x, y, z, w]`` (glTF's order)."""
    x, y, z, w = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ],
        dtype=np.float64,
    )



class GltfReader(MaterialReader, LightCameraReader):
    """One glTF file read into a scene: ``GltfReader(path, camera=..., view_resolution=...).read()``."""

    def __init__(self, path: Path, camera=None, view_resolution=None):
        super().__init__(path)
        self.camera_arg = parse_camera(camera)
        self.view_resolution = parse_view_resolution(view_resolution)
        self._uv_warned: set = set()

    # -- transforms --------------------------------------------------------------

    def local_matrix(self, node: dict, key: str) -> np.ndarray:
        trs = [k for k in ("translation", "rotation", "scale") if k in node]
        if "matrix" in node:
            if trs:
                self.fail(key, f"has both matrix and {', '.join(trs)} (glTF allows one or the other)")
            m = self.numbers(node["matrix"], f"{key}.matrix", 16).reshape(4, 4).T  # column-major
            if np.abs(m[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-9:
                self.fail(f"{key}.matrix", f"is not affine: its last row is {list(m[3])} (must be [0, 0, 0, 1])")
            return m
        m = np.eye(4)
        if "translation" in node:
            m[:3, 3] = self.numbers(node["translation"], f"{key}.translation", 3)
        lin = np.eye(3)
        if "rotation" in node:
            q = self.numbers(node["rotation"], f"{key}.rotation", 4)
            norm = float(np.linalg.norm(q))
            if abs(norm - 1.0) > 1e-3:
                self.fail(f"{key}.rotation", f"must be a unit quaternion [x, y, z, w], got one of length {norm:.6g}")
            lin = quaternion_matrix(q / norm)
        if "scale" in node:
            lin = lin @ np.diag(self.numbers(node["scale"], f"{key}.scale", 3))
        m[:3, :3] = lin
        return m

    # -- geometry ----------------------------------------------------------------

    def primitive(self, mi: int, pi: int, prim, world: np.ndarray, node_key: str):
        """``(Mesh, material index, has morph targets)`` of one primitive in world space, or None when skipped."""
        key = f"meshes[{mi}].primitives[{pi}]"
        prim = self.table(prim, key)
        mode = self.integer(prim.get("mode", 4), f"{key}.mode", 0)
        if mode in (0, 1, 2, 3):
            kind = ("points", "lines", "a line loop", "a line strip")[mode]
            self.warn(f"{key}.mode", f"{kind} (mode {mode}) are not surfaces: skipped")
            return None
        if mode not in (4, 5, 6):
            self.fail(f"{key}.mode", f"unknown primitive mode {mode} (0-6)")
        self.require(prim, key, "attributes")
        attrs = self.table(prim["attributes"], f"{key}.attributes")
        ak = f"{key}.attributes"
        self.require(attrs, ak, "POSITION")
        pos = self.accessor(attrs["POSITION"], f"{ak}.POSITION", "POSITION", ("VEC3",), (FLOAT,))
        nv = len(pos)
        normals = uv = None
        if "NORMAL" in attrs:
            normals = self.accessor(attrs["NORMAL"], f"{ak}.NORMAL", "NORMAL", ("VEC3",), (FLOAT,))
            if len(normals) != nv:
                self.fail(f"{ak}.NORMAL", f"has {len(normals)} normals for {nv} positions")
            length = np.linalg.norm(normals, axis=1)
            if np.any(length == 0.0):
                self.fail(f"{ak}.NORMAL", f"normal {int(np.flatnonzero(length == 0)[0])} has zero length")
        if "TEXCOORD_0" in attrs:
            uv = self.accessor(
                attrs["TEXCOORD_0"], f"{ak}.TEXCOORD_0", "TEXCOORD_0", ("VEC2",), (FLOAT, UNSIGNED_BYTE, UNSIGNED_SHORT),
                normalized=True,
            )
            if len(uv) != nv:
                self.fail(f"{ak}.TEXCOORD_0", f"has {len(uv)} coordinates for {nv} positions")
            uv = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)  # glTF v = 0 is the image top; format 1 v = 1 is
        faces = self._faces(prim, key, ak, mode, nv)
        if len(faces) == 0:
            self.warn(key, "has no triangles: skipped")
            return None
        targets = self.array(prim, "targets", f"{key}.targets")
        mat_index = None
        if "material" in prim:
            mat_index = self.ref(prim["material"], f"{key}.material", "materials")
        return self._placed(world, pos, faces, normals, uv, key, node_key), mat_index, bool(targets)

    def _faces(self, prim: dict, key: str, ak: str, mode: int, nv: int) -> np.ndarray:
        """The triangles (F, 3) of a primitive of mode 4, 5 or 6 (strips and fans split, their stitching dropped)."""
        if "indices" in prim:
            idx = self.accessor(
                prim["indices"], f"{key}.indices", "indices", ("SCALAR",), (UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT),
                normalized=False,
            ).reshape(-1)
            bad = np.flatnonzero(idx >= nv)
            if len(bad):
                self.fail(f"{key}.indices", f"index {int(idx[bad[0]])} (at {int(bad[0])}) is out of range: POSITION has {nv} vertices")
        else:
            idx = np.arange(nv, dtype=np.int64)
        n = len(idx)
        if mode == 4:
            if n % 3:
                where = f"{key}.indices" if "indices" in prim else f"{ak}.POSITION"
                self.fail(where, f"{n} vertices do not make whole triangles (mode 4 needs a multiple of 3)")
            faces = idx.reshape(-1, 3)
        else:
            i = np.arange(max(n - 2, 0))
            if mode == 5:  # strip: {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}
                faces = np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], axis=1)
            else:  # fan: {v_{i+1}, v_{i+2}, v_0}
                faces = np.stack([idx[i + 1], idx[i + 2], np.full(len(i), idx[0])], axis=1) if n else np.zeros((0, 3), np.int64)
            keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
            faces = faces[keep]
        return faces

    def _placed(self, world: np.ndarray, pos, faces, normals, uv, key: str, node_key: str) -> Mesh:
        """The primitive's triangles in world space: the file's normals, else flat shaded and unwelded."""
        lin = world[:3, :3]
        det = float(np.linalg.det(lin))
        if not math.isfinite(det) or abs(det) < 1e-300:
            self.fail(node_key, "its world transform is singular (a zero scale): its geometry has no area")
        if normals is not None:
            v, f, nn = transform_geometry(world, pos, faces, normals)
        else:
            v = pos @ lin.T + world[:3, 3]
            f = faces[:, [0, 2, 1]] if det < 0 else faces
            t = v[f]
            fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
            length = np.linalg.norm(fn, axis=1)
            if np.any(length == 0.0):
                bad = int(np.flatnonzero(length == 0.0)[0])
                self.fail(key, f"triangle {bad} has zero area, so flat shading (no NORMAL) has no normal for it")
            corners = f.reshape(-1)
            v = v[corners]
            uv = None if uv is None else uv[corners]
            nn = np.repeat(fn / length[:, None], 3, axis=0)
            f = np.arange(len(corners), dtype=np.int64).reshape(-1, 3)
        return Mesh(vertices=v, faces=f, normals=nn, uvs=uv)

    # -- the whole file ------------------------------------------------------------

    def read(self) -> Scene:
        try:
            return self._read()
        finally:
            if self._tmp is not None:
                self._tmp.cleanup()

    def _read(self) -> Scene:
        self.doc = doc = self.document()
        self._asset(doc)
        self._extensions(doc)
        scenes = self.top("scenes")
        if "scene" in doc:
            si = self.ref(doc["scene"], "scene", "scenes")
        elif scenes:
            si = 0
        else:
            self.fail("scenes", "the file has no scene, so nothing is placed")
        skey = f"scenes[{si}]"
        sc = self.item("scenes", si)
        roots = self.array(sc, "nodes", f"{skey}.nodes")
        self.top("nodes")
        self.material_names()
        worlds, order = self._hierarchy(roots, skey)
        objects, cam_nodes, light_nodes = self._placed_nodes(order, worlds)
        if not objects:
            self.fail(skey, "holds no triangles: no node of the scene places a mesh with triangle primitives")
        verts = np.concatenate([o.mesh.vertices for o in objects])
        bounds = np.stack([verts.min(axis=0), verts.max(axis=0)])

        lights = tuple(self.light(li, ni, worlds[ni], verts) for li, ni in light_nodes)
        materials = {self._materials[k].name: self._materials[k] for k in self._materials}
        if not lights and not any(m.type == "emissive" for m in materials.values()):
            # a valid scene, as a TOML scene without lights is (it renders black); exporters often drop lights
            self.warn(
                "extensions.KHR_lights_punctual",
                f"no light: {skey} places no KHR_lights_punctual light and no material is emissive, so the scene is black",
            )
        camera = self.camera(cam_nodes, worlds, bounds, skey)

        name, desc = self._names(sc)
        return Scene(
            name=name,
            description=desc,
            source=self.path.resolve(),
            camera=camera,
            lights=lights,
            materials=materials,
            objects=tuple(objects),
            mesh_files=tuple(dict.fromkeys(self.external_files)),
        )

    def _asset(self, doc: dict) -> None:
        """``asset.version`` 2.x (and ``minVersion`` 2.0)."""
        self.require(doc, "", "asset")
        asset = self.table(doc["asset"], "asset")
        self.require(asset, "asset", "version")
        ver = self.string(asset["version"], "asset.version")
        if not re.fullmatch(r"2\.\d+", ver):
            self.fail("asset.version", f"glTF version {ver!r} is not supported (texval reads glTF 2.x)")
        if "minVersion" in asset:
            mv = self.string(asset["minVersion"], "asset.minVersion")
            if mv != "2.0":
                self.fail("asset.minVersion", f"the file needs glTF {mv}; texval reads glTF 2.0")

    def _extensions(self, doc: dict) -> None:
        """Required extensions texval reads; used ones it does not, and animations, warned of."""
        required = self.array(doc, "extensionsRequired", "extensionsRequired")
        for i, e in enumerate(required):
            e = self.string(e, f"extensionsRequired[{i}]")
            if e not in SUPPORTED_EXTENSIONS:
                self.fail(
                    f"extensionsRequired[{i}]",
                    f"the file requires extension '{e}', which texval does not support "
                    f"(supported: {', '.join(SUPPORTED_EXTENSIONS)})",
                )
        for i, e in enumerate(self.array(doc, "extensionsUsed", "extensionsUsed")):
            e = self.string(e, f"extensionsUsed[{i}]")
            if e not in SUPPORTED_EXTENSIONS and e not in required:
                self.warn(f"extensionsUsed[{i}]", f"extension '{e}' is not supported: what it adds is ignored")
        if self.top("animations"):
            self.warn("animations", "animations are ignored: the scene is read in its rest pose")

    def _hierarchy(self, roots: list, skey: str) -> tuple[dict[int, np.ndarray], list[int]]:
        """``(world matrix of each node, nodes in depth-first order)``; a node may be reached once."""
        parent: dict[int, int | None] = {}
        worlds: dict[int, np.ndarray] = {}
        order: list[int] = []
        stack = [(r, None, f"{skey}.nodes[{k}]") for k, r in reversed(list(enumerate(roots)))]
        while stack:
            r, par, key = stack.pop()
            ni = self.ref(r, key, "nodes")
            if ni in parent:
                a = par
                while a is not None:
                    if a == ni:
                        self.fail(key, f"node {ni} is its own ancestor: the node hierarchy has a cycle")
                    a = parent[a]
                self.fail(key, f"node {ni} is already in the hierarchy (a node has one parent and appears once)")
            parent[ni] = par
            nkey = f"nodes[{ni}]"
            node = self.item("nodes", ni)
            local = self.local_matrix(node, nkey)
            worlds[ni] = local if par is None else worlds[par] @ local
            order.append(ni)
            children = self.array(node, "children", f"{nkey}.children")
            for c in range(len(children) - 1, -1, -1):
                stack.append((children[c], ni, f"{nkey}.children[{c}]"))
        return worlds, order

    def _placed_nodes(self, order: list[int], worlds: dict) -> tuple[list[SceneObject], list, list]:
        """``(objects, (camera, node) pairs, (light, node) pairs)`` of the nodes, in traversal order."""
        objects: list[SceneObject] = []
        cam_nodes: list[tuple[int, int]] = []
        light_nodes: list[tuple[int, int]] = []
        lights_ext = self.table(self.table(self.doc.get("extensions", {}), "extensions").get("KHR_lights_punctual", {}), "extensions.KHR_lights_punctual")
        lights_arr = self.array(lights_ext, "lights", "extensions.KHR_lights_punctual.lights")
        nodes = self.top("nodes")
        for ni in order:
            nkey = f"nodes[{ni}]"
            node = nodes[ni]
            if "skin" in node:
                self.fail(f"{nkey}.skin", "skinned meshes are not supported (texval reads static scenes)")
            if "camera" in node:
                cam_nodes.append((self.ref(node["camera"], f"{nkey}.camera", "cameras"), ni))
            nexts = self.table(node.get("extensions", {}), f"{nkey}.extensions")
            if "KHR_lights_punctual" in nexts:
                lk = f"{nkey}.extensions.KHR_lights_punctual"
                le = self.table(nexts["KHR_lights_punctual"], lk)
                self.require(le, lk, "light")
                li = self.ref(le["light"], f"{lk}.light", "lights", lights_arr)
                light_nodes.append((li, ni))
            if "mesh" in node:
                self._node_objects(ni, node, worlds[ni], objects)
        return objects, cam_nodes, light_nodes

    def _node_objects(self, ni: int, node: dict, world: np.ndarray, objects: list[SceneObject]) -> None:
        """Append one object per triangle primitive of the mesh node ``ni`` places."""
        nkey = f"nodes[{ni}]"
        mi = self.ref(node["mesh"], f"{nkey}.mesh", "meshes")
        mkey = f"meshes[{mi}]"
        mesh = self.item("meshes", mi)
        self.require(mesh, mkey, "primitives")
        prims = self.array(mesh, "primitives", f"{mkey}.primitives")
        weights = node.get("weights", mesh.get("weights", []))
        wkey = f"{nkey}.weights" if "weights" in node else f"{mkey}.weights"
        if not isinstance(weights, list) or not all(is_number(w) for w in weights):
            self.fail(wkey, f"must be an array of numbers, got {self.tname(weights)}")
        casts = self.texval_extras(node, nkey).get("casts_shadows", True)
        casts = self.boolean(casts, f"{nkey}.extras.texval.casts_shadows")
        for pi, prim in enumerate(prims):
            got = self.primitive(mi, pi, prim, world, nkey)
            if got is None:
                continue
            m, mat_index, has_targets = got
            if has_targets and any(float(w) != 0.0 for w in weights):
                self.fail(wkey, "morph targets with non-zero weights are not supported (only the base shape is read)")
            mat = self.material(mat_index)
            pkey = f"{mkey}.primitives[{pi}]"
            if mat.textures and m.uvs is None:
                self.fail(
                    f"{pkey}.attributes",
                    f"material '{mat.name}' is textured, but the primitive has no TEXCOORD_0",
                )
            if (
                mat.textures
                and self._material_repeat.get(mat_index)
                and mat_index not in self._uv_warned
                and (m.uvs.min() < -1e-6 or m.uvs.max() > 1.0 + 1e-6)
            ):
                self._uv_warned.add(mat_index)
                self.warn(
                    f"{pkey}.attributes.TEXCOORD_0",
                    "texture coordinates leave [0, 1] under a repeating sampler, but texval samples "
                    "textures with clamp-to-edge (scene format 1)",
                )
            objects.append(
                SceneObject(
                    index=len(objects), shape="mesh", material=mat.name, mesh=m,
                    transform=world, casts_shadows=casts,
                )
            )

    def _names(self, sc: dict) -> tuple[str, str]:
        """``(name, description)`` of the scene: its own when valid, else from the file name."""
        nm = sc.get("name")
        if isinstance(nm, str) and _NAME_RE.fullmatch(nm):
            name = nm
        else:
            name = re.sub(r"[^a-z0-9_-]+", "_", self.path.stem.lower()).strip("_") or "gltf"
        extras = sc.get("extras", {})
        desc = extras.get("description") if isinstance(extras, dict) else None
        if not (isinstance(desc, str) and "\n" not in desc and "\r" not in desc):
            desc = f"glTF scene {self.path.name}"
        return name, desc
