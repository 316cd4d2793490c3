"""``texval compare``'s result assembly: every technique's contribution reaches the result."""

from __future__ import annotations

from types import SimpleNamespace

from texval.run.compare import assemble
from texval.techniques.base import Contribution


def _session():
    settings = SimpleNamespace(to_dict=lambda: {"resolution": 512})
    return SimpleNamespace(raster_settings=lambda: settings, scene=SimpleNamespace(name="s"), backend="moderngl")


def test_every_contribution_keeps_its_timings_and_versions():
    a = SimpleNamespace(entry_id="index", result_key="lights")
    b = SimpleNamespace(entry_id="object", result_key="reflectors")
    ca = Contribution(entries={"lights": [{"index": 0}]}, timing_ms={"technique": 3.0, "reference": 7.0},
                      versions={"engine_a": "1"})
    cb = Contribution(entries={"reflectors": [{"object": "m"}]}, timing_ms={"reflection_raster": 5.0},
                      timing_defaults={"reference": 99.0, "raster": 11.0}, versions={"engine_b": "2"})
    result = assemble(_session(), [(a, ca), (b, cb)], empty=[])
    # the first contribution's timings survive the second's; a default fills only an absent key
    assert result["timing_ms"] == {"technique": 3.0, "reference": 7.0, "reflection_raster": 5.0, "raster": 11.0}
    assert result["versions"]["engine_a"] == "1" and result["versions"]["engine_b"] == "2"
    assert result["lights"] == [{"index": 0}] and result["reflectors"] == [{"object": "m"}]
