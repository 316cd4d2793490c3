"""Reference for map techniques: visibility through opacity maps, the radiance
reference with variance, and light-map bakes (texval.reference.transparency,
.radiance, .lightmap)."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

import tolerances as tol

from texval.errors import OptionError, TexvalError
from texval.scenes import load_scene
from texval.scenes.model import PointLight, SpotLight


@pytest.fixture(scope="module")
def mi():
    from texval.reference.variants import mitsuba, variant

    if variant() != "llvm_ad_rgb":
        pytest.skip("needs the llvm_ad_rgb variant (libllvm19)")
    return mitsuba()


def _small(scene, w, h=None):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, resolution=(w, h or w)))


# -- (1) visibility through opacity maps ---------------------------------------
@pytest.fixture(scope="module")
def fence_frame(mi):
    from texval.reference import render_reference

    sc = _small(load_scene("fence"), 192)
    return sc, render_reference(sc, shaded=False)


def test_has_opacity():
    from texval.reference.transparency import has_opacity

    assert has_opacity(load_scene("fence"))
    assert not has_opacity(load_scene("lightmap_room"))


def test_fence_shadow_shows_slats(fence_frame):
    _, fr = fence_frame
    lf = fr.light(0)
    v, cut = lf.visibility, lf.extra["cutout_shadowed"]
    assert v.dtype == np.float32 and cut.dtype == bool and cut.shape == v.shape
    assert np.all((v >= 0) & (v <= 1))
    n = int(cut.sum())
    # the fence is about half slats, half gaps: each kind covers well over 10 %
    assert n > 1000
    assert (cut & (v == 1)).sum() > 0.1 * n
    assert (cut & (v == 0)).sum() > 0.1 * n
    # a cut-out shadow is not a solid wall: V* = 1 behind gaps only
    assert not np.any(~cut & (v > 0) & (v < 1))


def test_fence_primary_sees_floor_through_gaps(mi, fence_frame):
    """Pixels whose first hit is a transparent part of the fence report the floor."""
    import drjit as dr

    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.mitsuba_kit import pixel_rays as _pixel_rays
    from texval.reference.transparency import ObjectIds

    sc, fr = fence_frame
    w, h = sc.camera.width, sc.camera.height
    ms = mi.load_dict(to_mitsuba_dict(mi, sc, sc.camera.position, lights=False))
    si = ms.ray_intersect(_pixel_rays(mi, ms.sensors()[0], w, h))
    valid = np.array(si.is_valid(), dtype=bool)
    first = ObjectIds(mi, ms)(si, valid).reshape(h, w)
    t = np.array(si.bsdf().eval_null_transmission(si, si.is_valid()), dtype=np.float32)[0].reshape(h, w)
    dr.eval()
    gaps = (first == 1) & (t > 0.5)
    solid = (first == 1) & (t <= 0.5)
    assert gaps.sum() > 200 and solid.sum() > 200
    # behind a gap is the floor, or nothing where the fence sticks out over the floor's far edge
    assert np.all(np.isin(fr.object_id[gaps], [0, -1]))
    assert np.mean(fr.object_id[gaps] == 0) > 0.9
    assert np.all(fr.object_id[solid] == 1)


def test_no_opacity_path_unchanged(mi):
    """Without opacity the ray_test path runs; the layer loops agree with it."""
    from texval.reference import render_reference
    from texval.reference.mitsuba_kit import pixel_rays as _pixel_rays
    from texval.reference.render import _llvm_visibility
    from texval.reference.masked_visibility import llvm_visibility_transparent

    sc = _small(load_scene("lightmap_room"), 96)
    fr = render_reference(sc, shaded=False)
    lf = fr.light(0)
    assert "cutout_shadowed" not in lf.extra  # only the sub-pixel and depth-complexity extras
    assert set(np.unique(lf.visibility)) <= {0.0, 1.0}
    origin = sc.camera.position
    (p0, n0, id0), vis0, _, extra0 = _llvm_visibility(mi, sc, [0], origin)
    (p1, n1, id1), vis1, _, extra1 = llvm_visibility_transparent(mi, sc, [0], origin, _pixel_rays)
    assert extra0 == {}
    np.testing.assert_array_equal(id0, id1)
    np.testing.assert_array_equal(lf.visibility, vis0[0].astype(np.float32))
    assert np.mean(vis0[0].astype(np.float32) != vis1[0]) <= tol.RAY_TEST_INTERSECT_DIFF_MAX
    assert not extra1[0]["cutout_shadowed"].any()


def test_scalar_refuses_opacity():
    from texval.reference.render import _scalar_visibility

    with pytest.raises(TexvalError, match="libllvm19"):
        _scalar_visibility(None, load_scene("fence"), [0], load_scene("fence").camera.position)


# -- (2) radiance reference ------------------------------------------------------
def test_own_estimator_matches_mitsuba_direct(mi):
    from texval.compare.noise import significant_share
    from texval.reference.radiance import render_radiance, render_transparent_direct

    sc = _small(load_scene("specular_tiles"), 96)
    a = render_radiance(sc, spp_per_pass=8, passes=8, seed0=0)
    b = render_transparent_direct(sc, spp_per_pass=8, passes=8, seed0=1000)
    assert a.integrator == "direct" and b.integrator == "texval_direct_transparent"
    assert a.spp == b.spp == 64 and a.passes == 8
    assert a.mean.shape == (96, 96, 3) and a.var_of_mean.dtype == np.float32
    # two independent estimates: the difference has the sum of the variances;
    # Šidák z-test at alpha 0.01 flags essentially nothing when they agree
    share = significant_share(a.mean, a.var_of_mean + b.var_of_mean, b.mean, dof=7)
    assert share <= tol.ESTIMATORS_SIGNIFICANT_MAX
    rel = np.abs(a.mean - b.mean).mean() / a.mean.mean()
    assert rel < tol.ESTIMATORS_PIXEL_REL_DIFF_MAX
    assert abs(a.mean.mean() - b.mean.mean()) / a.mean.mean() < tol.ESTIMATORS_MEAN_REL_DIFF_MAX


def test_radiance_on_fence_lights_through_gaps(mi, fence_frame):
    from texval.reference.radiance import render_radiance

    sc, fr = fence_frame
    r = render_radiance(sc, spp_per_pass=2, passes=2)
    assert r.integrator == "texval_direct_transparent" and "ray_test" in r.note
    assert np.all(np.isfinite(r.mean)) and np.all(r.var_of_mean >= 0)
    lf = fr.light(0)
    lit = lf.extra["cutout_shadowed"] & (lf.visibility == 1) & lf.receivers
    dark = lf.extra["cutout_shadowed"] & (lf.visibility == 0) & (fr.object_id == 0)
    # interior pixels only (all 8 neighbours alike), away from slat edges
    from scipy import ndimage

    lit = ndimage.binary_erosion(lit, np.ones((3, 3)))
    dark = ndimage.binary_erosion(dark, np.ones((3, 3)))
    assert lit.sum() > 50 and dark.sum() > 50
    assert np.mean(r.mean[lit][:, 0] > 0) > tol.CUTOUT_LIT_SHARE_MIN
    assert np.mean(r.mean[dark][:, 0] == 0) > tol.CUTOUT_DARK_SHARE_MIN
    assert r.mean[dark].mean() < tol.CUTOUT_DARK_LEVEL_MAX * r.mean[lit].mean()


# -- (3) light maps --------------------------------------------------------------
def test_lightmappable():
    from texval.reference.lightmap import lightmappable

    assert lightmappable(load_scene("lightmap_room")) == [0, 1]
    assert lightmappable(load_scene("fence")) == [0]  # the fence has an opacity map


def test_layout_floor_texel_centres():
    """Plane u runs along +x, v along -z: row 0 (v = 1) is the floor's far (-z) edge."""
    from texval.reference.lightmap import lightmap_layout

    sc = load_scene("lightmap_room")
    lay = lightmap_layout(sc.objects[0], 10)  # 6 m x 6 m, translate z -0.5
    assert (lay.width, lay.height) == (60, 60) and lay.covered.all()
    np.testing.assert_allclose(lay.position[0, 0], [-2.95, 0.0, -3.45], atol=1e-12)
    np.testing.assert_allclose(lay.position[0, -1], [2.95, 0.0, -3.45], atol=1e-12)
    np.testing.assert_allclose(lay.position[-1, 0], [-2.95, 0.0, 2.45], atol=1e-12)
    np.testing.assert_allclose(lay.position[-1, -1], [2.95, 0.0, 2.45], atol=1e-12)
    np.testing.assert_allclose(lay.normal[5, 7], [0.0, 1.0, 0.0], atol=1e-12)
    wall = lightmap_layout(sc.objects[1], 10)  # 6 m x 3 m
    assert (wall.width, wall.height) == (60, 30)


