"""Grading filtered shadows as they look.

The metrics on analytic images with known answers; the reference's sub-pixel
visibility V*_ss and caster counts on a scene whose shadow is known in closed
form (a parallel light, a camera looking straight down on the floor).
"""

from __future__ import annotations

import numpy as np
import pytest

import tolerances as tol

from texval.compare.shadow import (
    acne_mean,
    acne_rate,
    edge_band,
    edge_flip,
    edge_mae,
    light_bleeding,
    light_bleeding_mean,
    light_bleeding_rate,
)

N = 120
EDGE = 60  # V* = 1 in columns < EDGE


def half_plane(edge=EDGE, n=N):
    ref = np.zeros((n, n), bool)
    ref[:, :edge] = True
    return ref


FULL = np.ones((N, N), bool)


# -- metrics on analytic images -------------------------------------------------
def test_edge_band_is_two_px_either_side_of_the_lit_boundary_column():
    band = edge_band(half_plane(), mask=FULL)
    cols = np.flatnonzero(band.any(axis=0))
    # boundary pixels are column EDGE-1 (lit side); within 2 px: EDGE-3 .. EDGE+1
    np.testing.assert_array_equal(cols, np.arange(EDGE - 3, EDGE + 2))
    assert band[:, cols].all()


def test_edge_mae_of_a_hard_edge_is_the_sub_pixel_coverage_it_misses():
    """Edge at x = EDGE + 0.3 px: V*_ss is 0.3 in column EDGE; a hard V equal to V* misses 0.3 there."""
    ref = half_plane()  # pixel centre EDGE + 0.5 is past the edge: dark
    ss = ref.astype(float)
    ss[:, EDGE] = 0.3
    band_cols = 5
    assert edge_mae(ss, ref.astype(float), mask=FULL, v_ref=ref) == pytest.approx(0.3 / band_cols)
    assert edge_mae(ss, ss, mask=FULL, v_ref=ref) == 0.0
    # a blur that puts 0.5 on every band pixel: |0.5 - 1| on 3 lit columns, |0.5 - 0.3| and |0.5 - 0| on the dark ones
    blur = ref.astype(float)
    blur[:, EDGE - 3 : EDGE + 2] = 0.5
    assert edge_mae(ss, blur, mask=FULL, v_ref=ref) == pytest.approx((3 * 0.5 + 0.2 + 0.5) / band_cols)
    # outside the band nothing counts
    far = ss.copy()
    far[:, :10] = 0.0
    assert edge_mae(ss, far, mask=FULL, v_ref=ref) == 0.0


