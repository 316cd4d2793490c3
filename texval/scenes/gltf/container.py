"""The glTF container: the GLB chunks, the JSON document, buffers, buffer views and accessors.

:func:`glb_chunks` is the one GLB reader of texval (the glTF reader and the
mesh-file normals probe both use it). :class:`GltfDocument` checks the JSON
with the validation kit (:mod:`texval.scenes.validate`) and decodes
accessors with numpy, giving the JSON path of every fault.
"""

from __future__ import annotations

import base64
import binascii
import json
import logging
import re
import struct
import urllib.parse
from pathlib import Path

import numpy as np

from texval.scenes.validate import Checker, is_int

__all__ = [
    "GltfDocument",
    "glb_chunks",
    "count_of",
    "BYTE",
    "UNSIGNED_BYTE",
    "SHORT",
    "UNSIGNED_SHORT",
    "UNSIGNED_INT",
    "FLOAT",
    "COMPONENTS",
    "CLAMP_TO_EDGE",
]

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
COMPONENTS = {
    BYTE: ("<i1", 1, "BYTE"),
    UNSIGNED_BYTE: ("<u1", 1, "UNSIGNED_BYTE"),
    SHORT: ("<i2", 2, "SHORT"),
    UNSIGNED_SHORT: ("<u2", 2, "UNSIGNED_SHORT"),
    UNSIGNED_INT: ("<u4", 4, "UNSIGNED_INT"),
    FLOAT: ("<f4", 4, "FLOAT"),
}
NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
CLAMP_TO_EDGE = 33071
SINGULAR = {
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


def count_of(n: int, plural: str) -> str:
    """``1 camera``, ``3 cameras``."""
    return f"{n} {SINGULAR.get(plural, plural) if n == 1 else plural}"


def glb_chunks(raw: bytes) -> tuple[bytes, bytes | None]:
    """``(JSON text, BIN chunk or None)`` of a GLB file's bytes.

    Raises ValueError naming what is wrong with the container (magic,
    version, a length that runs past the end, a missing JSON chunk).
    """
    if raw[:4] != GLB_MAGIC:
        raise ValueError("not a GLB file (it does not start with the magic bytes 'glTF')")
    if len(raw) < 12:
        raise ValueError(f"GLB header truncated ({len(raw)} bytes, 12 needed)")
    _, version, length = struct.unpack_from("<4sII", raw, 0)
    if version != 2:
        raise ValueError(f"GLB container version {version} is not supported (glTF 2.0 uses version 2)")
    if length > len(raw):
        raise ValueError(f"GLB file truncated: its header says {length} bytes, the file has {len(raw)}")
    pos, chunks = 12, []
    while pos < length:
        if pos + 8 > length:
            raise ValueError(f"GLB chunk {len(chunks)}: header truncated at byte {pos}")
        clen, ctype = struct.unpack_from("<II", raw, pos)
        if pos + 8 + clen > length:
            raise ValueError(f"GLB chunk {len(chunks)}: {clen} bytes from byte {pos + 8} run past the end ({length} bytes)")
        chunks.append((ctype, raw[pos + 8 : pos + 8 + clen]))
        pos += 8 + clen
    if not chunks or chunks[0][0] != CHUNK_JSON:
        raise ValueError("GLB file: the first chunk must be the JSON chunk")
    bin_chunk = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == CHUNK_BIN else None
    return chunks[0][1].rstrip(b"\x00 "), bin_chunk


class GltfDocument(Checker):
    """The JSON document of a glTF file and the bytes it references."""

    TABLE = "a JSON object"
    LOG = logging.getLogger("texval.scenes.gltf.read")

    def __init__(self, path: Path):
        super().__init__(path)
        self.bin_chunk: bytes | None = None
        self.is_glb = False
        self.doc: dict = {}
        self._buffers: dict[int, bytes] = {}
        self.external_files: list[Path] = []

    # -- JSON values ------------------------------------------------------------

    def array(self, d: dict, k: str, key: str) -> list:
        v = d.get(k, [])
        if not isinstance(v, list):
            self.fail(key, f"must be an array, got {self.tname(v)}")
        return v

    def top(self, name: str) -> list:
        return self.array(self.doc, name, name)

    def ref(self, v, key: str, name: str, items: list | None = None) -> int:
        """A reference into the array ``name`` (top level, or ``items``)."""
        arr = self.top(name) if items is None else items
        if not is_int(v):
            self.fail(key, f"must be the index of a {SINGULAR.get(name, name)}, got {self.tname(v)}")
        if not 0 <= v < len(arr):
            n = len(arr)
            self.fail(key, f"{SINGULAR.get(name, name)} {v} does not exist (the file has {count_of(n, name)})")
        return int(v)

    def item(self, name: str, index: int, items: list | None = None, prefix: str | None = None) -> dict:
        arr = self.top(name) if items is None else items
        return self.table(arr[index], f"{prefix or name}[{index}]")

    def texval_extras(self, d: dict, key: str) -> dict:
        extras = d.get("extras", {})
        if not isinstance(extras, dict):
            return {}
        tv = extras.get("texval", {})
        return self.table(tv, f"{key}.extras.texval")


    # -- containers --------------------------------------------------------------

    def document(self) -> dict:
        """The checked top-level JSON object of the file (a GLB's JSON chunk)."""
        raw = self.read_bytes()
        if raw[:4] == GLB_MAGIC or self.path.suffix.lower() == ".glb":
            self.is_glb = True
            try:
                text, self.bin_chunk = glb_chunks(raw)
            except ValueError as e:
                self.fail("", str(e))
        else:
            text = raw

        def constant(c):
            self.fail("", f"JSON syntax error: {c} is not a JSON number")

        try:
            doc = json.loads(text.decode("utf-8-sig"), parse_constant=constant)
        except UnicodeDecodeError as e:
            self.fail("", f"not UTF-8 text: {e}")
        except json.JSONDecodeError as e:
            self.fail("", f"JSON syntax error: {e.msg} at line {e.lineno} column {e.colno}")
        except RecursionError:
            self.fail("", "JSON syntax error: nested too deeply")
        if not isinstance(doc, dict):
            self.fail("", f"the top level of a glTF file must be a JSON object, got {self.tname(doc)}")
        return doc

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
        self.require(b, key, "byteLength")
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
        self.require(bv, key, "buffer")
        bi = self.ref(bv["buffer"], f"{key}.buffer", "buffers")
        off = self.integer(bv.get("byteOffset", 0), f"{key}.byteOffset", 0)
        self.require(bv, key, "byteLength")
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
        self.require(acc, akey, "componentType", "count", "type")
        t = self.choice(acc["type"], f"{akey}.type", tuple(NCOMP), "accessor type")
        ct = self.integer(acc["componentType"], f"{akey}.componentType", 0)
        if ct not in COMPONENTS:
            self.fail(f"{akey}.componentType", f"unknown component type {ct} (one of {', '.join(str(c) for c in COMPONENTS)})")
        norm = self.boolean(acc.get("normalized", False), f"{akey}.normalized")
        want = " or ".join(types) + " of " + " or ".join(COMPONENTS[c][2] for c in ctypes)
        if t not in types or ct not in ctypes:
            self.fail(key, f"accessor {ai} is {t} of {COMPONENTS[ct][2]}, but {what} must be {want}")
        if ct != FLOAT and normalized is not None and norm != normalized:
            self.fail(f"{akey}.normalized", f"must be {str(normalized).lower()} for {what} of {COMPONENTS[ct][2]}")
        count = self.integer(acc["count"], f"{akey}.count", 1)
        if "sparse" in acc:
            self.fail(f"{akey}.sparse", "sparse accessors are not supported")
        code, csize, _ = COMPONENTS[ct]
        n = NCOMP[t]
        if "bufferView" not in acc:
            arr = np.zeros((count, n), dtype=code)
        else:
            bvi = self.ref(acc["bufferView"], f"{akey}.bufferView", "bufferViews")
            data, off, length, stride = self.buffer_view(bvi)
            aoff = self.integer(acc.get("byteOffset", 0), f"{akey}.byteOffset", 0)
            elem = csize * n
            step = elem if stride is None else stride
            if step < elem:
                self.fail(f"bufferViews[{bvi}].byteStride", f"is {step}, less than one {t} of {COMPONENTS[ct][2]} ({elem} bytes)")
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