def test_layout_counts_8x4():
    from texval.scenes.model import Mesh, SceneObject

    v = np.array([[-4, 0, 2], [4, 0, 2], [4, 0, -2], [-4, 0, -2]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    mesh = Mesh(vertices=v, faces=np.array([[0, 1, 2], [0, 2, 3]]), normals=np.tile([0.0, 1.0, 0.0], (4, 1)), uvs=uv)
    from texval.reference.lightmap import lightmap_layout

    lay = lightmap_layout(SceneObject(index=0, shape="mesh", material="m", mesh=mesh, transform=np.eye(4)), 10)
    assert (lay.width, lay.height) == (80, 40) and lay.covered.all()


@pytest.mark.parametrize("bad", [0, -1, float("nan"), 2000])
def test_bad_resolution(bad):
    from texval.reference.lightmap import lightmap_layout

    with pytest.raises(OptionError) as exc:
        lightmap_layout(load_scene("lightmap_room").objects[0], bad)  # 2000/m: 12000 texels a side
    assert exc.value.option == "--lightmap-resolution"


def _floor_only(light):
    sc = load_scene("lightmap_room")
    return dataclasses.replace(sc, lights=(light,), objects=(sc.objects[0],))


def test_bake_point_light_analytic(mi):
    from texval.reference.lightmap import bake_lightmap

    pos = np.array([0.7, 2.5, -0.2])
    sc = _floor_only(PointLight(position=pos, intensity=np.array([10.0, 20.0, 30.0])))
    lm = bake_lightmap(sc, 0, 8)
    p = lm.layout.position
    d = pos - p
    dist = np.linalg.norm(d, axis=-1)
    cos = d[..., 1] / dist
    want = (cos / dist**2)[..., None] * np.array([10.0, 20.0, 30.0])
    np.testing.assert_allclose(lm.irradiance, want, rtol=tol.BAKE_REL_TOL)


def test_bake_spot_light_analytic(mi):
    from texval.reference.lightmap import bake_lightmap

    pos, tgt = np.array([-0.5, 3.0, 0.4]), np.array([0.2, 0.0, -0.6])
    cutoff = 35.0
    sc = _floor_only(SpotLight(position=pos, look_at=tgt, cutoff=cutoff, intensity=np.array([40.0, 40.0, 40.0])))
    lm = bake_lightmap(sc, 0, 8)
    p = lm.layout.position
    d = pos - p
    dist = np.linalg.norm(d, axis=-1)
    axis = (tgt - pos) / np.linalg.norm(tgt - pos)
    ang = np.degrees(np.arccos(np.clip(np.einsum("hwc,c->hw", -d / dist[..., None], axis), -1, 1)))
    want = 40.0 * d[..., 1] / dist**3 * (ang < cutoff)
    away = np.abs(ang - cutoff) > 0.1  # the hard edge itself is a step: skip texels within 0.1 degree
    assert (ang < cutoff).sum() > 100 and (ang > cutoff).sum() > 100
    np.testing.assert_allclose(lm.irradiance[away][:, 0], want[away], rtol=tol.BAKE_REL_TOL)


def test_bake_shadow_behind_box(mi):
    from texval.reference.lightmap import bake_lightmap

    sc = load_scene("lightmap_room")
    lm = bake_lightmap(sc, 0, 16)
    p = lm.layout.position

    def at(x, z):
        k = np.nanargmin((p[..., 0] - x) ** 2 + (p[..., 2] - z) ** 2)
        return lm.irradiance.reshape(-1, 3)[k]

    # the light (2.5, 4.5, 2.0) through the box centre (-1, 0.7, -1.2) meets the floor at (-1.64, 0, -1.79)
    assert np.all(at(-1.64, -1.79) == 0.0)
    assert np.all(at(0.0, 1.5) > 0.1)


def test_cached_bake_round_trip(mi, tmp_path, monkeypatch, caplog):
    from texval.reference.lightmap import cached_bake

    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path))
    sc = load_scene("lightmap_room")
    a, hit_a = cached_bake(sc, 1, 4)
    b, hit_b = cached_bake(sc, 1, 4)
    assert (hit_a, hit_b) == (False, True)
    np.testing.assert_array_equal(a.irradiance, b.irradiance)
    np.testing.assert_array_equal(a.layout.position, b.layout.position)
    assert (b.layout.width, b.layout.height, b.layout.object) == (a.layout.width, a.layout.height, 1)
    _, hit_c = cached_bake(sc, 1, 5)
    assert not hit_c  # another resolution, another entry
    entries = sorted((tmp_path / "lightmap").glob("*.npz"))
    assert len(entries) == 2
    for f in entries:  # truncate every entry
        f.write_bytes(f.read_bytes()[:100])
    with caplog.at_level(logging.WARNING):
        c, hit = cached_bake(sc, 1, 4)
    assert not hit and "recomputing" in caplog.text
    np.testing.assert_array_equal(c.irradiance, a.irradiance)
    _, hit = cached_bake(sc, 1, 4)
    assert hit  # the recomputed entry was written back
