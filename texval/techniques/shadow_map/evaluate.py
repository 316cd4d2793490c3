"""Shadow maps in ``texval compare``: the contract's ``lights`` entries, their images and the timings.

Each light that casts shadows (or ``--light``) is scored on the receiver
pixels the reference decides (:func:`texval.techniques.shadow_map.entry.light_entry`),
against one warm raster frame of the backend (the session's, shared with the
techniques that score the same frame). ``settings`` is what the backend
reports it rendered with (pyrender: its fixed settings); ``timing_ms`` gets
``reference`` (the exact visibility), ``raster`` (the whole frame) and the
backend's ``technique`` and ``startup``.

``texval score`` grades visibility images rendered elsewhere with the same
entry code: :func:`read_visibility` reads and checks one, and
:func:`external_frame` wraps them in a :class:`~texval.results.Frame` that
:func:`texval.techniques.shadow_map.entry.light_entry` scores exactly as a raster frame
(:data:`SCORE_CONVENTION`).

``shimmer_rate`` (directional lights, :func:`add_shimmer`): :func:`shimmer`
renders the reference and the raster with the camera moved sideways
(:func:`moved_camera`) and hands the four images to the metric,
:func:`texval.techniques.shadow_map.cascade_metrics.shimmer_rates`.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from texval.compare.shadow import error_masks
from texval.errors import TexvalError
from texval.kit.images import exposure, overlay, preview, read_input_image, write_exr, write_flip_map, write_png
from texval.results import Frame, LightFrame
from texval.scenes.export import SCORE_INPUT
from texval.techniques.shadow_map.cascade_metrics import SHIMMER_STEP_M, shimmer_rates
from texval.techniques.shadow_map.entry import light_entry
from texval.techniques.shadow_map.viewer import EDGE_FLIP_NAME, write_pixels

#: How ``texval score`` reads a visibility image, and what ``texval export``'s README.txt asks an engine to write
#: (one text, :data:`texval.scenes.export.SCORE_INPUT`). It is how ``compare`` scores its own rasterizer (NaN, no
#: surface, as lit), whose ``raster_visibility_L{i}.exr`` therefore holds V as scored.
SCORE_CONVENTION = SCORE_INPUT["visibility"]


def describe(session, settings) -> str:
    """The progress line of the raster frame."""
    if session.backend == "pyrender":
        return f"pyrender: its shadow maps at {settings.resolution} texels (its bias and filter are fixed)"
    if session.backend == "threejs":
        return (f"threejs: {settings.shadow_type} shadow maps at {settings.resolution} texels, shadow.bias {settings.bias:g}, "
                f"normalBias {settings.normal_bias:g}, frustum {settings.frustum}")
    return f"{session.backend}: shadow maps at {settings.resolution} texels, filter {settings.filter}, bias {settings.bias:g}"


def frames(session):
    """The reference and the raster frame of the session's lights (rendered once, shared)."""
    scene = session.scene
    lights = session.lights
    session.say(f"reference: exact visibility for {len(lights)} light(s) at {scene.camera.width}x{scene.camera.height}")
    t0 = time.perf_counter()
    # the shaded reference (render_direct) evaluates every light exactly,
    # with shadow rays through opacity maps where the scene has them
    ref = session.reference()
    session.say(f"reference done in {time.perf_counter() - t0:.2f} s ({ref.meta['variant']})")
    settings = session.raster_settings()
    session.say(describe(session, settings))
    ras = session.raster(warm=not session.entry().self_warming)
    return ref, ras


def entries(session, ref, ras, maps: dict | None = None) -> list[dict]:
    """The light entries; ``maps[i]``, when ``maps`` is given, receives light i's FLIP map (:func:`write_outputs`)."""
    return [light_entry(session.scene, ref, ras, i, None if maps is None else maps.setdefault(i, {})) for i in session.lights]


def shimmer_lights(session, entries) -> list[int]:
    """The lights whose ``shimmer_rate`` is measured (``--shimmer``, :class:`ShadowReferenceConfig`)."""
    from texval.techniques.shadow_map.config import ShadowReferenceConfig

    mode = session.config(ShadowReferenceConfig).shimmer
    if mode == "off" or session.backend != "moderngl":
        return []
    cascaded = session.raster_settings().cascades > 1
    return [e["index"] for e in entries
            if e.get("status") == "ok" and e["type"] == "directional" and (mode == "on" or cascaded)]


def moved_camera(scene, step: float = SHIMMER_STEP_M):
    """``scene`` with its camera (position and target) moved ``step`` metres along the camera's right vector."""
    import dataclasses

    from texval.rasterized.lightspace import camera_basis

    cam = scene.camera
    _, right, _ = camera_basis(cam)
    return dataclasses.replace(scene, camera=dataclasses.replace(
        cam, position=cam.position + step * right, look_at=cam.look_at + step * right))


