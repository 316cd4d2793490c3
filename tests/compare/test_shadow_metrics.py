"""Shadow metrics of the results contract, on analytic images with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from texval.compare import (
    acne_rate,
    boundary_distance,
    boundary_error_px,
    boundary_pixels,
    error_masks,
    leak_rate,
    shadow_metrics,
)

N = 200
EDGE = 100  # V* = 1 in columns < EDGE, 0 from EDGE on


def half_plane(edge: int = EDGE, n: int = N) -> np.ndarray:
    """Lit on the left of a vertical edge: columns < edge are lit."""
    ref = np.zeros((n, n), dtype=bool)
    ref[:, :edge] = True
    return ref


def full_mask(n: int = N) -> np.ndarray:
    return np.ones((n, n), dtype=bool)


def diagonal(offset: int = 0, n: int = N) -> np.ndarray:
    """Lit where column - row < offset: a 45 degree staircase edge."""
    rows, cols = np.indices((n, n))
    return (cols - rows) < offset


def all_metrics(v_ref, v, mask):
    return shadow_metrics(v_ref, v, mask=mask)


# ---------------------------------------------------------------------------
# boundary and distance


def test_boundary_of_vertical_edge_is_lit_column():
    b = boundary_pixels(half_plane(), mask=full_mask())
    expected = np.zeros((N, N), dtype=bool)
    expected[:, EDGE - 1] = True
    np.testing.assert_array_equal(b, expected)


def test_boundary_accepts_zero_one_numbers():
    ref = half_plane()
    b_bool = boundary_pixels(ref, mask=full_mask())
    b_int = boundary_pixels(ref.astype(np.uint8), mask=full_mask().astype(np.int64))
    b_float = boundary_pixels(ref.astype(np.float32), mask=full_mask().astype(float))
    np.testing.assert_array_equal(b_bool, b_int)
    np.testing.assert_array_equal(b_bool, b_float)


def test_boundary_needs_receiver_neighbour():
    # A dark pixel outside the mask does not make its lit neighbours boundary.
    ref = np.ones((5, 5), dtype=bool)
    ref[2, 2] = False
    mask = np.ones((5, 5), dtype=bool)
    mask[2, 2] = False
    assert not boundary_pixels(ref, mask=mask).any()
    # ... but as a receiver it makes its four neighbours boundary (not diagonals).
    b = boundary_pixels(ref, mask=np.ones((5, 5), dtype=bool))
    assert sorted(zip(*np.nonzero(b))) == [(1, 2), (2, 1), (2, 3), (3, 2)]


def test_boundary_pixel_must_itself_be_receiver():
    ref = half_plane()
    mask = full_mask()
    mask[:, EDGE - 1] = False  # the lit column next to the edge is no receiver
    b = boundary_pixels(ref, mask=mask)
    assert not b.any()


def test_distance_of_vertical_edge():
    d = boundary_distance(half_plane(), mask=full_mask())
    cols = np.arange(N)
    expected = np.broadcast_to(np.abs(cols - (EDGE - 1)).astype(float), (N, N))
    np.testing.assert_array_equal(d, expected)


def test_distance_is_euclidean():
    ref = np.ones((9, 9), dtype=bool)
    ref[4, 5] = False  # boundary pixels (3,5), (5,5), (4,4), (4,6)
    d = boundary_distance(ref, mask=np.ones((9, 9), dtype=bool))
    assert d[4, 4] == 0.0
    assert d[4, 5] == 1.0  # the dark pixel itself
    assert d[2, 5] == 1.0
    assert d[3, 4] == 1.0
    assert d[2, 3] == pytest.approx(np.sqrt(5.0))  # to (3, 5) or (4, 4)
    assert d[0, 0] == pytest.approx(np.sqrt(32.0))  # to (4, 4)
    assert d[8, 8] == pytest.approx(np.sqrt(18.0))  # to (5, 5)


def test_distance_without_boundary_is_inf():
    for ref in (np.ones((6, 7), bool), np.zeros((6, 7), bool)):
        d = boundary_distance(ref, mask=np.ones((6, 7), bool))
        assert d.shape == (6, 7)
        assert np.all(np.isposinf(d))


# ---------------------------------------------------------------------------
# boundary_error_px: displaced edges


@pytest.mark.parametrize("k", [0, 1, 2])
def test_vertical_edge_displaced_into_shadow(k):
    # Test lights k extra columns on the shadowed side.
    v = half_plane(EDGE + k).astype(float)
    m = all_metrics(half_plane(), v, full_mask())
    assert m["boundary_error_px"] == k
    assert m["boundary_pixels"] == N
    assert m["acne_rate"] == 0.0
    assert m["leak_rate"] == k / (N - EDGE)


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_vertical_edge_displaced_into_light(k):
    # Test shadows k extra columns on the lit side; the band reaches 3 columns
    # there (the boundary column plus 2), so k <= 3 is measured exactly.
    v = half_plane(EDGE - k).astype(float)
    m = all_metrics(half_plane(), v, full_mask())
    assert m["boundary_error_px"] == k
    assert m["acne_rate"] == 0.0
    assert m["leak_rate"] == 0.0


@pytest.mark.parametrize("k", [3, 5, 20])
def test_displacement_into_shadow_saturates_at_2(k):
    v = half_plane(EDGE + k).astype(float)
    m = all_metrics(half_plane(), v, full_mask())
    assert m["boundary_error_px"] == 2.0
    # the rest is seen as leaking
    assert m["leak_rate"] == k / (N - EDGE)


@pytest.mark.parametrize("k", [4, 6, 20])
def test_displacement_into_light_saturates_at_3(k):
    v = half_plane(EDGE - k).astype(float)
    m = all_metrics(half_plane(), v, full_mask())
    assert m["boundary_error_px"] == 3.0
    # lit columns more than 2 px from the boundary column (EDGE-1): 0 .. EDGE-4
    eligible_cols = EDGE - 3
    wrong_cols = k - 3  # columns EDGE-k .. EDGE-4
    assert m["acne_rate"] == pytest.approx(wrong_cols / eligible_cols, rel=0, abs=1e-15)


@pytest.mark.parametrize("k", [1, 2])
def test_horizontal_edge_and_other_side(k):
    # Same edge, rotated: lit below row EDGE, so boundary is row EDGE.
    ref = half_plane().T[::-1, :].copy()
    v = half_plane(EDGE + k).T[::-1, :].astype(float)
    assert boundary_error_px(ref, v, mask=full_mask()) == k


DIAG_ROWS = slice(20, 180)


def diag_mask() -> np.ndarray:
    m = np.zeros((N, N), dtype=bool)
    m[DIAG_ROWS, :] = True
    return m


def test_diagonal_boundary_count():
    b = boundary_pixels(diagonal(), mask=diag_mask())
    rows, cols = np.nonzero(b)
    assert b.sum() == 160
    assert np.all(cols - rows == -1)


@pytest.mark.parametrize("k, expected", [(0, 0), (1, 1), (2, 2), (3, 2), (6, 2)])
def test_diagonal_edge_displaced_into_shadow(k, expected):
    # 45 degree staircase: the shadowed diagonals at distance 1 and sqrt 2 are
    # in the band, the next one (sqrt 5) is not.
    v = diagonal(k).astype(float)
    assert boundary_error_px(diagonal(), v, mask=diag_mask()) == expected


@pytest.mark.parametrize("k, expected", [(1, 1), (2, 2), (3, 3), (4, 3), (7, 3)])
def test_diagonal_edge_displaced_into_light(k, expected):
    v = diagonal(-k).astype(float)
    assert boundary_error_px(diagonal(), v, mask=diag_mask()) == expected


def test_margin_changes_band():
    v = half_plane(EDGE + 3).astype(float)
    assert boundary_error_px(half_plane(), v, mask=full_mask(), margin=3.0) == 3.0
    assert boundary_error_px(half_plane(), v, mask=full_mask(), margin=0.5) == 0.0
    assert acne_rate(half_plane(), half_plane(EDGE - 1).astype(float),
                     mask=full_mask(), margin=0.0) == pytest.approx(0.0)
    v = half_plane(EDGE - 2).astype(float)  # columns EDGE-2 (distance 1), EDGE-1 (0)
    assert acne_rate(half_plane(), v, mask=full_mask(), margin=0.0) == 1 / (EDGE - 1)


def test_threshold_is_half():
    ref = half_plane()
    v = ref.astype(float)
    v[:, EDGE] = 0.5  # lit: one column leaks
    v[:, EDGE - 1] = 0.4999  # shadowed: one boundary column wrong
    m = all_metrics(ref, v, full_mask())
    assert m["boundary_error_px"] == 2.0
    assert m["leak_rate"] == 1 / (N - EDGE)
    v = np.where(ref, 0.5, 0.4999)
    assert all_metrics(ref, v, full_mask())["boundary_error_px"] == 0.0


# ---------------------------------------------------------------------------
# acne and leaks of known count


def test_identical_images_give_zeros():
    ref = half_plane()
    for v in (ref.astype(float), np.where(ref, 0.9, 0.1), ref):
        m = all_metrics(ref, v, full_mask())
        assert m == {
            "receiver_pixels": N * N,
            "acne_rate": 0.0,
            "leak_rate": 0.0,
            "boundary_error_px": 0.0,
            "boundary_pixels": N,
        }


def test_acne_of_known_count():
    rng = np.random.default_rng(1)
    ref = half_plane()
    mask = full_mask()
    d = boundary_distance(ref, mask=mask)
    eligible = ref & (d > 2)
    assert eligible.sum() == (EDGE - 3) * N
    idx = np.flatnonzero(eligible)
    acne = rng.choice(idx, size=137, replace=False)
    v = ref.astype(float)
    v.flat[acne] = rng.uniform(0.0, 0.4999, size=acne.size)
    # shadowed lit pixels near the edge are not acne
    near = np.flatnonzero(ref & (d <= 2))
    near_wrong = rng.choice(near, size=50, replace=False)
    v.flat[near_wrong] = 0.0
    m = all_metrics(ref, v, mask)
    assert m["acne_rate"] == 137 / ((EDGE - 3) * N)
    assert m["leak_rate"] == 0.0
    assert m["boundary_error_px"] == 50 / N
    assert acne_rate(ref, v, mask=mask) == m["acne_rate"]
    assert acne_rate(ref, v, mask=mask, boundary_distance=d) == m["acne_rate"]
    em = error_masks(ref, v, mask=mask)
    assert em["acne"].sum() == 137
    assert em["acne_all"].sum() == 187
    assert not em["leak"].any()
    np.testing.assert_array_equal(np.flatnonzero(em["acne"]), np.sort(acne))


def test_leaks_of_known_count():
    rng = np.random.default_rng(2)
    ref = half_plane()
    dark = np.flatnonzero(~ref)
    leaks = rng.choice(dark, size=321, replace=False)
    v = ref.astype(float)
    v.flat[leaks] = rng.uniform(0.5, 1.0, size=leaks.size)
    assert leak_rate(ref, v, mask=full_mask()) == 321 / ((N - EDGE) * N)
    em = error_masks(ref, v, mask=full_mask())
    np.testing.assert_array_equal(np.flatnonzero(em["leak"]), np.sort(leaks))
    assert not em["acne"].any() and not em["acne_all"].any()


def test_mask_restricts_everything():
    rng = np.random.default_rng(3)
    ref = half_plane()
    v = ref.astype(float)
    mask = full_mask()
    mask[:, 150:] = False  # right quarter is no receiver
    mask[:20, :] = False
    # garbage outside the mask: wrong V everywhere, and a reference edge too
    out = ~mask
    v[out] = rng.uniform(0, 1, size=out.sum())
    ref2 = ref.copy()
    ref2[:20, 30:40] = False
    m = all_metrics(ref2, v, mask)
    assert m == {
        "receiver_pixels": 180 * 150,
        "acne_rate": 0.0,
        "leak_rate": 0.0,
        "boundary_error_px": 0.0,
        "boundary_pixels": 180,
    }
    # errors inside the mask count over receiver pixels only
    v[100, 120] = 1.0
    v[150, 10] = 0.0
    m = all_metrics(ref2, v, mask)
    assert m["leak_rate"] == 1 / (180 * 50)
    assert m["acne_rate"] == 1 / (180 * (EDGE - 3))


# ---------------------------------------------------------------------------
# empty sets


def test_empty_mask():
    ref = half_plane()
    v = np.zeros((N, N))
    mask = np.zeros((N, N), dtype=bool)
    assert all_metrics(ref, v, mask) == {
        "receiver_pixels": 0,
        "acne_rate": 0.0,
        "leak_rate": 0.0,
        "boundary_error_px": 0.0,
        "boundary_pixels": 0,
    }
    assert all(not a.any() for a in error_masks(ref, v, mask=mask).values())


def test_all_lit_reference():
    ref = np.ones((30, 40), dtype=bool)
    mask = np.ones_like(ref)
    v = np.zeros((30, 40))
    v[0, :5] = 1.0
    m = all_metrics(ref, v, mask)
    # no boundary: every lit pixel is "away" from it
    assert m["boundary_pixels"] == 0
    assert m["boundary_error_px"] == 0.0
    assert m["leak_rate"] == 0.0
    assert m["acne_rate"] == (1200 - 5) / 1200


def test_all_dark_reference():
    ref = np.zeros((30, 40), dtype=bool)
    v = np.ones((30, 40))
    m = all_metrics(ref, v, np.ones_like(ref))
    assert m["acne_rate"] == 0.0
    assert m["leak_rate"] == 1.0
    assert m["boundary_error_px"] == 0.0


def test_lit_only_near_boundary_gives_zero_acne():
    # a 3-column lit strip: every lit pixel is within 2 px of the boundary
    ref = half_plane(3, n=20)
    v = np.zeros((20, 20))
    assert acne_rate(ref, v, mask=full_mask(20)) == 0.0
    assert error_masks(ref, v, mask=full_mask(20))["acne_all"].sum() == 60


# ---------------------------------------------------------------------------
# argument checks

FUNCS_V = [acne_rate, leak_rate, boundary_error_px, shadow_metrics, error_masks]
FUNCS_REF = [boundary_pixels, boundary_distance]


@pytest.mark.parametrize("func", FUNCS_V)
def test_shape_mismatch_of_v(func):
    ref = np.ones((10, 10), bool)
    with pytest.raises(ValueError, match=r"v has shape \(10, 11\).*v_ref has shape \(10, 10\)"):
        func(ref, np.ones((10, 11)), mask=ref)


@pytest.mark.parametrize("func", FUNCS_V)
def test_shape_mismatch_of_mask(func):
    ref = np.ones((10, 10), bool)
    with pytest.raises(ValueError, match=r"mask has shape \(9, 10\).*v_ref has shape \(10, 10\)"):
        func(ref, ref.astype(float), mask=np.ones((9, 10), bool))


@pytest.mark.parametrize("func", FUNCS_REF)
def test_shape_mismatch_of_mask_ref_only(func):
    with pytest.raises(ValueError, match=r"mask has shape \(3, 4\)"):
        func(np.ones((4, 3), bool), mask=np.ones((3, 4), bool))


@pytest.mark.parametrize("func", FUNCS_REF)
@pytest.mark.parametrize("shape", [(10,), (2, 3, 4), ()])
def test_not_2d(func, shape):
    with pytest.raises(ValueError, match=r"v_ref must be a 2-D array.*" + re_shape(shape)):
        func(np.ones(shape, bool), mask=np.ones(shape, bool))


def re_shape(shape) -> str:
    return str(tuple(shape)).replace("(", r"\(").replace(")", r"\)")


def test_v_not_2d():
    ref = np.ones((4, 4), bool)
    with pytest.raises(ValueError, match=r"v must be a 2-D array.*\(4, 4, 1\)"):
        leak_rate(ref, np.ones((4, 4, 1)), mask=ref)


@pytest.mark.parametrize("func", [acne_rate, boundary_error_px])
def test_boundary_distance_shape(func):
    ref = np.ones((5, 5), bool)
    with pytest.raises(ValueError, match=r"boundary_distance has shape \(5, 4\)"):
        func(ref, ref.astype(float), mask=ref, boundary_distance=np.zeros((5, 4)))


@pytest.mark.parametrize("func", FUNCS_V)
def test_nan_in_v(func):
    ref = half_plane(n=20, edge=10)
    v = ref.astype(float)
    v[3, 4] = np.nan
    with pytest.raises(ValueError, match="v contains NaN"):
        func(ref, v, mask=full_mask(20))


def test_nan_in_v_outside_mask_still_raises():
    ref = half_plane(n=20, edge=10)
    v = ref.astype(float)
    v[0, 0] = np.nan
    mask = full_mask(20)
    mask[0, 0] = False
    with pytest.raises(ValueError, match="NaN"):
        shadow_metrics(ref, v, mask=mask)


def test_inf_in_v():
    ref = np.ones((4, 4), bool)
    v = np.ones((4, 4))
    v[1, 1] = np.inf
    with pytest.raises(ValueError, match="infinite"):
        leak_rate(ref, v, mask=ref)


@pytest.mark.parametrize("bad", [0.5, np.nan, 2, -1])
def test_v_ref_must_be_binary(bad):
    ref = np.ones((4, 4))
    ref[0, 0] = bad
    with pytest.raises(ValueError, match="v_ref must be bool or hold only 0 and 1"):
        shadow_metrics(ref, np.ones((4, 4)), mask=np.ones((4, 4), bool))


def test_mask_must_be_binary():
    mask = np.ones((4, 4))
    mask[1, 2] = 0.3
    with pytest.raises(ValueError, match="mask must be bool"):
        boundary_pixels(np.ones((4, 4), bool), mask=mask)


def test_negative_margin():
    ref = np.ones((4, 4), bool)
    with pytest.raises(ValueError, match="margin"):
        acne_rate(ref, np.ones((4, 4)), mask=ref, margin=-1.0)


def test_mask_is_keyword_only():
    ref = np.ones((4, 4), bool)
    with pytest.raises(TypeError):
        leak_rate(ref, np.ones((4, 4)), ref)  # type: ignore[misc]


# ---------------------------------------------------------------------------
# properties


def brute_force(ref, v, mask, margin=2.0):
    """Straight from the contract's words, pixel by pixel."""
    h, w = ref.shape
    lit = v >= 0.5
    boundary = []
    for r in range(h):
        for c in range(w):
            if not (mask[r, c] and ref[r, c]):
                continue
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and mask[rr, cc] and not ref[rr, cc]:
                    boundary.append((r, c))
                    break

    def dist(r, c):
        return min((np.hypot(r - br, c - bc) for br, bc in boundary), default=np.inf)

    elig = acne = dark = leak = wrong = 0
    for r in range(h):
        for c in range(w):
            if not mask[r, c]:
                continue
            d = dist(r, c)
            if ref[r, c]:
                if d > margin:
                    elig += 1
                    acne += not lit[r, c]
            else:
                dark += 1
                leak += bool(lit[r, c])
            if d <= margin and lit[r, c] != ref[r, c]:
                wrong += 1
    return {
        "receiver_pixels": int(mask.sum()),
        "acne_rate": acne / elig if elig else 0.0,
        "leak_rate": leak / dark if dark else 0.0,
        "boundary_error_px": wrong / len(boundary) if boundary else 0.0,
        "boundary_pixels": len(boundary),
    }


