"""BRDF match: the GLSL ``glossy_brdf`` against Mitsuba's ``blendbsdf.eval``.

The GLSL function (``texval/rasterized/glsl/brdf.glsl``) is evaluated in a
fullscreen pass into an RGBA32F framebuffer, one texel per direction pair
(the pair read with ``texelFetch`` from two RGBA32F textures), and read back
as floats. Mitsuba's BSDF is the one :func:`texval.reference.convert.bsdf_dict`
builds for a ``glossy`` material, evaluated on the same float32 local
directions (``si.wi`` in the local frame, ``sh_frame`` the identity).

Mitsuba's ``eval`` returns ``f * cos(theta_o)``; the GLSL function returns
``f``. The test divides Mitsuba's value by ``cos(theta_o)`` of the float32
``wo`` (in float64) and compares f with f: relative error at most
``tol.BRDF_REL_TOL`` wherever ``f`` exceeds ``tol.BRDF_ABS_FLOOR``.
"""

from __future__ import annotations

import numpy as np
import pytest

import tolerances as tol


#: (albedo, specular weight s, GGX alpha)
MATERIALS = [
    ((0.8, 0.5, 0.2), 0.5, 0.05),
    ((0.1, 0.9, 0.4), 0.3, 0.3),
    ((0.5, 0.5, 0.5), 0.9, 1.0),
    ((0.7, 0.2, 0.9), 1.0, 0.05),
    ((0.3, 0.6, 0.1), 0.0, 0.3),
    ((0.9, 0.9, 0.9), 0.7, 0.6),
]

SIDE = 48  # SIDE * SIDE = 2304 direction pairs per material
MIN_COS = 0.02

_VERT = """#version 430
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""

_FRAG_MAIN = """
uniform sampler2D n_tex;
uniform sampler2D wi_tex;
uniform sampler2D wo_tex;
uniform vec3 albedo;
uniform float s;
uniform float alpha;
out vec4 colour;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec3 n = texelFetch(n_tex, p, 0).xyz;
    vec3 wi = texelFetch(wi_tex, p, 0).xyz;
    vec3 wo = texelFetch(wo_tex, p, 0).xyz;
    colour = vec4(glossy_brdf(n, wi, wo, albedo, s, alpha), 1.0);
}
"""


def _hemisphere(rng, n, min_cos=MIN_COS):
    c = rng.uniform(min_cos, 1.0, n)
    c[: n // 16] = min_cos  # the most grazing directions, explicitly
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    s = np.sqrt(1.0 - c * c)
    return np.stack([s * np.cos(phi), s * np.sin(phi), c], axis=1)


def _directions(seed, alpha):
    """SIDE^2 float32 (wi, wo) pairs on the upper hemisphere.

    Half are independent uniform-in-cos pairs; half put wo near the mirror
    direction of wi (within a few alpha), so that the peak of a narrow lobe
    is sampled too.
    """
    rng = np.random.default_rng(seed)
    n = SIDE * SIDE
    wi = _hemisphere(rng, n)
    wo = _hemisphere(rng, n)
    k = n // 2
    refl = wi[:k] * np.array([-1.0, -1.0, 1.0])
    jitter = rng.normal(0.0, 1.5 * alpha, (k, 3))
    near = refl + jitter
    near[:, 2] = np.maximum(near[:, 2], MIN_COS)
    near /= np.linalg.norm(near, axis=1, keepdims=True)
    ok = near[:, 2] >= MIN_COS
    wo[:k][ok] = near[ok]
    return wi.astype(np.float32), wo.astype(np.float32)


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@pytest.fixture(scope="module")
def brdf_program(gl_ctx):
    from texval.rasterized.shadows import glsl

    frag = "#version 430\n" + glsl("brdf.glsl") + _FRAG_MAIN
    prog = gl_ctx.program(vertex_shader=_VERT, fragment_shader=frag)
    vao = gl_ctx.vertex_array(prog, [])
    yield prog, vao
    vao.release()
    prog.release()


def _gl_eval(ctx, brdf_program, n, wi, wo, albedo, s, alpha):
    """glossy_brdf at SIDE^2 texels; returns (SIDE^2, 3) float32."""
    prog, vao = brdf_program
    texs = []
    for unit, (name, v) in enumerate((("n_tex", n), ("wi_tex", wi), ("wo_tex", wo))):
        data = np.zeros((SIDE * SIDE, 4), np.float32)
        data[:, :3] = v
        t = ctx.texture((SIDE, SIDE), 4, data.tobytes(), dtype="f4")
        t.use(unit)
        prog[name].value = unit
        texs.append(t)
    prog["albedo"].value = tuple(float(a) for a in albedo)
    prog["s"].value = float(s)
    prog["alpha"].value = float(alpha)
    out = ctx.texture((SIDE, SIDE), 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[out])
    try:
        fbo.use()
        ctx.viewport = (0, 0, SIDE, SIDE)
        vao.render(mode=ctx.TRIANGLES, vertices=3)
        res = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(SIDE * SIDE, 4)
    finally:
        from texval.rasterized.gl import release_framebuffer

        release_framebuffer(ctx, fbo)
        out.release()
        for t in texs:
            t.release()
    return res[:, :3].copy()


def _mitsuba_eval(wi, wo, albedo, s, alpha):
    """Mitsuba's blendbsdf.eval (f * cos(theta_o)) on local directions, (N, 3) float64."""
    import drjit as dr

    from texval.reference.convert import bsdf_dict
    from texval.reference.variants import mitsuba
    from texval.scenes.model import Material

    mi = mitsuba()
    mat = Material(name="glossy", type="glossy", albedo=np.asarray(albedo), specular=float(s), roughness=float(alpha))
    bsdf = mi.load_dict(bsdf_dict(mi, mat))
    n = len(wi)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(np.ascontiguousarray(wi.T))
    si.sh_frame = mi.Frame3f(mi.Normal3f(0.0, 0.0, 1.0))
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    v = bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(np.ascontiguousarray(wo.T)))
    return np.array(v, dtype=np.float64).reshape(3, n).T


