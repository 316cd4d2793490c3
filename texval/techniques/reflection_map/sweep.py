"""Reflection axes of ``texval sweep``: ``--reflection``, ``--cube-resolution``, ``--probe``.

One unit per mirror object x method x cube resolution x probe. The Mitsuba
mirror reference is computed once per mirror object (:func:`payloads`). The
generic sweep (:mod:`texval.run.sweep`) writes each finished unit to
``DIR/units/reflect_<key>.json`` (with its images in ``DIR/images/``), and
``DIR/reflect.csv`` is rebuilt from the unit files; a unit file is reused
only when it matches (:func:`depends`).

``reflect.csv`` columns: :data:`REFLECT_COLUMNS`. ``probe_offset`` is the
distance from the capture point to the centre of the mirror object's bounds
(the default capture point). In a scene with lights the capture and the view
are lit with shadow maps of :func:`reflection_shadow`
(a shadow axis's value where it has exactly one, else the default), recorded in the
``shadow_*`` columns and in the unit's key; a box-method probe outside the
proxy box (the scene bounds) is refused before anything renders.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field

import numpy as np

from texval.techniques.reflection_map.config import ReflectionConfig, parse_probes  # noqa: F401 (parse_probes: the --probe axis)
from texval.reports.viewer import UNIT_SCRIPT
from texval.techniques.reflection_map.rows import REFLECT

#: ``reflect.csv``'s columns, in order (:data:`texval.techniques.reflection_map.rows.REFLECT`).
REFLECT_COLUMNS = REFLECT.names


@dataclass(frozen=True)
class ReflectUnit:
    """One mirror x method x cube resolution x probe; ``shadow`` lights the capture (None: the scene has no lights).

    ``shadow`` holds the renderer settings' fields (a dict, ``to_dict()`` of
    :meth:`texval.techniques.session.Session.raster_settings`); ``settings``
    is the settings object itself (not part of the unit's identity).
    """

    mirror: int
    method: str
    cube_resolution: int
    probe: tuple | None
    shadow: dict | None = None
    settings: object = field(default=None, compare=False, repr=False)

    def key(self) -> str:
        p = "center" if self.probe is None else "_".join(f"{x:g}" for x in self.probe)
        k = f"reflect_O{self.mirror}_{self.method}_C{self.cube_resolution}_p{p}"
        if self.shadow is not None:
            k += "_S" + hashlib.sha256(json.dumps(self.shadow, sort_keys=True).encode()).hexdigest()[:10]
        return k

    def config(self) -> ReflectionConfig:
        return ReflectionConfig(method=self.method, cube_resolution=self.cube_resolution, probe=self.probe)

    def record(self) -> dict:
        """The unit as its file and the image index record it."""
        d = asdict(self)
        d.pop("settings")
        return d


def reflection_shadow(session):
    """Shadow maps of the lights in the reflection units' capture and view.

    Each shadow-map setting is its axis's value where the axis has exactly
    one, otherwise the default (the reflection units are not crossed with
    the shadow axes; an axis left to its derived default counts as not given).
    """
    from texval.techniques.shadow_map.config import ShadowMapConfig

    d = ShadowMapConfig()
    axes = session.axes(ShadowMapConfig)

    def one(name):
        axis = axes.get(name)
        return axis[0] if axis is not None and len(axis) == 1 else getattr(d, name)

    base = session.raster_settings("moderngl")
    return base.with_(resolution=int(one("resolution")), bias=float(one("bias")), slope_bias=float(one("slope_bias")),
                      normal_offset=float(one("normal_offset")), filter=one("filter"), depth_format=one("depth_format"))


def reflect_units(scene, methods, cube_resolutions, probes, shadow=None) -> list[ReflectUnit]:
    """The units of the reflection axes; refuses a box-method probe outside the proxy box (OptionError)."""
    from texval.rasterized.reflections import check_probes

    mirrors = scene.mirror_objects()
    if "box" in methods:
        for p in probes:
            check_probes(scene, ReflectionConfig(method="box", probe=p), mirrors)
    lit = shadow if scene.lights else None
    return [
        ReflectUnit(m, meth, int(c), p, lit.to_dict() if lit is not None else None, lit)
        for m in mirrors for meth in methods for c in cube_resolutions for p in probes
    ]


def _row(scene, unit: ReflectUnit, entry: dict) -> dict:
    from texval.rasterized.reflections import default_capture

    cap = np.asarray(entry["capture"], np.float64)
    centre = np.asarray(default_capture(scene, unit.mirror), np.float64)
    return {
        "scene": scene.name, "object": unit.mirror, "method": unit.method, "cube_resolution": unit.cube_resolution,
        "probe_x": float(cap[0]), "probe_y": float(cap[1]), "probe_z": float(cap[2]),
        "probe_offset": float(np.linalg.norm(cap - centre)),
        **{k: entry[k] for k in ("pixels", "parallax_error_deg_mean", "parallax_error_deg_p95", "mae", "flip_mean",
                                 "delta_e2000_mean", "ssim", "self_reflection_pixels", "self_reflection_mae", "other_mae",
                                 "flip_mode", "ssim_data_range")},
        "reference_ms": entry["timing_ms"]["reference"], "raster_ms": entry["timing_ms"]["raster"],
        "capture_ms": entry["timing_ms"]["capture"],
        "shadow_resolution": unit.shadow["resolution"] if unit.shadow else None,
        "shadow_bias": unit.shadow["bias"] if unit.shadow else None,
        "shadow_filter": unit.shadow["filter"] if unit.shadow else None,
        "technique_ms": entry["timing_ms"]["technique"],
    }


#: Top of the error colour scale of the reflection images (linear radiance).
ERROR_VMAX = 0.25


def _triptych(ref_img, ras_img, mask) -> bytes:
    from texval.kit.images import triptych_png

    return triptych_png(ref_img, ras_img, mask, vmax=ERROR_VMAX)


def _self_png(mask, self_hit) -> bytes:
    from texval.kit.images import png_bytes

    img = np.zeros(mask.shape + (3,), np.uint8)
    img[mask] = (60, 60, 60)
    img[mask & self_hit] = (255, 200, 0)
    return png_bytes(img, width=256, resample="nearest")


def depends(session, unit: ReflectUnit) -> dict:
    """What a reflection unit depends on: the unit, the mirror reference's settings and the default shadow map
    (the shadow settings a capture of lit surroundings uses)."""
    from texval.reference.mirrors import MAX_DEPTH

    # the default shadow map and alpha test: a sweep session's settings are the defaults (its axes are separate)
    settings = {"reference": {"max_depth": MAX_DEPTH, "seed": 0}, "shadows": session.raster_settings("moderngl").to_dict()}
    return {"kind": "reflect", "unit": unit.record(), "settings": settings}


def payloads(session, units) -> dict:
    """The Mitsuba mirror reference of each mirror object the units need, and its self-reflection image."""
    from texval.reference.mirrors import render_mirror_reference

    refs = {}
    for u in units:
        if u.mirror not in refs:
            ref = render_mirror_reference(session.scene, u.mirror)
            refs[u.mirror] = {"ref": ref, "self_png": _self_png(ref.mirror_mask, ref.self_hit)}
    return {u.key(): refs[u.mirror] for u in units}


def run_unit(session, unit: ReflectUnit, payload):
    from texval.techniques.base import UnitResult
    from texval.techniques.reflection_map.evaluate import reflector_entry

    scene = session.scene
    r = reflection_renderer(session)
    ref = payload["ref"]
    cfg = unit.config()
    warmed = session.resource(("reflection_map", "warmed"), set)
    if (unit.method, unit.cube_resolution) not in warmed:
        r.render(scene, cfg, unit.mirror, unit.settings)  # shader compilation stays out of the timing
        warmed.add((unit.method, unit.cube_resolution))
    ras = r.render(scene, cfg, unit.mirror, unit.settings)
    maps = {}
    entry = reflector_entry(scene, unit.mirror, ref, ras, maps)
    self_img = f"images/reflect_self_O{unit.mirror}.png"
    img = f"reflect_{unit.key()[len('reflect_'):]}.png"
    doc = {"unit": unit.record(), "row": _row(scene, unit, entry), "image": img, "self_image": self_img.split("/", 1)[1]}
    png = _triptych(ref.image, ras.image, ref.mirror_mask & ras.mirror_mask)
    files = {self_img: payload["self_png"], f"images/{img}": png,
             **viewer_files(unit, ref, ras, (_scored(maps.get("flip"), ref.mirror_mask & ras.mirror_mask),
                                             entry.get("flip_mean_reason")))}
    script = UNIT_SCRIPT.format(key=unit.key())
    doc.update(key=unit.key(), viewer=script if script in files else None)
    return UnitResult(doc, files)


def _scored(fmap, mask):
    """The FLIP map on the pixels ``flip_mean`` averages (NaN elsewhere), None without one."""
    return None if fmap is None else np.where(mask, fmap, np.nan)


#: The unit's float images (EXR, cropped to the reference mirror's pixels): the reference is the mirror's (every
#: unit of that mirror writes the same bytes), the raster the unit's.
REFERENCE_EXR, RASTER_EXR = "images/reflect_reference_O{mirror}.exr", "images/{key}_raster.exr"


def viewer_files(unit: ReflectUnit, ref, ras, flip: tuple = (None, None)) -> dict:
    """The EXRs of the unit's viewer and its data (:func:`texval.reports.viewer.unit_files`): the reference and the
    raster mirror image, cropped to the reference mirror's pixels (4 px around), |error| between them, and the FLIP
    map ``flip_mean`` averaged (``(map, reason)``)."""
    from texval.kit.images import RADIANCE_ERROR_LABEL
    from texval.reports.viewer import crop_box, unit_files

    ys, xs = crop_box(ref.mirror_mask)
    return unit_files(unit.key(), f"mirror, object {unit.mirror}, {unit.method} map, cube {unit.cube_resolution}",
                      [("reference (Mitsuba mirror)", REFERENCE_EXR.format(mirror=unit.mirror), ref.image[ys, xs]),
                       (f"raster ({unit.method} map)", RASTER_EXR.format(key=unit.key()), ras.image[ys, xs])],
                      error_unit=RADIANCE_ERROR_LABEL, attributes={"crop": [ys.start or 0, xs.start or 0]},
                      flip=(None if flip[0] is None else flip[0][ys, xs], flip[1]))


def reflection_renderer(session):
    """The session's moderngl reflection renderer, on its forward renderer (one program and geometry cache)."""
    from texval.rasterized.reflections import ReflectionRenderer

    return session.resource(("reflection_map", "renderer"),
                            lambda: ReflectionRenderer(session.gl(), forward=session.renderer("moderngl")))


def write_reflect_csv(store, units) -> list[dict]:
    return store.write_unit_csv(units, REFLECT.file, REFLECT.names, "reflect_index.json", ("unit", "image", "self_image", "key", "viewer"))
