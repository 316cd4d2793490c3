"""Format 1's GGX lobe in numpy: D, Mitsuba's Smith G1, importance sampling and the DFG table.

Format 1's ``glossy`` specular part is f = D(m) G1(wi, m) G1(wo, m) / (4
cos_i cos_o) with Fresnel 1 (``texval/rasterized/glsl/brdf.glsl`` documents
Mitsuba's pieces; these are the same formulas). Its environment-BRDF (DFG)
table is therefore the lobe's directional albedo A(mu, alpha) = integral of
f cos_o over the hemisphere, mu = N.V.

References
----------
.. [1] B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet models for
   refraction through rough surfaces", EGSR 2007 (GGX D, Smith G1 and the
   sampling of D(m) cos(theta_m)).
.. [2] B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH 2013 course
   notes (split sum, environment BRDF table).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

#: Nodes of the DFG table along sqrt(N.V) (uniform in [sqrt(MU_MIN), 1]) and along sqrt(alpha) (uniform in [0, 1]).
DFG_SIZE = 64
#: Smallest N.V of the table and of every lookup (N.V below it is clamped to it).
MU_MIN = 1e-3
#: Smallest alpha evaluated (format 1's alpha is in (0, 1]; the table's first node sqrt(alpha) = 0 takes this).
ALPHA_MIN = 1e-4
#: Gauss-Legendre nodes per dimension of the quadrature that builds each table entry.
DFG_QUAD = 64


def ggx_d(cos_m, alpha):
    """GGX normal distribution D(m), 1/sr, of cos(theta_m) (0 where cos_m <= 0)."""
    c = np.asarray(cos_m, np.float64)
    a2 = np.asarray(alpha, np.float64) ** 2
    c2 = np.clip(c * c, 0.0, 1.0)
    t = (1.0 - c2) / a2 + c2
    return np.where(c > 0, 1.0 / (np.pi * a2 * t * t), 0.0)


def smith_g1(cos_v, v_dot_m, alpha):
    """Mitsuba's GGX Smith masking 2 / (1 + sqrt(1 + alpha^2 tan^2 theta_v)), 0 where (v.m) cos_v <= 0."""
    c = np.asarray(cos_v, np.float64)
    c2 = np.maximum(c * c, 1e-300)
    tan2 = np.maximum(1.0 - c2, 0.0) / c2
    g = 2.0 / (1.0 + np.sqrt(1.0 + np.asarray(alpha, np.float64) ** 2 * tan2))
    return np.where(np.asarray(v_dot_m) * c > 0, g, 0.0)


def hammersley(n: int) -> np.ndarray:
    """The Hammersley point set of ``n`` points in [0, 1)^2, shape (n, 2) (radical inverse in base 2)."""
    i = np.arange(n, dtype=np.uint64)
    b = i.copy()
    b = ((b & 0x55555555) << 1) | ((b & 0xAAAAAAAA) >> 1)
    b = ((b & 0x33333333) << 2) | ((b & 0xCCCCCCCC) >> 2)
    b = ((b & 0x0F0F0F0F) << 4) | ((b & 0xF0F0F0F0) >> 4)
    b = ((b & 0x00FF00FF) << 8) | ((b & 0xFF00FF00) >> 8)
    b = ((b & 0x0000FFFF) << 16) | ((b & 0xFFFF0000) >> 16)
    return np.stack([(i.astype(np.float64) + 0.5) / n, (b & 0xFFFFFFFF).astype(np.float64) / 2.0**32], axis=-1)


def sample_ggx_normals(u, alpha):
    """Local microfacet normals m (z up) of D(m) cos(theta_m) sampling: tan^2 theta = alpha^2 u0 / (1 - u0).

    ``u`` (..., 2) in [0, 1); ``alpha`` broadcasts against ``u[..., 0]``. Returns (..., 3).
    """
    u = np.asarray(u, np.float64)
    a2 = np.asarray(alpha, np.float64) ** 2
    u0 = np.clip(u[..., 0], 0.0, 1.0 - 1e-12)
    tan2 = a2 * u0 / (1.0 - u0)
    cos_t = 1.0 / np.sqrt(1.0 + tan2)
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    phi = 2.0 * np.pi * u[..., 1]
    return np.stack(np.broadcast_arrays(sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t), axis=-1)


