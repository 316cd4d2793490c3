"""The settings of image-based lighting: a frozen config whose fields declare their options."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from texval.errors import OptionError
from texval.kit.options import flag, option

MODES = ("split-sum", "lobe", "off")
LODS = ("filament", "linear")
IRRADIANCE = ("sh9", "convolve")
FILTERED = ("off", "on")
#: The bias of the filtered-importance-sampling lod, 0.5 log2(Omega_s / Omega_p) + FIS_LOD_BIAS (echoed in the
#: settings as ``ibl_fis_lod_bias``). Colbert & Křivánek (GPU Gems 3, ch. 20) and Filament add 1; on the capture of
#: ``glossy_room`` (128 texels, 4 to 64 samples, alpha 0.02 to 0.6) a bias of 1 over-blurs (its error against a
#: 1024-sample prefilter is above plain importance sampling's at alpha <= 0.1), and 0 halves plain sampling's error
#: (the trilinear lookup's bilinear footprint already overlaps the neighbouring samples').
FIS_LOD_BIAS = 0.0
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
    filtered : {"off", "on"}
        ``--ibl-filtered``: filtered importance sampling (Křivánek & Colbert
        2008) in the prefiltering (the mip chain and the exact prefilter of
        ``lod_error``): each sample reads the source cube's box-filtered mip
        whose texel covers the sample's share of the lobe's solid angle,
        instead of the full-resolution source
        (:func:`texval.techniques.ibl.cube.prefilter_dirs`). The lobe
        integral (``--ibl lobe``, the capture's own limit) never filters.
    """

    mode: str = field(default="split-sum", metadata=option(
        "--ibl", "Image-based lighting of glossy and diffuse receivers: split-sum, lobe or off.", kind=str, choices=MODES))
    samples: int = field(default=64, metadata=option(
        "--ibl-samples", "GGX importance samples per prefiltered texel and per lobe pixel.", kind=int,
        sweep="axis", sweep_default="64", sweep_help="GGX importance-sample axis of image-based lighting (e.g. 16,64,256)."))
    lod: str = field(default="filament", metadata=option(
        "--ibl-lod", "Roughness-to-mip mapping: filament or linear.", kind=str, choices=LODS,
        sweep="axis", sweep_default="filament", sweep_help="Roughness-to-mip mapping axis: filament,linear."))
    irradiance: str = field(default="sh9", metadata=option(
        "--irradiance", "Diffuse irradiance of image-based lighting: sh9 or convolve.", kind=str, choices=IRRADIANCE,
        sweep="axis", sweep_default="sh9", sweep_help="Diffuse irradiance axis: sh9,convolve."))
    filtered: str = field(default="off", metadata=option(
        "--ibl-filtered", "Filtered importance sampling in the prefiltering (Krivanek & Colbert 2008): on or off.", kind=str,
        choices=FILTERED, sweep="axis", sweep_default="off", sweep_help="Filtered importance sampling axis: off,on."))

    def __post_init__(self):
        cls = type(self)
        for name, allowed in (("mode", MODES), ("lod", LODS), ("irradiance", IRRADIANCE), ("filtered", FILTERED)):
            if getattr(self, name) not in allowed:
                raise OptionError(flag(cls, name), f"must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        n = self.samples
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SAMPLES:
            raise OptionError(flag(cls, "samples"), f"must be an integer in 1..{MAX_SAMPLES}, got {n!r}")

    def to_dict(self) -> dict:
        d = {("ibl" if k == "mode" else f"ibl_{k}" if k in ("samples", "lod", "filtered") else k): v for k, v in asdict(self).items()}
        return {**d, "ibl_fis_lod_bias": FIS_LOD_BIAS}
