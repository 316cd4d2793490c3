"""Babylon.js's shadow settings, as Babylon exposes them, in one frozen config."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from texval.errors import OptionError
from texval.kit.options import option, options, shared

FILTERS = ("none", "pcf", "pcss", "esm", "blur-esm", "close-esm")
QUALITIES = ("low", "medium", "high")
FRUSTA = ("fitted", "default")
SWITCHES = ("off", "on")
DEPTH_BOUNDS = ("fixed", "auto")
#: Filters Babylon's CascadedShadowGenerator takes (it refuses the ESM family).
CASCADE_FILTERS = ("none", "pcf", "pcss")
#: Reflection methods the babylon backend grades (a ReflectionProbe; box: its local, box-projected cube map).
REFLECTION_METHODS = ("cube", "box")
#: Reflection methods it does not, with the reason (texval.rasterized.babylon's SUPPORT table shows them).
REFLECTION_UNSUPPORTED = {
    "sphere": "Babylon's sphere mapping (Texture.SPHERICAL_MODE) reads a 2D sphere map, and Babylon makes none from a probe "
              "(a ReflectionProbe renders cubes only), so texval's view-regenerated sphere map has no Babylon counterpart",
}
LIT_CAPTURE_REASON = ("the babylon reflection capture draws the emissive surroundings only (Babylon's standard lights have no "
                      "distance falloff, so a lit capture would not be the reference's light); scenes with lights are not graded")
BOX_PROBE_REASON = ("Babylon's box projection looks the cube up from boundingBoxPosition, documented as where the probe rendered, "
                    "so the babylon capture is the proxy box's centre ({centre}); a --probe elsewhere is not graded")

#: Babylon.js 9 ShadowGenerator defaults (the filter is none unless set; bias 0.00005 of normalised depth; HIGH quality;
#: depthScale 50; contactHardeningLightSizeUVRatio 0.1) and its own light frusta (a default camera's minZ 1 / maxZ
#: 10000, the directional light's auto-extended box): what an untuned app gets. Babylon takes the map size as a required argument.
BABYLON_DEFAULTS = {"filter": "none", "quality": "high", "bias": 0.00005, "normal_bias": 0.0, "depth_scale": 50.0,
                    "light_size_uv": 0.1, "frustum": "default", "cascades": 1, "cascade_lambda": 0.5, "stabilize": "off",
                    "cascade_blend": 0.1, "depth_bounds": "fixed"}


def _finite(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
        raise OptionError(FLAGS[name], f"must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class BabylonShadowConfig:
    """Settings of Babylon.js's ``ShadowGenerator``, echoed in every result.

    Attributes
    ----------
    resolution : int
        The generator's map size (square; each cube face for a point light).
    filter : {"none", "pcf", "pcss", "esm", "blur-esm", "close-esm"}
        ``usePercentageCloserFiltering``, ``useContactHardeningShadow``,
        ``useExponentialShadowMap``, ``useBlurExponentialShadowMap``,
        ``useCloseExponentialShadowMap``, or none of them (Babylon 9's
        default). On point lights Babylon itself turns PCF / PCSS into Poisson
        sampling and blurred ESM into ESM.
    quality : {"low", "medium", "high"}
        ``filteringQuality`` (PCF / PCSS tap counts; HIGH, PCF 5 x 5, is the default).
    bias : float
        ``bias``, in Babylon's normalised 0-1 depth, added to the caster's
        stored depth (positive moves the compare away from the light's
        surfaces and removes acne); in metres: :func:`bias_metres`.
    normal_bias : float
        ``normalBias``, metres, scaled by sin(N, L) in the depth pass.
    depth_scale : float
        ``depthScale`` (ESM's exponent scale; default 50).
    light_size_uv : float
        ``contactHardeningLightSizeUVRatio`` (PCSS light size in map UV units).
    frustum : {"fitted", "default"}
        ``fitted``: ``shadowMinZ`` / ``shadowMaxZ`` (and the directional
        box, ``autoUpdateExtends`` off, ``shadowOrthoScale`` 0) as texval fits
        its own maps; ``default``: Babylon's (a default camera's minZ 1 /
        maxZ 10000, the auto-extended directional box).
    cascades : int
        1: a plain ``ShadowGenerator``; 2-4: directional lights get a
        ``CascadedShadowGenerator`` of that ``numCascades`` (Babylon's own
        splits over the camera's depth range; it ignores ``frustum``).
        Spot and point lights with cascades are unsupported.
    cascade_lambda : float
        ``lambda`` in [0, 1]: 0 uniform, 1 logarithmic splits (default 0.5).
    stabilize : {"off", "on"}
        ``stabilizeCascades`` (texel-snapped, fixed-size cascades).
    cascade_blend : float
        ``cascadeBlendPercentage`` in [0, 1] (default 0.1).
    depth_bounds : {"fixed", "auto"}
        ``autoCalcDepthBounds``: ``auto`` fits the splits to the depth
        buffer's min / max (a reduction pass); ``fixed`` uses the camera's
        minZ / maxZ.
    """

    resolution: int = field(default=512, metadata=shared("--resolution"))
    filter: str = field(default="none", metadata=option(
        "--babylon-filter", "babylon: none (Babylon's default), pcf, pcss, esm, blur-esm or close-esm.", kind=str, cli_default=None,
        choices=FILTERS, sweep="axis", sweep_help="babylon: shadow filter axis (none, pcf, pcss, esm, blur-esm, close-esm)."))
    quality: str = field(default="high", metadata=option(
        "--babylon-quality", "babylon: filteringQuality low, medium or high (default).", kind=str, cli_default=None,
        choices=QUALITIES, sweep="axis", sweep_help="babylon: filteringQuality axis (low, medium, high)."))
    bias: float = field(default=0.00005, metadata=option(
        "--babylon-bias", "babylon: ShadowGenerator.bias in normalised depth (default 0.00005).", cli_default=None,
        sweep="axis", sweep_help="babylon: bias axis, normalised depth (default 0.00005)."))
    normal_bias: float = field(default=0.0, metadata=option(
        "--babylon-normal-bias", "babylon: ShadowGenerator.normalBias, metres (default 0).", cli_default=None,
        sweep="axis", sweep_help="babylon: normalBias axis, metres (default 0)."))
    depth_scale: float = field(default=50.0, metadata=option(
        "--babylon-depth-scale", "babylon: ShadowGenerator.depthScale, ESM (default 50).", cli_default=None,
        sweep="axis", sweep_help="babylon: depthScale axis, ESM (default 50)."))
    light_size_uv: float = field(default=0.1, metadata=option(
        "--babylon-light-size", "babylon: contactHardeningLightSizeUVRatio, PCSS (default 0.1).", cli_default=None,
        sweep="axis", sweep_help="babylon: contactHardeningLightSizeUVRatio axis, PCSS (default 0.1)."))
    frustum: str = field(default="fitted", metadata=option(
        "--babylon-frustum", "babylon: light frusta fitted like texval's (default) or Babylon's defaults.", kind=str, cli_default=None,
        choices=FRUSTA, sweep="axis", sweep_help="babylon: light frustum axis (fitted, default)."))

    cascades: int = field(default=1, metadata=option(
        "--babylon-cascades", "babylon: CascadedShadowGenerator cascades for directional lights, 2-4 (default 1: none).", kind=int,
        cli_default=None, sweep="axis", sweep_help="babylon: numCascades axis (1: a plain ShadowGenerator)."))
    cascade_lambda: float = field(default=0.5, metadata=option(
        "--babylon-lambda", "babylon: cascades' split lambda, 0 uniform .. 1 logarithmic (default 0.5).", cli_default=None,
        sweep="axis", sweep_help="babylon: cascade lambda axis."))
    stabilize: str = field(default="off", metadata=option(
        "--babylon-stabilize", "babylon: stabilizeCascades on or off (default).", kind=str, cli_default=None, choices=SWITCHES,
        sweep="axis", sweep_help="babylon: stabilizeCascades axis (off, on)."))
    cascade_blend: float = field(default=0.1, metadata=option(
        "--babylon-cascade-blend", "babylon: cascadeBlendPercentage, 0..1 (default 0.1).", cli_default=None,
        sweep="axis", sweep_help="babylon: cascadeBlendPercentage axis."))
    depth_bounds: str = field(default="fixed", metadata=option(
        "--babylon-depth-bounds", "babylon: cascades' depth range: fixed (camera minZ / maxZ, default) or auto.", kind=str,
        cli_default=None, choices=DEPTH_BOUNDS, sweep="axis", sweep_help="babylon: autoCalcDepthBounds axis (fixed, auto)."))

    def __post_init__(self):
        r = self.resolution
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or not 1 <= int(r) <= 16384:
            raise OptionError(FLAGS["resolution"], f"must be an integer in 1..16384, got {r!r}")
        object.__setattr__(self, "resolution", int(r))
        for name in ("bias", "normal_bias", "depth_scale", "light_size_uv"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if self.depth_scale <= 0:
            raise OptionError(FLAGS["depth_scale"], f"must be > 0, got {self.depth_scale}")
        if self.light_size_uv < 0:
            raise OptionError(FLAGS["light_size_uv"], f"must be >= 0, got {self.light_size_uv}")
        c = self.cascades
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 1 <= int(c) <= 4:
            raise OptionError(FLAGS["cascades"], f"must be an integer in 1..4 (1: no cascades), got {c!r}")
        object.__setattr__(self, "cascades", int(c))
        for name in ("cascade_lambda", "cascade_blend"):
            v = _finite(name, getattr(self, name))
            if not 0.0 <= v <= 1.0:
                raise OptionError(FLAGS[name], f"must be in [0, 1], got {v}")
            object.__setattr__(self, name, v)
        for name, allowed in (("filter", FILTERS), ("quality", QUALITIES), ("frustum", FRUSTA), ("stabilize", SWITCHES),
                              ("depth_bounds", DEPTH_BOUNDS)):
            if getattr(self, name) not in allowed:
                raise OptionError(FLAGS[name], f"must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")

    @classmethod
    def babylon_defaults(cls, **kw) -> "BabylonShadowConfig":
        """Babylon.js's out-of-the-box settings (:data:`BABYLON_DEFAULTS`)."""
        return cls(**{**BABYLON_DEFAULTS, **kw})

    def to_dict(self) -> dict:
        return asdict(self)

    def with_(self, **kw) -> "BabylonShadowConfig":
        return replace(self, **kw)


#: The flag of each field (OptionError names it).
FLAGS = {f.name: o.flag for f, o in options(BabylonShadowConfig)}


def bias_metres(bias: float, light_type: str, near: float, far: float, shape=()) -> np.ndarray:
    """Metres of the contract's light-space depth that Babylon's ``bias`` amounts to.

    Babylon 9's depth pass (``shadowMapVertexMetric``, no reversed depth
    buffer, WebGL's -1..1 clip z) stores ``(z_clip + depthValues.x) /
    depthValues.y + bias``, with ``depthValues = (minZ, minZ + maxZ)`` for
    spot lights and ``(1, 2)`` for directional ones: both come to the linear
    ``(w - near) / (far - near) + bias``, so ``b = bias (far - near)``. A
    point light stores ``(|d| + minZ) / (minZ + maxZ) + bias`` (radial), so
    ``b = bias (near + far)``. The receiver's metric carries no bias, so a
    positive Babylon bias is a positive texval bias.
    """
    scale = (near + far) if light_type == "point" else (far - near)
    return np.full(shape, float(bias) * float(scale), np.float64)
