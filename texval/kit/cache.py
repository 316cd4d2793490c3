"""The cache root, digested cache entries and source fingerprints: one of each.

Where
    ``$TEXVAL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/texval``, else
    ``~/.cache/texval`` (:func:`cache_root`); each cache keeps a folder below
    it (``reference/``, ``radiance/``, ``lightmap/``, ``scenes/``).
Entries
    One ``.npz`` file holding the arrays and a JSON header with the BLAKE2b
    digest of every array (:func:`write_entry`), written to a temporary file
    in the same directory, synced and renamed into place (``os.replace`` is
    atomic), so concurrent runs sharing a cache never see a partial entry.
    On reading (:func:`read_entry`), a truncated or corrupt entry
    (unreadable zip, missing array, digest mismatch, other format) raises
    :class:`CorruptEntry`; :func:`cached_entry` then logs it, deletes it and
    recomputes, never uses it.
Fingerprints
    :func:`source_fingerprint` hashes source files by their path relative to
    a base directory and their bytes, so that a cache or a resumed run never
    reuses what other code computed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import zipfile
from pathlib import Path

log = logging.getLogger("texval.cache")


def cache_root() -> Path:
    """The cache directory (see module docstring)."""
    if os.environ.get("TEXVAL_CACHE_DIR"):
        return Path(os.environ["TEXVAL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "texval"


class CorruptEntry(Exception):
    """A cache entry that cannot be trusted."""


def array_digest(arr) -> str:
    """BLAKE2b (16 bytes, hex) of an array's bytes."""
    import numpy as np

    return hashlib.blake2b(np.ascontiguousarray(arr).tobytes(), digest_size=16).hexdigest()


def write_entry(path: Path, arrays: dict, header: dict) -> None:
    """Write one cache entry atomically: ``arrays`` plus a JSON ``header`` with each array's digest."""
    import numpy as np

    from texval.kit.io import atomic_writer, json_text

    header = {**header, "digests": {k: array_digest(v) for k, v in arrays.items()}}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, __header__=np.frombuffer(json_text(header, where=f"cache header of {path.name}").encode(), dtype=np.uint8), **arrays)

    atomic_writer(path, write)


def read_entry(path: Path, fmt: int) -> tuple[dict, dict]:
    """Read a cache entry written by :func:`write_entry`: ``(header, arrays)``.

    Raises
    ------
    CorruptEntry
        The file is truncated or unreadable, its ``format`` is not ``fmt``,
        or an array does not match its digest.
    """
    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(bytes(z["__header__"]).decode())
            arrays = {k: z[k] for k in header["digests"]}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise CorruptEntry(f"{path}: {exc}") from exc
    if header.get("format") != fmt:
        raise CorruptEntry(f"{path}: cache format {header.get('format')}")
    for k, d in header["digests"].items():
        if array_digest(arrays[k]) != d:
            raise CorruptEntry(f"{path}: digest mismatch in {k}")
    return header, arrays


def cached_entry(path: Path, load, compute, save, what: str):
    """``(value, hit)``: ``load(path)`` when the entry is sound, else ``compute()`` saved with ``save(path, value)``.

    A corrupt entry (:class:`CorruptEntry`) is logged as ``what``, deleted
    and recomputed, never used.
    """
    if path.exists():
        try:
            return load(path), True
        except CorruptEntry as exc:
            log.warning("%s cache: %s; recomputing", what, exc)
            path.unlink(missing_ok=True)
    value = compute()
    save(path, value)
    return value, False


def source_fingerprint(base, patterns, *, exclude=()) -> str:
    """SHA-256 over the path (relative to ``base``) and bytes of every file matching ``patterns``, sorted.

    Parameters
    ----------
    base : path-like
        The directory the patterns are relative to (the ``texval`` package).
    patterns : iterable of str
        Glob patterns (``reference/*.py``, ``**/*.glsl``).
    exclude : iterable of str
        Relative paths left out; files under ``__pycache__`` always are.
    """
    base = Path(base)
    skip = set(exclude)
    files = sorted({p for pat in patterns for p in base.glob(pat) if p.is_file() and "__pycache__" not in p.parts})
    h = hashlib.sha256()
    for p in files:
        rel = p.relative_to(base).as_posix()
        if rel in skip:
            continue
        h.update(rel.encode() + b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()
