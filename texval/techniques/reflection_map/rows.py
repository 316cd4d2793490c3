"""The reflection maps' ``reflect.csv`` row schema, shared by the sweep's writer and the report's reader."""

from __future__ import annotations

from texval.kit.rows import Column, RowSchema

_F, _I = "float", "int"

#: ``reflect.csv``: one row per mirror object, method, cube resolution and probe.
REFLECT = RowSchema("reflect.csv", (
    Column("scene"), Column("object", _I, True), Column("method", required=True), Column("cube_resolution", _I, True),
    Column("probe_x", _F), Column("probe_y", _F), Column("probe_z", _F), Column("probe_offset", _F, True),
    Column("pixels", _I), Column("parallax_error_deg_mean", _F), Column("parallax_error_deg_p95", _F), Column("mae", _F),
    Column("flip_mean", _F), Column("delta_e2000_mean", _F), Column("ssim", _F), Column("self_reflection_pixels", _I),
    Column("self_reflection_mae", _F), Column("other_mae", _F), Column("reference_ms", _F), Column("raster_ms", _F),
    Column("capture_ms", _F), Column("shadow_resolution", _I), Column("shadow_bias", _F), Column("shadow_filter"),
    Column("flip_mode"), Column("ssim_data_range", _F), Column("technique_ms", _F),
))
