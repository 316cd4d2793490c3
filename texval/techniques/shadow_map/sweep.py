"""The shadow map's sweep units: one per backend x light x shadow map, over the whole bias axis.

Work units
    One unit per backend x light x shadow map, a map being one combination
    of resolution, slope bias, normal offset, filter, depth format and
    the engine techniques' settings (bias mode, cascades with their split, fit, blend
    and bias, the moment maps' prefilter radius and light-bleeding
    reduction; :data:`TECHNIQUE_AXES`). A setting that does not apply to a
    map (cascades of a spot light, a radius of pcf3) is held at its default
    (:func:`applicable`). Each unit renders its map once and evaluates
    every value of the bias axis. Its key is the old one plus a suffix for
    every setting away from its default (:meth:`Unit.suffix`), so a sweep at
    the defaults keeps its keys, and its ``depends`` holds every setting.
    A backend with its own settings (three.js) has no per-tap pass: its unit
    is one frame of one combination of resolution and its config's sweep
    axes (``--threejs-bias`` included), its row carries them as
    ``{backend}_{field}`` columns and its ``bias`` as the metre equivalent,
    and ``summary.json`` merges its frames into one entry per map with the
    critical ``shadow.bias`` (:func:`own_config_entries`).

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
    ``hw`` compares inside the sampler, the moment maps bound the moments
    at ``w - bias`` and blended cascades cross-fade two lookups, so for them
    the lighting pass runs once per bias value (the map is still rendered
    once). The fractional keys (``acne_mean``, ``light_bleeding_mean`` and
    ``_rate``, ``edge_mae``) come from the same tap differences
    (:class:`GradedCounter`).

Shimmer
    A cascaded unit measures ``shimmer_rate`` at its best bias (two more
    renders, the camera moved 1 cm sideways, the moved reference shipped in
    the payload): its summary entry's ``shimmer``.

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

from texval.techniques.shadow_map.predict import (
    ACNE_TARGET,
    AcnePrediction,
    ResidualPrediction,
    aliasing_map,
    bias_mode_slopes,
    critical_bias_map,
    depth_slopes,
    residual_sigma,
)
from texval.compare.shadow import (
    LIT_THRESHOLD,
    THRESHOLD_SETS,
    boundary_distance,
    error_masks,
    metric_sets,
    shadow_metrics,
    threshold_rates,
)
from texval.conventions import rebase
from texval.kit.images import exposure, overlay, png_bytes
from texval.rasterized.config import MOMENT_FILTERS
from texval.techniques.shadow_map.rows import CONTRACT, EXTRA, SWEEP, TECHNIQUE
from texval.techniques.shadow_map.config import ShadowMapConfig

log = logging.getLogger("texval.sweep")

#: The column names of ``sweep.csv`` (:data:`texval.techniques.shadow_map.rows.SWEEP`): the contract's, the added
#: ones, the technique's axes and grades.
CONTRACT_COLUMNS = [c.name for c in CONTRACT]
EXTRA_COLUMNS = [c.name for c in EXTRA]
TECHNIQUE_COLUMNS = [c.name for c in TECHNIQUE]
#: The depth-complexity classes of the light-bleeding columns: the light entry's ``light_bleeding_by_casters`` keys.
CASTER_COLUMNS = {"1": "casters_1", "2+": "casters_2plus"}
COLUMNS = SWEEP.names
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
#: With receiver-plane or adaptive among the swept bias modes the axis starts
#: at most at their smallest predicted critical bias (the float32 residual on
#: flat facets, at the highest resolution) / DEFAULT_BIAS_START_FACTOR, rounded
#: down to 1, 2 or 5 x 10^k: their critical bias (2e-6 to 3e-5 m on the library
#: scenes) lies below 1e-5 m on spot_cube, directional_cube and
#: spot_cube without its sphere, where an axis starting at 1e-5 m would put it
#: at the axis's first value and the prediction would seem to disagree.
DEFAULT_BIAS_START_FACTOR = 10.0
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


#: How rows of a backend with its own settings (three.js) fill the forward renderer's columns it has no
#: counterpart of (slope bias, normal offset in texels, depth format): its settings are its own columns.
NOT_APPLICABLE = "n/a"


def backend_columns() -> list[str]:
    """``{backend}_{field}`` for every sweep axis of every backend config (three.js: ``threejs_bias``, ...)."""
    from texval.kit.options import options
    from texval.rasterized.backends import BACKENDS

    return [f"{b.name}_{f.name}" for b in BACKENDS.values() if b.config is not None
            for f, o in options(b.config_class()) if o.sweep == "axis" and not o.shared]


_D = ShadowMapConfig()

#: The unit's settings besides the contract's (bias mode, cascades, moment prefilter), each a sweep axis, with
#: its default: a unit at every default has the key and CSV values it had before these axes existed.
TECHNIQUE_AXES = ("bias_mode", "cascades", "split", "cascade_fit", "cascade_blend", "cascade_bias", "filter_radius",
                  "light_bleeding_reduction")
#: The cascade settings, which apply to directional lights with ``cascades`` > 1 only.
CASCADE_AXES = ("split", "cascade_fit", "cascade_blend", "cascade_bias")
#: The moment maps' settings, which apply to the filters vsm, evsm and msm only.
MOMENT_AXES = ("filter_radius", "light_bleeding_reduction")


@dataclass(frozen=True)
class Unit:
    """One backend x light x shadow map of a sweep.

    A setting that does not apply to the unit's map is held at its default
    (and recorded so in its rows): the cascade settings for a light that is
    not directional or a unit of one cascade, the moment prefilter for a
    filter that is not a moment map (:func:`applicable`).

    ``backend_settings``: for a backend with its own config (three.js), the
    values of that config's sweep axes as ``(field, value)`` pairs, in field
    order (each unit is one frame; the forward renderer's fields are then
    unused: slope bias, normal offset 0, filter :func:`own_filter_label`,
    depth format ``n/a``, the technique axes at their defaults).
    """

    backend: str
    light: int
    resolution: int
    slope_bias: float
    normal_offset: float
    filter: str
    depth_format: str
    bias_mode: str = _D.bias_mode
    cascades: int = _D.cascades
    split: str = _D.split
    cascade_fit: str = _D.cascade_fit
    cascade_blend: float = _D.cascade_blend
    cascade_bias: str = _D.cascade_bias
    filter_radius: float = _D.filter_radius
    light_bleeding_reduction: float = _D.light_bleeding_reduction
    backend_settings: tuple = ()

    def fields(self, bias: float) -> dict:
        """The shadow map's fields of this unit at ``bias``."""
        return {"resolution": self.resolution, "bias": float(bias), "slope_bias": self.slope_bias,
                "normal_offset": self.normal_offset, "filter": self.filter, "depth_format": self.depth_format,
                **{k: getattr(self, k) for k in TECHNIQUE_AXES}}

    def config(self, bias: float) -> ShadowMapConfig:
        return ShadowMapConfig(**self.fields(bias))

    def settings(self, base, bias: float):
        """The renderer's settings: ``base`` (the session's, :meth:`texval.techniques.session.Session.raster_settings`)
        with this unit's shadow map at ``bias``."""
        return base.with_(**self.fields(bias))

    @property
    def cascaded(self) -> bool:
        return self.cascades > 1

    def key(self) -> str:
        if self.backend_settings:
            return f"{self.backend}_L{self.light}_R{self.resolution}_" + "_".join(_key_text(v) for _, v in self.backend_settings)
        if self.backend == "pyrender":
            return f"pyrender_L{self.light}_R{self.resolution}"
        key = f"{self.backend}_L{self.light}_R{self.resolution}_s{self.slope_bias:g}_n{self.normal_offset:g}_{self.filter}_{self.depth_format}"
        return key + self.suffix()

    def suffix(self) -> str:
        """The key's part for the settings that differ from their defaults (empty at every default)."""
        out = ""
        if self.bias_mode != _D.bias_mode:
            out += f"_bm-{self.bias_mode}"
        if self.cascades != _D.cascades:
            out += f"_c{self.cascades}"
        if (self.split, self.cascade_fit, self.cascade_blend, self.cascade_bias) != (_D.split, _D.cascade_fit, _D.cascade_blend, _D.cascade_bias):
            out += f"_{self.split.replace(':', '-')}_{self.cascade_fit}_w{self.cascade_blend:g}_{self.cascade_bias}"
        if (self.filter_radius, self.light_bleeding_reduction) != (_D.filter_radius, _D.light_bleeding_reduction):
            out += f"_r{self.filter_radius:g}_a{self.light_bleeding_reduction:g}"
        return out