shapes = hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=14)


@st.composite
def cases(draw):
    shape = draw(shapes)
    ref = draw(hnp.arrays(np.bool_, shape))
    mask = draw(hnp.arrays(np.bool_, shape))
    v = draw(hnp.arrays(np.float64, shape, elements=st.floats(0.0, 1.0)))
    return ref, v, mask


@settings(max_examples=150, deadline=None)
@given(cases())
def test_matches_brute_force(case):
    ref, v, mask = case
    m = shadow_metrics(ref, v, mask=mask)
    b = brute_force(ref, v, mask)
    assert m.keys() == b.keys()
    assert m["receiver_pixels"] == b["receiver_pixels"]
    assert m["boundary_pixels"] == b["boundary_pixels"]
    for key in ("acne_rate", "leak_rate", "boundary_error_px"):
        assert m[key] == pytest.approx(b[key], rel=1e-12, abs=0)
    assert type(m["receiver_pixels"]) is int and type(m["boundary_pixels"]) is int
    assert all(type(m[k]) is float for k in ("acne_rate", "leak_rate", "boundary_error_px"))
    # the single functions agree with the combined one
    assert acne_rate(ref, v, mask=mask) == m["acne_rate"]
    assert leak_rate(ref, v, mask=mask) == m["leak_rate"]
    assert boundary_error_px(ref, v, mask=mask) == m["boundary_error_px"]


