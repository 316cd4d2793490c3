"""The validation kit both scene readers use: one vocabulary for one fault.

The TOML reader (:mod:`texval.scenes.toml_reader`) and the glTF reader
(:mod:`texval.scenes.gltf`) check their files key by key with the methods of
:class:`Checker`, so the same fault reads the same in both; every refusal is
one :class:`~texval.errors.SceneError` line ``FILE: key.path: what``.

==========================  ==============================================================
fault                       words
==========================  ==============================================================
a key is absent             ``required key is missing``
an unknown key              ``unknown key; did you mean 'x'?`` (else the known keys)
a wrong type                ``must be <what>, got <type>``; the type is one of ``a
                            boolean``, ``an integer``, ``a number``, ``a string``, ``an
                            array of N``, ``null`` and the format's own word for a
                            key/value container (``a table`` in TOML, ``a JSON object``
                            in glTF)
a fixed-length array        ``must be N numbers, got <type>`` (``... at index i`` for an
                            element)
not finite                  ``must be finite, got inf`` (``... at index i``)
out of range                ``must be in [lo, hi), got x`` (interval notation, ``inf`` for
                            no bound); ``every value must be in ...`` for an array;
                            integers ``must be in lo..hi`` or ``must be at least lo``
an unknown name             ``unknown <what> 'x' (one of 'a', 'b'); did you mean 'a'?``
the file                    ``scene file not found``, ``cannot read the scene file: ...``,
                            ``not UTF-8 text: ...``, ``TOML/JSON syntax error: ...``
==========================  ==============================================================

Schema libraries (pydantic's strict mode, jsonschema) were weighed and not
used: their errors name the failed schema rule, not the reader's key path
with the numbers that make the line actionable (``every value must be in
[0, 1], got 1.2 at index 2``), and the readers check relations between keys
(a light's range against the scene, a cone angle against another) that a
schema cannot state.
"""

from __future__ import annotations

import difflib
import logging
import math
from pathlib import Path
from typing import NoReturn

import numpy as np

from texval.errors import SceneError

__all__ = [
    "Checker",
    "type_name",
    "is_int",
    "is_number",
    "sub_key",
    "interval",
    "suggest",
    "quoted",
]