def applicable(settings: dict, light_type: str) -> dict:
    """``settings`` (the unit's axes) with those that do not apply to its map set to their defaults (see :class:`Unit`)."""
    out = dict(settings)
    if light_type != "directional" or out.get("cascades", _D.cascades) == 1:
        out["cascades"] = _D.cascades
        out.update({k: getattr(_D, k) for k in CASCADE_AXES})
    from texval.rasterized.config import MOMENT_FILTERS

    if out.get("filter") not in MOMENT_FILTERS:
        out.update({k: getattr(_D, k) for k in MOMENT_AXES})
    return out


def _key_text(v) -> str:
    return f"{v:.12g}" if isinstance(v, float) else str(v)


def own_filter_label(backend: str, settings) -> str:
    """The ``filter`` column of a backend-config unit: the backend and its settings but the bias (a curve of the
    report is one such label over the bias)."""
    return f"{backend}:" + "/".join(f"{k}={_key_text(v)}" for k, v in settings if k != "bias")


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


def _nice_floor(x: float) -> float:
    """The largest of 1, 2 or 5 x 10^k that is <= x (x > 0)."""
    k = np.floor(np.log10(x))
    for m in (5.0, 2.0, 1.0):
        v = float(f"{m * 10.0**k:.12g}")
        if v <= x * (1 + 1e-12):
            return v
    return float(10.0 ** (k - 1))


