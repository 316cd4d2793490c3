"""Which backend does which technique variant: each technique's requirements against each backend's capabilities.

A technique lists its variants (:meth:`~texval.techniques.base.TechniqueBase.variants`:
light types, methods) and what each needs
(:meth:`~texval.techniques.base.TechniqueBase.requires`, a
:class:`~texval.rasterized.capabilities.Requirement` in the rasterized
layer's words); a backend lists its
:class:`~texval.rasterized.capabilities.Capabilities`. Nothing is stored per
technique and backend: :func:`support` and :func:`support_matrix` (printed
by ``texval techniques``) compute it.
"""

from __future__ import annotations

from texval.rasterized.capabilities import KINDS, Support, check, splitting_kinds


def support(technique, backend, **variant) -> Support:
    """Whether ``backend`` (a :class:`~texval.rasterized.backends.Backend`) does ``technique``'s ``variant``."""
    return backend.check(technique.requires(**variant))


def supports_any(technique, backend) -> bool:
    """Whether ``backend`` does at least one of ``technique``'s variants."""
    return any(support(technique, backend, **v) for v in technique.variants())


def _label(variant: dict) -> str:
    return " / ".join(str(v) for v in variant.values())


def _rows(technique, backend) -> list[tuple[str, Support]]:
    """``(variant label, support)`` of one technique on one backend: a variant whose answer depends on a backend
    setting the technique does not choose (three.js's shadow type for point lights) is split by its words; when
    every variant fails for one reason, the one row ``all``."""
    caps = backend.capabilities()
    out = []
    for v in technique.variants():
        req = technique.requires(**v)
        base = check(caps, req)
        kinds = splitting_kinds(caps, req) if base else []
        if not kinds:
            out.append((_label(v) or "all", base))
            continue
        kind = kinds[0]
        for word in sorted(getattr(caps, KINDS[kind])):
            out.append((" / ".join(filter(None, (_label(v), word))), check(caps, req.plus((kind, word)))))
    if len(out) > 1 and not any(s for _, s in out) and len({s.reason for _, s in out}) == 1:
        return [("all", out[0][1])]
    return out


def support_matrix(techniques, backends) -> list[tuple[str, str, str, str]]:
    """Rows ``(technique, backend, variant, support)`` for every technique x backend (x variant).

    ``variant`` is the light type or method (and a backend's own word where
    its answer depends on one), ``all`` where a technique has no variants or
    every variant fails for one reason; ``support`` is ``yes`` or ``no:
    REASON``. ``backends``: the :class:`~texval.rasterized.backends.Backend`
    objects, in order.
    """
    return [(t.name, b.name, label, "yes" if s else f"no: {s.reason}")
            for t in techniques for b in backends for label, s in _rows(t, b)]
