"""The scene-model cache: reused while the files are unchanged, never stale, never for invalid scenes;
stored as arrays and JSON (never a pickle), and a damaged entry is never used."""

from __future__ import annotations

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

from cache_helpers import DAMAGES, assert_same_model, damage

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


def test_large_scene_of_primitives_is_not_cached_one_with_a_mesh_file_is(tmp_path, monkeypatch):
    from texval.scenes import scene_cache

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("TEXVAL_SCENE_CACHE", raising=False)
    monkeypatch.setattr(scene_cache, "PRIMITIVE_TRIANGLES_CACHED", 100)
    prim = tmp_path / "p.toml"
    prim.write_text(SCENE.replace('shape = "mesh"\nfile = "m.ply"', 'shape = "sphere"\nradius = 0.5\nsubdivisions = 2'))
    assert len(load_scene_file(prim).objects[0].mesh.faces) == 320
    assert not (tmp_path / "cache" / "scenes").exists() or not list((tmp_path / "cache" / "scenes").iterdir())
    monkeypatch.setattr(scene_cache, "PRIMITIVE_TRIANGLES_CACHED", 320)
    load_scene_file(prim)
    assert len(list((tmp_path / "cache" / "scenes").iterdir())) == 1
    monkeypatch.setattr(scene_cache, "PRIMITIVE_TRIANGLES_CACHED", 0)
    trimesh.creation.box(extents=[1, 1, 1]).export(tmp_path / "m.ply")
    mesh = tmp_path / "m.toml"
    mesh.write_text(SCENE)
    load_scene_file(mesh)
    assert len(list((tmp_path / "cache" / "scenes").iterdir())) == 2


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


#: The reference entries are recomputed by Mitsuba (2-3 s each): the default run damages them in three ways
#: (in an array, in the header, and past the zip's CRC-32), the slow stage in every way.
CASES = [("scenes", how) for how in DAMAGES] + [
    ("reference", how) if how in ("half", "header", "rezipped_array") else pytest.param("reference", how, marks=pytest.mark.slow)
    for how in DAMAGES
]


@pytest.mark.parametrize(("kind", "how"), CASES)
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
        assert f"{member}.npy" in zipfile.ZipFile(io.BytesIO(out.getvalue())).namelist()
        return out.getvalue()

    planted = [pickle.dumps(_Planted(marker)), sound_entry_with_object_array("__header__"), sound_entry_with_object_array("p0")]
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