def default_bias_axis(scene, ref_frame, lights, resolutions, bias_modes=("constant",)) -> tuple[list[float], dict]:
    """The default ``--bias`` axis of a sweep and its record (see :data:`DEFAULT_BIAS_TOP_FACTOR`).

    With receiver-plane or adaptive in ``bias_modes`` the axis may start
    lower (:data:`DEFAULT_BIAS_START_FACTOR`).

    Returns
    -------
    biases : list of float
    record : dict
        ``spec`` (the axis as ``--bias`` text), ``derived: true``, ``rule``,
        ``resolution`` (the lowest) and ``predicted_critical_bias`` per light;
        with those modes also ``predicted_residual_bias`` per light and mode.
    """
    from texval.kit.axes import parse_axis
    from texval.techniques.shadow_map.predict import predicted_critical_bias_for

    r0 = min(resolutions)
    preds = {str(l): predicted_critical_bias_for(scene, ref_frame, l, r0) for l in lights}
    known = [p for p in preds.values() if p]
    top = max(DEFAULT_BIAS_TOP_MIN, _nice_ceil(DEFAULT_BIAS_TOP_FACTOR * max(known))) if known else DEFAULT_BIAS_TOP_MIN
    start = DEFAULT_BIAS_START
    modes = sorted(m for m in set(bias_modes) if m != "constant")
    residual = {}
    if modes:
        r1 = max(resolutions)
        residual = {f"{l} {m}": predicted_critical_bias_for(scene, ref_frame, l, r1, mode=m) for l in lights for m in modes}
        floor = [p for p in residual.values() if p]
        if floor:
            start = min(start, _nice_floor(min(floor) / DEFAULT_BIAS_START_FACTOR))
    text = f"log:{start:g}:{top:g}:{DEFAULT_BIAS_COUNT}"
    rule = (f"top = {DEFAULT_BIAS_TOP_FACTOR:g} x the largest predicted critical bias at the lowest resolution, "
            f"rounded up to 1, 2 or 5 x 10^k, at least {DEFAULT_BIAS_TOP_MIN:g} m")
    record = {"spec": text, "derived": True, "resolution": r0, "predicted_critical_bias": {k: _sig(v) for k, v in preds.items()},
              "rule": rule}
    if modes:
        record["predicted_residual_bias"] = {k: _sig(v) for k, v in residual.items()}
        record["rule"] = rule + (f"; start = the smaller of {DEFAULT_BIAS_START:g} m and the smallest predicted critical "
                                 f"bias of {', '.join(modes)} (float32 residual, flat facets, at the highest resolution) "
                                 f"/ {DEFAULT_BIAS_START_FACTOR:g}, rounded down to 1, 2 or 5 x 10^k")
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
    """Smallest m with float32(m) / float32(k) >= 0.5 (:data:`~texval.compare.shadow.LIT_THRESHOLD`): a pixel is lit
    when m of its k taps are."""
    for m in range(k + 1):
        if np.float32(m) / np.float32(k) >= np.float32(LIT_THRESHOLD):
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
    """The contract's ``acne_rate``, ``leak_rate`` and ``boundary_error_px`` for many b, from one sort per set.

    The sets are :func:`texval.compare.shadow.metric_sets`'s and the rates
    :func:`texval.compare.shadow.threshold_rates`', the definitions
    ``texval compare`` scores with; only the count of lit pixels (V >= 0.5)
    in each set is found another way: a pixel is lit at bias b when its
    critical value c(x) <= b (:func:`critical_values`), so the count is a
    binary search in the set's sorted c.
    """

    def __init__(self, c: np.ndarray, v_ref: np.ndarray, receivers: np.ndarray, dist: np.ndarray | None = None):
        vref = np.asarray(v_ref) > 0.5
        rec = np.asarray(receivers, bool)
        sets = metric_sets(vref, mask=rec, boundary_distance=dist)
        self.sizes = {name: int(np.count_nonzero(s)) for name, s in sets.items() if name in THRESHOLD_SETS + ("boundary",)}
        self.n_boundary = self.sizes["boundary"]
        self.sets = {name: np.sort(c[sets[name]]) for name in THRESHOLD_SETS}
        self.receiver_pixels = int(rec.sum())

    def lit(self, name: str, b: np.float32) -> int:
        return int(np.searchsorted(self.sets[name], b, side="right"))

    def metrics(self, bias: float) -> dict:
        b = np.float32(bias)
        return threshold_rates(self.sizes, {name: self.lit(name, b) for name in THRESHOLD_SETS})


class GradedCounter:
    """The fractional keys of a map for many b from its per-tap differences (results contract, Additions).

    V(x) = float32(number of taps with w - w'_i <= b) / float32(K), as the
    shader divides. ``acne_mean`` and ``light_bleeding_mean`` are means of V
    over fixed sets: with the pixels' m-th smallest tap values sorted (one
    sort per m), the count of pixels with at least m lit taps is a binary
    search, and the mean is their sum weighted by V's steps;
    ``light_bleeding_rate`` is a count of critical values c(x) <= b;
    ``edge_mae`` (mean |V - V*_ss| over the edge band) is evaluated on the
    band's pixels alone. They equal :func:`texval.techniques.shadow_map.grading.graded_keys`
    of a render at b up to the rounding of the sums (tested).
    """

    def __init__(self, taps, valid, crit, v_ref, receivers, dist, v_ss=None, caster_count=None):
        vref = np.asarray(v_ref) > 0.5
        rec = np.asarray(receivers, bool)
        sets = metric_sets(vref, mask=rec, boundary_distance=dist)  # the sets compare's acne_mean, light_bleeding, edge_mae use
        t = np.where(np.isnan(taps) | ~valid[..., None], -np.inf, taps).astype(np.float32)
        self.k = t.shape[-1]
        acne, bleed = sets["acne"], sets["bleed"]
        self.n_acne, self.n_bleed = int(acne.sum()), int(bleed.sum())
        # V = float32(m / K) with m lit taps, as the shader divides: the share of pixels with at least m lit taps
        # (the m-th smallest tap <= b) weighs the step float32(m / K) - float32((m - 1) / K)
        k = self.k
        self.steps = [float(np.float32(m) / np.float32(k)) - float(np.float32(m - 1) / np.float32(k)) for m in range(1, k + 1)]
        self.acne = self._columns(t[acne])
        self.bleed = self._columns(t[bleed])
        self.bleed_crit = np.sort(crit[bleed])
        # the same per depth complexity of the reference's shadow ray (one caster, overlapping casters)
        self.classes = {}
        if caster_count is not None:
            from texval.compare.shadow import CASTER_CLASSES

            cc = np.asarray(caster_count).astype(np.int64)
            for name, (lo, hi) in CASTER_CLASSES.items():
                sel = bleed & (cc >= lo) & (True if hi is None else cc <= hi)
                self.classes[name] = (int(sel.sum()), self._columns(t[sel]), np.sort(crit[sel]))
        self.band_taps = self.band_ss = None
        if v_ss is not None:
            band = sets["band"] & np.isfinite(v_ss)
            self.band_taps, self.band_ss = t[band], np.asarray(v_ss, np.float64)[band]

    @staticmethod
    def _columns(t: np.ndarray) -> list:
        """Per m = 1..K, the sorted m-th smallest tap value of each pixel of the set."""
        per_pixel = np.sort(t, axis=-1)
        return [np.sort(per_pixel[:, m]) for m in range(per_pixel.shape[-1])]

    def _sum_v(self, columns, b) -> float:
        return sum(w * int(np.searchsorted(c, b, side="right")) for w, c in zip(self.steps, columns))

    def metrics(self, bias: float) -> dict:
        b = np.float32(bias)
        k = self.k
        out = {
            "acne_mean": 1.0 - self._sum_v(self.acne, b) / self.n_acne if self.n_acne else 0.0,
            "light_bleeding_mean": self._sum_v(self.bleed, b) / self.n_bleed if self.n_bleed else 0.0,
            "light_bleeding_rate": int(np.searchsorted(self.bleed_crit, b, side="right")) / self.n_bleed if self.n_bleed else 0.0,
            "edge_mae": None,
        }
        for name, col in CASTER_COLUMNS.items():
            n, cols, cr = self.classes.get(name, (0, None, None))
            out[f"light_bleeding_mean_{col}"] = (self._sum_v(cols, b) / n if n else 0.0) if self.classes else None
            out[f"light_bleeding_rate_{col}"] = (int(np.searchsorted(cr, b, side="right")) / n if n else 0.0) if self.classes else None
        if self.band_taps is not None:
            v = (self.band_taps <= b).sum(axis=-1).astype(np.float32) / np.float32(k)
            out["edge_mae"] = float(np.abs(v.astype(np.float64) - self.band_ss).mean()) if v.size else 0.0
        return {key: _sig(x, 12) for key, x in out.items()}


