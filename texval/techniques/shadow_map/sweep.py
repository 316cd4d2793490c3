"""The shadow map's sweep units: one per backend x light x shadow map, over the whole bias axis.

Work units
    One unit per backend x light x shadow map, a map being one combination
    of resolution, slope bias, normal offset, filter and depth format. Each
    unit renders its map once and evaluates every value of the bias axis.

The bias axis costs almost nothing
    A constant bias only changes the comparison ``w - w' <= bias``, not the
    map. The lighting pass writes, per pixel, the difference ``w - w'_i`` of
    every tap (one for ``none`` and ``depth-bilinear``, k*k for PCF). A
    pixel counts as lit (V >= 0.5) when at least m of its K taps are lit,
    m the smallest integer with m / K >= 0.5, so it is lit exactly when the
    bias reaches its m-th smallest tap difference: one critical value c(x)
    per pixel. Every metric is then a count of pixels of a fixed set
    (acne-eligible, shadowed, near a boundary) with c(x) <= bias, so after
    one sort per set each bias value costs a binary search, and memory does
    not grow with the number of bias values. The comparisons use float32
    like the shader, so a row equals ``texval compare --bias B`` exactly.
    ``hw`` compares inside the sampler, so for it the lighting pass runs
    once per bias value (the map is still rendered once).

Resume, reruns and clusters are the generic sweep's (:mod:`texval.run.sweep`):
a unit's numbers depend on the scene, the unit, the bias axis and the
reference settings (:meth:`texval.techniques.shadow_map.ShadowMap.depends`).
"""

from __future__ import annotations

import io
import logging
import time
from dataclasses import asdict, dataclass

import numpy as np

from texval.compare.predict import (
    ACNE_TARGET,
    PREDICTION_FORMULA,
    AcnePrediction,
    aliasing_map,
    critical_bias_map,
    depth_slopes,
)
from texval.compare.shadow import BOUNDARY_MARGIN_PX, boundary_distance, boundary_pixels, error_masks, shadow_metrics
from texval.conventions import rebase
from texval.kit.images import exposure, overlay, png_bytes
from texval.techniques.shadow_map.config import ShadowMapConfig

log = logging.getLogger("texval.sweep")

CONTRACT_COLUMNS = [
    "scene", "backend", "light", "light_type", "resolution", "bias", "slope_bias", "normal_offset", "filter",
    "acne_rate", "leak_rate", "boundary_error_px", "texel_world", "raster_ms",
]
#: Columns added to the contract's (the contract lets options and columns be added).
EXTRA_COLUMNS = ["depth_format", "aliasing_m_p95", "receiver_pixels", "predicted_acne_rate", "technique_ms"]
COLUMNS = CONTRACT_COLUMNS + EXTRA_COLUMNS
#: A prediction "agrees" when measured / predicted lies within this factor.
AGREEMENT_FACTOR = 2.0
#: The default ``--bias`` axis is ``log:DEFAULT_BIAS_START:TOP:DEFAULT_BIAS_COUNT``
#: with TOP = DEFAULT_BIAS_TOP_FACTOR x the largest predicted critical bias of
#: the sweep's lights at its lowest resolution, rounded up to 1, 2 or 5 x 10^k
#: and at least DEFAULT_BIAS_TOP_MIN (:func:`default_bias_axis`). Peter-panning
#: needs a bias well past the critical one: on the library scenes the leak
#: rate clearly grows (:func:`too_much_bias`) at 1.1 to 6.9 times the
#: predicted critical bias at 256 texels (thin_caster to spot_cube, at any
#: resolution), so 10x reaches it on every one of them.
DEFAULT_BIAS_START = 1e-5
DEFAULT_BIAS_COUNT = 64
DEFAULT_BIAS_TOP_FACTOR = 10.0
DEFAULT_BIAS_TOP_MIN = 0.1
#: "Too much bias" (the report's third overlay): the smallest swept bias
#: above the best one whose leak rate is at least TOO_MUCH_LEAK_FACTOR times
#: the leak rate at the best bias and at least TOO_MUCH_LEAK_GROWTH above it
#: (two per cent more of the shadowed receivers: 110 to 570 pixels on the
#: library scenes at 512 x 512, a band of light along the contacts).
TOO_MUCH_LEAK_FACTOR = 2.0
TOO_MUCH_LEAK_GROWTH = 0.02
#: How pyrender rows name its only filter (3 x 3 taps of bilinear compares).
PYRENDER_FILTER = "pyrender-pcf3-bilinear"
#: Overlay images are kept at up to this many pixels a side (512: a library
#: view at full size, so that single-pixel leaks stay visible).
THUMB_MAX = 512


