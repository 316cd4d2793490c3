"""Read glTF 2.0 scenes (``.gltf`` and ``.glb``) into the :mod:`texval.scenes.model`.

:func:`read_gltf` gives the same frozen :class:`~texval.scenes.model.Scene`
as a TOML file of scene format 1: world-space float64 triangles, the camera,
the lights and format-1 materials. Anything it cannot represent exactly is
refused with a :class:`~texval.errors.SceneError` naming the file and the JSON
path (``scene.gltf: meshes[0].primitives[1].attributes.POSITION: accessor 7
does not exist``), or, where the difference cannot change a rendered pixel of
what texval measures, passed with a warning (logged, and returned).

Library choice
    The JSON is read with the standard library and checked here, key by key;
    pygltflib 1.16.5 writes (:mod:`texval.scenes.gltf.write`). Neither glTF
    library reads strictly enough for texval's rule that bad input gets one
    line naming the key: pygltflib's reader (dataclasses-json) coerces
    values (an accessor ``count`` of 5.7 becomes 5, ``"5"`` becomes 5) and
    fails with tracebacks that name no JSON path, and its GLB reader accepts
    truncated chunks; trimesh's glTF loader reads geometry and the node
    graph leniently (cycles, out-of-range indices and wrong accessor types
    surface as numpy errors or are skipped), reads only the first camera and
    drops ``KHR_lights_punctual``. The accessor decoding that both would
    otherwise do is a few lines of numpy here, with the range checks that
    give the JSON path. trimesh stays the independent second reader in the
    tests (the triangles of every file written are checked against it).

What is read
    * The scene ``scene`` (else ``scenes[0]``); its node trees depth first, in
      order. Node transforms: ``matrix`` (column-major) or TRS, ``T * R * S``
      with the unit quaternion ``[x, y, z, w]`` (a norm off 1 by up to
      1e-3, float32 rounding, is normalised; more is an error); a parent's
      world matrix times the child's. A node reached twice (a cycle or two
      parents) is an error.
    * Mesh primitives: mode 4 (triangles), 5 (strip) and 6 (fan), the last
      two split into triangles as the specification orders them, dropping
      the strips' stitching triangles that repeat an index; modes 0-3
      (points, lines) are skipped with a warning (they are not surfaces).
      ``POSITION`` (VEC3 float), ``NORMAL`` (VEC3 float), ``TEXCOORD_0``
      (VEC2 float, or normalised unsigned byte/short), ``indices`` (unsigned
      byte/short/int). One object per placed primitive, in traversal order,
      ``shape = "mesh"``, its ``transform`` the node's world matrix. As in
      the TOML loader: a primitive without ``NORMAL`` is flat shaded and
      stored unwelded (a zero-area triangle is then an error); with
      ``NORMAL`` the file's normals are used; a negative-determinant
      transform flips the winding; arrays are read-only float64. Sparse
      accessors, skins and non-zero morph weights are errors; animations are
      ignored with a warning (the rest pose is read).
    * Texture coordinates: glTF's UV (0, 0) is the top-left of the image,
      format 1's v = 1 is image row 0 (the top), so ``v_texval = 1 -
      v_gltf``; images are kept with row 0 at the top. Only ``TEXCOORD_0``.
      texval samples bilinearly with clamp-to-edge: coordinates outside
      [0, 1] under a repeating sampler (the glTF default) get a warning.
    * The camera: the first placed camera in traversal order, or the one
      ``camera`` names (:func:`parse_camera`). Perspective only: ``yfov``
      (to degrees, in (1, 179)), ``znear``, ``zfar`` (absent means infinite:
      ``far`` is fitted to the scene bounds as the TOML loader does). The
      view looks down the node's -z with +y up. Resolution: the camera's
      ``extras.resolution`` ``[W, H]``, else ``view_resolution``, else 512
      pixels high at ``aspectRatio`` (square without one); a resolution
      whose aspect differs from ``aspectRatio`` by more than half a pixel of
      width is an error. ``look_at`` is 1 m in front of the camera.
    * Lights (``KHR_lights_punctual``), in traversal order: ``spot`` (hard
      cone at ``outerConeAngle``, which must be under pi/2; the
      ``innerConeAngle`` kept as ``SpotLight.inner_cutoff``, degrees, and not
      rendered), ``point``, ``directional`` (the node's -z). Intensities
      converted by :func:`texval.conventions.photometric_to_radiometric`
      (candela and lux at 1/683 W per lumen). A node's
      ``extras.texval.casts_shadows`` (false) sets ``casts_shadows`` of its
      object or light. What texval's lights cannot model is named, with the
      light (its ``name``, else its index), in one warning line each:

      =====================================  ===================================================
      in the file                            read as
      =====================================  ===================================================
      inner = outer (to 1e-6 relative)       the hard cone it means, with one note line (the
                                             specification asks for inner < outer; three.js's
                                             ``GLTFExporter`` writes equal angles for a
                                             penumbra-0 ``SpotLight``)
      outer x SPOT_BEAM_FRACTION <= inner    a hard cone, silently (the band texval writes and
                                             gives Mitsuba,
                                             :data:`~texval.conventions.SPOT_BEAM_FRACTION`)
      a smaller inner (glTF's default 0)     a hard cone at the outer angle: the smooth falloff
                                             in between is not modelled (warning)
      inner > outer                          error
      ``range`` covering every vertex        no range: inverse square everywhere, where a
                                             renderer may fade toward the range (the warning
                                             gives the suggested window 1 - (d/range)^4 at the
                                             farthest vertex)
      ``range`` short of a vertex            error: the light would not reach part of the scene
      ``range`` on a directional light       ignored (the specification does not define it)
      ``spot`` on a point/directional        ignored
      other keys, a light's ``extensions``   ignored
      =====================================  ===================================================

    * Materials (``pbrMetallicRoughness``; a primitive without one gets
      glTF's default material: white, metallic 1, roughness 1):

      ==========================================  =============================================
      glTF                                        format 1
      ==========================================  =============================================
      ``emissiveFactor`` non-zero                 ``emissive``, radiance = factor x texture x
                                                  ``KHR_materials_emissive_strength``
                                                  (unconverted, see :mod:`texval.conventions`);
                                                  a base colour that is not black is an error
      metallic m = 0                              ``diffuse``, albedo = base colour factor x
                                                  texture (the dielectric's 4 % specular
                                                  reflection, F0 = 0.04, is dropped)
      m = 1 and roughness r = 0                   ``mirror`` (a tinted base colour is dropped,
                                                  with a warning: format 1's mirror reflects 1)
      other m with r > 0                          ``glossy``: albedo = base colour, specular
                                                  weight s = m (with a metallic-roughness
                                                  texture: s = metallicFactor x its blue
                                                  channel, the specular map), GGX alpha = r^2
      0 < m < 1 (or a varying m) with r = 0       error: a partial mirror has no format-1 form
      ==========================================  =============================================

      s = m makes the diffuse part exact, (1 - m) x base colour / pi as in
      glTF; the specular lobe is format 1's white GGX (Fresnel 1), where
      glTF tints a metal by its base colour and uses Schlick's Fresnel.
      Roughness is one number in format 1: a metallic-roughness texture
      whose green channel varies by more than 2/255 is an error.
      ``alphaMode`` MASK gives the opacity map (base colour alpha factor x
      texture alpha, linear) and ``Material.alpha_cutoff`` = ``alphaCutoff``
      (default 0.5), which :func:`scene_alpha_cutoff` hands to the runner as
      the default alpha threshold; BLEND is an error unless its alpha is 1
      everywhere (then it is opaque); OPAQUE ignores alpha. Normal maps are
      ignored with a warning, occlusion maps (indirect light only) silently.
      Colour textures (base colour, emission) are decoded from sRGB when
      stored in 8 bits, by the TOML loader's own
      :func:`~texval.scenes.loader.read_texture`; data channels (alpha,
      metallic, roughness) are linear.
    * Textures from external files (URIs relative to the file,
      percent-decoded), data URIs (base64) and buffer views (GLB).
      ``Texture.path`` is the file holding the bytes: the image file, or the
      glTF file itself for embedded images. Every external file read
      (buffers and images) is listed in ``Scene.mesh_files``, so
      :meth:`Scene.files` names every file the scene depends on, and the
      scene cache checks them all.
    * ``extensionsRequired`` naming an extension outside
      :data:`SUPPORTED_EXTENSIONS` is an error naming it; such an extension
      in ``extensionsUsed`` only is a warning.
    * Names: the scene's ``name`` when it matches ``[a-z0-9_-]+``, else the
      file's stem made to match; ``extras.description`` of the scene. A
      material keeps its glTF name when it has a unique one, else
      ``material_<i>``.
    * A scene without triangles, or without any light (no placed
      ``KHR_lights_punctual`` light and no emissive material), is an error.
"""

