"""Babylon.js's PCSS on an area light's soft shadow: graded against V* with texval's area-light metrics, beside texval's ``pcss``.

    .venv/bin/python benchmarks/babylon_pcss_area.py [--scene area_soft] [--view 512] [--resolution 1024]
                                                     [--reference-samples 256] [--light-size-scale 1]
                                                     [--scales 0,0.25,4] [--directional] [--tiny] [--json]

Babylon.js has no area-light shadows, so its PCSS gets a stand-in delta light
for the scene's first rect light, and both are scored against the same
reference: V* of the rect light (:func:`texval.reference.render_reference`,
``--reference-samples`` light samples per pixel), on its receivers, with
:func:`texval.techniques.area_shadow.metrics.area_metrics` (the keys of
``texval compare``'s area-light entries; the printed ones are
``visibility_mae`` and ``penumbra_width_error_px``). Rows: texval's ``pcss``
(moderngl, :func:`texval.techniques.area_shadow.passes.render_area`), Babylon
PCSS, and Babylon's PCF and unfiltered (hard) shadows of the same stand-in as
controls; ``--scales`` adds Babylon PCSS rows at those multiples of the mapped
light size (its sensitivity).

The stand-in (:func:`stand_in_spot`)
    A ``SpotLight`` at the rect's centre, its axis the rect's emitting normal,
    its cone half angle texval's own fitted area map's
    (``map_half_angle_deg`` of ``render_area``: the cone covers every
    receiver the rect lights in this view, grown by the rect's half extents).
    A spot, not a directional light: the rect is 3 m from the scene, so its
    rays diverge as a point's do, and texval's hard area map is a spot map
    from the same point. Babylon's spot PCSS is graded only with Babylon's
    default frustum (``--babylon-frustum default``, near 1, far 10000; see
    ``PCSS_UNMEASURED`` of :mod:`texval.rasterized.babylon.renderer`); every
    Babylon row uses it, with ``bias`` set so that it is texval's ``--bias``
    in metres (:func:`babylon_bias`; Babylon's default 0.00005 of a
    9999 m range would be 0.5 m).

The light size (:func:`light_size_uv`)
    Babylon 9's ``computeShadowWithPCSS`` (``shadowsFragmentFunctions``)
    gets ``shadowsInfo.y = 1 / size`` and ``shadowsInfo.z =
    contactHardeningLightSizeUVRatio * size`` from ``ShadowGenerator``, so
    with r = the ratio its blocker search reads the depth map at
    ``uv + r * poisson`` (a disc of radius r in map UV, 0..1 across the
    map), and its filter radius is ``r * (d_r - d_b + 10 / size)``, d the
    normalised depth (w - near) / (far - near), after which it lightens the
    shadow by ``mix(shadow, 1, d_r - d_b)``. The search disc is where
    Fernando's PCSS puts ``LIGHT_SIZE_UV``, the light's size in the map's UV
    at the near plane (NVIDIA's sample: ``LIGHT_WORLD_SIZE /
    LIGHT_FRUSTUM_WIDTH``), which Babylon's property is named after. So

        r = W / (2 near tan(half)),    W = sqrt(width * height),

    the rect's width in UV at Babylon's near plane (near 1 m under the
    default frustum; the frustum's width there is 2 near tan(half)), W the
    side of the square of the rect's area (Babylon's disc is round, the rect
    1.2 x 0.8 m). ``--light-size-scale`` multiplies it. Under the default
    frustum d_r - d_b is (w_r - w_b) / 9999, about 1e-4, against the
    anti-aliasing term 10 / size (0.01 at 1024): Babylon's filter radius is
    then about 10 r texels whatever the caster's distance, a fixed PCF
    disc, which the table shows against V*'s widening penumbrae.

``--directional`` (:func:`directional_rows`)
    Adds Babylon's hard and PCSS shadows of a directional stand-in along the
    rect's normal, with texval's fitted frustum (Babylon grades directional
    PCSS there: its ortho depth range is the scene's, so d_r - d_b is
    meaningful and the disc does widen with the caster's distance). Its
    ratio makes Babylon's disc the rect's penumbra,
    :func:`directional_size_uv`: r = W (far - near) / (2 D X), X the ortho
    window's width and D the median blocker distance of texval's ``pcss``
    over V*'s penumbra pixels. The rows show why the spot is the stand-in:
    parallel rays move the shadows of a light 2-3 m away, and Babylon's
    ``mix(shadow, 1, d_r - d_b)`` lifts the umbrae.

``--tiny``: a 96 x 96 view, 1024-texel maps (fewer texels leave the 75-degree map's
acne on top), V* at 32 samples, scales 0 and 4.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time

import numpy as np


def stand_in_spot(light, half_angle_deg: float):
    """The delta stand-in of a rect light: a spot at its centre along its emitting normal, cone ``half_angle_deg``."""
    from texval.scenes.model import SpotLight

    _, _, z = light.frame()
    c = np.asarray(light.position, np.float64)
    area = float(np.prod(light.size))
    return SpotLight(position=c, look_at=c + z, cutoff=float(half_angle_deg),
                     intensity=np.asarray(light.radiance, np.float64) * area)


def light_size_uv(light, half_angle_deg: float, near: float) -> float:
    """Babylon's ``contactHardeningLightSizeUVRatio`` for a rect light (module docstring): sqrt(w h) / (2 near tan(half))."""
    w, h = (float(x) for x in light.size)
    return math.sqrt(w * h) / (2.0 * near * math.tan(math.radians(half_angle_deg)))