@dataclass(frozen=True)
class Unit:
    """One backend x light x shadow map of a sweep."""

    backend: str
    light: int
    resolution: int
    slope_bias: float
    normal_offset: float
    filter: str
    depth_format: str

    def config(self, bias: float) -> ShadowMapConfig:
        return ShadowMapConfig(
            resolution=self.resolution, bias=bias, slope_bias=self.slope_bias,
            normal_offset=self.normal_offset, filter=self.filter, depth_format=self.depth_format,
        )

    def settings(self, base, bias: float):
        """The renderer's settings: ``base`` (the session's, :meth:`texval.techniques.session.Session.raster_settings`)
        with this unit's shadow map at ``bias``."""
        return base.with_(**{k: v for k, v in self.config(bias).to_dict().items() if k != "cull"})

    def key(self) -> str:
        if self.backend == "pyrender":
            return f"pyrender_L{self.light}_R{self.resolution}"
        return f"{self.backend}_L{self.light}_R{self.resolution}_s{self.slope_bias:g}_n{self.normal_offset:g}_{self.filter}_{self.depth_format}"


def prediction_agrees(critical: float | None, predicted: float | None) -> bool | None:
    """Whether a measured critical bias lies within :data:`AGREEMENT_FACTOR` of the predicted one (None: unknown)."""
    if critical is None or not predicted:
        return None
    ratio = critical / predicted
    return bool(1.0 / AGREEMENT_FACTOR <= ratio <= AGREEMENT_FACTOR)


