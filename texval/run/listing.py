"""``texval techniques``: which backend supports which technique, light type, method and filter, and why not
(each technique's requirements against each backend's capabilities, :mod:`texval.techniques.support`)."""

from __future__ import annotations


def support_lines() -> list[str]:
    """The support matrix as text lines: one per technique x backend (x light type / method / filter where they differ)."""
    from texval.rasterized.backends import BACKENDS
    from texval.techniques.registry import TECHNIQUES
    from texval.techniques.support import support_matrix

    rows = support_matrix(TECHNIQUES, BACKENDS.values())
    titles = {t.name: t.title for t in TECHNIQUES}
    w_t = max(len(t.name) for t in TECHNIQUES)
    w_b = max(len(r[1]) for r in rows)
    w_v = max(len(r[2]) for r in rows)
    out = [f"{'technique':<{w_t}}  {'backend':<{w_b}}  {'light / method / filter':<{w_v}}  support"]
    last = None
    for t, b, v, sup in rows:
        if t != last and last is not None:
            out.append("")
        last = t
        out.append(f"{t:<{w_t}}  {b:<{w_b}}  {v:<{w_v}}  {sup}")
    out.append("")
    out.append("techniques: " + "; ".join(f"{n} ({titles[n]})" for n in titles))
    return out