def graded_metrics(v_ref, v, receivers, dist, v_ss=None, caster_count=None) -> dict:
    """The fractional keys of one V image (the per-bias passes), as :func:`texval.techniques.shadow_map.grading.graded_keys` has them."""
    from texval.compare.shadow import acne_mean, edge_mae, light_bleeding

    lb = light_bleeding(v_ref, v, mask=receivers, boundary_distance=dist, caster_count=caster_count)
    out = {"acne_mean": acne_mean(v_ref, v, mask=receivers, boundary_distance=dist),
           "light_bleeding_mean": lb["mean"], "light_bleeding_rate": lb["rate"],
           "edge_mae": None if v_ss is None else edge_mae(v_ss, v, mask=receivers, v_ref=v_ref, boundary_distance=dist)}
    for name, col in CASTER_COLUMNS.items():
        c = (lb.get("by_casters") or {}).get(name)
        out[f"light_bleeding_mean_{col}"] = None if c is None else c["mean"]
        out[f"light_bleeding_rate_{col}"] = None if c is None else c["rate"]
    return {key: _sig(x, 12) for key, x in out.items()}


def unit_shimmer(scene, unit: Unit, ref: dict, renderer, base, bias: float) -> dict:
    """``shimmer_rate`` and its companions of a cascaded unit at ``bias`` (its best): two renders, the camera moved 1 cm sideways.

    As ``texval compare`` measures it (:func:`texval.techniques.shadow_map.evaluate.shimmer`), with the moved
    reference from the payload; recorded in the unit's summary entry as ``shimmer`` with the ``bias``.
    """
    from texval.techniques.shadow_map.cascade_metrics import SHIMMER_STEP_M, shimmer_rates
    from texval.techniques.shadow_map.evaluate import moved_camera

    cfg = unit.settings(base, float(bias))
    v1 = renderer.render(scene, cfg, lights=[unit.light]).light(unit.light).visibility
    v2 = renderer.render(moved_camera(scene, SHIMMER_STEP_M), cfg, lights=[unit.light]).light(unit.light).visibility
    moved = ref["moved"]
    rates = shimmer_rates(ref["visibility"], moved["visibility"], v1, v2, mask=ref["receivers"] & moved["receivers"])
    return {"bias": float(bias), **{k: _sig(v, 12) if isinstance(v, float) else v for k, v in rates.items()}}


def cascade_of(splits, camera, points_rel, valid) -> np.ndarray:
    """Each pixel's cascade as the shader selects it (the slice of its view depth; -1 where nothing is seen)."""
    from texval.rasterized.lightspace import camera_basis

    f, _, _ = camera_basis(camera)
    vd = points_rel @ np.asarray(f, np.float64)
    k = np.zeros(vd.shape, np.int64)
    for d in splits[1:-1]:
        k += vd >= d
    return np.where(valid, k, -1)


#: sin of the angle between the raster's interpolated normal and the reference's geometric normal above
#: which a receiver pixel counts as smooth-shaded (adaptive). A flat facet's vertex normals are its own
#: normal, equal to float32 rounding (1e-7); a tessellated sphere's tilt by half a facet's angle is 1e-2.
FLAT_NORMAL_SIN = 1e-5


def mode_prediction_scope(unit: Unit, smooth_share: float | None = None) -> str | None:
    """Why a receiver-plane or adaptive unit is outside the residual model (None: inside it).

    The model (:class:`texval.techniques.shadow_map.predict.ResidualPrediction`) is of one
    map (spot, directional or cube), filter none, a constant bias alone. For
    adaptive it also needs flat-shaded receivers: where the interpolated
    normal tilts from the facet (``smooth_share``, the share of eligible
    pixels tilted by more than :data:`FLAT_NORMAL_SIN`, above the acne
    target), its shading-normal slope term over-predicts 4 to 14 times
    (spot_cube, directional_cube: their spheres; docs/techniques/engine-shadows.md), so no
    prediction is claimed there. Off the spheres the model holds there
    too: the 99.9th percentile of adaptive's measured w_ref - w' over the
    eligible pixels off the sphere against the model's critical bias over
    the same pixels is 2.4e-6 / 3.1e-6 m on spot_cube (1024 and 2048
    texels), 2.6e-6 / 2.7e-6 and 1.7e-6 / 2.7e-6 on directional_cube (1024
    / 2048); the sweep of spot_cube without its sphere gives 2.5e-6 against
    3.1e-6 (tests/techniques/shadow_map/test_bias_mode_prediction.py).
    """
    if unit.filter != "none":
        return f"filter {unit.filter}: the model is of one nearest compare"
    if unit.slope_bias != 0 or unit.normal_offset != 0:
        return "slope bias or normal offset: the model is of a constant bias alone"
    if unit.bias_mode == "adaptive" and smooth_share is not None and smooth_share > ACNE_TARGET:
        return (f"bias mode adaptive on smooth-shaded receivers ({smooth_share:.3g} of the eligible pixels): the "
                "shading-normal slope term over-predicts 4 to 14x (spot_cube, directional_cube)")
    return None