def test_edge_mae_leaves_out_undefined_reference_and_non_receivers():
    ref = half_plane()
    ss = ref.astype(float)
    ss[:, EDGE] = 0.3
    ss[: N // 2] = np.nan  # no sub-sample on the receiver in the top half
    assert edge_mae(ss, ref.astype(float), mask=FULL, v_ref=ref) == pytest.approx(0.3 / 5)
    mask = FULL.copy()
    mask[:, EDGE] = False  # the only erring column is not a receiver
    assert edge_mae(ss, ref.astype(float), mask=mask, v_ref=ref) == 0.0
    with pytest.raises(ValueError, match="v_ref_ss"):
        edge_mae(ss * 2.0, ref.astype(float), mask=FULL, v_ref=ref)
    with pytest.raises(ValueError, match="shape"):
        edge_mae(ss[:-1], ref.astype(float), mask=FULL, v_ref=ref)


def test_acne_mean_sees_the_half_shadow_that_acne_rate_misses():
    """A PCF kernel that half-shadows a lit plane: V = 0.5 is lit for acne_rate, 0.5 dark for acne_mean."""
    ref = half_plane()
    v = np.where(ref, 0.5, 0.0)
    assert acne_rate(ref, v, mask=FULL) == 0.0
    assert acne_mean(ref, v, mask=FULL) == pytest.approx(0.5)
    # eligible: lit, more than 2 px from the boundary (columns < EDGE - 3); darken those only partly
    v = ref.astype(float)
    v[:, : EDGE - 3] = 0.9
    assert acne_mean(ref, v, mask=FULL) == pytest.approx(0.1)
    # the band and the shadow do not count
    v = ref.astype(float)
    v[:, EDGE - 3 :] = 0.0
    assert acne_mean(ref, v, mask=FULL) == 0.0


def test_light_bleeding_inside_shadows_by_depth_complexity():
    ref = half_plane()
    v = ref.astype(float)
    cc = np.zeros((N, N), int)
    cc[:, EDGE:] = 1
    cc[N // 2 :, EDGE:] = 2  # overlapping casters in the bottom half of the shadow
    v[: N // 2, EDGE:] = 0.02
    v[N // 2 :, EDGE:] = 0.6
    v[:, EDGE : EDGE + 2] = 1.0  # the edge band (within 2 px) is edge displacement, not bleeding
    lb = light_bleeding(ref, v, mask=FULL, caster_count=cc)
    inside_cols = N - (EDGE + 2)  # dark columns more than 2 px from the boundary column EDGE-1
    assert lb["pixels"] == N * inside_cols
    assert lb["mean"] == pytest.approx((0.02 + 0.6) / 2)
    assert lb["rate"] == pytest.approx(0.5)
    one, two = lb["by_casters"]["1"], lb["by_casters"]["2+"]
    assert one["pixels"] == two["pixels"] == N // 2 * inside_cols
    assert one["mean"] == pytest.approx(0.02) and one["rate"] == 0.0
    assert two["mean"] == pytest.approx(0.6) and two["rate"] == 1.0
    assert light_bleeding_mean(ref, v, mask=FULL) == pytest.approx(lb["mean"])
    assert light_bleeding_rate(ref, v, mask=FULL) == pytest.approx(lb["rate"])
    assert "by_casters" not in light_bleeding(ref, v, mask=FULL)


def test_edge_flip_is_hdr_and_confined_to_the_band():
    """Radiance 4 W/(m^2 sr): V = 0.5 against 1 is clipped away in LDR, seen by HDR-FLIP."""
    ref = half_plane()
    rad = np.full((N, N, 3), 4.0)
    a = rad * ref[..., None]
    assert edge_flip(a, a, mask=FULL, v_ref=ref) == 0.0
    b = a.copy()
    b[:, EDGE - 3 : EDGE] *= 0.5  # the lit band half-shadowed
    assert edge_flip(a, b, mask=FULL, v_ref=ref) > 0.05
    # an error 40 px from the band barely reaches it through FLIP's filters
    c = a.copy()
    c[:, :15] *= 0.5
    assert edge_flip(a, c, mask=FULL, v_ref=ref) < 1e-3
    with pytest.raises(ValueError, match="shape"):
        edge_flip(a[..., 0], b[..., 0], mask=FULL, v_ref=ref)


# -- the reference: V*_ss and caster counts against closed forms -----------------
TAN = np.tan(np.radians(30.0))
CAM_H = 5.0
FOV = 40.0
W = 96
# plates (x0, x1, y0, y1, z0, z1): the upper one's shadow overlaps the lower one's for z > 0
PLATES = [(-0.5, 0.5, 0.95, 1.05, -0.5, 0.5), (-0.3, 0.3, 1.95, 2.05, 0.0, 0.5)]
K = 4

SCENE = f"""
format = 1
name = "two_plates"
[camera]
position = [0.0, {CAM_H}, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov_y = {FOV}
resolution = [{W}, {W}]
[[lights]]
type = "directional"
direction = [{float(np.sin(np.radians(30.0)))!r}, {float(-np.cos(np.radians(30.0)))!r}, 0.0]
irradiance = [3.0, 3.0, 3.0]
[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[[objects]]
shape = "plane"
size = [8.0, 8.0]
material = "grey"
""" + "".join(
    f"""
[[objects]]
shape = "box"
size = [{x1 - x0}, {y1 - y0}, {z1 - z0}]
translate = [{(x0 + x1) / 2}, {(y0 + y1) / 2}, {(z0 + z1) / 2}]
material = "grey"
"""
    for x0, x1, y0, y1, z0, z1 in PLATES
)


@pytest.fixture(scope="module")
def plates(tmp_path_factory):
    from texval.reference import render_reference
    from texval.scenes import load_scene

    p = tmp_path_factory.mktemp("plates") / "two_plates.toml"
    p.write_text(SCENE)
    sc = load_scene(p)
    return sc, render_reference(sc, shaded=False, supersample=K, depth_complexity=True)


def floor_casters(x, z):
    """Plates the ray from floor point (x, 0, z) toward the light passes (the light travels +x, down)."""
    n = np.zeros(np.shape(x), int)
    for x0, x1, y0, y1, z0, z1 in PLATES:
        # at height y the ray is at x - y tan: it crosses the plate if [x - y1 tan, x - y0 tan] meets [x0, x1]
        n += ((x - y1 * TAN <= x1) & (x - y0 * TAN >= x0) & (z > z0) & (z < z1)).astype(int)
    return n


def column_of(x):
    """Continuous pixel column of floor point x (pixel i spans [i, i + 1]; columns grow with x)."""
    return W / 2 + (x / CAM_H) / np.tan(np.radians(FOV / 2)) * (W / 2)


def test_caster_count_matches_the_plates_overlap(plates):
    sc, fr = plates
    lf = fr.light(0)
    floor = (fr.object_id == 0) & lf.receivers
    x, z = np.nan_to_num(fr.position[..., 0]), np.nan_to_num(fr.position[..., 2])
    expected = floor_casters(x, z)
    # away from the closed form's edges (1.5 cm, a third of a pixel here)
    d = 0.015
    stable = floor.copy()
    for ox, oz in ((d, 0), (-d, 0), (0, d), (0, -d)):
        stable &= floor_casters(x + ox, z + oz) == expected
    cc = lf.extra["caster_count"]
    assert set(np.unique(expected[stable])) == {0, 1, 2}, "the scene must show 0, 1 and 2 casters"
    assert np.count_nonzero(expected[stable] == 2) > 50
    np.testing.assert_array_equal(cc[stable], expected[stable])
    np.testing.assert_array_equal(lf.visibility[stable] > 0.5, expected[stable] == 0)


def test_supersampled_visibility_is_the_sub_pixel_coverage(plates):
    """Across the lower plate's far shadow edge x_e = 0.5 + 1.05 tan(30) (z < 0), V*_ss = #(sub-samples past it) / K."""
    sc, fr = plates
    lf = fr.light(0)
    ss, wt = lf.extra["visibility_ss"], lf.extra["visibility_ss_weight"]
    ue = column_of(0.5 + 1.05 * TAN)
    i = int(np.floor(ue))
    z = np.nan_to_num(fr.position[:, i, 2])
    rows = np.flatnonzero((z > -0.35) & (z < -0.15) & (fr.object_id[:, i] == 0))
    assert len(rows) > 3
    sub = i + (np.arange(K) + 0.5) / K
    # shadowed for x < x_e: a sub-sample is lit when it lies past the edge
    expected = np.count_nonzero(sub > ue) / K
    assert 0.0 < expected < 1.0, "the edge must cross the column"
    np.testing.assert_allclose(ss[rows, i], expected, atol=1e-6)
    np.testing.assert_allclose(wt[rows, i], 1.0)
    np.testing.assert_allclose(ss[rows, i - 2], 0.0)
    np.testing.assert_allclose(ss[rows, i + 2], 1.0)


def test_supersampling_counts_only_the_centre_object(plates):
    """At the lower plate's silhouette (z < 0) the floor beside it is in its shadow while its top is lit:
    a pixel centred on one of them averages that one's sub-samples only."""
    sc, fr = plates
    lf = fr.light(0)
    ss, wt = lf.extra["visibility_ss"], lf.extra["visibility_ss_weight"]
    # the plate's top right edge (0.5, 1.05) seen from straight above
    us = column_of(0.5 * CAM_H / (CAM_H - 1.05))
    i = int(np.floor(us))
    assert 0.1 < us - i < 0.9, "the silhouette must cross the column"
    z = np.nan_to_num(fr.position[:, i, 2])
    rows = np.flatnonzero((z > -0.35) & (z < -0.1))
    assert len(rows) > 3
    on_plate = np.count_nonzero(i + (np.arange(K) + 0.5) / K < us) / K
    centre_id = fr.object_id[rows, i]
    assert set(np.unique(centre_id)) <= {0, 1}
    for r, oid in zip(rows, centre_id):
        if oid == 1:  # the plate's top: lit
            assert ss[r, i] == 1.0 and wt[r, i] == pytest.approx(on_plate)
        else:  # the floor: in the plate's shadow
            assert ss[r, i] == 0.0 and wt[r, i] == pytest.approx(1.0 - on_plate)


# -- on the library scenes ---------------------------------------------------------
def light(renderer, scene, reference, name, **cfg):
    """The light entry of a render, against a reference with V*_ss and caster counts."""
    from helpers import build_result
    from helpers import ShadowMapConfig

    sc = scene(name)
    config = ShadowMapConfig(**cfg)
    return build_result(sc, "moderngl", config, reference(name), renderer.render(sc, config, lights=[0]), [0])["lights"][0]


def test_fractional_grades_separate_filters_that_thresholds_tie(renderer, scene, graded_reference):
    """The motivating case: spot_cube at 2048 texels and bias 0.0112, none and pcf3 tie on every thresholded
    metric (the majority of a symmetric 3 x 3 kernel on a plane is its centre tap); edge_mae and edge_flip tell
    them apart, and acne_mean sees PCF's partial darkening."""
    reference = graded_reference
    none = light(renderer, scene, reference, "spot_cube", resolution=2048, bias=0.0112, filter="none")
    pcf3 = light(renderer, scene, reference, "spot_cube", resolution=2048, bias=0.0112, filter="pcf3")
    for k in ("acne_rate", "leak_rate", "boundary_error_px"):
        assert none[k] == pcf3[k], k
    assert pcf3["edge_mae"] < tol.PCF_EDGE_GRADE_RATIO_MAX * none["edge_mae"] and pcf3["edge_flip"] < tol.PCF_EDGE_GRADE_RATIO_MAX * none["edge_flip"]
    assert none["acne_mean"] == none["acne_rate"]  # a binary V: the mean is the rate
    assert pcf3["acne_mean"] > 2 * pcf3["acne_rate"]
    assert none["edge_pixels"] == pcf3["edge_pixels"] > 1000
    assert none["aliasing_m_p95"] == pcf3["aliasing_m_p95"] and 0.1 < none["aliasing_m_p95"] < 10


def test_moment_maps_bleed_inside_stacked_shadows(renderer, scene, graded_reference):
    """Depth compares never light a point inside an umbra; moment maps do, more with a wider prefilter, and MSM
    less than VSM (Peters and Klein 2015)."""
    reference = graded_reference
    pcf = light(renderer, scene, reference, "stacked", resolution=2048, filter="pcf3")
    assert pcf["light_bleeding_mean"] == 0.0 and pcf["light_bleeding_rate"] == 0.0
    by = pcf["light_bleeding_by_casters"]
    assert by["1"]["pixels"] > 5000 and by["2+"]["pixels"] > 5000, "the scene must overlap its casters"
    got = {(f, r): light(renderer, scene, reference, "stacked", resolution=2048, filter=f, filter_radius=r)["light_bleeding_mean"]
           for f in ("vsm", "msm") for r in (2.0, 8.0)}
    for f in ("vsm", "msm"):
        assert 0.0 < got[(f, 2.0)] < got[(f, 8.0)]
    for r in (2.0, 8.0):
        assert got[("msm", r)] < got[("vsm", r)]