def type_name(v, table: str = "a table") -> str:
    """The words for the type of a parsed value (``table``: the format's word for a mapping)."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return f"an array of {len(v)}"
    if isinstance(v, dict):
        return table
    return f"a {type(v).__name__}"


def is_int(v) -> bool:
    """An integer, not a boolean."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v) -> bool:
    """An integer or a float, not a boolean."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def sub_key(prefix: str, key) -> str:
    """The key path of ``key`` below ``prefix``: ``a.b``, ``a[2]``, or ``key`` at the top."""
    if isinstance(key, int):
        return f"{prefix}[{key}]"
    return f"{prefix}.{key}" if prefix else str(key)


def interval(lo, hi, lo_open: bool, hi_open: bool) -> str:
    """Interval notation, ``inf`` for a missing bound: ``[0, 1]``, ``(0, inf)``."""
    a = "-inf" if lo is None else f"{lo:g}"
    b = "inf" if hi is None else f"{hi:g}"
    return ("(" if lo_open or lo is None else "[") + f"{a}, {b}" + (")" if hi_open or hi is None else "]")


def quoted(options) -> str:
    """``'a', 'b', 'c'``."""
    return ", ".join(f"'{o}'" for o in options)


def suggest(word: str, known) -> str:
    """``did you mean 'x'?`` for the nearest of ``known``, else the list of them."""
    close = difflib.get_close_matches(word, list(known), n=1)
    if close:
        return f"did you mean '{close[0]}'?"
    return "known keys: " + quoted(known)


def _in(x, lo, hi, lo_open, hi_open) -> bool:
    ok = True
    if lo is not None:
        ok &= x > lo if lo_open else x >= lo
    if hi is not None:
        ok &= x < hi if hi_open else x <= hi
    return ok


def _float(x) -> float:
    try:
        return float(x)
    except OverflowError:  # an integer beyond the float range
        return math.inf


class Checker:
    """Value checks that fail with one ``FILE: key.path: what`` line.

    ``TABLE`` is the format's word for a mapping (``a table``, ``a JSON
    object``). Subclasses read one file format each.
    """

    TABLE = "a table"
    #: Where warnings are logged.
    LOG = logging.getLogger("texval.scenes")

    def __init__(self, path: Path):
        self.path = Path(path)
        self.file = str(path)
        self.base = self.path.resolve().parent
        self.warnings: list[str] = []

    # -- reporting ------------------------------------------------------------

    def fail(self, key: str, message: str) -> NoReturn:
        raise SceneError(self.file, key, message)

    def warn(self, key: str, message: str) -> None:
        text = f"{self.file}: {key}: {message}" if key else f"{self.file}: {message}"
        self.warnings.append(text)
        self.LOG.warning("%s", text)

    def tname(self, v) -> str:
        return type_name(v, self.TABLE)

    # -- the file ---------------------------------------------------------------

    def read_bytes(self) -> bytes:
        try:
            return self.path.read_bytes()
        except FileNotFoundError:
            self.fail("", "scene file not found")
        except OSError as e:
            self.fail("", f"cannot read the scene file: {e}")

    # -- keys -------------------------------------------------------------------

    def table(self, v, key) -> dict:
        if not isinstance(v, dict):
            self.fail(key, f"must be {self.TABLE}, got {self.tname(v)}")
        return v

    def require(self, tbl: dict, prefix: str, *keys: str, why: str = "") -> None:
        """Each of ``keys`` is in ``tbl``; ``why`` is added to the message."""
        for k in keys:
            if k not in tbl:
                self.fail(sub_key(prefix, k), "required key is missing" + (f" ({why})" if why else ""))

    def keys(self, tbl: dict, prefix: str, known, required=(), context: str = "") -> None:
        """No key outside ``known`` (with the nearest as a hint), every one of ``required``."""
        for k in tbl:
            if k not in known:
                hint = suggest(k, known)
                where = "" if hint.startswith("did you mean") else context
                self.fail(sub_key(prefix, k), f"unknown key{where}; {hint}")
        self.require(tbl, prefix, *required)

    def choice(self, v, key: str, options, what: str) -> str:
        """A string naming one of ``options``."""
        t = self.string(v, key)
        if t not in options:
            close = difflib.get_close_matches(t, list(options), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            self.fail(key, f"unknown {what} '{t}' (one of {quoted(options)}){hint}")
        return t

    # -- values -----------------------------------------------------------------

    def string(self, v, key) -> str:
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {self.tname(v)}")
        return v

    def boolean(self, v, key) -> bool:
        if not isinstance(v, bool):
            self.fail(key, f"must be true or false, got {self.tname(v)}")
        return v

    def integer(self, v, key, lo=None, hi=None) -> int:
        if not is_int(v):
            self.fail(key, f"must be an integer, got {self.tname(v)}")
        if hi is None and lo is not None and v < lo:
            self.fail(key, f"must be at least {lo}, got {v}")
        if hi is not None and not lo <= v <= hi:
            self.fail(key, f"must be in {lo}..{hi}, got {v}")
        return int(v)

    def number(self, v, key, lo=None, hi=None, lo_open=False, hi_open=False, what="a number") -> float:
        """A finite number in the interval; ``what`` names the expected value in a type fault."""
        if not is_number(v):
            self.fail(key, f"must be {what}, got {self.tname(v)}")
        x = _float(v)
        if not math.isfinite(x):
            self.fail(key, f"must be finite, got {x:g}")
        if not _in(x, lo, hi, lo_open, hi_open):
            self.fail(key, f"must be in {interval(lo, hi, lo_open, hi_open)}, got {x:g}")
        return x

    def numbers(self, v, key, n, lo=None, hi=None, lo_open=False, hi_open=False, what=None) -> np.ndarray:
        """An array of ``n`` finite numbers in the interval, as float64."""
        what = what or f"{n} numbers"
        if not isinstance(v, list) or len(v) != n:
            self.fail(key, f"must be {what}, got {self.tname(v)}")
        for i, x in enumerate(v):
            if not is_number(x):
                self.fail(key, f"must be {what}, got {self.tname(x)} at index {i}")
        out = []
        for i, x in enumerate(v):
            xf = _float(x)
            if not math.isfinite(xf):
                self.fail(key, f"must be finite, got {xf:g} at index {i}")
            if not _in(xf, lo, hi, lo_open, hi_open):
                self.fail(key, f"every value must be in {interval(lo, hi, lo_open, hi_open)}, got {xf:g} at index {i}")
            out.append(xf)
        return np.array(out, dtype=np.float64)
