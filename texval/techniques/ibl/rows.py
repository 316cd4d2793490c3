"""Image-based lighting's sweep CSVs, ``ibl.csv`` and ``ibl_nv.csv``: row schemas shared by the sweep's writer and its report's reader."""

from __future__ import annotations

from texval.kit.rows import Column, RowSchema

_F, _I = "float", "int"

#: The columns that name a unit's setting (in both files).
SETTING_COLUMNS = (
    Column("scene"), Column("backend", required=True), Column("object", _I, True), Column("material"), Column("roughness", _F),
    Column("method", required=True), Column("cube_resolution", _I, True), Column("probe_x", _F), Column("probe_y", _F),
    Column("probe_z", _F), Column("probe_offset", _F), Column("ibl_samples", _I, True), Column("ibl_lod", required=True),
    Column("irradiance", required=True), Column("ibl_filtered", required=True),
)
#: The error parts (the ``ibl`` entry's names, :data:`texval.techniques.ibl.metrics.PARTS`).
PART_COLUMNS = tuple(Column(p, _F) for p in ("radiance_mae", "split_sum_error", "capture_error", "lod_error", "irradiance_error"))

#: ``ibl.csv``: one row per receiver and setting (the receiver's ``ibl`` entry, flat), with the timings of its parts;
#: the last four columns are the peers' (three.js's :func:`texval.techniques.ibl.metrics.three_entry`, Babylon's
#: :func:`texval.techniques.ibl.metrics.babylon_entry`), empty for moderngl.
IBL = RowSchema("ibl.csv", (
    *SETTING_COLUMNS, Column("status", required=True), Column("reason"), Column("receiver_pixels", _I),
    Column("reference_spp", _I), Column("reference_noise", _F), Column("significant_share", _F), *PART_COLUMNS,
    Column("capture_ms", _F), Column("prefilter_ms", _F), Column("lookup_ms", _F), Column("sh9_ms", _F),
    Column("convolve_ms", _F), Column("lobe_ms", _F), Column("main_pass_ms", _F), Column("technique_ms", _F),
    Column("texval_split_sum_mae", _F), Column("multiscatter_mae", _F), Column("radiance_mae_without_multiscatter", _F),
    Column("multiscatter_explained", _F),
))

#: ``ibl_nv.csv``: one row per receiver, setting and N.V bin (the entry's ``by_nv`` table).
IBL_NV = RowSchema("ibl_nv.csv", (*SETTING_COLUMNS, Column("nv_min", _F, True), Column("nv_max", _F, True),
                                  Column("pixels", _I, True), *PART_COLUMNS))
