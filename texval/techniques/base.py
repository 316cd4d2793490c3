"""The technique protocol: what every technique folder provides, like one of Mitsuba's plugin families.

A technique is a folder under ``texval/techniques/`` holding its config (a
frozen dataclass whose fields declare their options,
:mod:`texval.kit.options`), its evaluation and its report sections, and one
line in :mod:`texval.techniques.registry`. The generic drivers
(:mod:`texval.run`: compare, sweep and its Dask path, the report page, the
benchmark, the command line) loop over the registry and name no technique.

Requirements
    :meth:`TechniqueBase.variants` and :meth:`TechniqueBase.requires`: what
    each variant needs of a backend, in the rasterized layer's words
    (:mod:`texval.rasterized.capabilities`); :mod:`texval.techniques.support`
    checks them against each backend's capabilities (``texval techniques``'
    matrix, and the refusals below).
``texval compare`` (per technique, in registry order)
    :meth:`Technique.check` (refuse bad settings before anything renders),
    :meth:`Technique.applies`, then :meth:`Technique.prepare` for every
    technique that applies (render what it tests; the radiance techniques
    register their test images with the session's shared radiance
    reference), then :meth:`Technique.compare`, which returns a
    :class:`Contribution`: its result keys, its settings and timings, the
    files it writes into ``--out`` and its section of ``report.html``.
The lights
    The session's delta lights (``--light`` checked) are those of the first
    technique of the registry whose :meth:`TechniqueBase.select_lights`
    answers (the shadow map's); the session names no technique.
Refusals
    A technique that cannot handle part of a scene (an area light in a
    reflection capture, a backend without the feature) says why in one
    sentence for users: before anything renders through
    :meth:`TechniqueBase.unsupported_reason`, or by raising
    :class:`~texval.errors.Unsupported` from its work. The drivers then
    put :meth:`TechniqueBase.unsupported`'s entries (``status:
    "unsupported"``, ``reason``) in the result, print a note line, and go
    on with the other techniques. A library's failure inside a technique
    is one :class:`~texval.errors.TechniqueFailure` line
    (:meth:`texval.techniques.session.Session.guard`).
``texval sweep``
    :meth:`Technique.units` (the work units of its axes; each has ``key()``),
    :meth:`Technique.depends` (what a unit's numbers depend on besides the
    scene and the code), :meth:`Technique.payloads` (what units need of the
    references, computed on the client), :meth:`Technique.run_unit` (one
    unit, on this process's or a Dask worker's session) and
    :meth:`Technique.write_outputs` (its CSVs, summary and image index from
    the matching unit files); :meth:`Technique.sweep_section` is its part of
    the sweep's report page.
``texval score`` (images rendered elsewhere, :mod:`texval.run.score`)
    the techniques whose :attr:`TechniqueBase.score_options` name an image
    option given (``--visibility``, ``--shaded``): :meth:`Technique.check_score`
    (refuse bad inputs before the reference renders), then
    :meth:`Technique.score`, a :class:`Contribution` like ``compare``'s,
    scored on the same pixels with the same metric code.
``texval bench``
    :meth:`Technique.bench_cases`, :meth:`Technique.bench_run` (one case:
    its entries and the time to ratio against the calibration), and the
    tolerances its entries are checked with (:attr:`Technique.bench_tolerances`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol, runtime_checkable


@dataclass
class Contribution:
    """What one technique adds to a ``texval compare`` result.

    Attributes
    ----------
    entries : dict
        Result keys (``lights``, ``reflection_settings`` and ``reflectors``,
        ``images``): lists under the same key from several techniques are
        concatenated in registry order.
    settings : dict
        Merged into the result's ``settings``.
    timing_ms : dict
        Merged into the result's ``timing_ms``; ``defaults`` only where the key is absent.
    timing_defaults : dict
    settings_replace : dict, optional
        Replaces the session's settings as the base of the result's
        ``settings`` (the settings a backend reports it rendered with).
    versions : dict
        Added to the result's ``versions`` (a backend's own, three.js's revision).
    write : callable(Path, dict) or None
        Writes the technique's files into the ``--out`` directory (a
        staging directory) given the whole result.
    """

    entries: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    timing_ms: dict = field(default_factory=dict)
    timing_defaults: dict = field(default_factory=dict)
    settings_replace: dict | None = None
    versions: dict = field(default_factory=dict)
    write: Callable | None = None


#: The ``backend`` of a ``texval score`` result: images rendered by an engine texval does not run.
EXTERNAL = "external"


@dataclass(frozen=True)
class ExternalInput:
    """One image option of ``texval score``: ``--visibility I=FILE`` (``key`` I) or ``--shaded FILE`` (``key`` None).

    ``text`` is the value as given; :attr:`where` names it in error messages.
    """

    option: str
    key: int | None
    path: Path
    text: str

    @property
    def where(self) -> str:
        return f"option {self.option}: {self.text}"


@dataclass
class UnitResult:
    """One finished sweep unit: its document (saved as ``units/<key>.json``) and its files (relative name -> bytes)."""

    doc: dict
    files: dict = field(default_factory=dict)
    shared: tuple = ()


@dataclass(frozen=True)
class BenchCase:
    """One benchmark case of a technique: ``name`` (unique), ``quick`` (in ``texval bench --quick``), its settings."""

    technique: str
    name: str
    scene: str
    settings: dict
    quick: bool = False


@runtime_checkable
class Technique(Protocol):
    """The protocol of a technique (see the module docstring); :class:`TechniqueBase` gives the defaults."""

    name: str
    title: str
    result_key: str
    configs: tuple

    def variants(self) -> tuple: ...
    def requires(self, **variant): ...
    def check(self, session) -> None: ...
    def applies(self, session) -> bool: ...
    def prepare(self, session) -> None: ...
    def compare(self, session) -> Contribution: ...
    def compare_section(self, out: Path, result: dict) -> str: ...
    def units(self, session) -> list: ...
    def depends(self, session, unit) -> dict: ...
    def payloads(self, session, units) -> dict: ...
    def run_unit(self, session, unit, payload) -> UnitResult: ...
    def sweep_files(self, session, units) -> list: ...
    def write_outputs(self, session, store, units) -> None: ...
    def sweep_section(self, out_dir: Path, page) -> str: ...
    def bench_cases(self) -> list: ...
    def bench_run(self, session, case: BenchCase, repeat: int) -> dict: ...
    def check_score(self, session, inputs: list) -> None: ...
    def score(self, session, inputs: list) -> Contribution: ...


class TechniqueBase:
    """Defaults of :class:`Technique`: a technique that does nothing in a driver unless it says otherwise."""

    name = ""
    title = ""
    result_key = ""
    #: Config classes (option groups) the technique reads; the command line generates their options.
    configs: tuple = ()
    #: The bench entries' identifying key and its label in messages (``light 0``).
    entry_id = "index"
    entry_label = "entry"
    #: Allowed worsening per bench metric: new <= old * (1 + rel) + abs.
    bench_tolerances: dict = {}
    #: The sweep CSV this technique writes (for the report page and the command line), or None.
    sweep_csv: str | None = None
    #: The result key is in every result (empty when the technique does not apply).
    always: bool = False
    #: What a scene lacks when the technique does not apply ("no mirror object"), for the "nothing to measure" error.
    absent: str | None = None
    #: The same for ``texval sweep`` (None: not named in its error).
    sweep_absent: str | None = None
    #: The image options of ``texval score`` this technique grades (``("--visibility", "--shaded")``); empty: none.
    score_options: tuple = ()

    def variants(self) -> tuple:
        """The variants the support matrix lists, each the keyword arguments of :meth:`requires`
        (``{"light": "point"}``); one variant ``{}`` by default."""
        return ({},)

    def requires(self, **variant):
        """What ``variant`` (keywords of :meth:`variants`, or settings: ``filter=``) needs of a backend: a
        :class:`~texval.rasterized.capabilities.Requirement`; nothing by default. The support matrix
        (``texval techniques``) and the refusals (:mod:`texval.techniques.support`) compare it with each
        backend's capabilities."""
        from texval.rasterized.capabilities import Requirement

        return Requirement()

    def check(self, session) -> None:
        """Refuse bad settings for this scene (OptionError), before anything renders."""

    def applies(self, session) -> bool:
        return False

    def select_lights(self, scene, light: int | None) -> list[int] | None:
        """The delta lights a run measures (:attr:`~texval.techniques.session.Session.lights`), ``light`` checked.

        ``light`` is ``--light`` (None: not given); bad input raises
        :class:`~texval.errors.OptionError`. None (the default) leaves the
        choice to another technique; the first one of the registry that
        answers decides for every technique of the run.
        """
        return None

    def unsupported_reason(self, session) -> str | None:
        """Why the technique cannot measure this scene as a whole (one sentence for users), or None.

        Asked before anything renders, of a technique that applies
        (``compare``) or has units (``sweep``); per-entry limits (one light
        a backend cannot do) are the technique's own entries instead.
        """
        return None

    def tagged(self, entries: list) -> list:
        """``entries`` (dicts, changed in place and returned) with the ``technique`` field, the technique's name,
        right after their :attr:`entry_id`: what tells the techniques that share a result key (``lights``: shadow
        maps and area lights) apart."""
        for e in entries:
            if e.get("technique") != self.name:
                items = [(k, v) for k, v in e.items() if k != "technique"]
                e.clear()
                e.update(items[:1] if items and items[0][0] == self.entry_id else [])
                e["technique"] = self.name
                e.update(items)
        return entries

    def unsupported(self, session, reason: str) -> Contribution:
        """The contribution of a technique that cannot measure the scene: :meth:`unsupported_entries` under its key."""
        return Contribution(entries={self.result_key: self.unsupported_entries(session, reason)})

    def unsupported_entries(self, session, reason: str) -> list:
        """The result entries that say the technique is unsupported here (``status``, ``reason`` and its identifying key).

        The default is one entry keyed by ``entry_id`` ``technique`` (the
        ``images`` techniques); techniques with other keys override it.
        """
        e = {"technique": getattr(self, "entry_technique", self.name)}
        if callable(getattr(self, "objects", None)):
            e["objects"] = self.objects(session.scene)
        return [{**e, "status": "unsupported", "reason": reason}]

    def prepare(self, session) -> None:
        """Render what the technique tests (called for every applying technique before any :meth:`compare`)."""

    def compare(self, session) -> Contribution:
        return Contribution()

    def compare_section(self, out: Path, result: dict) -> str:
        return ""

    def units(self, session) -> list:
        return []

    def depends(self, session, unit) -> dict:
        return {}

    def payloads(self, session, units) -> dict:
        return {}

    def run_unit(self, session, unit, payload) -> UnitResult:  # pragma: no cover - techniques with units override
        raise NotImplementedError(self.name)

    def sweep_files(self, session, units) -> list:
        return []

    def write_outputs(self, session, store, units) -> None:
        """Rebuild the technique's sweep files from the matching unit files."""

    def sweep_section(self, out_dir: Path, page) -> str:
        return ""

    def bench_cases(self) -> list:
        return []

    def bench_run(self, session, case: BenchCase, repeat: int) -> dict:  # pragma: no cover
        raise NotImplementedError(self.name)

    def check_score(self, session, inputs: list) -> None:
        """Refuse bad ``texval score`` inputs (a list of :class:`ExternalInput`) before anything renders."""

    def score(self, session, inputs: list) -> Contribution:  # pragma: no cover - techniques with score_options override
        raise NotImplementedError(self.name)

    def bench_info(self) -> dict:
        """Top-level keys of the bench document (the defaults the bench's knobs set)."""
        return {}

    def summary_tables(self, result: dict) -> list:
        """The command line's tables of a result: ``(title, columns, rows)`` each (cells as text)."""
        return []

    def bench_row(self, entry: dict) -> list[str]:
        """The bench table's cells for one entry (metrics), default: the tolerance metrics."""
        return [f"{k} {entry[k]:.5g}" for k in self.bench_tolerances if entry.get(k) is not None]


@dataclass
class Page:
    """The sweep report page under construction: what techniques add above their sections.

    ``head`` parts go first (the page's heading and introduction); ``files``
    lists the sweep CSVs present in the directory (registry order).
    """

    scene: str
    files: list
    head: list = field(default_factory=list)

