"""``texval sweep``: the same measurement over the cross product of its axes, one resumable unit loop.

Work units
    Every technique turns the axes into units (:meth:`Technique.units`,
    each with a ``key()``): a shadow unit is a backend x light x shadow map
    over the whole bias axis, a reflection unit a mirror x method x cube
    resolution x probe, a light-map unit a resolution x filter.

Resume, and reruns into a used directory
    Each finished unit is written to ``DIR/units/<key>.json`` atomically,
    with ``depends``, the digest of everything its numbers depend on
    (:func:`unit_depends`: the scene's content, what the technique says the
    unit depends on, the fingerprint of the code that computes it, the
    library versions). The technique's CSVs, summary and image index are
    rebuilt from the matching unit files after every unit, also
    atomically. A sweep started again with the same arguments skips the
    units already on disk: nothing finished is lost, nothing is written
    twice. A unit file that does not match (another bias axis, an edited
    scene, other code) is never reused or reported: the unit is computed
    again. So the outputs always equal a fresh run of the command just
    given. Every file is recorded in the directory's manifest
    (:class:`texval.kit.outputs.Manifest`) before it is written, and at the
    end the files texval wrote earlier that this sweep does not produce are
    removed; files texval did not write stay.

Refusals and failures
    A technique that cannot measure the scene
    (:meth:`~texval.techniques.base.TechniqueBase.unsupported_reason`, or a
    unit that raises :class:`~texval.errors.Unsupported`) runs no (further)
    units; ``sweep.json``, ``summary.json`` and the report list it under
    ``unsupported`` with the reason, a note line says so, and the other
    techniques' units run. Only a sweep with nothing left to run is an
    error (exit 2, the reasons in its line). A library's failure inside a
    unit is one line naming the scene, the technique and the unit
    (:meth:`texval.techniques.session.Session.guard`).

Clusters
    With ``scheduler``, units run on a Dask cluster (one GL context per
    worker, :mod:`texval.run.cluster`); what units need of the references
    (:meth:`Technique.payloads`) is computed (or read from the cache) once,
    here, and shipped to the workers, which write nothing: the results come
    back here.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

from texval import __version__
from texval.errors import TexvalError, Unsupported

log = logging.getLogger("texval.sweep")

#: Installed distributions whose versions a unit's numbers depend on.
UNIT_LIBRARIES = ("mitsuba", "drjit", "moderngl", "scikit-robot-pyrender", "numpy", "scipy", "flip-evaluator",
                  "scikit-image", "colour-science", "openimageio", "playwright")
#: Files a sweep writes in DIR besides the techniques' and the units'.
SWEEP_FILES = ("sweep.json", "report.html")


def axis_settings(session) -> list[dict]:
    """Every option of the sweep's option groups as ``{"setting", "default", "values"}`` (``sweep.json``'s
    ``settings``; the report's header shows those given): ``setting`` the option's flag, ``default`` its
    default (the sweep's own default axis where it has one, such as ``cube,sphere,box``), ``values`` the
    axis's values, one value for an option that is not an axis, or None when the option was not given."""
    from texval.kit.options import field_default, options

    def plain(v):
        return list(v) if isinstance(v, tuple) else v

    rows = []
    for cls, axes in session.axes_by_group.items():
        for f, o in options(cls):
            default = plain(field_default(f))
            given = axes.get(f.name)
            if given is None:  # not given: the option's default (or the sweep's own default axis)
                values = None
            elif isinstance(given, tuple) and o.sweep == "axis":
                values = [plain(v) for v in given]
            else:
                values = [plain(given)]
            rows.append({"setting": o.flag, "default": o.sweep_default if o.sweep_default is not None else default,
                         "values": values})
    return rows


def sweep_versions() -> dict:
    """The versions a sweep's numbers depend on (``sweep.json``'s ``versions``): texval, Mitsuba, Dr.Jit, the
    variant and :data:`UNIT_LIBRARIES`, read from the installed packages (no import)."""
    from texval.kit.fingerprint import library_versions
    from texval.reference.variants import expected_versions

    return {"texval": __version__, **expected_versions(), **library_versions(*UNIT_LIBRARIES)}


def unit_depends(scene_digest: str, depends: dict) -> str:
    """Digest of everything a unit's result depends on.

    Parameters
    ----------
    scene_digest : str
        :func:`texval.reference.cache.scene_digest` of the scene (its content and the bytes of its files).
    depends : dict
        The technique's :meth:`~texval.techniques.base.Technique.depends`:
        ``kind``, ``unit`` (its own settings) and ``settings`` (everything
        else it uses: the bias axis, the reference settings, ...).

    Returns
    -------
    str
        SHA-256 (hex) of those, of :func:`texval.kit.fingerprint.code_fingerprint`,
        of the texval version, the variant, and the versions of :data:`UNIT_LIBRARIES`.
    """
    from texval.kit.fingerprint import code_fingerprint, library_versions
    from texval.reference.variants import expected_versions

    doc = {**depends, "scene": scene_digest, "code": code_fingerprint(), "texval": __version__,
           "variant": expected_versions()["variant"], "libraries": library_versions(*UNIT_LIBRARIES)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()


class UnitStore:
    """The unit files of one sweep directory (``DIR/units/<key>.json``).

    A unit file records ``depends`` (:func:`unit_depends`) and ``files``
    (what the unit wrote in DIR besides itself). :meth:`load` returns a
    unit only when its ``depends`` equals the one expected now: a unit
    computed for another bias axis, scene content, setting, reference or
    code is not reused, not reported, and is recomputed when this sweep
    needs it. Every file is recorded in the directory's
    :class:`texval.kit.outputs.Manifest` before it is written.
    """

    def __init__(self, out: Path, manifest=None):
        from texval.kit.outputs import Manifest

        self.out = Path(out)
        self.manifest = manifest if manifest is not None else Manifest(self.out)
        self.depends: dict[str, str] = {}
        self._docs: dict[str, dict] = {}

    def expect(self, key: str, depends: str) -> None:
        self.depends[key] = depends
        self._docs.pop(key, None)

    def path(self, key: str) -> Path:
        return self.out / "units" / f"{key}.json"

    def load(self, key: str) -> dict | None:
        """The unit's file when it matches what is expected now, else None."""
        if key in self._docs:
            return self._docs[key]
        try:
            doc = json.loads(self.path(key).read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            log.warning("%s: unreadable (%s); the unit is computed again", self.path(key), exc)
            return None
        if not isinstance(doc, dict) or doc.get("depends") != self.depends.get(key):
            return None
        damage = self._damage(doc)
        if damage:
            log.warning("%s: damaged unit ignored (%s); the unit is computed again", self.path(key), damage)
            return None
        self._docs[key] = doc
        return doc

    @staticmethod
    def _content_sha256(doc: dict) -> str:
        """SHA-256 of a unit document's canonical JSON without its own ``sha256`` key."""
        body = {k: v for k, v in doc.items() if k != "sha256"}
        return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()

    def _damage(self, doc: dict) -> str | None:
        """Why a unit document (or a file it wrote) is not what was written, else None.

        Each unit file carries the SHA-256 of its own content (``sha256``) and of
        every file it wrote (``file_sha256``), so that a flipped digit in a unit's
        numbers or a damaged image is never reused on resume.
        """
        if doc.get("sha256") != self._content_sha256(doc):
            return "its content does not match its checksum"
        for rel, want in (doc.get("file_sha256") or {}).items():
            try:
                got = hashlib.sha256((self.out / rel).read_bytes()).hexdigest()
            except OSError as exc:
                return f"{rel}: {exc.strerror or exc}"
            if got != want:
                return f"{rel} does not match its checksum"
        return None

    def done(self, key: str) -> bool:
        return self.load(key) is not None

    def write(self, rel: str, data: bytes | str) -> None:
        """Write ``DIR/rel`` atomically, recorded in the manifest first."""
        from texval.kit.io import atomic_write

        self.manifest.intend([rel])
        p = self.out / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(p, data)

    def save(self, key: str, doc: dict, files: dict | None = None, shared: tuple = ()) -> None:
        """Write a finished unit: ``files`` (relative name -> bytes) first, then its JSON (atomically, last).

        ``shared`` names files the unit shows but another unit may have written.
        """
        files = files or {}
        self.manifest.intend([f"units/{key}.json", *files])
        for rel, data in files.items():
            self.write(rel, data)
        doc = {**doc, "depends": self.depends[key], "files": sorted({*files, *shared}),
               "file_sha256": {rel: hashlib.sha256(data if isinstance(data, bytes) else data.encode()).hexdigest()
                               for rel, data in sorted(files.items())}}
        doc["sha256"] = self._content_sha256(doc)
        from texval.kit.io import json_text

        self.write(f"units/{key}.json", json_text(doc, where=f"units/{key}.json") + "\n")
        self._docs[key] = doc

    def current_files(self, keys) -> list[str]:
        """The unit files of ``keys`` that match, and the files they list."""
        out = []
        for k in keys:
            d = self.load(k)
            if d is not None:
                out += [f"units/{k}.json", *d.get("files", [])]
        return out

    def write_unit_csv(self, units, csv_name: str, columns, index_name: str, index_keys) -> list[dict]:
        """Rebuild ``DIR/csv_name`` and ``DIR/images/index_name`` from the matching units' files.

        Each unit file holds ``row`` (the CSV row) and the ``index_keys``
        copied into the image index (with ``row``).
        """
        from texval.kit.io import write_csv, write_json

        rows, index = [], []
        for u in units:
            d = self.load(u.key())
            if d is not None:
                rows.append(d["row"])
                index.append({**{k: d[k] for k in index_keys}, "row": d["row"]})
        index_path = self.out / f"images/{index_name}"
        index_path.parent.mkdir(parents=True, exist_ok=True)
        write_csv(self.out / csv_name, columns, rows)
        write_json(index_path, index)
        return rows


def sweep(session, out: Path, *, progress=None) -> dict:
    """Run a sweep of ``session`` (its scene, axes and backends) into ``out``; returns ``summary.json``'s content.

    Parameters
    ----------
    session : texval.techniques.session.Session
    out : Path
    progress : callable(done, total, message), optional

    Notes
    -----
    The outputs equal those of a fresh run into an empty directory: a unit
    file in ``out`` is reused only when everything it depends on matches
    (:func:`unit_depends`); the others are ignored, and those texval wrote
    that this sweep does not produce are removed at the end (the
    directory's manifest; a file texval did not write is never removed).
    """
    from texval.kit.fingerprint import code_fingerprint, report_fingerprint
    from texval.kit.io import write_json
    from texval.kit.outputs import Manifest, prepare_out_dir
    from texval.reference.cache import scene_digest
    from texval.run.report import build_report
    from texval.techniques.registry import TECHNIQUES

    out = prepare_out_dir(out)
    scene = session.scene
    units, unsupported = {}, {}
    for t in TECHNIQUES:
        units[t.name] = t.units(session)
        reason = t.unsupported_reason(session) if units[t.name] else None
        if reason:
            unsupported[t.name], units[t.name] = reason, []
    if not any(units.values()):
        if unsupported:
            raise TexvalError(f"scene {scene.name!r}: nothing to sweep: "
                              + "; ".join(f"{_title(n)}: {r}" for n, r in unsupported.items()))
        parts = [t.sweep_absent for t in TECHNIQUES if t.sweep_absent]
        raise TexvalError(f"scene {scene.name!r} has {' and '.join(parts)}: nothing to sweep")
    for name, reason in unsupported.items():
        log.warning("note: %s: unsupported: %s", _title(name).lower(), reason)
    digest = scene_digest(scene)
    manifest = Manifest(out)
    files = {t.name: t.sweep_files(session, units[t.name]) for t in TECHNIQUES}
    fixed = [SWEEP_FILES[0], *[f for t in TECHNIQUES for f in files[t.name]], SWEEP_FILES[1]]
    manifest.intend(fixed)
    store = UnitStore(out, manifest)
    for t in TECHNIQUES:
        for u in units[t.name]:
            store.expect(u.key(), unit_depends(digest, t.depends(session, u)))
    every = [(t, u) for t in TECHNIQUES for u in units[t.name]]
    axes = {f"{c.__module__}.{c.__name__}": {k: list(v) if isinstance(v, tuple) else v for k, v in a.items()}
            for c, a in session.axes_by_group.items()}
    fp = hashlib.sha256(json.dumps({"axes": axes, "backends": list(session.backends), "light": session.light, "scene": digest,
                                    "texval": __version__}, sort_keys=True, default=repr).encode()).hexdigest()[:16]
    stamp = {"scene": scene.name, "fingerprint": fp, "code": code_fingerprint(), "report_code": report_fingerprint(),
             "units": len(every),
             "unsupported": _unsupported_list(unsupported), "backends": list(session.backends),
             "settings": axis_settings(session), "versions": sweep_versions()}
    stamp_path = out / "sweep.json"
    old = {}
    if stamp_path.exists():
        try:
            old = json.loads(stamp_path.read_text())
        except (OSError, ValueError):
            old = {}
    same_sweep = isinstance(old, dict) and all(old.get(k) == stamp[k] for k in ("fingerprint", "code"))
    if stamp_path.exists() and not same_sweep:
        log.info("%s: a different sweep ran here before; only its units that match this sweep are reused", out)
    write_json(stamp_path, stamp)
    tell = progress or (lambda done, total, msg: log.info("%d/%d %s", done, total, msg))
    todo = [(t, u) for t, u in every if not store.done(u.key())]
    done = len(every) - len(todo)
    stale = sum(1 for _, u in todo if store.path(u.key()).exists())
    tell(done, len(every), (f"{done} unit(s) already done" if done else "starting")
         + (f"; {stale} earlier unit(s) computed with other inputs are redone" if stale else ""))
    if todo:
        t0 = time.perf_counter()
        payloads = {}
        for t in TECHNIQUES:
            mine = [u for tt, u in todo if tt is t]
            if mine:
                with session.guard(t.name, "references"):
                    payloads.update(t.payloads(session, mine))
        tell(done, len(every), f"references ready in {time.perf_counter() - t0:.2f} s")

        def mark_unsupported(name, exc):
            if name in unsupported:
                return
            unsupported[name] = exc.reason
            log.warning("note: %s: unsupported: %s", _title(name).lower(), exc.reason)
            stamp["unsupported"] = _unsupported_list(unsupported)
            write_json(stamp_path, stamp)

        def finished(t, key, res):
            nonlocal done
            store.save(key, res.doc, res.files, res.shared)
            done += 1
            t.write_outputs(session, store, units[t.name])
            tell(done, len(every), f"{t.name}: {key}")

        if session.scheduler:
            from texval.run.cluster import run_on_cluster

            byname = {t.name: t for t in TECHNIQUES}
            jobs = [(t.name, u, payloads.get(u.key())) for t, u in todo]
            for name, key, res in run_on_cluster(session.scheduler, scene, jobs, session.backends):
                if isinstance(res, Unsupported):
                    mark_unsupported(name, res)
                elif name not in unsupported:
                    finished(byname[name], key, res)
        else:
            for t, u in todo:
                if t.name in unsupported:
                    continue
                try:
                    with session.guard(t.name, f"unit {u.key()}"):
                        res = t.run_unit(session, u, payloads.get(u.key()))
                except Unsupported as exc:  # the technique's remaining units are skipped, the others run
                    mark_unsupported(t.name, exc)
                    continue
                finished(t, u.key(), res)
    keys = [u.key() for _, u in every]
    # the report is rebuilt when a unit ran, when the sweep differs, when another texval's code wrote it (its
    # numbers may be current while its pages are not: a new texval's report), or when a unit file is newer than it
    same_report = same_sweep and old.get("report_code") == stamp["report_code"]
    if todo or not same_report or not _report_current(out, store, keys, [f for f in fixed if f != SWEEP_FILES[0]]):
        for t in TECHNIQUES:
            if files[t.name]:
                t.write_outputs(session, store, units[t.name])
        build_report(out)
    summary = out / "summary.json"
    if summary.exists():  # the techniques that ran none of their units, beside the summary's entries
        doc = json.loads(summary.read_text())
        if isinstance(doc, dict) and doc.get("unsupported", []) != stamp["unsupported"]:
            doc["unsupported"] = stamp["unsupported"]
            write_json(summary, doc)
    keep = fixed + store.current_files(keys)
    manifest.record(keep)
    removed = manifest.prune(keep)
    if removed:
        log.info("%s: removed %d file(s) of earlier texval runs that this sweep does not produce", out, len(removed))
    return json.loads(summary.read_text()) if summary.exists() else {"entries": [], "unsupported": stamp["unsupported"]}


def _title(name: str) -> str:
    from texval.techniques.registry import technique

    return technique(name).title


def _unsupported_list(unsupported: dict) -> list[dict]:
    """``[{technique, title, reason}]`` in registry order (``sweep.json``, ``summary.json``, the report)."""
    from texval.techniques.registry import TECHNIQUES

    return [{"technique": t.name, "title": t.title, "reason": unsupported[t.name]} for t in TECHNIQUES if t.name in unsupported]


def _report_current(out: Path, store: UnitStore, keys, names) -> bool:
    """Whether the report and the techniques' files are newer than every matching unit file (nothing to rebuild)."""
    outs = [out / n for n in names]
    if not all(p.exists() for p in outs):
        return False
    oldest = min(p.stat().st_mtime_ns for p in outs)
    return all(store.done(k) and store.path(k).stat().st_mtime_ns <= oldest for k in keys)
