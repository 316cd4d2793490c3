"""Cache test helpers: a model comparison bit for bit, and damage done to cache entries (bytes flipped at
given places, a header's number changed, an entry cut short, or the zip rewritten around changed content
with its CRC-32s made right)."""

from __future__ import annotations

import dataclasses
import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np


def assert_same_model(a, b, where="scene"):
    """``a`` and ``b`` are the same model value: same types all the way down, arrays equal bit for bit
    (dtype, shape, bytes) and read-only, floats equal (NaN equal to NaN), dicts in the same order."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same_model(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
        assert a.tobytes() == b.tobytes(), f"{where}: array bytes differ"
        assert not b.flags.writeable, f"{where}: array is writeable"
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), f"{where}: lengths {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_model(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for k in a:
            assert_same_model(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, float) and a != a:
        assert b != b, f"{where}: NaN became {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _json_header_span(raw: bytes) -> tuple[int, int]:
    """Byte range of the entry's JSON header text inside the .npz file."""
    with zipfile.ZipFile(io.BytesIO(raw)) as z:
        info = z.getinfo("__header__.npy")
    local = info.header_offset
    name_len, extra_len = int.from_bytes(raw[local + 26 : local + 28], "little"), int.from_bytes(raw[local + 28 : local + 30], "little")
    npy = local + 30 + name_len + extra_len
    start = npy + 10 + int.from_bytes(raw[npy + 8 : npy + 10], "little")
    return start, start + info.file_size - (start - npy)


def _rezip(path: Path, member: str, change) -> None:
    """Rewrite the .npz with ``change(bytes) -> bytes`` applied to ``member``'s data, every CRC-32 recomputed
    (the zip is sound, its content is not: only the entry's own checksum can tell)."""
    out = io.BytesIO()
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            dst.writestr(info.filename, change(data) if info.filename == member else data)
    path.write_bytes(out.getvalue())


def _flip_digits(text: bytearray, start: int, end: int) -> None:
    """Change the last two digits of the JSON number (three digits or more) nearest the middle of
    ``text[start:end]`` (XOR 1: '0' <-> '1', '2' <-> '3', ...): the JSON stays valid, one number changes."""
    body = bytes(text[start:end])
    numbers = [m for m in re.finditer(rb"(?<=[:\[,] )-?[0-9.eE+-]*[0-9]{3}(?=[,\]}])", body)]
    m = min(numbers, key=lambda m: abs(m.end() - len(body) // 2))
    for j in (start + m.end() - 2, start + m.end() - 1):
        text[j] ^= 0x01


def damage(path: Path, how: str) -> None:
    """Flip two bytes of a cache entry at a quarter, a half or three quarters of it (XOR 0xFF), change two
    digits of its JSON header into other digits (still valid JSON), cut it to half its length, or re-zip it
    with two bytes of its largest array (or two digits of its header) changed and every zip CRC-32 made right."""
    raw = bytearray(path.read_bytes())
    if how in ("rezipped_array", "rezipped_header"):
        with zipfile.ZipFile(path) as z:
            member = max(z.infolist(), key=lambda i: i.file_size).filename if how == "rezipped_array" else "__header__.npy"

        def change(data):
            d = bytearray(data)
            if how == "rezipped_array":
                d[len(d) // 2] ^= 0xFF
                d[len(d) // 2 + 1] ^= 0xFF
            else:
                _flip_digits(d, 10 + int.from_bytes(d[8:10], "little"), len(d))  # after the .npy header
            return bytes(d)

        _rezip(path, member, change)
        return
    if how == "truncated":
        path.write_bytes(bytes(raw[: len(raw) // 2]))
        return
    if how == "header":
        start, end = _json_header_span(bytes(raw))
        _flip_digits(raw, start, end)
        json.loads(bytes(raw[start:end]).decode())
    else:
        i = int(len(raw) * {"quarter": 0.25, "half": 0.5, "three_quarters": 0.75}[how])
        raw[i] ^= 0xFF
        raw[i + 1] ^= 0xFF
    assert bytes(raw) != path.read_bytes()
    path.write_bytes(bytes(raw))


DAMAGES = ("quarter", "half", "three_quarters", "header", "truncated", "rezipped_array", "rezipped_header")
