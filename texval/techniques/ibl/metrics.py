"""The ``ibl`` result entry of one receiver: its error parts, overall and by roughness and N.V bin.

Every part is a mean absolute linear-RGB difference (W/(m^2 sr)) over the
same pixels (the receiver's, seen by both renderers, eroded by one pixel as
for the radiance techniques):

``radiance_mae``       the ``--ibl`` image against the Mitsuba reference;
``split_sum_error``    split sum against the lobe integral (v = n and the separated integral);
``capture_error``      the lobe integral against the reference (parallax, resolution, the probe's view);
``lod_error``          split sum against the split sum prefiltered exactly at the pixel's alpha;
``irradiance_error``   the diffuse part with sh9 against it with convolve (null without a diffuse part).

A part that does not apply is null with ``<part>_reason``; so is every
part of a bin without pixels.
"""

from __future__ import annotations

import numpy as np

#: Bin edges of ``by_roughness`` (GGX alpha) and ``by_nv`` (N.V).
ROUGHNESS_EDGES = (0.0, 0.05, 0.15, 0.4, 0.8, 1.0)
NV_EDGES = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: The integrator of the lit scenes' reference (:data:`texval.reference.lit_surroundings.INTEGRATOR`).
LIT_INTEGRATOR = "texval_lit_surroundings"
PARTS = ("radiance_mae", "split_sum_error", "capture_error", "lod_error", "irradiance_error")


def _mae(a, b, mask) -> float:
    return float(np.mean(np.abs(a[mask] - b[mask]))) if mask.any() else float("nan")


def parts(imgs, ref_mean, mask, mode: str, alpha) -> dict:
    """The five error parts on ``mask`` (see the module docstring), with reasons where null."""
    out = {}
    if not mask.any():
        why = "no pixel of this receiver is seen by both the reference and the raster view"
        return {**{p: None for p in PARTS}, **{f"{p}_reason": why for p in PARTS}}
    test = imgs.lobe if mode == "lobe" else imgs.split
    out["radiance_mae"] = _mae(test, ref_mean, mask)
    if imgs.exact_prefilter is None:
        why = ("the receiver is diffuse (no specular lobe)" if alpha is None else "the receiver's specular weight is 0")
        out.update({"split_sum_error": None, "split_sum_error_reason": why, "lod_error": None, "lod_error_reason": why})
    else:
        out["split_sum_error"] = _mae(imgs.split, imgs.lobe, mask)
        out["lod_error"] = _mae(imgs.split, imgs.exact_prefilter, mask)
    out["capture_error"] = _mae(imgs.lobe, ref_mean, mask)
    if imgs.diffuse_weight > 0:
        out["irradiance_error"] = _mae(imgs.sh9, imgs.convolve, mask)
    else:
        out.update({"irradiance_error": None,
                    "irradiance_error_reason": "the receiver has no diffuse part (specular weight 1 or albedo 0)"})
    return out


def binned(imgs, ref_mean, mask, mode, alpha, values, edges, key) -> list:
    """One row per bin of ``values`` (H, W): its edges, pixel count and the parts on the bin's pixels."""
    rows = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        last = i == len(edges) - 2
        b = mask & (values >= lo) & ((values <= hi) if last else (values < hi))
        rows.append({f"{key}_min": lo, f"{key}_max": hi, "pixels": int(b.sum()), **parts(imgs, ref_mean, b, mode, alpha)})
    return rows


def ibl_entry(scene, k: int, imgs, ref, mask, icfg, rcfg) -> dict:
    """The ``ibl`` entry of receiver ``k`` (results contract) against the radiance reference ``ref``."""
    from texval.compare.noise import noise_level, significant_share
    from texval.techniques.ibl.evaluate import material_params
    from texval.techniques.radiance import ALPHA

    mat = scene.material_of(scene.objects[k])
    _, s, alpha = material_params(mat)
    ref_mean = np.asarray(ref.mean, np.float64)
    test = imgs.lobe if icfg.mode == "lobe" else imgs.split
    e = {"object": k, "material": mat.name, "roughness": alpha, "status": "ok", "receiver_pixels": int(mask.sum())}
    if alpha is None:
        e["roughness_reason"] = "the receiver is diffuse"
    if mask.any():
        e["reference_noise"] = noise_level(ref.var_of_mean, mask=mask)
        e["significant_share"] = significant_share(ref.mean, ref.var_of_mean, test, mask=mask, alpha=ALPHA, dof=ref.passes - 1)
    else:
        why = "no pixel of this receiver is seen by both the reference and the raster view"
        e.update({"reference_noise": None, "reference_noise_reason": why, "significant_share": None, "significant_share_reason": why})
    e["reference_spp"] = int(ref.spp)
    if ref.integrator == LIT_INTEGRATOR:  # lit scenes: which reference (the direct one of the other scenes is implied)
        e["reference_integrator"], e["reference_note"] = ref.integrator, ref.note
    e.update(parts(imgs, ref_mean, mask, icfg.mode, alpha))
    rough = np.full(mask.shape, np.nan if alpha is None else alpha)
    e["by_roughness"] = binned(imgs, ref_mean, mask & np.isfinite(rough), icfg.mode, alpha, np.nan_to_num(rough, nan=-1.0),
                               ROUGHNESS_EDGES, "roughness")
    e["by_nv"] = binned(imgs, ref_mean, mask, icfg.mode, alpha, np.nan_to_num(imgs.nv, nan=-1.0), NV_EDGES, "nv")
    e["capture"] = [float(x) for x in imgs.capture]
    e["settings"] = {**icfg.to_dict(), **rcfg.to_dict()}
    e["timing_ms"] = {kk: round(float(vv), 3) for kk, vv in imgs.timing_ms.items()}
    return _finite(e)


