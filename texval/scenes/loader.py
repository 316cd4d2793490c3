"""Read scene files of format 1 into the :mod:`texval.scenes.model`.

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
* ``box``: :func:`trimesh.creation.box`, flat shaded.
* ``sphere``: :func:`trimesh.creation.icosphere`, smooth normals (the
  normalised vertex position).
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
import json
import math
import os
import re
import struct
import tomllib
from pathlib import Path

import numpy as np

from texval.errors import SceneError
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

__all__ = [
    "load_scene_file",
    "rotation_matrix",
    "object_to_world",
    "transform_geometry",
    "fit_near_far",
    "read_texture",
    "read_image",
    "MESH_SUFFIXES",
]

FORMAT = 1
MESH_SUFFIXES = (".ply", ".obj", ".gltf", ".glb")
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


def _tname(v) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return f"an array of {len(v)}"
    if isinstance(v, dict):
        return "a table"
    return f"a {type(v).__name__}"


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _suggest(word: str, known) -> str:
    close = difflib.get_close_matches(word, list(known), n=1)
    if close:
        return f"did you mean '{close[0]}'?"
    return "known keys: " + ", ".join(f"'{k}'" for k in known)


def _quoted(options) -> str:
    return ", ".join(f"'{o}'" for o in options)


def _sub(prefix: str, key) -> str:
    if isinstance(key, int):
        return f"{prefix}[{key}]"
    return f"{prefix}.{key}" if prefix else str(key)


# --------------------------------------------------------------------------
# transform math


def rotation_matrix(rotate_deg) -> np.ndarray:
    """``Rz @ Ry @ Rx`` for ``rotate_deg = [ax, ay, az]`` degrees about the world
    X axis, then Y, then Z (right-handed, counter-clockwise looking down the
    axis). Shape (3, 3), float64."""
    ax, ay, az = np.radians(np.asarray(rotate_deg, dtype=np.float64))
    cx, sx = math.cos(ax), math.sin(ax)
    cy, sy = math.cos(ay), math.sin(ay)
    cz, sz = math.cos(az), math.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]], dtype=np.float64)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]], dtype=np.float64)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]], dtype=np.float64)
    return rz @ ry @ rx


def object_to_world(translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)) -> np.ndarray:
    """The object-to-world matrix ``T * Rz * Ry * Rx * S`` (4, 4), float64.

    ``scale`` is one number or three."""
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64).reshape(-1), (3,))
    m = np.eye(4)
    m[:3, :3] = rotation_matrix(rotate) @ np.diag(s)
    m[:3, 3] = np.asarray(translate, dtype=np.float64)
    return m


def transform_geometry(matrix, vertices, faces, normals):
    """Apply a 4x4 affine ``matrix`` to a triangle mesh.

    Positions are transformed by the matrix, normals by the inverse transpose
    of its linear part and renormalised; a negative determinant reverses the
    winding so that ``cross(v1 - v0, v2 - v0)`` keeps pointing to the side the
    normals point to. Returns ``(vertices, faces, normals)`` (float64, int64,
    float64)."""
    m = np.asarray(matrix, dtype=np.float64)
    lin = m[:3, :3]
    v = np.asarray(vertices, dtype=np.float64) @ lin.T + m[:3, 3]
    n = np.asarray(normals, dtype=np.float64) @ np.linalg.inv(lin)  # (inv(L).T @ n.T).T
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    f = np.asarray(faces, dtype=np.int64)
    if np.linalg.det(lin) < 0:
        f = f[:, [0, 2, 1]]
    return v, f, n


def _face_normals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = v[f]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    length = np.linalg.norm(n, axis=1)
    ok = length > 0
    n[ok] /= length[ok, None]
    return n, ok


def _unweld(v, f, uv):
    """Flat shading: one vertex per face corner carrying its face normal.
    Returns ``(vertices, faces, normals, uvs, ok)`` where ``ok`` marks faces
    with a non-zero area."""
    fn, ok = _face_normals(v, f)
    corners = f.reshape(-1)
    nv = v[corners]
    nuv = None if uv is None else uv[corners]
    nf = np.arange(len(corners), dtype=np.int64).reshape(-1, 3)
    nn = np.repeat(fn, 3, axis=0)
    return nv, nf, nn, nuv, ok


def fit_near_far(bounds, position, forward, near=None, far=None) -> tuple[float, float]:
    """Clip distances fitted to the scene bounds (used when the file leaves
    ``near``/``far`` out).

    With ``d`` the depths ``dot(corner - position, forward)`` of the 8 corners
    of ``bounds`` (shape (2, 3)):

    * ``far = max(1.01 * max(d), 1e-3)``
    * ``near = max(1e-3 * far, 0.5 * min(d))``, the second term only when
      ``min(d) > 0``; ``far`` here is the camera's far distance (the given
      one when only ``far`` is given).

    A given value is kept as it is; the caller checks ``near < far``.
    """
    b = np.asarray(bounds, dtype=np.float64)
    fwd = np.asarray(forward, dtype=np.float64)
    fwd = fwd / np.linalg.norm(fwd)
    corners = np.array([[b[i, 0], b[j, 1], b[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    d = (corners - np.asarray(position, dtype=np.float64)) @ fwd
    if far is None:
        far = max(1.01 * float(d.max()), 1e-3)
    if near is None:
        near = 1e-3 * far
        if d.min() > 0:
            near = max(near, 0.5 * float(d.min()))
    return float(near), float(far)


# --------------------------------------------------------------------------
# textures


def _read_image(path: Path) -> tuple[np.ndarray, bool]:
    """``(data float32 (H, W, C), stored_in_8_bits)``; row 0 is the top."""
    try:
        import OpenImageIO as oiio
    except ImportError:  # pragma: no cover - OpenImageIO is a dependency
        oiio = None
    problem = ""
    if oiio is not None:
        config = oiio.ImageSpec()
        config.attribute("oiio:UnassociatedAlpha", 1)  # no premultiplying of PNG colours by alpha
        inp = oiio.ImageInput.open(str(path), config)
        if inp is not None:
            try:
                spec = inp.spec()
                is8 = spec.format.basetype in (oiio.UINT8, oiio.INT8)
                data = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
                if data is None:
                    problem = inp.geterror()
            finally:
                inp.close()
            if data is not None:
                data = np.asarray(data, dtype=np.float32)
                if data.ndim == 2:
                    data = data[:, :, None]
                return data, bool(is8)
        else:
            problem = oiio.geterror()  # also clears OpenImageIO's pending error
    try:
        return _read_image_pillow(path)
    except Exception as e:
        raise ValueError(f"{problem}; {e}" if problem else str(e)) from e


def _read_image_pillow(path: Path) -> tuple[np.ndarray, bool]:
    from PIL import Image

    with Image.open(path) as im:
        im.load()
        mode = im.mode
        if mode == "P":
            im = im.convert("RGBA" if "transparency" in im.info else "RGB")
        elif mode == "1":
            im = im.convert("L")
        elif mode not in ("L", "LA", "RGB", "RGBA", "F") and not mode.startswith("I"):
            im = im.convert("RGBA")
        mode = im.mode
        arr = np.asarray(im)
    if mode in ("L", "LA", "RGB", "RGBA"):
        data, is8 = arr.astype(np.float32) / 255.0, True
    elif mode.startswith("I;16"):
        data, is8 = arr.astype(np.float32) / 65535.0, False
    elif mode == "I":
        data, is8 = arr.astype(np.float32) / float(2**31 - 1), False
    else:  # "F"
        data, is8 = arr.astype(np.float32), False
    if data.ndim == 2:
        data = data[:, :, None]
    return data, is8


def read_image(path) -> tuple[np.ndarray, bool]:
    """All channels of an image, undecoded: ``(data, stored_in_8_bits)``.

    ``data`` is float32 (H, W, C), row 0 the top, integer formats scaled to
    [0, 1] and no colour decoding (the glTF reader takes its data channels,
    metallic, roughness and alpha, from here). Raises ``OSError`` /
    ``ValueError`` when the file cannot be read.
    """
    return _read_image(Path(path))


def read_texture(path, kind: str) -> Texture:
    """Read an image as a :class:`Texture`.

    ``kind == "color"`` (albedo, radiance): an image stored in 8 bits is
    decoded from sRGB; float images (EXR, HDR) and 16-bit images are taken as
    linear. The result has 3 channels: a grey image is repeated into RGB and
    an alpha channel is not part of a colour (use ``opacity``).
    ``kind == "data"`` (opacity, specular): linear, channel 0 only (C = 1).
    Raises ``OSError``/``ValueError`` when the file cannot be read.
    """
    path = Path(path)
    data, is8 = _read_image(path)
    if data.ndim != 3 or data.shape[0] < 1 or data.shape[1] < 1 or data.shape[2] < 1:
        raise ValueError(f"unexpected image shape {data.shape}")
    if kind == "data":
        out = data[:, :, :1]
    elif kind == "color":
        if data.shape[2] < 3:
            rgb = np.repeat(data[:, :, :1], 3, axis=2)
        else:
            rgb = data[:, :, :3]
        if is8:
            import colour

            rgb = colour.cctf_decoding(rgb.astype(np.float64), function="sRGB")
        out = rgb
    else:
        raise ValueError(f"unknown texture kind {kind!r}")
    return Texture(path=path, data=np.ascontiguousarray(out, dtype=np.float32), kind=kind)


# --------------------------------------------------------------------------
# mesh files


def _file_has_normals(path: Path) -> bool:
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
            with open(path, "rb") as fh:
                raw = fh.read()
            if len(raw) < 20 or raw[:4] != b"glTF":
                raise ValueError("not a GLB file")
            length, ctype = struct.unpack("<II", raw[12:20])
            if ctype != 0x4E4F534A:  # 'JSON'
                raise ValueError("GLB file without a JSON chunk")
            doc = json.loads(raw[20 : 20 + length].decode("utf-8"))
        else:
            with open(path, "r", encoding="utf-8") as fh:
                doc = json.load(fh)
        for mesh in doc.get("meshes", []):
            for prim in mesh.get("primitives", []):
                if "NORMAL" in prim.get("attributes", {}):
                    return True
        return False
    return False


def _load_mesh_file(path: Path, fail):
    """Object-space ``(vertices, faces, normals, uvs)`` of a mesh file, the
    file's own node transforms applied; flat-shaded parts unwelded."""
    import trimesh

    try:
        has_normals = _file_has_normals(path)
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
            v, f, n, uv, ok = _unweld(v, f, uv)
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


