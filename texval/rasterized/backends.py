"""The backend registry: every rasterizer texval measures, what it supports, and how to open it.

Each :class:`Backend` declares

* ``name`` and ``title``;
* ``opener``: the dotted path of its renderer class, imported only when the
  backend is used (``module:Class``);
* ``config``: the dotted path of its own settings class, or None when it
  renders with the techniques' configs (moderngl, pyrender); a backend
  config's options (three.js's ``--threejs-*``) are generated on the command
  line and apply only to that backend; its fields marked ``shared`` take
  the technique options of the same name (``--resolution``), and the
  techniques' forward-renderer options it has no field for are refused with
  it; in ``texval sweep`` its fields marked sweep axes (``--threejs-bias``,
  ...) are axes of that backend's units (and refused when it is not on the
  backend axis);
* ``fixed``: settings the backend cannot vary, reported as ``fixed``;
* ``eager``: open the renderer before anything else renders (a missing
  browser fails first);
* ``sweep``: whether ``texval sweep`` takes it as a backend;
* ``support``: a table per technique name: ``True``, or the reason it is
  unsupported, or a table per light type or method (and per filter or
  shadow type below it), read by :meth:`Backend.supports`.

``texval techniques`` prints the support matrix (:func:`support_matrix`).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module


def load(path: str):
    """The object at ``module:name``."""
    mod, _, name = path.partition(":")
    return getattr(import_module(mod), name)


@dataclass(frozen=True)
class Support:
    ok: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


@dataclass(frozen=True)
class Backend:
    """One registered backend (see module docstring)."""

    name: str
    title: str
    opener: str
    support_table: str
    config: str | None = None
    fixed: tuple = ()
    eager: bool = False
    sweep: bool = True
    needs_gl: bool = False
    #: The renderer times warm frames itself (compilation left out); else a caller renders an untimed frame first.
    self_warming: bool = False

    def table(self) -> dict:
        return load(self.support_table)

    def supports(self, technique: str, *keys) -> Support:
        """Whether the backend does ``technique`` (for the light type / method and filter in ``keys``), with the reason."""
        node = self.table().get(technique, f"{self.title} has no {technique}")
        for k in keys:
            if not isinstance(node, dict):
                break
            if k is None:
                continue
            node = node.get(k, True)
        if isinstance(node, dict):
            return Support(True)
        return Support(True) if node is True else Support(False, str(node))

    def open(self, **kw):
        """A new renderer of this backend (moderngl: ``ctx=`` its GL context)."""
        return load(self.opener)(**kw)

    def config_class(self):
        return load(self.config) if self.config else None


#: moderngl renders every technique texval implements.
MODERNGL_SUPPORT = {
    "shadow_map": {"spot": True, "directional": True, "point": True,
                   "area": "texval's moderngl shadow maps are for point-like lights (spot, point, directional); area lights are area_shadow's"},
    "reflection_map": {"cube": True, "sphere": True, "box": True},
    "specular_map": True,
    "opacity_map": True,
    "light_map": True,
    "area_shadow": {"rect": True, "disk": True,
                    "sphere": "texval's area-light maps are perspective maps from the light's plane (rect, disk); sphere lights are not implemented"},
    "ibl": {"cube": True, "box": True,
            "sphere": "--reflection sphere makes a sphere map for mirrors; image-based lighting prefilters cube maps (cube or box)"},
}
#: The registry, in the order of ``--backend``'s choices.
BACKENDS = {
    "moderngl": Backend("moderngl", "moderngl", "texval.rasterized.shadows:ForwardRenderer",
                        "texval.rasterized.backends:MODERNGL_SUPPORT", needs_gl=True),
    "pyrender": Backend("pyrender", "pyrender", "texval.rasterized.pyrender_backend:PyrenderRenderer",
                        "texval.rasterized.pyrender_backend:SUPPORT",
                        fixed=("bias", "slope_bias", "normal_offset", "filter", "depth_format"), self_warming=True),
    "threejs": Backend("threejs", "three.js", "texval.rasterized.threejs:ThreejsRenderer", "texval.rasterized.threejs:SUPPORT",
                       config="texval.rasterized.threejs.config:ThreejsShadowConfig", eager=True, self_warming=True),
    "babylon": Backend("babylon", "Babylon.js", "texval.rasterized.babylon.renderer:BabylonRenderer", "texval.rasterized.babylon:SUPPORT",
                       config="texval.rasterized.babylon.config:BabylonShadowConfig", eager=True, self_warming=True),
}


def backend(name: str) -> Backend:
    """The registered backend ``name``; OptionError naming ``--backend`` otherwise."""
    from texval.errors import OptionError

    if name not in BACKENDS:
        raise OptionError("--backend", f"must be one of {', '.join(BACKENDS)}, got {name!r}")
    return BACKENDS[name]


def _leaves(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, prefix + (k,))
    else:
        yield prefix, node


def support_matrix(techniques) -> list[tuple[str, str, str, str]]:
    """Rows ``(technique, backend, variant, support)`` for every technique name x backend.

    ``variant`` is the light type or method (and filter) where a table
    distinguishes them, else ``all``; ``support`` is ``yes`` or
    ``no: REASON``.
    """
    rows = []
    for t in techniques:
        for b in BACKENDS.values():
            node = b.table().get(t, f"{b.title} has no {t}")
            for keys, leaf in _leaves(node):
                variant = " / ".join(keys) if keys else "all"
                rows.append((t, b.name, variant, "yes" if leaf is True else f"no: {leaf}"))
    return rows