def _rel_err(test, ref):
    big = np.abs(ref) > tol.BRDF_ABS_FLOOR
    err = np.zeros_like(ref)
    err[big] = np.abs(test[big] - ref[big]) / np.abs(ref[big])
    # below the floor: an absolute comparison against the floor
    small_bad = (~big) & (np.abs(test - ref) > tol.BRDF_ABS_FLOOR * tol.BRDF_REL_TOL + tol.BRDF_ABS_FLOOR)
    return err, small_bad


@pytest.mark.parametrize("albedo,s,alpha", MATERIALS)
def test_brdf_matches_mitsuba(gl_ctx, brdf_program, albedo, s, alpha):
    wi, wo = _directions(int(alpha * 1000) + int(s * 10), alpha)
    n = np.tile(np.float32([0.0, 0.0, 1.0]), (len(wi), 1))
    got = _gl_eval(gl_ctx, brdf_program, n, wi, wo, albedo, s, alpha).astype(np.float64)
    ref = _mitsuba_eval(wi, wo, albedo, s, alpha) / wo[:, 2:3].astype(np.float64)
    assert np.all(np.isfinite(got))
    err, small_bad = _rel_err(got, ref)
    assert (np.abs(ref) > tol.BRDF_ABS_FLOOR).sum() > 0.9 * ref.size
    assert not small_bad.any()
    assert err.max() <= tol.BRDF_REL_TOL, f"max relative error {err.max():.3g} at {np.unravel_index(err.argmax(), err.shape)}"


@pytest.mark.parametrize("s,alpha", [(0.6, 0.3), (1.0, 0.05)])
def test_brdf_frame_independent(gl_ctx, brdf_program, s, alpha):
    """A rotated shading frame (n, wi, wo rotated together) gives the same f.

    Measured on llvmpipe: 1.3e-6 (alpha 0.3) and 1.2e-5 (alpha 0.05, s = 1,
    where the float32 rounding of the rotated directions moves the half
    vector on a steep lobe); the same 1e-4 bound holds.
    """
    rng = np.random.default_rng(7)
    albedo = (0.6, 0.4, 0.2)
    wi, wo = _directions(11, alpha)
    rot = np.stack([_random_rotation(rng) for _ in range(len(wi))])
    nw = rot[:, :, 2].astype(np.float32)
    wiw = np.einsum("nij,nj->ni", rot, wi.astype(np.float64)).astype(np.float32)
    wow = np.einsum("nij,nj->ni", rot, wo.astype(np.float64)).astype(np.float32)
    got = _gl_eval(gl_ctx, brdf_program, nw, wiw, wow, albedo, s, alpha).astype(np.float64)
    ref = _mitsuba_eval(wi, wo, albedo, s, alpha) / wo[:, 2:3].astype(np.float64)
    err, small_bad = _rel_err(got, ref)
    assert not small_bad.any()
    # the rotation itself rounds the float32 directions (about 1e-7 each)
    assert err.max() <= tol.BRDF_REL_TOL


