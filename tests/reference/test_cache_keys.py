"""Cache keys: the scene digest covers every field of the scene model, and the key covers the reference code."""

from __future__ import annotations

import copy
import json
import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from texval.scenes import LIBRARY_DIR

#: A scene that reaches every dataclass and every optional field of the
#: model: the three delta and the three area light types (one of each kind
#: without shadows), constant and textured
#: diffuse, glossy with a specular map, emissive with a radiance map, an
#: opacity map, a mirror, and planes, a box, a sphere and a mesh file with
#: normals and texture coordinates.
SCENE = """format = 1
name = "digest_all"
description = "every field"
[camera]
position = [0.0, 3.0, 6.0]
look_at = [0.0, 0.5, 0.0]
fov_y = 45.0
resolution = [32, 24]
near = 0.1
far = 30.0

[[lights]]
type = "spot"
position = [2.0, 4.0, 2.0]
look_at = [0.0, 0.0, 0.0]
cutoff = 40.0
intensity = [10.0, 9.0, 8.0]

[[lights]]
type = "point"
position = [-1.0, 2.0, 1.0]
intensity = [3.0, 2.0, 1.0]

[[lights]]
type = "directional"
direction = [0.3, -1.0, -0.2]
irradiance = [0.5, 0.6, 0.7]
casts_shadows = false

[[lights]]
type = "rect"
position = [0.5, 3.0, 0.5]
look_at = [0.0, 0.0, 0.0]
size = [1.0, 0.5]
radiance = [4.0, 5.0, 6.0]

[[lights]]
type = "disk"
position = [-0.5, 3.0, 0.5]
look_at = [0.0, 0.0, 0.2]
radius = 0.3
radiance = [2.0, 3.0, 4.0]
casts_shadows = false

[[lights]]
type = "sphere"
position = [0.0, 2.5, -1.0]
radius = 0.2
radiance = [7.0, 8.0, 9.0]

[materials.plain]
type = "diffuse"
albedo = [0.7, 0.6, 0.5]

[materials.fence]
type = "diffuse"
albedo = "fence_albedo.png"
opacity = "fence_opacity.png"

[materials.tiles]
type = "glossy"
albedo = "tiles_albedo.png"
specular = "specular_map.png"
roughness = 0.3

[materials.lacquer]
type = "glossy"
albedo = [0.5, 0.5, 0.6]
specular = 0.4
roughness = 0.2

[materials.glow]
type = "emissive"
radiance = "room_floor.png"

[materials.chrome]
type = "mirror"

[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "tiles"

[[objects]]
shape = "plane"
size = [2.0, 1.0]
translate = [0.0, 0.6, -1.0]
rotate = [90.0, 0.0, 0.0]
material = "fence"
casts_shadows = false

[[objects]]
shape = "box"
size = [0.5, 0.5, 0.5]
translate = [-1.0, 0.25, 0.5]
material = "plain"

[[objects]]
shape = "sphere"
radius = 0.4
subdivisions = 2
translate = [1.0, 0.4, 0.0]
material = "chrome"

[[objects]]
shape = "mesh"
file = "quad.obj"
translate = [0.0, 1.5, -2.0]
material = "glow"

[[objects]]
shape = "sphere"
radius = 0.3
subdivisions = 1
translate = [0.0, 0.3, 1.5]
material = "lacquer"
"""

QUAD = """v -1 0 -1
v 1 0 -1
v 1 0 1
v -1 0 1
vt 0 1
vt 1 1
vt 1 0
vt 0 0
vn 0 1 0
f 1/1/1 3/3/1 2/2/1
f 1/1/1 4/4/1 3/3/1
"""

