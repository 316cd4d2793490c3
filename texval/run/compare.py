"""``texval compare``: render a scene with the reference and one rasterizer and score every technique it exercises.

The reference decides which pixels count; the rasterizer is scored on
exactly those pixels. The result JSON follows the results contract
(format 1): ``format``, ``scene``, ``backend``, ``settings`` (what the
backend rendered with, plus the techniques' own settings), then each
applying technique's keys in registry order (lists under one key, such as
``images``, concatenated; a list that several techniques fill and whose
entries all carry their shared integer ``entry_id``, such as ``lights``
from the delta and the area lights, is then ordered by it, stably),
``timing_ms`` and ``versions``.

The run, for a :class:`~texval.techniques.session.Session`: every
technique's ``check`` (bad settings refused before anything renders, and
``--out`` checked and created after them), ``prepare`` and ``compare`` of
those that apply (:mod:`texval.techniques.base`); with ``--out``, their
files, ``result.json`` and ``report.html`` are written to a staging
directory and moved into place (:func:`texval.kit.outputs.replace_outputs`).

A refusal covers its technique, not the run (:func:`run_techniques`): a
technique that cannot measure the scene (its
:meth:`~texval.techniques.base.TechniqueBase.unsupported_reason`, or
:class:`~texval.errors.Unsupported` raised from its work) contributes its
``status: "unsupported"`` entries with the reason, a note line says so
(naming the options given for it that nothing used), and the other
techniques run; the exit code stays 0. A library's failure inside a
technique is one line naming the scene, the technique and the step
(:meth:`texval.techniques.session.Session.guard`).
"""

from __future__ import annotations

import logging
from pathlib import Path

from texval import __version__
from texval.errors import OptionError, Unsupported

log = logging.getLogger("texval")

RESULT_FORMAT = 1


def compare(scene, *, backend: str = "moderngl", configs=None, backend_config=None, light: int | None = None,
            out: Path | None = None, progress=None) -> dict:
    """Run ``texval compare`` on a loaded scene and return the result dict.

    Parameters
    ----------
    scene : Scene
    backend : str
        A backend of :data:`texval.rasterized.backends.BACKENDS`.
    configs : dict, optional
        Config class -> instance, for the option groups of the techniques
        (:func:`texval.techniques.registry.option_groups`); missing ones take
        their defaults.
    backend_config : object, optional
        The backend's own settings (three.js's :class:`~texval.rasterized.threejs.ThreejsShadowConfig`).
    light : int, optional
        Only this light (0-based).
    out : Path, optional
        Directory for the images, ``result.json`` and ``report.html``; it
        afterwards holds exactly this run's outputs (texval's own earlier
        outputs there are removed, files it did not write are kept).
    progress : callable(str), optional
    """
    from texval.techniques.registry import TECHNIQUES
    from texval.techniques.session import Session

    entry_cfg = None
    with Session(scene, backend=backend, configs=configs, backend_config=backend_config, light=light, out=out,
                 progress=progress) as s:
        entry = s.entry()
        if entry.config is not None:
            entry_cfg = entry.config_class()
            if s.backend_config is None:
                s.backend_config = entry_cfg()
            elif not isinstance(s.backend_config, entry_cfg):
                raise OptionError("--backend", f"{backend} takes its own settings ({entry_cfg.__name__}), not {type(s.backend_config).__name__}")
        if entry.eager:
            s.renderer()  # start it first: a missing browser or node_modules fails before the reference
        for t in TECHNIQUES:
            t.check(s)
        active = [t for t in TECHNIQUES if t.applies(s)]
        if not active:
            parts = list(dict.fromkeys(t.absent for t in TECHNIQUES if t.absent))
            what = ", ".join(parts[:-1]) + f" and {parts[-1]}" if len(parts) > 1 else "".join(parts)
            raise OptionError("SCENE", f"scene {scene.name!r} has {what}: nothing to measure")
        if out is not None:
            from texval.kit.outputs import prepare_out_dir

            out = prepare_out_dir(out)
        contributions = run_techniques(s, active, "compare")
        result = assemble(s, contributions, [t for t in TECHNIQUES if t.always and t not in active])
        if out is not None:
            write(out, s, result, contributions)
    return result


