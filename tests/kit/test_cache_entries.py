"""Cache entries (texval.kit.cache): any damage is a CorruptEntry, never a wrong value, and no entry can run code."""

from __future__ import annotations

import io
import logging
import pickle
import zipfile

import numpy as np
import pytest

from texval.kit.cache import CorruptEntry, cached_entry, payload_sha256, read_entry, write_entry

HEADER = {"format": 7, "name": "probe", "timing_ms": {"a": 1.25}, "list": [1, 2.5, None, True, "x"]}


def _arrays():
    return {"f": np.linspace(-1.0, 1.0, 6).reshape(2, 3), "i": np.arange(5, dtype=np.int32), "b": np.array([True, False])}


def _same(got, want_header, want_arrays):
    header, arrays = got
    assert header == want_header
    assert sorted(arrays) == sorted(want_arrays)
    for k, v in want_arrays.items():
        assert arrays[k].dtype == v.dtype and arrays[k].shape == v.shape and arrays[k].tobytes() == v.tobytes()


def test_round_trip(tmp_path):
    write_entry(tmp_path / "e.npz", _arrays(), HEADER)
    _same(read_entry(tmp_path / "e.npz", 7), HEADER, _arrays())
    with pytest.raises(CorruptEntry, match="cache format 7, expected 8"):
        read_entry(tmp_path / "e.npz", 8)


def test_payload_sha256_covers_header_names_dtypes_shapes_and_bytes():
    """Each of these changes the checksum: a header value, an array's bytes, its dtype, its shape, its name."""
    a = _arrays()
    base = payload_sha256(HEADER, a)
    changed = [
        ({**HEADER, "name": "probf"}, a),
        (HEADER, {**a, "f": a["f"] + np.array([[0, 0, 0], [0, 0, 2.0**-52]])}),
        (HEADER, {**a, "i": a["i"].astype(np.uint32)}),
        (HEADER, {**a, "f": a["f"].reshape(3, 2)}),
        (HEADER, {**a, "z": np.array(1.5)}),
        (HEADER, {**a, "z": np.array([1.5])}),
        (HEADER, {**{k: v for k, v in a.items() if k != "b"}, "c": a["b"]}),
        (HEADER, {**a, "i": a["i"][:4], "b": np.concatenate([a["b"], a["i"][4:].astype(bool)])}),
    ]
    sums = [payload_sha256(h, arr) for h, arr in changed]
    assert base not in sums and len(set(sums)) == len(sums)
    assert payload_sha256(dict(reversed(list(HEADER.items()))), dict(reversed(list(a.items())))) == base  # order-free


def test_every_flipped_byte_and_every_truncation_is_caught_or_harmless(tmp_path):
    """Flip each byte of an entry in turn (XOR 0xFF), and cut it at many lengths: reading gives CorruptEntry, or
    (a byte no reader looks at, such as a zip timestamp) exactly the values written, never anything else."""
    path = tmp_path / "e.npz"
    write_entry(path, _arrays(), HEADER)
    raw = path.read_bytes()
    caught = harmless = 0
    for i in range(len(raw)):
        bad = bytearray(raw)
        bad[i] ^= 0xFF
        path.write_bytes(bytes(bad))
        try:
            got = read_entry(path, 7)
        except CorruptEntry:
            caught += 1
            continue
        _same(got, HEADER, _arrays())
        harmless += 1
    for n in sorted({*range(0, len(raw), 7), *range(len(raw) - 40, len(raw))}):
        path.write_bytes(raw[:n])
        with pytest.raises(CorruptEntry):
            read_entry(path, 7)
    # the data bytes (header JSON and arrays) are most of the file, and each of them is caught
    assert caught > len(raw) // 2 and caught + harmless == len(raw)


def test_a_sound_zip_with_changed_content_fails_the_checksum(tmp_path):
    """The zip's own CRC-32 is made right after the change: only the entry's SHA-256 tells."""
    path = tmp_path / "e.npz"
    write_entry(path, _arrays(), HEADER)

    def rezip(member, change):
        out = io.BytesIO()
        with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
            for info in src.infolist():
                data = src.read(info)
                dst.writestr(info.filename, change(data) if info.filename == member else data)
        return out.getvalue()

    good = path.read_bytes()
    path.write_bytes(rezip("i.npy", lambda d: d[:-4] + (7).to_bytes(4, "little")))
    with pytest.raises(CorruptEntry, match="checksum mismatch"):
        read_entry(path, 7)
    path.write_bytes(good)
    path.write_bytes(rezip("__header__.npy", lambda d: d.replace(b'"probe"', b'"prone"')))
    with pytest.raises(CorruptEntry, match="checksum mismatch"):
        read_entry(path, 7)


class _Planted:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_no_entry_runs_code(tmp_path):
    """A raw pickle, or an .npz whose member is a pickled object array, is a CorruptEntry and is never unpickled;
    an array of objects cannot be written."""
    marker = tmp_path / "pwned"
    path = tmp_path / "e.npz"
    path.write_bytes(pickle.dumps(_Planted(marker)))
    with pytest.raises(CorruptEntry):
        read_entry(path, 7)
    write_entry(path, _arrays(), HEADER)
    out = io.BytesIO()
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "i.npy":
                npy = io.BytesIO()
                np.save(npy, np.array([_Planted(marker)], dtype=object), allow_pickle=True)
                data = npy.getvalue()
            dst.writestr(info.filename, data)
    path.write_bytes(out.getvalue())
    with pytest.raises(CorruptEntry, match="pickle"):
        read_entry(path, 7)
    assert not marker.exists()
    with pytest.raises(TypeError, match="without pickle"):
        write_entry(tmp_path / "o.npz", {"o": np.array([object()], dtype=object)}, HEADER)
    assert not (tmp_path / "o.npz").exists()


def test_cached_entry_warns_once_recomputes_and_rewrites(tmp_path, caplog):
    path = tmp_path / "e.npz"
    calls = []

    def compute():
        calls.append(1)
        return _arrays()

    load = lambda p: read_entry(p, 7)[1]
    save = lambda p, v: write_entry(p, v, HEADER)
    _, hit = cached_entry(path, load, compute, save, "probe")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    with caplog.at_level(logging.WARNING, logger="texval.cache"):
        got, hit2 = cached_entry(path, load, compute, save, "probe")
    warned = [r.getMessage() for r in caplog.records if r.name == "texval.cache"]
    assert (hit, hit2, len(calls)) == (False, False, 2)
    assert len(warned) == 1 and warned[0].startswith("probe cache: damaged entry") and path.name in warned[0]
    assert "\n" not in warned[0]
    _same((HEADER, got), HEADER, _arrays())
    _, hit3 = cached_entry(path, load, compute, save, "probe")  # rewritten: a hit now
    assert hit3 and len(calls) == 2


def test_an_entry_that_cannot_be_written_or_deleted_only_skips_the_cache(tmp_path, monkeypatch, caplog):
    """A full disk or a read-only shared cache: the value comes back, with one warning, and nothing is raised."""
    from pathlib import Path

    path = tmp_path / "e.npz"
    write_entry(path, _arrays(), HEADER)
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "unlink", refuse)
    with caplog.at_level(logging.WARNING, logger="texval.cache"):
        got, hit = cached_entry(path, lambda p: read_entry(p, 7)[1], _arrays, refuse, "probe")
    warned = [r.getMessage() for r in caplog.records if r.name == "texval.cache"]
    assert not hit and sorted(got) == sorted(_arrays())
    assert len(warned) == 2 and "damaged entry" in warned[0] and "not written (" in warned[1] and "Permission denied" in warned[1]