#: Replacement values for optional fields that are None in the scene above.
#: A new optional field with no entry here fails the test until one is added.
NONE_REPLACEMENTS = {
    "albedo": lambda tmp: np.array([0.1, 0.2, 0.3]),
    "radiance": lambda tmp: np.array([1.0, 2.0, 3.0]),
    "specular": lambda tmp: np.array([0.5]),
    "roughness": lambda tmp: 0.5,
    "opacity": lambda tmp: _texture(tmp),
    "uvs": lambda tmp: np.zeros((3, 2)),
    "source": lambda tmp: _new_file(tmp),
    "inner_cutoff": lambda tmp: 10.0,
    "alpha_cutoff": lambda tmp: 0.3,
}


def _new_file(tmp: Path) -> Path:
    i = len(list(tmp.glob("changed_*")))
    p = tmp / f"changed_{i}.bin"
    p.write_bytes(f"other bytes {i}".encode())
    return p


def _texture(tmp):
    from texval.scenes.model import Texture

    return Texture(path=_new_file(tmp), data=np.full((2, 2, 1), 0.5, np.float32), kind="data")


def _changed_leaf(v, where: str, tmp: Path):
    """A different value of the same kind as ``v``."""
    if isinstance(v, bool):
        return not v
    if isinstance(v, (int, np.integer)):
        return v + 1
    if isinstance(v, (float, np.floating)):
        return v + 0.5
    if isinstance(v, str):
        return v + "_x"
    if isinstance(v, Path):
        return _new_file(tmp)
    if isinstance(v, np.ndarray):
        if v.dtype == bool:
            return ~v
        if np.issubdtype(v.dtype, np.integer):
            return np.roll(v, 1, axis=-1) if v.ndim and v.shape[-1] > 1 and not np.all(v == v.flat[0]) else v + 1
        w = np.array(v, copy=True)
        w.flat[0] += 0.25
        return w
    if v is None:
        leaf = where.rsplit(".", 1)[-1]
        if leaf not in NONE_REPLACEMENTS:
            pytest.fail(f"{where} is None and the test has no replacement value for it: add one to NONE_REPLACEMENTS")
        return NONE_REPLACEMENTS[leaf](tmp)
    pytest.fail(f"{where}: no mutation rule for a {type(v).__name__}")


def _with(obj, name, value):
    """A copy of the frozen dataclass ``obj`` with field ``name`` set (also ``init=False`` fields)."""
    c = copy.copy(obj)
    object.__setattr__(c, name, value)
    return c


def _variants(value, where: str, tmp: Path, seen: set):
    """Yield ``(where, changed value)``: one change of every field reachable from ``value``."""
    if dataclasses.is_dataclass(value):
        fields = dataclasses.fields(value)
        for f in fields:
            seen.add(f"{type(value).__name__}.{f.name}")
            for label, new in _variants(getattr(value, f.name), f"{where}.{f.name}", tmp, seen):
                yield label, _with(value, f.name, new)
    elif isinstance(value, tuple) and not (value and all(isinstance(x, (int, np.integer)) for x in value) and len(value) == 2 and "resolution" in where):
        for i, x in enumerate(value):
            for label, new in _variants(x, f"{where}[{i}]", tmp, seen):
                yield label, value[:i] + (new,) + value[i + 1 :]
        if len(value) > 1:
            yield f"{where} reordered", tuple(reversed(value))
        if value:
            yield f"{where} shortened", value[:-1]
    elif isinstance(value, dict):
        for k in sorted(value):
            for label, new in _variants(value[k], f"{where}[{k!r}]", tmp, seen):
                yield label, {**value, k: new}
    elif isinstance(value, tuple):  # the camera resolution (width, height)
        for i in range(len(value)):
            yield f"{where}[{i}]", value[:i] + (value[i] + 1,) + value[i + 1 :]
    else:
        yield where, _changed_leaf(value, where, tmp)


@pytest.fixture()
def all_fields_scene(tmp_path):
    from texval.scenes import load_scene

    for name in ("fence_albedo.png", "fence_opacity.png", "tiles_albedo.png", "specular_map.png", "room_floor.png"):
        shutil.copy(LIBRARY_DIR / "textures" / name, tmp_path / name)
    (tmp_path / "quad.obj").write_text(QUAD)
    (tmp_path / "s.toml").write_text(SCENE)
    return load_scene(str(tmp_path / "s.toml"))