def run_techniques(session, active, what: str, inputs=None) -> list:
    """Each technique's contribution: ``prepare`` then ``compare`` (``what="compare"``) or ``score`` (``"score"``,
    with its share of ``inputs``), each guarded (:meth:`~texval.techniques.session.Session.guard`); an unsupported
    technique's :meth:`~texval.techniques.base.TechniqueBase.unsupported` instead (see the module docstring)."""
    refused: dict = {}
    for t in active:
        reason = t.unsupported_reason(session)
        if reason:
            refused[t.name] = reason
    if what == "compare":
        for t in active:
            if t.name not in refused:
                try:
                    with session.guard(t.name, "prepare"):
                        t.prepare(session)
                except Unsupported as exc:
                    refused[t.name] = exc.reason
    out = []
    for t in active:
        c = None
        if t.name not in refused:
            try:
                with session.guard(t.name, "evaluation" if what == "compare" else "scoring"):
                    if what == "compare":
                        c = t.compare(session)
                    else:
                        c = t.score(session, [x for x in inputs if x.option in t.score_options])
            except Unsupported as exc:
                refused[t.name] = exc.reason
        if c is None:
            c = t.unsupported(session, refused[t.name])
        out.append((t, c))
    running = [t for t in active if t.name not in refused]
    for t in active:
        if t.name in refused:
            unused = unused_options(session, t, running)
            tail = f" ({', '.join(unused)} given, not used)" if unused else ""
            session.say(f"note: {t.title.lower()}: unsupported: {refused[t.name]}{tail}")
    return out


def unused_options(session, technique, running) -> list[str]:
    """The options (``--flag value``) set for ``technique``'s own option groups that no technique in ``running`` reads."""
    from texval.kit.options import options

    used = {c for t in running for c in t.configs}
    out = []
    for cls in technique.configs:
        if cls in used or cls not in session.configs:
            continue
        cfg, default = session.configs[cls], cls()
        for f, o in options(cls):
            v = getattr(cfg, f.name)
            if repr(v) != repr(getattr(default, f.name)):  # repr: fields may hold tuples or arrays
                out.append(f"{o.flag} {','.join(map(str, v)) if isinstance(v, tuple) else v}")
    return out


def assemble(session, contributions, empty) -> dict:
    """The result dict from the techniques' contributions (see the module docstring)."""
    from texval.reference.variants import versions

    settings = session.raster_settings().to_dict()
    for _, c in contributions:
        if c.settings_replace is not None:
            settings = dict(c.settings_replace)
    for _, c in contributions:
        settings.update(c.settings)
    result = {"format": RESULT_FORMAT, "scene": session.scene.name, "backend": session.backend, "settings": settings}
    for t in empty:
        result[t.result_key] = []
    timing: dict = {}
    vers = {"texval": __version__, **versions()}
    merged: dict = {}
    for t, c in contributions:
        for k, v in c.entries.items():
            if isinstance(v, list) and isinstance(result.get(k), list):
                result[k] = result[k] + v
            else:
                result[k] = v
            merged.setdefault(k, set()).add(t.entry_id)
        timing.update(c.timing_ms)
        vers.update(c.versions)
    for k, ids in merged.items():
        (key,) = ids if len(ids) == 1 else (None,)
        v = result[k]
        if key is not None and isinstance(v, list) and all(isinstance(x, dict) and type(x.get(key)) is int for x in v):
            result[k] = sorted(v, key=lambda x: x[key])
    for _, c in contributions:
        for k, v in c.timing_defaults.items():
            timing.setdefault(k, v)
    result["timing_ms"] = timing
    result["versions"] = vers
    return result


def write(out: Path, session, result: dict, contributions) -> list[str]:
    """Every technique's files, ``result.json`` and ``report.html`` into ``out`` (staged, then moved into place)."""
    from texval.kit.io import write_json
    from texval.kit.outputs import replace_outputs
    from texval.run.report import compare_report

    def write_all(d: Path) -> None:
        for t, c in contributions:
            if c.write is not None:
                with session.guard(t.name, "writing its images"):
                    c.write(d, result)
        write_json(d / "result.json", result)
        compare_report(d, result)

    files = replace_outputs(out, write_all)
    session.say(f"wrote {len(files)} files to {out}")
    return files
