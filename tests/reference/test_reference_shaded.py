"""The reference's shaded image (every light exactly, emission seen) and the receiver set.

Expectations are independent of :func:`texval.reference.render.render_direct`:
the moderngl rasterizer's own shading, Mitsuba's C++ ``direct`` integrator
with one light at a time (exact with a single emitter), and closed forms
for diffuse surfaces.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage

import tolerances as tol
from helpers import ShadowMapConfig

#: A diffuse floor and box, an emissive backdrop and a mirror sphere under a
#: spot, a point and a directional light (all casting shadows), and a dim
#: directional light that casts none. The backdrop and the sphere face all
#: three casting lights, so the old receiver rule (facing the light, inside
#: the cone) counted their pixels.
EMIT_MIRROR = """format = 1
name = "emit_mirror"
[camera]
position = [0.0, 4.0, 6.5]
look_at = [0.0, 0.8, 0.0]
fov_y = 50.0
resolution = [256, 256]
near = 0.05
far = 40.0

[[lights]]
type = "spot"
position = [2.0, 4.0, 3.0]
look_at = [0.0, 0.0, 0.0]
cutoff = 50.0
intensity = [20.0, 12.0, 6.0]

[[lights]]
type = "point"
position = [-1.5, 3.0, 2.0]
intensity = [2.0, 6.0, 3.0]

[[lights]]
type = "directional"
direction = [0.3, -1.0, -0.6]
irradiance = [0.2, 0.3, 0.9]

[[lights]]
type = "directional"
direction = [-0.4, -1.0, 0.2]
irradiance = [0.1, 0.05, 0.02]
casts_shadows = false

[materials.grey]
type = "diffuse"
albedo = [0.7, 0.7, 0.7]

[materials.sand]
type = "diffuse"
albedo = [0.8, 0.6, 0.4]

[materials.glow]
type = "emissive"
radiance = [0.9, 0.5, 0.3]

[materials.chrome]
type = "mirror"

[[objects]]
shape = "plane"
size = [8.0, 8.0]
material = "grey"

[[objects]]
shape = "box"
size = [0.8, 0.8, 0.8]
translate = [-1.0, 0.4, 0.5]
rotate = [0.0, 20.0, 0.0]
material = "sand"

# the backdrop at the floor's far edge, facing +z (the camera)
[[objects]]
shape = "plane"
size = [6.0, 3.0]
translate = [0.0, 1.5, -4.0]
rotate = [90.0, 0.0, 0.0]
material = "glow"
{backdrop_extra}

