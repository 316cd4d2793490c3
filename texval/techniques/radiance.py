"""What the techniques judged on radiance share: specular maps, opacity maps and light maps.

Each of them (``texval/techniques/{specular_map,opacity_map,light_map}``)
adds one entry to the results contract's ``images`` list, scored against
one radiance reference that the session builds once for all of them
(:func:`shared`: the techniques register their test images, and the
reference's spp is chosen so that every one's error is resolved):

``specular_map``
    Objects with a ``glossy`` material (the specular weight, constant or a
    specular map, and the GGX lobe). The raster frame is the shadow-mapped
    frame of :class:`texval.rasterized.shadows.ForwardRenderer`, whose
    lighting pass evaluates the same BRDF as the Mitsuba conversion
    (``brdf.glsl``; matched to Mitsuba's ``eval`` in ``tests/test_brdf.py``).
``opacity_map``
    Objects whose material has an ``opacity`` map. The rasterizer alpha-tests
    at ``alpha_threshold`` in the main pass and, with ``shadow_alpha``, in
    the depth pass. Adds ``coverage_error`` (the share of the cut-out
    objects' screen footprint whose visible surface differs from the
    reference's) and ``shadows``: per light, acne and leak rates on the
    receivers behind cut-out casters (pixels whose shadow ray meets a
    cut-out caster). ``counterpart`` holds the same numbers with
    ``shadow_alpha`` flipped, which shows the classic bug (``off``: the
    cut-out object casts a solid shadow).
``lightmap``
    Only with a :class:`~texval.techniques.light_map.config.LightmapConfig`
    (``--lightmap-resolution``): every object with texture coordinates and a
    plain diffuse material is baked by Mitsuba (irradiance per texel with
    shadows, :mod:`texval.reference.lightmap`) and drawn as albedo x light
    map / pi with the configured filter; the other objects keep dynamic
    shadow mapping. Adds ``edge_mae`` (the error within
    :data:`EDGE_PX` pixels of a reference shadow edge, where the light map's
    resolution shows), the bake's cost and ``bake_frame_ratio``, the bake's
    cost in frames of dynamic shadow mapping of the same scene.

Every entry has the image-error keys of the contract (``mae``, ``flip_mean``,
``delta_e2000_mean``, ``ssim``) and how they were taken: radiance goes above 1
(highlights), so ``flip_mean`` is HDR-FLIP (``flip_mode: "HDR"``, with its
``flip_exposure`` range taken from the reference) and SSIM's dynamic range is
the reference's (``ssim_data_range``), see
:func:`texval.compare.images.image_metrics`; then ``technique``, ``objects``, ``pixels``,
``significant_share`` (share of the pixels whose difference the
reference's noise does not explain: per-pixel z-test at a Šidák-corrected
family-wise level :data:`ALPHA`, Student's t with passes - 1 degrees of
freedom, :mod:`texval.compare.noise`), ``reference_spp``,
``reference_noise`` (mean standard error of the reference over the pixels)
and ``noise_to_error`` (that noise divided by ``mae``).

Pixels scored
    Those where the reference and the raster both see one of the technique's
    objects, eroded by :data:`ERODE_PX` pixel: the reference integrates each
    pixel's area, the rasterizer samples its centre, so silhouette pixels
    mix surfaces in one and not the other; that is antialiasing, not the
    technique. For opacity maps the pixels are the cut-out objects' full
    silhouette (alpha test off) and the receivers behind them, eroded the
    same way, whatever each renderer sees there: a surface the alpha test
    gets wrong is the technique's error and is counted.

Reference spp
    Chosen so that the reference's noise is well below the technique's
    error: :data:`PASSES` passes of :data:`START_SPP_PER_PASS` samples,
    doubled until, for every technique, ``reference_noise <= NOISE_TO_ERROR
    * mae`` (``error_resolved``) or ``mae <= UNRESOLVED_FACTOR *
    reference_noise`` (the error is at the reference's noise floor: the
    technique agrees with the reference to within what it resolves), or
    until :data:`MAX_SPP` samples per pixel (``--reference-spp`` fixes it
    instead). The spp, the noise and ``error_resolved`` are recorded.

Direct light only
    The rasterizer models direct light from the scene's lights, so the
    reference is Mitsuba's ``direct`` integrator (no interreflection). Where
    opacity maps are present it is texval's direct estimator built on
    Mitsuba's ray queries and the ``mask`` BSDF, with shadow rays continued
    through transparent hits (Mitsuba's own integrators give cut-outs solid
    shadows); each entry's ``integrator`` and ``reference_note`` say which.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from texval.errors import OptionError
from texval.kit.options import flag, option

log = logging.getLogger("texval")

#: Family-wise significance level of the per-pixel z-test.
ALPHA = 0.01
#: Pixels within this distance (px) of a reference shadow edge count for ``edge_mae``.
EDGE_PX = 3.0
#: Silhouette pixels dropped from every technique's region (see module docstring).
ERODE_PX = 1
#: Reference passes (the variance comes from the spread between passes). The
#: z-test uses Student's t with PASSES - 1 degrees of freedom; at the Sidak
#: level of 3 x 10^5 tests its threshold is about 8 standard errors with 32
#: passes (against 25 with 8), so the test keeps its power.
PASSES = 32
START_SPP_PER_PASS = 4
MAX_SPP = 1024
#: The reference is fine enough when its noise is at most this times the technique's MAE ...
NOISE_TO_ERROR = 0.2
#: ... or when the MAE is within this factor of the noise: the technique's
#: error is then below what the reference resolves (more samples shrink
#: both), the entry says ``error_resolved: false`` and the z-test decides.
UNRESOLVED_FACTOR = 2.0

def region(ref_ids: np.ndarray, ras_ids: np.ndarray, objects, erode: int = ERODE_PX) -> np.ndarray:
    """Pixels where both renderers see one of ``objects``, eroded by ``erode`` px.

    Parameters
    ----------
    ref_ids, ras_ids : ndarray, shape (H, W), int
        Object id per pixel (-1: nothing), reference and raster.
    objects : iterable of int
    erode : int
        Pixels dropped at the region's border (binary erosion with a 3 x 3
        square, ``erode`` times).

    Returns
    -------
    ndarray, shape (H, W), bool
    """
    if ref_ids.shape != ras_ids.shape:
        raise ValueError(f"object-id images differ in shape: {ref_ids.shape} vs {ras_ids.shape}")
    objs = np.asarray(list(objects), dtype=np.int64)
    return eroded(np.isin(ref_ids, objs) & np.isin(ras_ids, objs) & (ref_ids == ras_ids), erode)


def coverage_error(ref_ids: np.ndarray, ras_ids: np.ndarray, footprint: np.ndarray) -> float:
    """Share of ``footprint`` pixels whose visible object differs between the two renderers.

    Parameters
    ----------
    ref_ids, ras_ids : ndarray, shape (H, W), int
        Visible object per pixel (-1: nothing): the reference's first surface
        with opacity >= 0.5, the rasterizer's alpha-tested one.
    footprint : ndarray, shape (H, W), bool
        The pixels to judge: the cut-out objects' full silhouette (drawn
        without the alpha test) in either renderer.

    Returns
    -------
    float
        NaN for an empty footprint.
    """
    if not (ref_ids.shape == ras_ids.shape == footprint.shape):
        raise ValueError(f"shapes differ: {ref_ids.shape}, {ras_ids.shape}, {footprint.shape}")
    n = int(footprint.sum())
    return float(((ref_ids != ras_ids) & footprint).sum() / n) if n else float("nan")


def shadow_edge_distance(ref_frame) -> np.ndarray:
    """Distance (px) to the nearest reference shadow edge of any light, shape (H, W); inf without edges."""
    from texval.compare.shadow import boundary_distance

    dist = None
    for lf in ref_frame.lights:
        d = boundary_distance(lf.visibility > 0.5, mask=lf.receivers)
        dist = d if dist is None else np.minimum(dist, d)
    if dist is None:
        return np.full(ref_frame.object_id.shape, np.inf)
    return dist


def significant_pixels(reference, test: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The pipeline's z-test: pixels of ``mask`` whose difference from the noisy reference is significant.

    Student's t with ``reference.passes - 1`` degrees of freedom (the
    variance of the mean is estimated from the spread of that many passes),
    at the Šidák-corrected family-wise level :data:`ALPHA`
    (:func:`texval.compare.noise.significant_map`). Both the entry's
    ``significant_share`` and the ``{technique}_significant.png`` image come
    from here.
    """
    from texval.compare.noise import significant_map

    return significant_map(reference.mean, reference.var_of_mean, np.nan_to_num(test), mask=mask, alpha=ALPHA,
                           dof=reference.passes - 1)


