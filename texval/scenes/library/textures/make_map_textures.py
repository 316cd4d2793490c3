"""Generate the textures of the light-map, opacity-map and specular-map scenes.

Run once from anywhere::

    python texval/scenes/library/textures/make_map_textures.py

Deterministic (numpy arithmetic only). Writes, next to this script:

========================  ===================================================
``fence_opacity.png``     256 x 128 8-bit grey, linear data: 1 (opaque) on
                          eight vertical slats and two rails, 0 in the gaps
                          between them (the fence of ``fence``)
``fence_albedo.png``      256 x 128 sRGB: weathered-wood brown with a soft
                          vertical grain
``specular_map.png``      128 x 128 8-bit grey, linear data: a smooth 2 x 2
                          pattern between 0.05 and 0.95 (the specular map of
                          ``specular_tiles``)
``tiles_albedo.png``      128 x 128 sRGB: a smooth blue-to-sand gradient
========================  ===================================================

The specular map and the albedo are deliberately smooth (features of many
pixels on screen), so that what the comparison measures is the BRDF and the
map lookup, not texture aliasing; the fence's opacity is binary, the hard
case of alpha testing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent


def fence_opacity() -> np.ndarray:
    h, w = 128, 256
    x = np.arange(w)[None, :] + 0.5
    y = np.arange(h)[:, None] + 0.5
    slats = (x % 32.0) < 20.0
    rails = ((y > 22) & (y < 34)) | ((y > 90) & (y < 102))
    return np.where(slats | rails, 255, 0).astype(np.uint8)


def fence_albedo() -> np.ndarray:
    h, w = 128, 256
    x = np.arange(w)[None, :] / w
    y = np.arange(h)[:, None] / h
    grain = 0.85 + 0.15 * np.sin(2 * np.pi * 3 * x + 0.5 * np.sin(2 * np.pi * y))
    base = np.array([150.0, 105.0, 60.0])
    return np.clip(base * grain[..., None] * np.ones((h, w, 1)), 0, 255).astype(np.uint8)


def specular_map() -> np.ndarray:
    n = 128
    u = (np.arange(n)[None, :] + 0.5) / n
    v = (np.arange(n)[:, None] + 0.5) / n
    s = 0.5 + 0.45 * np.sin(2 * np.pi * u) * np.cos(2 * np.pi * v)
    return np.rint(s * 255).astype(np.uint8)


def tiles_albedo() -> np.ndarray:
    n = 128
    u = (np.arange(n)[None, :, None] + 0.5) / n
    v = (np.arange(n)[:, None, None] + 0.5) / n
    a = np.array([70.0, 110.0, 180.0])
    b = np.array([215.0, 190.0, 140.0])
    t = 0.5 * (u + v)
    return np.clip(a * (1 - t) + b * t, 0, 255).astype(np.uint8)


def main() -> None:
    Image.fromarray(fence_opacity(), "L").save(HERE / "fence_opacity.png")
    Image.fromarray(fence_albedo(), "RGB").save(HERE / "fence_albedo.png")
    Image.fromarray(specular_map(), "L").save(HERE / "specular_map.png")
    Image.fromarray(tiles_albedo(), "RGB").save(HERE / "tiles_albedo.png")


if __name__ == "__main__":
    main()
