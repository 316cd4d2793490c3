"""What the forward renderer reads of a technique's settings: a protocol, and the constants of its choices.

The configs themselves belong to the techniques
(:class:`texval.techniques.shadow_map.config.ShadowMapConfig`,
:class:`texval.techniques.opacity_map.config.OpacityMapConfig`): the
renderer takes any object with the attributes of :class:`ShadowSettings`
(duck-typed, so ``texval.rasterized`` never imports a technique), in
practice the session's :class:`texval.kit.options.Combined` of the
technique configs that set the forward renderer's passes.
"""

from __future__ import annotations

from typing import Protocol

#: The light types of the shadow passes, as the shaders' LIGHT_TYPE define.
LIGHT_TYPES = {"spot": 0, "directional": 1, "point": 2}

#: The filter kernels of the forward renderer's shadow lookup (the techniques define which of them, and which filters
#: of their own, their ``--filter`` takes): nearest compare, k x k PCF, the 2 x 2 hardware compare, one compare
#: against bilinearly filtered depths, and the moment maps.
FILTER_KERNELS = ("none", "pcf3", "pcf5", "hw", "depth-bilinear", "vsm", "evsm", "msm")
#: The moment shadow maps among the kernels (texval.rasterized.moments).
MOMENT_FILTERS = ("vsm", "evsm", "msm")
DEPTH_FORMATS = ("d24", "d32f")
CULL_MODES = ("none", "front", "back")

#: Default constant bias in world units of light-space depth (metres). At the
#: default 2048-texel map on the library scenes a texel is 3-7 mm wide at the
#: receivers, and acne vanishes at 1-4 texel widths; 0.02 m clears it there
#: with leaks under 1 % (see docs/techniques/shadow-maps.md).
DEFAULT_BIAS = 0.02
#: Default depth format: 24-bit fixed point, what ``ctx.depth_texture`` gives.
DEFAULT_DEPTH_FORMAT = "d24"

# -- moment shadow maps (texval.rasterized.moments documents each) --
#: Prefilter radius R of the moment maps in texels: a separable Gaussian of
#: standard deviation R / 2 over the taps -ceil(R)..ceil(R). 2 texels (5 taps,
#: sigma 1 texel) smooths the staircase of one texel; 0 turns the blur off.
DEFAULT_FILTER_RADIUS = 2.0
#: Largest prefilter radius (the blur shader's weight array holds 2 * 16 + 1).
MAX_FILTER_RADIUS = 16.0
#: EVSM exponents (c+, c-) for 32-bit float moments: e^(2 c+) must stay below
#: FLT_MAX (c+ < 44.3); 40 and 5 are the values used with fp32 maps in the
#: literature (Lauritzen 2008; MJP's shadow sample).
DEFAULT_EVSM_EXPONENTS = (40.0, 5.0)
#: Largest EVSM exponent: e^(2 * 44) = 1.7e38 < FLT_MAX = 3.4e38.
MAX_EVSM_EXPONENT = 44.0
#: MSM moment bias alpha (Peters and Klein 2015 use 6e-5 with their 16-bit
#: quantization; these maps are 32-bit floats, whose rounding is far smaller).
DEFAULT_MSM_MOMENT_BIAS = 3e-5
#: VSM/EVSM variance floor in units of z^2 (z the normalized depth in [0, 1]):
#: sigma >= 1e-3 of the depth range, above float32's cancellation in
#: E[z^2] - E[z]^2 (about 1e-7 near z = 1).
DEFAULT_MOMENT_MIN_VARIANCE = 1e-6

# -- bias that follows the receiver (texval.rasterized.bias_modes) --
BIAS_MODES = ("constant", "receiver-plane", "adaptive")
#: |n . l| below which a receiver plane counts as edge-on to the light (0.06 degrees from grazing).
DEFAULT_BIAS_PLANE_MIN_COS = 1e-3

# -- cascaded shadow maps (texval.rasterized.cascades) --
CASCADE_BIAS_MODES = ("scaled", "constant")
#: The filters the cascaded lookup implements (it compares texels by hand).
CASCADE_FILTERS = ("none", "pcf3", "pcf5", "hw")
#: Widest atlas of cascade tiles (llvmpipe's largest texture).
MAX_ATLAS_TEXELS = 16384

#: Default alpha-test threshold of materials with an opacity map.
DEFAULT_ALPHA_THRESHOLD = 0.5


class ShadowSettings(Protocol):
    """The attributes the forward renderer's passes read (see the techniques' configs for their meaning)."""

    resolution: int
    bias: float
    slope_bias: float
    normal_offset: float
    filter: str
    depth_format: str
    cull: str
    alpha_threshold: float
    shadow_alpha: bool
    filter_radius: float
    light_bleeding_reduction: float
    evsm_exponents: tuple
    msm_moment_bias: float
    moment_min_variance: float
    bias_mode: str
    bias_plane_min_cos: float
    cascades: int
    split: str
    cascade_fit: str
    cascade_blend: float
    cascade_bias: str

    @property
    def pcf_taps(self) -> int: ...

    @property
    def is_moment_map(self) -> bool: ...

    def to_dict(self) -> dict: ...


def pcf_taps(filter_name: str) -> int:
    """Side k of the k x k PCF kernel of a filter (1 for the filters that are not PCF)."""
    return {"pcf3": 3, "pcf5": 5}.get(filter_name, 1)
