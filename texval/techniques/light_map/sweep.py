"""Light-map axes of ``texval sweep``: ``--lightmap-resolution`` and ``--lightmap-filter``.

One unit per light-map resolution (texels per metre) x filter, over every
light-mappable object of the scene (:func:`texval.reference.lightmap.lightmappable`).
The radiance reference (:func:`texval.reference.radiance_cache.cached_radiance`,
``--reference-spp`` samples per pixel, default
:data:`texval.techniques.radiance.SWEEP_REFERENCE_SPP`) and the visibility
reference are computed once (:func:`payloads`); each resolution's bake is
cached like the reference, so a filter axis costs no second bake. The
dynamic shadow-mapped frame (the default shadow map) that the
non-light-mapped objects keep, and whose cost ``bake_frame_ratio`` divides
by, is rendered once per session.

Each finished unit is written by the generic sweep (:mod:`texval.run.sweep`)
to ``DIR/units/lightmap_<key>.json`` (its image in ``DIR/images/``), and
``DIR/lightmap.csv`` is rebuilt from the unit files; a unit file is reused
only when it matches (:func:`depends`).

``lightmap.csv`` columns: :data:`LIGHTMAP_COLUMNS`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from texval.errors import OptionError
from texval.techniques.light_map.config import LightmapConfig
from texval.reports.viewer import UNIT_SCRIPT
from texval.techniques.light_map.rows import LIGHTMAP
from texval.techniques.radiance import PASSES, SWEEP_REFERENCE_SPP

#: ``lightmap.csv``'s columns, in order (:data:`texval.techniques.light_map.rows.LIGHTMAP`).
LIGHTMAP_COLUMNS = LIGHTMAP.names


@dataclass(frozen=True)
class LightmapUnit:
    resolution: float
    filter: str

    def key(self) -> str:
        return f"lightmap_r{self.resolution:g}_{self.filter}"

    def config(self) -> LightmapConfig:
        return LightmapConfig(resolution=self.resolution, filter=self.filter)


def units(technique, session) -> list[LightmapUnit]:
    """One unit per light-map resolution x filter of the axes, when a sweep backend supports light maps."""
    axes = session.axes(LightmapConfig)
    if not any(session.entry(b).check(technique.requires()) for b in session.backends):
        return []
    out = [LightmapUnit(float(r), f) for r in (axes.get("resolution") or ()) for f in (axes.get("filter") or ("bilinear",))]
    for u in out:
        u.config()  # validates
    if out and not technique.objects(session.scene):
        from texval.techniques.light_map import NO_OBJECT

        raise OptionError("--lightmap-resolution", f"scene {session.scene.name!r} {NO_OBJECT}")
    return out


def _spp(session) -> int:
    from texval.techniques.radiance import RadianceConfig, check_spp

    spp = session.axes(RadianceConfig).get("reference_spp")
    return check_spp(SWEEP_REFERENCE_SPP if spp is None else int(spp))


def _casters(scene) -> list[int]:
    return [i for i, lt in enumerate(scene.lights) if lt.casts_shadows]


def depends(session, unit: LightmapUnit) -> dict:
    """What a light-map unit depends on: the unit, the radiance reference's samples and passes, the visibility
    reference's lights and the shadow map of the dynamic frame."""
    settings = {"reference_spp": _spp(session), "passes": PASSES, "lights": _casters(session.scene),
                "frame": _frame_settings(session).to_dict()}
    return {"kind": "lightmap", "unit": asdict(unit), "settings": settings}


def _frame_settings(session):
    """The dynamic shadow-mapped frame the light-mapped one is compared with (and its cost divides by): the defaults."""
    return session.raster_settings("moderngl")