from __future__ import annotations

import base64
import binascii
import json
import logging
import math
import os
import re
import struct
import tempfile
import urllib.parse
from pathlib import Path

import numpy as np

from texval.conventions import GLTF_EMISSION_TO_RADIANCE, SPOT_BEAM_FRACTION, photometric_to_radiometric
from texval.errors import OptionError, SceneError
from texval.scenes.loader import fit_near_far, read_image, read_texture, transform_geometry
from texval.scenes.model import (
    Camera,
    DirectionalLight,
    Material,
    Mesh,
    PointLight,
    Scene,
    SceneObject,
    SpotLight,
    Texture,
)

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "DEFAULT_VIEW_HEIGHT",
    "read_gltf",
    "load_gltf",
    "scene_alpha_cutoff",
    "parse_camera",
    "parse_view_resolution",
]

log = logging.getLogger(__name__)

#: Extensions texval reads; any other in ``extensionsRequired`` is an error.
SUPPORTED_EXTENSIONS = ("KHR_lights_punctual", "KHR_materials_emissive_strength")
#: View height in pixels when neither the file nor the caller gives a resolution.
DEFAULT_VIEW_HEIGHT = 512
MAX_RESOLUTION = 8192
#: innerConeAngle within this fraction of outerConeAngle (float32 rounding of
#: either angle, 2^-23 relative, with room) counts as equal: a hard cone.
SPOT_EQUAL_CONE_RTOL = 1e-6
#: The keys of a KHR_lights_punctual light; any other is ignored with a warning.
_LIGHT_KEYS = ("name", "type", "color", "intensity", "range", "spot", "extensions", "extras")

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942

BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
_COMPONENTS = {
    BYTE: ("<i1", 1, "BYTE"),
    UNSIGNED_BYTE: ("<u1", 1, "UNSIGNED_BYTE"),
    SHORT: ("<i2", 2, "SHORT"),
    UNSIGNED_SHORT: ("<u2", 2, "UNSIGNED_SHORT"),
    UNSIGNED_INT: ("<u4", 4, "UNSIGNED_INT"),
    FLOAT: ("<f4", 4, "FLOAT"),
}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
CLAMP_TO_EDGE = 33071
_SINGULAR = {
    "accessors": "accessor",
    "bufferViews": "bufferView",
    "buffers": "buffer",
    "meshes": "mesh",
    "nodes": "node",
    "materials": "material",
    "textures": "texture",
    "images": "image",
    "samplers": "sampler",
    "cameras": "camera",
    "scenes": "scene",
    "lights": "light",
}
_NAME_RE = re.compile(r"[a-z0-9_-]+")
_MIME_SUFFIX = {"image/png": ".png", "image/jpeg": ".jpg", "image/webp": ".webp", "image/ktx2": ".ktx2"}


