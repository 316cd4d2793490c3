"""The shadow map's light selection: the delta lights a run measures (``--light``).

The session's :attr:`~texval.techniques.session.Session.lights` (the lights
its reference and raster frames are of) asks the registry's techniques
for it (:meth:`texval.techniques.base.TechniqueBase.select_lights`); the
shadow map answers with :func:`select_lights`.
"""

from __future__ import annotations

from texval.errors import OptionError
from texval.scenes.model import Scene, is_area_light


def select_lights(scene: Scene, light: int | None) -> list[int]:
    """Indices of the delta lights to measure: every one that casts shadows, or just ``light`` (checked).

    Area lights are left out: their shadows are the area-light technique's
    (``texval.techniques.area_shadow``), which selects them itself; a
    ``light`` naming one gives no delta light.

    Raises
    ------
    OptionError
        ``--light``: out of the scene's range, or a light that casts no shadows.
    """
    if light is not None:
        if not 0 <= light < len(scene.lights):
            raise OptionError("--light", f"scene {scene.name!r} has {len(scene.lights)} light(s); {light} is out of range")
        if not scene.lights[light].casts_shadows:
            raise OptionError("--light", f"light {light} of scene {scene.name!r} has casts_shadows = false")
        chosen = [light]
    else:
        chosen = [i for i, lt in enumerate(scene.lights) if lt.casts_shadows]
    return [i for i in chosen if not is_area_light(scene.lights[i])]
