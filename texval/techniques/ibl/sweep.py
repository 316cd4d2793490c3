"""Image-based lighting in ``texval sweep``: ``--cube-resolution`` x ``--reflection`` x ``--probe`` x ``--ibl-samples`` x
``--ibl-lod`` x ``--irradiance`` x ``--ibl-filtered`` x ``--backend``.

One unit per backend that does image-based lighting x receiver x those
settings. The axes of the capture (``--reflection``, ``--cube-resolution``,
``--probe``) are the reflection maps' (one option group); ``--reflection
sphere`` is not a capture image-based lighting prefilters, so its value is
left out of these units (a note line says so), and a backend without
image-based lighting (its support table) gets no units (a note line too).
The radiance reference (``--reference-spp``, default
:data:`texval.techniques.radiance.SWEEP_REFERENCE_SPP`, through the
reference cache) and the reference frame's object ids are computed once
(:func:`payloads`; in a lit scene the reference of lit surroundings,
:func:`texval.techniques.ibl.cached_reference`, and the captures lit by the
lights' shadow maps at the session's moderngl settings, made once and
named in each unit's dependencies, not a sweep axis of these units); each unit's capture is rendered once per receiver,
cube resolution and probe and shared by the units that differ only in the
other settings (one warm-up capture per resolution keeps shader compilation
out of ``capture_ms``). A unit is scored by the code ``texval compare``
scores with (:func:`texval.techniques.ibl.metrics.ibl_entry`), so a row
equals ``compare``'s entry for the same settings and ``--reference-spp``.

Files: ``ibl.csv`` (:data:`texval.techniques.ibl.rows.IBL`, one row per
unit: the entry flat, with the timings of its parts), ``ibl_nv.csv``
(:data:`texval.techniques.ibl.rows.IBL_NV`, the entry's ``by_nv`` table),
``images/ibl_index.json`` and one image per unit, reference | split sum |
lobe | |split sum - reference| over the receiver's crop. ``technique_ms``
is what an engine pays for the split sum: capture + prefilter + lookup +
the irradiance of ``--irradiance`` (the lobe integral, the exact prefilter
and the other irradiance are the measurement's, not the technique's).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np

from texval.techniques.ibl.config import IblConfig
from texval.reports.viewer import UNIT_SCRIPT
from texval.techniques.ibl.rows import IBL, IBL_NV
from texval.techniques.radiance import PASSES, SWEEP_REFERENCE_SPP
from texval.techniques.reflection_map.config import ReflectionConfig

log = logging.getLogger("texval.sweep")

#: Reflection methods image-based lighting prefilters (a sphere map is a mirror's map).
CAPTURE_METHODS = ("cube", "box")
#: Width (px) of a unit's four-panel image.
IMAGE_WIDTH = 800


@dataclass(frozen=True)
class IblUnit:
    """One receiver x backend x capture (method, cube resolution, probe) x prefiltering (samples, lod, irradiance, filtered)."""

    backend: str
    object: int
    method: str
    cube_resolution: int
    probe: tuple | None
    samples: int
    lod: str
    irradiance: str
    filtered: str

    def key(self) -> str:
        p = "center" if self.probe is None else "_".join(f"{x:g}" for x in self.probe)
        return (f"ibl_{self.backend}_O{self.object}_{self.method}_C{self.cube_resolution}_p{p}_N{self.samples}_{self.lod}_"
                f"{self.irradiance}" + ("_fis" if self.filtered == "on" else ""))

    def configs(self) -> tuple[IblConfig, ReflectionConfig]:
        return (IblConfig(samples=self.samples, lod=self.lod, irradiance=self.irradiance, filtered=self.filtered),
                ReflectionConfig(method=self.method, cube_resolution=self.cube_resolution, probe=self.probe))

    def record(self) -> dict:
        d = asdict(self)
        d["probe"] = list(self.probe) if self.probe is not None else None
        return d


def _axis(axes: dict, name: str, default) -> tuple:
    v = axes.get(name)
    return tuple(v) if isinstance(v, tuple) and v else (default,)


def units(technique, session) -> list[IblUnit]:
    """The units of the axes (see the module docstring); none when the technique does not apply to the scene."""
    from texval.techniques.ibl import scene_reason
    from texval.techniques.ibl.evaluate import receivers
    from texval.techniques.support import support, supports_any

    if not technique.applies(session):
        return []
    d, rd = IblConfig(), ReflectionConfig()
    ia, ra = session.axes(IblConfig), session.axes(ReflectionConfig)
    methods = _axis(ra, "method", rd.method)
    backends = [b for b in session.backends if supports_any(technique, session.entry(b))]
    noted = session.resource(("ibl", "sweep_noted"), set)  # units() runs twice (check_sweep, then the sweep): one note each
    notes = [f"no units for --backend {b}: {support(technique, session.entry(b)).reason}" for b in session.backends
             if b not in backends]
    for b in list(backends):  # lit scenes on peers with emission-only captures, area lights, opacity maps
        why = scene_reason(session.scene, b)
        if why is not None:
            backends.remove(b)
            notes.append(f"no units for --backend {b}: {why}")
    for b in backends:
        for m in methods:
            sup = support(technique, session.entry(b), method=m)
            if not sup:
                notes.append(f"--reflection {m} left out of the units of --backend {b} ({sup.reason})")
    for n in notes:
        if n not in noted:
            noted.add(n)
            log.warning("note: image-based lighting: %s", n)
    return [IblUnit(b, k, m, int(c), p, int(n), lod, irr, f)
            for b in backends for k in receivers(session.scene) for m in methods
            if m in CAPTURE_METHODS and support(technique, session.entry(b), method=m)
            for c in _axis(ra, "cube_resolution", rd.cube_resolution) for p in _axis(ra, "probe", rd.probe)
            for n in _axis(ia, "samples", d.samples) for lod in _axis(ia, "lod", d.lod)
            for irr in _axis(ia, "irradiance", d.irradiance) for f in _axis(ia, "filtered", d.filtered)]


def check(session, us) -> None:
    """A box-method capture point outside the proxy box is refused before anything renders (OptionError)."""
    from texval.rasterized.reflections import check_capture_in_box, default_capture, proxy_box

    for u in us:
        if u.method == "box":
            rcfg = u.configs()[1]
            c = rcfg.probe if rcfg.probe is not None else default_capture(session.scene, u.object)
            check_capture_in_box(c, proxy_box(session.scene, rcfg), probe_given=rcfg.probe is not None, mirror=u.object)


def reference_spp(session) -> int:
    from texval.techniques.radiance import RadianceConfig, check_spp

    spp = session.axes(RadianceConfig).get("reference_spp")
    return check_spp(SWEEP_REFERENCE_SPP if spp is None else int(spp))


def depends(session, unit: IblUnit) -> dict:
    """What a unit depends on besides the scene and the code: the unit and the radiance reference's samples (in a
    lit scene also the shadow-map settings that light its capture)."""
    settings = {"reference_spp": reference_spp(session), "passes": PASSES}
    if session.scene.lights:
        settings["shadows"] = session.raster_settings("moderngl").to_dict()
    return {"kind": "ibl", "unit": unit.record(), "settings": settings}


def payloads(session, us) -> dict:
    """The radiance reference (cached; in a lit scene the reference of lit surroundings) and the reference frame's
    object ids, once for every unit."""
    from texval.techniques.ibl import cached_reference

    if not us:
        return {}
    spp = reference_spp(session)
    session.say(f"image-based lighting: radiance reference at {spp} spp")
    rad, _ = cached_reference(session.scene)(session.scene, spp_per_pass=spp // PASSES, passes=PASSES, use_cache=session.use_cache)
    ids = session.reference(shaded=False, cached=True).object_id
    payload = {"rad": rad, "ids": ids}
    return {u.key(): payload for u in us}


def _renderer(session):
    from texval.rasterized.reflections import ReflectionRenderer

    return session.resource(("ibl", "sweep_renderer"), lambda: ReflectionRenderer(session.gl()))


def _capture(session, unit: IblUnit, rcfg):
    """The receiver's capture (faces, point, ms), shared by the units with the same receiver, resolution and probe;
    in a lit scene lit by the lights' capture shadow maps (made once), as ``compare``'s."""
    from texval.techniques.ibl.evaluate import capture_faces

    r = _renderer(session)
    scene = session.scene
    shadow = session.raster_settings("moderngl") if scene.lights else None
    maps = session.resource(("ibl", "sweep_maps"), lambda: r.shadow_maps(scene, shadow)[1] if scene.lights else ())
    warmed = session.resource(("ibl", "sweep_warmed"), set)
    if unit.cube_resolution not in warmed:
        capture_faces(r, scene, unit.object, rcfg, maps, shadow)  # shader compilation stays out of capture_ms
        warmed.add(unit.cube_resolution)
    return session.resource(("ibl", "sweep_capture", unit.object, unit.cube_resolution, unit.probe),
                            lambda: capture_faces(r, scene, unit.object, rcfg, maps, shadow))


def run_unit(session, unit: IblUnit, payload):
    """One unit: the receiver's images and entry (as ``compare`` makes them), its rows and its image."""
    from texval.rasterized.reflections import proxy_box
    from texval.techniques.base import UnitResult
    from texval.techniques.ibl.evaluate import material_reason, receiver_images
    import math
    from dataclasses import replace

    from texval.techniques.ibl.metrics import PEERS, ibl_entry, peer_entry_of, peer_material_reason
    from texval.techniques.radiance import region

    scene = session.scene
    icfg, rcfg = unit.configs()
    mat = scene.material_of(scene.objects[unit.object])
    why = material_reason(mat) or (peer_material_reason(mat, unit.backend) if unit.backend in PEERS else None)
    if why is None and unit.backend == "babylon":  # Babylon's box lookup starts at the box's centre (no other --probe)
        why = session.renderer("babylon").reflection_unsupported(scene, rcfg)
    if why is not None:
        entry = {"object": unit.object, "material": mat.name, "status": "unsupported", "reason": why}
        return UnitResult({"unit": unit.record(), "entry": entry, "row": _row(scene, unit, entry), "nv_rows": [], "image": None,
                           "key": unit.key(), "viewer": None})
    gbuf = session.resource(("ibl", "sweep_gbuffer"), lambda: _renderer(session).shadows.gbuffer(scene)[:3])
    faces, capture, ms = _capture(session, unit, rcfg)
    box = proxy_box(scene, rcfg) if rcfg.method == "box" else None
    imgs = receiver_images(scene, unit.object, faces, gbuf, icfg, rcfg, capture, box)
    imgs.timing_ms["capture"] = ms
    rad = payload["rad"]
    mask = region(payload["ids"], gbuf[2], [unit.object])
    if unit.backend in PEERS:
        r = session.renderer(unit.backend)
        args = (unit.samples,) if unit.backend == "babylon" else ()  # Babylon's HDRFiltering quality is --ibl-samples
        peer = r.render_ibl(scene, rcfg, unit.object, math.sqrt(mat.roughness), *args)
        mask = mask & region(payload["ids"], peer["object_id"], [unit.object])
        entry = peer_entry_of(unit.backend)(scene, unit.object, imgs, peer, rad, mask, icfg, rcfg)
        imgs = replace(imgs, split=np.asarray(peer["image"], np.float64))  # the image shows the peer's in the split sum's place
    else:
        entry = ibl_entry(scene, unit.object, imgs, rad, mask, icfg, rcfg)
    name = f"{unit.key()}.png"
    files = {f"images/{name}": panels_png(rad.mean, imgs, mask), **viewer_files(unit, rad.mean, imgs)}
    script = UNIT_SCRIPT.format(key=unit.key())
    doc = {"unit": unit.record(), "entry": entry, "row": _row(scene, unit, entry),
           "nv_rows": [{**_setting(scene, unit, entry), **b} for b in entry["by_nv"]], "image": name,
           "key": unit.key(), "viewer": script if script in files else None}
    return UnitResult(doc, files)