def unpredicted_reason(unit: Unit, cascaded: bool, smooth_share: float | None = None) -> str:
    """Why a unit's summary has no predicted critical bias (``prediction``)."""
    if cascaded:
        return "cascaded maps: the model is of one map"
    if unit.bias_mode != "constant":
        return mode_prediction_scope(unit, smooth_share) or "not evaluated (the unit ran without its analyses, or has no receivers)"
    if unit.filter != "none":
        return f"filter {unit.filter}: the model is of one nearest compare"
    return "slope bias or normal offset: the model is of a constant bias alone"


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
    if unit.backend_settings:
        return _run_own_config_unit(scene, unit, ref, renderer, base=base, images=images)
    if unit.backend == "pyrender":
        return _run_pyrender_unit(scene, unit, ref, renderer, base=base, images=images)
    light = scene.lights[unit.light]
    vref = ref["visibility"] > 0.5
    rec = ref["receivers"]
    cfg0 = unit.settings(base, float(biases[0]))
    cascaded = light.type == "directional" and unit.cascaded
    moment = unit.filter in MOMENT_FILTERS
    # one lighting pass per bias value where V is not a count of tap compares: hw (the sampler compares), the
    # moment maps (V is a bound of the moments at w - bias) and blended cascades (V cross-faded)
    per_bias = unit.filter == "hw" or moment or (cascaded and unit.cascade_blend > 0)
    # llvmpipe compiles a program on its first draw: one untimed frame per
    # program and renderer keeps that out of raster_ms
    warm_key = (light.type, unit.filter, unit.bias_mode, unit.cascades if cascaded else 1)
    if warm_key not in renderer.warmed:
        renderer.render(scene, cfg0, lights=[unit.light])
        renderer.warmed.add(warm_key)
    # raster_ms: G-buffer + depth pass + lighting pass with read-backs, the
    # same passes as one texval compare frame for this light
    t0 = time.perf_counter()
    gpos, gnrm, gid, _ = renderer.gbuffer(scene)
    t_gbuffer = (time.perf_counter() - t0) * 1e3
    mtex = casc = None
    if cascaded:
        casc = renderer.fit_cascades(scene, light, cfg0)
        lv = casc[1][0]
        tex, depth_ms = renderer.cascade_pass(scene, light, casc[1], cfg0)
    else:
        lv = renderer.fit(scene, light, cfg0, gpos, gnrm, gid)
        if moment:
            tex, mtex, depth_ms = renderer.moment_pass(scene, light, lv, cfg0)
        else:
            tex, depth_ms = renderer.depth_pass(scene, light, lv, cfg0)
    maps = {"moments": mtex, "cascades": casc}
    valid = gid >= 0
    dist = ref["boundary_distance"] if ref.get("boundary_distance") is not None else boundary_distance(vref, mask=rec)
    try:
        t1 = time.perf_counter()
        if unit.filter in ("none", "depth-bilinear") and not per_bias:
            # one tap: the per-tap pass writes as many targets as the plain
            # lighting pass and does the same work, so it is the timed pass
            shadow, taps = renderer.light_pass(scene, light, lv, tex, cfg0, taps=True, **maps)
            raster_ms = (time.perf_counter() - t0) * 1e3
        else:
            shadow, _ = renderer.light_pass(scene, light, lv, tex, cfg0, **maps)
            raster_ms = (time.perf_counter() - t0) * 1e3
        # what a renderer using the technique pays (as the frame's timing_ms.technique): the depth pass and the
        # lighting pass with its read-back, plus the G-buffer pass when a directional map is fitted to it
        technique_ms = depth_ms + (time.perf_counter() - t1) * 1e3 + (t_gbuffer if light.type == "directional" and not cascaded else 0.0)
        if unit.filter not in ("none", "depth-bilinear") and not per_bias:
            taps = renderer.light_pass(scene, light, lv, tex, cfg0, taps=True, **maps)[1]
        tw = np.where(valid, shadow[..., 3], np.nan)[rec]
        tw = tw[np.isfinite(tw)]
        texel_world = float(np.median(tw)) if tw.size else None
        metrics = {}
        crit = None
        if per_bias:
            for b in biases:
                sh, _ = renderer.light_pass(scene, light, lv, tex, unit.settings(base, float(b)), **maps)
                v = np.where(valid, sh[..., 0], 1.0)
                m = shadow_metrics(vref, v, mask=rec)
                metrics[b] = {k: m[k] for k in ("acne_rate", "leak_rate", "boundary_error_px")}
                metrics[b].update(graded_metrics(vref, v, rec, dist, ref.get("visibility_ss"), ref.get("caster_count")))
            n_rec = int(rec.sum())
        else:
            crit = critical_values(taps, valid)
            counter = ThresholdCounter(crit, vref, rec, dist=dist)
            graded = GradedCounter(taps, valid, crit, vref, rec, dist, ref.get("visibility_ss"), ref.get("caster_count"))
            del taps
            for b in biases:
                metrics[b] = {**counter.metrics(float(b)), **graded.metrics(float(b))}
            n_rec = counter.receiver_pixels
    finally:
        tex.release()
        if mtex is not None:
            mtex.release()

    origin = scene.camera.position
    pos_rel = rebase(np.where(np.isfinite(ref["position"]), ref["position"], 0.0), origin).astype(np.float64)
    cascade_index = None
    if not analyses:
        alias = np.full(rec.shape, np.nan)
    elif cascaded:
        # each pixel's m(x) in its own cascade's map
        cascade_index = cascade_of(casc[0], scene.camera, pos_rel, valid)
        alias = np.full(rec.shape, np.nan)
        for k, view in enumerate(casc[1]):
            in_k = cascade_index == k
            alias[in_k] = aliasing_map(view, pos_rel, np.where(in_k, ref["object_id"], -1), unit.resolution)[in_k]
    else:
        alias = aliasing_map(lv, pos_rel, ref["object_id"], unit.resolution)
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
            **{k: getattr(unit, k) for k in TECHNIQUE_AXES},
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
    predictable = (unit.filter == "none" and unit.slope_bias == 0 and unit.normal_offset == 0 and unit.bias_mode == "constant"
                   and not cascaded)
    smooth_share = None
    mode_model = None
    if analyses and unit.bias_mode != "constant" and not cascaded and texel_world is not None \
            and mode_prediction_scope(unit) is None:
        # receiver-plane and adaptive: the slopes the mode leaves plus the float32 residual
        eligible = metric_sets(vref, mask=rec, boundary_distance=dist)["acne"]
        A, C = bias_mode_slopes(unit.bias_mode, lv, light, pos_rel, ref["normal"], gnrm, texel_img)
        ns = gnrm.astype(np.float64)
        ns = ns / np.maximum(np.linalg.norm(ns, axis=-1, keepdims=True), 1e-30)
        smooth = np.linalg.norm(np.cross(ns, np.nan_to_num(ref["normal"]).astype(np.float64)), axis=-1) > FLAT_NORMAL_SIN
        smooth_share = float(smooth[eligible].mean()) if eligible.any() else 0.0
        if mode_prediction_scope(unit, smooth_share) is None:
            sigma = residual_sigma(unit.bias_mode, lv, light, pos_rel, ref["normal"], ref["object_id"], unit.resolution,
                                   unit.depth_format)
            # flat facets: the interpolated normal is the facet's, the slopes left are its float32 rounding (0)
            mode_model = ResidualPrediction(np.where(smooth, A, 0.0), np.where(smooth, C, 0.0), sigma, eligible)
            predictable = True
            predicted = _sig(mode_model.critical(ACNE_TARGET))
            for r in rows:
                r["predicted_acne_rate"] = _sig(mode_model.rate(r["bias"]))
    if analyses and predictable and mode_model is None and texel_world is not None:
        A, C = depth_slopes(lv, light, pos_rel, ref["normal"], texel_img)
        eligible = metric_sets(vref, mask=rec, boundary_distance=dist)["acne"]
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
    shimmer = None
    if cascaded and ref.get("moved") is not None:
        shimmer = unit_shimmer(scene, unit, ref, renderer, base, best["bias"])
    ratio = critical / predicted if (critical is not None and predicted) else None
    summary = {
        "backend": unit.backend, "light": unit.light, "light_type": light.type, "resolution": unit.resolution,
        "slope_bias": unit.slope_bias, "normal_offset": unit.normal_offset, "filter": unit.filter,
        "depth_format": unit.depth_format, **{k: getattr(unit, k) for k in TECHNIQUE_AXES},
        "critical_bias": critical, "predicted_critical_bias": predicted,
        "prediction": "predicted" if predictable else "not predicted: " + unpredicted_reason(unit, cascaded, smooth_share),
        "prediction_ratio": ratio,
        "prediction_agrees": prediction_agrees(critical, predicted),
        "depth_error_bound_p99": bound_p99,
        "texel_world": texel_world, "aliasing_m_p95": alias_p95,
        "best": {k: best[k] for k in ("bias", "acne_rate", "leak_rate", "boundary_error_px", "raster_ms")},
    }
    if shimmer is not None:
        summary["shimmer"] = shimmer

    out_images, files = [], {}
    if images:
        out_images = _unit_images(unit, rows, critical, best, crit, ref, alias, ratio_map, valid, cascade_index, files=files)
    return {"unit": asdict(unit), "rows": rows, "summary": summary, "images": out_images, "files": files}