[[objects]]
shape = "sphere"
radius = 0.6
translate = [1.0, 0.6, 0.0]
material = "chrome"
"""

EMISSIVE, MIRROR = 2, 3


def _load(tmp_path, text, name="s.toml"):
    from texval.scenes import load_scene

    f = tmp_path / name
    f.write_text(text)
    return load_scene(str(f))


@pytest.fixture(scope="module")
def emit_mirror(tmp_path_factory):
    return _load(tmp_path_factory.mktemp("em"), EMIT_MIRROR.format(backdrop_extra=""))


@pytest.fixture(scope="module")
def three(scene):
    return scene("three_lights")


@pytest.fixture(scope="module")
def three_ref(three):
    from texval.reference import render_reference

    return render_reference(three, shaded=True)


def _edges(v: np.ndarray) -> np.ndarray:
    """Pixels whose 4-neighbour differs (both sides of every edge of the binary image ``v``)."""
    e = np.zeros_like(v)
    dv, dh = v[:-1] != v[1:], v[:, :-1] != v[:, 1:]
    e[:-1] |= dv
    e[1:] |= dv
    e[:, :-1] |= dh
    e[:, 1:] |= dh
    return e


# -- several lights -------------------------------------------------------------


def _agreement(ref, ras):
    """Per channel ``(median ratio, share within SHADED_RATIO_BAND)`` of reference / raster shaded images.

    Over the pixels where both see the same object (1-px silhouettes
    eroded), more than SHADED_EDGE_BAND_PX from every reference shadow edge,
    and where the raster channel is not black.
    """
    same = (ref.object_id >= 0) & (ref.object_id == ras.object_id)
    inner = np.zeros_like(same)
    for k in np.unique(ref.object_id[same]):
        inner |= ndimage.binary_erosion(same & (ref.object_id == k), iterations=1)
    edge = np.zeros_like(same)
    for lf in ref.lights:
        edge |= ndimage.binary_dilation(_edges(lf.visibility > 0.5), iterations=tol.SHADED_EDGE_BAND_PX)
    m = inner & ~edge
    assert m.sum() > 0.5 * same.sum()
    a, b = ref.shaded[m].astype(np.float64), ras.shaded[m].astype(np.float64)
    out = []
    for c in range(3):
        ok = b[:, c] > 1e-4 * b[:, c].max()
        assert ok.mean() > 0.9
        q = a[ok, c] / b[ok, c]
        out.append((float(np.median(q)), float(np.mean(np.abs(q - 1.0) <= tol.SHADED_RATIO_BAND))))
    return out


def test_three_lights_reference_matches_raster(three, three_ref, renderer):
    """Reference and moderngl shaded images of spot + point + directional agree away from shadow edges.

    Catches any light missing or weighted wrongly in either image (the old
    reference held 3 x the point light: median ratios 0.17 / 0.43 / 0.12).
    """
    assert [lt.type for lt in three.lights] == ["spot", "point", "directional"]
    ras = renderer.render(three, ShadowMapConfig())
    for c, (median, share) in enumerate(_agreement(three_ref, ras)):
        assert abs(median - 1.0) <= tol.SHADED_MEDIAN_RATIO_TOL, (c, median)
        assert share >= tol.SHADED_RATIO_SHARE, (c, share)


def test_opacity_scene_reference_matches_raster(scene, renderer):
    """Through opacity maps too: the shaded reference's shadow rays pass the fence's gaps, as the alpha-tested map does.

    Catches shadow rays that ignore opacity (``ray_test``: the gaps' light
    lost, solid cut-out shadows; then 1.8 % of the pixels disagree).
    """
    from texval.reference import render_reference

    sc = scene("fence")
    sc = dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(256, 256)))
    ref = render_reference(sc, shaded=True)
    ras = renderer.render(sc, ShadowMapConfig())
    for c, (median, share) in enumerate(_agreement(ref, ras)):
        assert abs(median - 1.0) <= tol.SHADED_MEDIAN_RATIO_TOL, (c, median)
        assert share >= tol.SHADED_RATIO_SHARE, (c, share)


def test_three_lights_reference_independent_of_light_order(three, three_ref):
    """Every permutation of the lights gives the same shaded reference (the old one followed light floor(N/2))."""
    from texval.reference.render import render_direct

    base = three_ref.shaded
    worst = 0.0
    for perm in ([1, 2, 0], [2, 0, 1], [0, 2, 1]):
        sc = dataclasses.replace(three, lights=tuple(three.lights[i] for i in perm))
        worst = max(worst, float(np.abs(render_direct(sc) - base).max()))
    assert worst <= tol.SHADED_REORDER_REL_TOL * float(base.max()), worst


def _mitsuba_direct_one_light(scene, i):
    """Mitsuba's ``direct`` integrator at the pixel centres with light ``i`` alone and no area emitter."""
    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.variants import mitsuba

    mi = mitsuba()
    d = to_mitsuba_dict(mi, scene, scene.camera.position, lights=[i], area_lights=False,
                        integrator={"type": "direct", "emitter_samples": 1, "bsdf_samples": 0})
    return np.array(mi.render(mi.load_dict(d), spp=1), dtype=np.float64)[..., :3]