def _finite(obj):
    """NaN parts (none in the current rules; a guard for strict JSON) as null with a reason."""
    if isinstance(obj, dict):
        out = {}
        for kk, vv in obj.items():
            if isinstance(vv, float) and not np.isfinite(vv):
                out[kk] = None
                out.setdefault(f"{kk}_reason", "not finite on these pixels")
            else:
                out[kk] = _finite(vv)
        return out
    if isinstance(obj, list):
        return [_finite(x) for x in obj]
    return obj


#: Backends whose own engine draws image-based lighting (a peer of texval's split sum), with the peer's name.
PEERS = {"threejs": "three.js PMREMGenerator + MeshStandardMaterial (metalness 1)",
         "babylon": "Babylon.js ReflectionProbe + HDRFiltering + PBRMaterial (metallic 1)"}
#: Why ``lod_error`` is null for three.js: its mips are PMREM's own, inside the engine.
THREE_LOD_REASON = ("three.js's PMREM mips and roughness mapping are inside the engine; texval has no exactly prefiltered "
                    "lookup of them")
#: Why ``lod_error`` is null for Babylon.js: its mips are HDRFiltering's own, inside the engine.
BABYLON_LOD_REASON = ("Babylon's HDRFiltering mips and its lod mapping (0.8 log2(size alphaG)) are inside the engine; texval "
                      "has no exactly prefiltered lookup of them")
_LOD_REASON = {"threejs": THREE_LOD_REASON, "babylon": BABYLON_LOD_REASON}
_PEER_MATERIAL = {"threejs": "three.js's peer is MeshStandardMaterial at metalness 1",
                  "babylon": "Babylon's peer is PBRMaterial at metallic 1"}


def peer_material_reason(mat, backend: str) -> str | None:
    """Why ``backend``'s peer (:data:`PEERS`) cannot draw a receiver's material (None: glossy, constant specular weight 1)."""
    from texval.techniques.ibl.evaluate import material_params

    who = _PEER_MATERIAL[backend]
    if mat.type != "glossy":
        return (f"material {mat.name!r} is {mat.type}: {who} (a pure GGX lobe with F0 = 1); a diffuse receiver has no "
                "such material there")
    _, s, _ = material_params(mat)
    if s != 1.0:
        return (f"material {mat.name!r} has specular weight {s:g}: {who}, a pure GGX lobe with F0 = 1; format 1's "
                "(1 - s) albedo / pi + s GGX mix with s < 1 has no such material without a dielectric Fresnel")
    return None


def three_material_reason(mat) -> str | None:
    """Why three.js's peer cannot draw a receiver's material (None: glossy with a constant specular weight 1)."""
    return peer_material_reason(mat, "threejs")


def three_entry(scene, k: int, imgs, three, ref, mask, icfg, rcfg) -> dict:
    """The ``ibl`` entry of receiver ``k`` drawn by three.js (``three``: ``render_ibl``'s image and timings).

    ``timing_ms`` holds three's (``capture``, ``prefilter``: PMREM,
    ``main_pass``, ``frame``), ``texval_timing_ms`` texval's.

    The parts are :func:`ibl_entry`'s with three's image in the split sum's
    place (``radiance_mae``: three against the reference; ``split_sum_error``:
    three against texval's lobe over texval's capture of the same point and
    resolution; ``capture_error``: that lobe against the reference;
    ``lod_error`` null, :data:`THREE_LOD_REASON`), plus

    ``texval_split_sum_mae``
        texval's own split sum against the reference on the same pixels;
    ``multiscatter_mae``
        the mean of three's multiple-scattering term as texval predicts it,
        (1 - A(N.V, alpha)) E(n) / pi: with F0 = F90 = 1 three's
        Fdez-Agüera compensation adds F_ms E_ms = 1 - E_ss times its
        irradiance / pi; texval takes E_ss as its DFG table A and E(n) as its
        convolved irradiance of its capture (three's own are its DFG fit
        and PMREM's roughest mip);
    ``radiance_mae_without_multiscatter``
        three's image minus that term, against the reference;
    ``multiscatter_explained``
        1 - radiance_mae_without_multiscatter / radiance_mae: the share of
        three's error the compensation explains (1: all of it; negative: the
        term overshoots).
    """
    from texval.techniques.ibl.evaluate import material_params
    from texval.techniques.ibl.lobe import dfg_lookup, dfg_table

    _, _, alpha = material_params(scene.material_of(scene.objects[k]))
    mu = np.nan_to_num(imgs.nv, nan=1.0)
    ms = (1.0 - dfg_lookup(dfg_table(), mu, alpha))[..., None] * imgs.convolve_irradiance / np.pi
    ms = np.where(imgs.pixels[..., None] & (mu > 0)[..., None], ms, 0.0)
    e = peer_entry(scene, k, imgs, three["image"], ms, ref, mask, icfg, rcfg, "threejs")
    e["settings"]["three_roughness"] = float(three["roughness"])  # what the page drew with
    e["timing_ms"] = {kk: round(float(vv), 3) for kk, vv in three["timing_ms"].items()}
    return _finite(e)