def _unsupported_unit(unit: Unit, head: dict, lf) -> dict:
    """The result of a single-frame unit whose light the backend does not support: no row, a summary that says why."""
    summary = {**head, "status": "unsupported", "reason": lf.reason, "critical_bias": None, "predicted_critical_bias": None,
               "prediction_ratio": None, "prediction_agrees": None, "best": None}
    return {"unit": asdict(unit), "rows": [], "summary": summary, "images": []}


def _frame_grades(ref: dict, lf):
    """A single frame's light graded on the reference: (V* > 0.5, receivers, V, shadow_metrics, median texel_world or None)."""
    vref = ref["visibility"] > 0.5
    rec = ref["receivers"]
    v = np.where(np.isnan(lf.visibility), 1.0, lf.visibility)
    m = shadow_metrics(vref, v, mask=rec)
    tw = lf.texel_world[rec] if lf.texel_world is not None else np.array([])
    tw = tw[np.isfinite(tw)]
    return vref, rec, v, m, (float(np.median(tw)) if tw.size else None)


def _frame_overlay(ref: dict, vref, v, rec) -> bytes:
    """The acne / leak overlay thumbnail of a single frame, over the reference's shaded image (else its V*)."""
    masks = error_masks(vref, v, mask=rec)
    b = ref["shaded"] if ref.get("shaded") is not None else ref["visibility"]
    return _thumb_png(overlay(b, masks["acne"], masks["leak"], exposure=exposure(b)))


