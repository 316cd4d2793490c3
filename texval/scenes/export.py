"""``texval export SCENE DIR``: what another engine needs to render the same view.

:func:`export_scene` writes three files into a directory:

``scene.glb``
    The scene as binary glTF 2.0 (:func:`texval.scenes.gltf.write_glb`):
    geometry, the camera (with ``extras.resolution``), the lights
    (``KHR_lights_punctual``) and the materials, in metres.
``view.json``
    :func:`view_description`: the camera's view and projection matrices
    (row-major 4 x 4, float64, world space), the resolution, the
    pixel-centre convention, the depth conventions texval uses, and per
    light its position or direction, cone and power, in format 1's units.
``README.txt``
    A few lines on what to render for ``texval score``: one float EXR per
    light holding the shadow factor V (1 = lit) at the pixel centres, and
    optionally the shaded image.

The matrices are world-space (not camera-relative): an engine applies
``clip = P @ V @ [x, y, z, 1]`` to world points. texval itself rebases on
the camera in float64 before casting to float32 (see
:func:`texval.conventions.rebase`); an engine far from the origin should do
the same, which ``view.json`` says.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from texval.conventions import look_at_matrix, perspective_matrix
from texval.scenes.model import Scene

#: Version of the ``view.json`` layout.
VIEW_FORMAT = 1

#: The pixel-centre convention, in words (scene format 1, "camera").
PIXEL_CENTRES = (
    "pixel (i, j), column i from the left and row j from the top, is sampled at its centre: film coordinates "
    "((i + 0.5) / width, (j + 0.5) / height), i.e. normalised device coordinates x = 2 (i + 0.5) / width - 1, "
    "y = 1 - 2 (j + 0.5) / height; images are stored with row 0 at the top"
)

#: Light-space depth and the shadow test (results contract, "compare").
DEPTH_CONVENTIONS = {
    "light_space_depth_w": {
        "directional": "distance along the light's direction (metres)",
        "spot": "distance along the spot's axis (metres)",
        "point": "Euclidean distance to the light (metres)",
    },
    "shadow_test": "a fragment is lit when w <= w' + bias, w' the depth stored in the shadow map",
    "camera_clip": "OpenGL conventions: right-handed eye space looking down -z, clip z in [-w, w], window depth in [0, 1]",
}

#: What ``texval score`` reads (results contract, "Your own scenes and images"); its visibility rule is the one
#: :func:`texval.techniques.shadow_map.entry.light_entry` scores ``compare``'s rasterizers with (``texval.techniques.shadow_map.evaluate``).
SCORE_INPUT = {
    "visibility": "one image per light (texval score --visibility I=FILE): the shadow factor V in [0, 1], 1 = lit, "
                  "0 = in shadow, at the pixel centres, width x height, row 0 at the top; a float EXR (half or float, "
                  "one channel, or RGB/RGBA with equal R, G and B) or a 16-bit PNG read as value = q / 65535 (linear, "
                  "no sRGB curve). V >= 0.5 counts as lit. Only the reference's receiver pixels are scored, whatever "
                  "the others hold; NaN means the engine saw no surface there and is scored as lit (1), as texval "
                  "compare scores a pixel its rasterizer does not cover; +-inf and values outside [0, 1] are refused",
    "shaded": "optional (--shaded FILE): the shaded image, linear RGB radiance in W/(m^2 sr), float EXR (or 16-bit "
              "PNG as above); written and shown in report.html, not scored",
}


def _f(v) -> list[float]:
    return [float(x) for x in np.asarray(v, np.float64).ravel()]


def light_description(index: int, light) -> dict:
    """One light of ``view.json``: its type, placement and power in format 1's units."""
    d = {"index": index, "type": light.type, "casts_shadows": bool(light.casts_shadows)}
    if light.type == "directional":
        d.update(direction=_f(light.direction), irradiance=_f(light.irradiance), irradiance_unit="W/m^2")
        return d
    if hasattr(light, "position"):
        d["position"] = _f(light.position)
    if light.type == "spot":
        d.update(look_at=_f(light.look_at), axis=_f(light.axis), cutoff_deg=float(light.cutoff),
                 cone="hard: full intensity inside the half-angle cutoff, none outside")
    if hasattr(light, "intensity"):
        d.update(intensity=_f(light.intensity), intensity_unit="W/sr")
    for key in ("look_at", "size", "radius"):  # area lights (rect, disk, sphere)
        if key not in d and hasattr(light, key):
            v = getattr(light, key)
            d[key] = float(v) if np.ndim(v) == 0 else _f(v)
    if hasattr(light, "radiance"):
        d.update(radiance=_f(light.radiance), radiance_unit="W/(m^2 sr)")
    return d