def _tname(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return f"an array of {len(v)}"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


def _count(n: int, plural: str) -> str:
    return f"{n} {_SINGULAR.get(plural, plural) if n == 1 else plural}"


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _sub(prefix: str, key) -> str:
    if isinstance(key, int):
        return f"{prefix}[{key}]"
    return f"{prefix}.{key}" if prefix else str(key)


def _interval(lo, hi, lo_open, hi_open) -> str:
    a = "-inf" if lo is None else f"{lo:g}"
    b = "inf" if hi is None else f"{hi:g}"
    return ("(" if lo_open or lo is None else "[") + f"{a}, {b}" + (")" if hi_open or hi is None else "]")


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


def parse_camera(text):
    """``--camera NAME|INDEX``: an int when ``text`` is all digits, else the name."""
    if text is None or isinstance(text, int):
        return text
    s = str(text).strip()
    if not s:
        raise OptionError("--camera", "must name a camera or give its index, got an empty string")
    return int(s) if s.isdigit() else s


def parse_view_resolution(text) -> tuple[int, int] | None:
    """``--view-resolution W,H`` (or a pair of ints) to ``(W, H)``, each in 1..8192."""
    if text is None:
        return None
    if isinstance(text, str):
        parts = [p.strip() for p in text.replace("x", ",").split(",")]
        if len(parts) != 2 or not all(p.isdigit() for p in parts):
            raise OptionError("--view-resolution", f"must be W,H (two positive integers), got {text!r}")
        w, h = int(parts[0]), int(parts[1])
    else:
        try:
            w, h = text
        except (TypeError, ValueError):
            raise OptionError("--view-resolution", f"must be W,H (two positive integers), got {text!r}") from None
        if not (_is_int(w) and _is_int(h)):
            raise OptionError("--view-resolution", f"must be two integers, got {text!r}")
    if not (1 <= w <= MAX_RESOLUTION and 1 <= h <= MAX_RESOLUTION):
        raise OptionError("--view-resolution", f"each of W and H must be in 1..{MAX_RESOLUTION}, got {w},{h}")
    return int(w), int(h)


def scene_alpha_cutoff(scene: Scene) -> float | None:
    """The alpha-test threshold the scene's file asks for, or None.

    That is the ``alpha_cutoff`` of its materials (glTF ``alphaCutoff`` with
    ``alphaMode`` MASK). texval's alpha threshold is one technique setting
    (``ShadowMapConfig.alpha_threshold``, ``--alpha-threshold``), so a runner
    uses this as the option's default when the user gives none. Raises
    SceneError when the materials ask for different cutoffs: one threshold
    cannot honour them all, and the user must choose.
    """
    used = {o.material for o in scene.objects}
    cut = {n: scene.materials[n].alpha_cutoff for n in sorted(used) if scene.materials[n].alpha_cutoff is not None}
    values = sorted(set(cut.values()))
    if not values:
        return None
    if len(values) > 1:
        listing = ", ".join(f"'{n}' {c:g}" for n, c in cut.items())
        raise SceneError(
            str(scene.source or scene.name),
            "materials",
            f"the materials' alpha cutoffs differ ({listing}); texval alpha-tests every material at one "
            "threshold: choose it with --alpha-threshold",
        )
    return float(values[0])


class _Reader:
    def __init__(self, path: Path, camera=None, view_resolution=None):
        self.path = Path(path)
        self.file = str(path)
        self.base = self.path.resolve().parent
        self.camera_arg = parse_camera(camera)
        self.view_resolution = parse_view_resolution(view_resolution)
        self.warnings: list[str] = []
        self.bin_chunk: bytes | None = None
        self.is_glb = False
        self.doc: dict = {}
        self._buffers: dict[int, bytes] = {}
        self._image_files: dict[int, Path] = {}
        self._textures: dict = {}
        self._materials: dict[int | None, Material] = {}
        self._material_names: dict[int | None, str] = {}
        self._material_repeat: dict[int | None, bool] = {}
        self._uv_warned: set = set()
        self.external_files: list[Path] = []
        self._tmp: tempfile.TemporaryDirectory | None = None

    # -- reporting ------------------------------------------------------------

    def fail(self, key: str, message: str):
        raise SceneError(self.file, key, message)

    def warn(self, key: str, message: str) -> None:
        text = f"{self.file}: {key}: {message}" if key else f"{self.file}: {message}"
        self.warnings.append(text)
        log.warning("%s", text)

    # -- JSON values ------------------------------------------------------------

    def obj(self, v, key) -> dict:
        if not isinstance(v, dict):
            self.fail(key, f"must be a JSON object, got {_tname(v)}")
        return v

    def integer(self, v, key, lo=0, hi=None) -> int:
        if not _is_int(v):
            self.fail(key, f"must be an integer, got {_tname(v)}")
        if hi is None and v < lo:
            self.fail(key, f"must be at least {lo}, got {v}")
        if hi is not None and not lo <= v <= hi:
            self.fail(key, f"must be in {lo}..{hi}, got {v}")
        return int(v)

    def number(self, v, key, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
        if not _is_num(v):
            self.fail(key, f"must be a number, got {_tname(v)}")
        x = float(v)
        if not math.isfinite(x):
            self.fail(key, f"must be finite, got {v!r}")
        ok = True
        if lo is not None:
            ok &= x > lo if lo_open else x >= lo
        if hi is not None:
            ok &= x < hi if hi_open else x <= hi
        if not ok:
            self.fail(key, f"must be in {_interval(lo, hi, lo_open, hi_open)}, got {x:g}")
        return x

    def numbers(self, v, key, n, lo=None, hi=None) -> np.ndarray:
        if not isinstance(v, list) or len(v) != n:
            self.fail(key, f"must be an array of {n} numbers, got {_tname(v)}")
        out = []
        for i, x in enumerate(v):
            if not _is_num(x) or not math.isfinite(float(x)):
                self.fail(key, f"must be an array of {n} finite numbers, got {_tname(x)} {x!r} at index {i}")
            xf = float(x)
            if (lo is not None and xf < lo) or (hi is not None and xf > hi):
                self.fail(key, f"every value must be in {_interval(lo, hi, False, False)}, got {xf:g} at index {i}")
            out.append(xf)
        return np.array(out, dtype=np.float64)

    def string(self, v, key) -> str:
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {_tname(v)}")
        return v

    def boolean(self, v, key) -> bool:
        if not isinstance(v, bool):
            self.fail(key, f"must be true or false, got {_tname(v)}")
        return v

    def array(self, d: dict, k: str, key: str) -> list:
        v = d.get(k, [])
        if not isinstance(v, list):
            self.fail(key, f"must be an array, got {_tname(v)}")
        return v

    def top(self, name: str) -> list:
        return self.array(self.doc, name, name)

    def ref(self, v, key: str, name: str, items: list | None = None) -> int:
        """A reference into the array ``name`` (top level, or ``items``)."""
        arr = self.top(name) if items is None else items
        if not _is_int(v):
            self.fail(key, f"must be the index of a {_SINGULAR.get(name, name)}, got {_tname(v)}")
        if not 0 <= v < len(arr):
            n = len(arr)
            self.fail(key, f"{_SINGULAR.get(name, name)} {v} does not exist (the file has {_count(n, name)})")
        return int(v)

    def item(self, name: str, index: int, items: list | None = None, prefix: str | None = None) -> dict:
        arr = self.top(name) if items is None else items
        return self.obj(arr[index], f"{prefix or name}[{index}]")

    def texval_extras(self, d: dict, key: str) -> dict:
        extras = d.get("extras", {})
        if not isinstance(extras, dict):
            return {}
        tv = extras.get("texval", {})
        return self.obj(tv, f"{key}.extras.texval")

    # -- containers --------------------------------------------------------------

    def _document(self) -> dict:
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            self.fail("", "scene file not found")
        except OSError as e:
            self.fail("", f"cannot read the scene file: {e}")
        if raw[:4] == _GLB_MAGIC:
            self.is_glb = True
            text = self._glb(raw)
        elif self.path.suffix.lower() == ".glb":
            self.fail("", "not a GLB file (it does not start with the magic bytes 'glTF')")
        else:
            text = raw

        def constant(c):
            self.fail("", f"JSON syntax error: {c} is not a JSON number")

        try:
            doc = json.loads(text.decode("utf-8-sig"), parse_constant=constant)
        except UnicodeDecodeError as e:
            self.fail("", f"the JSON is not UTF-8 text: {e}")
        except json.JSONDecodeError as e:
            self.fail("", f"JSON syntax error: {e.msg} at line {e.lineno} column {e.colno}")
        except RecursionError:
            self.fail("", "JSON syntax error: nested too deeply")
        if not isinstance(doc, dict):
            self.fail("", f"the top level of a glTF file must be a JSON object, got {_tname(doc)}")
        return doc

    def _glb(self, raw: bytes) -> bytes:
        if len(raw) < 12:
            self.fail("", f"GLB header truncated ({len(raw)} bytes, 12 needed)")
        _, version, length = struct.unpack_from("<4sII", raw, 0)
        if version != 2:
            self.fail("", f"GLB container version {version} is not supported (glTF 2.0 uses version 2)")
        if length > len(raw):
            self.fail("", f"GLB file truncated: its header says {length} bytes, the file has {len(raw)}")
        pos, chunks = 12, []
        while pos < length:
            if pos + 8 > length:
                self.fail("", f"GLB chunk {len(chunks)}: header truncated at byte {pos}")
            clen, ctype = struct.unpack_from("<II", raw, pos)
            if pos + 8 + clen > length:
                self.fail("", f"GLB chunk {len(chunks)}: {clen} bytes from byte {pos + 8} run past the end ({length} bytes)")
            chunks.append((ctype, raw[pos + 8 : pos + 8 + clen]))
            pos += 8 + clen
        if not chunks or chunks[0][0] != _CHUNK_JSON:
            self.fail("", "GLB file: the first chunk must be the JSON chunk")
        if len(chunks) > 1 and chunks[1][0] == _CHUNK_BIN:
            self.bin_chunk = chunks[1][1]
        return chunks[0][1].rstrip(b"\x00 ")

    def uri_bytes(self, uri, key: str, what: str) -> tuple[bytes, Path | None]:
        """The bytes a URI names and the external file they came from (None for data URIs)."""
        uri = self.string(uri, key)
        if uri.startswith("data:"):
            head, sep, payload = uri.partition(",")
            if not sep or not head.endswith(";base64"):
                self.fail(key, "a data URI must be base64-encoded ('data:<type>;base64,<data>')")
            try:
                return base64.b64decode(payload, validate=True), None
            except (binascii.Error, ValueError) as e:
                self.fail(key, f"bad base64 data in the data URI: {e}")
        if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*://", uri):
            self.fail(key, f"remote URI {uri[:60]!r} is not supported: texval reads files beside the glTF file")
        p = Path(urllib.parse.unquote(uri))
        if not p.is_absolute():
            p = self.base / p
        if not p.is_file():
            self.fail(key, f"{what} file not found: {p}")
        try:
            data = p.read_bytes()
        except OSError as e:
            self.fail(key, f"cannot read {what} file {p}: {e}")
        self.external_files.append(p.resolve())
        return data, p

    def buffer(self, i: int) -> bytes:
        if i in self._buffers:
            return self._buffers[i]
        key = f"buffers[{i}]"
        b = self.item("buffers", i)
        if "byteLength" not in b:
            self.fail(f"{key}.byteLength", "required key is missing")
        blen = self.integer(b["byteLength"], f"{key}.byteLength", 1)
        if "uri" in b:
            data, _ = self.uri_bytes(b["uri"], f"{key}.uri", "buffer")
        elif self.is_glb and i == 0:
            if self.bin_chunk is None:
                self.fail(key, "has no uri, and the GLB file has no BIN chunk to hold it")
            data = self.bin_chunk
        else:
            self.fail(f"{key}.uri", "required key is missing (only buffer 0 of a GLB file may leave it out)")
        if len(data) < blen:
            self.fail(f"{key}.byteLength", f"is {blen}, but the buffer holds only {len(data)} bytes")
        self._buffers[i] = data
        return data

    def buffer_view(self, i: int) -> tuple[bytes, int, int, int | None]:
        """``(buffer bytes, byteOffset, byteLength, byteStride)`` of a checked buffer view."""
        key = f"bufferViews[{i}]"
        bv = self.item("bufferViews", i)
        if "buffer" not in bv:
            self.fail(f"{key}.buffer", "required key is missing")
        bi = self.ref(bv["buffer"], f"{key}.buffer", "buffers")
        off = self.integer(bv.get("byteOffset", 0), f"{key}.byteOffset", 0)
        if "byteLength" not in bv:
            self.fail(f"{key}.byteLength", "required key is missing")
        length = self.integer(bv["byteLength"], f"{key}.byteLength", 1)
        stride = None
        if "byteStride" in bv:
            stride = self.integer(bv["byteStride"], f"{key}.byteStride", 4, 252)
            if stride % 4:
                self.fail(f"{key}.byteStride", f"must be a multiple of 4, got {stride}")
        data = self.buffer(bi)
        if off + length > len(data):
            self.fail(
                f"{key}.byteLength",
                f"bytes {off}..{off + length} run past the end of buffer {bi} ({len(data)} bytes)",
            )
        return data, off, length, stride

    def accessor(self, v, key: str, what: str, types, ctypes, *, normalized: bool | None = None) -> np.ndarray:
        """Decode the accessor that ``key`` references, as float64 or int64 of shape (count, n).

        ``types``/``ctypes``: the accepted accessor types and component types;
        ``normalized``: required value of the integer types' ``normalized``
        flag (None: float only). Normalised integers are scaled to [0, 1].
        """
        ai = self.ref(v, key, "accessors")
        akey = f"accessors[{ai}]"
        acc = self.item("accessors", ai)
        for k in ("componentType", "count", "type"):
            if k not in acc:
                self.fail(f"{akey}.{k}", "required key is missing")
        t = self.string(acc["type"], f"{akey}.type")
        if t not in _NCOMP:
            self.fail(f"{akey}.type", f"unknown accessor type {t!r} (one of {', '.join(_NCOMP)})")
        ct = self.integer(acc["componentType"], f"{akey}.componentType", 0)
        if ct not in _COMPONENTS:
            self.fail(f"{akey}.componentType", f"unknown component type {ct} (one of {', '.join(str(c) for c in _COMPONENTS)})")
        norm = self.boolean(acc.get("normalized", False), f"{akey}.normalized")
        want = " or ".join(types) + " of " + " or ".join(_COMPONENTS[c][2] for c in ctypes)
        if t not in types or ct not in ctypes:
            self.fail(key, f"accessor {ai} is {t} of {_COMPONENTS[ct][2]}, but {what} must be {want}")
        if ct != FLOAT and normalized is not None and norm != normalized:
            self.fail(f"{akey}.normalized", f"must be {str(normalized).lower()} for {what} of {_COMPONENTS[ct][2]}")
        count = self.integer(acc["count"], f"{akey}.count", 1)
        if "sparse" in acc:
            self.fail(f"{akey}.sparse", "sparse accessors are not supported")
        code, csize, _ = _COMPONENTS[ct]
        n = _NCOMP[t]
        if "bufferView" not in acc:
            arr = np.zeros((count, n), dtype=code)
        else:
            bvi = self.ref(acc["bufferView"], f"{akey}.bufferView", "bufferViews")
            data, off, length, stride = self.buffer_view(bvi)
            aoff = self.integer(acc.get("byteOffset", 0), f"{akey}.byteOffset", 0)
            elem = csize * n
            step = elem if stride is None else stride
            if step < elem:
                self.fail(f"bufferViews[{bvi}].byteStride", f"is {step}, less than one {t} of {_COMPONENTS[ct][2]} ({elem} bytes)")
            end = aoff + step * (count - 1) + elem
            if end > length:
                self.fail(
                    f"{akey}.count",
                    f"{count} elements of {elem} bytes (stride {step}) from byteOffset {aoff} need {end} bytes, "
                    f"but bufferView {bvi} has {length}",
                )
            arr = np.ndarray((count, n), dtype=np.dtype(code), buffer=data, offset=off + aoff, strides=(step, csize))
        if ct == FLOAT:
            out = arr.astype(np.float64)
            if not np.all(np.isfinite(out)):
                self.fail(akey, "holds NaN or infinite values")
            return out
        if norm:
            return arr.astype(np.float64) / float(np.iinfo(arr.dtype).max)
        return arr.astype(np.int64)

    # -- images and textures ---------------------------------------------------

    def image_file(self, ii: int, key: str) -> tuple[Path, Path]:
        """``(file to decode, file to record as Texture.path)`` of ``images[ii]``."""
        if ii in self._image_files:
            return self._image_files[ii]
        ikey = f"images[{ii}]"
        im = self.item("images", ii)
        mime = im.get("mimeType")
        if mime is not None:
            mime = self.string(mime, f"{ikey}.mimeType")
        if "uri" in im:
            data, ext = self.uri_bytes(im["uri"], f"{ikey}.uri", "image")
            if ext is not None:
                self._image_files[ii] = (ext, ext)
                return ext, ext
            if mime is None:
                mime = im["uri"][5:].split(";", 1)[0].split(",", 1)[0]
        elif "bufferView" in im:
            bvi = self.ref(im["bufferView"], f"{ikey}.bufferView", "bufferViews")
            buf, off, length, _ = self.buffer_view(bvi)
            data = buf[off : off + length]
            if mime is None:
                self.fail(f"{ikey}.mimeType", "required when the image is in a bufferView")
        else:
            self.fail(ikey, "has neither a uri nor a bufferView")
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="texval-gltf-")
        suffix = _MIME_SUFFIX.get(mime or "", ".img")
        tmp = Path(self._tmp.name) / f"image{ii}{suffix}"
        tmp.write_bytes(data)
        self._image_files[ii] = (tmp, self.path.resolve())
        return tmp, self.path.resolve()

    def texture_info(self, info, key: str) -> tuple[int, bool]:
        """``(images index, repeats)`` of a textureInfo; ``repeats``: its sampler does not clamp."""
        info = self.obj(info, key)
        if "index" not in info:
            self.fail(f"{key}.index", "required key is missing")
        ti = self.ref(info["index"], f"{key}.index", "textures")
        tc = self.integer(info.get("texCoord", 0), f"{key}.texCoord", 0)
        if tc != 0:
            self.fail(f"{key}.texCoord", f"only TEXCOORD_0 is supported, got texCoord {tc}")
        tkey = f"textures[{ti}]"
        tex = self.item("textures", ti)
        if "source" not in tex:
            exts = ", ".join(self.obj(tex.get("extensions", {}), f"{tkey}.extensions")) or "none"
            self.fail(tkey, f"has no source image (texture extensions such as KHR_texture_basisu are not supported; this one uses: {exts})")
        ii = self.ref(tex["source"], f"{tkey}.source", "images")
        repeats = True
        if "sampler" in tex:
            si = self.ref(tex["sampler"], f"{tkey}.sampler", "samplers")
            s = self.item("samplers", si)
            ws = self.integer(s.get("wrapS", 10497), f"samplers[{si}].wrapS", 0)
            wt = self.integer(s.get("wrapT", 10497), f"samplers[{si}].wrapT", 0)
            repeats = not (ws == CLAMP_TO_EDGE and wt == CLAMP_TO_EDGE)
        return ii, repeats

    def color_texture(self, ii: int, key: str) -> np.ndarray:
        """Linear RGB (H, W, 3) float32 of an sRGB colour image, decoded like the TOML loader."""
        ck = ("color", ii)
        if ck not in self._textures:
            src, _ = self.image_file(ii, key)
            try:
                tex = read_texture(src, "color")
            except (OSError, ValueError) as e:
                self.fail(key, f"cannot read images[{ii}]: {e}")
            if not np.all(np.isfinite(tex.data)):
                self.fail(key, f"images[{ii}] holds NaN or infinite values")
            self._textures[ck] = np.asarray(tex.data, np.float32)
        return self._textures[ck]

    def raw_image(self, ii: int, key: str) -> np.ndarray:
        """All channels (H, W, C) float32 in [0, 1], undecoded (alpha, metallic, roughness)."""
        rk = ("raw", ii)
        if rk not in self._textures:
            src, _ = self.image_file(ii, key)
            try:
                data, _ = read_image(src)
            except (OSError, ValueError) as e:
                self.fail(key, f"cannot read images[{ii}]: {e}")
            if not np.all(np.isfinite(data)):
                self.fail(key, f"images[{ii}] holds NaN or infinite values")
            self._textures[rk] = np.asarray(data, np.float32)
        return self._textures[rk]

    def make_texture(self, ii: int, data: np.ndarray, kind: str) -> Texture:
        _, recorded = self.image_file(ii, "")
        return Texture(path=recorded, data=np.ascontiguousarray(data, dtype=np.float32), kind=kind)

    # -- materials ------------------------------------------------------------------

    def material_names(self) -> None:
        mats = self.top("materials")
        names = []
        for i, m in enumerate(mats):
            m = self.obj(m, f"materials[{i}]")
            nm = m.get("name")
            names.append(nm if isinstance(nm, str) and nm else None)
        taken: set[str] = set()
        for i, nm in enumerate(names):
            if nm is not None and names.count(nm) == 1:
                self._material_names[i] = nm
                taken.add(nm)
        for i, nm in enumerate(names):
            if i not in self._material_names:
                cand, k = f"material_{i}", 0
                while cand in taken or cand in names:
                    k += 1
                    cand = f"material_{i}_{k}"
                self._material_names[i] = cand
                taken.add(cand)
        cand = "default"
        while cand in taken:
            cand = "_" + cand
        self._material_names[None] = cand

    def material(self, mi: int | None) -> Material:
        if mi not in self._materials:
            self._materials[mi] = self._build_material(mi)
        return self._materials[mi]

    def _build_material(self, mi: int | None) -> Material:
        name = self._material_names[mi]
        if mi is None:  # glTF's default material
            self._material_repeat[mi] = False
            return Material(name=name, type="glossy", albedo=np.ones(3), specular=np.array([1.0]), roughness=1.0)
        key = f"materials[{mi}]"
        m = self.item("materials", mi)
        pk = f"{key}.pbrMetallicRoughness"
        pbr = self.obj(m.get("pbrMetallicRoughness", {}), pk)
        repeat = False
        bcf = self.numbers(pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), f"{pk}.baseColorFactor", 4, 0.0, 1.0)
        metallic = self.number(pbr.get("metallicFactor", 1.0), f"{pk}.metallicFactor", 0.0, 1.0)
        rough = self.number(pbr.get("roughnessFactor", 1.0), f"{pk}.roughnessFactor", 0.0, 1.0)
        bct = mrt = emt = None
        if "baseColorTexture" in pbr:
            bct, r = self.texture_info(pbr["baseColorTexture"], f"{pk}.baseColorTexture")
            repeat |= r
        if "metallicRoughnessTexture" in pbr:
            mrt, r = self.texture_info(pbr["metallicRoughnessTexture"], f"{pk}.metallicRoughnessTexture")
            repeat |= r
        emf = self.numbers(m.get("emissiveFactor", [0.0, 0.0, 0.0]), f"{key}.emissiveFactor", 3, 0.0, 1.0)
        if "emissiveTexture" in m:
            emt, r = self.texture_info(m["emissiveTexture"], f"{key}.emissiveTexture")
            repeat |= r
        exts = self.obj(m.get("extensions", {}), f"{key}.extensions")
        strength = 1.0
        if "KHR_materials_emissive_strength" in exts:
            ek = f"{key}.extensions.KHR_materials_emissive_strength"
            e = self.obj(exts["KHR_materials_emissive_strength"], ek)
            strength = self.number(e.get("emissiveStrength", 1.0), f"{ek}.emissiveStrength", 0.0)
        if "normalTexture" in m:
            self.warn(f"{key}.normalTexture", "normal maps are not supported and are ignored (shading uses the vertex normals)")
        mode = self.string(m.get("alphaMode", "OPAQUE"), f"{key}.alphaMode")
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            self.fail(f"{key}.alphaMode", f"must be OPAQUE, MASK or BLEND, got {mode!r}")
        cutoff = self.number(m.get("alphaCutoff", 0.5), f"{key}.alphaCutoff", 0.0)

        # alpha: base colour alpha factor x texture alpha (linear)
        alpha_map = None
        if bct is not None:
            raw = self.raw_image(bct, f"{pk}.baseColorTexture")
            if raw.shape[2] in (2, 4):
                alpha_map = raw[:, :, -1:] * np.float32(bcf[3])
        opacity = None
        alpha_cutoff = None
        if mode == "MASK":
            alpha_cutoff = cutoff
            if alpha_map is not None:
                opacity = self.make_texture(bct, alpha_map, "data")
            elif bcf[3] < 1.0:
                opacity = Texture(path=self.path.resolve(), data=np.full((1, 1, 1), bcf[3], np.float32), kind="data")
        elif mode == "BLEND":
            blends = bcf[3] < 1.0 or (alpha_map is not None and float(alpha_map.min()) < 1.0)
            if blends:
                self.fail(
                    f"{key}.alphaMode",
                    "BLEND (alpha blending) is not supported: texval renders opaque and alpha-tested surfaces; "
                    "use MASK with an alphaCutoff",
                )

        def color_value(factor, ti, tkey):
            if ti is None:
                return np.asarray(factor, np.float64)
            tex = self.color_texture(ti, tkey)
            if np.all(tex == 1.0):  # white: the texture only carries alpha; factor x 1 is the factor
                return np.asarray(factor, np.float64)
            return self.make_texture(ti, tex * np.asarray(factor, np.float32), "color")

        common = dict(name=name, opacity=opacity, alpha_cutoff=alpha_cutoff)
        self._material_repeat[mi] = repeat
        if np.any(emf > 0.0):
            if np.any(bcf[:3] > 0.0):
                self.fail(
                    f"{key}.emissiveFactor",
                    f"the material emits light but its baseColorFactor [{', '.join(f'{x:g}' for x in bcf[:3])}] is not black: format 1's "
                    "emissive surfaces are unlit; make the base colour black or drop the emission",
                )
            radiance = color_value(emf * strength * GLTF_EMISSION_TO_RADIANCE, emt, f"{key}.emissiveTexture")
            return Material(type="emissive", radiance=radiance, **common)

        # metallic m and roughness r, from the factors and the texture (B: metallic, G: roughness)
        m_map = None
        if mrt is not None:
            raw = self.raw_image(mrt, f"{pk}.metallicRoughnessTexture")
            g = raw[:, :, 1] if raw.shape[2] >= 3 else raw[:, :, 0]
            b = raw[:, :, 2] if raw.shape[2] >= 3 else raw[:, :, 0]
            if float(g.max() - g.min()) > 2.0 / 255.0 + 1e-6:
                self.fail(
                    f"{pk}.metallicRoughnessTexture",
                    f"its roughness (green channel) varies from {float(g.min()):.3g} to {float(g.max()):.3g}: "
                    "format 1's glossy roughness is one number per material",
                )
            rough = rough * float(g.mean())
            mvals = (metallic * b).astype(np.float32)
            if float(mvals.max()) == float(mvals.min()):
                metallic = float(mvals.flat[0])
            else:
                m_map = mvals[:, :, None]
        albedo = color_value(bcf[:3], bct, f"{pk}.baseColorTexture")
        if m_map is None and metallic == 0.0:
            return Material(type="diffuse", albedo=albedo, **common)
        if m_map is None and metallic == 1.0 and rough == 0.0:
            tint = np.asarray(albedo.data if isinstance(albedo, Texture) else albedo)
            if float(np.abs(tint - 1.0).max()) > 1.0 / 255.0:
                self.warn(
                    f"{pk}.baseColorFactor",
                    "a mirror (metallic 1, roughness 0) in format 1 reflects everything (reflectance 1): "
                    "its base-colour tint is dropped",
                )
            return Material(type="mirror", **common)
        if rough == 0.0:
            what = "a metallic map" if m_map is not None else f"metallic {metallic:g}"
            self.fail(
                f"{pk}.roughnessFactor",
                f"roughness 0 with {what} is a partial mirror, which format 1 cannot represent "
                "(glossy needs roughness > 0; mirror needs metallic 1)",
            )
        specular = self.make_texture(mrt, m_map, "data") if m_map is not None else np.array([metallic])
        return Material(type="glossy", albedo=albedo, specular=specular, roughness=rough * rough, **common)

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
        prim = self.obj(prim, key)
        mode = self.integer(prim.get("mode", 4), f"{key}.mode", 0)
        if mode in (0, 1, 2, 3):
            kind = ("points", "lines", "a line loop", "a line strip")[mode]
            self.warn(f"{key}.mode", f"{kind} (mode {mode}) are not surfaces: skipped")
            return None
        if mode not in (4, 5, 6):
            self.fail(f"{key}.mode", f"unknown primitive mode {mode} (0-6)")
        if "attributes" not in prim:
            self.fail(f"{key}.attributes", "required key is missing")
        attrs = self.obj(prim["attributes"], f"{key}.attributes")
        ak = f"{key}.attributes"
        if "POSITION" not in attrs:
            self.fail(f"{ak}.POSITION", "required attribute is missing")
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
        if len(faces) == 0:
            self.warn(key, "has no triangles: skipped")
            return None
        targets = self.array(prim, "targets", f"{key}.targets")
        mat_index = None
        if "material" in prim:
            mat_index = self.ref(prim["material"], f"{key}.material", "materials")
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
        return Mesh(vertices=v, faces=f, normals=nn, uvs=uv), mat_index, bool(targets)

    # -- the whole file ------------------------------------------------------------

    def read(self) -> Scene:
        try:
            return self._read()
        finally:
            if self._tmp is not None:
                self._tmp.cleanup()

    def _read(self) -> Scene:
        self.doc = doc = self._document()
        if "asset" not in doc:
            self.fail("asset", "required key is missing")
        asset = self.obj(doc["asset"], "asset")
        if "version" not in asset:
            self.fail("asset.version", "required key is missing")
        ver = self.string(asset["version"], "asset.version")
        if not re.fullmatch(r"2\.\d+", ver):
            self.fail("asset.version", f"glTF version {ver!r} is not supported (texval reads glTF 2.x)")
        if "minVersion" in asset:
            mv = self.string(asset["minVersion"], "asset.minVersion")
            if mv != "2.0":
                self.fail("asset.minVersion", f"the file needs glTF {mv}; texval reads glTF 2.0")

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
        nodes = self.top("nodes")
        self.material_names()

        # depth-first, in order; a node may be reached once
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

        objects: list[SceneObject] = []
        cam_nodes: list[tuple[int, int]] = []
        light_nodes: list[tuple[int, int]] = []
        lights_ext = self.obj(self.obj(doc.get("extensions", {}), "extensions").get("KHR_lights_punctual", {}), "extensions.KHR_lights_punctual")
        lights_arr = self.array(lights_ext, "lights", "extensions.KHR_lights_punctual.lights")
        for ni in order:
            nkey = f"nodes[{ni}]"
            node = nodes[ni]
            if "skin" in node:
                self.fail(f"{nkey}.skin", "skinned meshes are not supported (texval reads static scenes)")
            if "camera" in node:
                cam_nodes.append((self.ref(node["camera"], f"{nkey}.camera", "cameras"), ni))
            nexts = self.obj(node.get("extensions", {}), f"{nkey}.extensions")
            if "KHR_lights_punctual" in nexts:
                lk = f"{nkey}.extensions.KHR_lights_punctual"
                le = self.obj(nexts["KHR_lights_punctual"], lk)
                if "light" not in le:
                    self.fail(f"{lk}.light", "required key is missing")
                li = self.ref(le["light"], f"{lk}.light", "lights", lights_arr)
                light_nodes.append((li, ni))
            if "mesh" not in node:
                continue
            mi = self.ref(node["mesh"], f"{nkey}.mesh", "meshes")
            mkey = f"meshes[{mi}]"
            mesh = self.item("meshes", mi)
            if "primitives" not in mesh:
                self.fail(f"{mkey}.primitives", "required key is missing")
            prims = self.array(mesh, "primitives", f"{mkey}.primitives")
            weights = node.get("weights", mesh.get("weights", []))
            wkey = f"{nkey}.weights" if "weights" in node else f"{mkey}.weights"
            if not isinstance(weights, list) or not all(_is_num(w) for w in weights):
                self.fail(wkey, f"must be an array of numbers, got {_tname(weights)}")
            casts = self.texval_extras(node, nkey).get("casts_shadows", True)
            casts = self.boolean(casts, f"{nkey}.extras.texval.casts_shadows")
            for pi, prim in enumerate(prims):
                got = self.primitive(mi, pi, prim, worlds[ni], nkey)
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
                        transform=worlds[ni], casts_shadows=casts,
                    )
                )
        if not objects:
            self.fail(skey, "holds no triangles: no node of the scene places a mesh with triangle primitives")
        verts = np.concatenate([o.mesh.vertices for o in objects])
        bounds = np.stack([verts.min(axis=0), verts.max(axis=0)])

        lights = tuple(self.light(li, ni, worlds[ni], verts) for li, ni in light_nodes)
        materials = {self._materials[k].name: self._materials[k] for k in self._materials}
        if not lights and not any(m.type == "emissive" for m in materials.values()):
            self.fail(
                "extensions.KHR_lights_punctual",
                f"no light: {skey} places no KHR_lights_punctual light and no material is emissive, so nothing is lit",
            )
        camera = self.camera(cam_nodes, worlds, bounds, skey)

        nm = sc.get("name")
        if isinstance(nm, str) and _NAME_RE.fullmatch(nm):
            name = nm
        else:
            name = re.sub(r"[^a-z0-9_-]+", "_", self.path.stem.lower()).strip("_") or "gltf"
        extras = sc.get("extras", {})
        desc = extras.get("description") if isinstance(extras, dict) else None
        if not (isinstance(desc, str) and "\n" not in desc and "\r" not in desc):
            desc = f"glTF scene {self.path.name}"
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

    def light(self, li: int, ni: int, world: np.ndarray, verts: np.ndarray):
        lkey = f"extensions.KHR_lights_punctual.lights[{li}]"
        lt = self.obj(self.doc["extensions"]["KHR_lights_punctual"]["lights"][li], lkey)
        if "type" not in lt:
            self.fail(f"{lkey}.type", "required key is missing")
        t = self.string(lt["type"], f"{lkey}.type")
        if t not in ("spot", "point", "directional"):
            self.fail(f"{lkey}.type", f"unknown light type {t!r} (spot, point or directional)")
        nm = lt.get("name")
        who = f"{t} light {nm!r}" if isinstance(nm, str) and nm else f"{t} light {li}"
        unknown = sorted(k for k in lt if k not in _LIGHT_KEYS)
        if unknown:
            self.warn(lkey, f"{who}: {', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not part of "
                      "KHR_lights_punctual: ignored")
        lexts = self.obj(lt.get("extensions", {}), f"{lkey}.extensions")
        if lexts:
            self.warn(f"{lkey}.extensions", f"{who}: light extensions are not read: {', '.join(sorted(lexts))}")
        if "spot" in lt and t != "spot":
            self.warn(f"{lkey}.spot", f"{who}: cone angles apply to spot lights only: ignored")
        color = self.numbers(lt.get("color", [1.0, 1.0, 1.0]), f"{lkey}.color", 3, 0.0, 1.0)
        intensity = self.number(lt.get("intensity", 1.0), f"{lkey}.intensity", 0.0)
        rgb = photometric_to_radiometric(color, intensity)
        nkey = f"nodes[{ni}]"
        casts = self.boolean(self.texval_extras(self.top("nodes")[ni], nkey).get("casts_shadows", True), f"{nkey}.extras.texval.casts_shadows")
        pos = world[:3, 3].copy()
        axis = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        alen = float(np.linalg.norm(axis))
        if t != "point" and not (alen > 0.0 and math.isfinite(alen)):
            self.fail(nkey, f"its world transform collapses the {t} light's direction (-z) to zero")
        if "range" in lt:
            rng = self.number(lt["range"], f"{lkey}.range", 0.0, lo_open=True)
            if t == "directional":
                self.warn(f"{lkey}.range", f"{who}: range is not defined for directional lights: ignored")
            else:
                far = float(np.linalg.norm(verts - pos, axis=1).max())
                if rng < far:
                    self.fail(
                        f"{lkey}.range",
                        f"is {rng:g} m, but the scene's geometry reaches {far:.6g} m from the light ({nkey}); "
                        f"format 1 lights have no range (inverse-square falloff everywhere): remove range or "
                        f"make it at least {far:.6g}",
                    )
                window = max(0.0, 1.0 - (far / rng) ** 4)
                self.warn(
                    f"{lkey}.range",
                    f"{who}: range {rng:g} m covers the scene, and is read as no range: texval's lights fall off "
                    f"as inverse square everywhere, where a renderer may fade toward the range "
                    f"(KHR_lights_punctual's suggested window 1 - (d/range)^4 is {window:.3g} at the farthest "
                    f"vertex, {far:.4g} m away)",
                )
        if t == "point":
            return PointLight(position=pos, intensity=rgb, casts_shadows=casts)
        axis = axis / alen
        if t == "directional":
            return DirectionalLight(direction=axis, irradiance=rgb, casts_shadows=casts)
        if "spot" not in lt:
            self.fail(f"{lkey}.spot", "required key is missing (a spot light needs its cone angles)")
        sk = f"{lkey}.spot"
        spot = self.obj(lt["spot"], sk)
        unknown = sorted(k for k in spot if k not in ("innerConeAngle", "outerConeAngle", "extensions", "extras"))
        if unknown:
            self.warn(sk, f"{who}: {', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not part of "
                      "KHR_lights_punctual's spot: ignored")
        outer = self.number(spot.get("outerConeAngle", math.pi / 4), f"{sk}.outerConeAngle", 0.0, math.pi / 2, lo_open=True)
        cutoff = math.degrees(outer)
        if not cutoff < 90.0:
            self.fail(f"{sk}.outerConeAngle", "must be below pi/2: format 1 spot cones have a half-angle under 90 degrees")
        # innerConeAngle < outerConeAngle by the letter of the specification; equal
        # (to float32 rounding) is what exporters write for a hard cone.
        equal_tol = SPOT_EQUAL_CONE_RTOL * outer
        inner = self.number(spot.get("innerConeAngle", 0.0), f"{sk}.innerConeAngle", 0.0, outer + equal_tol)
        if inner >= outer - equal_tol:
            self.warn(
                f"{sk}.innerConeAngle",
                f"{who}: innerConeAngle equals outerConeAngle ({cutoff:g} degrees), which exporters write "
                "for a hard-edged cone (three.js's penumbra 0): read as texval's hard cone",
            )
            inner = outer
        elif inner < outer * SPOT_BEAM_FRACTION:
            self.warn(
                f"{sk}.innerConeAngle",
                f"{who}: the smooth falloff from innerConeAngle ({math.degrees(inner):g} degrees) to outerConeAngle "
                f"({cutoff:g} degrees) is not modelled: approximated by a hard cone at {cutoff:g} degrees "
                "(full intensity inside, none outside)",
            )
        return SpotLight(
            position=pos, look_at=pos + axis, cutoff=cutoff, intensity=rgb, casts_shadows=casts,
            inner_cutoff=math.degrees(inner),
        )

    def camera(self, cam_nodes, worlds, bounds, skey) -> Camera:
        cameras = self.top("cameras")
        arg = self.camera_arg
        if arg is None:
            if not cam_nodes:
                where = f"{skey}.nodes" if cameras else "cameras"
                self.fail(where, f"no camera: no node of {skey} places one; add a camera node (or name one with --camera)")
            ci = cam_nodes[0][0]
        elif isinstance(arg, int):
            if not 0 <= arg < len(cameras):
                self.fail("cameras", f"camera {arg} does not exist (the file has {_count(len(cameras), 'cameras')}{self._camera_list(cameras)})")
            ci = arg
        else:
            hits = [i for i, c in enumerate(cameras) if isinstance(c, dict) and c.get("name") == arg]
            if not hits:
                nodes = self.top("nodes")
                hits = sorted({c for c, ni in cam_nodes if nodes[ni].get("name") == arg})
            if not hits:
                self.fail("cameras", f"no camera named {arg!r} (the file has {_count(len(cameras), 'cameras')}{self._camera_list(cameras)})")
            if len(hits) > 1:
                self.fail("cameras", f"{len(hits)} cameras are named {arg!r}: give the index instead")
            ci = hits[0]
        placed = [ni for c, ni in cam_nodes if c == ci]
        ckey = f"cameras[{ci}]"
        if not placed:
            self.fail(ckey, f"camera {ci} is not placed by any node of {skey}")
        if len(placed) > 1:
            self.warn(ckey, f"camera {ci} is placed by {len(placed)} nodes; using the first, nodes[{placed[0]}]")
        ni = placed[0]
        cam = self.item("cameras", ci)
        if "type" not in cam:
            self.fail(f"{ckey}.type", "required key is missing")
        t = self.string(cam["type"], f"{ckey}.type")
        if t == "orthographic":
            self.fail(f"{ckey}.type", "orthographic cameras are not supported: format 1 cameras are perspective")
        if t != "perspective":
            self.fail(f"{ckey}.type", f"unknown camera type {t!r} (perspective or orthographic)")
        pk = f"{ckey}.perspective"
        if "perspective" not in cam:
            self.fail(pk, "required key is missing")
        p = self.obj(cam["perspective"], pk)
        for k in ("yfov", "znear"):
            if k not in p:
                self.fail(f"{pk}.{k}", "required key is missing")
        yfov = self.number(p["yfov"], f"{pk}.yfov", 0.0, lo_open=True)
        fov = math.degrees(yfov)
        if not 1.0 < fov < 179.0:
            self.fail(f"{pk}.yfov", f"must give a field of view in (1, 179) degrees, got {fov:g} degrees ({yfov:g} rad)")
        znear = self.number(p["znear"], f"{pk}.znear", 0.0, lo_open=True)
        zfar = self.number(p["zfar"], f"{pk}.zfar", 0.0, lo_open=True) if "zfar" in p else None
        if zfar is not None and not znear < zfar:
            self.fail(f"{pk}.zfar", f"must be greater than znear ({znear:g}), got {zfar:g}")
        aspect = self.number(p["aspectRatio"], f"{pk}.aspectRatio", 0.0, lo_open=True) if "aspectRatio" in p else None

        extras = cam.get("extras", {})
        res_key = f"{ckey}.extras.resolution"
        if isinstance(extras, dict) and "resolution" in extras:
            r = extras["resolution"]
            if not (isinstance(r, list) and len(r) == 2):
                self.fail(res_key, f"must be [width, height], got {_tname(r)}")
            res = (self.integer(r[0], res_key, 1, MAX_RESOLUTION), self.integer(r[1], res_key, 1, MAX_RESOLUTION))
            if self.view_resolution is not None and tuple(self.view_resolution) != res:
                self.warn(res_key, f"the file's resolution {res[0]}x{res[1]} is used, not the given view resolution "
                          f"{self.view_resolution[0]}x{self.view_resolution[1]}")
            origin = res_key
        elif self.view_resolution is not None:
            res = tuple(self.view_resolution)
            origin = "the view resolution given (--view-resolution)"
        else:
            h = DEFAULT_VIEW_HEIGHT
            res = (max(1, min(MAX_RESOLUTION, int(round(h * (aspect or 1.0))))), h)
            origin = f"the default ({h} pixels high)"
        if aspect is not None and abs(res[0] - aspect * res[1]) > 0.5 + 1e-9:
            self.fail(
                f"{pk}.aspectRatio",
                f"is {aspect:g}, but the view resolution {res[0]}x{res[1]} ({origin}) has aspect {res[0] / res[1]:g}",
            )

        world = worlds[ni]
        pos = world[:3, 3].copy()
        fwd = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        up = world[:3, :3] @ np.array([0.0, 1.0, 0.0])
        nkey = f"nodes[{ni}]"
        fl, ul = float(np.linalg.norm(fwd)), float(np.linalg.norm(up))
        if not (fl > 0 and ul > 0) or np.linalg.norm(np.cross(fwd / fl, up / ul)) < 1e-9:
            self.fail(nkey, "its world transform leaves the camera no view direction (-z) and up (+y)")
        fwd, up = fwd / fl, up / ul
        near, far = fit_near_far(bounds, pos, fwd, znear, zfar)
        if not near < far:
            self.fail(f"{pk}.znear", f"must be less than the far distance fitted to the scene ({far:g}), got {near:g}")
        return Camera(position=pos, look_at=pos + fwd, up=up, fov_y=fov, resolution=res, near=near, far=far)

    @staticmethod
    def _camera_list(cameras) -> str:
        if not cameras:
            return ""
        names = [f"{i} {c.get('name')!r}" if isinstance(c, dict) and isinstance(c.get("name"), str) else str(i) for i, c in enumerate(cameras)]
        return ": " + ", ".join(names)


