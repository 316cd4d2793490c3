"""three.js (r187) in headless Chromium as a texval backend.

Public API (what a backend registry needs):

* :class:`ThreejsRenderer` -- ``render(scene, config, lights=[...]) -> Frame``,
  ``render_reflection(scene, reflection_config, mirror) -> ReflectionFrame``,
  ``release()``; a context manager.
* :class:`ThreejsShadowConfig` -- three's settings (frozen, validated).
* :class:`ThreejsSession` -- the browser session (one per process), to share
  between renderers; a context manager.
* :data:`CAPABILITIES` -- what the backend can do, with the reason for what it cannot.

Heavy parts (Playwright, the browser) load only when a session starts.
"""

from __future__ import annotations

from texval.rasterized.capabilities import Capabilities
from texval.rasterized.threejs.config import (
    FLAGS,
    POINT_VSM_REASON,
    REFLECTION_UNSUPPORTED,
    SHADOW_SIDES,
    SHADOW_TYPES,
    THREE_DEFAULTS,
    ThreejsShadowConfig,
)

#: Why three.js measures no area-light shadows.
AREA_REASON = "three.js r187 has no shadows from area lights (RectAreaLight casts none)"
#: What the threejs backend can do, with the reason for what it cannot (the backend registry,
#: :mod:`texval.rasterized.backends`, reads it). Its filters are three's shadow types.
CAPABILITIES = Capabilities(
    "three.js",
    lights=("spot", "directional", "point"),
    maps=("shadow-2d", "shadow-cube", "ibl-prefilter"),  # ibl-prefilter: three's PMREMGenerator
    filters=SHADOW_TYPES,
    reflections=("cube",),
    missing={
        **{("light", t): AREA_REASON for t in ("rect", "disk", "sphere")},
        ("map", "area"): AREA_REASON,
        ("map", "opacity"): "shadows only: alphaMap + alphaTest (and three's alpha-tested depth material) are used for the "
                            "shadow factor of cut-out objects (always alpha-tested: --shadow-alpha off is impossible in r187); "
                            "the radiance comparison (images list) is not implemented for threejs",
        ("map", "specular"): "three's specularMap scales MeshPhongMaterial's Blinn-Phong highlight (specularIntensityMap a "
                             "MeshPhysicalMaterial's dielectric F0): neither is the format's (1 - s) albedo / pi + s GGX mix, so "
                             "the comparison would measure the BRDF, not the map",
        ("map", "light-map"): "not implemented for threejs: three's MeshLambertMaterial.lightMap could take texval's Mitsuba "
                              "bake, but only the moderngl pass reads the bake",
        **{("reflection", m): why for m, why in REFLECTION_UNSUPPORTED.items()},
    },
    conflicts=((frozenset({("map", "shadow-cube"), ("filter", "vsm")}), POINT_VSM_REASON),),
)


def __getattr__(name):  # lazy: the renderer and session import Playwright only when used
    if name == "ThreejsRenderer":
        from texval.rasterized.threejs.renderer import ThreejsRenderer

        return ThreejsRenderer
    if name == "ThreejsSession":
        from texval.rasterized.threejs.session import ThreejsSession

        return ThreejsSession
    raise AttributeError(name)


__all__ = ["FLAGS", "SHADOW_SIDES", "SHADOW_TYPES", "CAPABILITIES", "THREE_DEFAULTS", "ThreejsRenderer", "ThreejsSession", "ThreejsShadowConfig"]
