"""Babylon.js (9, npm ``babylonjs`` UMD) in headless Chromium as a texval backend.

* :class:`BabylonRenderer` -- ``render(scene, config, lights=[...]) -> Frame``.
* :class:`BabylonShadowConfig` -- Babylon's ShadowGenerator settings.
* ``render_reflection`` -- Babylon's ReflectionProbe cube and box-projected reflections (emissive scenes).
* :data:`SUPPORT` -- what the backend supports, with the reason where not.

Playwright and the browser load only when a session starts.
"""

from __future__ import annotations

from texval.rasterized.babylon.config import BABYLON_DEFAULTS, FILTERS, QUALITIES, REFLECTION_UNSUPPORTED, BabylonShadowConfig

AREA_REASON = "Babylon.js's ShadowGenerator casts shadows from point-like lights only (spot, point, directional)"
SUPPORT = {
    "shadow_map": {"spot": True, "directional": True, "point": True, "area": AREA_REASON},
    "area_shadow": AREA_REASON,
    "reflection_map": {"cube": True, "box": True, **REFLECTION_UNSUPPORTED},
    "opacity_map": "not implemented for babylon: its StandardMaterial opacityTexture / alpha test is not wired",
    "specular_map": "Babylon's StandardMaterial specularTexture scales a Blinn-Phong highlight, not the format's "
                    "(1 - s) albedo / pi + s GGX mix, so the comparison would measure the BRDF, not the map",
    "light_map": "not implemented for babylon: StandardMaterial.lightmapTexture could take texval's bake, which only moderngl reads",
}


def __getattr__(name):
    if name == "BabylonRenderer":
        from texval.rasterized.babylon.renderer import BabylonRenderer

        return BabylonRenderer
    raise AttributeError(name)


__all__ = ["BABYLON_DEFAULTS", "FILTERS", "QUALITIES", "SUPPORT", "BabylonRenderer", "BabylonShadowConfig"]