#: The unit's float images (EXR, cropped to the receiver as its four-panel image is): the reference of the receiver
#: (every unit of that receiver writes the same bytes), the unit's split sum (three.js's image for that backend) and
#: its lobe over the capture.
REFERENCE_EXR, SPLIT_EXR, LOBE_EXR = "images/ibl_reference_O{object}.exr", "images/{key}_split.exr", "images/{key}_lobe.exr"


def viewer_files(unit: IblUnit, ref_mean, imgs) -> dict:
    """The EXRs of the unit's viewer and its data (:func:`texval.reports.viewer.unit_files`): reference, split sum
    (or the web engine's own image, three.js's or Babylon's) and lobe, cropped to the receiver (4 px around), and their |error| against the reference."""
    from texval.kit.images import RADIANCE_ERROR_LABEL
    from texval.reports.viewer import unit_files

    from texval.techniques.ibl.report import PEER_TITLES

    ys, xs = _crop(imgs.pixels)
    split = PEER_TITLES.get(unit.backend, "split sum")
    return unit_files(unit.key(), f"image-based lighting, object {unit.object}, {unit.backend} {unit.method} {unit.cube_resolution}, "
                      f"N={unit.samples}",
                      [("reference (Mitsuba)", REFERENCE_EXR.format(object=unit.object), np.asarray(ref_mean)[ys, xs]),
                       (split, SPLIT_EXR.format(key=unit.key()), np.asarray(imgs.split)[ys, xs]),
                       ("lobe over the capture", LOBE_EXR.format(key=unit.key()), np.asarray(imgs.lobe)[ys, xs])],
                      error_unit=RADIANCE_ERROR_LABEL + f" (every pixel of the crop; the split sum and the lobe are 0 off object {unit.object})",
                      attributes={"crop": [int(ys.start or 0), int(xs.start or 0)]})