def babylon_entry(scene, k: int, imgs, babylon, ref, mask, icfg, rcfg) -> dict:
    """The ``ibl`` entry of receiver ``k`` drawn by Babylon.js (``babylon``: ``render_ibl``'s images, info and timings).

    As :func:`three_entry` (Babylon's image in the split sum's place,
    ``lod_error`` null, :data:`BABYLON_LOD_REASON`), but Babylon lets its
    multiple-scattering compensation be turned off
    (``brdf.useEnergyConservation``), so its term is measured, not
    predicted: ``multiscatter_mae`` is the mean of Babylon's image with the
    compensation (its default, graded as ``radiance_mae``) minus its image
    without, and ``radiance_mae_without_multiscatter`` grades the image
    without against the reference. With F0 = 1 the compensation multiplies
    the split sum by 1 / LUT.y, which cancels Babylon's environment-BRDF
    LUT: the image with it is the prefiltered cube's lookup alone.
    ``settings`` echo ``babylon_roughness`` (sqrt alpha, what the page drew
    with), ``babylon_prefilter_samples`` (HDRFiltering's ``quality``, from
    ``--ibl-samples``) and Babylon's read-back texture facts.
    """
    e = peer_entry(scene, k, imgs, babylon["image"], np.asarray(babylon["image"], np.float64) - babylon["image_no_ms"],
                   ref, mask, icfg, rcfg, "babylon")
    info = babylon.get("info") or {}
    e["settings"].update({"babylon_roughness": float(babylon["roughness"]), "babylon_prefilter_samples": int(babylon["samples"]),
                          "babylon_cube_texture_type": info.get("texture_type"),
                          "babylon_lod_generation_scale": info.get("lod_generation_scale"),
                          "babylon_lod_generation_offset": info.get("lod_generation_offset")})
    e["timing_ms"] = {kk: round(float(vv), 3) for kk, vv in babylon["timing_ms"].items()}
    return _finite(e)


def peer_entry(scene, k: int, imgs, image, ms, ref, mask, icfg, rcfg, backend: str) -> dict:
    """The entry of a peer's ``image`` whose multiple-scattering term is ``ms`` (H, W, 3): the parts of :func:`ibl_entry`
    with the peer's image in the split sum's place, ``lod_error`` null with the backend's reason, and the four
    multiple-scattering names (see :func:`three_entry`). ``timing_ms`` is left as texval's; the caller puts the peer's."""
    from dataclasses import replace

    image = np.asarray(image, np.float64)
    lod_reason = _LOD_REASON[backend]
    e = ibl_entry(scene, k, replace(imgs, split=image), ref, mask, replace(icfg, mode="split-sum"), rcfg)
    e["lod_error"], e["lod_error_reason"] = None, lod_reason
    for b in (*e["by_roughness"], *e["by_nv"]):
        if b.get("pixels"):
            b["lod_error"], b["lod_error_reason"] = None, lod_reason
    ref_mean = np.asarray(ref.mean, np.float64)
    if mask.any():
        e["texval_split_sum_mae"] = _mae(imgs.split, ref_mean, mask)
        e["multiscatter_mae"] = float(np.mean(np.abs(ms[mask])))
        e["radiance_mae_without_multiscatter"] = _mae(image - ms, ref_mean, mask)
        r = e["radiance_mae"]
        e["multiscatter_explained"] = 1.0 - e["radiance_mae_without_multiscatter"] / r if r > 0 else None
        if r <= 0:
            e["multiscatter_explained_reason"] = "the peer's image equals the reference on these pixels (error 0)"
    else:
        why = "no pixel of this receiver is seen by the reference, texval's and the peer's views"
        for key in ("texval_split_sum_mae", "multiscatter_mae", "radiance_mae_without_multiscatter", "multiscatter_explained"):
            e[key], e[f"{key}_reason"] = None, why
    e["texval_timing_ms"] = e["timing_ms"]
    return e


def peer_entry_of(backend: str):
    """The entry function of ``backend``'s peer (:func:`three_entry` or :func:`babylon_entry`)."""
    return {"threejs": three_entry, "babylon": babylon_entry}[backend]
