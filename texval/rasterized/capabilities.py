"""What a backend can do, in the rasterized layer's own words, and the check of a requirement against it.

A backend declares :class:`Capabilities`: the light types it renders,
the maps it makes, the filter kernels and bias modes of its shadow lookups
and the reflection lookups it has, each a frozenset of the words below,
plus, for each word it lacks, the reason in one sentence for users, and
the combinations it cannot do although it has each part (three.js's VSM
shadows of point lights). Nothing here names a technique: a technique
states what one of its variants needs as a :class:`Requirement` (a tuple of
``(kind, word)`` atoms, in the order they are checked, and the reason of a
variant the technique itself does not do), and :func:`check` answers with a
:class:`Support` carrying the first missing capability's reason.

Vocabulary (:data:`VOCABULARY`)
    ``light``: ``spot``, ``directional``, ``point`` (delta lights) and the
    area shapes ``rect``, ``disk``, ``sphere``: the light types the backend
    renders and casts shadows from.
    ``map``: ``shadow-2d`` (a perspective or orthographic depth map),
    ``shadow-cube`` (a point light's cube of depth maps),
    ``shadow-cascades``, ``shadow-moments``, ``area`` (perspective depth
    maps from points of an area light's plane), ``light-map`` (a baked
    irradiance texture in the shading pass), ``ibl-prefilter`` (a
    prefiltered environment cube for image-based lighting), ``opacity``
    (opacity maps cut out surfaces in the shaded image), ``specular``
    (specular maps on the scene format's glossy BRDF).
    ``filter``: the filter kernels of the backend's shadow lookup, in its
    own words (moderngl: ``none``, ``pcf3``, ``pcf5``, ``hw``,
    ``depth-bilinear``, ``vsm``, ``evsm``, ``msm``; three.js: its shadow
    types).
    ``bias_mode``: ``constant``, ``receiver-plane``, ``adaptive``.
    ``reflection``: ``cube``, ``sphere``, ``box`` (box-projected cube).
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: The kinds of capability and their fields of :class:`Capabilities`.
KINDS = {"light": "lights", "map": "maps", "filter": "filters", "bias_mode": "bias_modes", "reflection": "reflections"}

#: The words of each kind that the rasterized layer defines (a backend's filters are its own words).
VOCABULARY = {
    "light": ("spot", "directional", "point", "rect", "disk", "sphere"),
    "map": ("shadow-2d", "shadow-cube", "shadow-cascades", "shadow-moments", "area", "light-map", "ibl-prefilter", "opacity", "specular"),
    "bias_mode": ("constant", "receiver-plane", "adaptive"),
    "reflection": ("cube", "sphere", "box"),
}


@dataclass(frozen=True)
class Support:
    """Whether a backend does a variant (truthy), with the reason in one sentence when it does not."""

    ok: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


@dataclass(frozen=True)
class Capabilities:
    """What one backend can do (see the module docstring for the words).

    Attributes
    ----------
    title : str
        The backend's name in generic reasons (``three.js``).
    lights, maps, filters, bias_modes, reflections : frozenset of str
        The words of each kind the backend has.
    missing : dict
        ``(kind, word) -> reason`` for words it lacks; a word without one
        gets ``"{title} has no {word} {kind}"``.
    conflicts : tuple
        ``(frozenset of (kind, word), reason)``: combinations the backend
        cannot do although it has each part.
    """

    title: str
    lights: frozenset = frozenset()
    maps: frozenset = frozenset()
    filters: frozenset = frozenset()
    bias_modes: frozenset = frozenset()
    reflections: frozenset = frozenset()
    missing: dict = field(default_factory=dict)
    conflicts: tuple = ()

    def __post_init__(self):
        for kind, name in KINDS.items():
            words = getattr(self, name)
            object.__setattr__(self, name, frozenset(words))
            bad = [w for w in words if kind in VOCABULARY and w not in VOCABULARY[kind]]
            if bad:
                raise ValueError(f"{self.title}: {bad[0]!r} is not a {kind} word ({', '.join(VOCABULARY[kind])})")
        for kind, _ in self.missing:
            if kind not in KINDS:
                raise ValueError(f"{self.title}: {kind!r} is not a capability kind ({', '.join(KINDS)})")

    def has(self, kind: str, word: str) -> bool:
        """Whether the backend has ``word`` of ``kind``."""
        return word in getattr(self, KINDS[kind])

    def reason(self, kind: str, word: str) -> str:
        """Why the backend lacks ``word`` of ``kind``."""
        return self.missing.get((kind, word), f"{self.title} has no {word} {kind}")

    def without(self, kind: str, word: str, reason: str) -> "Capabilities":
        """The same capabilities less ``word`` of ``kind``, lacking it for ``reason``."""
        from dataclasses import replace

        name = KINDS[kind]
        return replace(self, **{name: getattr(self, name) - {word}}, missing={**self.missing, (kind, word): reason})


@dataclass(frozen=True)
class Requirement:
    """What a variant of a technique needs: capability atoms ``(kind, word)``, checked in order.

    ``refused`` is the technique's own reason when it does not do the variant
    on any backend (asked after the capabilities, so a backend's own lack is
    named first).
    """

    needs: tuple = ()
    refused: str | None = None

    def __post_init__(self):
        for atom in self.needs:
            if not (isinstance(atom, tuple) and len(atom) == 2 and atom[0] in KINDS):
                raise ValueError(f"a requirement is a (kind, word) pair with kind one of {', '.join(KINDS)}, got {atom!r}")
        object.__setattr__(self, "needs", tuple(self.needs))

    def plus(self, *atoms) -> "Requirement":
        """The requirement with more atoms (None atoms left out)."""
        return Requirement(self.needs + tuple(a for a in atoms if a is not None), self.refused)


def check(caps: Capabilities, req: Requirement) -> Support:
    """Whether ``caps`` meets ``req``: the first missing atom's reason, a conflict's, or the technique's own refusal."""
    for kind, word in req.needs:
        if not caps.has(kind, word):
            return Support(False, caps.reason(kind, word))
    atoms = set(req.needs)
    for combo, reason in caps.conflicts:
        if combo <= atoms:
            return Support(False, reason)
    if req.refused:
        return Support(False, req.refused)
    return Support(True)


def splitting_kinds(caps: Capabilities, req: Requirement) -> list[str]:
    """The kinds absent from ``req`` on which ``caps``'s answer for it depends (a conflict that holds ``req``'s
    atoms and one word of such a kind): the support matrix splits the variant by them."""
    atoms = set(req.needs)
    kinds = []
    for combo, _ in caps.conflicts:
        rest = combo - atoms
        if len(rest) == 1 and len(combo & atoms) == len(combo) - 1:
            (kind, _w), = rest
            if kind not in kinds and not any(a[0] == kind for a in atoms):
                kinds.append(kind)
    return kinds
