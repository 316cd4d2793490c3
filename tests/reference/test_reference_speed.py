"""The reference's speed-ups keep its results: the shared Mitsuba scene, adaptive V*_ss, the kernel cache's folder
(texval.reference.mitsuba_kit, .supersample, .render, .variants) and the benchmark that measures them."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texval.scenes import library_names, load_scene
from texval.scenes.model import is_area_light

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mi():
    from texval.reference.variants import mitsuba, variant

    if variant() != "llvm_ad_rgb":
        pytest.skip("needs the llvm_ad_rgb variant (libllvm19)")
    return mitsuba()


def _small(scene, h):
    cam = scene.camera
    w = max(4, round(cam.width * h / cam.height))
    return dataclasses.replace(scene, camera=dataclasses.replace(cam, resolution=(w, h)))


def _delta_scenes():
    out = []
    for name in library_names():
        sc = load_scene(name)
        if any(not is_area_light(lt) and lt.casts_shadows for lt in sc.lights):
            out.append(name)
    return out


def _ss_differences(a, b):
    n = 0
    for la, lb in zip(a.lights, b.lights):
        if "visibility_ss" not in la.extra:
            continue
        va, vb = la.extra["visibility_ss"], lb.extra["visibility_ss"]
        wa, wb = la.extra["visibility_ss_weight"], lb.extra["visibility_ss_weight"]
        n += int((~((va == vb) | (np.isnan(va) & np.isnan(vb))) | (wa != wb)).sum())
    return n


def _adaptive_against_full(name, h, k=4):
    from texval.reference.render import SUPERSAMPLE_STATS, render_reference

    sc = _small(load_scene(name), h)
    a = render_reference(sc, shaded=False, supersample=k, adaptive=True)
    traced = SUPERSAMPLE_STATS["traced"]
    b = render_reference(sc, shaded=False, supersample=k, adaptive=False)
    assert SUPERSAMPLE_STATS["traced"] == SUPERSAMPLE_STATS["pixels"] == sc.camera.width * sc.camera.height
    return _ss_differences(a, b), traced, sc.camera.width * sc.camera.height


#: Pixels in which the adaptive V*_ss may differ from the full grid's (measured: none on every library scene).
ADAPTIVE_PIXELS_DIFFERENT = 0


@pytest.mark.parametrize("name", _delta_scenes())
def test_adaptive_supersample_equals_the_full_grid(mi, name):
    diff, traced, total = _adaptive_against_full(name, 40)
    assert diff <= ADAPTIVE_PIXELS_DIFFERENT, f"{name}: {diff} pixels differ ({traced} of {total} traced)"
    assert 0 < traced <= total


@pytest.mark.slow
@pytest.mark.parametrize("name", _delta_scenes())
def test_adaptive_supersample_equals_the_full_grid_at_128(mi, name):
    diff, traced, total = _adaptive_against_full(name, 128)
    assert diff <= ADAPTIVE_PIXELS_DIFFERENT, f"{name}: {diff} pixels differ ({traced} of {total} traced)"


def _generated_adaptive_against_full(doc, k=4):
    """(pixels whose adaptive V*_ss or weight differ from the full grid's, pixels traced, pixels) of a generated scene
    document, or None when no delta light casts shadows there."""
    import tempfile

    from texval.reference.render import SUPERSAMPLE_STATS, render_reference
    from texval.scenes import load_scene_file
    from tests.scenes.strategies import write_scene

    # the documents' own views are 1 x 1 to 24 x 3 pixels, where every pixel is on the image's border (always traced)
    doc = {**doc, "camera": {**doc["camera"], "resolution": [GENERATED_VIEW[0], GENERATED_VIEW[1]]}}
    with tempfile.TemporaryDirectory() as d:
        sc = load_scene_file(write_scene(doc, Path(d)))
        if not any(not is_area_light(lt) and lt.casts_shadows for lt in sc.lights):
            return None
        a = render_reference(sc, shaded=False, supersample=k, adaptive=True)
        traced = SUPERSAMPLE_STATS["traced"]
        b = render_reference(sc, shaded=False, supersample=k, adaptive=False)
    return _ss_differences(a, b), traced, sc.camera.width * sc.camera.height


#: The view of the generated scenes in the adaptive test (pixels): large enough that uniform pixels are skipped.
GENERATED_VIEW = (96, 72)


def _generated_scene_docs():
    from tests.scenes.strategies import scene_docs

    return scene_docs()


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(doc=_generated_scene_docs())
def test_adaptive_supersample_equals_the_full_grid_on_generated_scenes(mi, doc):
    """The scenes of the generated-scene tests (any lights and cameras, textures, opacity maps, coplanar and
    intersecting objects, lights inside boxes), seen at 40 x 30 pixels: the adaptive V*_ss is the full grid's."""
    got = _generated_adaptive_against_full(doc)
    if got is not None:
        diff, traced, total = got
        assert diff <= ADAPTIVE_PIXELS_DIFFERENT, f"{diff} pixels differ ({traced} of {total} traced): {doc}"


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(doc=_generated_scene_docs())
def test_adaptive_supersample_equals_the_full_grid_on_many_generated_scenes(mi, doc):
    got = _generated_adaptive_against_full(doc)
    if got is not None:
        diff, traced, total = got
        assert diff <= ADAPTIVE_PIXELS_DIFFERENT, f"{diff} pixels differ ({traced} of {total} traced): {doc}"


@pytest.mark.parametrize("name", _delta_scenes())
def test_the_grid_counted_in_dr_jit_is_the_counting_rule_on_the_fine_camera(mi, name):
    """V*_ss traced and counted per pixel in Dr.Jit (``traced_blocks``) against a second method: the K W x K H
    camera's own pixel-centre reference (V*, receivers by ``receiver_mask``, object ids) counted by ``block_visibility``."""
    from texval.reference.render import render_reference
    from texval.reference.supersample import block_visibility, supersampled_scene

    k = 3
    sc = _small(load_scene(name), 32)
    grid = render_reference(sc, shaded=False, supersample=k, adaptive=False)
    fine = render_reference(supersampled_scene(sc, k), shaded=False, supersample=0)
    checked = 0
    for lg, lf in zip(grid.lights, fine.lights):
        if is_area_light(sc.lights[lg.index]):
            continue
        v, w = block_visibility(lf.visibility, lf.receivers, fine.object_id, grid.object_id, k)
        np.testing.assert_array_equal(lg.extra["visibility_ss"], v)
        np.testing.assert_array_equal(lg.extra["visibility_ss_weight"], w)
        checked += 1
    assert checked


def test_adaptive_skips_uniform_pixels_and_the_comparison_sees_a_skipped_edge(mi, monkeypatch):
    from texval.reference import render

    diff, traced, total = _adaptive_against_full("spot_cube", 64)
    assert diff == 0 and traced < 0.6 * total  # most of the floor is uniform
    # nothing traced: V*_ss = V* everywhere, which the full grid contradicts at every shadow edge
    monkeypatch.setattr(render, "adaptive_pixels", lambda *a, **k: np.zeros(a[4].shape, bool))
    diff, traced, _ = _adaptive_against_full("spot_cube", 64)
    assert traced == 0 and diff > 20


def test_a_caster_thinner_than_a_pixel_is_found_by_its_box(mi):
    """A 2 mm rod over the floor that no pixel centre sees and whose shadow no centre ray meets."""
    from texval.reference.render import receiver_mask, render_reference
    from texval.reference.supersample import adaptive_pixels, block_visibility
    from texval.scenes.model import Mesh, SceneObject

    sc = _small(load_scene("spot_cube"), 32)
    floor = sc.objects[0]
    # a thin box (2 mm x 2 mm x 3 m) 0.3 m above the floor, between pixel centres' shadow rays
    lo, hi = np.array([-1.5, 0.3, -0.501]), np.array([1.5, 0.302, -0.499])
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
    rod = dataclasses.replace(floor, index=len(sc.objects), mesh=Mesh(vertices=c, faces=faces, normals=np.zeros_like(c)))
    sc = dataclasses.replace(sc, objects=sc.objects + (rod,))
    ref = render_reference(sc, shaded=False, supersample=0)
    v = ref.lights[0].visibility
    rec = {0: receiver_mask(sc, sc.lights[0], ref.position, ref.normal, ref.object_id)}
    need = adaptive_pixels(sc, [0], ref.position, ref.normal, ref.object_id, {0: v}, rec, margin=0)
    full = render_reference(sc, shaded=False, supersample=4, adaptive=False).lights[0].extra["visibility_ss"]
    partial = np.isfinite(full) & (full < 1.0) & (v == 1.0)  # sub-samples shadowed where the centre is lit
    assert partial.any(), "the rod's shadow should fall between pixel centres somewhere"
    assert need[partial].all()
    adaptive = render_reference(sc, shaded=False, supersample=4).lights[0].extra["visibility_ss"]
    assert np.array_equal(adaptive, full, equal_nan=True)


def test_one_mitsuba_scene_a_process_serves_every_pass(mi):
    from texval.reference import mitsuba_kit
    from texval.reference.render import render_reference

    sc = _small(load_scene("spot_cube"), 24)
    mitsuba_kit.release_scenes()
    n0 = mitsuba_kit.BUILD_COUNT["n"]
    render_reference(sc, shaded=True, supersample=2, depth_complexity=True)
    assert mitsuba_kit.BUILD_COUNT["n"] - n0 == 1
    render_reference(dataclasses.replace(sc, camera=dataclasses.replace(sc.camera, resolution=(30, 24))), shaded=True)
    assert mitsuba_kit.BUILD_COUNT["n"] - n0 == 1  # another resolution, the same geometry
    mitsuba_kit.release_scenes()
    render_reference(sc, shaded=False)
    assert mitsuba_kit.BUILD_COUNT["n"] - n0 == 2


def test_the_shared_scene_gives_the_visibility_of_a_scene_built_for_it(mi):
    """V* and the hits against an independent build: diffuse BSDFs, sensor inside the scene, as a bare Mitsuba user writes it."""
    import drjit as dr

    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.render import render_reference

    sc = _small(load_scene("three_lights"), 48)
    ref = render_reference(sc, shaded=False)
    origin = sc.camera.position
    ms = mi.load_dict(to_mitsuba_dict(mi, sc, origin, lights=False, sensor=True, material_override={"type": "diffuse"}))
    w, h = sc.camera.width, sc.camera.height
    idx = dr.arange(mi.UInt32, w * h)
    film = mi.Point2f((mi.Float(idx % w) + 0.5) / w, (mi.Float(idx // w) + 0.5) / h)
    ray, _ = ms.sensors()[0].sample_ray(0.0, 0.5, film, mi.Point2f(0.5, 0.5))
    si = ms.ray_intersect(ray)
    valid = np.array(si.is_valid(), bool)
    p = np.array(si.p, np.float64).T + origin
    assert np.array_equal(valid.reshape(h, w), ref.object_id >= 0)
    assert np.array_equal(p[valid], ref.position.reshape(-1, 3)[valid])
    for lf in ref.lights:
        lt = sc.lights[lf.index]
        if lt.type == "directional":
            sr = si.spawn_ray(mi.Vector3f(*[float(x) for x in -lt.direction]))
        else:
            sr = si.spawn_ray_to(mi.Point3f(*[float(x) for x in lt.position - origin]))
        lit = valid & ~np.array(ms.ray_test(sr, si.is_valid()), bool)
        assert np.array_equal(lit.reshape(h, w), lf.visibility > 0.5)
        assert 0 < lit.sum() < valid.sum()


def test_kernel_cache_folder(monkeypatch, tmp_path):
    from texval.reference.variants import kernel_cache_dir

    monkeypatch.delenv("DRJIT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("TEXVAL_CACHE_DIR", str(tmp_path / "fresh"))  # a cold reference cache moves no kernels
    assert kernel_cache_dir() == str(tmp_path / "xdg" / "texval" / "drjit")
    monkeypatch.setenv("DRJIT_CACHE_DIR", str(tmp_path / "k"))
    assert kernel_cache_dir() == str(tmp_path / "k")


def test_kernels_are_kept_between_processes(mi, tmp_path):
    code = ("from texval.reference.variants import mitsuba; mi = mitsuba(); import drjit as dr; "
            "x = dr.arange(mi.Float, 7) * 3.25 + 0.5; dr.eval(x); print(x)")
    env = {**__import__("os").environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("DRJIT_CACHE_DIR", None)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert "0.5" in r.stdout
    assert list((tmp_path / "texval" / "drjit").glob("*.llvm.*"))


def test_bench_reference_limit_runs_tiny(mi):
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_reference_limit.py"), "--tiny"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "scene build" in r.stdout and "kernel compilation" in r.stdout and "targets" in r.stdout


def _planar_by_every_face(v, f):
    """The planarity rule of the adaptive pass, by its definition: the plane of the largest face, every vertex on it."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cr = np.cross(b - a, c - a)
    k = int(np.argmax((cr * cr).sum(axis=1)))
    n = cr[k] / max(np.linalg.norm(cr[k]), 1e-300)
    ext = float(np.ptp(v, axis=0).max())
    return bool(np.abs((v - a[k]) @ n).max() <= 1e-9 * max(ext, 1.0))


@st.composite
def _meshes(draw):
    """Triangle soups on a random plane far or near the origin, lifted off it by 0 or by a tiny or a clear amount."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(4, 60))
    scale = 10.0 ** draw(st.integers(-3, 4))
    offset = rng.normal(size=3) * 10.0 ** draw(st.integers(0, 6))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    uv = rng.uniform(-1, 1, size=(n, 2)) * scale
    lift = draw(st.sampled_from([0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-2, 1.0])) * scale
    w = rng.normal(size=n) * lift
    v = offset + uv[:, :1] * q[0] + uv[:, 1:] * q[1] + w[:, None] * q[2]
    # three distinct corners a face (random points: no face of zero area)
    f = np.stack([rng.choice(n, 3, replace=False) for _ in range(draw(st.integers(1, 80)))])
    return v, f


@given(_meshes())
@settings(max_examples=300, deadline=None)
def test_planar_mesh_shortcut_answers_as_every_face_does(mesh):
    # the 6-extreme-vertex shortcut may only answer "not planar" where the face pass would
    from types import SimpleNamespace

    from texval.reference.supersample import planar_mesh

    v, f = mesh
    assert planar_mesh(SimpleNamespace(vertices=v, faces=f)) == _planar_by_every_face(v, f)


def test_planar_mesh_on_library_shapes():
    from texval.reference.supersample import planar_mesh

    sc = load_scene("spot_cube")
    kinds = {o.index: planar_mesh(o.mesh) for o in sc.objects}
    assert kinds == {0: True, 1: False, 2: False}  # the floor, the cube, the sphere


@pytest.mark.parametrize("name", [n for n in _delta_scenes() if n in ("spot_cube", "fence", "stacked", "three_lights",
                                                                        "outdoor", "point_ring", "thin_caster")])
def test_caster_counts_in_one_kernel_equal_the_numpy_walk(mi, name, monkeypatch):
    """The bit-mask count in a Dr.Jit loop against the layer-by-layer numpy walk that sorts each ray's hits."""
    from texval.reference import supersample
    from texval.reference.mitsuba_kit import pixel_rays

    sc = _small(load_scene(name), 48)
    lights = [i for i, lt in enumerate(sc.lights) if not is_area_light(lt) and lt.casts_shadows]
    kernel = supersample.caster_counts(mi, sc, lights, sc.camera.position, pixel_rays)
    monkeypatch.setattr(supersample, "MASK_OBJECTS", -1)
    walk = supersample.caster_counts(mi, sc, lights, sc.camera.position, pixel_rays)
    for i in lights:
        np.testing.assert_array_equal(kernel[i], walk[i])
    assert any(int(c.max()) >= 1 for c in kernel.values())
