"""Metrics used inside their range: HDR radiance is scored with HDR-FLIP and an SSIM range from the reference
(map scenes and reflections alike), and the opacity overlay marks exactly the pixels ``acne_rate`` counts."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import tolerances as tol
from texval.compare.images import flip_at, flip_exposure_range, flip_map, flip_mean, image_metrics, ssim, ssim_data_range


def _ramp(h=64, w=64, lo=0.05, hi=0.5):
    """A smooth colour ramp (linear radiance), no value above ``hi``."""
    x = np.linspace(0.0, 1.0, w)[None, :, None]
    y = np.linspace(0.0, 1.0, h)[:, None, None]
    base = lo + (hi - lo) * (0.6 * x + 0.4 * y)
    return np.concatenate([base, base * 0.8, base * 0.6], axis=-1).astype(np.float64)


def test_hdr_pair_scored_the_same_at_any_scale():
    """Scaling both images by 10 leaves HDR-FLIP's verdict unchanged; LDR clipping would change it."""
    ref = _ramp()
    test = ref * 1.1  # 10 % too bright everywhere
    m1, m10 = image_metrics(ref, test), image_metrics(10 * ref, 10 * test)
    assert m1["flip_mode"] == m10["flip_mode"] == "HDR"
    assert m1["flip_mean"] > 0.01  # a 10 % error is visible
    hdr_change = abs(m10["flip_mean"] - m1["flip_mean"])
    assert hdr_change <= tol.FLIP_HDR_SCALE_REL * m1["flip_mean"], (m1["flip_mean"], m10["flip_mean"])
    ldr1 = flip_mean(ref, test, dynamic_range="LDR")
    ldr10 = flip_mean(10 * ref, 10 * test, dynamic_range="LDR")
    assert abs(ldr10 - ldr1) > 0.3 * ldr1  # clipped at 1, most of the 10x pair looks identical
    assert hdr_change < abs(ldr10 - ldr1)
    # the exposure range FLIP used comes from the reference: 10x brighter is log2(10) stops less exposure
    assert m10["flip_exposure"]["start"] == pytest.approx(m1["flip_exposure"]["start"] - np.log2(10), abs=1e-3)


def test_highlight_difference_above_one_is_seen():
    """A highlight of 4 against 2 (both above 1): LDR-FLIP on clipped values sees nothing, HDR-FLIP sees it."""
    ref = _ramp()
    yy, xx = np.mgrid[:64, :64]
    spot = (yy - 32) ** 2 + (xx - 32) ** 2 <= 36
    ref[spot] = 4.0
    test = ref.copy()
    test[spot] = 2.0
    assert flip_mean(ref, test, mask=spot, dynamic_range="LDR") == pytest.approx(0.0, abs=1e-6)
    assert image_metrics(ref, test, mask=spot)["flip_mean"] > 0.05


def test_ssim_data_range_follows_the_reference():
    ref = _ramp(lo=0.2, hi=3.0)
    test = ref + np.random.default_rng(3).normal(0.0, 0.05, ref.shape)
    mask = np.zeros(ref.shape[:2], bool)
    mask[8:56, 8:40] = True
    m = image_metrics(ref, test, mask=mask)
    expected = ref[mask].max() - ref[mask].min()  # peak to peak of the reference over the scored pixels
    assert m["ssim_data_range"] == pytest.approx(expected, rel=1e-12)
    assert m["ssim_data_range"] > 1.0
    assert m["ssim"] == pytest.approx(ssim(ref, test, mask=mask, data_range=expected), abs=1e-12)
    # SSIM with the reference's range is scale-free; a fixed range of 1 is not
    m10 = image_metrics(10 * ref, 10 * test, mask=mask)
    assert m10["ssim_data_range"] == pytest.approx(10 * expected)
    assert m10["ssim"] == pytest.approx(m["ssim"], abs=1e-9)
    assert abs(ssim(10 * ref, 10 * test, mask=mask, data_range=1.0) - ssim(ref, test, mask=mask, data_range=1.0)) > 0.01
    # a constant reference has no range: its peak is used; an all-zero one falls back to 1
    assert ssim_data_range(np.full((8, 8, 3), 2.5)) == 2.5
    assert ssim_data_range(np.zeros((8, 8, 3))) == 1.0


def test_reflection_and_map_entries_use_the_same_image_metrics():
    """A reflector entry and a textured-technique entry of the same image pair report the same scores and modes."""
    from texval.techniques.radiance import image_entry
    from texval.techniques.reflection_map.evaluate import reflector_entry

    rng = np.random.default_rng(5)
    ref = _ramp(lo=0.1, hi=2.5)
    ras = np.clip(ref * (1 + rng.normal(0, 0.05, ref.shape)), 0, None)
    mask = np.zeros(ref.shape[:2], bool)
    mask[10:50, 12:52] = True
    mref = SimpleNamespace(image=ref, mirror_mask=mask, hit=np.ones(ref.shape), self_hit=np.zeros(mask.shape, bool),
                           timing_ms={"render": 1.0})
    mras = SimpleNamespace(image=ras, mirror_mask=mask, lookup_dir=np.ones(ref.shape), capture=np.zeros(3),
                           meta={"settings": {"method": "cube"}}, timing_ms={"frame": 1.0})
    r = reflector_entry(None, 0, mref, mras)
    rad = SimpleNamespace(mean=ref, var_of_mean=np.full(ref.shape, 1e-4), spp=64, passes=32, integrator="direct", note="")
    t = image_entry("specular_map", [0], rad, ras, mask)
    for k in ("mae", "flip_mean", "delta_e2000_mean", "ssim", "flip_mode", "ssim_data_range"):
        assert r[k] == pytest.approx(t[k]) if isinstance(t[k], float) else r[k] == t[k], k
    assert r["flip_mode"] == "HDR" and r["ssim_data_range"] == pytest.approx(ref[mask].max() - ref[mask].min())