def read_gltf(path: str | os.PathLike, *, camera=None, view_resolution=None) -> tuple[Scene, list[str]]:
    """Read a ``.gltf`` or ``.glb`` file: ``(scene, warnings)``.

    Parameters
    ----------
    path : path-like
        The glTF file; URIs in it are relative to its folder.
    camera : int or str or None
        The camera: its index in ``cameras``, or its name (a camera's
        ``name``, else the name of the node that places it); a string of
        digits is an index. None: the first camera placed in the scene.
    view_resolution : (int, int) or str or None
        ``(W, H)`` (or ``"W,H"``) when the camera has no
        ``extras.resolution``; None: 512 pixels high at the camera's aspect.

    Returns
    -------
    scene : Scene
    warnings : list of str
        One line each (``file: json.path: what``), also logged as warnings.

    Raises
    ------
    SceneError
        For anything texval cannot read exactly (see the module docstring).
    OptionError
        For a malformed ``camera`` or ``view_resolution``.
    """
    r = _Reader(Path(path), camera=camera, view_resolution=view_resolution)
    scene = r.read()
    return scene, list(r.warnings)


def load_gltf(path: str | os.PathLike, *, camera=None, view_resolution=None) -> Scene:
    """:func:`read_gltf` without the warnings (they are logged)."""
    return read_gltf(path, camera=camera, view_resolution=view_resolution)[0]