def test_brdf_zero_below_surface(gl_ctx, brdf_program):
    """Zero when either direction is below (or on) the surface, as in Mitsuba."""
    rng = np.random.default_rng(3)
    m = SIDE * SIDE
    wi = _hemisphere(rng, m, 0.0)
    wo = _hemisphere(rng, m, 0.0)
    flip = rng.integers(0, 3, m)  # 0: wi below, 1: wo below, 2: both
    wi[flip != 1, 2] *= -1.0
    wo[flip != 0, 2] *= -1.0
    wi, wo = wi.astype(np.float32), wo.astype(np.float32)
    n = np.tile(np.float32([0.0, 0.0, 1.0]), (m, 1))
    got = _gl_eval(gl_ctx, brdf_program, n, wi, wo, (0.5, 0.5, 0.5), 0.5, 0.3)
    ref = _mitsuba_eval(wi, wo, (0.5, 0.5, 0.5), 0.5, 0.3)
    assert np.all(got == 0.0)
    assert np.all(ref == 0.0)


#: Directional albedo int f_ggx cos dwo of the GGX lobe (Fresnel 1, separable
#: Smith) at alpha 1 and cos(theta_i) 0.8: 0.3410 +- 0.00004 (a float64
#: cosine-weighted estimate with 2e6 samples). Far below 1: at alpha 1 the
#: single-scattering lobe loses about two thirds of the energy.
GGX_ALBEDO_A1_C08 = 0.3410


def test_brdf_white_furnace(gl_ctx, brdf_program):
    """Sanity, independent of Mitsuba: the directional albedo of both lobes."""
    rng = np.random.default_rng(5)
    m = SIDE * SIDE
    wi = np.tile(np.float32([0.6, 0.0, 0.8]), (m, 1))
    # cosine-weighted wo (pdf cos / pi): pi * mean(f) estimates int f cos dwo
    u1, u2 = rng.uniform(size=m), rng.uniform(size=m)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    wo = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1 - u1, 1e-4))], 1).astype(np.float32)
    n = np.tile(np.float32([0.0, 0.0, 1.0]), (m, 1))
    f = _gl_eval(gl_ctx, brdf_program, n, wi, wo, (1.0, 1.0, 1.0), 0.0, 1.0)
    # pure Lambertian, albedo 1: f = 1 / pi everywhere, integral of f cos = 1
    assert np.allclose(f, 1.0 / np.pi, rtol=1e-6)
    f = _gl_eval(gl_ctx, brdf_program, n, wi, wo, (1.0, 1.0, 1.0), 1.0, 1.0)
    est = np.pi * f[:, 0].mean()  # cosine-weighted estimate of int f cos
    # 2304 samples: standard error about 0.0012
    assert abs(est - GGX_ALBEDO_A1_C08) < tol.GGX_ALBEDO_MC_ABS


if __name__ == "__main__":  # pragma: no cover - prints the measured errors
    from texval.rasterized.gl import gl_context
    from texval.rasterized.shadows import glsl

    with gl_context() as ctx:
        frag = "#version 430\n" + glsl("brdf.glsl") + _FRAG_MAIN
        prog = ctx.program(vertex_shader=_VERT, fragment_shader=frag)
        bp = (prog, ctx.vertex_array(prog, []))
        print(ctx.info.get("GL_RENDERER"))
        for albedo, s, alpha in MATERIALS:
            wi, wo = _directions(int(alpha * 1000) + int(s * 10), alpha)
            n = np.tile(np.float32([0.0, 0.0, 1.0]), (len(wi), 1))
            got = _gl_eval(ctx, bp, n, wi, wo, albedo, s, alpha).astype(np.float64)
            ref = _mitsuba_eval(wi, wo, albedo, s, alpha) / wo[:, 2:3].astype(np.float64)
            err, _ = _rel_err(got, ref)
            print(f"albedo={albedo} s={s} alpha={alpha}: max rel err {err.max():.3g}, f range {ref.min():.3g}..{ref.max():.3g}")
