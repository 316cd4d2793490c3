"""Option metadata of configs: each field of a technique's (or backend's) frozen config declares its option.

A config is a frozen dataclass; each field that the command line sets
carries ``dataclasses.field(metadata=option(...))``: its flag, help text,
value kind, the compare default and, for ``texval sweep``, whether it is an
axis (a comma list or ``log:``/``lin:`` range) or a single value, with the
sweep's default text. The command line is generated from these
declarations (:mod:`texval.cli`), and a config's own validation names the
flag through :func:`flag` (so the flag is written in one place).

A backend's config (three.js) may mark fields ``shared``: they take the
value of the technique option of the same field name (``--resolution``,
``--alpha-threshold``, ``--shadow-alpha``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable

from texval.errors import OptionError

#: The metadata key of an :class:`Option`.
KEY = "texval_option"


class _Missing:
    def __repr__(self):
        return "MISSING"


MISSING = _Missing()


@dataclass(frozen=True)
class Option:
    """How the command line sets one config field.

    Attributes
    ----------
    flag : str
        ``--bias``.
    help : str
        The compare option's help text.
    kind : type or str
        ``float``, ``int``, ``str``, or ``"on/off"`` (a bool written on or off).
    cli_default : object
        The compare option's default as the command line shows it; None
        means "derived" (the field's default, or what the technique derives
        from the scene). MISSING: the field's default.
    choices : tuple of str, optional
        Allowed values of a sweep axis of strings.
    compare : bool
        An option of ``texval compare``.
    sweep : {"axis", "single", None}
        An axis of ``texval sweep``, a single value of it, or not a sweep option.
    sweep_default : str or None
        The axis's default text (None: not given; the technique decides).
    sweep_help : str, optional
        The sweep option's help text (default: ``help``).
    axis_parse : callable, optional
        ``axis_parse(text) -> list`` for an axis not written as a comma list.
    requires : str, optional
        A field that must be set (not None) for this option to apply.
    shared : bool
        (Backend configs) the value comes from the technique option of the same field.
    parse : callable, optional
        ``parse(text) -> value`` of a compare option written as text (``c+,c-``).
    panel : str, optional
        The help panel of the option (``rich_help_panel``) when it is not its
        config's (:func:`panel`): a part of a technique with options of its
        own (``"Cascades"`` among the shadow-map options).
    """

    flag: str
    help: str = ""
    kind: Any = float
    cli_default: Any = MISSING
    choices: tuple | None = None
    compare: bool = True
    sweep: str | None = None
    sweep_default: str | None = None
    sweep_help: str | None = None
    axis_parse: Callable | None = None
    requires: str | None = None
    shared: bool = False
    parse: Callable | None = None
    panel: str | None = None

    @property
    def all_choices(self) -> tuple | None:
        """:attr:`choices` and the values other configs add to this flag (:func:`add_choices`)."""
        return None if self.choices is None else tuple(self.choices) + added_choices(self.flag)

    @property
    def dest(self) -> str:
        """The Python parameter name of the flag (``--slope-bias`` -> ``slope_bias``)."""
        return self.flag.lstrip("-").replace("-", "_")


#: Values one technique's config adds to an option that another's declares (area lights' soft filters on the
#: shadow map's ``--filter``): flag -> values, in the order the adding modules load (:func:`add_choices`).
_ADDED: dict[str, tuple] = {}


def add_choices(flag: str, values) -> None:
    """Let option ``flag``, declared by another config, also take ``values``: a technique that shares an option
    (its lights are drawn by the same pass) defines its own values of it where its config is. Idempotent."""
    have = _ADDED.get(flag, ())
    _ADDED[flag] = have + tuple(v for v in values if v not in have)


def added_choices(flag: str) -> tuple:
    """The values other configs added to ``flag`` (:func:`add_choices`)."""
    return _ADDED.get(flag, ())


def option(flag: str, help: str = "", **kw) -> dict:
    """``dataclasses.field`` metadata declaring a field's option (see :class:`Option`)."""
    return {KEY: Option(flag, help, **kw)}


def shared(flag: str) -> dict:
    """Metadata of a backend-config field that takes the technique option ``flag``'s value."""
    return {KEY: Option(flag, shared=True, compare=False)}


def options(cls) -> list[tuple[dataclasses.Field, Option]]:
    """The fields of ``cls`` that declare an option, in field order."""
    return [(f, f.metadata[KEY]) for f in dataclasses.fields(cls) if KEY in f.metadata]


def panel(cls, o: Option, default: str) -> str:
    """The help panel of option ``o`` of config ``cls``: the option's own ``panel``, else the config's ``PANEL``
    class attribute (a config that several techniques share), else ``default`` (the title of the first
    technique, in registry order, or of the backend, that lists the config)."""
    return o.panel or getattr(cls, "PANEL", None) or default


def flag(cls, name: str) -> str:
    """The flag of field ``name`` of config ``cls`` (the field's name when it has no option)."""
    for f, o in options(cls):
        if f.name == name:
            return o.flag
    return name


