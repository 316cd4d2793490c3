"""On-disk cache of reference frames.

Where
    ``$TEXVAL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/texval`` , else
    ``~/.cache/texval``; entries live in ``reference/`` below it.
Key
    SHA-256 of: the scene's content (:func:`scene_digest`: every field of
    the scene model, which includes the bytes of the triangles and texture
    texels it was built from, plus the bytes of the scene file and of every
    mesh and texture file it names), the reference settings (lights,
    shaded, spp, origin), the texval, mitsuba and drjit versions, the
    variant, and a fingerprint of the code that computes references
    (:func:`code_fingerprint`), so that an edited reference never reuses
    entries of the old code. The radiance and light-map caches build their
    keys with :func:`reference_key` too.
Integrity
    An entry is one ``.npz`` file holding the arrays and a JSON header
    with the SHA-256 of the whole payload (:mod:`texval.kit.cache`, which
    also holds the cache root): written atomically, read without pickle,
    and a truncated or damaged entry is one warning naming it, then
    recomputed and rewritten, never used.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import logging
from pathlib import Path

import numpy as np

from texval import __version__
from texval.kit.cache import CorruptEntry, cache_root, cached_entry, read_entry, source_fingerprint, write_entry  # noqa: F401 (re-exported)
from texval.results import Frame, LightFrame
from texval.scenes.model import Scene, Texture

log = logging.getLogger(__name__)

CACHE_FORMAT = 3


#: The source files whose code produces cache entries, relative to the
#: ``texval`` package: the whole reference package (conversion, visibility,
#: shaded image, transparency, radiance, light maps, mirrors, this cache),
#: the conventions it reconciles, the noise estimator the radiance
#: reference is built with, the typed results it returns, and the scene
#: model it reads (with the area lights' tessellation and sampling), and the cache kit.
FINGERPRINT_SOURCES = ("reference/*.py", "conventions.py", "results.py", "scenes/model.py", "scenes/area.py", "kit/cache.py")


@functools.lru_cache(maxsize=None)
def code_fingerprint(root: str | None = None) -> str:
    """SHA-256 of the source files in :data:`FINGERPRINT_SOURCES` (computed once per process).

    Parameters
    ----------
    root : str, optional
        The directory of the ``texval`` package (default: this installation's);
        tests point it at a copy.

    Returns
    -------
    str
        Hex digest over each file's path (relative to ``root``) and bytes, in
        sorted order. Reading about 100 kB of source takes well under a
        millisecond and imports nothing (no Mitsuba).
    """
    base = Path(root) if root is not None else Path(__file__).resolve().parent.parent
    return source_fingerprint(base, FINGERPRINT_SOURCES)


def _feed(h, obj) -> None:
    if isinstance(obj, np.ndarray):
        h.update(str(obj.dtype).encode() + str(obj.shape).encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, Texture):
        h.update(str(obj.kind).encode())
        _feed(h, obj.data)
    elif isinstance(obj, (list, tuple)):
        h.update(b"[")
        for x in obj:
            _feed(h, x)
        h.update(b"]")
    elif isinstance(obj, dict):
        for k in sorted(obj):
            h.update(str(k).encode())
            _feed(h, obj[k])
    else:
        h.update(repr(obj).encode())


def _feed_model(h, obj) -> None:
    """Feed a scene-model value: every dataclass field by name, recursively."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(type(obj).__name__.encode() + b"{")
        for f in dataclasses.fields(obj):
            h.update(f.name.encode() + b"=")
            _feed_model(h, getattr(obj, f.name))
        h.update(b"}")
    elif isinstance(obj, Path):
        # a file's path is the place of its bytes (fed by scene_digest), not content
        h.update(b"<path>")
    elif isinstance(obj, (list, tuple)):
        h.update(b"[")
        for x in obj:
            _feed_model(h, x)
        h.update(b"]")
    elif isinstance(obj, dict):
        h.update(b"{")
        for k in sorted(obj):
            h.update(repr(k).encode() + b":")
            _feed_model(h, obj[k])
        h.update(b"}")
    elif obj is None or isinstance(obj, (np.ndarray, str, bytes, bool, int, float, np.generic)):
        h.update(type(obj).__name__.encode() + b":")
        _feed(h, obj)
    else:
        raise TypeError(f"scene_digest: no rule for a {type(obj).__name__} in the scene model")


def scene_digest(scene: Scene) -> str:
    """SHA-256 of the scene's content and of the files it was read from.

    Every field of every dataclass of the model (:class:`Scene`, its
    camera, lights, materials, textures, objects and meshes) is fed by
    name, recursively through :func:`dataclasses.fields`, so a field added
    to the model is covered without a change here. Paths (the scene file,
    mesh and texture files) are covered by their bytes: two copies of one
    file at different places give the same digest. A value of a type with
    no rule is an error, never silently skipped.
    """
    h = hashlib.sha256()
    _feed_model(h, scene)
    for f in scene.files():
        if f is not None and Path(f).exists():
            h.update(Path(f).read_bytes())
    return h.hexdigest()


def reference_key(scene: Scene, settings: dict) -> str:
    """Cache key of a reference frame of ``scene`` with ``settings``."""
    from texval.reference.variants import expected_versions

    h = hashlib.sha256()
    h.update(scene_digest(scene).encode())
    _feed(h, settings)
    _feed(h, {"texval": __version__, "cache_format": CACHE_FORMAT, "code": code_fingerprint(), **expected_versions()})
    return h.hexdigest()


def _arrays(frame: Frame) -> dict:
    a = {"position": frame.position, "normal": frame.normal, "object_id": frame.object_id}
    if frame.shaded is not None:
        a["shaded"] = frame.shaded
    for lf in frame.lights:
        a[f"L{lf.index}_visibility"] = lf.visibility
        a[f"L{lf.index}_receivers"] = lf.receivers
        a[f"L{lf.index}_depth"] = lf.depth
        for k, v in (lf.extra or {}).items():
            if isinstance(v, np.ndarray):
                a[f"L{lf.index}_extra_{k}"] = v
    return a


def save_frame(path: Path, frame: Frame) -> None:
    """Write a reference frame atomically (see module docstring)."""
    header = {
        "format": CACHE_FORMAT,
        "backend": frame.backend,
        "lights": [
            {
                "index": lf.index,
                "type": lf.type,
                "extra": sorted(k for k, v in (lf.extra or {}).items() if isinstance(v, np.ndarray)),
                "scalars": {k: v for k, v in (lf.extra or {}).items() if isinstance(v, (bool, int, float, str))},
            }
            for lf in frame.lights
        ],
        "timing_ms": frame.timing_ms,
        "meta": frame.meta,
    }
    write_entry(path, _arrays(frame), header)


def load_frame(path: Path) -> Frame:
    """Read a cached frame, verifying the entry's checksum.

    Raises
    ------
    CorruptEntry
        The file is truncated, unreadable, does not match its checksum, or
        its header does not describe a frame.
    """
    header, arrays = read_entry(path, CACHE_FORMAT)
    try:
        return _frame(path, header, arrays)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CorruptEntry(f"{path}: {type(exc).__name__}: {exc}") from exc


def _frame(path: Path, header: dict, arrays: dict) -> Frame:
    lights = tuple(
        LightFrame(
            index=l["index"],
            type=l["type"],
            visibility=arrays[f"L{l['index']}_visibility"],
            receivers=arrays[f"L{l['index']}_receivers"],
            depth=arrays[f"L{l['index']}_depth"],
            extra={**{k: arrays[f"L{l['index']}_extra_{k}"] for k in l.get("extra", [])}, **l.get("scalars", {})},
        )
        for l in header["lights"]
    )
    return Frame(
        backend=header["backend"],
        position=arrays["position"],
        normal=arrays["normal"],
        object_id=arrays["object_id"],
        shaded=arrays.get("shaded"),
        lights=lights,
        timing_ms=header["timing_ms"],
        meta={**header["meta"], "cache": str(path)},
    )


def cached_reference(scene: Scene, *, lights=None, shaded: bool = True, spp: int = 1, use_cache: bool = True,
                     reference_samples: int | None = None, seed: int = 0, supersample: int | None = None,
                     depth_complexity: bool = False):
    """The reference frame of ``scene``, from the cache when possible.

    ``reference_samples`` and ``seed`` go to
    :func:`texval.reference.render.render_reference` (area lights) and into
    the key; so do ``supersample`` (None or 0: no V*_ss) and
    ``depth_complexity`` (the caster counts along each shadow ray).

    Returns
    -------
    frame : Frame
    hit : bool
        Whether it came from the cache.
    """
    from texval.reference.render import render_reference

    if lights is None:
        lights = [i for i, lt in enumerate(scene.lights) if lt.casts_shadows]
    k = 0 if supersample is None else int(supersample)
    settings = {"lights": list(lights), "shaded": shaded, "spp": spp, "origin": "camera",
                "reference_samples": reference_samples, "seed": int(seed), "supersample": k}
    if depth_complexity:  # only when asked, so that existing entries keep their keys
        settings["depth_complexity"] = True

    def compute():
        return render_reference(scene, lights=lights, shaded=shaded, spp=spp, reference_samples=reference_samples, seed=seed,
                                supersample=k, depth_complexity=bool(depth_complexity))

    if not use_cache:
        return compute(), False
    path = cache_root() / "reference" / f"{reference_key(scene, settings)}.npz"
    return cached_entry(path, load_frame, compute, save_frame, "reference")