def _model_classes():
    from texval.scenes import model

    return {c.__name__: c for c in vars(model).values() if isinstance(c, type) and dataclasses.is_dataclass(c) and c.__module__ == model.__name__}


def test_scene_digest_covers_every_field(all_fields_scene, tmp_path):
    """Changing any one field of the scene model changes the scene digest (and so the cache keys).

    The fields are enumerated with ``dataclasses.fields``: every light field
    of every light type, every material field (textures' data, kind and
    file included), every camera field, every object field (shape,
    material, mesh vertices / faces / normals / uvs, transform,
    casts_shadows), the scene's name, description and files, plus the
    order and number of lights and objects. A field added to the model
    later is changed here too, so a digest that does not cover it fails.
    """
    from texval.reference.cache import scene_digest

    sc = all_fields_scene
    assert {lt.type for lt in sc.lights} == {"spot", "point", "directional", "rect", "disk", "sphere"}
    assert any(lt.casts_shadows is False for lt in sc.lights) and any(not o.casts_shadows for o in sc.objects)
    assert sc.mesh_files and all(o.mesh.uvs is not None for o in sc.objects if o.shape == "mesh")
    base = scene_digest(sc)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    seen: set = set()
    missed, n = [], 0
    for where, variant in _variants(sc, "scene", scratch, seen):
        n += 1
        if scene_digest(variant) == base:
            missed.append(where)
    assert not missed, f"the scene digest ignores: {missed}"
    # every field of every model dataclass was reached and changed
    expected = {f"{name}.{f.name}" for name, cls in _model_classes().items() for f in dataclasses.fields(cls)}
    assert expected - seen == set(), f"fields the test never reached: {sorted(expected - seen)}"
    assert n > 100


def test_scene_digest_is_about_content_not_place(all_fields_scene, tmp_path):
    """The same scene files copied elsewhere give the same digest (file paths are covered by their bytes)."""
    from texval.reference.cache import scene_digest
    from texval.scenes import load_scene

    other = tmp_path / "elsewhere"
    shutil.copytree(tmp_path, other, ignore=shutil.ignore_patterns("elsewhere", "scratch"))
    assert scene_digest(load_scene(str(other / "s.toml"))) == scene_digest(all_fields_scene)


def _copy_sources(dst: Path) -> Path:
    from texval.reference.cache import FINGERPRINT_SOURCES

    pkg = Path(__import__("texval").__file__).resolve().parent
    for pat in FINGERPRINT_SOURCES:
        for p in pkg.glob(pat):
            q = dst / p.relative_to(pkg)
            q.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(p, q)
    return dst


def test_code_fingerprint_follows_the_reference_source(tmp_path):
    """An edit to any reference source file, or a new one, changes the fingerprint; an identical copy does not."""
    from texval.reference.cache import code_fingerprint

    root = _copy_sources(tmp_path / "texval")
    assert code_fingerprint(str(root)) == code_fingerprint()
    edits = ["reference/render.py", "reference/convert.py", "reference/radiance.py", "conventions.py", "reference/passes.py"]
    prints = {code_fingerprint(str(root))}
    for i, rel in enumerate(edits):
        r = _copy_sources(tmp_path / f"edit{i}")
        (r / rel).write_text((r / rel).read_text() + "\n# edited\n")
        prints.add(code_fingerprint(str(r)))
    r = _copy_sources(tmp_path / "added")
    (r / "reference" / "extra.py").write_text("X = 1\n")
    prints.add(code_fingerprint(str(r)))
    assert len(prints) == len(edits) + 2