def babylon_bias(bias_m: float, near: float, far: float) -> float:
    """Babylon's normalised ``bias`` for a spot whose depth is (w - near) / (far - near): ``bias_m`` metres (config.bias_metres)."""
    return float(bias_m) / (float(far) - float(near))


def directional_size_uv(light, blocker_distance: float, near: float, far: float, width: float) -> float:
    """The ratio that makes Babylon's directional PCSS disc the rect's penumbra (``--directional``, module docstring).

    The rect's penumbra behind a caster at ``blocker_distance`` D from it is
    W (w_r - w_b) / D wide; Babylon's disc is 2 r (w_r - w_b) / (far - near)
    wide in UV, ``width`` metres of the ortho window: r = W (far - near) / (2 D width).
    """
    w, h = (float(x) for x in light.size)
    return math.sqrt(w * h) * (float(far) - float(near)) / (2.0 * float(blocker_distance) * float(width))


def directional_rows(scene, index, resolution, bias_m, blocker_distance) -> tuple[list, dict]:
    """Babylon's hard and PCSS shadows of a directional stand-in along the rect's normal, fitted frustum: (rows, its fit)."""
    from texval.rasterized.babylon import BabylonRenderer, BabylonShadowConfig
    from texval.scenes.model import DirectionalLight

    light = scene.lights[index]
    _, _, z = light.frame()
    lights = list(scene.lights)
    lights[index] = DirectionalLight(direction=z, irradiance=np.asarray(light.radiance, np.float64))
    sc = dataclasses.replace(scene, lights=tuple(lights))
    out = []
    with BabylonRenderer() as r:
        view = r.render(sc, BabylonShadowConfig(resolution=resolution), lights=[index]).meta["light_views"][index]
        near, far = float(view["near"]), float(view["far"])
        width = 0.5 * ((view["right"] - view["left"]) + (view["top"] - view["bottom"]))
        ratio = directional_size_uv(light, blocker_distance, near, far, width)
        base = BabylonShadowConfig(resolution=resolution, bias=float(bias_m) / (far - near))
        for label, c in (("babylon directional none (hard)", base.with_(filter="none")),
                         ("babylon directional pcss", base.with_(filter="pcss", light_size_uv=ratio))):
            lf = r.render(sc, c, lights=[index]).light(index)
            if lf.visibility is None:
                raise RuntimeError(f"{label}: babylon reported {lf.status}: {lf.reason}")
            out.append((label, c.to_dict(), np.asarray(lf.visibility, np.float64)))
    return out, {"near": near, "far": far, "window_m": width, "blocker_distance_m": float(blocker_distance),
                 "light_size_uv": ratio}


