"""Comparison of rasterized results with the reference: the metrics of the results contract."""

from texval.compare.shadow import (
    BOUNDARY_MARGIN_PX,
    LIT_THRESHOLD,
    acne_rate,
    boundary_distance,
    boundary_error_px,
    boundary_pixels,
    error_masks,
    leak_rate,
    shadow_metrics,
)

__all__ = [
    "BOUNDARY_MARGIN_PX",
    "LIT_THRESHOLD",
    "acne_rate",
    "boundary_distance",
    "boundary_error_px",
    "boundary_pixels",
    "error_masks",
    "leak_rate",
    "shadow_metrics",
]