def frame(n):
    """An orthonormal tangent frame (t, b) of unit vectors ``n`` (..., 3) (Duff et al. 2017)."""
    n = np.asarray(n, np.float64)
    sign = np.where(n[..., 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[..., 2])
    b = n[..., 0] * n[..., 1] * a
    t = np.stack([1.0 + sign * n[..., 0] ** 2 * a, sign * b, -sign * n[..., 0]], axis=-1)
    bb = np.stack([b, sign + n[..., 1] ** 2 * a, -n[..., 1]], axis=-1)
    return t, bb


def to_world(local, n):
    """Local vectors (z along ``n``) to world: ``local`` (..., 3) against frames of ``n`` broadcast to it."""
    t, b = frame(n)
    return local[..., :1] * t + local[..., 1:2] * b + local[..., 2:3] * n


def directional_albedo(mu, alpha, nodes: int = DFG_QUAD):
    """A(mu, alpha), the integral of f_ggx cos_o over the hemisphere, by Gauss-Legendre quadrature in half-vector space.

    With m distributed as D(m) cos(theta_m) (the variable u0 of
    :func:`sample_ggx_normals` and the azimuth), dw_o = 4 (wi.m) dw_m gives
    A = E[G1(wi) G1(wo) (wi.m) / (cos_i cos_m)] over wo = reflect(wi, m) in the
    upper hemisphere, integrated with ``nodes`` x ``nodes`` Gauss-Legendre
    points over (u0, phi).
    """
    mu = np.atleast_1d(np.asarray(mu, np.float64))
    alpha = np.broadcast_to(np.asarray(alpha, np.float64), mu.shape)
    x, w = np.polynomial.legendre.leggauss(int(nodes))
    x, w = 0.5 * (x + 1.0), 0.5 * w
    u = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1).reshape(-1, 2)
    wt = np.outer(w, w).ravel()
    out = np.empty(mu.size)
    flat_mu, flat_a = mu.ravel(), alpha.ravel()
    for s0 in range(0, mu.size, 64):  # 64 entries at a time: (64, nodes^2) arrays
        c = flat_mu[s0:s0 + 64, None]
        a = flat_a[s0:s0 + 64, None]
        m = sample_ggx_normals(np.broadcast_to(u, (c.shape[0],) + u.shape), a)
        st = np.sqrt(np.maximum(1.0 - c * c, 0.0))
        im = m[..., 0] * st + m[..., 2] * c
        co = 2.0 * im * m[..., 2] - c
        # wo.m = wi.m for a reflection about m
        g = smith_g1(c, im, a) * smith_g1(co, im, a)
        val = np.where((co > 0) & (im > 0), g * im / (c * m[..., 2]), 0.0)
        out[s0:s0 + 64] = val @ wt
    return out.reshape(mu.shape)


@lru_cache(maxsize=4)
def dfg_table(size: int = DFG_SIZE, nodes: int = DFG_QUAD) -> np.ndarray:
    """The DFG table A[i, j] at sqrt(mu_i) = q0 + (1 - q0) i / (size - 1), q0 = sqrt(MU_MIN), alpha_j = max((j / (size - 1))^2, ALPHA_MIN).

    Nodes are uniform in sqrt(N.V), denser at grazing N.V where A falls
    fastest.
    """
    q0 = np.sqrt(MU_MIN)
    mu = (q0 + (1.0 - q0) * np.arange(size) / (size - 1)) ** 2
    al = np.maximum((np.arange(size) / (size - 1)) ** 2, ALPHA_MIN)
    M, A = np.meshgrid(mu, al, indexing="ij")
    t = directional_albedo(M.ravel(), A.ravel(), nodes).reshape(size, size)
    t.setflags(write=False)
    return t


def dfg_lookup(table: np.ndarray, mu, alpha):
    """Bilinear lookup of a DFG table (:func:`dfg_table` layout) at N.V ``mu`` and alpha ``alpha``."""
    n = table.shape[0]
    mu = np.clip(np.asarray(mu, np.float64), MU_MIN, 1.0)
    r = np.clip(np.sqrt(np.asarray(alpha, np.float64)), 0.0, 1.0)
    q0 = np.sqrt(MU_MIN)
    x = (np.sqrt(mu) - q0) / (1.0 - q0) * (n - 1)
    y = r * (n - 1)
    x0 = np.clip(np.floor(x).astype(np.int64), 0, n - 2)
    y0 = np.clip(np.floor(y).astype(np.int64), 0, n - 2)
    fx, fy = x - x0, y - y0
    return ((1 - fx) * (1 - fy) * table[x0, y0] + fx * (1 - fy) * table[x0 + 1, y0]
            + (1 - fx) * fy * table[x0, y0 + 1] + fx * fy * table[x0 + 1, y0 + 1])