def test_shaded_is_sum_of_single_light_mitsuba_renders(three, three_ref):
    """The shaded image equals the sum over lights of Mitsuba ``direct`` renders with that light alone.

    With one emitter Mitsuba's emitter selection has nothing to choose, so
    each render is exact; the old 1-spp ``direct`` render of all three lights
    (3 x light 1) differs from this sum on most pixels.
    """
    total = sum(_mitsuba_direct_one_light(three, i) for i in range(len(three.lights)))
    diff = np.abs(three_ref.shaded.astype(np.float64) - total)
    share = np.mean(diff.max(axis=-1) > tol.SHADED_SUM_ABS_TOL * total.max())
    assert share <= tol.SHADED_SUM_MAX_SHARE, share


def test_shaded_emission_and_unshadowed_light_analytic(emit_mirror):
    """Emission seen exactly, emissive surfaces light nothing, a casts_shadows = false light is unshadowed.

    Against the closed form on every diffuse pixel: albedo / pi * sum over
    lights of E_k cos_k V_k (V from the reference's exact rays for the
    casting lights, 1 for the other), the emissive backdrop's radiance on
    its pixels and 0 on the mirror.
    """
    from texval.conventions import light_vectors
    from texval.reference import render_reference

    sc = emit_mirror
    ref = render_reference(sc, lights=[0, 1, 2], shaded=True)
    oid = ref.object_id
    img = ref.shaded.astype(np.float64)
    diffuse = (oid == 0) | (oid == 1)
    p = np.where(diffuse[..., None], ref.position, 0.0)
    n = ref.normal.astype(np.float64)
    expect = np.zeros_like(img)
    for i, lt in enumerate(sc.lights):
        l, dist = light_vectors(lt, p)
        cos = np.maximum(np.einsum("hwc,hwc->hw", n, l), 0.0)
        if lt.type == "directional":
            e = cos[..., None] * lt.irradiance
        else:
            e = (cos / dist**2)[..., None] * lt.intensity
            if lt.type == "spot":
                e *= (np.einsum("hwc,c->hw", -l, lt.axis) >= np.cos(np.radians(lt.cutoff)))[..., None]
        v = ref.light(i).visibility.astype(np.float64) if lt.casts_shadows else np.ones(oid.shape)
        expect += e * v[..., None]
        if not lt.casts_shadows:
            unshadowed = e.copy()
    for k in (0, 1):
        albedo = sc.material_of(sc.objects[k]).albedo
        expect[oid == k] *= albedo / np.pi
        unshadowed[oid == k] *= albedo / np.pi
    rel = np.abs(img - expect)[diffuse].max(-1) / np.maximum(expect[diffuse].max(-1), 1e-12)
    assert np.mean(rel > tol.SHADED_ANALYTIC_REL_TOL) <= tol.SHADED_ANALYTIC_MAX_SHARE, np.quantile(rel, [0.5, 0.999])
    # the light without shadows matters: leaving it out breaks the bound above on most pixels
    share = (unshadowed.min(-1) > 10 * tol.SHADED_ANALYTIC_REL_TOL * expect.max(-1))[diffuse].mean()
    assert share > 0.9, share
    dark = diffuse & np.all([ref.light(i).visibility == 0 for i in range(3)], axis=0)
    assert dark.sum() > 20 and np.all(img[dark].max(-1) > 0)
    glow = np.asarray(sc.material_of(sc.objects[EMISSIVE]).radiance)
    em = ndimage.binary_erosion(oid == EMISSIVE, iterations=1)
    assert em.sum() > 500
    np.testing.assert_allclose(img[em], np.broadcast_to(glow, img[em].shape), rtol=1e-6)
    assert np.all(img[oid == MIRROR] == 0.0)
    assert np.all(img[oid < 0] == 0.0)