@settings(max_examples=100, deadline=None)
@given(cases())
def test_rates_in_unit_interval_and_masks_consistent(case):
    ref, v, mask = case
    m = shadow_metrics(ref, v, mask=mask)
    assert 0.0 <= m["acne_rate"] <= 1.0
    assert 0.0 <= m["leak_rate"] <= 1.0
    assert m["boundary_error_px"] >= 0.0
    em = error_masks(ref, v, mask=mask)
    assert set(em) == {"acne", "leak", "acne_all"}
    for a in em.values():
        assert a.dtype == np.bool_ and a.shape == ref.shape
        assert not (a & ~mask).any()
    assert not (em["acne"] & ~em["acne_all"]).any()
    dark = mask & ~ref
    assert em["leak"].sum() == round(m["leak_rate"] * dark.sum())
    d = boundary_distance(ref, mask=mask)
    eligible = mask & ref & (d > 2)
    assert em["acne"].sum() == round(m["acne_rate"] * eligible.sum())


@settings(max_examples=100, deadline=None)
@given(cases())
def test_all_lit_and_all_dark_tests(case):
    ref, _, mask = case
    lit = shadow_metrics(ref, np.ones(ref.shape), mask=mask)
    dark = shadow_metrics(ref, np.zeros(ref.shape), mask=mask)
    has_dark = bool((mask & ~ref).any())
    has_eligible = bool((mask & ref & (boundary_distance(ref, mask=mask) > 2)).any())
    assert lit["leak_rate"] == (1.0 if has_dark else 0.0)
    assert lit["acne_rate"] == 0.0
    assert dark["acne_rate"] == (1.0 if has_eligible else 0.0)
    assert dark["leak_rate"] == 0.0


