"""acne_rate, leak_rate and boundary_error_px have one definition: the sweep's counters and compare's light entry agree.

The sweep scores a whole bias axis from one critical value per pixel (a pixel is lit at bias b when c(x) <= b,
:class:`~texval.techniques.shadow_map.sweep.ThresholdCounter`); ``texval compare`` scores one V image
(:func:`~texval.techniques.shadow_map.entry.light_entry`, through :func:`texval.compare.shadow.shadow_metrics`).
Both count over the sets of :func:`texval.compare.shadow.metric_sets`. The independent expectation is a little
image whose sets and counts are worked out by hand (below), so a drift of either path, or of the shared
definition, fails here.

The image: 10 rows x 12 columns, V* = 1 in columns 0-5 and 0 in columns 6-11, column 11 outside the mask
(receivers are columns 0-10). The boundary pixels are column 5 (10 px: lit, with a shadowed receiver to the
right); a pixel of column k lies |k - 5| px from the boundary. So, with the contract's 2 px:

* acne-eligible (V* = 1, distance > 2): columns 0-2, 30 px;
* band, lit side (V* = 1, distance <= 2): columns 3-5, 30 px; shadowed side: columns 6-7, 20 px;
* leak set (V* = 0 receivers): columns 6-10, 50 px.

Critical values c (lit when c <= b; float32 like the sweep): acne columns rows 0-3 at 0.01 (12 px) and rows 4-9
at 0.03 (18 px); band lit side rows 0-4 at 0.02 (15 px), the rest always lit; band shadowed side rows 0-1 at
0.02 (4 px), the rest never lit; columns 8-10 rows 0-2 at 0.05 (9 px), the rest never lit; the masked column
always lit (it must not count). A bias equal to a critical value lights the pixel (``w - w' <= bias``).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from texval.compare.shadow import error_masks, metric_sets, shadow_metrics
from texval.results import Frame, LightFrame
from texval.techniques.shadow_map.entry import light_entry
from texval.techniques.shadow_map.sweep import ThresholdCounter

H, W = 10, 12

#: bias -> (acne_rate, leak_rate, boundary_error_px), counted by hand from the module docstring's image.
BY_HAND = {
    0.005: (30 / 30, 0 / 50, (0 + 15) / 10),   # every acne pixel shadowed; the 15 band-lit pixels at 0.02 shadowed
    0.02: (18 / 30, 4 / 50, (4 + 0) / 10),     # rows 0-3 of the acne columns lit; the 4 band-dark pixels lit (leak)
    0.04: (0 / 30, 4 / 50, (4 + 0) / 10),
    0.1: (0 / 30, 13 / 50, (4 + 0) / 10),      # the 9 pixels of columns 8-10 at 0.05 lit too
}


def little_image():
    v_ref = np.zeros((H, W), bool)
    v_ref[:, :6] = True
    mask = np.ones((H, W), bool)
    mask[:, 11] = False
    c = np.full((H, W), np.inf, np.float32)
    c[:, 3:6] = -np.inf
    c[:4, 0:3] = 0.01
    c[4:, 0:3] = 0.03
    c[:5, 3:6] = 0.02
    c[:2, 6:8] = 0.02
    c[:3, 8:11] = 0.05
    c[:, 11] = -np.inf
    return v_ref, mask, c


def v_at(c, bias) -> np.ndarray:
    """The V image a render at ``bias`` gives: 1 where c <= bias (float32 compare), else 0."""
    return (c <= np.float32(bias)).astype(np.float32)


def test_the_sets_are_the_hand_counted_ones():
    v_ref, mask, _ = little_image()
    sets = metric_sets(v_ref, mask=mask)
    cols = {name: sorted(set(np.nonzero(s)[1])) for name, s in sets.items()}
    assert cols["acne"] == [0, 1, 2] and sets["acne"].sum() == 30
    assert cols["band_lit"] == [3, 4, 5] and cols["band_dark"] == [6, 7]
    assert cols["leak"] == [6, 7, 8, 9, 10] and sets["leak"].sum() == 50
    assert cols["boundary"] == [5] and sets["boundary"].sum() == 10


@pytest.mark.parametrize("bias", sorted(BY_HAND))
def test_the_sweep_counter_gives_the_hand_counts(bias):
    v_ref, mask, c = little_image()
    got = ThresholdCounter(c, v_ref.astype(np.float32), mask).metrics(bias)
    assert (got["acne_rate"], got["leak_rate"], got["boundary_error_px"]) == pytest.approx(BY_HAND[bias], abs=1e-15)


@pytest.mark.parametrize("bias", sorted(BY_HAND))
def test_the_compare_entry_gives_the_hand_counts(bias):
    v_ref, mask, c = little_image()
    v = v_at(c, bias)
    o = np.zeros((H, W, 3))
    ref = Frame("reference", o, o.astype(np.float32), np.zeros((H, W), np.int32), None,
                (LightFrame(0, "spot", v_ref.astype(np.float32), receivers=mask),), {}, {})
    ras = Frame("test", o, o.astype(np.float32), np.zeros((H, W), np.int32), None,
                (LightFrame(0, "spot", v, pass_ms=None),), {}, {})
    scene = SimpleNamespace(lights=[SimpleNamespace(type="spot")])
    e = light_entry(scene, ref, ras, 0)
    assert (e["acne_rate"], e["leak_rate"], e["boundary_error_px"]) == pytest.approx(BY_HAND[bias], abs=1e-15)
    assert (e["receiver_pixels"], e["boundary_pixels"]) == (110, 10)
    # the overlays' pixels are the rates' numerators
    m = error_masks(v_ref, v, mask=mask)
    assert (m["acne"].sum() / 30, m["leak"].sum() / 50) == pytest.approx(BY_HAND[bias][:2], abs=1e-15)


@pytest.mark.parametrize("seed", range(6))
def test_the_sweep_counter_equals_compare_on_random_images(seed):
    """A second check off the hand-made image: random V*, mask and critical values, every bias of a small axis."""
    rng = np.random.default_rng(seed)
    shape = (24 + seed, 31)
    v_ref = rng.random(shape) < (0.3 + 0.1 * seed)
    mask = rng.random(shape) < 0.9
    c = rng.choice(np.float32([-np.inf, 1e-3, 5e-3, 0.01, 0.02, np.inf]), size=shape)
    counter = ThresholdCounter(c, v_ref, mask)
    for bias in (0.0, 1e-3, 0.004, 0.01, 0.05):
        want = shadow_metrics(v_ref, v_at(c, bias), mask=mask)
        assert counter.metrics(bias) == {k: want[k] for k in ("acne_rate", "leak_rate", "boundary_error_px")}
