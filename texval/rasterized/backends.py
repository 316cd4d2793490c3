"""The backend registry: every rasterizer texval measures, what it can do, and how to open it.

Each :class:`Backend` declares

* ``name`` and ``title``;
* ``opener``: the dotted path of its renderer class, imported only when the
  backend is used (``module:Class``);
* ``caps``: the dotted path of its :class:`~texval.rasterized.capabilities.Capabilities`
  (light types, maps, filter kernels, bias modes, reflection lookups, and
  the reason for each it lacks), in the rasterized layer's words: no
  technique is named here; each technique states what its variants need
  (:class:`~texval.rasterized.capabilities.Requirement`), and
  :meth:`Backend.check` (or :mod:`texval.techniques.support`, which
  prints the support matrix of ``texval techniques``) compares the two;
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
* ``sweep``: whether ``texval sweep`` takes it as a backend.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module

from texval.rasterized.capabilities import Capabilities, Requirement, Support, check
from texval.rasterized.config import FILTER_KERNELS


def load(path: str):
    """The object at ``module:name``."""
    mod, _, name = path.partition(":")
    return getattr(import_module(mod), name)


@dataclass(frozen=True)
class Backend:
    """One registered backend (see module docstring)."""

    name: str
    title: str
    opener: str
    caps: str
    config: str | None = None
    fixed: tuple = ()
    eager: bool = False
    sweep: bool = True
    needs_gl: bool = False
    #: The renderer times warm frames itself (compilation left out); else a caller renders an untimed frame first.
    self_warming: bool = False

    def capabilities(self) -> Capabilities:
        """What the backend can do (:mod:`texval.rasterized.capabilities`)."""
        return load(self.caps)

    def check(self, requirement: Requirement) -> Support:
        """Whether the backend meets ``requirement`` (a technique variant's needs), with the reason where not."""
        return check(self.capabilities(), requirement)

    def open(self, **kw):
        """A new renderer of this backend (moderngl: ``ctx=`` its GL context)."""
        return load(self.opener)(**kw)

    def config_class(self):
        return load(self.config) if self.config else None


#: moderngl: texval's own forward renderer has every capability texval implements, but sphere lights' maps.
MODERNGL_CAPABILITIES = Capabilities(
    "moderngl",
    lights=("spot", "directional", "point", "rect", "disk"),
    maps=("shadow-2d", "shadow-cube", "shadow-cascades", "shadow-moments", "area", "light-map", "ibl-prefilter", "opacity", "specular"),
    filters=FILTER_KERNELS,
    bias_modes=("constant", "receiver-plane", "adaptive"),
    reflections=("cube", "sphere", "box"),
    missing={("light", "sphere"): "texval's area-light maps are perspective maps from the light's plane (rect, disk); "
                                  "sphere lights are not implemented"},
)
#: The registry, in the order of ``--backend``'s choices.
BACKENDS = {
    "moderngl": Backend("moderngl", "moderngl", "texval.rasterized.shadows:ForwardRenderer",
                        "texval.rasterized.backends:MODERNGL_CAPABILITIES", needs_gl=True),
    "pyrender": Backend("pyrender", "pyrender", "texval.rasterized.pyrender_backend:PyrenderRenderer",
                        "texval.rasterized.pyrender_backend:CAPABILITIES",
                        fixed=("bias", "slope_bias", "normal_offset", "filter", "depth_format"), self_warming=True),
    "threejs": Backend("threejs", "three.js", "texval.rasterized.threejs:ThreejsRenderer", "texval.rasterized.threejs:CAPABILITIES",
                       config="texval.rasterized.threejs.config:ThreejsShadowConfig", eager=True, self_warming=True),
    "babylon": Backend("babylon", "Babylon.js", "texval.rasterized.babylon.renderer:BabylonRenderer", "texval.rasterized.babylon:CAPABILITIES",
                       config="texval.rasterized.babylon.config:BabylonShadowConfig", eager=True, self_warming=True),
}


def backend(name: str) -> Backend:
    """The registered backend ``name``; OptionError naming ``--backend`` otherwise."""
    from texval.errors import OptionError

    if name not in BACKENDS:
        raise OptionError("--backend", f"must be one of {', '.join(BACKENDS)}, got {name!r}")
    return BACKENDS[name]