def shimmer(scene, config, light: int, *, renderer, ref=None, ras=None, step: float = SHIMMER_STEP_M) -> dict:
    """``shimmer_rate`` and its companions of one light: the renders, scored by
    :func:`texval.techniques.shadow_map.cascade_metrics.shimmer_rates`.

    Parameters
    ----------
    scene : Scene
    config : ShadowMapConfig
    light : int
    renderer : ShadowRenderer
    ref, ras : Frame, optional
        The unmoved frames, if already rendered.
    step : float
        Metres along the camera's right vector.
    """
    from texval.reference import render_reference

    moved = moved_camera(scene, step)
    if ref is None:
        ref = render_reference(scene, lights=[light], shaded=False, supersample=0, depth_complexity=False)
    if ras is None:
        ras = renderer.render(scene, config, lights=[light])
    ref2 = render_reference(moved, lights=[light], shaded=False, supersample=0, depth_complexity=False)
    ras2 = renderer.render(moved, config, lights=[light])
    r1, r2 = ref.light(light), ref2.light(light)
    return shimmer_rates(r1.visibility, r2.visibility, ras.light(light).visibility, ras2.light(light).visibility,
                         mask=r1.receivers & r2.receivers, step=step)


def add_shimmer(session, entries, ref, ras) -> float | None:
    """Add ``shimmer_rate`` and its companions to the entries of :func:`shimmer_lights`; their cost in ms (None: none measured).

    The unmoved frames are the compare's own; the moved ones are rendered
    once per light (:func:`shimmer`).
    """
    chosen = shimmer_lights(session, entries)
    if not chosen:
        return None
    t0 = time.perf_counter()
    settings = session.raster_settings()
    renderer = session.renderer()
    for e in entries:
        if e["index"] in chosen:
            session.say(f"shimmer: light {e['index']} with the camera moved 1 cm sideways")
            e.update(shimmer(session.scene, settings, e["index"], renderer=renderer, ref=ref, ras=ras))
    return (time.perf_counter() - t0) * 1e3


def timing(ref, ras) -> dict:
    return {
        "reference": round(float(ref.timing_ms["visibility"]), 3),
        "raster": round(float(ras.timing_ms["frame"]), 3),
        **{k: round(float(ras.timing_ms[k]), 3) for k in ("technique", "startup") if k in ras.timing_ms},
    }


def write_outputs(out: Path, scene, result: dict, ref, ras, maps: dict | None = None) -> list[Path]:
    """Shadow images (EXR + PNG) and overlays in ``out`` (the driver writes ``result.json`` and the report).

    ``maps`` (:func:`entries`'): light i's ``maps[i]["flip"]``, the FLIP map ``edge_flip`` averaged, is written as
    :data:`EDGE_FLIP_NAME` (the edge band's values, NaN elsewhere: :func:`texval.kit.images.write_flip_map`)."""
    out.mkdir(parents=True, exist_ok=True)
    attrs = {"scene": scene.name, "settings": result["settings"], "versions": result["versions"], "backend": result["backend"]}
    written = []
    ex = exposure(ref.shaded) if ref.shaded is not None else None
    only = shaded_lights_note(scene, ref)
    for tag, frame in (("reference", ref), ("raster", ras)):
        a = {**attrs, "image": f"{tag} shaded, linear radiance W/(m^2 sr)" + (f", {only}" if only else "")}
        if frame.shaded is not None:
            written.append(write_exr(out / f"{tag}_shaded.exr", frame.shaded, a))
            written.append(write_png(out / f"{tag}_shaded.png", preview(frame.shaded, exposure=ex)))
        for lf in frame.lights:
            if lf.visibility is None:
                continue
            # the raster's V as it is scored: 1 where the rasterizer saw no surface (light_entry), so that the file
            # is a valid texval score input giving the same numbers (SCORE_CONVENTION); the reference has no NaN
            a = {**attrs, "image": f"{tag} visibility of light {lf.index} (1 = lit)"
                                   + ("; 1 where nothing was rasterized, as scored" if tag == "raster" else "")}
            v = np.nan_to_num(lf.visibility, nan=1.0 if tag == "raster" else 0.0)
            written.append(write_exr(out / f"{tag}_visibility_L{lf.index}.exr", v, a))
            written.append(write_png(out / f"{tag}_visibility_L{lf.index}.png", preview(v, exposure=1.0)))
    mine = {lf.index for lf in ras.lights}
    for entry in result["lights"]:
        if entry["status"] != "ok" or entry.get("technique") != "shadow_map" or entry["index"] not in mine:
            continue
        i = entry["index"]
        rl, tl = ref.light(i), ras.light(i)
        masks = error_masks(rl.visibility > 0.5, np.where(np.isnan(tl.visibility), 1.0, tl.visibility), mask=rl.receivers)
        base = ref.shaded if ref.shaded is not None else rl.visibility
        written.append(write_png(out / f"overlay_L{i}.png", overlay(base, masks["acne"], masks["leak"], exposure=ex)))
        written.append(write_pixels(out, scene, ref, i, masks))  # what each pixel is, for the report's viewer
        flip = (maps or {}).get(i, {}).get("flip")
        if flip is not None and entry.get("edge_flip") is not None:
            written.append(write_flip_map(out / EDGE_FLIP_NAME.format(index=i), flip, np.isfinite(flip), attrs,
                                          f"HDR-FLIP of light {i} over the edge band (its mean: edge_flip)"))
        if "cascade_index" in tl.extra:
            written.append(write_png(out / f"cascade_index_L{i}.png", cascade_index_rgb8(tl.extra["cascade_index"], rl.receivers)))
    return written