def test_reference_radiance_and_lightmap_keys_include_the_code(all_fields_scene, monkeypatch):
    """The reference, radiance and light-map cache keys all change with the code fingerprint."""
    import texval.reference.cache as cache
    from texval.reference.lightmap import lightmap_key
    from texval.reference.radiance_cache import _path as radiance_path

    sc = all_fields_scene
    keys = lambda: (cache.reference_key(sc, {"lights": [0]}), radiance_path(sc, 16, 8, 0).name, lightmap_key(sc, 0, 32.0))
    before = keys()
    monkeypatch.setattr(cache, "code_fingerprint", lambda: "edited reference code")
    after = keys()
    assert all(a != b for a, b in zip(before, after)), (before, after)


def test_cached_reference_recomputed_after_a_code_change(scene, tmp_path, monkeypatch):
    """A cache entry written by other reference code is not reused."""
    import texval.reference.cache as cache

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "cache"))
    sc = scene("spot_cube")
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(48, 48)))
    hits = [cache.cached_reference(sc, shaded=False)[1], cache.cached_reference(sc, shaded=False)[1]]
    monkeypatch.setattr(cache, "code_fingerprint", lambda: "edited reference code")
    hits += [cache.cached_reference(sc, shaded=False)[1], cache.cached_reference(sc, shaded=False)[1]]
    assert hits == [False, True, False, True]


def test_cached_frame_with_grid_and_caster_counts_equals_a_fresh_one(tmp_path, monkeypatch):
    """compare's reference (V*_ss grid and caster counts) through the cache is the fresh frame, array for array."""
    from texval.reference.cache import cached_reference
    from texval.reference.render import render_reference
    from texval.scenes import load_scene

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path))
    sc = load_scene("fence")  # opacity: the frame carries cut-out arrays too
    fresh = render_reference(sc, lights=[0], shaded=True, supersample=2, depth_complexity=True)
    _, hit0 = cached_reference(sc, lights=[0], shaded=True, supersample=2, depth_complexity=True)
    got, hit = cached_reference(sc, lights=[0], shaded=True, supersample=2, depth_complexity=True)
    assert (hit0, hit) == (False, True)
    _, other = cached_reference(sc, lights=[0], shaded=True, supersample=2)  # no caster counts: another entry
    assert not other
    for f in ("position", "normal", "object_id", "shaded"):
        np.testing.assert_array_equal(getattr(got, f), getattr(fresh, f))
    a, b = fresh.lights[0], got.lights[0]
    for f in ("visibility", "receivers", "depth"):
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f))
    assert set(a.extra) == set(b.extra) and {"caster_count", "visibility_ss", "cutout_shadowed"} <= set(a.extra)
    for k, v in a.extra.items():
        np.testing.assert_array_equal(b.extra[k], v) if isinstance(v, np.ndarray) else (b.extra[k] == v)