@settings(max_examples=100, deadline=None)
@given(cases())
def test_invariant_under_transpose_and_flips(case):
    ref, v, mask = case
    m = shadow_metrics(ref, v, mask=mask)
    for op in (np.transpose, np.fliplr, np.flipud, lambda a: np.rot90(a, 1)):
        mt = shadow_metrics(op(ref), op(v), mask=op(mask))
        assert mt["receiver_pixels"] == m["receiver_pixels"]
        assert mt["boundary_pixels"] == m["boundary_pixels"]
        for key in ("acne_rate", "leak_rate", "boundary_error_px"):
            assert mt[key] == pytest.approx(m[key], rel=1e-12, abs=0)


@settings(max_examples=100, deadline=None)
@given(cases(), st.data())
def test_outside_mask_is_ignored(case, data):
    ref, v, mask = case
    m = shadow_metrics(ref, v, mask=mask)
    ref2 = np.where(mask, ref, data.draw(hnp.arrays(np.bool_, ref.shape)))
    v2 = np.where(mask, v, data.draw(hnp.arrays(np.float64, ref.shape,
                                                 elements=st.floats(0.0, 1.0))))
    assert shadow_metrics(ref2, v2, mask=mask) == m


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), reach=st.sampled_from([0.0, 1.0, 1.5, 2.0, 2.9, 4.0, 6.0]),
       density=st.sampled_from([0.002, 0.05, 0.5]))