# --------------------------------------------------------------------------
# the reader


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.file = str(path)
        self.base = path.resolve().parent

    def fail(self, key: str, message: str):
        raise SceneError(self.file, key, message)

    # -- basic value checks ------------------------------------------------

    def table(self, v, key) -> dict:
        if not isinstance(v, dict):
            self.fail(key, f"must be a table, got {_tname(v)}")
        return v

    def keys(self, tbl: dict, prefix: str, known, required=(), context=""):
        for k in tbl:
            if k not in known:
                hint = _suggest(k, known)
                where = "" if hint.startswith("did you mean") else context
                self.fail(_sub(prefix, k), f"unknown key{where}; {hint}")
        for k in required:
            if k not in tbl:
                self.fail(_sub(prefix, k), "required key is missing")

    def number(self, v, key, what="a number") -> float:
        if not _is_num(v):
            self.fail(key, f"must be {what}, got {_tname(v)}")
        try:
            x = float(v)
        except OverflowError:
            self.fail(key, f"must be finite, got {v!r}")
        if not math.isfinite(x):
            self.fail(key, f"must be a finite number, got {v!r}")
        return x

    def ranged(self, v, key, lo=None, hi=None, lo_open=True, hi_open=True) -> float:
        x = self.number(v, key)
        ok = True
        if lo is not None:
            ok &= x > lo if lo_open else x >= lo
        if hi is not None:
            ok &= x < hi if hi_open else x <= hi
        if not ok:
            self.fail(key, f"must be in {self._interval(lo, hi, lo_open, hi_open)}, got {x:g}")
        return x

    @staticmethod
    def _interval(lo, hi, lo_open, hi_open) -> str:
        if hi is None:
            return f"({lo:g}, inf)" if lo_open else f"[{lo:g}, inf)"
        if lo is None:
            return f"(-inf, {hi:g})" if hi_open else f"(-inf, {hi:g}]"
        return ("(" if lo_open else "[") + f"{lo:g}, {hi:g}" + (")" if hi_open else "]")

    def vec(self, v, key, n=3, lo=None, hi=None, lo_open=True, hi_open=True, what=None) -> np.ndarray:
        what = what or f"{n} floats"
        if not isinstance(v, list) or len(v) != n:
            self.fail(key, f"must be {what}, got {_tname(v)}")
        for i, x in enumerate(v):
            if not _is_num(x):
                self.fail(key, f"must be {what}, got {_tname(x)} at index {i}")
        out = []
        for i, x in enumerate(v):
            try:
                xf = float(x)
            except OverflowError:
                xf = math.inf
            if not math.isfinite(xf):
                self.fail(key, f"must be finite, got {x!r} at index {i}")
            ok = True
            if lo is not None:
                ok &= xf > lo if lo_open else xf >= lo
            if hi is not None:
                ok &= xf < hi if hi_open else xf <= hi
            if not ok:
                self.fail(key, f"every value must be in {self._interval(lo, hi, lo_open, hi_open)}, got {xf:g} at index {i}")
            out.append(xf)
        return np.array(out, dtype=np.float64)

    def direction(self, v, key) -> np.ndarray:
        d = self.vec(v, key)
        length = float(np.linalg.norm(d))
        if length == 0.0 or not np.all(np.isfinite(d / length)):
            self.fail(key, "must not have zero length")
        return d

    def boolean(self, v, key) -> bool:
        if not isinstance(v, bool):
            self.fail(key, f"must be true or false, got {_tname(v)}")
        return v

    def string(self, v, key) -> str:
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {_tname(v)}")
        return v

    def integer(self, v, key, lo, hi) -> int:
        if not isinstance(v, int) or isinstance(v, bool):
            self.fail(key, f"must be an integer, got {_tname(v)}")
        if not lo <= v <= hi:
            self.fail(key, f"must be in {lo}..{hi}, got {v}")
        return v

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
            self.fail("camera.resolution", f"must be 2 integers [width, height], got {_tname(res)}")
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
            self.fail(_sub(prefix, tkey), "required key is missing")
        t = self.string(tbl[tkey], _sub(prefix, tkey))
        if t not in options:
            close = difflib.get_close_matches(t, list(options), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            self.fail(_sub(prefix, tkey), f"unknown {what} '{t}' (one of {_quoted(options)}){hint}")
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
        rad = self.vec(tbl["radiance"], f"{key}.radiance", lo=0.0, lo_open=False, what="3 floats >= 0 (W/(m^2 sr))")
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
            size = self.vec(tbl["size"], f"{key}.size", 2, lo=0.0, what="2 positive floats [w, h] (metres)")
            return RectLight(position=pos, look_at=look, size=size, radiance=rad, casts_shadows=cs)
        r = self.ranged(tbl["radius"], f"{key}.radius", 0.0)
        return DiskLight(position=pos, look_at=look, radius=r, radiance=rad, casts_shadows=cs)

    def material_spec(self, name, tbl) -> dict:
        key = _sub("materials", name)
        tbl = self.table(tbl, key)
        t = self.kind(tbl, key, "type", _MATERIAL_KEYS, "material type")
        known = _MATERIAL_KEYS[t]
        self.keys(tbl, key, known, [k for k in known if k not in ("type", "opacity")], f" for a {t} material")
        spec = {"name": name, "type": t}
        if "albedo" in tbl:
            spec["albedo"] = self.color_or_texture(
                tbl["albedo"], f"{key}.albedo", lo=0.0, hi=1.0, hi_open=False, what="3 floats in [0, 1] or a texture path"
            )
        if "radiance" in tbl:
            spec["radiance"] = self.color_or_texture(
                tbl["radiance"], f"{key}.radiance", lo=0.0, hi=None, hi_open=True, what="3 floats >= 0 or a texture path"
            )
        if "specular" in tbl:
            v = tbl["specular"]
            k = f"{key}.specular"
            if isinstance(v, str):
                spec["specular"] = ("texture", self.file_path(v, k, "texture file"))
            elif _is_num(v):
                spec["specular"] = np.array([self.ranged(v, k, 0.0, 1.0, False, False)])
            else:
                self.fail(k, f"must be a float in [0, 1] or a texture path, got {_tname(v)}")
        if "roughness" in tbl:
            spec["roughness"] = self.ranged(tbl["roughness"], f"{key}.roughness", 0.0, 1.0, True, False)
        if "opacity" in tbl:
            v = tbl["opacity"]
            k = f"{key}.opacity"
            if not isinstance(v, str):
                self.fail(k, f"must be a texture path, got {_tname(v)}")
            spec["opacity"] = ("texture", self.file_path(v, k, "texture file"))
        return spec

    def color_or_texture(self, v, key, lo, hi, hi_open, what):
        if isinstance(v, str):
            return ("texture", self.file_path(v, key, "texture file"))
        if not isinstance(v, list):
            self.fail(key, f"must be {what}, got {_tname(v)}")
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
            hint = f"; did you mean '{close[0]}'?" if close else f" (defined: {_quoted(materials) or 'none'})"
            self.fail(f"{key}.material", f"material '{mat}' is not defined{hint}")
        spec["material"] = mat
        spec["translate"] = self.vec(tbl["translate"], f"{key}.translate") if "translate" in tbl else np.zeros(3)
        spec["rotate"] = self.vec(tbl["rotate"], f"{key}.rotate") if "rotate" in tbl else np.zeros(3)
        if "scale" in tbl:
            s = tbl["scale"]
            k = f"{key}.scale"
            if _is_num(s):
                spec["scale"] = np.full(3, self.ranged(s, k, 0.0))
            elif isinstance(s, list) and len(s) in (1, 3):
                arr = self.vec(s, k, len(s), lo=0.0, what="1 or 3 positive floats")
                spec["scale"] = np.broadcast_to(arr, (3,)).copy()
            else:
                self.fail(k, f"must be 1 or 3 positive floats, got {_tname(s)}")
        else:
            spec["scale"] = np.ones(3)
        spec["casts_shadows"] = self.boolean(tbl["casts_shadows"], f"{key}.casts_shadows") if "casts_shadows" in tbl else True
        if shape == "plane":
            spec["size"] = self.vec(tbl["size"], f"{key}.size", 2, lo=0.0, what="2 positive floats [sx, sz]")
        elif shape == "box":
            spec["size"] = self.vec(tbl["size"], f"{key}.size", 3, lo=0.0, what="3 positive floats [sx, sy, sz]")
        elif shape == "sphere":
            spec["radius"] = self.ranged(tbl["radius"], f"{key}.radius", 0.0)
            spec["subdivisions"] = (
                self.integer(tbl["subdivisions"], f"{key}.subdivisions", 0, MAX_SUBDIVISIONS) if "subdivisions" in tbl else 4
            )
        else:
            p = self.file_path(tbl["file"], f"{key}.file", "mesh file")
            if p.suffix.lower() not in MESH_SUFFIXES:
                self.fail(f"{key}.file", f"unsupported mesh file type '{p.suffix}' (one of {_quoted(MESH_SUFFIXES)})")
            spec["file"] = p
        return spec

    # -- whole file ------------------------------------------------------------

    def read(self) -> Scene:
        try:
            with open(self.path, "rb") as fh:
                doc = tomllib.load(fh)
        except FileNotFoundError:
            self.fail("", "scene file not found")
        except tomllib.TOMLDecodeError as e:
            self.fail("", f"TOML syntax error: {e}")
        except UnicodeDecodeError as e:
            self.fail("", f"not UTF-8 text: {e}")
        except OSError as e:
            self.fail("", f"cannot read the scene file: {e}")

        self.keys(doc, "", _TOP_KEYS, ("format", "name", "camera", "materials", "objects"))
        fmt = doc["format"]
        if not isinstance(fmt, int) or isinstance(fmt, bool):
            self.fail("format", f"must be an integer, got {_tname(fmt)}")
        if fmt != FORMAT:
            self.fail("format", f"unsupported format {fmt}; this version of texval reads format {FORMAT}")
        name = self.string(doc["name"], "name")
        if not _NAME_RE.fullmatch(name):
            self.fail("name", f"must match [a-z0-9_-]+, got {name!r}")
        description = self.string(doc["description"], "description") if "description" in doc else ""
        if "\n" in description or "\r" in description:
            self.fail("description", "must be one line")

        cam = self.camera(doc["camera"])

        lights_raw = doc.get("lights", [])
        if not isinstance(lights_raw, list):
            self.fail("lights", f"must be an array of tables ([[lights]]), got {_tname(lights_raw)}")
        lights = tuple(self.light(t, f"lights[{i}]") for i, t in enumerate(lights_raw))

        mats_raw = self.table(doc["materials"], "materials")
        mat_specs = {n: self.material_spec(n, t) for n, t in mats_raw.items()}

        objs_raw = doc["objects"]
        if not isinstance(objs_raw, list):
            self.fail("objects", f"must be an array of tables ([[objects]]), got {_tname(objs_raw)}")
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

        v = np.concatenate([ob.mesh.vertices for ob in objects])
        bounds = np.stack([v.min(axis=0), v.max(axis=0)])
        fwd = (cam["look_at"] - cam["position"]) / np.linalg.norm(cam["look_at"] - cam["position"])
        near, far = fit_near_far(bounds, cam["position"], fwd, cam["near"], cam["far"])
        if not near < far:
            if cam["near"] is not None:
                self.fail("camera.near", f"must be less than the fitted far distance ({far:g}), got {near:g}")
            self.fail("camera.far", f"must be greater than the fitted near distance ({near:g}), got {far:g}")
        camera = Camera(
            position=cam["position"],
            look_at=cam["look_at"],
            up=cam["up"],
            fov_y=cam["fov_y"],
            resolution=cam["resolution"],
            near=near,
            far=far,
        )
        return Scene(
            name=name,
            description=description,
            source=self.path.resolve(),
            camera=camera,
            lights=lights,
            materials=materials,
            objects=tuple(objects),
            mesh_files=tuple(dict.fromkeys(mesh_files)),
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
        key = _sub("materials", spec["name"])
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
        import trimesh

        key = f"objects[{o['index']}]"
        uv = None
        if o["shape"] == "plane":
            sx, sz = o["size"]
            v = np.array([[-sx / 2, 0.0, sz / 2], [sx / 2, 0.0, sz / 2], [sx / 2, 0.0, -sz / 2], [-sx / 2, 0.0, -sz / 2]])
            f = np.array([[0, 1, 2], [0, 2, 3]])
            uv = np.stack([v[:, 0] / sx + 0.5, 0.5 - v[:, 2] / sz], axis=1)
            v, f, n, uv, _ = _unweld(v, f, uv)
        elif o["shape"] == "box":
            box = trimesh.creation.box(extents=o["size"])
            v, f, n, _, _ = _unweld(np.asarray(box.vertices, np.float64), np.asarray(box.faces, np.int64), None)
        elif o["shape"] == "sphere":
            # the unit icosphere, scaled here: trimesh's own radius scaling re-normalises the scaled vertices,
            # which is 0/0 = NaN for radii below about 1e-20 (a 1e-30 m sphere became NaN vertices)
            ico = trimesh.creation.icosphere(subdivisions=o["subdivisions"], radius=1.0)
            unit = np.asarray(ico.vertices, dtype=np.float64)
            n = unit / np.linalg.norm(unit, axis=1, keepdims=True)
            v = n * o["radius"]
            f = np.asarray(ico.faces, dtype=np.int64)
        else:

            def fail(message):
                self.fail(f"{key}.file", message)

            v, f, n, uv = _load_mesh_file(o["file"], fail)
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
    return _Reader(Path(path)).read()
