"""Sweep axes: comma lists (``0,1e-4,1e-3``) and spaced ranges.

``log:START:STOP:N``
    N values spaced evenly in log10 from START to STOP inclusive
    (``numpy.geomspace``); START and STOP must be both positive or both
    negative (``log:-1e-4:-1e-1:4`` is -1e-4, -1e-3, -1e-2, -1e-1: for
    settings whose sign is a direction, such as three.js's ``shadow.bias``;
    a config that takes only positive values still refuses them).
``lin:START:STOP:N``
    N values spaced evenly from START to STOP inclusive (``numpy.linspace``).
"""

from __future__ import annotations

import math

import numpy as np

from texval.errors import OptionError


def _number(option: str, text: str, kind):
    try:
        v = kind(text)
    except ValueError:
        raise OptionError(option, f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if kind is float and not math.isfinite(v):
        raise OptionError(option, f"{text!r} is not a finite number")
    return v


def parse_axis(option: str, text: str, kind=float, choices=None) -> list:
    """Parse one axis option into a list of values.

    Parameters
    ----------
    option : str
        The option's name, for error messages (``--bias``).
    text : str
        A comma list or a ``log:``/``lin:`` range.
    kind : type
        ``float``, ``int`` or ``str``.
    choices : sequence of str, optional
        Allowed values for a ``str`` axis.

    Raises
    ------
    OptionError
        Naming the option and what was wrong.
    """
    text = text.strip()
    if not text:
        raise OptionError(option, "is empty")
    if text.startswith(("log:", "lin:")):
        if kind is str:
            raise OptionError(option, "takes a comma list, not a range")
        parts = text.split(":")
        if len(parts) != 4:
            raise OptionError(option, f"{text!r}: a range is {parts[0]}:START:STOP:N")
        a = _number(option, parts[1], float)
        b = _number(option, parts[2], float)
        n = _number(option, parts[3], int)
        if n < 1:
            raise OptionError(option, f"{text!r}: N must be at least 1")
        if parts[0] == "log":
            if not ((a > 0 and b > 0) or (a < 0 and b < 0)):
                raise OptionError(option, f"{text!r}: a log range needs START and STOP of one sign, neither 0")
            vals = np.geomspace(a, b, n)  # numpy keeps the sign of two negative ends
        else:
            vals = np.linspace(a, b, n)
        out = [float(v) for v in vals]
        if kind is int:
            if any(v != int(v) for v in out):
                raise OptionError(option, f"{text!r} does not give integers")
            out = [int(v) for v in out]
        return _unique(option, out)
    items = [t.strip() for t in text.split(",")]
    if any(not t for t in items):
        raise OptionError(option, f"{text!r} has an empty item")
    if kind is str:
        if choices is not None:
            bad = [t for t in items if t not in choices]
            if bad:
                raise OptionError(option, f"{bad[0]!r} is not one of {', '.join(choices)}")
        return _unique(option, items)
    return _unique(option, [_number(option, t, kind) for t in items])


def _unique(option, values):
    seen = []
    for v in values:
        if v in seen:
            raise OptionError(option, f"value {v!r} appears twice")
        seen.append(v)
    return seen
