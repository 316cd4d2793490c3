"""Mesh files (PLY, OBJ, glTF, GLB) through trimesh, in object space.

The file's UVs are kept; its vertex normals are used only when the file
really has them (PLY ``nx/ny/nz`` vertex properties, OBJ ``vn`` lines, glTF
``NORMAL`` attributes), otherwise the mesh is flat shaded (unwelded).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from texval.errors import SceneError
from texval.scenes.geometry import transform_geometry, unweld

__all__ = ["MESH_SUFFIXES", "file_has_normals", "load_mesh_file"]

MESH_SUFFIXES = (".ply", ".obj", ".gltf", ".glb")


def file_has_normals(path: Path) -> bool:
    """Whether a mesh file itself stores vertex normals (not trimesh's
    computed ones)."""
    suffix = path.suffix.lower()
    if suffix == ".ply":
        with open(path, "rb") as fh:
            head = fh.read(1 << 16)
        end = head.find(b"end_header")
        lines = head[: end if end >= 0 else len(head)].decode("latin-1").splitlines()
        element, props = None, set()
        for line in lines:
            parts = line.split()
            if len(parts) >= 2 and parts[0] == "element":
                element = parts[1]
            elif len(parts) >= 3 and parts[0] == "property" and element == "vertex":
                props.add(parts[-1])
        return {"nx", "ny", "nz"} <= props
    if suffix == ".obj":
        with open(path, "r", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                s = line.lstrip()
                if s.startswith("vn ") or s.startswith("vn\t"):
                    return True
        return False
    if suffix in (".gltf", ".glb"):
        if suffix == ".glb":
            from texval.scenes.gltf.container import glb_chunks

            with open(path, "rb") as fh:
                text, _ = glb_chunks(fh.read())
            doc = json.loads(text.decode("utf-8"))
        else:
            with open(path, "r", encoding="utf-8") as fh:
                doc = json.load(fh)
        for mesh in doc.get("meshes", []):
            for prim in mesh.get("primitives", []):
                if "NORMAL" in prim.get("attributes", {}):
                    return True
        return False
    return False


def load_mesh_file(path: Path, fail):
    """Object-space ``(vertices, faces, normals, uvs)`` of a mesh file, the
    file's own node transforms applied; flat-shaded parts unwelded."""
    import trimesh

    try:
        has_normals = file_has_normals(path)
        scene = trimesh.load_scene(str(path), process=False)
    except SceneError:
        raise
    except Exception as e:  # trimesh raises many kinds
        fail(f"cannot read mesh file {path}: {e}")

    parts = []
    read_normals = False
    for node in scene.graph.nodes_geometry:
        matrix, gname = scene.graph[node]
        geom = scene.geometry[gname]
        if not isinstance(geom, trimesh.Trimesh):
            fail(f"mesh file {path} holds non-triangle geometry ({type(geom).__name__} '{gname}')")
        if len(geom.faces) == 0:
            continue
        v = np.asarray(geom.vertices, dtype=np.float64)
        f = np.asarray(geom.faces, dtype=np.int64)
        uv = None
        visual = getattr(geom, "visual", None)
        if getattr(visual, "kind", None) == "texture" and getattr(visual, "uv", None) is not None:
            uv = np.asarray(visual.uv, dtype=np.float64)
            if uv.shape != (len(v), 2):
                uv = None
        # trimesh computes normals lazily; the ones it read from the file sit in
        # its cache right after loading (process=False computes nothing).
        n = None
        if has_normals and "vertex_normals" in geom._cache:
            n = np.asarray(geom._cache["vertex_normals"], dtype=np.float64)
            if n.shape != v.shape:
                n = None
        if n is None:
            v, f, n, uv, ok = unweld(v, f, uv)
            if not ok.all():
                bad = int(np.flatnonzero(~ok)[0])
                fail(f"mesh file {path}: face {bad} of '{gname}' has zero area, so flat shading has no normal for it")
        else:
            read_normals = True
            if not np.all(np.isfinite(n)):
                fail(f"mesh file {path}: '{gname}' has NaN or infinite vertex normals")
            length = np.linalg.norm(n, axis=1)
            if np.any(length == 0):
                bad = int(np.flatnonzero(length == 0)[0])
                fail(f"mesh file {path}: vertex normal {bad} of '{gname}' has zero length")
        if not np.all(np.isfinite(v)):
            fail(f"mesh file {path}: '{gname}' has NaN or infinite vertex positions")
        if uv is not None and not np.all(np.isfinite(uv)):
            fail(f"mesh file {path}: '{gname}' has NaN or infinite texture coordinates")
        v, f, n = transform_geometry(matrix, v, f, n)
        parts.append((v, f, n, uv))

    if not parts:
        fail(f"mesh file {path} holds no triangles")
    if has_normals and not read_normals:
        fail(
            f"mesh file {path} has vertex normals that could not be read "
            "(for OBJ: every face corner must name a normal, or none)"
        )
    offset = 0
    vs, fs, ns, uvs = [], [], [], []
    for v, f, n, uv in parts:
        vs.append(v)
        fs.append(f + offset)
        ns.append(n)
        uvs.append(uv)
        offset += len(v)
    uv_all = None if any(u is None for u in uvs) else np.concatenate(uvs)
    return np.concatenate(vs), np.concatenate(fs), np.concatenate(ns), uv_all
