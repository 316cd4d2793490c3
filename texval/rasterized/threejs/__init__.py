"""three.js (r187) in headless Chromium as a texval backend.

Public API (what a backend registry needs):

* :class:`ThreejsRenderer` -- ``render(scene, config, lights=[...]) -> Frame``,
  ``render_reflection(scene, reflection_config, mirror) -> ReflectionFrame``,
  ``release()``; a context manager.
* :class:`ThreejsShadowConfig` -- three's settings (frozen, validated).
* :class:`ThreejsSession` -- the browser session (one per process), to share
  between renderers; a context manager.
* :data:`SUPPORT` -- what the backend supports, with the reason where not.

Heavy parts (Playwright, the browser) load only when a session starts.
"""

from __future__ import annotations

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
#: Technique support of the threejs backend (by technique name, light type or method, and shadow type):
#: ``True`` or the reason it is unsupported (the backend registry, :mod:`texval.rasterized.backends`, reads it).
SUPPORT = {
    "shadow_map": {
        "spot": True,
        "directional": True,
        "point": {"basic": True, "pcf": True, "vsm": POINT_VSM_REASON},
        "area": AREA_REASON,
    },
    "area_shadow": AREA_REASON,
    "reflection_map": {"cube": True, **REFLECTION_UNSUPPORTED},
    "opacity_map": "shadows only: alphaMap + alphaTest (and three's alpha-tested depth material) are used for the shadow factor "
                   "of cut-out objects (always alpha-tested: --shadow-alpha off is impossible in r187); the radiance comparison "
                   "(images list) is not implemented for threejs",
    "specular_map": "three's specularMap scales MeshPhongMaterial's Blinn-Phong highlight (specularIntensityMap a "
                    "MeshPhysicalMaterial's dielectric F0): neither is the format's (1 - s) albedo / pi + s GGX mix, so the "
                    "comparison would measure the BRDF, not the map",
    "light_map": "not implemented for threejs: three's MeshLambertMaterial.lightMap could take texval's Mitsuba bake, "
                 "but only the moderngl pass reads the bake",
    "ibl": {"cube": True, **REFLECTION_UNSUPPORTED},
}


def __getattr__(name):  # lazy: the renderer and session import Playwright only when used
    if name == "ThreejsRenderer":
        from texval.rasterized.threejs.renderer import ThreejsRenderer

        return ThreejsRenderer
    if name == "ThreejsSession":
        from texval.rasterized.threejs.session import ThreejsSession

        return ThreejsSession
    raise AttributeError(name)


__all__ = ["FLAGS", "SHADOW_SIDES", "SHADOW_TYPES", "SUPPORT", "THREE_DEFAULTS", "ThreejsRenderer", "ThreejsSession", "ThreejsShadowConfig"]
