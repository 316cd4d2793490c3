"""three.js's shadow settings, as three.js exposes them, in one frozen config."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from texval.errors import OptionError
from texval.kit.options import option, options, shared

SHADOW_TYPES = ("basic", "pcf", "vsm")
SHADOW_SIDES = ("default", "front", "back", "double")
FRUSTA = ("fitted", "default")

#: Why three.js cannot do a light or method (the reasons results carry).
POINT_VSM_REASON = ("three.js r187 has no VSM shadows for point lights: WebGLShadowMap skips them "
                    "('VSM shadow maps are not supported for PointLights') and lights_fragment_begin applies no shadow factor")
REFLECTION_UNSUPPORTED = {
    "box": "three.js has no box-projected (parallax-corrected) environment maps in its core; texval does not patch its shaders",
    "sphere": "three.js r187 core has no sphere-map (SphericalReflectionMapping) lookup: its envMap takes cube maps and "
              "equirectangular maps; texval does not patch its shaders",
}

#: three.js r187 defaults (LightShadow and WebGLShadowMap): what an untuned app gets.
THREE_DEFAULTS = {"resolution": 512, "shadow_type": "pcf", "bias": 0.0, "normal_bias": 0.0, "radius": 1.0, "blur_samples": 8, "shadow_side": "default", "frustum": "default"}

@dataclass(frozen=True)
class ThreejsShadowConfig:
    """Settings of three.js's shadow maps, echoed in every result.

    Attributes
    ----------
    resolution : int
        ``light.shadow.mapSize`` (square; each cube face for a point light).
        three's default is 512.
    shadow_type : {"basic", "pcf", "vsm"}
        ``renderer.shadowMap.type``: ``BasicShadowMap`` (one nearest
        compare), ``PCFShadowMap`` (three's default: 5 Vogel-disk taps
        rotated per pixel by interleaved gradient noise, each a hardware 2 x 2
        bilinear compare, spread over ``radius`` texels) or ``VSMShadowMap``
        (variance shadow map blurred with ``blur_samples`` taps over
        ``radius``; three r187 has no VSM for point lights).
        ``PCFSoftShadowMap`` was removed in r187.
    bias : float
        ``light.shadow.bias``, in three's own units: added to the fragment's
        shadow-map depth (window depth in [0, 1], hyperbolic for spot and
        point lights, linear for directional ones) before the compare, so a
        *negative* bias moves the compare toward the light and removes acne;
        :func:`texval.conventions.threejs_bias_metres` gives its size in
        metres of light-space depth.
    normal_bias : float
        ``light.shadow.normalBias``, metres: the receiver's position is moved
        along its (interpolated, world) normal before the lookup.
    radius : float
        ``light.shadow.radius`` (PCF tap spread, VSM blur radius), texels.
    blur_samples : int
        ``light.shadow.blurSamples`` (VSM blur taps).
    shadow_side : {"default", "front", "back", "double"}
        ``material.shadowSide``: which faces the depth pass draws. ``default``
        is what three picks for a ``FrontSide`` material (``shadowSide``
        null): the back faces for basic and PCF maps, the front faces for
        VSM.
    frustum : {"fitted", "default"}
        ``fitted``: each light's shadow camera is fitted as texval fits its
        own maps (:mod:`texval.rasterized.threejs.fit`); ``default``: three's
        default shadow cameras (near 0.5, far 500; directional a +-5 m box).
    alpha_threshold : float
        ``material.alphaTest`` of materials with an opacity map
        (``alphaMap``), in [0, 1].
    shadow_alpha : bool
        Alpha-test in the depth pass too. three r187 always does when a
        material has ``alphaMap`` and ``alphaTest``: ``WebGLShadowMap``'s
        ``getDepthMaterial`` copies both onto every depth material, a
        ``customDepthMaterial`` included, so False (solid cut-out shadows)
        cannot be asked of three and is an error.
    """

    resolution: int = field(default=512, metadata=shared("--resolution"))
    shadow_type: str = field(default="pcf", metadata=option(
        "--threejs-shadow-type", "threejs: basic, pcf (three's default) or vsm.", kind=str, cli_default=None,
        choices=SHADOW_TYPES, sweep="axis", sweep_help="threejs: shadow type axis (basic, pcf, vsm; default pcf)."))
    bias: float = field(default=0.0, metadata=option(
        "--threejs-bias", "threejs: shadow.bias in three's window-depth units (default 0; negative moves toward the light).",
        cli_default=None, sweep="axis",
        sweep_help="threejs: shadow.bias axis (default 0; negative values allowed, also as log:-1e-4:-1e-1:N)."))
    normal_bias: float = field(default=0.0, metadata=option(
        "--threejs-normal-bias", "threejs: shadow.normalBias, metres (default 0).", cli_default=None,
        sweep="axis", sweep_help="threejs: shadow.normalBias axis, metres (default 0)."))
    radius: float = field(default=1.0, metadata=option("--threejs-radius", "threejs: shadow.radius, texels (default 1).", cli_default=None,
                                                       sweep="axis", sweep_help="threejs: shadow.radius axis, texels (default 1)."))
    blur_samples: int = field(default=8, metadata=option(
        "--threejs-blur-samples", "threejs: shadow.blurSamples, VSM (default 8).", kind=int, cli_default=None,
        sweep="axis", sweep_help="threejs: shadow.blurSamples axis, VSM (default 8)."))
    shadow_side: str = field(default="default", metadata=option(
        "--threejs-shadow-side", "threejs: material.shadowSide: default, front, back or double.", kind=str, cli_default=None,
        choices=SHADOW_SIDES, sweep="axis", sweep_help="threejs: material.shadowSide axis (default, front, back, double)."))
    frustum: str = field(default="fitted", metadata=option(
        "--threejs-frustum", "threejs: shadow cameras fitted like texval's (default) or three's defaults.", kind=str, cli_default=None,
        choices=FRUSTA, sweep="axis", sweep_help="threejs: shadow camera axis (fitted, default)."))
    alpha_threshold: float = field(default=0.5, metadata=shared("--alpha-threshold"))
    shadow_alpha: bool = field(default=True, metadata=shared("--shadow-alpha"))

    def __post_init__(self):
        r = self.resolution
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or not 1 <= int(r) <= 16384:
            raise OptionError(FLAGS["resolution"], f"must be an integer in 1..16384, got {r!r}")
        object.__setattr__(self, "resolution", int(r))
        for name in ("bias", "normal_bias", "radius"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
                raise OptionError(FLAGS[name], f"must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.radius < 0:
            raise OptionError(FLAGS["radius"], f"must be >= 0, got {self.radius}")
        b = self.blur_samples
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)) or not 1 <= int(b) <= 64:
            raise OptionError(FLAGS["blur_samples"], f"must be an integer in 1..64, got {b!r}")
        object.__setattr__(self, "blur_samples", int(b))
        for name, allowed in (("shadow_type", SHADOW_TYPES), ("shadow_side", SHADOW_SIDES), ("frustum", FRUSTA)):
            v = getattr(self, name)
            if v not in allowed:
                raise OptionError(FLAGS[name], f"must be one of {', '.join(allowed)}, got {v!r}")
        a = self.alpha_threshold
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0.0 <= a <= 1.0:
            raise OptionError(FLAGS["alpha_threshold"], f"must be a number in [0, 1], got {a!r}")
        object.__setattr__(self, "alpha_threshold", float(a))
        if isinstance(self.shadow_alpha, np.bool_):
            object.__setattr__(self, "shadow_alpha", bool(self.shadow_alpha))
        if not isinstance(self.shadow_alpha, bool):
            raise OptionError(FLAGS["shadow_alpha"], f"must be true or false, got {self.shadow_alpha!r}")
        if not self.shadow_alpha:
            raise OptionError(FLAGS["shadow_alpha"], "off is not possible in three.js r187: WebGLShadowMap copies the material's alphaMap "
                              "and alphaTest onto every depth material (customDepthMaterial included), so cut-outs always cast cut-out shadows")

    @classmethod
    def three_defaults(cls, **kw) -> "ThreejsShadowConfig":
        """three.js's out-of-the-box settings (mapSize 512, bias 0, normalBias 0, PCF, its default shadow cameras)."""
        return cls(**{**THREE_DEFAULTS, **kw})

    @property
    def shadow_side_resolved(self) -> str:
        """The side the depth pass draws: ``front``, ``back`` or ``double``."""
        if self.shadow_side != "default":
            return self.shadow_side
        return "front" if self.shadow_type == "vsm" else "back"

    def to_dict(self) -> dict:
        return {**asdict(self), "shadow_side_resolved": self.shadow_side_resolved}

    def with_(self, **kw) -> "ThreejsShadowConfig":
        return replace(self, **kw)


#: The flag of each field (OptionError names it), from the fields' option metadata.
FLAGS = {f.name: o.flag for f, o in options(ThreejsShadowConfig)}