def shaded_lights_note(scene, ref) -> str:
    """``"delta lights 1, 2 only (area lights 0: their V* is graded, area_*.exr)"`` when the scene has area lights, else ``""``.

    The shaded images (reference and raster) show the scene's delta lights
    only (:func:`texval.reference.render.render_reference`): an area light's
    shading is graded in its own entry, not here.
    """
    from texval.scenes.model import is_area_light

    area = [i for i, lt in enumerate(scene.lights) if is_area_light(lt)]
    if not area:
        return ""
    delta = ref.meta.get("shaded_lights", [i for i in range(len(scene.lights)) if i not in area])
    return (f"delta lights {', '.join(map(str, delta)) or '(none)'} only (area lights {', '.join(map(str, area))}: "
            "their V* is graded in area_*.exr)")


#: Colours of cascades 0..7 in ``cascade_index_L{i}.png`` (matplotlib's tab10); pixels that are not receivers are grey.
CASCADE_COLOURS = np.array([[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75],
                            [227, 119, 194], [188, 189, 34]], np.uint8)


def cascade_index_rgb8(index: np.ndarray, receivers: np.ndarray) -> np.ndarray:
    """The cascade each receiver pixel is looked up in, as an RGB image (:data:`CASCADE_COLOURS`)."""
    idx = np.asarray(index).astype(np.int64)
    img = np.full(idx.shape + (3,), 96, np.uint8)
    ok = receivers & (idx >= 0)
    img[ok] = CASCADE_COLOURS[np.clip(idx[ok], 0, len(CASCADE_COLOURS) - 1)]
    return img


def build_result(scene, backend: str, settings, ref, ras, lights) -> dict:
    """The shadow part of a result (scripts): ``settings`` as the backend reports them, ``lights``, ``timing_ms``."""
    return {"scene": scene.name, "backend": backend, "settings": ras.meta.get("settings", settings.to_dict()),
            "lights": [light_entry(scene, ref, ras, i) for i in lights], "timing_ms": timing(ref, ras)}


def read_visibility(where: str, path, scene) -> np.ndarray:
    """An engine's visibility image for ``texval score`` (:data:`SCORE_CONVENTION`), (H, W) float32, NaN kept.

    Raises
    ------
    TexvalError
        One line naming ``where`` (the option and its value): what
        :func:`texval.kit.images.read_input_image` refuses, or values that are
        infinite or outside [0, 1].
    """
    cam = scene.camera
    v = read_input_image(path, where, size=(cam.width, cam.height), kind="scalar")
    inf = np.isinf(v)
    if inf.any():
        raise TexvalError(f"{where}: {int(inf.sum())} pixel(s) are infinite; V must be in [0, 1] (NaN where nothing is seen)")
    fin = v[np.isfinite(v)]
    bad = (fin < 0.0) | (fin > 1.0)
    if bad.any():
        raise TexvalError(f"{where}: {int(bad.sum())} pixel(s) lie outside [0, 1] (from {float(fin.min()):.6g} to "
                          f"{float(fin.max()):.6g}); V is the shadow factor, 1 = lit")
    return v


def external_frame(ref, visibility: dict, shaded=None, meta: dict | None = None) -> Frame:
    """A :class:`~texval.results.Frame` of images rendered elsewhere (``backend`` "external").

    Parameters
    ----------
    ref : Frame
        The reference (for the image shape only).
    visibility : dict
        Light index -> V (H, W) from :func:`read_visibility`.
    shaded : ndarray, shape (H, W, 3), optional
        The engine's shaded image (written and shown; no metric reads it).

    The frame has no geometry of its own (positions NaN, object ids -1), no
    texel sizes and no depth passes: the entry's ``texel_world``,
    ``depth_pass_ms`` and ``aliasing_m_p95`` are None, and ``edge_flip``
    (which needs the raster's unshadowed radiance) is None.
    """
    h, w = ref.object_id.shape
    lights = tuple(LightFrame(index=i, type=ref.light(i).type, visibility=np.asarray(v, np.float32), texel_world=None,
                              pass_ms=None) for i, v in sorted(visibility.items()))
    return Frame(backend="external", position=np.full((h, w, 3), np.nan), normal=np.full((h, w, 3), np.nan, np.float32),
                 object_id=np.full((h, w), -1, np.int32), shaded=None if shaded is None else np.asarray(shaded, np.float32),
                 lights=lights, timing_ms={}, meta={"settings": {}, **(meta or {})})