def _setting(scene, unit: IblUnit, entry: dict) -> dict:
    from texval.rasterized.reflections import default_capture

    cap = entry.get("capture")
    centre = np.asarray(default_capture(scene, unit.object), np.float64)
    return {"scene": scene.name, "backend": unit.backend, "object": unit.object, "material": entry.get("material"),
            "roughness": entry.get("roughness"), "method": unit.method, "cube_resolution": unit.cube_resolution,
            "probe_x": cap[0] if cap else None, "probe_y": cap[1] if cap else None, "probe_z": cap[2] if cap else None,
            "probe_offset": float(np.linalg.norm(np.asarray(cap) - centre)) if cap else None,
            "ibl_samples": unit.samples, "ibl_lod": unit.lod, "irradiance": unit.irradiance, "ibl_filtered": unit.filtered}


def _row(scene, unit: IblUnit, entry: dict) -> dict:
    from texval.techniques.ibl.metrics import PARTS

    t = entry.get("timing_ms") or {}
    row = {**_setting(scene, unit, entry), "status": entry["status"], "reason": entry.get("reason"),
           **{k: entry.get(k) for k in ("receiver_pixels", "reference_spp", "reference_noise", "significant_share", *PARTS,
                                        "texval_split_sum_mae", "multiscatter_mae", "radiance_mae_without_multiscatter",
                                        "multiscatter_explained")},
           **{f"{k}_ms": t.get(k) for k in ("capture", "prefilter", "lookup", "sh9", "convolve", "lobe", "main_pass")}}
    if entry["status"] == "ok":
        peer = unit.backend in ("threejs", "babylon")  # the engine's own capture + prefilter + main pass
        paid = ("capture", "prefilter", "main_pass") if peer else ("capture", "prefilter", "lookup", unit.irradiance)
        row["technique_ms"] = round(sum(t.get(k, 0.0) for k in paid), 3)
    return row


