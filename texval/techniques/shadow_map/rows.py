"""The shadow maps' ``sweep.csv`` row schema, shared by the sweep's writer and the report's reader.

Columns in the file's order: the results contract's (``scene`` to
``raster_ms``), then the ones added to it (depth format, aliasing, receivers,
the prediction, the technique's own time), then the technique's further axes
and fractional grades; the backends' own settings (``threejs_bias``, ...,
:func:`texval.techniques.shadow_map.sweep.backend_columns`) follow as text.
"""

from __future__ import annotations

from texval.kit.rows import Column, RowSchema

_F, _I, _S = "float", "int", "str"

#: The results contract's columns of ``sweep.csv``.
CONTRACT = (
    Column("scene"), Column("backend", _S, True), Column("light", _I, True), Column("light_type"),
    Column("resolution", _I, True), Column("bias", "number_or_word", True), Column("slope_bias", _F),
    Column("normal_offset", _F), Column("filter"), Column("acne_rate", _F, True), Column("leak_rate", _F, True),
    Column("boundary_error_px", _F), Column("texel_world", _F), Column("raster_ms", _F),
)
#: Columns added to the contract's (the contract lets options and columns be added).
EXTRA = (Column("depth_format"), Column("aliasing_m_p95", _F), Column("receiver_pixels", _F),
         Column("predicted_acne_rate", _F), Column("technique_ms", _F))
#: The technique's further settings (sweep axes, named as their ``settings`` keys) and fractional grades (the light
#: entry's keys), after the columns above so that a reader of those sees them unchanged.
TECHNIQUE = (
    Column("bias_mode"), Column("cascades", _F), Column("split"), Column("cascade_fit"), Column("cascade_blend", _F),
    Column("cascade_bias"), Column("filter_radius", _F), Column("light_bleeding_reduction", _F), Column("acne_mean", _F),
    Column("light_bleeding_mean", _F), Column("light_bleeding_rate", _F), Column("edge_mae", _F),
    Column("light_bleeding_mean_casters_1", _F), Column("light_bleeding_rate_casters_1", _F),
    Column("light_bleeding_mean_casters_2plus", _F), Column("light_bleeding_rate_casters_2plus", _F),
)

#: ``sweep.csv``: one row per light and setting.
SWEEP = RowSchema("sweep.csv", CONTRACT + EXTRA + TECHNIQUE)
