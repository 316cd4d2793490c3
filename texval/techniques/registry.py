"""The techniques, in order: one line each (a new technique is a folder plus a line here).

The order is the order of the result's keys and ``images`` entries, of the
report's sections, of the sweep's units and of the command line's option
groups.
"""

from __future__ import annotations

from texval.techniques.area_shadow import TECHNIQUE as AREA_SHADOW
from texval.techniques.ibl import TECHNIQUE as IBL
from texval.techniques.light_map import TECHNIQUE as LIGHT_MAP
from texval.techniques.opacity_map import TECHNIQUE as OPACITY_MAP
from texval.techniques.reflection_map import TECHNIQUE as REFLECTION_MAP
from texval.techniques.shadow_map import TECHNIQUE as SHADOW_MAP
from texval.techniques.specular_map import TECHNIQUE as SPECULAR_MAP

TECHNIQUES = (
    SHADOW_MAP,
    REFLECTION_MAP,
    SPECULAR_MAP,
    OPACITY_MAP,
    LIGHT_MAP,
    AREA_SHADOW,
    IBL,
)


def technique(name: str):
    """The registered technique ``name`` (KeyError otherwise)."""
    for t in TECHNIQUES:
        if t.name == name:
            return t
    raise KeyError(name)


def option_groups() -> list:
    """Every technique's config classes, each once, in registry order."""
    out = []
    for t in TECHNIQUES:
        for c in t.configs:
            if c not in out:
                out.append(c)
    return out