def image_entry(technique: str, objects, reference, test: np.ndarray, mask: np.ndarray, maps: dict | None = None) -> dict:
    """Image error of ``test`` against a radiance reference over ``mask`` (see module docstring).

    ``maps``, when given, receives the FLIP map ``flip_mean`` averages (``maps["flip"]``,
    :func:`texval.compare.images.image_metrics`); :func:`write_images` writes it.

    Parameters
    ----------
    technique : str
    objects : list of int
    reference : RadianceReference
        ``mean`` and ``var_of_mean`` (H, W, 3), ``spp``, ``passes``.
    test : ndarray, shape (H, W, 3), float32, linear radiance
    mask : ndarray, shape (H, W), bool
    """
    from texval.compare.images import image_metrics
    from texval.compare.noise import noise_level

    test = np.nan_to_num(np.asarray(test, np.float32))
    n = int(mask.sum())
    entry = {"technique": technique, "objects": list(objects), "pixels": n}
    if n == 0:
        keys = ("mae", "flip_mean", "delta_e2000_mean", "ssim", "significant_share", "reference_noise", "noise_to_error",
                "error_resolved")
        why = "no pixel to score: the objects are not seen as the same object by both renderers (inside a 1 px border)"
        keys += ("flip_mode", "ssim_data_range")  # how the metrics were taken: none were
        entry.update({k: None for k in keys}, **{f"{k}_reason": why for k in keys})
    else:
        m = image_metrics(reference.mean, test, mask=mask, maps=maps)
        noise = noise_level(reference.var_of_mean, mask=mask)
        entry.update(
            {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in m.items()},
            significant_share=float(significant_pixels(reference, test, mask)[mask].mean()),
            reference_noise=noise,
            noise_to_error=(noise / m["mae"]) if m["mae"] > 0 else None,
            error_resolved=bool(m["mae"] > 0 and noise <= NOISE_TO_ERROR * m["mae"]),
        )
        if not m["mae"] > 0:
            entry["noise_to_error_reason"] = "the raster image equals the reference on every scored pixel (error 0)"
    entry.update(reference_spp=int(reference.spp), reference_passes=int(reference.passes),
                 integrator=reference.integrator, reference_note=reference.note, significance_level=ALPHA)
    return entry


