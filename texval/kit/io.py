"""Atomic writes, one of each: a temporary file in the target's directory, flushed and synced, then renamed.

Every file texval writes goes through :func:`atomic_write` (or a writer
here built on it), so a reader never sees a partial file and a killed run
leaves at most a stray ``.NAME.PID.tmp``.

Failures
    A write the system refuses (a full disk, a quota, a file-size limit, a
    read-only file system) raises :class:`~texval.errors.OutputError` naming
    the file and the system's words for the cause (``No space left on
    device``), and leaves no temporary file. A library that writes files
    itself and reports no cause (OpenImageIO's message is empty on a full
    disk) is asked through :func:`write_failure`.

Strict JSON
    Every JSON document texval writes or prints is made by :func:`json_text`
    (``allow_nan=False``): NaN and infinities are not JSON, and strict
    parsers (JavaScript's ``JSON.parse``, jq) reject them. A value that
    cannot be computed is ``None`` beside a ``<key>_reason`` string, set
    where the value is made. A non-finite float that reaches the writer is a
    bug at its source: it raises :class:`~texval.errors.NonFiniteJSON`
    naming the document and the key path (``reflectors[0].parallax_error_deg_mean``)
    and is never turned into ``null`` here, which would lose the reason.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path

from texval.errors import NonFiniteJSON, OutputError


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")


def output_error(path, exc: OSError) -> OutputError:
    """``exc``, a failed write of ``path``, as an :class:`~texval.errors.OutputError` (the system's words for the cause)."""
    if isinstance(exc, OutputError):
        return exc
    reason = exc.strerror or str(exc) or type(exc).__name__
    return OutputError(path, reason, exc.errno)


def atomic_write(path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically: a temporary file in the same directory, synced, then :func:`os.replace`.

    Raises
    ------
    OutputError
        The system refused the write; no temporary file is left.
    """
    path = Path(path)
    tmp = _tmp(path)
    try:
        with open(tmp, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise output_error(path, exc) from None
        raise
    return path


def atomic_writer(path, write) -> Path:
    """Atomically write ``path`` with ``write(tmp_path)`` (for libraries that write files themselves); synced, then renamed.

    Raises
    ------
    OutputError
        ``write`` or the system raised an :class:`OSError`; no temporary file is left.
    """
    path = Path(path)
    tmp = _tmp(path)
    try:
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise output_error(path, exc) from None
        raise
    return path


#: How many bytes :func:`write_failure` tries to append at most.
PROBE_LIMIT = 64 << 20


def write_failure(path, nbytes: int) -> OSError | None:
    """Why writing ``path`` failed, when the library that wrote it did not say: append ``nbytes`` to it and sync.

    A library that writes files itself may report a failed write without
    its cause (OpenImageIO's message is empty on a full disk). Appending
    what it would have written (at most :data:`PROBE_LIMIT` bytes), in
    1 MiB blocks, then syncing, meets the same limit, and Python's
    :class:`OSError` carries the system's error number and words
    (``ENOSPC``, ``EFBIG``, ``EDQUOT``, ``EROFS``, ``EACCES``). The caller
    deletes ``path`` afterwards (it is a temporary file).

    Returns
    -------
    OSError or None
        The error the system gave, or None when the bytes could be written
        (the failure was not the file system's).
    """
    left = max(1, min(int(nbytes), PROBE_LIMIT))
    block = bytes(min(left, 1 << 20))
    try:
        with open(path, "ab") as fh:
            while left > 0:
                n = min(left, len(block))
                fh.write(block[:n])
                left -= n
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        return exc
    return None


def _key(path: str, k) -> str:
    return f"{path}.{k}" if path else str(k)


def non_finite(obj, path: str = "") -> tuple[str, float] | None:
    """The key path and value of the first NaN or infinity in ``obj`` (dicts, lists, tuples, floats), or None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (path, obj)
    if isinstance(obj, dict):
        for k, v in obj.items():
            found = non_finite(v, _key(path, k))
            if found:
                return found
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            found = non_finite(v, f"{path}[{i}]")
            if found:
                return found
    return None


def json_text(obj, *, where: str = "JSON", indent: int | None = None, sort_keys: bool = False) -> str:
    """``obj`` as strict JSON text (``allow_nan=False``; no trailing newline).

    Parameters
    ----------
    obj : JSON-able
    where : str
        The document, as the error names it (a file name, ``standard output``).
    indent : int, optional
    sort_keys : bool

    Raises
    ------
    NonFiniteJSON
        ``obj`` holds a NaN or an infinity; the message names ``where`` and the key path.
    """
    try:
        return json.dumps(obj, indent=indent, sort_keys=sort_keys, allow_nan=False)
    except ValueError:
        found = non_finite(obj)
        if found is None:
            raise
        raise NonFiniteJSON(where, *found) from None


def write_json(path, obj, *, indent: int | None = 2, mkdir: bool = False, where: str | None = None) -> Path:
    """``obj`` as strict JSON (:func:`json_text`; indented, newline-terminated), atomically.

    ``where`` names the document in a :class:`~texval.errors.NonFiniteJSON` (default: the file's name).
    """
    path = Path(path)
    text = json_text(obj, where=where or path.name, indent=indent)
    if mkdir:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise output_error(path, exc) from None
    return atomic_write(path, text + "\n")


def loads_strict(text: str):
    """Parse JSON text, refusing ``NaN``, ``Infinity`` and ``-Infinity`` (which Python's parser accepts and
    strict parsers do not): a :class:`ValueError` naming the constant."""
    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def read_json(path):
    """The JSON document in ``path``."""
    return json.loads(Path(path).read_text())


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def csv_text(columns, rows) -> str:
    """``rows`` (dicts) as CSV text with ``columns``; floats exactly (``repr``), None empty."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _cell(r.get(k)) for k in columns})
    return buf.getvalue()


def write_csv(path, columns, rows) -> Path:
    """Write ``rows`` (dicts) as CSV with ``columns``, atomically; floats exactly (``repr``)."""
    return atomic_write(path, csv_text(columns, rows))