def _frame_viewer(entry: dict, files: dict, ref: dict, light: int, vref, v, rec, title: str) -> None:
    """A single frame's overlay gets the float viewer of the moderngl overlays (its V and the metrics' classes):
    its data goes to ``files`` and its path to ``entry["viewer"]``."""
    from texval.reports.viewer import UNIT_SCRIPT
    from texval.techniques.shadow_map.viewer import sweep_overlay_files

    key = entry["file"][:-len(".png")]
    files.update(sweep_overlay_files(key, title, ref, light, v, error_masks(vref, v, mask=rec)))
    entry["viewer"] = UNIT_SCRIPT.format(key=key)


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
        return _unsupported_unit(unit, base, lf)
    vref, rec, v, m, texel_median = _frame_grades(ref, lf)
    row = {
        "scene": scene.name, **{k: base[k] for k in ("backend", "light", "light_type", "resolution")}, "bias": "fixed",
        "slope_bias": "fixed", "normal_offset": "fixed", "filter": unit.filter,
        "acne_rate": m["acne_rate"], "leak_rate": m["leak_rate"], "boundary_error_px": m["boundary_error_px"],
        "texel_world": texel_median, "raster_ms": round(frame.timing_ms["frame"], 3),
        "depth_format": "fixed", "aliasing_m_p95": None, "receiver_pixels": m["receiver_pixels"],
        "technique_ms": round(frame.timing_ms.get("technique", frame.timing_ms["frame"]), 3),
    }
    summary = {**base, "status": "ok", "critical_bias": None, "predicted_critical_bias": None, "prediction_ratio": None,
               "prediction_agrees": None, "texel_world": row["texel_world"], "aliasing_m_p95": None,
               "best": {"bias": "fixed", **{k: row[k] for k in ("acne_rate", "leak_rate", "boundary_error_px", "raster_ms")}}}
    out_images, files = [], {}
    if images:
        name = f"overlay_pyrender_L{unit.light}_R{unit.resolution}_best.png"
        entry = {"file": name, "kind": "overlay", "backend": "pyrender", "light": unit.light, "resolution": unit.resolution,
                 "which": "best", "bias": "fixed",
                 "caption": f"pyrender, its fixed bias: acne {row['acne_rate']:.4f}, leak {row['leak_rate']:.4f}"}
        out_images.append((name, entry, _frame_overlay(ref, vref, v, rec)))
        _frame_viewer(entry, files, ref, unit.light, vref, v, rec, f"light {unit.light}, pyrender, R={unit.resolution}, its fixed bias")
    return {"unit": asdict(unit), "rows": [row], "summary": summary, "images": out_images, "files": files}


def _run_own_config_unit(scene, unit: Unit, ref: dict, renderer, *, base, images: bool) -> dict:
    """A backend with its own settings (three.js): one frame of ``base`` with the unit's resolution and settings.

    The row's ``bias`` is the backend's bias in metres of light-space depth,
    the median over the receivers (the frame's ``extra["bias_m"]``, as the
    compare entry's ``bias_m_median``), so that its curves share the report's
    metre axis with moderngl's; the backend's own value is its column
    (``threejs_bias``). Without a metre equivalent the row's bias is None.
    An unsupported light (three.js: point lights with VSM) gives no row and
    a summary entry with ``status = "unsupported"``.
    """
    light = scene.lights[unit.light]
    cfg = base.with_(resolution=unit.resolution, **dict(unit.backend_settings))
    frame = renderer.render(scene, cfg, lights=[unit.light])
    lf = frame.light(unit.light)
    cols = {f"{unit.backend}_{k}": v for k, v in unit.backend_settings}
    head = {"backend": unit.backend, "light": unit.light, "light_type": light.type, "resolution": unit.resolution,
            "slope_bias": NOT_APPLICABLE, "normal_offset": NOT_APPLICABLE, "filter": unit.filter, "depth_format": NOT_APPLICABLE,
            "backend_settings": dict(unit.backend_settings)}
    if lf.status != "ok":
        return _unsupported_unit(unit, head, lf)
    vref, rec, v, m, texel_median = _frame_grades(ref, lf)
    bias_m = None
    if "bias_m" in lf.extra:
        b = lf.extra["bias_m"][rec]
        b = b[np.isfinite(b)]
        bias_m = _sig(float(np.median(b))) if b.size else None
    row = {
        "scene": scene.name, **{k: head[k] for k in ("backend", "light", "light_type", "resolution")}, "bias": bias_m,
        "slope_bias": NOT_APPLICABLE, "normal_offset": NOT_APPLICABLE, "filter": unit.filter,
        "acne_rate": m["acne_rate"], "leak_rate": m["leak_rate"], "boundary_error_px": m["boundary_error_px"],
        "texel_world": texel_median, "raster_ms": round(frame.timing_ms["frame"], 3),
        "depth_format": NOT_APPLICABLE, "aliasing_m_p95": None, "receiver_pixels": m["receiver_pixels"],
        "technique_ms": round(frame.timing_ms.get("technique", frame.timing_ms["frame"]), 3), **cols,
    }
    summary = {**head, "status": "ok", "bias_m": bias_m, "row": {k: row[k] for k in ("acne_rate", "leak_rate", "boundary_error_px",
                                                                                         "raster_ms", "technique_ms")}}
    out_images, files = [], {}
    if images:
        name = f"overlay_{unit.key()}.png"
        entry = {"file": name, "kind": "overlay", "backend": unit.backend, "light": unit.light, "resolution": unit.resolution,
                 "which": "setting", "bias": bias_m, "filter": unit.filter, "backend_settings": dict(unit.backend_settings),
                 "caption": (f"{unit.backend} {unit.filter}, bias {dict(unit.backend_settings).get('bias')}: "
                             f"acne {row['acne_rate']:.4f}, leak {row['leak_rate']:.4f}")}
        out_images.append((name, entry, _frame_overlay(ref, vref, v, rec)))
        _frame_viewer(entry, files, ref, unit.light, vref, v, rec,
                      f"light {unit.light}, {unit.backend} {unit.filter}, R={unit.resolution}, bias {dict(unit.backend_settings).get('bias')}")
    return {"unit": asdict(unit), "rows": [row], "summary": summary, "images": out_images, "files": files}