def test_reach_limited_distance_equals_scipy_within_reach(seed, reach, density):
    """The shifted-offset distance (no scipy) equals scipy's exact transform up to the reach, +inf beyond."""
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(5, 60)), int(rng.integers(5, 60))
    v_ref = rng.random((h, w)) < 0.5
    v_ref = ndimage.binary_opening(v_ref) if density > 0.01 else v_ref
    mask = rng.random((h, w)) > density
    full = ndimage.distance_transform_edt(~boundary_pixels(v_ref, mask=mask)) if boundary_pixels(v_ref, mask=mask).any() \
        else np.full((h, w), np.inf)
    got = boundary_distance(v_ref, mask=mask, reach=reach)
    near = full <= reach
    np.testing.assert_array_equal(got[near], full[near])
    assert np.all(np.isinf(got[~near]))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_metrics_equal_with_scipy_distance(seed):
    """Every metric gives the same value from the reach-limited distance as from scipy's full transform."""
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    v_ref = ndimage.binary_opening(rng.random((40, 50)) < 0.5)
    v = np.where(rng.random((40, 50)) < 0.1, 1.0 - v_ref, v_ref.astype(float))
    mask = rng.random((40, 50)) > 0.05
    b = boundary_pixels(v_ref, mask=mask)
    full = ndimage.distance_transform_edt(~b) if b.any() else np.full(b.shape, np.inf)
    for f in (acne_rate, boundary_error_px):
        assert f(v_ref, v, mask=mask) == f(v_ref, v, mask=mask, boundary_distance=full)
    m = shadow_metrics(v_ref, v, mask=mask)
    assert m["acne_rate"] == acne_rate(v_ref, v, mask=mask, boundary_distance=full)
    assert m["boundary_error_px"] == boundary_error_px(v_ref, v, mask=mask, boundary_distance=full)