def grade(rl, v, cfg) -> dict:
    from texval.techniques.area_shadow.metrics import area_metrics

    return area_metrics(rl.visibility, rl.extra["stderr"], rl.extra["batches"], v, rl.receivers,
                        smoothing=cfg.penumbra_smoothing, alpha=cfg.significance, samples=int(rl.extra["samples"]))


def texval_pcss(scene, index, resolution, cfg):
    """texval's ``pcss`` (moderngl) of the rect light: (V, what its map used)."""
    from texval.rasterized.gl import gl_context
    from texval.rasterized.shadows import ShadowRenderer
    from texval.techniques.area_shadow.passes import render_area
    from texval.techniques.session import raster_settings

    st = raster_settings(filter="pcss", resolution=resolution)
    with gl_context() as ctx:
        r = ShadowRenderer(ctx)
        try:
            out = render_area(r, scene, index, st, cfg)
        finally:
            r.release()
    return out["visibility"], {**out["settings"], "bias": float(st.bias)}, out["blocker_depth"]


def babylon_rows(scene, index, half_angle, resolution, bias_m, ratio, scales) -> list[tuple[str, dict, np.ndarray]]:
    """(label, Babylon settings, V) of Babylon's hard, PCF and PCSS shadows of the stand-in spot."""
    from texval.rasterized.babylon import BabylonRenderer, BabylonShadowConfig
    from texval.rasterized.babylon.renderer import BABYLON_CAMERA_MAXZ, BABYLON_CAMERA_MINZ

    lights = list(scene.lights)
    lights[index] = stand_in_spot(scene.lights[index], half_angle)
    sc = dataclasses.replace(scene, lights=tuple(lights))
    base = BabylonShadowConfig(resolution=resolution, frustum="default",
                               bias=babylon_bias(bias_m, BABYLON_CAMERA_MINZ, BABYLON_CAMERA_MAXZ))
    runs = [("babylon none (hard)", base.with_(filter="none")), ("babylon pcf", base.with_(filter="pcf")),
            ("babylon pcss", base.with_(filter="pcss", light_size_uv=ratio))]
    runs += [(f"babylon pcss, light size x{s:g}", base.with_(filter="pcss", light_size_uv=ratio * s)) for s in scales]
    out = []
    with BabylonRenderer() as r:
        for label, c in runs:
            f = r.render(sc, c, lights=[index])
            lf = f.light(index)
            if lf.visibility is None:
                raise RuntimeError(f"{label}: babylon reported {lf.status}: {lf.reason}")
            out.append((label, c.to_dict(), np.asarray(lf.visibility, np.float64)))
    return out