def own_config_entries(docs) -> list[dict]:
    """The summary entries of backend-config units (one per frame) merged into one per map: backend x light x
    resolution x settings but the bias.

    ``critical_bias``: the smallest metre equivalent (row ``bias``) whose
    acne rate is at most :data:`~texval.techniques.shadow_map.predict.ACNE_TARGET`, as for
    moderngl; ``critical_backend_bias``: the backend's own value there
    (three's ``shadow.bias``); ``best``: :func:`best_row`, with the backend's
    bias as ``backend_bias``; ``biases``: how many values were measured.
    """
    groups: dict = {}
    for d in docs:
        e = d["summary"]
        groups.setdefault((e["backend"], e["light"], e["resolution"], e["filter"]), []).append(d)
    out = []
    for (backend, light, res, label), ds in groups.items():
        e0 = ds[0]["summary"]
        head = {k: e0[k] for k in ("backend", "light", "light_type", "resolution", "slope_bias", "normal_offset", "filter", "depth_format")}
        head["backend_settings"] = {k: v for k, v in e0["backend_settings"].items() if k != "bias"}
        ok = [d for d in ds if d["summary"]["status"] == "ok"]
        if not ok:
            out.append({**head, "status": "unsupported", "reason": e0.get("reason"), "critical_bias": None, "critical_backend_bias": None,
                        "predicted_critical_bias": None, "prediction_ratio": None, "prediction_agrees": None, "best": None,
                        "biases": len(ds)})
            continue
        rows = [{**d["rows"][0], "backend_bias": d["summary"]["backend_settings"].get("bias")} for d in ok]
        known = sorted((r for r in rows if r["bias"] is not None), key=lambda r: r["bias"])
        crit = next((r for r in known if r["acne_rate"] <= ACNE_TARGET), None)
        best = min(rows, key=lambda r: (r["acne_rate"] + r["leak_rate"], abs(r["backend_bias"] or 0.0)))
        out.append({
            **head, "status": "ok", "biases": len(rows),
            "critical_bias": crit["bias"] if crit else None, "critical_backend_bias": crit["backend_bias"] if crit else None,
            "predicted_critical_bias": None, "prediction_ratio": None, "prediction_agrees": None,
            "texel_world": rows[0]["texel_world"], "aliasing_m_p95": None,
            "best": {k: best[k] for k in ("bias", "backend_bias", "acne_rate", "leak_rate", "boundary_error_px", "raster_ms", "technique_ms")},
        })
    return out


def _unit_images(unit, rows, critical, best, crit, ref, alias, ratio_map, valid, cascade_index=None, files=None):
    """The unit's images (file name, index entry, PNG bytes); ``files`` (a dict) gets each overlay's viewer data
    (:func:`texval.techniques.shadow_map.viewer.sweep_overlay_files`), named by its entry's ``viewer``."""
    from texval.reports.viewer import UNIT_SCRIPT
    from texval.techniques.shadow_map.viewer import sweep_overlay_files

    tag = f"{unit.backend}_L{unit.light}_R{unit.resolution}"
    if (unit.slope_bias, unit.normal_offset, unit.filter, unit.depth_format) != (0.0, 0.0, "none", "d24") or unit.suffix():
        tag += f"_s{unit.slope_bias:g}_n{unit.normal_offset:g}_{unit.filter}_{unit.depth_format}" + unit.suffix()
    out = []
    biases = sorted(r["bias"] for r in rows)
    vref = ref["visibility"] > 0.5
    rec = ref["receivers"]
    base = ref["shaded"] if ref.get("shaded") is not None else ref["visibility"]
    ex = exposure(base)
    setting = {"slope_bias": unit.slope_bias, "normal_offset": unit.normal_offset, "filter": unit.filter,
               "depth_format": unit.depth_format, **{k: getattr(unit, k) for k in TECHNIQUE_AXES}}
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
            if files is not None:
                key = f"overlay_{tag}_{which}"
                files.update(sweep_overlay_files(key, f"light {unit.light}, {unit.backend}, R={unit.resolution}, bias {b:g} ({which})",
                                                 ref, unit.light, lit, m))
                entry["viewer"] = UNIT_SCRIPT.format(key=key)
            out.append((name, entry, _thumb_png(overlay(base, m["acne"], m["leak"], exposure=ex))))
    name = f"aliasing_{tag}.png"
    png = _heatmap_png(np.where(rec, alias, np.nan), f"m(x), R={unit.resolution}", "image pixels per shadow texel")
    out.append((name, {"file": name, "kind": "aliasing", "backend": unit.backend, "light": unit.light,
                       "resolution": unit.resolution, **setting, "caption": "m > 1: blocky"}, png))
    if cascade_index is not None:
        name = f"cascades_{tag}.png"
        png = _heatmap_png(np.where(rec, cascade_index.astype(np.float64), np.nan),
                           f"cascade index, {unit.cascades} x R={unit.resolution}, {unit.split}, {unit.cascade_fit}", "cascade",
                           log10=False, cmap="viridis", vmin=-0.5, vmax=unit.cascades - 0.5)
        out.append((name, {"file": name, "kind": "cascades", "backend": unit.backend, "light": unit.light,
                           "resolution": unit.resolution, **setting,
                           "caption": f"which of the {unit.cascades} cascades each receiver is looked up in (view depth)"}, png))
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

def reference_payload(ref_frame, light: int, moved=None) -> dict:
    """What a unit needs of the reference for one light (computed once, shipped to workers).

    ``moved``: the reference frame with the camera moved sideways
    (:func:`texval.techniques.shadow_map.evaluate.moved_camera`), for the shimmer
    of cascaded units.
    """
    lf = ref_frame.light(light)
    extra = {}
    if moved is not None:
        ml = moved.light(light)
        extra["moved"] = {"visibility": ml.visibility, "receivers": ml.receivers}
    return {**extra,
        "visibility": lf.visibility, "receivers": lf.receivers, "position": ref_frame.position,
        "normal": ref_frame.normal, "object_id": ref_frame.object_id, "shaded": ref_frame.shaded,
        "boundary_distance": boundary_distance(lf.visibility > 0.5, mask=lf.receivers),
        "visibility_ss": lf.extra.get("visibility_ss"),
        "caster_count": lf.extra.get("caster_count"),
    }