def test_warm_compare_neither_traces_nor_imports_mitsuba(tmp_path):
    """A second compare loads its reference: no Mitsuba import, and the same result apart from timings."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "TEXVAL_CACHE_DIR": str(tmp_path / "cache")}
    code = ("import json, sys; from texval.cli import main; rc = main(['compare', 'spot_cube', '--resolution', '512', "
            "'--json']); sys.stderr.write(json.dumps({'rc': rc, 'mitsuba': 'mitsuba' in sys.modules, "
            "'scipy': 'scipy.ndimage' in sys.modules}) + chr(10))")
    runs = []
    for _ in range(2):
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
        runs.append((json.loads(p.stdout), json.loads(p.stderr.strip().splitlines()[-1])))
    (cold, cold_s), (warm, warm_s) = runs
    assert cold_s["rc"] == 0 and cold_s["mitsuba"]
    assert warm_s == {"rc": 0, "mitsuba": False, "scipy": False}
    for r in (cold, warm):
        r.pop("timing_ms")
        for le in r["lights"]:
            le.pop("depth_pass_ms", None)
    assert warm == cold


# -- the scene model as arrays and JSON (the scene cache's entries) ------------------------------------------------------
def _odd_values(sc, tmp):
    """``sc`` with the field values a scene file rarely gives: numpy scalars, an infinite far plane, a NaN,
    no source file, an empty tuple, a 0-d array, integer and float64 textures."""
    from texval.scenes.model import Texture

    cam = _with(sc.camera, "far", float("inf"))
    cam = _with(cam, "fov_y", np.float64(45.0))
    cam = _with(cam, "resolution", (np.int64(32), 24))
    mats = dict(sc.materials)
    m = next(iter(mats.values()))
    m = _with(m, "roughness", float("nan"))
    m = _with(m, "specular", Texture(path=tmp / "t.png", data=np.zeros((2, 3, 1), np.float32), kind="data"))
    mats[next(iter(mats))] = m
    obj = _with(sc.objects[0], "index", np.int32(0))
    obj = _with(obj, "transform", np.array(2.5))
    return _with(_with(_with(_with(sc, "camera", cam), "materials", mats), "objects", (obj,) + sc.objects[1:]),
                 "source", None), _with(sc, "mesh_files", ())


def test_every_field_type_round_trips_as_arrays_and_json(all_fields_scene, tmp_path):
    """Every field of every model dataclass, with every kind of value it holds (arrays of each dtype, floats
    finite or not, numpy scalars, ints, bools, strings, paths, None, tuples, dicts, nested dataclasses), comes
    back from an entry equal bit for bit; the entry is arrays plus JSON, no pickle."""
    import zipfile

    from cache_helpers import assert_same_model

    from texval.kit.cache import read_entry, write_entry
    from texval.scenes.scene_cache import decode_model, encode_model, pack_arrays, unpack_arrays

    seen = set()
    list(_variants(all_fields_scene, "scene", tmp_path, seen))  # the fields the scene reaches
    expected = {f"{name}.{f.name}" for name, cls in _model_classes().items() for f in dataclasses.fields(cls)}
    assert expected - seen == set(), f"fields the scene does not reach: {sorted(expected - seen)}"
    for i, sc in enumerate((all_fields_scene, *_odd_values(all_fields_scene, tmp_path))):
        tree, arrays = encode_model(sc)
        packed, packing = pack_arrays(arrays)
        path = tmp_path / f"e{i}.npz"
        write_entry(path, packed, {"format": 1, "scene": tree, "packing": packing})
        with zipfile.ZipFile(path) as z:
            assert all(n.endswith(".npy") for n in z.namelist())
            assert len(z.namelist()) == 1 + len({a.dtype.str for a in arrays.values()})  # one member per dtype
        header, back = read_entry(path, 1)
        assert_same_model(sc, decode_model(header["scene"], unpack_arrays(back, header["packing"])))
    # the odd values went through as themselves
    odd = decode_model(*encode_model(_odd_values(all_fields_scene, tmp_path)[0]))
    assert odd.camera.far == float("inf") and type(odd.camera.fov_y) is np.float64 and odd.source is None
    assert type(odd.camera.resolution[0]) is np.int64 and type(odd.camera.resolution[1]) is int
    assert odd.objects[0].transform.shape == () and next(iter(odd.materials.values())).roughness != 0.0


def test_a_new_model_field_is_stored_without_a_change_to_the_codec(all_fields_scene, monkeypatch):
    """A dataclass with fields of new names and types (added the way the model grows) round-trips, and a value
    that does not match its field's type hint is refused on writing and on reading."""
    from dataclasses import dataclass, field
    from pathlib import Path

    from cache_helpers import assert_same_model

    import texval.scenes.scene_cache as sc_cache
    from texval.scenes.model import Camera

    @dataclass(frozen=True, eq=False)
    class ExposedCamera(Camera):
        exposure: float = 1.0
        tags: tuple[str, ...] = ()
        extra: dict[str, int] = field(default_factory=dict)
        lut: Path | None = None
        kind: str = field(default="exposed", init=False)

    classes = {**sc_cache.model_classes(), "ExposedCamera": ExposedCamera}
    monkeypatch.setattr(sc_cache, "model_classes", lambda: classes)
    c = all_fields_scene.camera
    cam = ExposedCamera(position=c.position, look_at=c.look_at, up=c.up, fov_y=c.fov_y, resolution=c.resolution,
                        near=c.near, far=c.far, exposure=-2.5, tags=("a", "b"), extra={"k": 3}, lut=Path("/x.cube"))
    sc = _with(all_fields_scene, "camera", cam)
    tree, arrays = sc_cache.encode_model(sc)
    back = sc_cache.decode_model(json.loads(json.dumps(tree)), arrays)
    assert_same_model(sc, back)
    assert back.camera.exposure == -2.5 and back.camera.tags == ("a", "b") and back.camera.kind == "exposed"
    # both sides of the type hints: a str where a tuple of str belongs, an int where a Path belongs
    for name, bad in (("tags", "ab"), ("lut", 3), ("extra", {"k": "3"}), ("exposure", True)):
        with pytest.raises(TypeError, match=name):
            sc_cache.encode_model(_with(sc, "camera", _with(cam, name, bad)))
    tree = json.loads(json.dumps(tree))
    tree["fields"]["camera"]["fields"]["tags"] = {"$tuple": ["a", 2]}
    with pytest.raises(ValueError, match="tags"):
        sc_cache.decode_model(tree, arrays)