def field_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # pragma: no cover - configs use plain defaults
        return f.default_factory()
    return MISSING


def parse_on_off(option_flag: str, value) -> bool:
    """``on`` / ``off`` (any case) as a bool; OptionError naming the flag otherwise."""
    if isinstance(value, bool):
        return value
    v = str(value).strip().lower()
    if v not in ("on", "off"):
        raise OptionError(option_flag, f"must be on or off, got {value!r}")
    return v == "on"


def cli_default(f: dataclasses.Field, o: Option):
    """The default of the generated compare option."""
    if o.cli_default is not MISSING:
        return o.cli_default
    d = field_default(f)
    if o.kind == "on/off" and isinstance(d, bool):
        return "on" if d else "off"
    return d


def is_given(f: dataclasses.Field, o: Option, value) -> bool:
    """Whether a compare option's value differs from its default (the user set it)."""
    return value != cli_default(f, o)


def config_kwargs(cls, values: dict) -> dict:
    """Keyword arguments of ``cls`` from the compare options' values (by field name; None: the field's default)."""
    kw = {}
    for f, o in options(cls):
        if o.shared or f.name not in values:
            continue
        v = values[f.name]
        if v is None:
            continue
        if o.kind == "on/off":
            v = parse_on_off(o.flag, v)
        elif o.parse is not None:
            v = o.parse(v)
        kw[f.name] = v
    return kw


def check_requires(cls, values: dict) -> None:
    """An option given whose ``requires`` field is not set: OptionError ``only applies with ...``."""
    for f, o in options(cls):
        if o.requires and f.name in values and is_given(f, o, values[f.name]) and values.get(o.requires) is None:
            raise OptionError(o.flag, f"only applies with {flag(cls, o.requires)}")


def parse_axes(cls, texts: dict) -> dict:
    """The sweep axes of ``cls`` from their option texts: field -> tuple of values, or None where not given.

    Each value is checked by constructing ``cls`` with it (the config's own
    validation, naming the flag).
    """
    from texval.kit.axes import parse_axis

    out = {}
    for f, o in options(cls):
        if o.sweep is None or o.shared:
            continue
        text = texts.get(f.name)
        if o.sweep == "single":
            out[f.name] = text
            continue
        if text is None:
            text = o.sweep_default
        if text is None:
            out[f.name] = None if o.axis_parse is None else tuple(o.axis_parse(None))
            continue
        if o.axis_parse is not None:
            vals = list(o.axis_parse(text))
        else:
            kind = o.kind if o.kind in (int, float) else str
            vals = parse_axis(o.flag, text, kind, o.all_choices)
        out[f.name] = tuple(vals)
    return out


def check_axis_values(cls, axes: dict) -> None:
    """Construct ``cls`` with each axis value alone: its validation refuses a bad one, naming the flag."""
    for name, vals in axes.items():
        if not isinstance(vals, tuple):
            continue
        for v in vals:
            if v is not None:
                cls(**{name: v})


def fields_dict(cfg) -> dict:
    """``dataclasses.asdict`` of a config, or its ``to_dict()``."""
    return cfg.to_dict() if hasattr(cfg, "to_dict") else dataclasses.asdict(cfg)


class Combined:
    """One settings object over several configs (the forward renderer's duck-typed settings).

    Attributes resolve in the configs' order; :meth:`to_dict` is the union of
    their ``to_dict()`` in that order; :meth:`with_` replaces fields in the
    config that declares them. Two Combined with equal parts are equal (and
    hash alike), and it pickles (Dask).
    """

    __slots__ = ("parts",)

    def __init__(self, *parts):
        object.__setattr__(self, "parts", tuple(parts))

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        for p in object.__getattribute__(self, "parts"):
            if hasattr(p, name):
                return getattr(p, name)
        raise AttributeError(name)

    def __setattr__(self, name, value):
        raise AttributeError("Combined is read-only; use with_()")

    def __getstate__(self):
        return self.parts

    def __setstate__(self, state):
        object.__setattr__(self, "parts", tuple(state))

    def __eq__(self, other):
        return isinstance(other, Combined) and self.parts == other.parts

    def __hash__(self):
        return hash(self.parts)

    def __repr__(self):
        return f"Combined{self.parts!r}"

    def to_dict(self) -> dict:
        d = {}
        for p in self.parts:
            d.update(fields_dict(p))
        return d

    def with_(self, **kw) -> "Combined":
        parts = []
        left = dict(kw)
        for p in self.parts:
            names = {f.name for f in dataclasses.fields(p)}
            mine = {k: v for k, v in left.items() if k in names}
            for k in mine:
                left.pop(k)
            parts.append(dataclasses.replace(p, **mine) if mine else p)
        if left:
            raise TypeError(f"no config has the field(s) {', '.join(left)}")
        return Combined(*parts)

    def part(self, cls):
        for p in self.parts:
            if isinstance(p, cls):
                return p
        raise KeyError(cls.__name__)
