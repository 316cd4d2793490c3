"""The scene-model cache: reused while the files are unchanged, never stale, never for invalid scenes;
stored as arrays and JSON (never a pickle), and a damaged entry is never used."""

from __future__ import annotations

import dataclasses
import io
import json
import logging
import os
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import trimesh

from texval.errors import SceneError
from texval.scenes import LIBRARY_DIR, library_names, load_scene_file

SCENE = """format = 1
name = "cached"
[camera]
position = [0.0, 2.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 45.0
resolution = [32, 32]
[materials.m]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[[objects]]
shape = "mesh"
file = "m.ply"
material = "m"
"""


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


def test_reuse_and_invalidation(tmp_path, monkeypatch):
    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    trimesh.creation.box(extents=[1, 1, 1]).export(tmp_path / "m.ply")
    f = tmp_path / "s.toml"
    f.write_text(SCENE)
    a = load_scene_file(f)
    assert [p.suffix for p in (tmp_path / "cache" / "scenes").iterdir()] == [".npz"]
    code = ("import sys; from texval.scenes import load_scene_file; s = load_scene_file(sys.argv[1]); "
            "print('trimesh' in sys.modules, len(s.objects[0].mesh.vertices))")
    p = subprocess.run([sys.executable, "-c", code, str(f)], capture_output=True, text=True,
                       env={**os.environ, "TEXVAL_CACHE_DIR": str(tmp_path / "cache")})
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False", str(len(a.objects[0].mesh.vertices))]
    # a changed mesh file is noticed
    trimesh.creation.box(extents=[2, 2, 2]).export(tmp_path / "m.ply")
    b = load_scene_file(f)
    assert np.abs(b.objects[0].mesh.vertices).max() == pytest.approx(1.0)
    # an invalid scene is refused every time, never cached
    f.write_text(SCENE.replace("fov_y = 45.0", "fov_y = 400.0"))
    for _ in range(2):
        with pytest.raises(SceneError, match="fov_y"):
            load_scene_file(f)


@pytest.mark.parametrize("name", library_names())
def test_library_scene_round_trips_through_the_cache(name, tmp_path, monkeypatch):
    """Every library scene read back from its cache entry is the loaded scene, field for field and bit for bit."""
    import texval.scenes.loader as loader
    from texval.scenes import scene_cache

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("TEXVAL_SCENE_CACHE", raising=False)
    path = LIBRARY_DIR / f"{name}.toml"
    fresh = loader.load_scene_file(path)
    scene_cache.put(path, fresh)
    assert scene_cache.entry_path(path).exists()
    monkeypatch.setattr(loader, "load_scene_file", lambda p: pytest.fail("loaded again instead of from the cache"))
    assert_same_model(fresh, load_scene_file(path))


# -- damage ------------------------------------------------------------------------------------------------------------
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
    """Change the last two digits of the JSON number nearest the middle of ``text[start:end]`` (XOR 1:
    '0' <-> '1', '2' <-> '3', ...): the JSON stays valid, one number in it changes."""
    import re

    body = bytes(text[start:end])
    numbers = [m for m in re.finditer(rb"(?<=[:\[,] )-?[0-9.eE+-]*[0-9]{2}(?=[,\]}])", body)]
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


def _no_timings(obj):
    if isinstance(obj, dict):
        return {k: _no_timings(v) for k, v in obj.items() if not k.endswith("_ms")}
    if isinstance(obj, list):
        return [_no_timings(v) for v in obj]
    return obj


def compare_json(scene: Path, capsys) -> dict:
    """``texval compare SCENE --json`` (small maps), in this process, without its timings."""
    from texval.cli import main

    capsys.readouterr()
    assert main(["compare", str(scene), "--json", "--resolution", "256"]) == 0
    return _no_timings(json.loads(capsys.readouterr().out))


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """spot_cube at a 64 x 48 view, its fresh compare result and a cache holding its scene and reference entries."""
    root = tmp_path_factory.mktemp("damage")
    scene = root / "spot_small.toml"
    scene.write_text((LIBRARY_DIR / "spot_cube.toml").read_text().replace("resolution = [512, 512]", "resolution = [64, 48]"))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TEXVAL_CACHE_DIR", str(root / "cache"))
        mp.delenv("TEXVAL_SCENE_CACHE", raising=False)
        from contextlib import redirect_stdout

        from texval.cli import main

        buf = io.StringIO()
        with redirect_stdout(buf):
            assert main(["compare", str(scene), "--json", "--resolution", "256"]) == 0
    fresh = _no_timings(json.loads(buf.getvalue()))
    entries = {kind: sorted((root / "cache" / kind).glob("*.npz")) for kind in ("scenes", "reference")}
    assert all(len(v) == 1 for v in entries.values()), entries
    return scene, root / "cache", fresh


