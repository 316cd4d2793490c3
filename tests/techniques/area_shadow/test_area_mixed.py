"""A scene with an area light and a delta light: ``--out`` works, the shaded images show the delta
lights only (and say so), and the result's ``lights`` come in light-index order."""

from __future__ import annotations

import json

import numpy as np
import pytest

from texval.scenes import load_scene

#: area_soft at 64 x 64 with a spot light added after its rectangle: the area light is light 0, the spot light 1, so
#: registry order (delta lights' technique first) and light-index order differ.
SPOT = """
[[lights]]
type = "spot"
position = [2.0, 4.0, 1.5]
look_at = [0.5, 0.0, -0.5]
cutoff = 40.0
intensity = [20.0, 20.0, 20.0]
"""


def _library_text(name):
    from importlib import resources

    return resources.files("texval.scenes").joinpath("library", f"{name}.toml").read_text()


def _small_area_soft(name):
    return _library_text("area_soft").replace("resolution = [512, 512]", "resolution = [64, 64]") \
        .replace('name = "area_soft"', f'name = "{name}"')


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    d = tmp_path_factory.mktemp("mixed")
    text = _small_area_soft("area_mixed")
    mixed = text.replace("[materials.floor]", SPOT + "\n[materials.floor]", 1)
    # the same scene with the rectangle's block removed: the spot light alone (light 0 there)
    start = text.index("[[lights]]")
    spot_only = text[:start] + SPOT + "\n" + text[text.index("[materials.floor]"):]
    (d / "mixed.toml").write_text(mixed)
    (d / "spot.toml").write_text(spot_only)
    (d / "area.toml").write_text(text)
    return {k: load_scene(str(d / f"{k}.toml")) for k in ("mixed", "spot", "area")}


def _configs():
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    return {ShadowMapConfig: ShadowMapConfig(resolution=256), AreaShadowConfig: AreaShadowConfig(reference_samples=32)}


def test_mixed_scene_writes_outputs_in_light_order(scenes, tmp_path):
    """compare --out on rect + spot: no error; lights [0 rect, 1 spot], each equal to its scene alone; the reference's
    shaded image is exactly the spot-only scene's, labelled; result.json equals the returned result."""
    from texval.kit.images import read_input_image
    from texval.reference.render import render_direct
    from texval.run.compare import compare

    sc = scenes["mixed"]
    out = tmp_path / "o"
    r = compare(sc, configs=_configs(), out=out)
    assert [(e["index"], e["type"], e["status"]) for e in r["lights"]] == [(0, "rect", "ok"), (1, "spot", "ok")]
    assert json.loads((out / "result.json").read_text())["lights"] == json.loads(json.dumps(r["lights"]))
    # without --out the order is the same
    r2 = compare(sc, configs=_configs())
    assert [e["index"] for e in r2["lights"]] == [0, 1]
    # each entry is what its light alone gives (the mix changes nothing but the order)
    (ea,) = compare(scenes["area"], configs=_configs())["lights"]
    (es,) = compare(scenes["spot"], configs=_configs())["lights"]
    for k in ("visibility_mae", "penumbra_width_error_px", "receiver_pixels", "significant_share"):
        assert r["lights"][0][k] == ea[k], k
    for k in ("acne_rate", "leak_rate", "boundary_error_px", "receiver_pixels"):
        assert r["lights"][1][k] == es[k], k
    # the shaded reference: the spot light's exact direct light only (the rect light is not drawn and blocks nothing)
    wh = (sc.camera.width, sc.camera.height)
    ref_img = read_input_image(out / "reference_shaded.exr", "reference_shaded.exr", size=wh, kind="rgb")
    np.testing.assert_array_equal(ref_img, render_direct(scenes["spot"]))
    assert float(ref_img.max()) > 0
    ras_img = read_input_image(out / "raster_shaded.exr", "raster_shaded.exr", size=wh, kind="rgb")
    assert float(ras_img.max()) > 0
    html = (out / "report.html").read_text()
    assert "shaded (lights 1 only; area lights: their own section)" in html
    assert "Area-light shadows" in html
    for f in ("area_reference_L0.exr", "overlay_L0.png", "overlay_L1.png", "reference_visibility_L1.exr"):
        assert (out / f).is_file(), f
    assert not (out / "reference_visibility_L0.exr").exists()  # the area light's V* is area_reference_L0.exr


def test_render_direct_still_refuses_area_lights(scenes):
    """The shaded reference of a whole scene with an area light stays a clear error (only render_reference drops them)."""
    from texval.errors import TexvalError
    from texval.reference.render import delta_light_scene, render_direct

    with pytest.raises(TexvalError, match=r"light 0 \(rect\).*delta lights only"):
        render_direct(scenes["mixed"])
    d = delta_light_scene(scenes["mixed"])
    assert [lt.type for lt in d.lights] == ["spot"] and delta_light_scene(scenes["spot"]) is scenes["spot"]
