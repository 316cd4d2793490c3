"""The numpy pieces of image-based lighting against independent integrals (scipy quadrature, analytic irradiance)."""

import numpy as np
import pytest
from scipy import integrate

from texval.techniques.ibl import cube as C
from texval.techniques.ibl.lobe import dfg_lookup, dfg_table, directional_albedo, ggx_d, smith_g1


def _albedo_scipy(mu, a):
    """Directional albedo by scipy's adaptive quadrature over the outgoing hemisphere (theta_o, phi_o)."""
    wi = np.array([np.sqrt(1 - mu * mu), 0.0, mu])

    def f(po, to):
        wo = np.array([np.sin(to) * np.cos(po), np.sin(to) * np.sin(po), np.cos(to)])
        h = wi + wo
        h /= np.linalg.norm(h)
        val = ggx_d(h[2], a) * smith_g1(mu, wi @ h, a) * smith_g1(wo[2], wo @ h, a) / (4 * mu * wo[2])
        return float(val * wo[2] * np.sin(to))

    return integrate.dblquad(f, 0, np.pi / 2, 0, 2 * np.pi, epsabs=1e-7, epsrel=1e-6)[0]


@pytest.mark.parametrize("mu,a", [(1.0, 0.3), (0.5, 0.3), (0.1, 0.6), (0.05, 1.0), (0.9, 0.1), (0.3, 0.1)])
def test_dfg_table_matches_scipy_directional_albedo(mu, a):
    ref = _albedo_scipy(mu, a)
    table = dfg_table()
    assert abs(directional_albedo(mu, a)[0] - ref) < 3e-4
    assert abs(dfg_lookup(table, mu, a) - ref) < 2e-3 * ref
    # both sides: 1 % off is caught
    assert abs(1.01 * dfg_lookup(table, mu, a) - ref) > 5e-3 * ref


def test_dfg_limits():
    t = dfg_table()
    # normal incidence, smooth lobe: albedo 1 (G1 = 1, D integrates to 1); rougher lobes lose energy to masking
    assert dfg_lookup(t, 1.0, 1e-4) == pytest.approx(1.0, abs=2e-3)
    assert np.all(np.diff(t[-1]) <= 1e-9)
    assert t[-1, -1] < 0.9
    assert np.all(t <= 1.0 + 1e-6) and np.all(t >= 0.0)


def test_texel_solid_angles_sum_to_4pi():
    for R in (1, 3, 16):
        assert C.texel_solid_angles(R).sum() == pytest.approx(4 * np.pi, rel=1e-12)


def _cube_of(fn, R=32):
    return fn(C.texel_directions(R))


def test_sh9_and_convolve_exact_on_linear_environment():
    # L = 1 + z: E(n) = pi + 2 pi / 3 n_z exactly (band 0 and 1 only)
    faces = _cube_of(lambda d: np.repeat(1.0 + d[..., 2:3], 3, axis=-1))
    rng = np.random.default_rng(1)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    exact = np.pi + 2 * np.pi / 3 * n[:, 2]
    sh = C.sh9_irradiance(C.sh9_project(faces), n)[:, 0]
    cv = C.convolved_irradiance(faces, n)[:, 0]
    assert np.max(np.abs(sh - exact)) < 2e-3 * np.pi
    assert np.max(np.abs(cv - exact)) < 2e-3 * np.pi
    assert np.max(np.abs(1.02 * sh - exact)) > 1e-2


def test_sh9_rings_on_a_small_bright_source():
    # a cap of half-angle 10 degrees around +z: SH9 misses it by more than the direct convolution
    cosc = np.cos(np.radians(10.0))
    faces = _cube_of(lambda d: np.repeat((d[..., 2:3] > cosc) * 50.0, 3, axis=-1), R=64)
    n = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    # exact irradiance of a uniform cap at the pole seen head-on: pi L sin^2(c); edge-on and from behind: 0 and ~0
    exact0 = np.pi * 50.0 * (1 - cosc**2)
    cv = C.convolved_irradiance(faces, n, size=64)[:, 0]
    sh = C.sh9_irradiance(C.sh9_project(faces), n)[:, 0]
    assert cv[0] == pytest.approx(exact0, rel=0.06)  # the cap drawn in 1.4-degree texels
    assert abs(cv[2]) < 1e-9
    assert abs(sh[2]) > 0.01 * exact0  # ringing behind the source