def _crop(mask: np.ndarray, pad: int = 4) -> tuple[slice, slice]:
    """The bounding box of ``mask`` with ``pad`` pixels around it (the whole view when it is empty)."""
    if not mask.any():
        return slice(None), slice(None)
    ys, xs = np.nonzero(mask)
    H, W = mask.shape
    return slice(max(ys.min() - pad, 0), min(ys.max() + pad + 1, H)), slice(max(xs.min() - pad, 0), min(xs.max() + pad + 1, W))


def panels_png(ref_mean, imgs, mask) -> bytes:
    """Reference | split sum | lobe | heat map of |split sum - reference| on ``mask``, cropped to the receiver, one exposure."""
    from PIL import Image

    from texval.kit.images import RADIANCE_ERROR_LABEL, error_heat, exposure, png_bytes, preview, with_colorbar

    ys, xs = _crop(imgs.pixels)
    ref = np.asarray(ref_mean, np.float64)[ys, xs]
    ex = exposure(ref, float64=True)
    heat, vmax = error_heat(ref, imgs.split[ys, xs], mask[ys, xs])
    tiles = [preview(ref, exposure=ex), preview(imgs.split[ys, xs], exposure=ex), preview(imgs.lobe[ys, xs], exposure=ex), heat]
    im = Image.fromarray(np.concatenate(tiles, axis=1))
    im = im.resize((IMAGE_WIDTH, max(1, round(im.size[1] * IMAGE_WIDTH / im.size[0]))), Image.NEAREST)
    return png_bytes(with_colorbar(np.asarray(im), vmax, RADIANCE_ERROR_LABEL, columns=(3 * IMAGE_WIDTH // 4, IMAGE_WIDTH)))


def write_outputs(store, us) -> None:
    """``ibl.csv``, ``ibl_nv.csv`` and ``images/ibl_index.json`` from the matching unit files."""
    store.write_unit_csv(us, IBL.file, IBL.names, "ibl_index.json", ("unit", "image", "key", "viewer"))
    nv = []
    for u in us:
        d = store.load(u.key())
        if d is not None:
            nv += d["nv_rows"]
    IBL_NV.write(store.out / IBL_NV.file, nv)
