"""The support matrix computed from the techniques' requirements and the backends' capabilities.

:data:`EXPECTED` is the matrix the hand-written per-technique support tables
gave (yes or no per technique x backend x variant), copied from their
``texval techniques`` output: the computed matrix must keep every row. The
rows changed since are three.js's image-based lighting of a cube capture
(its PMREMGenerator is the prefilter) and Babylon's cube and box
reflections (its ReflectionProbe).
"""

from __future__ import annotations

import pytest

from texval.rasterized.backends import BACKENDS
from texval.rasterized.capabilities import Capabilities, Requirement, check, splitting_kinds
from texval.techniques.registry import TECHNIQUES, technique
from texval.techniques.support import support, support_matrix, supports_any

EXPECTED = {
    ("area_shadow", "babylon", "all"): "no",
    ("area_shadow", "moderngl", "disk"): "yes",
    ("area_shadow", "moderngl", "rect"): "yes",
    ("area_shadow", "moderngl", "sphere"): "no",
    ("area_shadow", "pyrender", "all"): "no",
    ("area_shadow", "threejs", "all"): "no",
    ("ibl", "babylon", "box"): "yes",  # Babylon's local cube (boundingBoxSize) keeps its box through HDRFiltering
    ("ibl", "babylon", "cube"): "yes",  # Babylon's HDRFiltering prefilters its ReflectionProbe's capture
    ("ibl", "babylon", "sphere"): "no",
    ("ibl", "moderngl", "box"): "yes",
    ("ibl", "moderngl", "cube"): "yes",
    ("ibl", "moderngl", "sphere"): "no",
    ("ibl", "pyrender", "all"): "no",
    ("ibl", "threejs", "box"): "no",
    ("ibl", "threejs", "cube"): "yes",  # three's PMREMGenerator prefilters the capture
    ("ibl", "threejs", "sphere"): "no",
    ("light_map", "babylon", "all"): "no",
    ("light_map", "moderngl", "all"): "yes",
    ("light_map", "pyrender", "all"): "no",
    ("light_map", "threejs", "all"): "no",
    ("opacity_map", "babylon", "all"): "no",
    ("opacity_map", "moderngl", "all"): "yes",
    ("opacity_map", "pyrender", "all"): "no",
    ("opacity_map", "threejs", "all"): "no",
    ("reflection_map", "babylon", "box"): "yes",  # the ReflectionProbe's bounding box
    ("reflection_map", "babylon", "cube"): "yes",  # a float, linear-space ReflectionProbe
    ("reflection_map", "babylon", "sphere"): "no",
    ("reflection_map", "moderngl", "box"): "yes",
    ("reflection_map", "moderngl", "cube"): "yes",
    ("reflection_map", "moderngl", "sphere"): "yes",
    ("reflection_map", "pyrender", "all"): "no",
    ("reflection_map", "threejs", "box"): "no",
    ("reflection_map", "threejs", "cube"): "yes",
    ("reflection_map", "threejs", "sphere"): "no",
    ("shadow_map", "babylon", "area"): "no",
    ("shadow_map", "babylon", "directional"): "yes",
    ("shadow_map", "babylon", "point"): "yes",
    ("shadow_map", "babylon", "spot"): "yes",
    ("shadow_map", "moderngl", "area"): "no",
    ("shadow_map", "moderngl", "directional"): "yes",
    ("shadow_map", "moderngl", "point"): "yes",
    ("shadow_map", "moderngl", "spot"): "yes",
    ("shadow_map", "pyrender", "area"): "no",
    ("shadow_map", "pyrender", "directional"): "yes",
    ("shadow_map", "pyrender", "point"): "no",
    ("shadow_map", "pyrender", "spot"): "yes",
    ("shadow_map", "threejs", "area"): "no",
    ("shadow_map", "threejs", "directional"): "yes",
    ("shadow_map", "threejs", "point / basic"): "yes",
    ("shadow_map", "threejs", "point / pcf"): "yes",
    ("shadow_map", "threejs", "point / vsm"): "no",
    ("shadow_map", "threejs", "spot"): "yes",
    ("specular_map", "babylon", "all"): "no",
    ("specular_map", "moderngl", "all"): "yes",
    ("specular_map", "pyrender", "all"): "no",
    ("specular_map", "threejs", "all"): "no",
}


def test_the_computed_matrix_keeps_every_row_of_the_support_tables():
    rows = support_matrix(TECHNIQUES, BACKENDS.values())
    got = {(t, b, v): s.split(":")[0] for t, b, v, s in rows}
    assert got == EXPECTED
    assert all(s == "yes" or len(s) > len("no: ") + 20 for *_, s in rows)  # every "no" says why in a sentence


@pytest.mark.parametrize(("name", "variant", "words"), [
    ("shadow_map", {"light": "point"}, ["pyrender has no point-light shadows"]),
    ("reflection_map", {"method": "sphere"}, ["three.js r187 core has no sphere-map"]),
    ("area_shadow", {"light": "rect", "filter": "pcss"}, ["RectAreaLight casts none"]),
])
def test_reasons_name_the_backends_missing_capability(name, variant, words):
    b = {"shadow_map": "pyrender", "reflection_map": "threejs", "area_shadow": "threejs"}[name]
    s = support(technique(name), BACKENDS[b], **variant)
    assert not s and all(w in s.reason for w in words), s


def test_the_technique_refuses_what_no_backend_could_give_it_after_the_backend_has_spoken():
    """The shadow map's area lights: moderngl has area maps, so the technique's own reason; pyrender lacks them, so
    pyrender's reason first."""
    sm = technique("shadow_map")
    assert "area lights are area_shadow's" in support(sm, BACKENDS["moderngl"], light="area").reason
    assert "pyrender has no area lights" in support(sm, BACKENDS["pyrender"], light="area").reason


def test_a_filter_the_backend_lacks_is_its_reason():
    caps = BACKENDS["moderngl"].capabilities().without("filter", "pcf5", "planted: no 5 x 5 kernel")
    req = technique("shadow_map").requires(light="spot", filter="pcf5")
    assert check(caps, req).reason == "planted: no 5 x 5 kernel"
    assert check(BACKENDS["moderngl"].capabilities(), req)
    assert check(caps, technique("shadow_map").requires(light="spot", filter="pcf3"))


def test_conflicts_split_a_variant_and_any_variant_means_one():
    caps = Capabilities("toy", lights=("point",), maps=("shadow-cube",), filters=("a", "b"),
                        conflicts=((frozenset({("map", "shadow-cube"), ("filter", "b")}), "toy: no b on cubes"),))
    req = Requirement((("light", "point"), ("map", "shadow-cube")))
    assert check(caps, req) and splitting_kinds(caps, req) == ["filter"]
    assert check(caps, req.plus(("filter", "a"))) and check(caps, req.plus(("filter", "b"))).reason == "toy: no b on cubes"
    assert check(caps, Requirement((("light", "spot"),))).reason == "toy has no spot light"
    assert not supports_any(technique("reflection_map"), BACKENDS["pyrender"])
    assert supports_any(technique("reflection_map"), BACKENDS["threejs"])


def test_capabilities_take_only_the_layers_words():
    with pytest.raises(ValueError, match="'cubemap' is not a map word"):
        Capabilities("toy", maps=("cubemap",))
    with pytest.raises(ValueError, match="kind one of"):
        Requirement((("shadow_map", "spot"),))