def run(scene_name: str, view: int, resolution: int, reference_samples: int, scale: float, scales,
        directional: bool = False) -> dict:
    from texval.reference import render_reference
    from texval.rasterized.babylon.renderer import BABYLON_CAMERA_MINZ
    from texval.scenes import load_scene
    from texval.techniques.area_shadow.config import AreaShadowConfig

    sc = load_scene(scene_name)
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(view, view)))
    index = next((i for i, lt in enumerate(sc.lights) if lt.type == "rect"), None)
    if index is None:
        from texval.errors import OptionError

        raise OptionError("--scene", f"scene {scene_name!r} has no rect light to stand in for")
    light = sc.lights[index]
    cfg = AreaShadowConfig(reference_samples=reference_samples)
    t0 = time.perf_counter()
    ref = render_reference(sc, lights=[index], shaded=False, reference_samples=reference_samples)
    rl = ref.light(index)
    ref_s = time.perf_counter() - t0
    v_tex, used, wb = texval_pcss(sc, index, resolution, cfg)
    half = used["map_half_angle_deg"]
    ratio = light_size_uv(light, half, BABYLON_CAMERA_MINZ) * scale
    rows = [{"method": "texval pcss (moderngl)", "settings": used, **grade(rl, v_tex, cfg)}]
    for label, settings, v in babylon_rows(sc, index, half, resolution, used["bias"], ratio, scales):
        rows.append({"method": label, "settings": settings, **grade(rl, v, cfg)})
    fit = None
    if directional:
        from texval.techniques.area_shadow.metrics import PENUMBRA_HI, PENUMBRA_LO

        pen = rl.receivers & (rl.visibility > PENUMBRA_LO) & (rl.visibility < PENUMBRA_HI) & np.isfinite(wb)
        got, fit = directional_rows(sc, index, resolution, used["bias"], float(np.median(wb[pen])))
        rows += [{"method": label, "settings": settings, **grade(rl, v, cfg)} for label, settings, v in got]
    return {"directional": fit, "scene": scene_name, "view": view, "resolution": resolution, "reference_samples": reference_samples,
            "light": index, "stand_in": {"type": "spot", "position": list(map(float, light.position)),
                                        "axis": list(map(float, light.frame()[2])), "cutoff_deg": half},
            "light_size_uv": ratio, "light_size_scale": scale, "reference_s": round(ref_s, 2), "rows": rows}


def fmt(x) -> str:
    return "-" if x is None else f"{x:.4f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="babylon_pcss_area.py", description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="area_soft")
    ap.add_argument("--view", type=int, default=512)
    ap.add_argument("--resolution", type=int, default=1024)
    ap.add_argument("--reference-samples", type=int, default=256)
    ap.add_argument("--light-size-scale", type=float, default=1.0)
    ap.add_argument("--scales", default="0,0.25,4", help="extra Babylon PCSS rows at these multiples of the light size ('' none)")
    ap.add_argument("--directional", action="store_true", help="add a directional stand-in (fitted frustum): hard and PCSS rows")
    ap.add_argument("--tiny", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    scales = [float(x) for x in a.scales.split(",") if x.strip()]
    if a.tiny:
        a.view, a.resolution, a.reference_samples, scales = 96, 1024, 32, [0.0, 4.0]
    from texval.errors import TexvalError

    try:
        doc = run(a.scene, a.view, a.resolution, a.reference_samples, a.light_size_scale, scales, a.directional)
    except TexvalError as exc:
        print(f"babylon_pcss_area.py: {exc}", file=sys.stderr)
        return exc.exit_code
    if a.json:
        print(json.dumps(doc, indent=1, allow_nan=False))
        return 0
    st = doc["stand_in"]
    print(f"{doc['scene']} ({a.view} x {a.view}, {a.resolution}-texel maps, V* at {a.reference_samples} samples); "
          f"Babylon stand-in: spot at the rect's centre, cone half angle {st['cutoff_deg']:.2f} deg, "
          f"contactHardeningLightSizeUVRatio {doc['light_size_uv']:.4f}")
    if doc["directional"]:
        d = doc["directional"]
        print(f"directional stand-in: fitted depth {d['near']:.3f} to {d['far']:.3f} m, window {d['window_m']:.3f} m, "
              f"median blocker distance {d['blocker_distance_m']:.3f} m, contactHardeningLightSizeUVRatio {d['light_size_uv']:.4f}")
    print("| method | visibility_mae | penumbra_width_error_px | signed width error px | visibility_bias | acne_rate | leak_rate |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in doc["rows"]:
        print(f"| {r['method']} | {fmt(r['visibility_mae'])} | {fmt(r['penumbra_width_error_px'])} | "
              f"{fmt(r['penumbra_width_signed_error_px'])} | {fmt(r['visibility_bias'])} | {fmt(r['acne_rate'])} | "
              f"{fmt(r['leak_rate'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