def _nice_ceil(x: float) -> float:
    """The smallest of 1, 2 or 5 x 10^k that is >= x (x > 0)."""
    k = np.floor(np.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        v = float(f"{m * 10.0**k:.12g}")
        if v >= x * (1 - 1e-12):
            return v
    return float(10.0 ** (k + 1))


def default_bias_axis(scene, ref_frame, lights, resolutions) -> tuple[list[float], dict]:
    """The default ``--bias`` axis of a sweep and its record (see :data:`DEFAULT_BIAS_TOP_FACTOR`).

    Returns
    -------
    biases : list of float
    record : dict
        ``spec`` (the axis as ``--bias`` text), ``derived: true``, ``rule``,
        ``resolution`` (the lowest) and ``predicted_critical_bias`` per light.
    """
    from texval.kit.axes import parse_axis
    from texval.compare.predict import predicted_critical_bias_for

    r0 = min(resolutions)
    preds = {str(l): predicted_critical_bias_for(scene, ref_frame, l, r0) for l in lights}
    known = [p for p in preds.values() if p]
    top = max(DEFAULT_BIAS_TOP_MIN, _nice_ceil(DEFAULT_BIAS_TOP_FACTOR * max(known))) if known else DEFAULT_BIAS_TOP_MIN
    text = f"log:{DEFAULT_BIAS_START:g}:{top:g}:{DEFAULT_BIAS_COUNT}"
    record = {
        "spec": text, "derived": True, "resolution": r0, "predicted_critical_bias": {k: _sig(v) for k, v in preds.items()},
        "rule": (f"top = {DEFAULT_BIAS_TOP_FACTOR:g} x the largest predicted critical bias at the lowest resolution, "
                 f"rounded up to 1, 2 or 5 x 10^k, at least {DEFAULT_BIAS_TOP_MIN:g} m"),
    }
    return parse_axis("--bias", text), record


def best_row(rows) -> dict:
    """The row with the least acne + leak rate (the smaller bias on a tie): the sweep's best setting."""
    return min(rows, key=lambda r: (r["acne_rate"] + r["leak_rate"], r["bias"]))


def too_much_bias(rows) -> tuple[float, bool]:
    """The report's "too much bias": (bias, True) where the leak rate has clearly grown past the best bias's.

    Clearly: at least :data:`TOO_MUCH_LEAK_FACTOR` times the leak rate at the
    best bias (:func:`best_row`) and at least :data:`TOO_MUCH_LEAK_GROWTH`
    above it; the smallest such swept bias above the best. (largest bias,
    False) when the leak never grows that much on the axis.
    """
    ordered = sorted(rows, key=lambda r: r["bias"])
    best = best_row(rows)
    need = max(TOO_MUCH_LEAK_FACTOR * best["leak_rate"], best["leak_rate"] + TOO_MUCH_LEAK_GROWTH)
    for r in ordered:
        if r["bias"] > best["bias"] and r["leak_rate"] >= need:
            return r["bias"], True
    return ordered[-1]["bias"], False


def bound_ratio_map(crit: np.ndarray, bound: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per pixel |w - w'| over the predicted worst case (A + C) / 2 (the prediction heat map); NaN outside ``mask``.

    At most 1 wherever the planar-receiver model holds (nearest sampling
    puts the stored depth within half a texel's slope of the receiver's);
    above 1 where it misses (curved receivers, other surfaces in the texel).
    """
    m = mask & np.isfinite(crit)
    return np.where(m, np.abs(crit.astype(np.float64)) / np.maximum(bound, 1e-12), np.nan)


# -- per-pixel critical bias --------------------------------------------------

def lit_count_needed(k: int) -> int:
    """Smallest m with float32(m) / float32(k) >= 0.5: a pixel is lit when m of its k taps are."""
    for m in range(k + 1):
        if np.float32(m) / np.float32(k) >= np.float32(0.5):
            return m
    raise ValueError(k)


def critical_values(taps: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Per-pixel bias at which the pixel turns lit: the m-th smallest tap difference (float32).

    Pixels that see nothing (``~valid``) are lit at any bias (-inf), as
    ``texval compare`` counts them.
    """
    k = taps.shape[-1]
    m = lit_count_needed(k)
    c = np.sort(taps, axis=-1)[..., m - 1] if k > 1 else taps[..., 0]
    c = np.where(valid, c, -np.inf).astype(np.float32)
    return np.where(np.isnan(c), -np.inf, c).astype(np.float32)


class ThresholdCounter:
    """Counts of pixels of fixed sets with c(x) <= b, for many b, from one sort per set."""

    def __init__(self, c: np.ndarray, v_ref: np.ndarray, receivers: np.ndarray, dist: np.ndarray | None = None):
        vref = np.asarray(v_ref) > 0.5
        rec = np.asarray(receivers, bool)
        if dist is None:
            dist = boundary_distance(vref, mask=rec, reach=BOUNDARY_MARGIN_PX)
        near = dist <= BOUNDARY_MARGIN_PX
        self.n_boundary = int(boundary_pixels(vref, mask=rec).sum())
        self.sets = {
            "acne": np.sort(c[rec & vref & ~near]),
            "leak": np.sort(c[rec & ~vref]),
            "band_dark": np.sort(c[rec & ~vref & near]),
            "band_lit": np.sort(c[rec & vref & near]),
        }
        self.receiver_pixels = int(rec.sum())

    def lit(self, name: str, b: np.float32) -> int:
        return int(np.searchsorted(self.sets[name], b, side="right"))

    def metrics(self, bias: float) -> dict:
        b = np.float32(bias)
        n_acne = self.sets["acne"].size
        n_leak = self.sets["leak"].size
        acne = (n_acne - self.lit("acne", b)) / n_acne if n_acne else 0.0
        leak = self.lit("leak", b) / n_leak if n_leak else 0.0
        wrong = self.lit("band_dark", b) + self.sets["band_lit"].size - self.lit("band_lit", b)
        bnd = wrong / self.n_boundary if self.n_boundary else 0.0
        return {"acne_rate": float(acne), "leak_rate": float(leak), "boundary_error_px": float(bnd)}


# -- one unit -------------------------------------------------------------------

def _sig(x, digits: int = 9):
    return None if x is None else float(f"{x:.{digits}g}")


def _thumb_png(rgb8: np.ndarray) -> bytes:
    return png_bytes(rgb8, max_side=THUMB_MAX)


def _heatmap_png(img: np.ndarray, title: str, label: str, *, log10=True, cmap="magma", vmin=None, vmax=None) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    data = np.ma.masked_invalid(img)
    if log10:
        pos = data[data > 0]
        lo = vmin or (float(pos.min()) if pos.size else 1e-3)
        hi = vmax or (float(pos.max()) if pos.size else 1.0)
        norm = LogNorm(vmin=lo, vmax=max(hi, lo * 1.0001))
    else:
        norm = Normalize(vmin=vmin, vmax=vmax)
    im = ax.imshow(data, cmap=cmap, norm=norm, interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.colorbar(im, ax=ax, label=label, fraction=0.046, pad=0.04)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def run_unit(scene, unit: Unit, biases, ref: dict, renderer, *, base=None, images: bool = True, analyses: bool = True) -> dict:
    """Evaluate one unit over every bias value.

    Parameters
    ----------
    scene : Scene
    unit : Unit
    biases : sequence of float
    ref : dict
        From :func:`reference_payload`: ``visibility``, ``receivers`` of the
        unit's light, and ``position``, ``normal``, ``object_id``, ``shaded``.
    renderer : ShadowRenderer
    base : settings
        The session's renderer settings (:meth:`texval.techniques.session.Session.raster_settings`:
        the alpha test of the opacity maps with the shadow map's defaults); this unit's
        map replaces the shadow map's fields (:meth:`Unit.settings`).
    images : bool
        Also make the overlay thumbnails and heatmaps (PNG bytes).
    analyses : bool
        Compute Lloyd's m(x) and the analytic acne prediction (per map, not
        per bias). Off only to time the bias axis on its own.

    Returns
    -------
    dict
        ``rows`` (list of CSV row dicts), ``summary`` (this unit's summary
        entry) and ``images`` (list of (file name, index entry, PNG bytes)).
    """
    if base is None:
        raise TypeError("run_unit needs base, the renderer settings of the session")
    if unit.backend == "pyrender":
        return _run_pyrender_unit(scene, unit, ref, renderer, base=base, images=images)
    light = scene.lights[unit.light]
    vref = ref["visibility"] > 0.5
    rec = ref["receivers"]
    cfg0 = unit.settings(base, float(biases[0]))
    # llvmpipe compiles a program on its first draw: one untimed frame per
    # (light type, filter) and renderer keeps that out of raster_ms
    warm_key = (light.type, unit.filter)
    if warm_key not in renderer.warmed:
        renderer.render(scene, cfg0, lights=[unit.light])
        renderer.warmed.add(warm_key)
    # raster_ms: G-buffer + depth pass + lighting pass with read-backs, the
    # same passes as one texval compare frame for this light
    t0 = time.perf_counter()
    gpos, gnrm, gid, _ = renderer.gbuffer(scene)
    t_gbuffer = (time.perf_counter() - t0) * 1e3
    lv = renderer.fit(scene, light, cfg0, gpos, gnrm, gid)
    tex, depth_ms = renderer.depth_pass(scene, light, lv, cfg0)
    valid = gid >= 0
    try:
        t1 = time.perf_counter()
        if unit.filter in ("none", "depth-bilinear"):
            # one tap: the per-tap pass writes as many targets as the plain
            # lighting pass and does the same work, so it is the timed pass
            shadow, taps = renderer.light_pass(scene, light, lv, tex, cfg0, taps=True)
            raster_ms = (time.perf_counter() - t0) * 1e3
        else:
            shadow, _ = renderer.light_pass(scene, light, lv, tex, cfg0)
            raster_ms = (time.perf_counter() - t0) * 1e3
        # what a renderer using the technique pays (as the frame's timing_ms.technique): the depth pass and the
        # lighting pass with its read-back, plus the G-buffer pass when a directional map is fitted to it
        technique_ms = depth_ms + (time.perf_counter() - t1) * 1e3 + (t_gbuffer if light.type == "directional" else 0.0)
        if unit.filter not in ("none", "depth-bilinear"):
            taps = None if unit.filter == "hw" else renderer.light_pass(scene, light, lv, tex, cfg0, taps=True)[1]
        tw = np.where(valid, shadow[..., 3], np.nan)[rec]
        tw = tw[np.isfinite(tw)]
        texel_world = float(np.median(tw)) if tw.size else None
        metrics = {}
        crit = None
        if unit.filter == "hw":
            for b in biases:
                sh, _ = renderer.light_pass(scene, light, lv, tex, unit.settings(base, float(b)))
                v = np.where(valid, sh[..., 0], 1.0)
                m = shadow_metrics(vref, v, mask=rec)
                metrics[b] = {k: m[k] for k in ("acne_rate", "leak_rate", "boundary_error_px")}
            n_rec = int(rec.sum())
        else:
            crit = critical_values(taps, valid)
            del taps
            counter = ThresholdCounter(crit, vref, rec, dist=ref.get("boundary_distance"))
            for b in biases:
                metrics[b] = counter.metrics(float(b))
            n_rec = counter.receiver_pixels
    finally:
        tex.release()

    origin = scene.camera.position
    pos_rel = rebase(np.where(np.isfinite(ref["position"]), ref["position"], 0.0), origin).astype(np.float64)
    alias = aliasing_map(lv, pos_rel, ref["object_id"], unit.resolution) if analyses else np.full(rec.shape, np.nan)
    a_rec = alias[rec & np.isfinite(alias)]
    alias_p95 = float(np.percentile(a_rec, 95)) if a_rec.size else None

    rows = []
    for b in biases:
        row = {
            "scene": scene.name, "backend": unit.backend, "light": unit.light, "light_type": light.type,
            "resolution": unit.resolution, "bias": float(b), "slope_bias": unit.slope_bias,
            "normal_offset": unit.normal_offset, "filter": unit.filter, **metrics[b],
            "texel_world": texel_world, "raster_ms": round(raster_ms, 3), "depth_format": unit.depth_format,
            "aliasing_m_p95": alias_p95, "receiver_pixels": n_rec, "technique_ms": round(technique_ms, 3),
        }
        rows.append(row)

    # summary entry
    ordered = sorted(rows, key=lambda r: r["bias"])
    critical = next((r["bias"] for r in ordered if r["acne_rate"] <= ACNE_TARGET), None)
    best = best_row(rows)
    predicted = None
    ratio_map = None
    bound_p99 = None
    texel_img = np.where(valid, shadow[..., 3], np.nan)
    if analyses and unit.filter == "none" and unit.slope_bias == 0 and unit.normal_offset == 0 and texel_world is not None:
        A, C = depth_slopes(lv, light, pos_rel, ref["normal"], texel_img)
        dist = ref["boundary_distance"] if ref.get("boundary_distance") is not None else boundary_distance(vref, mask=rec)
        eligible = rec & vref & (dist > BOUNDARY_MARGIN_PX)
        ratio_map = bound_ratio_map(crit, critical_bias_map(A, C), rec & vref)
        r_el = ratio_map[eligible & np.isfinite(ratio_map)]
        bound_p99 = _sig(float(np.percentile(r_el, 99))) if r_el.size else None
        model = AcnePrediction(A, C, eligible)
        # analytic estimates, rounded to 9 digits: numpy's SIMD sums may differ
        # in the last bit with memory alignment, and a resumed sweep must give
        # the same rows as a fresh one
        predicted = _sig(model.critical(ACNE_TARGET))
        for r in rows:
            r["predicted_acne_rate"] = _sig(model.rate(r["bias"]))
    ratio = critical / predicted if (critical is not None and predicted) else None
    summary = {
        "backend": unit.backend, "light": unit.light, "light_type": light.type, "resolution": unit.resolution,
        "slope_bias": unit.slope_bias, "normal_offset": unit.normal_offset, "filter": unit.filter,
        "depth_format": unit.depth_format, "critical_bias": critical, "predicted_critical_bias": predicted,
        "prediction_ratio": ratio,
        "prediction_agrees": prediction_agrees(critical, predicted),
        "depth_error_bound_p99": bound_p99,
        "texel_world": texel_world, "aliasing_m_p95": alias_p95,
        "best": {k: best[k] for k in ("bias", "acne_rate", "leak_rate", "boundary_error_px", "raster_ms")},
    }

    out_images = []
    if images:
        out_images = _unit_images(unit, rows, critical, best, crit, ref, alias, ratio_map, valid)
    return {"unit": asdict(unit), "rows": rows, "summary": summary, "images": out_images}


def _run_pyrender_unit(scene, unit: Unit, ref: dict, renderer, *, base, images: bool) -> dict:
    """pyrender: one frame per light and resolution; bias, slope bias, normal offset and filter are fixed.

    Its row records ``bias = "fixed"`` (and the same for the other fixed
    settings) instead of pretending to vary; an unsupported light (point)
    gives no row and a summary entry with ``status = "unsupported"``.
    """
    light = scene.lights[unit.light]
    cfg = base.with_(resolution=unit.resolution)
    frame = renderer.render(scene, cfg, lights=[unit.light])
    lf = frame.light(unit.light)
    base = {"backend": "pyrender", "light": unit.light, "light_type": light.type, "resolution": unit.resolution,
            "slope_bias": "fixed", "normal_offset": "fixed", "filter": unit.filter, "depth_format": "fixed"}
    if lf.status != "ok":
        summary = {**base, "status": "unsupported", "reason": lf.reason, "critical_bias": None,
                   "predicted_critical_bias": None, "prediction_ratio": None, "prediction_agrees": None, "best": None}
        return {"unit": asdict(unit), "rows": [], "summary": summary, "images": []}
    vref = ref["visibility"] > 0.5
    rec = ref["receivers"]
    v = np.where(np.isnan(lf.visibility), 1.0, lf.visibility)
    m = shadow_metrics(vref, v, mask=rec)
    tw = lf.texel_world[rec] if lf.texel_world is not None else np.array([])
    tw = tw[np.isfinite(tw)]
    row = {
        "scene": scene.name, **{k: base[k] for k in ("backend", "light", "light_type", "resolution")}, "bias": "fixed",
        "slope_bias": "fixed", "normal_offset": "fixed", "filter": unit.filter,
        "acne_rate": m["acne_rate"], "leak_rate": m["leak_rate"], "boundary_error_px": m["boundary_error_px"],
        "texel_world": float(np.median(tw)) if tw.size else None, "raster_ms": round(frame.timing_ms["frame"], 3),
        "depth_format": "fixed", "aliasing_m_p95": None, "receiver_pixels": m["receiver_pixels"],
        "technique_ms": round(frame.timing_ms.get("technique", frame.timing_ms["frame"]), 3),
    }
    summary = {**base, "status": "ok", "critical_bias": None, "predicted_critical_bias": None, "prediction_ratio": None,
               "prediction_agrees": None, "texel_world": row["texel_world"], "aliasing_m_p95": None,
               "best": {"bias": "fixed", **{k: row[k] for k in ("acne_rate", "leak_rate", "boundary_error_px", "raster_ms")}}}
    out_images = []
    if images:
        masks = error_masks(vref, v, mask=rec)
        b = ref["shaded"] if ref.get("shaded") is not None else ref["visibility"]
        name = f"overlay_pyrender_L{unit.light}_R{unit.resolution}_best.png"
        entry = {"file": name, "kind": "overlay", "backend": "pyrender", "light": unit.light, "resolution": unit.resolution,
                 "which": "best", "bias": "fixed",
                 "caption": f"pyrender, its fixed bias: acne {row['acne_rate']:.4f}, leak {row['leak_rate']:.4f}"}
        out_images.append((name, entry, _thumb_png(overlay(b, masks["acne"], masks["leak"], exposure=exposure(b)))))
    return {"unit": asdict(unit), "rows": [row], "summary": summary, "images": out_images}


def _unit_images(unit, rows, critical, best, crit, ref, alias, ratio_map, valid):
    tag = f"{unit.backend}_L{unit.light}_R{unit.resolution}"
    if (unit.slope_bias, unit.normal_offset, unit.filter, unit.depth_format) != (0.0, 0.0, "none", "d24"):
        tag += f"_s{unit.slope_bias:g}_n{unit.normal_offset:g}_{unit.filter}_{unit.depth_format}"
    out = []
    biases = sorted(r["bias"] for r in rows)
    vref = ref["visibility"] > 0.5
    rec = ref["receivers"]
    base = ref["shaded"] if ref.get("shaded") is not None else ref["visibility"]
    ex = exposure(base)
    setting = {"slope_bias": unit.slope_bias, "normal_offset": unit.normal_offset, "filter": unit.filter,
               "depth_format": unit.depth_format}
    if crit is not None:
        low_cands = [b for b in biases if critical is None or b < critical / 4]
        high, grown = too_much_bias(rows)
        picks = {"low": low_cands[-1] if low_cands else biases[0], "best": best["bias"], "high": high}
        for which, b in picks.items():
            lit = (crit <= np.float32(b)).astype(np.float32)
            m = error_masks(vref, lit, mask=rec)
            r = next(x for x in rows if x["bias"] == b)
            name = f"overlay_{tag}_{which}.png"
            caption = f"acne {r['acne_rate']:.4f}, leak {r['leak_rate']:.4f}"
            if which == "high":
                caption += (f" (leak {r['leak_rate'] / max(best['leak_rate'], 1e-12):.3g}x the best bias's)" if grown else
                            f" (the leak never grew to {TOO_MUCH_LEAK_FACTOR:g}x and +{TOO_MUCH_LEAK_GROWTH:g} of the best bias's "
                            "on this axis: the largest bias is shown; extend --bias)")
            entry = {"file": name, "kind": "overlay", "backend": unit.backend, "light": unit.light,
                     "resolution": unit.resolution, **setting, "which": which, "bias": b, "caption": caption}
            if which == "high":
                entry["leak_grew"] = grown
            out.append((name, entry, _thumb_png(overlay(base, m["acne"], m["leak"], exposure=ex))))
    name = f"aliasing_{tag}.png"
    png = _heatmap_png(np.where(rec, alias, np.nan), f"m(x), R={unit.resolution}", "image pixels per shadow texel")
    out.append((name, {"file": name, "kind": "aliasing", "backend": unit.backend, "light": unit.light,
                       "resolution": unit.resolution, **setting, "caption": "m > 1: blocky"}, png))
    if ratio_map is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            lr = np.log2(np.where(ratio_map > 0, ratio_map, np.nan))
        png = _heatmap_png(np.clip(lr, -4, 4), f"log2(|w - w'| / predicted), R={unit.resolution}", "log2 ratio", log10=False, cmap="coolwarm", vmin=-4, vmax=4)
        name = f"prediction_{tag}.png"
        out.append((name, {"file": name, "kind": "prediction", "backend": unit.backend, "light": unit.light,
                           "resolution": unit.resolution, **setting,
                           "caption": "per pixel: |w - w'| over the predicted bound (red: above the prediction)"}, png))
    return out


# -- the sweep ------------------------------------------------------------------

def reference_payload(ref_frame, light: int) -> dict:
    """What a unit needs of the reference for one light (computed once, shipped to workers)."""
    lf = ref_frame.light(light)
    return {
        "visibility": lf.visibility, "receivers": lf.receivers, "position": ref_frame.position,
        "normal": ref_frame.normal, "object_id": ref_frame.object_id, "shaded": ref_frame.shaded,
        "boundary_distance": boundary_distance(lf.visibility > 0.5, mask=lf.receivers),
    }