def test_the_decoder_builds_only_model_classes(all_fields_scene):
    """An entry naming another class, a field set that is not the class's, an unknown tag, or a missing array
    is refused (ValueError or KeyError, which the scene cache reports as a damaged entry)."""
    from texval.scenes.scene_cache import decode_model, encode_model

    tree, arrays = encode_model(all_fields_scene)
    good = json.dumps(tree)
    for old, new in (('"$model": "Camera"', '"$model": "Popen"'), ('"$model": "Camera"', '"$model": "Path"'),
                     ('"fov_y"', '"fov_z"'), ('"$path"', '"$exec"'), ('"$array": "a0"', '"$array": "a99999"')):
        assert old in good
        with pytest.raises((ValueError, KeyError)):
            decode_model(json.loads(good.replace(old, new, 1)), arrays)
    with pytest.raises(TypeError, match="no cache rule"):
        encode_model(_with(all_fields_scene, "lights", (object(),)))  # `lights: tuple` takes it; no rule does


@pytest.mark.parametrize("how", ["half", "header", "truncated", "rezipped_array"])
def test_damaged_radiance_and_lightmap_entries_are_recomputed(how, tmp_path, monkeypatch, caplog):
    """A damaged radiance or light-map entry is one warning naming it, then the fresh value (equal to the first
    computation's, array for array), and the entry is rewritten (the next call is a hit)."""
    import logging

    from cache_helpers import damage

    from texval.reference.lightmap import cached_bake
    from texval.reference.radiance_cache import cached_radiance
    from texval.scenes import load_scene

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path))
    sc = load_scene("lightmap_room")
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(32, 24)))
    calls = {
        "radiance": (lambda: cached_radiance(sc, spp_per_pass=2, passes=2), ("mean", "var_of_mean")),
        "lightmap": (lambda: cached_bake(sc, 0, 4.0), ("irradiance",)),
    }
    for kind, (call, fields) in calls.items():
        first, hit = call()
        assert not hit
        (entry,) = (tmp_path / kind).glob("*.npz")
        damage(entry, how)
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="texval.cache"):
            again, hit = call()
        warned = [r.getMessage() for r in caplog.records if r.name == "texval.cache"]
        assert not hit and len(warned) == 1 and entry.name in warned[0], (kind, warned)
        for f in fields:
            np.testing.assert_array_equal(getattr(again, f), getattr(first, f))
        third, hit = call()
        assert hit
        for f in fields:
            np.testing.assert_array_equal(getattr(third, f), getattr(first, f))