@pytest.mark.parametrize("how", DAMAGES)
@pytest.mark.parametrize("kind", ["scenes", "reference"])
def test_damaged_entry_is_one_warning_and_a_fresh_result(kind, how, warm_cache, tmp_path, monkeypatch, capsys, caplog):
    """A scene or reference entry damaged anywhere (a quarter, half, three quarters in, its JSON header, cut short)
    is one warning naming it; compare's result equals a fresh run's, and the entry is rewritten sound."""
    from texval.kit.cache import read_entry
    from texval.reference.cache import CACHE_FORMAT
    from texval.scenes.scene_cache import SCENE_FORMAT

    scene, cache, fresh = warm_cache
    shutil.copytree(cache, tmp_path / "cache")
    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("TEXVAL_SCENE_CACHE", raising=False)
    (entry,) = (tmp_path / "cache" / kind).glob("*.npz")
    damage(entry, how)
    with caplog.at_level(logging.WARNING, logger="texval.cache"):
        got = compare_json(scene, capsys)
    warned = [r.getMessage() for r in caplog.records if r.name == "texval.cache" and r.levelno == logging.WARNING]
    assert len(warned) == 1 and entry.name in warned[0] and "\n" not in warned[0], warned
    assert got == fresh
    # the entry was rewritten: it reads back clean, and the next run neither warns nor differs
    read_entry(entry, SCENE_FORMAT if kind == "scenes" else CACHE_FORMAT)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="texval.cache"):
        assert compare_json(scene, capsys) == fresh
    assert not [r for r in caplog.records if r.name == "texval.cache"]


def test_undamaged_cache_gives_the_fresh_result_without_warnings(warm_cache, tmp_path, monkeypatch, capsys, caplog):
    """The control of the damage test: the same copied cache, untouched, gives the fresh result and no warning."""
    scene, cache, fresh = warm_cache
    shutil.copytree(cache, tmp_path / "cache")
    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    with caplog.at_level(logging.WARNING):
        assert compare_json(scene, capsys) == fresh
    assert not [r for r in caplog.records if r.name == "texval.cache"]


# -- no pickle ---------------------------------------------------------------------------------------------------------
class _Planted:
    """Unpickling this creates the file ``marker`` (the way a hostile cache entry would run code)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_pickle_in_the_cache_is_never_unpickled(tmp_path, monkeypatch, caplog):
    """A pickle where the scene entry is expected (raw, or as an object array inside an .npz), or under the old
    ``.pkl`` name, is never unpickled: the file its ``__reduce__`` would create does not appear, the scene
    loads right, and the planted entry is reported and replaced."""
    import texval.scenes.loader as loader
    from texval.scenes import scene_cache

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("TEXVAL_SCENE_CACHE", raising=False)
    path = LIBRARY_DIR / "spot_cube.toml"
    fresh = loader.load_scene_file(path)
    entry = scene_cache.entry_path(path)
    entry.parent.mkdir(parents=True)
    marker = tmp_path / "pwned"
    # the pickle is live: loading it the old way would create the marker
    pickle.loads(pickle.dumps(_Planted(tmp_path / "control")))
    assert (tmp_path / "control").exists()

    def sound_entry_with_object_array(member):
        """A sound entry of this scene whose ``member`` is replaced by a pickled object array."""
        scene_cache.put(path, fresh)
        out = io.BytesIO()
        with zipfile.ZipFile(entry) as src, zipfile.ZipFile(out, "w") as dst:
            for info in src.infolist():
                data = src.read(info)
                if info.filename == f"{member}.npy":
                    npy = io.BytesIO()
                    np.save(npy, np.array([_Planted(marker)], dtype=object), allow_pickle=True)
                    data = npy.getvalue()
                dst.writestr(info, data)
        return out.getvalue()

    planted = [pickle.dumps(_Planted(marker)), sound_entry_with_object_array("__header__"), sound_entry_with_object_array("a0")]
    for i, payload in enumerate(planted):
        entry.write_bytes(payload)
        entry.with_suffix(".pkl").write_bytes(pickle.dumps(_Planted(marker)))
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="texval.cache"):
            got = load_scene_file(path)
        assert not marker.exists(), f"planted entry {i} was unpickled"
        assert_same_model(fresh, got)
        assert len([r for r in caplog.records if r.name == "texval.cache"]) == 1, f"planted entry {i}: {caplog.text}"
        assert entry.read_bytes() != payload  # rewritten as a sound entry
    assert not marker.exists()
