"""The settings of a shadow map: a frozen config whose fields declare their options, echoed in every result."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from texval.errors import OptionError
from texval.kit.options import added_choices, flag, option
from texval.rasterized.capabilities import Requirement
from texval.rasterized.config import (
    BIAS_MODES,
    CASCADE_BIAS_MODES,
    CASCADE_FILTERS,
    CULL_MODES,
    DEFAULT_BIAS,
    DEFAULT_BIAS_PLANE_MIN_COS,
    DEFAULT_DEPTH_FORMAT,
    DEFAULT_EVSM_EXPONENTS,
    DEFAULT_FILTER_RADIUS,
    DEFAULT_MOMENT_MIN_VARIANCE,
    DEFAULT_MSM_MOMENT_BIAS,
    DEPTH_FORMATS,
    MAX_ATLAS_TEXELS,
    MAX_EVSM_EXPONENT,
    MAX_FILTER_RADIUS,
    MOMENT_FILTERS,
    pcf_taps,
)

__all__ = ["CULL_MODES", "DEFAULT_BIAS", "DEFAULT_DEPTH_FORMAT", "DEPTH_FORMATS", "FILTERS", "ShadowMapConfig", "filter_choices",
           "requirement"]

#: The shadow map's filters (``--filter``): nearest compare, k x k PCF, the 2 x 2 hardware compare, one compare
#: against bilinearly filtered depths (the counter-example), and the moment maps. Other techniques whose lights the
#: same pass draws add theirs to the option (:func:`texval.kit.options.add_choices`; the area lights' ``pcss`` and
#: ``accumulate``, :mod:`texval.techniques.area_shadow.config`).
FILTERS = ("none", "pcf3", "pcf5", "hw", "depth-bilinear", "vsm", "evsm", "msm")
#: The shadow map's filters that compare no texel (so take no per-tap reference depth of ``--bias-mode``).
NO_TAP_FILTERS = ("depth-bilinear",) + MOMENT_FILTERS
#: The light types a shadow map measures and the map each needs.
LIGHT_MAPS = {"spot": "shadow-2d", "directional": "shadow-2d", "point": "shadow-cube"}
#: Why the shadow map measures no area light, on any backend.
AREA_REFUSED = "texval's shadow maps are for point-like lights (spot, point, directional); area lights are area_shadow's"


def filter_choices() -> tuple:
    """Every value ``--filter`` takes: :data:`FILTERS` and the filters other techniques add to it."""
    return FILTERS + tuple(f for f in added_choices("--filter") if f not in FILTERS)


def requirement(light: str, filter: str | None = None, bias_mode: str | None = None, cascades: int = 1) -> Requirement:
    """What the shadow map of a ``light`` (a light type, or ``area``) needs of a backend, with ``filter``,
    ``bias_mode`` and ``cascades`` where given (a backend with its own filters takes None)."""
    if light not in LIGHT_MAPS:
        return Requirement((("map", "area"),), AREA_REFUSED)
    needs = [("light", light), ("map", LIGHT_MAPS[light])]
    if cascades > 1:
        needs.append(("map", "shadow-cascades"))
    if filter in MOMENT_FILTERS:
        needs.append(("map", "shadow-moments"))
    if filter in FILTERS:
        needs.append(("filter", filter))
    if bias_mode is not None:
        needs.append(("bias_mode", bias_mode))
    return Requirement(tuple(needs))

BIAS_AXIS_HELP = (
    "Constant bias axis: comma list or log:/lin:START:STOP:N. Default log:1e-5:TOP:64, TOP = 10 x the largest "
    "predicted critical bias at the lowest --resolution rounded up to 1, 2 or 5 x 10^k, at least 0.1 "
    "(recorded in summary.json as bias_axis)."
)


@dataclass(frozen=True)
class ShadowMapConfig:
    """Settings of a shadow map.

    Attributes
    ----------
    resolution : int
        Square map size in texels (each cube face for a point light).
    bias : float
        Constant bias in metres of light-space depth: lit when
        ``w <= w' + bias``.
    slope_bias : float
        Factor S of ``glPolygonOffset(S, 0)`` in the depth pass (window
        depth units times the depth slope). Point lights write their depth
        in the shader, which bypasses polygon offset, so the same
        ``S * max(|dz/dx|, |dz/dy|)`` is added there explicitly.
    normal_offset : float
        Receiver offset along its normal, in shadow-map texels at the
        receiver, scaled by ``sin(theta)`` as in Filament:
        ``p += n * normal_offset * texel_world(p) * sin(theta)``.
    filter : str
        ``none`` (nearest texel, one compare), ``pcf3`` / ``pcf5`` (k x k
        nearest compares averaged), ``hw`` (the 2 x 2 bilinear hardware
        compare), ``depth-bilinear`` (bilinearly filtered depth, one compare:
        the counter-example).
    depth_format : str
        ``d24`` or ``d32f`` depth buffer of the map.
    cull : str
        Faces culled in the depth pass: ``none`` (both faces stored),
        ``front`` or ``back``.
    filter_radius : float
        Moment maps (``vsm``, ``evsm``, ``msm``): the Gaussian prefilter's
        radius R in texels, standard deviation R / 2, taps
        ``-ceil(R)..ceil(R)`` (0: none). Ignored by the other filters.
    light_bleeding_reduction : float
        Moment maps: Lauritzen's clamp A in [0, 1), V -> linstep(A, 1, V).
    evsm_exponents : tuple of float
        EVSM: the exponents (c+, c-) of the positive and negative warps,
        each in (0, 44].
    msm_moment_bias : float
        MSM: the moment bias alpha in [0, 1) (b -> (1 - alpha) b + alpha 0.5).
    moment_min_variance : float
        VSM and EVSM: the variance floor, in units of z^2 (z the normalized
        depth), >= 0.
    bias_mode : str
        ``constant`` (w <= w' + bias), ``receiver-plane`` or ``adaptive``:
        each tap compares the receiver plane's depth at its texel centre
        (:mod:`texval.rasterized.bias_modes`), plus ``bias``. Filters
        ``none``, ``pcf3``, ``pcf5`` and ``hw`` only.
    bias_plane_min_cos : float
        Receiver-plane and adaptive: the plane counts as edge-on to the
        light below this |n . l| (then the constant bias alone), in (0, 1).
    cascades : int
        Directional lights: the number N of cascaded maps, 1..8 (1: the
        single fitted map). Each is ``resolution`` texels square.
    split : str
        Cascade split scheme: ``uniform``, ``log`` or ``practical:L``
        (Zhang et al. 2006), L in [0, 1].
    cascade_fit : str
        ``tight`` (the slice's bounding square) or ``stable`` (its bounding
        sphere with the window snapped to whole texels in world space).
    cascade_blend : float
        Share W in [0, 1) of each cascade's view-depth range that is
        cross-faded into the next cascade.
    cascade_bias : str
        ``scaled``: ``bias`` is the first cascade's and cascade k uses
        ``bias * texel_k / texel_0``; ``constant``: every cascade uses it.

    The alpha test of opacity maps is the opacity technique's
    (:class:`texval.techniques.opacity_map.config.OpacityMapConfig`); the
    forward renderer reads both together.
    """

    #: The renderer reads this group's fields (see :class:`texval.kit.options.Combined`).
    RASTER = True

    resolution: int = field(default=2048, metadata=option(
        "--resolution", "Square shadow-map resolution in texels.", kind=int,
        sweep="axis", sweep_default="256,512,1024,2048", sweep_help="Shadow-map resolution axis."))
    bias: float = field(default=DEFAULT_BIAS, metadata=option(
        "--bias", "Constant bias, metres of light-space depth (default 0.02).", cli_default=None,
        sweep="axis", sweep_default=None, sweep_help=BIAS_AXIS_HELP))
    slope_bias: float = field(default=0.0, metadata=option(
        "--slope-bias", "Slope-scaled bias: the factor of glPolygonOffset(S, 0).",
        sweep="axis", sweep_default="0", sweep_help="Slope-scaled bias axis."))
    normal_offset: float = field(default=0.0, metadata=option(
        "--normal-offset", "Receiver offset along its normal, in texels.",
        sweep="axis", sweep_default="0", sweep_help="Normal offset axis (texels)."))
    filter: str = field(default="none", metadata=option(
        "--filter", "none, pcf3, pcf5, hw, depth-bilinear, or the moment maps vsm, evsm, msm.", kind=str, choices=FILTERS,
        sweep="axis", sweep_default="none", sweep_help="Filter axis: none, pcf3, pcf5, hw, depth-bilinear, vsm, evsm, msm."))
    depth_format: str = field(default=DEFAULT_DEPTH_FORMAT, metadata=option(
        "--depth-format", "d24 (default) or d32f.", kind=str, cli_default=None, choices=DEPTH_FORMATS,
        sweep="axis", sweep_default="d24", sweep_help="Depth format axis: d24, d32f."))
    cull: str = "none"
    filter_radius: float = field(default=DEFAULT_FILTER_RADIUS, metadata=option(
        "--filter-radius", "Moment maps: Gaussian prefilter radius in texels (sigma = R/2; default 2).", cli_default=None,
        sweep="axis", sweep_default=None, sweep_help="Moment maps: prefilter radius axis, texels (default 2; other filters ignore it).", panel="Moment maps"))
    light_bleeding_reduction: float = field(default=0.0, metadata=option(
        "--light-bleeding-reduction", "Moment maps: Lauritzen's clamp A in [0, 1).",
        sweep="axis", sweep_default=None, sweep_help="Moment maps: Lauritzen's clamp axis (default 0; other filters ignore it).", panel="Moment maps"))
    evsm_exponents: tuple = field(default=DEFAULT_EVSM_EXPONENTS, metadata=option(
        "--evsm-exponents", "EVSM exponents c+,c- (default 40,5).", kind=str, cli_default=None, parse=lambda t: _two_numbers(t), panel="Moment maps"))
    msm_moment_bias: float = field(default=DEFAULT_MSM_MOMENT_BIAS, metadata=option(
        "--msm-moment-bias", "MSM moment bias alpha (default 3e-5).", cli_default=None, panel="Moment maps"))
    moment_min_variance: float = DEFAULT_MOMENT_MIN_VARIANCE
    bias_mode: str = field(default="constant", metadata=option(
        "--bias-mode", "constant, receiver-plane or adaptive (each tap against the receiver plane's depth at its texel centre, plus --bias).",
        kind=str, choices=BIAS_MODES, sweep="axis", sweep_default=None, sweep_help="Bias mode axis: constant, receiver-plane, adaptive."))
    bias_plane_min_cos: float = DEFAULT_BIAS_PLANE_MIN_COS
    cascades: int = field(default=1, metadata=option(
        "--cascades", "Directional lights: cascaded shadow maps, N in 1..8 (each --resolution texels).", kind=int,
        sweep="axis", sweep_default=None, sweep_help="Directional lights: cascade count axis, 1..8 (default 1).", panel="Cascades"))
    split: str = field(default="practical:0.5", metadata=option(
        "--split", "Cascade split: uniform, log or practical:L (Zhang et al. 2006).", kind=str,
        sweep="axis", sweep_default=None, sweep_help="Cascade split axis: uniform, log, practical:L (default practical:0.5).", panel="Cascades"))
    cascade_fit: str = field(default="tight", metadata=option(
        "--cascade-fit", "Cascade fit: tight or stable (bounding sphere, texel snapping).", kind=str,
        sweep="axis", sweep_default=None, sweep_help="Cascade fit axis: tight, stable.", panel="Cascades"))
    cascade_blend: float = field(default=0.0, metadata=option(
        "--cascade-blend", "Share of each cascade cross-faded into the next, in [0, 1).",
        sweep="axis", sweep_default=None, sweep_help="Cascade blend axis, shares in [0, 1) (default 0).", panel="Cascades"))
    cascade_bias: str = field(default="scaled", metadata=option(
        "--cascade-bias", "scaled (with each cascade's texel size) or constant.", kind=str, choices=CASCADE_BIAS_MODES,
        sweep="axis", sweep_default=None, sweep_help="Cascade bias axis: scaled, constant.", panel="Cascades"))

    def __post_init__(self):
        if not isinstance(self.resolution, int) or not 1 <= self.resolution <= 16384:
            raise OptionError(flag(type(self), "resolution"), f"must be an integer in 1..16384, got {self.resolution!r}")
        for name in ("bias", "slope_bias", "normal_offset"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise OptionError(flag(type(self), name), f"must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("bias", "slope_bias", "normal_offset"):
            if getattr(self, name) < 0:
                raise OptionError(flag(type(self), name), f"must be >= 0, got {getattr(self, name)!r}")
        if self.filter not in filter_choices():
            raise OptionError(flag(type(self), "filter"), f"must be one of {', '.join(filter_choices())}, got {self.filter!r}")
        if self.depth_format not in DEPTH_FORMATS:
            raise OptionError(flag(type(self), "depth_format"), f"must be one of {', '.join(DEPTH_FORMATS)}, got {self.depth_format!r}")
        if self.cull not in CULL_MODES:
            raise OptionError("cull", f"must be one of {', '.join(CULL_MODES)}, got {self.cull!r}")
        self._check_moments()

    def _check_moments(self) -> None:
        def number(opt, v, lo, hi, *, hi_open=False, lo_open=False):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise OptionError(opt, f"must be a finite number, got {v!r}")
            v = float(v)
            bad = v < lo or v > hi or (hi_open and v >= hi) or (lo_open and v <= lo)
            if bad:
                rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                raise OptionError(opt, f"must be in {rng}, got {v:g}")
            return v

        object.__setattr__(self, "filter_radius", number(flag(type(self), "filter_radius"), self.filter_radius, 0.0, MAX_FILTER_RADIUS))
        object.__setattr__(self, "light_bleeding_reduction",
                           number(flag(type(self), "light_bleeding_reduction"), self.light_bleeding_reduction, 0.0, 1.0, hi_open=True))
        ex = self.evsm_exponents
        if isinstance(ex, str) or not hasattr(ex, "__len__") or len(ex) != 2:
            raise OptionError(flag(type(self), "evsm_exponents"), f"must be two numbers c+,c-, got {ex!r}")
        object.__setattr__(self, "evsm_exponents", tuple(
            number(flag(type(self), "evsm_exponents"), c, 0.0, MAX_EVSM_EXPONENT, lo_open=True) for c in ex))
        object.__setattr__(self, "msm_moment_bias", number(flag(type(self), "msm_moment_bias"), self.msm_moment_bias, 0.0, 1.0, hi_open=True))
        object.__setattr__(self, "moment_min_variance", number("--moment-min-variance", self.moment_min_variance, 0.0, 1.0))
        if self.bias_mode not in BIAS_MODES:
            raise OptionError(flag(type(self), "bias_mode"), f"must be one of {', '.join(BIAS_MODES)}, got {self.bias_mode!r}")
        if self.bias_mode != "constant" and self.filter in NO_TAP_FILTERS:
            taps = [f for f in filter_choices() if f not in NO_TAP_FILTERS]
            raise OptionError(flag(type(self), "bias_mode"), f"{self.bias_mode} needs a filter that compares texels ({', '.join(taps)}), "
                                             f"not {self.filter}")
        object.__setattr__(self, "bias_plane_min_cos",
                           number("--bias-plane-min-cos", self.bias_plane_min_cos, 0.0, 1.0, lo_open=True, hi_open=True))
        self._check_cascades()

    def _check_cascades(self) -> None:
        from texval.rasterized.lightspace import CASCADE_FITS, MAX_CASCADES, parse_split

        n = self.cascades
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= int(n) <= MAX_CASCADES:
            raise OptionError(flag(type(self), "cascades"), f"must be an integer in 1..{MAX_CASCADES}, got {n!r}")
        object.__setattr__(self, "cascades", int(n))
        try:
            parse_split(self.split)
        except ValueError as exc:
            raise OptionError(flag(type(self), "split"), str(exc)) from None
        if self.cascade_fit not in CASCADE_FITS:
            raise OptionError(flag(type(self), "cascade_fit"), f"must be one of {', '.join(CASCADE_FITS)}, got {self.cascade_fit!r}")
        b = self.cascade_blend
        if isinstance(b, bool) or not isinstance(b, (int, float)) or not math.isfinite(b) or not 0.0 <= b < 1.0:
            raise OptionError(flag(type(self), "cascade_blend"), f"must be a number in [0, 1), got {b!r}")
        object.__setattr__(self, "cascade_blend", float(b))
        if self.cascade_bias not in CASCADE_BIAS_MODES:
            raise OptionError(flag(type(self), "cascade_bias"), f"must be one of {', '.join(CASCADE_BIAS_MODES)}, got {self.cascade_bias!r}")
        if self.cascades > 1:
            if self.filter not in CASCADE_FILTERS:
                raise OptionError(flag(type(self), "cascades"), f"cascaded maps support the filters {', '.join(CASCADE_FILTERS)}, not {self.filter}")
            if self.bias_mode != "constant":
                raise OptionError(flag(type(self), "cascades"), f"cascaded maps take --bias-mode constant only, not {self.bias_mode}")
            if self.resolution * min(self.cascades, 4) > MAX_ATLAS_TEXELS:
                raise OptionError(flag(type(self), "cascades"), f"{self.cascades} cascades of {self.resolution} texels need an atlas "
                                                f"{self.resolution * min(self.cascades, 4)} texels wide (at most {MAX_ATLAS_TEXELS})")

    @property
    def is_moment_map(self) -> bool:
        """Whether the filter is a moment shadow map (vsm, evsm or msm)."""
        return self.filter in MOMENT_FILTERS

    @property
    def pcf_taps(self) -> int:
        """Side k of the k x k PCF kernel (1 for the other filters)."""
        return pcf_taps(self.filter)

    def to_dict(self) -> dict:
        return asdict(self)

    def with_(self, **kw) -> "ShadowMapConfig":
        return replace(self, **kw)


def _two_numbers(text: str) -> tuple:
    """``--evsm-exponents c+,c-`` as a tuple of two floats."""
    try:
        return tuple(float(x) for x in str(text).split(","))
    except ValueError:
        raise OptionError("--evsm-exponents", f"must be two numbers c+,c-, got {text!r}") from None


#: ``--shimmer`` values (:class:`ShadowReferenceConfig`).
SHIMMER_MODES = ("auto", "on", "off")


@dataclass(frozen=True)
class ShadowReferenceConfig:
    """What the shadow technique asks of the reference besides V* at the pixel centres.

    Attributes
    ----------
    reference_supersample : int
        K of the K x K sub-pixel grid of the reference's V*_ss, for the
        fractional keys ``edge_mae`` and ``edge_flip``
        (:mod:`texval.reference.supersample`), 0..8; 0 leaves them out.
        Recorded as ``settings.reference_supersample``.
    shimmer : str
        ``shimmer_rate`` of directional lights (the camera moved 1 cm
        sideways: a second reference and raster frame,
        :func:`texval.techniques.shadow_map.evaluate.shimmer`): ``auto`` measures
        it for cascaded maps (``--cascades`` > 1), ``on`` for every
        directional light, ``off`` never. moderngl only. Recorded as
        ``settings.shimmer``.
    """

    reference_supersample: int = field(default=4, metadata=option(
        "--reference-supersample", "K of the K x K sub-pixel grid of the reference's V*_ss (edge_mae, edge_flip); 0 leaves it out.",
        kind=int, sweep="single", sweep_help="K of the sweep reference's sub-pixel grid for edge_mae (default 4; 0: no edge_mae, "
        "and no cost of the grid on the first run of a scene)."))
    shimmer: str = field(default="auto", metadata=option(
        "--shimmer", "shimmer_rate of directional lights (camera moved 1 cm sideways): auto (cascaded maps), on or off.",
        kind=str))

    def __post_init__(self):
        from texval.reference.supersample import MAX_SUPERSAMPLE

        k = self.reference_supersample
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= int(k) <= MAX_SUPERSAMPLE:
            raise OptionError(flag(type(self), "reference_supersample"), f"must be an integer in 0..{MAX_SUPERSAMPLE}, got {k!r}")
        object.__setattr__(self, "reference_supersample", int(k))
        if self.shimmer not in SHIMMER_MODES:
            raise OptionError(flag(type(self), "shimmer"), f"must be one of {', '.join(SHIMMER_MODES)}, got {self.shimmer!r}")

    def to_dict(self) -> dict:
        return asdict(self)
