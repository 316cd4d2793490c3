"""Output directories: checked before anything renders, and a manifest of what texval wrote there.

Checks
    :func:`check_out_dir` and :func:`prepare_out_dir` (``compare --out``,
    ``sweep --out``),
    :func:`check_out_file` (``bench --out``) and :func:`check_in_dir`
    (``report DIR``) run before any rendering. An unusable path (an existing
    file where a directory is expected, a path whose parent is a file, a
    directory that cannot be created or written) raises
    :class:`~texval.errors.OptionError` naming the option, which the command
    line prints as one ``texval: error: option --out: ...`` line with exit
    code 2.

Manifest
    ``DIR/.texval-manifest.json`` lists, relative to DIR, every file texval
    wrote there, with the SHA-256 of the bytes it wrote (``null`` while a
    file is being written: the name is recorded *before* the file is
    written, so a kill at any moment leaves nothing of texval's unlisted).
    :meth:`Manifest.prune` removes texval's earlier outputs that are not
    part of the current run, and only those: a file that is not listed, or
    whose content changed since texval wrote it, is never deleted. The
    manifest is itself written atomically (temporary file, then
    :func:`os.replace`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from pathlib import Path, PurePosixPath

from texval.errors import OptionError, TexvalError

log = logging.getLogger(__name__)

MANIFEST_NAME = ".texval-manifest.json"
MANIFEST_FORMAT = 1
#: Prefix of the temporary directory ``compare`` writes its outputs into before moving them into place.
STAGING_PREFIX = ".texval-staging-"


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _writable_dir(path: Path, option: str, target: Path) -> None:
    if not os.access(path, os.W_OK | os.X_OK):
        what = f"{target} is not writable" if path == target else f"cannot create {target}: {path} is not writable"
        raise OptionError(option, what)


def check_out_dir(path, option: str = "--out") -> Path:
    """Check, without creating anything, that ``path`` can be used as an output directory.

    Parameters
    ----------
    path : path-like
    option : str
        The option named in the error (``--out``).

    Returns
    -------
    Path

    Raises
    ------
    OptionError
        ``path`` exists and is not a directory, one of its parents is a
        file, or the directory (or the nearest existing parent, in which it
        would be created) is not writable.
    """
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise OptionError(option, f"{p} exists and is not a directory")
        _writable_dir(p, option, p)
        return p
    anc = p.absolute().parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise OptionError(option, f"cannot create {p}: {anc} is not a directory")
    _writable_dir(anc, option, p)
    return p


def prepare_out_dir(path, option: str = "--out") -> Path:
    """:func:`check_out_dir`, then create the directory (a failure to create it is an :class:`OptionError` too)."""
    p = check_out_dir(path, option)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OptionError(option, f"cannot create {p}: {_reason(exc)}") from None
    return p


def check_out_file(path, option: str = "--out") -> Path:
    """Check that the file ``path`` can be written (atomically, in its directory), creating nothing.

    Raises
    ------
    OptionError
        ``path`` is a directory, or its directory is unusable (see :func:`prepare_out_dir`).
    """
    p = Path(path)
    if p.is_dir():
        raise OptionError(option, f"{p} is a directory; a file name is expected")
    parent = p.absolute().parent
    if parent.exists() and not parent.is_dir():
        raise OptionError(option, f"cannot write {p}: {parent} is not a directory")
    check_out_dir(parent, option)
    return p


def check_in_dir(path, what: str = "DIR") -> Path:
    """Check that ``path`` is an existing, writable directory (``texval report DIR``).

    Raises
    ------
    TexvalError
        Naming the path: missing, not a directory, or not writable.
    """
    p = Path(path)
    if not p.exists():
        raise TexvalError(f"{what} {p}: no such directory")
    if not p.is_dir():
        raise TexvalError(f"{what} {p}: not a directory")
    if not os.access(p, os.W_OK | os.X_OK):
        raise TexvalError(f"{what} {p}: not writable")
    return p


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _safe_rel(rel: str) -> str | None:
    """``rel`` as a normalised relative POSIX path inside the directory, or None if it points outside."""
    if not isinstance(rel, str) or not rel:
        return None
    p = PurePosixPath(rel)
    if p.is_absolute() or ".." in p.parts or p.name == MANIFEST_NAME:
        return None
    return str(p)


class Manifest:
    """The files texval wrote in one output directory (see module docstring).

    Parameters
    ----------
    out : path-like
        The output directory (it must exist).
    """

    def __init__(self, out):
        self.out = Path(out)
        self.path = self.out / MANIFEST_NAME
        self.files: dict[str, str | None] = {}
        if self.path.exists():
            try:
                doc = json.loads(self.path.read_text())
                items = doc["files"].items()
            except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
                log.warning("%s: unreadable (%s); texval deletes none of the earlier files", self.path, exc)
                items = ()
            for rel, digest in items:
                r = _safe_rel(rel)
                if r is not None and (digest is None or isinstance(digest, str)):
                    self.files[r] = digest

    def rel(self, path) -> str:
        """``path`` as stored in the manifest: a relative path is taken relative to the directory already."""
        p = Path(path)
        if p.is_absolute():
            p = p.relative_to(self.out.absolute())
        r = _safe_rel(p.as_posix())
        if r is None:
            raise ValueError(f"{path} is not inside {self.out}")
        return r

    def intend(self, paths) -> None:
        """Record that texval is about to write ``paths`` (before writing them)."""
        changed = False
        for p in paths:
            r = self.rel(p)
            if r not in self.files or self.files[r] is not None:
                self.files[r] = None
                changed = True
        if changed:
            self.write()

    def record(self, paths) -> None:
        """Record the content of ``paths`` as texval wrote it (after writing them)."""
        for p in paths:
            r = self.rel(p)
            f = self.out / r
            self.files[r] = _sha256(f) if f.is_file() else None
        self.write()

    def _ours(self, rel: str) -> bool:
        f = self.out / rel
        digest = self.files.get(rel)
        if f.is_dir() and not f.is_symlink():
            return PurePosixPath(rel).name.startswith(STAGING_PREFIX)
        if not f.is_file():
            return False
        return digest is None or _sha256(f) == digest

    def prune(self, keep) -> list[str]:
        """Delete the listed files not in ``keep`` (texval's earlier outputs); returns what was removed.

        A listed file whose content differs from what texval wrote is left
        alone (someone else wrote it since) and dropped from the list.
        """
        keep = {self.rel(p) for p in keep}
        removed = []
        for rel in sorted(set(self.files) - keep):
            f = self.out / rel
            if self._ours(rel):
                if f.is_dir():
                    shutil.rmtree(f)
                else:
                    f.unlink()
                removed.append(rel)
                parent = f.parent
                while parent != self.out and parent.is_dir() and not any(parent.iterdir()):
                    parent.rmdir()
                    parent = parent.parent
            elif f.exists():
                log.info("%s: changed since texval wrote it; left in place", f)
            del self.files[rel]
        self.write()
        return removed

    def write(self) -> None:
        """Write the manifest atomically (strict JSON); :class:`~texval.errors.OutputError` when it cannot be."""
        from texval.kit.io import write_json

        doc = {"format": MANIFEST_FORMAT, "note": "files texval wrote here (name -> SHA-256); texval removes only these",
               "files": dict(sorted(self.files.items()))}
        write_json(self.path, doc, indent=1)


def replace_outputs(out: Path, write) -> list[str]:
    """Make ``out`` hold exactly the files ``write(directory)`` writes, and remove texval's earlier outputs.

    ``write`` writes this run's files into a fresh staging directory inside
    ``out``; they are recorded in the directory's manifest
    (:class:`Manifest`), moved into place (one :func:`os.replace` each), and
    then every file an earlier texval run wrote here that this run did not
    write is removed. Files texval did not write (not in the manifest, or
    changed since) are never removed.

    Returns
    -------
    list of str
        This run's files, relative to ``out``.

    Raises
    ------
    OutputError
        A file could not be written (a full disk, a file-size limit):
        named as it would have been in ``out``, not by its staging name.
        The staging directory is removed; a failure while writing it
        leaves ``out``'s earlier files as they were.
    """
    import tempfile

    from texval.errors import ENVIRONMENT_ERRNOS, OutputError
    from texval.kit.io import output_error

    out = Path(out)
    man = Manifest(out)
    try:
        staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out))
    except OSError as exc:
        raise output_error(out / f"{STAGING_PREFIX}*", exc) from None
    try:
        man.intend([staging.name])
        try:
            write(staging)
        except OutputError as exc:
            raise _unstaged(exc, staging, out, f" (no output in {out} was changed)") from None
        except OSError as exc:  # a writer that did not go through texval.kit.io; another OSError is a bug's
            if exc.errno not in ENVIRONMENT_ERRNOS:
                raise
            raise _unstaged(output_error(exc.filename or staging, exc), staging, out, f" (no output in {out} was changed)") from None
        names = sorted(p.relative_to(staging).as_posix() for p in staging.rglob("*") if p.is_file())
        man.intend(names)
        for n in names:
            target = out / n
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(staging / n, target)
            except OSError as exc:
                raise output_error(target, exc) from None
        man.record(names)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    man.prune(names)
    return names


def _unstaged(exc, staging: Path, out: Path, note: str):
    """``exc`` (an OutputError) naming the file as it would be in ``out`` rather than in the staging directory."""
    from texval.errors import OutputError

    p = Path(exc.path)
    try:
        p = out / p.relative_to(staging)
    except ValueError:
        return exc
    return OutputError(p, exc.reason + note, exc.errno)
