"""A cache of loaded scene models (see :func:`texval.scenes.load_scene_file`).

Key
    The SHA-256 of the scene file's path and bytes, of the loader's and
    model's source (for glTF files also the glTF reader's and
    :mod:`texval.conventions`' source, which holds the unit conversions) and
    of the load options (glTF: ``camera`` and ``view_resolution``).
Entry
    ``<cache root>/scenes/<key>.npz``, a checksummed entry of
    :mod:`texval.kit.cache` (read with ``allow_pickle=False``: no pickle,
    so a shared cache directory cannot run code in the reader). The frozen
    model is stored by :func:`encode_model`: every numpy array (and numpy
    scalar) as an array of the ``.npz`` (one member per dtype,
    :func:`pack_arrays`), everything else as tagged JSON in
    the entry's header, walked reflectively through
    :func:`dataclasses.fields` and checked against each field's type hint on
    writing and on reading, so a field added to the model is stored without
    a change here. The header also lists the SHA-256 of every file the
    scene depends on (meshes, external glTF buffers and images, textures),
    checked before use, and the warnings the load gave, logged again on a
    hit.
Not cached
    A TOML scene of primitives only with more than
    :data:`PRIMITIVE_TRIANGLES_CACHED` triangles (:func:`worth_caching`):
    loading it again is cheaper than writing its entry.
Damage
    An entry that fails its checksum or does not decode to a scene is one
    warning naming the entry; the scene is loaded again and the entry
    rewritten. An entry whose files changed is stale: loaded again quietly.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import logging
import math
import numbers
import os
import types
import typing
from pathlib import Path

log = logging.getLogger(__name__)
#: The version of the scene entries (their header's ``format``).
SCENE_FORMAT = 2


def _enabled() -> bool:
    return os.environ.get("TEXVAL_SCENE_CACHE", "1") != "0"


def _root() -> Path:
    from texval.kit.cache import cache_root

    return cache_root() / "scenes"


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _key(path, options=None) -> str:
    h = hashlib.sha256()
    h.update(f"format {SCENE_FORMAT}".encode())
    h.update(str(Path(path).resolve()).encode())
    h.update(Path(path).read_bytes())
    from texval.kit.cache import source_fingerprint

    package = Path(__file__).resolve().parents[1]
    sources = ["scenes/loader.py", "scenes/toml_reader.py", "scenes/primitives.py", "scenes/model.py",
               "scenes/scene_cache.py", "kit/cache.py"]
    if options is not None:  # a glTF file
        sources += ["scenes/gltf/*.py", "conventions.py"]
        h.update(repr(sorted(options.items())).encode())
    h.update(source_fingerprint(package, sources).encode())
    return h.hexdigest()


def entry_path(path, options=None) -> Path:
    """The cache entry of the scene file ``path`` loaded with ``options`` (it may not exist)."""
    return _root() / f"{_key(path, options)}.npz"


# -- the model as arrays and JSON -----------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def model_classes() -> dict:
    """The dataclasses of :mod:`texval.scenes.model` by name: the only classes an entry can name."""
    from texval.scenes import model

    return {c.__name__: c for c in vars(model).values()
            if isinstance(c, type) and dataclasses.is_dataclass(c) and c.__module__ == model.__name__}


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def conforms(value, hint) -> bool:
    """Whether ``value`` is of the type ``hint`` (classes, ``X | None``, ``Union``, ``tuple[...]``, ``dict[...]``, ``list[...]``).

    ``float`` takes integers too (PEP 484's numeric tower), never bools; a
    hint of another kind (``Any``, a ``TypeVar``) takes every value.
    """
    import numpy as np

    if hint is typing.Any:
        return True
    if hint is None or hint is type(None):
        return value is None
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union or origin is types.UnionType:
        return any(conforms(value, a) for a in args)
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(conforms(v, args[0]) for v in value)
        return len(args) == len(value) and all(conforms(v, a) for v, a in zip(value, args))
    if origin in (list, dict):
        if not isinstance(value, origin):
            return False
        if origin is list:
            return not args or all(conforms(v, args[0]) for v in value)
        return not args or all(conforms(k, args[0]) and conforms(v, args[1]) for k, v in value.items())
    if hint is float:
        return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))
    if hint is int:
        return isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, (bool, np.bool_))
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True


def encode_model(obj) -> tuple[object, dict]:
    """``(tree, arrays)``: a model value as JSON-ready tagged data plus the numpy arrays it holds.

    Rules, by the value's type: ``None``, bools, ints, strings and finite
    floats are themselves; a non-finite float is ``{"$float": "inf"}``; a
    numpy array or scalar is ``{"$array": name}`` / ``{"$scalar": name}``
    with the data in ``arrays[name]``; a :class:`~pathlib.Path` is
    ``{"$path": str}``; a list is a JSON list, a tuple ``{"$tuple": [...]}``,
    a dict ``{"$dict": [[key, value], ...]}`` (key types and order kept);
    a dataclass of :mod:`texval.scenes.model` is ``{"$model": class name,
    "fields": {name: value}}`` over :func:`dataclasses.fields` (``init=False``
    ones too), each field checked against its type hint.

    Raises
    ------
    TypeError
        A value with no rule, an array of objects, or a field that does not
        match its type hint.
    """
    arrays: dict = {}
    return _encode(obj, arrays, "scene"), arrays


def _encode(v, arrays: dict, where: str):
    import numpy as np

    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (np.ndarray, np.generic)):
        a = np.asarray(v)
        if a.dtype.hasobject:
            raise TypeError(f"{where}: an array of Python objects cannot be cached")
        name = f"a{len(arrays)}"
        arrays[name] = a
        return {"$array" if isinstance(v, np.ndarray) else "$scalar": name}
    if isinstance(v, int):
        return int(v) if type(v) is int else _refuse(v, where)
    if isinstance(v, float):
        if type(v) is not float:
            _refuse(v, where)
        return v if math.isfinite(v) else {"$float": repr(v)}
    if isinstance(v, Path):
        return {"$path": str(v)}
    if isinstance(v, list):
        return [_encode(x, arrays, f"{where}[{i}]") for i, x in enumerate(v)]
    if isinstance(v, tuple) and type(v) is tuple:
        return {"$tuple": [_encode(x, arrays, f"{where}[{i}]") for i, x in enumerate(v)]}
    if isinstance(v, dict) and type(v) is dict:
        return {"$dict": [[_encode(k, arrays, f"{where} key"), _encode(x, arrays, f"{where}[{k!r}]")] for k, x in v.items()]}
    cls = type(v)
    if dataclasses.is_dataclass(v) and model_classes().get(cls.__name__) is cls:
        hints = _hints(cls)
        out = {}
        for f in dataclasses.fields(cls):
            x = getattr(v, f.name)
            if not conforms(x, hints.get(f.name, typing.Any)):
                raise TypeError(f"{where}.{f.name}: a {type(x).__name__} does not match its type hint {hints.get(f.name)}")
            out[f.name] = _encode(x, arrays, f"{where}.{f.name}")
        return {"$model": cls.__name__, "fields": out}
    return _refuse(v, where)


def _refuse(v, where):
    raise TypeError(f"{where}: no cache rule for a {type(v).__module__}.{type(v).__qualname__}")


def decode_model(tree, arrays: dict):
    """The model value of :func:`encode_model`'s ``(tree, arrays)``; arrays come back read-only.

    Dataclasses are rebuilt field by field without calling ``__init__`` or
    ``__post_init__`` (which would normalise vectors again and change their
    last bits), so the value equals the one encoded, bit for bit.

    Raises
    ------
    ValueError
        A tag, class, field set or array the entry does not hold, or a field
        that does not match its type hint.
    """
    return _decode(tree, arrays, "scene")


_TAGS = {"$float", "$array", "$scalar", "$path", "$tuple", "$dict"}


def _decode(t, arrays: dict, where: str):
    if t is None or isinstance(t, (bool, int, float, str)):
        return t
    if isinstance(t, list):
        return [_decode(x, arrays, f"{where}[{i}]") for i, x in enumerate(t)]
    if not isinstance(t, dict):
        raise ValueError(f"{where}: unexpected {type(t).__name__}")
    if set(t) == {"$model", "fields"}:
        cls = model_classes().get(t["$model"])
        fields = t["fields"]
        if cls is None or not isinstance(fields, dict):
            raise ValueError(f"{where}: no model class {t['$model']!r}")
        names = [f.name for f in dataclasses.fields(cls)]
        if sorted(fields) != sorted(names):
            raise ValueError(f"{where}: fields {sorted(fields)} are not those of {cls.__name__}")
        hints = _hints(cls)
        obj = object.__new__(cls)
        for name in names:
            x = _decode(fields[name], arrays, f"{where}.{name}")
            if not conforms(x, hints.get(name, typing.Any)):
                raise ValueError(f"{where}.{name}: a {type(x).__name__} does not match its type hint {hints.get(name)}")
            object.__setattr__(obj, name, x)
        return obj
    if len(t) != 1 or next(iter(t)) not in _TAGS:
        raise ValueError(f"{where}: unknown tag {sorted(t)}")
    (tag, x), = t.items()
    if tag == "$float":
        if x not in ("inf", "-inf", "nan"):
            raise ValueError(f"{where}: bad float {x!r}")
        return float(x)
    if tag in ("$array", "$scalar"):
        a = arrays[x]
        if tag == "$scalar":
            if a.ndim != 0:
                raise ValueError(f"{where}: scalar {x} has shape {a.shape}")
            return a[()]
        a.setflags(write=False)
        return a
    if tag == "$path":
        return Path(x)
    if not isinstance(x, list):
        raise ValueError(f"{where}: {tag} of a {type(x).__name__}")
    if tag == "$tuple":
        return tuple(_decode(y, arrays, f"{where}[{i}]") for i, y in enumerate(x))
    out = {}
    for pair in x:
        if not isinstance(pair, list) or len(pair) != 2:
            raise ValueError(f"{where}: bad dict item")
        out[_decode(pair[0], arrays, f"{where} key")] = _decode(pair[1], arrays, f"{where} value")
    return out


def pack_arrays(arrays: dict) -> tuple[dict, dict]:
    """``(packed, packing)``: the arrays of one dtype raveled into one array ``p<i>`` each, and where each array is.

    A scene holds tens of small arrays; reading one ``.npz`` member costs
    about half a millisecond, so the entry holds one member per dtype.
    ``packing[name]`` is ``[member, offset, shape]`` (offset in elements).
    """
    import numpy as np

    groups: dict = {}
    packing = {}
    for name, a in arrays.items():
        a = np.asarray(a)  # (np.ascontiguousarray would make a 0-d array 1-d)
        member, parts, size = groups.setdefault(a.dtype.str, (f"p{len(groups)}", [], [0]))
        packing[name] = [member, size[0], list(a.shape)]
        parts.append(np.ascontiguousarray(a).reshape(-1))
        size[0] += a.size
    return {member: np.concatenate(parts) for member, parts, _ in groups.values()}, packing


def unpack_arrays(packed: dict, packing: dict) -> dict:
    """The arrays of :func:`pack_arrays` again (views of the packed members).

    Raises
    ------
    ValueError
        A member, offset or shape that the packed arrays do not hold.
    """
    import numpy as np

    out = {}
    for name, (member, offset, shape) in packing.items():
        flat = packed[member]
        n = int(np.prod(shape, dtype=np.int64))
        if flat.ndim != 1 or not (0 <= offset and offset + n <= flat.size):
            raise ValueError(f"array {name}: {n} elements at {offset} of a {flat.shape} member {member}")
        out[name] = flat[offset : offset + n].reshape(tuple(shape))
    return out


# -- get and put ------------------------------------------------------------------------------------------------------
def get(path, options=None):
    """The cached Scene for ``path`` loaded with ``options`` (glTF: a dict), or None.

    A damaged entry is one warning (``texval.cache``) naming it, then
    deleted (the caller loads the scene and :func:`put` rewrites it). The
    warnings the load gave are logged again (as warnings of
    ``texval.scenes.gltf.read``)."""
    if not _enabled():
        return None
    from texval.kit.cache import CorruptEntry, discard, read_entry
    from texval.scenes.model import Scene

    try:
        entry = entry_path(path, options)
        if not entry.exists():
            return None
    except OSError as exc:
        log.debug("scene cache: no key for %s: %s", path, exc)
        return None
    try:
        header, packed = read_entry(entry, SCENE_FORMAT)
        try:
            scene = decode_model(header["scene"], unpack_arrays(packed, header["packing"]))
            files = {str(f): str(d) for f, d in header["files"].items()}
            warnings = [str(w) for w in header["warnings"]]
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise CorruptEntry(f"{entry}: {type(exc).__name__}: {exc}") from exc
        if not isinstance(scene, Scene):
            raise CorruptEntry(f"{entry}: holds a {type(scene).__name__}, not a Scene")
    except CorruptEntry as exc:
        logging.getLogger("texval.cache").warning("scene cache: damaged entry ignored, reloading %s and rewriting it (%s)",
                                                  path, " ".join(str(exc).split()))
        discard(entry)
        return None
    try:
        for f, digest in files.items():
            if not Path(f).exists() or _sha(f) != digest:
                log.debug("scene cache: %s changed since %s was cached", f, path)
                return None
    except OSError as exc:
        log.debug("scene cache: %s: %s", path, exc)
        return None
    for w in warnings:
        logging.getLogger("texval.scenes.gltf.read").warning("%s", w)
    return scene


#: A TOML scene of primitives only (no mesh file, no texture) with more triangles than this is not cached.
PRIMITIVE_TRIANGLES_CACHED = 1_000_000


def worth_caching(scene, options=None) -> bool:
    """Whether :func:`put` stores ``scene``: not a TOML scene of more than
    :data:`PRIMITIVE_TRIANGLES_CACHED` triangles that reads no file besides
    itself. Such a scene is triangulated in numpy, without trimesh or image
    decoding, and its entry costs more to write than the load it saves: 32
    spheres of subdivision 7 (10.5 M triangles) took 1.4 s of CPU to load,
    1.5 s of CPU and 361 MB of disk writes (12 s of wall time on a busy
    machine) to store, and 0.4 s to read back."""
    if options is not None or any(f is not None and f != scene.source for f in scene.files()):
        return True
    return sum(len(o.mesh.faces) for o in scene.objects) <= PRIMITIVE_TRIANGLES_CACHED


def put(path, scene, options=None, warnings=()) -> None:
    """Store ``scene`` (and its load's ``warnings``) for ``path`` and ``options``
    (failures to write only skip the cache; :func:`worth_caching` decides)."""
    if not _enabled():
        return
    if not worth_caching(scene, options):
        log.debug("scene cache: %s not stored (primitives only, loading it again is cheaper)", path)
        return
    from texval.kit.cache import write_entry

    try:
        files = {str(Path(f).resolve()): _sha(f) for f in scene.files() if f is not None}
        tree, arrays = encode_model(scene)
        packed, packing = pack_arrays(arrays)
        header = {"format": SCENE_FORMAT, "scene": tree, "packing": packing, "files": files,
                  "warnings": [str(w) for w in warnings]}
        write_entry(entry_path(path, options), packed, header)
    except TypeError as exc:
        log.debug("scene cache: %s cannot be cached: %s", path, exc)
    except OSError as exc:
        log.debug("scene cache: not written for %s: %s", path, exc)
