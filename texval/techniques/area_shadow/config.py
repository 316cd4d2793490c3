"""The settings of the area-light shadow techniques: a frozen config whose fields declare their options.

The filter itself is the shadow map's ``--filter`` (one option for every
light): with an area light, ``none``, ``pcf3``, ``pcf5``, ``hw`` and
``depth-bilinear`` are the hard shadow map from the light's centre,
``pcss`` percentage-closer soft shadows and ``accumulate`` the average of
``light_samples`` maps (:mod:`texval.techniques.area_shadow.passes`). The
fields here are the soft techniques' own settings and the reference's and
metrics' settings of an area light; all are echoed in ``settings``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from texval.errors import OptionError
from texval.kit.options import add_choices, flag, option
from texval.rasterized.capabilities import Requirement

#: The soft filters of area lights, this technique's own: values it adds to the shadow map's ``--filter``
#: (one option for every light; the shadow map refuses them with delta lights through :class:`AreaShadow`'s check).
SOFT_FILTERS = ("pcss", "accumulate")
add_choices("--filter", SOFT_FILTERS)
#: The hard filters an area light takes from its centre (the forward renderer's compare kernels).
HARD_FILTERS = ("none", "pcf3", "pcf5", "hw", "depth-bilinear")
#: The area lights whose shadows the technique measures (the support matrix's variants); sphere lights have no plane
#: for the maps, which the backends' capabilities say.
AREA_TYPES = ("rect", "disk", "sphere")


def requirement(light: str, filter: str | None = None) -> Requirement:
    """What the shadows of an area light of type ``light`` need of a backend: the light, maps from points of its
    plane, and the compare kernel of a hard ``filter`` (the soft filters' shaders are this technique's; a backend
    with its own filters takes None)."""
    needs = [("light", light), ("map", "area")]
    if filter in HARD_FILTERS:
        needs.append(("filter", filter))
    return Requirement(tuple(needs))
#: Tap patterns of PCSS over the light's parameter square, mapped to its shape as the reference maps
#: samples (a disk through the concentric map): ``grid`` (the centres of an a x b lattice of cells,
#: :func:`texval.scenes.area.grid_shape`) or ``jittered`` (one point per cell, seeded by
#: ``light_sample_seed``; the same pattern at every pixel).
PCSS_PATTERNS = ("grid", "jittered")
#: The inner compare of each accumulated map (nearest texel, or k x k PCF).
ACCUMULATE_FILTERS = ("none", "pcf3", "pcf5")
#: How ``accumulate`` weighs its maps: ``geometry`` (each map's point by its geometry term toward the receiver,
#: G = cos(theta_l) cos(theta_r) / d^2, V*'s own weight: sum G V / sum G) or ``equal`` (the plain mean).
ACCUMULATE_WEIGHTS = ("geometry", "equal")
#: Largest tap arrays of the PCSS shader (uniform arrays of vec2).
MAX_PCSS_TAPS = 256
#: Most light samples of ``accumulate`` (each is a depth pass).
MAX_LIGHT_SAMPLES = 4096


@dataclass(frozen=True)
class AreaShadowConfig:
    """Settings of the area-light shadow techniques and of their grading.

    Attributes
    ----------
    light_samples : int
        ``accumulate``: the number N of shadow maps, rendered from N
        stratified points on the light (a jittered grid of the light's
        parameter square, :func:`texval.scenes.area.jittered_grid`, mapped
        to the shape as the reference maps it), averaged with equal weights.
    light_sample_seed : int
        Seed of the jitter of those points (and of PCSS's ``jittered`` pattern).
    accumulate_filter : str
        The compare inside each accumulated map: ``none`` (nearest texel)
        or ``pcf3`` / ``pcf5``.
    accumulate_weights : str
        How the maps are averaged (:data:`ACCUMULATE_WEIGHTS`): ``geometry``
        weighs map j's V_j at each pixel by G_j = cos(theta_l) cos(theta_r)
        / d^2 of its point toward the receiver, V = sum G_j V_j / sum G_j:
        V*'s own weights, what a renderer gets when it shades each point as
        a light and divides by the unshadowed sum, so that V tends to V* as
        N grows. ``equal``: the plain mean sum V_j / N, which tends to the
        area-uniform visible share instead (on ``area_soft`` a floor of
        MAE 0.0020 in the penumbrae that no N removes).
    accumulate_receiver_plane : bool
        ``accumulate`` under ``--bias-mode constant``: on (the default)
        compares each map's taps with the receiver plane's depth at the
        texel centre (:mod:`texval.rasterized.bias_modes`' receiver-plane
        mode), plus ``--bias``; off: the receiver's own depth plus
        ``--bias`` (the constant bias, whose acne on receivers lit at
        grazing angles no N removes). An explicit ``--bias-mode
        receiver-plane`` or ``adaptive`` is that mode.
    pcss_blocker_taps : int
        PCSS: taps of the blocker search (the light's shape projected through
        the receiver onto the search plane, the map's near plane).
    pcss_filter_taps : int
        PCSS: taps of the percentage-closer filter (the light's shape
        projected through the receiver onto the average blocker's depth).
    pcss_pattern : str
        Tap pattern of both (:data:`PCSS_PATTERNS`), placed on the light's
        shape (a rectangle's w x h; a disk through the concentric map).
    pcss_receiver_plane : bool
        PCSS: each tap is compared with the depth at which its map ray meets
        the receiver's tangent plane (Isidoro 2006's receiver-plane depth),
        not with the receiver's own depth: a receiver tilted to the light
        then does not find itself in the blocker search, which spans many
        texels. Off: the receiver's depth for every tap (Fernando's
        original), with ``--bias`` against self-shadowing.
    reference_samples : int
        Light samples per pixel of the reference V* (16 stratified batches,
        :mod:`texval.reference.area`).
    penumbra_smoothing : float
        Standard deviation in pixels of the Gaussian applied to V and V*
        before the gradient of ``penumbra_width_error_px`` (normalised over
        receiver pixels only).
    significance : float
        Family-wise level alpha of ``significant_share``'s z-test.
    map_half_angle_max : float
        Cap in degrees, in (0, 89], of the half field of view of the maps
        (perspective maps from the light's plane along its normal, fitted to
        the visible receivers): receivers farther from the normal are
        outside the maps and unshadowed; a wider map has coarser texels.
    """

    light_samples: int = field(default=64, metadata=option(
        "--light-samples", "Area lights, --filter accumulate: shadow maps averaged, from stratified points on the light.", kind=int,
        sweep="axis", sweep_default="64", sweep_help="Area lights, --filter accumulate: light-samples axis."))
    light_sample_seed: int = 0
    accumulate_filter: str = field(default="none", metadata=option(
        "--accumulate-filter", "Area lights, --filter accumulate: the compare inside each map (none, pcf3, pcf5).", kind=str))
    accumulate_weights: str = field(default="geometry", metadata=option(
        "--accumulate-weights", "Area lights, --filter accumulate: geometry (each map by its geometry term, as V*) or equal.",
        kind=str, choices=ACCUMULATE_WEIGHTS))
    accumulate_receiver_plane: bool = field(default=True, metadata=option(
        "--accumulate-receiver-plane", "Area lights, --filter accumulate with --bias-mode constant: compare each tap with the "
        "receiver plane's depth at its texel centre (on/off).", kind="on/off"))
    pcss_blocker_taps: int = field(default=16, metadata=option(
        "--pcss-blocker-taps", "Area lights, --filter pcss: taps of the blocker search.", kind=int,
        sweep="axis", sweep_default="16", sweep_help="Area lights, --filter pcss: blocker-search taps axis."))
    pcss_filter_taps: int = field(default=64, metadata=option(
        "--pcss-filter-taps", "Area lights, --filter pcss: taps of the percentage-closer filter.", kind=int,
        sweep="axis", sweep_default="64", sweep_help="Area lights, --filter pcss: filter taps axis."))
    pcss_pattern: str = field(default="grid", metadata=option(
        "--pcss-pattern", "Area lights, --filter pcss: tap pattern, grid or jittered.", kind=str))
    pcss_receiver_plane: bool = field(default=True, metadata=option(
        "--pcss-receiver-plane", "Area lights, --filter pcss: compare each tap with the receiver plane's depth along its ray (on/off).",
        kind="on/off"))
    reference_samples: int = field(default=256, metadata=option(
        "--reference-samples", "Area lights: light samples per pixel of the reference V*.", kind=int, sweep="single"))
    penumbra_smoothing: float = field(default=1.5, metadata=option(
        "--penumbra-smoothing", "Area lights: Gaussian sigma (px) applied to V and V* before the penumbra-width gradient."))
    significance: float = 0.01
    map_half_angle_max: float = field(default=75.0, metadata=option(
        "--area-map-half-angle", "Area lights: cap of the maps' half field of view, degrees (receivers beyond are unshadowed)."))

    def __post_init__(self):
        def integer(name, lo, hi):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise OptionError(flag(type(self), name), f"must be an integer in {lo}..{hi}, got {v!r}")

        integer("light_samples", 1, MAX_LIGHT_SAMPLES)
        integer("light_sample_seed", 0, 2**32 - 1)
        integer("pcss_blocker_taps", 1, MAX_PCSS_TAPS)
        integer("pcss_filter_taps", 1, MAX_PCSS_TAPS)
        integer("reference_samples", 2, 1 << 20)
        if self.accumulate_filter not in ACCUMULATE_FILTERS:
            raise OptionError(flag(type(self), "accumulate_filter"),
                              f"must be one of {', '.join(ACCUMULATE_FILTERS)}, got {self.accumulate_filter!r}")
        if self.accumulate_weights not in ACCUMULATE_WEIGHTS:
            raise OptionError(flag(type(self), "accumulate_weights"),
                              f"must be one of {', '.join(ACCUMULATE_WEIGHTS)}, got {self.accumulate_weights!r}")
        if not isinstance(self.accumulate_receiver_plane, bool):
            raise OptionError(flag(type(self), "accumulate_receiver_plane"), f"must be on or off, got {self.accumulate_receiver_plane!r}")
        if self.pcss_pattern not in PCSS_PATTERNS:
            raise OptionError(flag(type(self), "pcss_pattern"), f"must be one of {', '.join(PCSS_PATTERNS)}, got {self.pcss_pattern!r}")
        s = self.penumbra_smoothing
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or not 0.0 <= s <= 16.0:
            raise OptionError(flag(type(self), "penumbra_smoothing"), f"must be a number in [0, 16] (pixels), got {s!r}")
        object.__setattr__(self, "penumbra_smoothing", float(s))
        h = self.map_half_angle_max
        if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h) or not 0.0 < h <= 89.0:
            raise OptionError(flag(type(self), "map_half_angle_max"), f"must be a number of degrees in (0, 89], got {h!r}")
        object.__setattr__(self, "map_half_angle_max", float(h))
        if not isinstance(self.pcss_receiver_plane, bool):
            raise OptionError(flag(type(self), "pcss_receiver_plane"), f"must be on or off, got {self.pcss_receiver_plane!r}")
        a = self.significance
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0.0 < a < 1.0:
            raise OptionError("significance", f"must be in (0, 1), got {a!r}")

    def to_dict(self) -> dict:
        return asdict(self)
