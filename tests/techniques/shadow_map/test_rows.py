"""The shadow maps' sweep.csv schema: the contract's column order, and rows that round-trip through writer and reader."""

from __future__ import annotations

import pytest

from texval.errors import TexvalError
from texval.techniques.shadow_map.rows import SWEEP

#: The results contract's sweep.csv columns, in its order (texval sweep, "It writes").
CONTRACT_ORDER = ("scene, backend, light, light_type, resolution, bias, slope_bias, normal_offset, filter, acne_rate, "
                  "leak_rate, boundary_error_px, texel_world, raster_ms").split(", ")


def test_sweep_csv_starts_with_the_contract_columns_in_order():
    assert SWEEP.names[: len(CONTRACT_ORDER)] == CONTRACT_ORDER
    assert len(set(SWEEP.names)) == len(SWEEP.names)


def test_sweep_rows_round_trip_through_the_schema(tmp_path):
    a = {"scene": '<b>&"\', x', "backend": "moderngl", "light": 2, "light_type": "spot", "resolution": 512,
         "bias": 0.1 + 0.2, "slope_bias": 1e-300, "normal_offset": 0.0, "filter": "pcf3", "acne_rate": 1 / 3,
         "leak_rate": 0.0, "boundary_error_px": None, "texel_world": 3.5e-3, "raster_ms": 12.25, "cascades": 4.0,
         "split": "practical:0.5"}
    b = {"scene": "s", "backend": "pyrender", "light": 0, "light_type": "point", "resolution": 256, "bias": "fixed",
         "acne_rate": 0.5, "leak_rate": 0.25, "threejs_bias": "0.001"}
    path = SWEEP.write(tmp_path / "sweep.csv", [a, b], extra=["threejs_bias"])
    assert path.read_text().splitlines()[0] == ",".join(SWEEP.names + ["threejs_bias"])
    ra, rb = SWEEP.read(path)
    for k, v in a.items():
        assert ra[k] == v and type(ra[k]) is type(v), k  # floats exact (repr), ints int, text as written
    assert rb["bias"] == "fixed" and rb["light"] == 0 and rb["resolution"] == 256
    assert rb["slope_bias"] is None and rb["depth_format"] is None  # empty cells
    assert rb["threejs_bias"] == "0.001"  # a column outside the schema stays text


def test_sweep_reader_names_the_line_of_a_bad_integer(tmp_path):
    row = {"scene": "s", "backend": "m", "light": 0, "resolution": 256, "bias": 0.1, "acne_rate": 0, "leak_rate": 0}
    path = SWEEP.write(tmp_path / "sweep.csv", [row, {**row, "resolution": 2.5}])
    with pytest.raises(TexvalError, match=r"line 3: resolution '2.5' must be an integer"):
        SWEEP.read(path)
    path.write_text("scene,light\ns,0\n")
    with pytest.raises(TexvalError, match="missing column"):
        SWEEP.read(path)
