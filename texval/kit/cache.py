"""The cache root, checksummed cache entries and source fingerprints: one of each.

Where
    ``$TEXVAL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/texval``, else
    ``~/.cache/texval`` (:func:`cache_root`); each cache keeps a folder below
    it (``reference/``, ``radiance/``, ``lightmap/``, ``scenes/``).
Entries
    One ``.npz`` file (uncompressed, read with ``allow_pickle=False``, so
    that reading an entry can never run code): the arrays, plus a JSON
    header (the member ``__header__``) that carries the SHA-256 of the
    whole payload (:func:`payload_sha256`: the header's other fields and
    every array's name, dtype, shape and bytes), written by
    :func:`write_entry` to a temporary file in the same directory, synced
    and renamed into place (``os.replace`` is atomic), so concurrent runs
    sharing a cache never see a partial entry.
    On reading (:func:`read_entry`), a damaged entry (truncated, unreadable
    zip or JSON, missing array, checksum mismatch, other format) raises
    :class:`CorruptEntry`; :func:`cached_entry` then logs one warning line
    naming the entry, recomputes, and rewrites it, never uses it.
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
import struct
import zipfile
import zlib
from pathlib import Path

log = logging.getLogger("texval.cache")

#: The layout of an entry (``__header__`` with ``entry``, ``arrays`` and
#: ``sha256``); another value is a corrupt entry.
ENTRY_FORMAT = 2

#: What reading a damaged ``.npz`` can raise (numpy, zipfile, json); each
#: becomes :class:`CorruptEntry`. A flipped bit in a zip header can ask for
#: an unknown compression (NotImplementedError) or a password
#: (RuntimeError); a damaged ``.npy`` header fails numpy's literal parser
#: (SyntaxError) and a pickled member is refused (ValueError).
READ_ERRORS = (OSError, ValueError, KeyError, TypeError, EOFError, SyntaxError, NotImplementedError, RuntimeError,
               OverflowError, MemoryError, struct.error, zlib.error, zipfile.BadZipFile, json.JSONDecodeError)


def cache_root() -> Path:
    """The cache directory (see module docstring)."""
    if os.environ.get("TEXVAL_CACHE_DIR"):
        return Path(os.environ["TEXVAL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "texval"


class CorruptEntry(Exception):
    """A cache entry that cannot be trusted."""


def _canonical(header: dict) -> bytes:
    return json.dumps(header, sort_keys=True, separators=(",", ":")).encode()


def payload_sha256(header: dict, arrays: dict) -> str:
    """SHA-256 (hex) of an entry's payload: ``header`` (canonical JSON) and each array's name, dtype, shape and bytes.

    ``header`` is the entry's JSON header without its ``sha256`` field, as
    read back (JSON types: lists, string keys); the arrays are fed in name
    order, each framed by its name, dtype (with byte order) and shape, so
    that moving bytes between arrays or reshaping one changes the sum.
    """
    import numpy as np

    h = hashlib.sha256()
    body = _canonical(header)
    h.update(len(body).to_bytes(8, "little") + body)
    for name in sorted(arrays):
        shape = np.shape(arrays[name])  # before np.ascontiguousarray, which makes a 0-d array 1-d
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{shape}\0".encode())
        h.update(a.nbytes.to_bytes(8, "little"))
        h.update(a.reshape(-1).view(np.uint8))  # the bytes, without a copy
    return h.hexdigest()


def write_entry(path: Path, arrays: dict, header: dict) -> None:
    """Write one cache entry atomically: ``arrays`` plus a JSON ``header`` carrying the payload's SHA-256.

    Raises
    ------
    TypeError
        An array of Python objects (it could only be stored as a pickle),
        or a header that is not JSON.
    """
    import numpy as np

    from texval.kit.io import atomic_writer, json_text

    for k, v in arrays.items():
        if k.startswith("__") or np.asarray(v).dtype.hasobject:
            raise TypeError(f"cache entry {path}: array {k!r} cannot be stored without pickle")
    header = json.loads(json.dumps({**header, "entry": ENTRY_FORMAT, "arrays": sorted(arrays)}))
    header["sha256"] = payload_sha256(header, arrays)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, __header__=np.frombuffer(json_text(header, where=f"cache header of {path.name}").encode(), dtype=np.uint8), **arrays)

    atomic_writer(path, write)


def read_entry(path: Path, fmt: int) -> tuple[dict, dict]:
    """Read a cache entry written by :func:`write_entry`: ``(header, arrays)``, its checksum verified.

    The returned header has neither ``sha256``, ``entry`` nor ``arrays``.

    Raises
    ------
    CorruptEntry
        The file is truncated or unreadable, is not an entry (a pickle, an
        array of objects), its ``format`` is not ``fmt``, or its payload
        does not match its SHA-256.
    """
    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(bytes(z["__header__"]).decode())
            if not isinstance(header, dict) or header.get("entry") != ENTRY_FORMAT:
                raise CorruptEntry(f"{path}: not a cache entry of this texval")
            stored = header.pop("sha256")
            arrays = {k: z[k] for k in header["arrays"]}
    except CorruptEntry:
        raise
    except READ_ERRORS as exc:
        raise CorruptEntry(f"{path}: {type(exc).__name__}: {exc}") from exc
    if payload_sha256(header, arrays) != stored:
        raise CorruptEntry(f"{path}: checksum mismatch")
    if header.get("format") != fmt:
        raise CorruptEntry(f"{path}: cache format {header.get('format')}, expected {fmt}")
    for k in ("entry", "arrays"):
        header.pop(k)
    return header, arrays


def discard(path: Path) -> None:
    """Delete a damaged entry; where it cannot be (a read-only shared cache), the rewrite replaces it, or it stays ignored."""
    try:
        Path(path).unlink(missing_ok=True)
    except OSError as exc:
        log.debug("cache: cannot delete %s: %s", path, exc)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def cached_entry(path: Path, load, compute, save, what: str):
    """``(value, hit)``: ``load(path)`` when the entry is sound, else ``compute()`` saved with ``save(path, value)``.

    A corrupt entry (:class:`CorruptEntry`) is one warning line naming
    ``what`` and the entry; it is deleted, recomputed and rewritten, never
    used. An entry that cannot be written is one warning too; the value is
    returned all the same.
    """
    if path.exists():
        try:
            return load(path), True
        except CorruptEntry as exc:
            log.warning("%s cache: damaged entry ignored, recomputing and rewriting it (%s)", what, _one_line(exc))
            discard(path)
    value = compute()
    try:
        save(path, value)
    except OSError as exc:  # a full disk or a read-only shared cache: the run goes on without the entry
        log.warning("%s cache: entry not written (%s)", what, _one_line(exc))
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