def opacity_error_masks(v_ref: np.ndarray, v: np.ndarray, behind: np.ndarray) -> dict:
    """The acne and leak pixels of the ``shadows`` entry of an opacity map, for its overlays.

    Exactly the pixels :func:`light_shadow_entries` counts: the contract's
    definitions (:func:`texval.compare.shadow.error_masks`) over the
    receivers behind cut-out casters, so acne excludes the 2 px band
    around the reference's shadow boundaries (found within those
    receivers), and the overlay's red pixels divided by the eligible ones
    is the entry's ``acne_rate``.

    Parameters
    ----------
    v_ref : ndarray, shape (H, W)
        Reference visibility V* of the light (1 = lit).
    v : ndarray, shape (H, W)
        Raster shadow factor V; NaN (nothing drawn) counts as lit.
    behind : ndarray, shape (H, W), bool
        The light's receivers whose shadow ray meets a cut-out caster.
    """
    from texval.compare.shadow import error_masks

    return error_masks(np.asarray(v_ref) > 0.5, np.where(np.isnan(v), 1.0, v), mask=behind)


def light_shadow_entries(scene, ref, ras, lights, behind: str = "cutout_shadowed") -> list[dict]:
    """Per light: shadow metrics on the receivers behind cut-out casters."""
    from texval.compare.shadow import shadow_metrics

    out = []
    for i in lights:
        rl = ref.light(i)
        try:
            tl = ras.light(i)
        except KeyError:
            continue
        sel = rl.extra.get(behind) if rl.extra else None
        if sel is None:
            raise RuntimeError(f"reference light {i} has no {behind!r} mask (was it loaded from an old cache?)")
        mask = rl.receivers & sel
        v = np.where(np.isnan(tl.visibility), 1.0, tl.visibility)
        m = shadow_metrics(rl.visibility > 0.5, v, mask=mask)
        out.append({"light": i, "receiver_pixels": m["receiver_pixels"], "acne_rate": m["acne_rate"],
                    "leak_rate": m["leak_rate"], "boundary_error_px": m["boundary_error_px"]})
    return out


