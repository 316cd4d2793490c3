"""The settings of image-based lighting: a frozen config whose fields declare their options."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from texval.errors import OptionError
from texval.kit.options import flag, option

MODES = ("split-sum", "lobe", "off")
LODS = ("filament", "linear")
IRRADIANCE = ("sh9", "convolve")
MAX_SAMPLES = 65536


def requirement(method: str):
    """What image-based lighting from a capture of ``method`` needs of a backend: a prefiltered environment cube
    and the reflection lookup; a sphere map is not prefiltered (the technique refuses it on every backend)."""
    from texval.rasterized.capabilities import Requirement

    refused = ("--reflection sphere makes a sphere map for mirrors; image-based lighting prefilters cube maps (cube or box)"
               if method == "sphere" else None)
    return Requirement((("map", "ibl-prefilter"), ("reflection", method)), refused)


@dataclass(frozen=True)
class IblConfig:
    """Settings of image-based lighting (the capture's are :class:`~texval.techniques.reflection_map.config.ReflectionConfig`'s).

    Attributes
    ----------
    mode : {"split-sum", "lobe", "off"}
        ``--ibl``: the image graded as ``radiance_mae``: Karis's split sum
        (prefiltered mip chain times the DFG table), the exact lobe
        integrated over the capture at each pixel's own view, or no
        image-based lighting (the technique does not run).
    samples : int
        ``--ibl-samples``: GGX importance samples per prefiltered texel and
        per pixel of the lobe integral and of the exact prefilter.
    lod : {"filament", "linear"}
        ``--ibl-lod``: roughness-to-mip mapping, lod = maxLod r (2 - r) or
        maxLod r in perceptual roughness r = sqrt(alpha).
    irradiance : {"sh9", "convolve"}
        ``--irradiance``: the diffuse part's irradiance, nine spherical
        harmonics or the capture's direct cosine convolution.
    """

    mode: str = field(default="split-sum", metadata=option(
        "--ibl", "Image-based lighting of glossy and diffuse receivers: split-sum, lobe or off.", kind=str, choices=MODES))
    samples: int = field(default=64, metadata=option(
        "--ibl-samples", "GGX importance samples per prefiltered texel and per lobe pixel.", kind=int))
    lod: str = field(default="filament", metadata=option(
        "--ibl-lod", "Roughness-to-mip mapping: filament or linear.", kind=str, choices=LODS))
    irradiance: str = field(default="sh9", metadata=option(
        "--irradiance", "Diffuse irradiance of image-based lighting: sh9 or convolve.", kind=str, choices=IRRADIANCE))

    def __post_init__(self):
        cls = type(self)
        for name, allowed in (("mode", MODES), ("lod", LODS), ("irradiance", IRRADIANCE)):
            if getattr(self, name) not in allowed:
                raise OptionError(flag(cls, name), f"must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        n = self.samples
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SAMPLES:
            raise OptionError(flag(cls, "samples"), f"must be an integer in 1..{MAX_SAMPLES}, got {n!r}")

    def to_dict(self) -> dict:
        return {("ibl" if k == "mode" else f"ibl_{k}" if k in ("samples", "lod") else k): v for k, v in asdict(self).items()}