def test_prefilter_of_uniform_environment_is_uniform_and_lobe_integral_is_albedo():
    faces = np.ones((6, 16, 16, 3))
    d = np.array([[0.3, 0.4, np.sqrt(1 - 0.25)]])
    assert C.prefilter_dirs(faces, d, 0.5, 32)[0] == pytest.approx(np.ones(3))
    n = np.array([[0.0, 0.0, 1.0]])
    for mu, a in ((0.9, 0.3), (0.3, 0.6)):
        v = np.array([[np.sqrt(1 - mu * mu), 0.0, mu]])
        got = C.lobe_integral(faces, n, v, a, 1024)[0, 0]
        assert got == pytest.approx(_albedo_scipy(mu, a), rel=1e-2)


def test_lod_mappings_invert():
    for m in ("filament", "linear"):
        for lod in (0.0, 1.3, 4.0):
            a = C.alpha_of_lod(lod, 4, m)
            assert C.lod_of_alpha(a, 4, m) == pytest.approx(lod)
    assert C.lod_of_alpha(0.25, 4, "filament") == pytest.approx(4 * 0.5 * 1.5)
    assert C.lod_of_alpha(0.25, 4, "linear") == pytest.approx(2.0)
    assert C.mip_count(256) == 6 and C.mip_count(8) == 1 and C.mip_count(1) == 1


def test_cube_sampling_matches_gpu_layout():
    # numpy bilinear lookup at texel centres returns the texel (the layout of read_cube / cube_face_coords)
    R = 8
    faces = np.random.default_rng(0).random((6, R, R, 3))
    d = C.texel_directions(R)
    assert np.allclose(C.sample(faces, d), faces)


def test_convolve_on_a_side_that_is_not_a_multiple():
    # L = 1 + z on a 40-texel cube (sampled down to 32): still pi + 2 pi / 3 n_z
    faces = C.texel_directions(40)[..., 2:3].repeat(3, axis=-1) + 1.0
    n = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
    cv = C.convolved_irradiance(faces, n)[:, 0]
    assert np.allclose(cv, np.pi + 2 * np.pi / 3 * n[:, 2], rtol=3e-3)


@pytest.fixture(scope="module")
def room_capture(gl_ctx):
    """The capture of ``glossy_room`` from its alpha-0.1 sphere (object 7), 128 texels a side."""
    from texval.rasterized.reflections import ReflectionRenderer
    from texval.scenes import load_scene
    from texval.techniques.ibl.evaluate import capture_faces
    from texval.techniques.reflection_map.config import ReflectionConfig

    r = ReflectionRenderer(gl_ctx)
    try:
        faces, _, _ = capture_faces(r, load_scene("glossy_room"), 7, ReflectionConfig(cube_resolution=128))
    finally:
        r.release()
    return faces


@pytest.mark.parametrize("alpha", [0.02, 0.1, 0.3, 0.6])
def test_filtered_importance_sampling_beats_plain_at_few_samples(room_capture, alpha):
    """16 samples, filtered (Křivánek & Colbert) against plain, both against a 1024-sample plain prefilter of the
    same capture, over the texel directions of an 8-texel cube: filtering lowers the error by at least a fifth
    (measured: about half; a lod bias of +1, or a pdf 4x too small, over-blurs and fails at small alpha)."""
    d = C.texel_directions(8)
    ref = C.prefilter_dirs(room_capture, d, alpha, 1024)
    plain = np.abs(C.prefilter_dirs(room_capture, d, alpha, 16) - ref).mean()
    fis = np.abs(C.prefilter_dirs(room_capture, d, alpha, 16, filtered=True) - ref).mean()
    assert fis < 0.8 * plain, (fis, plain)


def test_source_pyramid_and_fis_lod():
    faces = np.random.default_rng(1).random((6, 16, 16, 3))
    pyr = C.source_pyramid(faces)
    assert [p.shape[1] for p in pyr] == [16, 8, 4, 2, 1] and C.pyramid_levels(16) == 5
    assert pyr[-1][0, 0, 0] == pytest.approx(faces[0].mean(axis=(0, 1)))
    # a sample whose share of the lobe is one texel's solid angle reads mip FIS_LOD_BIAS; 4x the solid angle: one up
    omega_p = 4 * np.pi / (6 * 16 * 16)
    assert C.fis_lod(1.0 / omega_p, 1, 16, 5) == pytest.approx(C.FIS_LOD_BIAS)
    assert C.fis_lod(0.25 / omega_p, 1, 16, 5) == pytest.approx(C.FIS_LOD_BIAS + 1.0)
