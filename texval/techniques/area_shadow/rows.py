"""The area lights' ``area.csv`` row schema, shared by the sweep's writer and the report's reader."""

from __future__ import annotations

from texval.kit.rows import Column, RowSchema

_F, _I = "float", "int"

#: ``area.csv``: one row per area light and method (filter, its sample counts, resolution, bias).
AREA = RowSchema("area.csv", (
    Column("scene"), Column("backend", required=True), Column("light", _I, True), Column("light_type"),
    Column("resolution", _I, True), Column("bias", _F), Column("filter", required=True), Column("light_samples", _I),
    Column("pcss_blocker_taps", _I), Column("pcss_filter_taps", _I), Column("visibility_mae", _F),
    Column("visibility_bias", _F), Column("penumbra_pixels", _I), Column("penumbra_mae", _F),
    Column("penumbra_width_error_px", _F), Column("penumbra_width_signed_error_px", _F), Column("significant_share", _F),
    Column("acne_rate", _F), Column("leak_rate", _F), Column("reference_samples", _I), Column("reference_noise", _F),
    Column("technique_ms", _F), Column("raster_ms", _F),
))
