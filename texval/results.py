"""The typed result every backend returns.

Images are numpy arrays in image order (row 0 at the top), linear float32
unless stated. Depths are the contract's light-space depth w in metres
(see :mod:`texval.conventions`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class LightFrame:
    """Per-light output of a backend.

    Attributes
    ----------
    index : int
        The light's 0-based index in the scene file.
    type : str
        ``spot``, ``point`` or ``directional``; ``rect``, ``disk`` or
        ``sphere`` for an area light.
    visibility : ndarray, shape (H, W), float32
        Shadow factor in [0, 1] (1 = lit). For the reference, V* in {0, 1}
        from an exact ray test at the pixel centre; for an area light the
        light-weighted visible fraction in [0, 1]
        (:mod:`texval.reference.area`), with ``extra["stderr"]`` (its
        standard error, (H, W) float32), ``extra["samples"]`` (light
        samples per pixel) and ``extra["batches"]`` (the error's degrees of
        freedom are ``batches - 1``).
    receivers : ndarray, shape (H, W), bool, or None
        Receiver pixels (reference only): the pixel sees a surface whose
        geometric normal faces the light and, for a spot, lies in its cone.
    depth : ndarray, shape (H, W), float32, or None
        Light-space depth w of the pixel's surface point (metres).
    stored_depth : ndarray, shape (H, W), float32, or None
        Raster only: w' read from the shadow map at the nearest texel (the
        value the ``none`` filter compares against).
    texel_world : ndarray, shape (H, W), float32, or None
        World width of one shadow-map texel at the pixel's depth,
        perpendicular to the light's view axis (or cube face axis); None
        where no shadow map of texval's made the image (``texval score``).
    status : str
        ``ok`` or ``unsupported``.
    reason : str
        Why the light is unsupported.
    pass_ms : float or None
        Cost of this light's depth pass (raster) in milliseconds; None for
        an image rendered elsewhere (``texval score``).
    extra : dict
        Backend-specific per-light images (e.g. cube face index).
    """

    index: int
    type: str
    visibility: np.ndarray | None
    receivers: np.ndarray | None = None
    depth: np.ndarray | None = None
    stored_depth: np.ndarray | None = None
    texel_world: np.ndarray | None = None
    status: str = "ok"
    reason: str = ""
    pass_ms: float | None = 0.0
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Frame:
    """One rendering of a scene by one backend.

    Attributes
    ----------
    backend : str
        ``reference``, ``moderngl`` or ``pyrender``.
    position : ndarray, shape (H, W, 3), float64
        World position of the surface at each pixel centre; NaN where the
        pixel sees nothing.
    normal : ndarray, shape (H, W, 3), float32
        Geometric normal (reference) or interpolated normal (raster).
    object_id : ndarray, shape (H, W), int32
        Index of the object in the scene file; -1 where nothing is seen.
    shaded : ndarray, shape (H, W, 3), float32, or None
        Linear radiance, W/(m^2 sr), direct light only.
    lights : tuple of LightFrame
    timing_ms : dict of str -> float
    meta : dict
        Settings echoed, the Mitsuba variant, versions.
    """

    backend: str
    position: np.ndarray
    normal: np.ndarray
    object_id: np.ndarray
    shaded: np.ndarray | None
    lights: tuple
    timing_ms: dict
    meta: dict

    def light(self, index: int) -> LightFrame:
        for lf in self.lights:
            if lf.index == index:
                return lf
        raise KeyError(index)