def finish_entry(tech: str, objects, reference, img, mask, extra: dict, maps: dict | None = None) -> dict:
    """:func:`image_entry` plus the technique's own keys (``edge_mae`` from ``edge_mask``); ``maps`` as there."""
    from texval.compare.images import mae

    e = image_entry(tech, objects, reference, img, mask, maps)
    x = dict(extra)
    if "edge_mask" in x:
        em = x.pop("edge_mask")
        x["edge_pixels"] = int(em.sum())
        x["edge_mae"] = mae(reference.mean, np.nan_to_num(img), mask=em) if em.any() else None
        if x["edge_mae"] is None:
            x["edge_mae_reason"] = "no scored pixel is within reach of a reference shadow edge"
    e.update(x)
    e["status"] = "ok"
    return e


def eroded(mask: np.ndarray, erode: int = ERODE_PX) -> np.ndarray:
    from scipy import ndimage

    if erode > 0 and mask.any():
        return ndimage.binary_erosion(mask, structure=np.ones((3, 3), bool), iterations=erode, border_value=0)
    return mask


def choose_reference(scene, tests: dict, fixed_spp, say, use_cache, cached=None):
    """The radiance reference at the spp rule of the module docstring.

    ``cached`` renders it (``(scene, spp_per_pass=, passes=, use_cache=) -> (reference, hit)``; default
    :func:`texval.reference.radiance_cache.cached_radiance`).
    """
    from texval.compare.images import mae
    from texval.compare.noise import noise_level
    from texval.reference.radiance_cache import cached_radiance

    render = cached or cached_radiance
    if fixed_spp is not None:
        check_spp(fixed_spp)
        ref, hit = render(scene, spp_per_pass=fixed_spp // PASSES, passes=PASSES, use_cache=use_cache)
        say(f"radiance reference: {ref.spp} spp ({ref.integrator}, {'cache' if hit else f'{ref.timing_ms / 1e3:.1f} s'})")
        return ref
    spp_pass = START_SPP_PER_PASS
    while True:
        ref, hit = render(scene, spp_per_pass=spp_pass, passes=PASSES, use_cache=use_cache)
        worst, settled = 0.0, True
        for img, mask in tests.values():
            if not mask.any():
                continue
            err = mae(ref.mean, np.nan_to_num(img), mask=mask)
            noise = noise_level(ref.var_of_mean, mask=mask)
            worst = max(worst, noise / err if err > 0 else np.inf)
            settled &= bool(noise <= NOISE_TO_ERROR * err or err <= UNRESOLVED_FACTOR * noise)
        say(f"radiance reference: {ref.spp} spp ({ref.integrator}, {'cache' if hit else f'{ref.timing_ms / 1e3:.1f} s'}), "
            f"noise/error {worst:.3g}")
        if settled or spp_pass * 2 * PASSES > MAX_SPP:
            return ref
        spp_pass *= 2


@dataclass(frozen=True)
class RadianceConfig:
    """The radiance reference's samples, one option group shared by the three radiance techniques.

    Attributes
    ----------
    reference_spp : int or None
        Samples per pixel of the radiance reference (a multiple of
        :data:`PASSES`, at least ``2 * PASSES``); None: chosen by the rule of
        the module docstring (``texval compare``) or :data:`SWEEP_REFERENCE_SPP`
        (``texval sweep``). Checked when a technique uses it.
    """

    #: Its help panel: the three techniques' (:func:`texval.kit.options.panel`).
    PANEL = "Radiance techniques"

    reference_spp: int | None = field(default=None, metadata=option(
        "--reference-spp", "Radiance reference samples per pixel (default: chosen so its noise is well below the error).",
        kind=int, sweep="single", sweep_help="Radiance reference samples per pixel for the light-map axis (default 256)."))

    def to_dict(self) -> dict:
        return {"reference_spp": self.reference_spp}


#: Reference samples per pixel of a sweep (32 passes of 8).
SWEEP_REFERENCE_SPP = 256


def check_spp(spp: int) -> int:
    """``spp`` when it is a multiple of :data:`PASSES` and at least ``2 * PASSES``; OptionError naming the flag otherwise."""
    if spp < 2 * PASSES or spp % PASSES:
        raise OptionError(flag(RadianceConfig, "reference_spp"), f"must be a multiple of {PASSES} and at least {2 * PASSES}, got {spp}")
    return spp


class Shared:
    """The radiance reference the session builds once for every radiance technique (:func:`shared`).

    Techniques :meth:`register` their test images (image, scored mask) in
    their ``prepare``; :meth:`reference` then chooses the spp over all of
    them (:func:`choose_reference`) on its first call. ``cached`` and
    ``stem`` make another reference by the same rule (image-based
    lighting's in lit scenes): its renderer (:func:`choose_reference`) and
    the stem of its files and timing key.
    """

    def __init__(self, session, *, cached=None, stem: str = "radiance_reference"):
        self.session = session
        self.tests: dict = {}
        self._ref = None
        self.cached = cached
        self.stem = stem

    def register(self, technique: str, image, mask) -> None:
        self.tests[technique] = (image, mask)

    def reference(self):
        if self._ref is None:
            s = self.session
            fixed = s.config(RadianceConfig).reference_spp
            self._ref = choose_reference(s.scene, self.tests, fixed, s.say, s.use_cache, self.cached)
        return self._ref

    def timing(self) -> dict:
        return {self.stem: round(float(self.reference().timing_ms), 3)}

    def write_reference(self, out: Path, scene, result: dict) -> list[Path]:
        """The reference's mean and variance (EXR) and its preview, in ``out`` (every technique may call it: same files)."""
        from texval.kit.images import exposure, preview, write_exr, write_png

        ref = self.reference()
        ex = exposure(ref.mean, float64=True)
        attrs = {"scene": scene.name, "versions": result["versions"], "settings": result["settings"]}
        return [
            write_exr(out / f"{self.stem}.exr", ref.mean, {**attrs, "image": f"reference radiance, {ref.integrator}, {ref.spp} spp"}),
            write_exr(out / f"{self.stem}_var.exr", ref.var_of_mean, {**attrs, "image": "variance of the reference mean"}),
            write_png(out / f"{self.stem}.png", preview(ref.mean, exposure=ex)),
        ]


def shared(session) -> Shared:
    """The session's one :class:`Shared` radiance reference."""
    return session.resource("radiance_reference", lambda: Shared(session))


def unsupported(session, technique, objects) -> dict:
    """The ``images`` entry of a technique the backend cannot do (its requirement against the backend's
    capabilities, with the reason), or None."""
    sup = session.entry().check(technique.requires())
    if sup:
        return None
    return {"technique": technique.entry_technique, "objects": objects, "status": "unsupported", "reason": sup.reason}


#: The FLIP map of one ``images`` entry in ``compare --out`` (``{technique}``: the entry's ``technique``).
FLIP_MAP_NAME = "{technique}_flip.exr"


def write_images(out: Path, scene, result: dict, entry: dict, reference, test, mask, maps: dict | None = None) -> list[Path]:
    """The raster image, error heat map (with colour bar) and significant pixels of one ``images`` entry, and
    the FLIP map ``flip_mean`` averaged (:data:`FLIP_MAP_NAME`, :func:`texval.kit.images.write_flip_map`) where ``maps`` has it."""
    from texval.kit.images import (RADIANCE_ERROR_LABEL, error_heat, exposure, overlay, preview, with_colorbar, write_exr,
                                   write_flip_map, write_png)

    t = entry["technique"]
    ex = exposure(reference.mean, float64=True)
    attrs = {"scene": scene.name, "versions": result["versions"], "settings": result["settings"]}
    files = [write_exr(out / f"{t}_raster.exr", np.nan_to_num(test), {**attrs, "image": f"{t} raster radiance"}),
             write_png(out / f"{t}_raster.png", preview(np.nan_to_num(test), exposure=ex))]
    heat, vmax = error_heat(reference.mean, test, mask)
    entry.setdefault("error_scale", vmax)
    files.append(write_png(out / f"{t}_error.png", with_colorbar(heat, vmax, RADIANCE_ERROR_LABEL)))
    sig = significant_pixels(reference, test, mask)
    files.append(write_png(out / f"{t}_significant.png", overlay(reference.mean, sig, np.zeros_like(sig), exposure=ex)))
    if maps and maps.get("flip") is not None and entry.get("flip_mean") is not None:
        files.append(write_flip_map(out / FLIP_MAP_NAME.format(technique=t), maps["flip"], mask, attrs,
                                    f"{t} HDR-FLIP map over the scored pixels (its mean: flip_mean)"))
    return files


def radiance_bench(technique, session, case, repeat: int) -> dict:
    """One bench case of a radiance technique: its image entry against a reference at the case's fixed spp.

    The technique's ``bench_measure(session, repeat)`` gives ``(image, mask,
    extra, raster_ms, technique_ms)``; the reference is the cached radiance
    reference at ``case.settings["reference_spp"]``.
    """
    from texval.reference.radiance_cache import cached_radiance

    img, mask, extra, raster_ms, technique_ms = technique.bench_measure(session, repeat)
    spp = check_spp(int(case.settings["reference_spp"]))
    rad, _ = cached_radiance(session.scene, spp_per_pass=spp // PASSES, passes=PASSES, use_cache=session.use_cache)
    e = finish_entry(technique.entry_technique, technique.objects(session.scene), rad, img, mask, extra)
    keep = ("technique", "status", "pixels", "mae", "significant_share", "reference_spp", "reference_noise", "edge_mae")
    return {"entries": [{k: e[k] for k in keep if k in e}], "raster_ms": raster_ms, "technique_ms": technique_ms}


def summary_rows(result: dict, technique: str, notes=None) -> list:
    """The command line's table rows of the ``images`` entries of ``technique`` (``notes(entry)`` adds its own keys)."""
    def g(x, fmt=".4g"):
        return "-" if x is None else format(x, fmt)

    rows = []
    for e in result.get("images", []):
        if e["technique"] != technique:
            continue
        if e["status"] != "ok":
            rows.append([e["technique"], f"unsupported: {e['reason']}", *[""] * 9])
            continue
        rows.append([e["technique"], "ok", str(e["pixels"]), g(e["mae"]), g(e["flip_mean"]), g(e["delta_e2000_mean"], ".3f"),
                     g(e["ssim"]), g(e["significant_share"]), str(e["reference_spp"]), g(e["reference_noise"]),
                     notes(e, g) if notes else ""])
    return rows


SUMMARY_COLUMNS = ["technique", "status", "pixels", "mae", "flip", "dE2000", "ssim", "significant", "ref spp", "ref noise", "notes"]
SUMMARY_TITLE = "textured techniques (radiance against the reference)"
