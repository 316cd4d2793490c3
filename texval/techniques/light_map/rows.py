"""The light maps' ``lightmap.csv`` row schema, shared by the sweep's writer and the report's reader."""

from __future__ import annotations

from texval.kit.rows import Column, RowSchema

_F, _I = "float", "int"

#: ``lightmap.csv``: one row per light-map resolution and filter.
LIGHTMAP = RowSchema("lightmap.csv", (
    Column("scene"), Column("objects"), Column("lightmap_resolution", _F, True), Column("lightmap_filter", required=True),
    Column("texel_world", _F), Column("texels"), Column("pixels", _I), Column("mae", _F), Column("edge_mae", _F),
    Column("edge_pixels", _I), Column("flip_mean", _F), Column("delta_e2000_mean", _F), Column("ssim", _F),
    Column("significant_share", _F), Column("reference_spp", _I), Column("reference_noise", _F), Column("integrator"),
    Column("bake_ms", _F), Column("raster_ms", _F), Column("frame_ms", _F), Column("bake_frame_ratio", _F),
    Column("flip_mode"), Column("ssim_data_range", _F), Column("technique_ms", _F),
))
