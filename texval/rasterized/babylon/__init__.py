"""Babylon.js (9, npm ``babylonjs`` UMD) in headless Chromium as a texval backend.

* :class:`BabylonRenderer` -- ``render(scene, config, lights=[...]) -> Frame``.
* :class:`BabylonShadowConfig` -- Babylon's ShadowGenerator settings.
* ``render_reflection`` -- Babylon's ReflectionProbe cube and box-projected reflections (emissive scenes).
* ``render_ibl`` -- Babylon's image-based lighting: HDRFiltering over a ReflectionProbe, a PBRMaterial at metallic 1.
* :data:`CAPABILITIES` -- what the backend can do, with the reason for what it cannot.

Playwright and the browser load only when a session starts.
"""

from __future__ import annotations

from texval.rasterized.babylon.config import (
    BABYLON_DEFAULTS,
    FILTERS,
    QUALITIES,
    REFLECTION_UNSUPPORTED,
    BabylonShadowConfig,
)
from texval.rasterized.capabilities import Capabilities

AREA_REASON = "Babylon.js's ShadowGenerator casts shadows from point-like lights only (spot, point, directional)"
#: What the babylon backend can do, with the reason for what it cannot (its filters are Babylon's own).
CAPABILITIES = Capabilities(
    "Babylon.js",
    lights=("spot", "directional", "point"),
    maps=("shadow-2d", "shadow-cube", "ibl-prefilter"),  # ibl-prefilter: HDRFiltering over a ReflectionProbe, PBRMaterial
    filters=FILTERS,
    reflections=("cube", "box"),  # a float, linear-space ReflectionProbe; box: its boundingBoxSize / boundingBoxPosition
    missing={
        **{("light", t): AREA_REASON for t in ("rect", "disk", "sphere")},
        ("map", "area"): AREA_REASON,
        **{("reflection", m): why for m, why in REFLECTION_UNSUPPORTED.items()},
        ("map", "opacity"): "not implemented for babylon: its StandardMaterial opacityTexture / alpha test is not wired",
        ("map", "specular"): "Babylon's StandardMaterial specularTexture scales a Blinn-Phong highlight, not the format's "
                             "(1 - s) albedo / pi + s GGX mix, so the comparison would measure the BRDF, not the map",
        ("map", "light-map"): "not implemented for babylon: StandardMaterial.lightmapTexture could take texval's bake, which "
                              "only moderngl reads",
    },
)


def __getattr__(name):
    if name == "BabylonRenderer":
        from texval.rasterized.babylon.renderer import BabylonRenderer

        return BabylonRenderer
    raise AttributeError(name)


__all__ = ["BABYLON_DEFAULTS", "FILTERS", "QUALITIES", "CAPABILITIES", "BabylonRenderer", "BabylonShadowConfig"]