def payloads(technique, session, units) -> dict:
    """The visibility and radiance references (cached), computed once for every unit."""
    from texval.reference.cache import cached_reference
    from texval.reference.radiance_cache import cached_radiance

    if not units:
        return {}
    spp = _spp(session)
    ref, _ = cached_reference(session.scene, lights=_casters(session.scene), shaded=False, use_cache=session.use_cache)
    session.say(f"light maps: radiance reference at {spp} spp")
    rad, _ = cached_radiance(session.scene, spp_per_pass=spp // PASSES, passes=PASSES, use_cache=session.use_cache)
    payload = {"ref": ref, "rad": rad}
    return {u.key(): payload for u in units}


def run_unit(technique, session, unit: LightmapUnit, payload):
    import numpy as np

    from texval.kit.images import triptych_png
    from texval.techniques.base import UnitResult
    from texval.techniques.light_map.evaluate import lightmap_test
    from texval.techniques.radiance import finish_entry

    scene = session.scene
    ref, rad = payload["ref"], payload["rad"]
    ras = session.raster(_frame_settings(session), lights=_casters(scene), backend="moderngl", warm=True)
    frame_ms = float(ras.timing_ms["technique"])
    objects = technique.objects(scene)
    img, reg, extra, _ = lightmap_test(session.renderer("moderngl"), scene, ref, ras, objects, unit.config(), frame_ms,
                                       use_cache=session.use_cache)
    maps = {}
    e = finish_entry("lightmap", objects, rad, img, reg, extra, maps)
    name = f"{unit.key()}.png"
    files = {f"images/{name}": triptych_png(rad.mean, img, reg, float64=True),
             **viewer_files(unit, rad.mean, img, reg,
                            (None if maps.get("flip") is None else np.where(reg, maps["flip"], np.nan), e.get("flip_mean_reason")))}
    script = UNIT_SCRIPT.format(key=unit.key())
    doc = {"unit": asdict(unit), "row": _row(scene, unit, e), "image": name, "key": unit.key(),
           "viewer": script if script in files else None}
    return UnitResult(doc, files)


#: The unit's float images (EXR, cropped to the light-mapped objects' pixels): the radiance reference (every unit
#: writes the same bytes) and the light-mapped frame.
REFERENCE_EXR, TEST_EXR = "images/lightmap_reference.exr", "images/{key}_test.exr"


def viewer_files(unit: LightmapUnit, ref_mean, img, region, flip: tuple = (None, None)) -> dict:
    """The EXRs of the unit's viewer and its data (:func:`texval.reports.viewer.unit_files`): the reference and the
    light-mapped frame, cropped to the scored pixels (4 px around), their |error|, and the FLIP map ``flip_mean``
    averaged (``(map, reason)``)."""
    import numpy as np

    from texval.kit.images import RADIANCE_ERROR_LABEL
    from texval.reports.viewer import crop_box, unit_files

    ys, xs = crop_box(region)
    return unit_files(unit.key(), f"light map, {unit.resolution:g} texels/m, {unit.filter}",
                      [("reference (Mitsuba)", REFERENCE_EXR, np.asarray(ref_mean)[ys, xs]),
                       (f"light-mapped ({unit.filter})", TEST_EXR.format(key=unit.key()), np.asarray(img)[ys, xs])],
                      error_unit=RADIANCE_ERROR_LABEL, attributes={"crop": [ys.start or 0, xs.start or 0]},
                      flip=(None if flip[0] is None else np.asarray(flip[0])[ys, xs], flip[1]))


def _row(scene, unit: LightmapUnit, e: dict) -> dict:
    return {
        "scene": scene.name, "objects": ";".join(map(str, e["objects"])), "lightmap_resolution": unit.resolution,
        "lightmap_filter": unit.filter, "texel_world": e["texel_world"], "texels": ";".join(f"{w}x{h}" for w, h in e["texels"]),
        **{k: e[k] for k in ("pixels", "mae", "edge_mae", "edge_pixels", "flip_mean", "delta_e2000_mean", "ssim", "significant_share",
                             "reference_spp", "reference_noise", "integrator", "bake_ms", "raster_ms", "frame_ms", "bake_frame_ratio",
                             "flip_mode", "ssim_data_range")},
        "technique_ms": e["raster_ms"],
    }


def write_lightmap_csv(store, units) -> list[dict]:
    return store.write_unit_csv(units, LIGHTMAP.file, LIGHTMAP.names, "lightmap_index.json", ("unit", "image", "key", "viewer"))