def test_scalar_shaded_matches_llvm(three_ref, tmp_path, scene):
    """The scalar_rgb fallback (one direct render per light + one of the emission) matches llvm_ad_rgb.

    It also refuses, with a TexvalError, a scene with a light that casts no
    shadows (Mitsuba's integrators would shadow it).
    """
    from texval.reference.render import render_direct

    scene_file = tmp_path / "em.toml"
    scene_file.write_text(EMIT_MIRROR.format(backdrop_extra=""))
    code = (
        "import numpy as np, sys\n"
        "from texval.errors import TexvalError\n"
        "from texval.scenes import load_scene\n"
        "from texval.reference.render import render_direct\n"
        "from texval.reference.variants import variant\n"
        "assert variant() == 'scalar_rgb'\n"
        "np.savez(sys.argv[1], a=render_direct(load_scene('three_lights')), b=render_direct(load_scene('reflect_room')))\n"
        "try:\n"
        "    render_direct(load_scene(sys.argv[2]))\n"
        "except TexvalError as exc:\n"
        "    print('refused:', exc)\n"
    )
    out = tmp_path / "scalar.npz"
    env = {**os.environ, "TEXVAL_VARIANT": "scalar_rgb"}
    p = subprocess.run([sys.executable, "-c", code, str(out), str(scene_file)], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "refused:" in p.stdout and "light 3" in p.stdout, p.stdout
    s = np.load(out)
    for got, want in ((s["a"], three_ref.shaded), (s["b"], render_direct(scene("reflect_room")))):
        d = np.abs(got.astype(np.float64) - want).max(-1)
        assert np.mean(d > tol.SHADED_SUM_ABS_TOL * want.max()) <= tol.VARIANT_MAX_DIFF_SHARE


# -- receivers ------------------------------------------------------------------


def test_emissive_and_mirror_pixels_are_never_receivers(emit_mirror):
    """Receivers are diffuse and glossy surfaces only (results contract), for spot, point and directional lights.

    The backdrop (emissive) and the sphere (mirror) face every light and lie
    in the spot's cone on many pixels, so the old rule counted them.
    """
    from texval.conventions import light_vectors
    from texval.reference import render_reference

    sc = emit_mirror
    ref = render_reference(sc, lights=[0, 1, 2], shaded=False)
    oid = ref.object_id
    for lf in ref.lights:
        lt = sc.lights[lf.index]
        # the geometric test alone (the old rule) would take them
        p = np.where((oid >= 0)[..., None], ref.position, 0.0)
        l, _ = light_vectors(lt, p)
        facing = (oid >= 0) & (np.einsum("hwc,hwc->hw", ref.normal.astype(np.float64), l) > 0)
        if lt.type == "spot":
            facing &= np.einsum("hwc,c->hw", -l, lt.axis) >= np.cos(np.radians(lt.cutoff))
        for k in (EMISSIVE, MIRROR):
            assert np.count_nonzero(facing & (oid == k)) > 300, (lt.type, k)
        assert not np.any(lf.receivers & ((oid == EMISSIVE) | (oid == MIRROR))), lt.type
        # and the diffuse surfaces facing the light still are
        diffuse_facing = facing & ((oid == 0) | (oid == 1))
        assert np.array_equal(lf.receivers, diffuse_facing), lt.type


def test_directional_fit_ignores_non_receivers(tmp_path, renderer):
    """The directional map is fitted to the visible receivers only: an emissive backdrop in view does not widen it.

    The same scene with the (non-casting) backdrop moved behind the camera
    gives the same window; with emissive surfaces counted as receivers the
    backdrop's pixels would enlarge it.
    """
    visible = _load(tmp_path, EMIT_MIRROR.format(backdrop_extra="casts_shadows = false"), "a.toml")
    hidden = _load(tmp_path, EMIT_MIRROR.format(backdrop_extra="casts_shadows = false").replace(
        "translate = [0.0, 1.5, -4.0]", "translate = [0.0, 1.5, 40.0]"), "b.toml")
    cfg = ShadowMapConfig()
    views = []
    for sc in (visible, hidden):
        gpos, gnrm, gid, _ = renderer.gbuffer(sc, cfg)
        views.append(renderer.fit(sc, sc.lights[2], cfg, gpos, gnrm, gid))
        if sc is visible:
            assert np.count_nonzero(gid == EMISSIVE) > 1000
        else:
            assert np.count_nonzero(gid == EMISSIVE) == 0
    a, b = views
    assert a.window == pytest.approx(b.window, rel=1e-9)
    np.testing.assert_allclose(a.view_proj, b.view_proj, rtol=1e-9, atol=1e-12)