def view_description(scene: Scene) -> dict:
    """The contents of ``view.json`` for ``scene`` (see the module docstring).

    Returns
    -------
    dict
        ``view_matrix`` and ``projection_matrix`` are lists of 4 rows of 4
        float64 numbers: ``clip = projection_matrix @ view_matrix @ [x, y, z, 1]``
        for a world point; the rest describes the conventions and lights.
    """
    cam = scene.camera
    view = look_at_matrix(cam.position, cam.look_at, cam.up)
    proj = perspective_matrix(cam.fov_y, cam.width / cam.height, cam.near, cam.far)
    return {
        "format": VIEW_FORMAT,
        "scene": scene.name,
        "units": "metres, degrees, linear RGB",
        "resolution": [cam.width, cam.height],
        "matrix_layout": "row-major 4x4 float64; column vectors: clip = projection_matrix @ view_matrix @ [x, y, z, 1]",
        "view_matrix": view.tolist(),
        "projection_matrix": proj.tolist(),
        "camera": {
            "position": _f(cam.position), "look_at": _f(cam.look_at), "up": _f(cam.up),
            "fov_y_deg": float(cam.fov_y), "aspect": cam.width / cam.height, "near": float(cam.near), "far": float(cam.far),
        },
        "pixel_centres": PIXEL_CENTRES,
        "precision": "texval subtracts the camera position in float64 before casting positions to float32; "
                     "do the same far from the origin",
        "depth": DEPTH_CONVENTIONS,
        "lights": [light_description(i, lt) for i, lt in enumerate(scene.lights)],
        "score_input": SCORE_INPUT,
    }


def readme_text(scene: Scene) -> str:
    """``README.txt``: what to render, and in which format, for ``texval score``."""
    cam = scene.camera
    lines = [
        f"texval export of scene {scene.name!r}",
        "",
        "scene.glb  the scene as glTF 2.0 (metres): geometry, camera, lights (KHR_lights_punctual), materials.",
        "view.json  the camera's view and projection matrices (row-major, world space), the pixel-centre and",
        "           depth conventions, and every light in texval's units.",
        "",
        f"Render the view at {cam.width} x {cam.height} pixels, sampling each pixel at its centre, no antialiasing.",
        "For each light I, write a float EXR (one channel, or RGB with equal channels, row 0 at the top) holding",
        "the shadow factor V in [0, 1] (1 = lit, 0 = in shadow) at each pixel's visible surface; V >= 0.5 counts",
        "as lit. Only pixels where texval's reference sees a surface facing the light are scored; write NaN (or 1)",
        "where your engine sees no surface: NaN is scored as lit, as texval compare scores its own rasterizers.",
        "A 16-bit PNG is read as V = q / 65535 (linear, no sRGB curve). Optionally write the shaded image",
        "(linear RGB radiance, float EXR); it is shown in the report, not scored.",
        "",
        "Then grade them against the ray-traced reference:",
        f"  texval score {scene.name if scene.source is None else scene.source} --visibility 0=V0.exr "
        + " ".join(f"--visibility {i}=V{i}.exr" for i in range(1, len(scene.lights)))
        + " [--shaded shaded.exr] --out results",
        "",
        "Lights:",
    ]
    for i, lt in enumerate(scene.lights):
        lines.append(f"  {i}: {lt.type}" + ("" if lt.casts_shadows else " (casts no shadows)"))
    return "\n".join(lines).rstrip() + "\n"


def _atomic_write(path: Path, data: bytes) -> None:
    from texval.kit.io import atomic_write

    atomic_write(path, data)


def export_scene(scene: Scene, out_dir) -> list[Path]:
    """Write ``scene.glb``, ``view.json`` and ``README.txt`` into ``out_dir`` (created if needed).

    Returns
    -------
    list of Path
        The three files, each written atomically.
    """
    from texval.scenes.gltf import write_glb

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    glb = write_glb(scene, out / "scene.glb")
    view = out / "view.json"
    from texval.kit.io import json_text

    _atomic_write(view, (json_text(view_description(scene), where="view.json", indent=2) + "\n").encode())
    readme = out / "README.txt"
    _atomic_write(readme, readme_text(scene).encode())
    return [glb, view, readme]