def test_opacity_overlay_marks_exactly_the_acne_rate_pixels(tmp_path):
    """The red pixels of opacity_shadow_alpha_on_L0.png, over the eligible receivers, are the reported acne_rate.

    Synthetic: receivers behind the cut-outs fill rows and columns 5..34; the reference is lit left of column 20,
    so the boundary pixels are column 19 and the eligible (lit, more than 2 px from it) are columns 5..16:
    30 x 12 = 360 pixels. Three false shadows lie there, three more inside the 2 px band (not acne), one
    outside the receivers, and one leak.
    """
    from PIL import Image

    from texval.compare.shadow import shadow_metrics
    from texval.techniques.opacity_map import write_opacity_images

    h = w = 40
    behind = np.zeros((h, w), bool)
    behind[5:35, 5:35] = True
    vref = np.ones((h, w), np.float32)
    vref[5:35, 20:35] = 0.0
    v = vref.copy()
    far, band = [(10, 8), (12, 10), (20, 15)], [(10, 18), (15, 19), (25, 17)]
    for rc in far + band + [(2, 2)]:
        v[rc] = 0.0
    v[10, 25] = 1.0  # a leak
    eligible = 30 * 12
    rate = shadow_metrics(vref > 0.5, v, mask=behind)["acne_rate"]
    assert rate == pytest.approx(len(far) / eligible)

    radiance = np.full((h, w, 3), 0.3, np.float32)
    reference = SimpleNamespace(mean=radiance, var_of_mean=np.full((h, w, 3), 1e-4, np.float32), spp=64, passes=32,
                                integrator="direct")
    images = {
        "raster": radiance, "counterpart": radiance,
        "visibility": {0: v}, "counterpart_visibility": {0: vref}, "reference_visibility": {0: vref},
        "behind": {0: behind}, "footprint": behind, "ref_ids": np.zeros((h, w), int), "ras_ids": np.zeros((h, w), int),
    }
    write_opacity_images(tmp_path, {"versions": {}, "settings": {"shadow_alpha": True}}, images, reference)
    png = np.asarray(Image.open(tmp_path / "opacity_shadow_alpha_on_L0.png").convert("RGB"))
    red = np.all(png == (255, 0, 0), axis=-1)
    assert sorted(map(tuple, np.argwhere(red))) == sorted(far)
    assert red.sum() / eligible == pytest.approx(rate)
    blue = (png[..., 0] == 0) & (png[..., 2] == 255)
    assert sorted(map(tuple, np.argwhere(blue))) == [(10, 25)]


def _hdr_pair(seed, h=300, w=340):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    base = (0.5 + 4.0 * np.exp(-((xx - w / 3) ** 2 + (yy - h / 2) ** 2) / 4000.0))[..., None] * np.array([1.0, 0.8, 0.6])
    ref = base * (xx > 0.4 * w + 0.2 * yy)[..., None] + 0.05 * rng.random((h, w, 3))
    tst = ref * (1.0 + 0.3 * (rng.random((h, w, 1)) - 0.5))
    return ref, tst


def test_flip_exposure_range_is_the_one_flip_chooses():
    import flip_evaluator

    for seed in range(3):
        ref, tst = _hdr_pair(seed)
        _, _, used = flip_evaluator.evaluate(ref.astype(np.float32), tst.astype(np.float32), "HDR", inputsRGB=False,
                                             applyMagma=False)
        start, stop = flip_exposure_range(ref)
        assert start == pytest.approx(used["startExposure"], abs=1e-5)
        assert stop == pytest.approx(used["stopExposure"], abs=1e-5)


@pytest.mark.parametrize("mode", ["HDR", "LDR"])
@pytest.mark.parametrize("where", ["band", "corner", "scattered"])
def test_flip_at_equals_the_whole_image_map(mode, where):
    """The cropped FLIP (a box or tiles with context) gives the whole image's values at the pixels asked for."""
    ref, tst = _hdr_pair(7)
    if mode == "LDR":
        ref, tst = np.clip(ref / 5.0, 0, 1), np.clip(tst / 5.0, 0, 1)
    h, w = ref.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    m = {"band": np.abs(xx - (0.4 * w + 0.2 * yy)) < 2.5,       # a thin diagonal: tiles
         "corner": (yy < 20) & (xx > w - 30),                    # touches the image border: one box
         "scattered": (yy % 97 == 3) & (xx % 89 == 5)}[where]
    full = flip_map(ref, tst, dynamic_range=mode)[m]
    got = flip_at(ref, tst, m, dynamic_range=mode)
    assert got.shape == full.shape
    np.testing.assert_allclose(got, full, rtol=0, atol=tol.FLIP_CROP_ABS)
