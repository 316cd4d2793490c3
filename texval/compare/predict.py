"""Analytic expectations next to the measurements: critical bias and aliasing.

Both are computed per receiver pixel from the reference's geometry (its
surface points and geometric normals) and the shadow map's fitted
projection, so they describe the same pixels the metrics score.
"""

from __future__ import annotations

import numpy as np

from texval.conventions import any_perpendicular, look_at_matrix
from texval.rasterized.lightspace import CUBE_DIRS, CUBE_UPS, LightView, cube_face

#: acne_rate target defining the critical bias (results contract).
ACNE_TARGET = 0.001

PREDICTION_FORMULA = (
    "Across one texel of world width t (texel_world at x), a planar receiver's light-space depth changes by "
    "A = t |n.u| / |n.l| * (l.a) along the map's grid axis u and C = t |n.v| / |n.l| * (l.a) along v (n the "
    "geometric normal, l the light direction at x, a the depth axis; l.a = 1 for point and directional lights). "
    "With nearest sampling the pixel sits at a uniformly distributed offset (du, dv) in [-1/2, 1/2]^2 texels from "
    "the texel centre whose depth is stored, so w - w' = A du + C dv and acne needs bias < w - w'. The predicted "
    "acne rate at bias b is the mean over acne-eligible receivers of P(A du + C dv > b) (a trapezoidal "
    "distribution), and predicted_critical_bias is the smallest b where it falls to 0.001. Its worst case "
    "(A + C) / 2 is the planar-receiver bound t tan(theta) / 2 (Isidoro 2006) with the grid's orientation kept, "
    "the depth difference that the adaptive depth bias of Dou et al. 2014 removes. Given for filter 'none' without "
    "slope bias or normal offset."
)


def _map_axes(lv: LightView, light, points_rel: np.ndarray):
    """Per-pixel map grid axes u, v and depth axis a (unit vectors), shape (..., 3) each."""
    if lv.type == "point":
        d = points_rel - lv.position
        face = cube_face(d)
        u = np.empty_like(d)
        v = np.empty_like(d)
        a = np.empty_like(d)
        for f in range(6):
            m = face == f
            fwd = CUBE_DIRS[f]
            up = CUBE_UPS[f]
            u[m], v[m], a[m] = np.cross(fwd, up), up, fwd
        return u, v, a
    axis = lv.axis
    view = look_at_matrix(np.zeros(3), axis, any_perpendicular(axis))
    shape = points_rel.shape
    return (
        np.broadcast_to(view[0, :3], shape),
        np.broadcast_to(view[1, :3], shape),
        np.broadcast_to(axis, shape),
    )


def depth_slopes(lv: LightView, light, points_rel: np.ndarray, normals: np.ndarray, texel: np.ndarray):
    """Depth change of a planar receiver across one texel along the map's u and v axes.

    Parameters
    ----------
    lv : LightView
        The fitted map projection (camera-relative).
    light : Light
    points_rel : ndarray, shape (..., 3)
        Camera-relative receiver positions (float64).
    normals : ndarray, shape (..., 3)
        Geometric normals (unit).
    texel : ndarray, shape (...)
        texel_world at each point, metres.

    Returns
    -------
    A, C : ndarray, shape (...)
        Metres of light-space depth per texel along u and along v (>= 0).

    References
    ----------
    .. [1] Isidoro, J. "Shadow mapping: GPU-based tips and techniques", GDC 2006.
    .. [2] Dou, H. et al. "Adaptive depth bias for shadow maps", JCGT 3(4), 2014.
    """
    if lv.type == "directional":
        l = np.broadcast_to(-light.direction, points_rel.shape)
    else:
        l = lv.position - points_rel
        l = l / np.linalg.norm(l, axis=-1, keepdims=True)
    u, v, a = _map_axes(lv, light, points_rel)
    n = normals.astype(np.float64)
    nl = np.maximum(np.abs(np.einsum("...c,...c->...", n, l)), 1e-12)
    scale = np.abs(np.einsum("...c,...c->...", l, a)) if lv.type == "spot" else 1.0
    A = texel * np.abs(np.einsum("...c,...c->...", n, u)) / nl * scale
    C = texel * np.abs(np.einsum("...c,...c->...", n, v)) / nl * scale
    return A, C


def critical_bias_map(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Worst-case bias per pixel, (A + C) / 2 metres: above it the pixel can never self-shadow."""
    return 0.5 * (A + C)


def acne_probability(A: np.ndarray, C: np.ndarray, b: float) -> np.ndarray:
    """P(A du + C dv > b) for du, dv uniform on [-1/2, 1/2] (b >= 0): the chance of acne at bias b."""
    hi = np.maximum(A, C)
    lo = np.minimum(A, C)
    out = np.zeros(np.broadcast(A, C).shape)
    top = (hi - lo) / 2.0
    edge = (hi + lo) / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = 0.5 - b / hi
        quad = (edge - b) ** 2 / (2.0 * hi * lo)
    out = np.where(b < top, lin, np.where(b < edge, np.where(lo > 0, quad, 0.0), 0.0))
    return np.clip(np.nan_to_num(out), 0.0, 0.5)


def predicted_acne_rate(A: np.ndarray, C: np.ndarray, eligible: np.ndarray, b: float) -> float:
    """Mean acne probability over the eligible pixels at bias b."""
    a, c = A[eligible], C[eligible]
    ok = np.isfinite(a) & np.isfinite(c)
    if not ok.any():
        return 0.0
    return float(acne_probability(a[ok], c[ok], b).mean())


def predicted_critical_bias(A: np.ndarray, C: np.ndarray, eligible: np.ndarray, target: float = ACNE_TARGET) -> float | None:
    """Smallest bias whose predicted acne rate is at most ``target``; None without eligible pixels."""
    a, c = A[eligible], C[eligible]
    ok = np.isfinite(a) & np.isfinite(c)
    if not ok.any():
        return None
    a, c = a[ok], c[ok]
    lo, hi = 0.0, float(np.max(0.5 * (a + c))) + 1e-12
    if acne_probability(a, c, 0.0).mean() <= target:
        return 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if acne_probability(a, c, mid).mean() <= target:
            hi = mid
        else:
            lo = mid
    return hi


def map_coordinates(lv: LightView, points_rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shadow-map coordinates in [0, 1] of camera-relative points, and the map face.

    Returns
    -------
    uv : ndarray, shape (..., 2)
    face : ndarray, shape (...), int
        0 for spot/directional maps, the cube face for point lights.
    """
    p = np.concatenate([points_rel, np.ones(points_rel.shape[:-1] + (1,))], axis=-1)
    if lv.type == "point":
        face = cube_face(points_rel - lv.position)
        uv = np.empty(points_rel.shape[:-1] + (2,))
        for f in range(6):
            m = face == f
            c = p[m] @ lv.view_proj[f].T
            uv[m] = c[:, :2] / c[:, 3:4] * 0.5 + 0.5
        return uv, face
    c = p @ lv.view_proj[0].T
    return c[..., :2] / c[..., 3:4] * 0.5 + 0.5, np.zeros(points_rel.shape[:-1], int)


def aliasing_map(lv: LightView, points_rel: np.ndarray, object_id: np.ndarray, resolution: int) -> np.ndarray:
    """Lloyd's aliasing factor m(x) = 1 / (R sigma_min(d(u,v)/d(x,y))) per pixel.

    The Jacobian of the map coordinates (u, v) in [0, 1] with respect to
    the image coordinates (x, y) in pixels comes from central differences
    (one-sided at discontinuities) between neighbouring pixels that see the
    same object and, for cube maps, the same face. m > 1 means one shadow
    texel covers more than one image pixel: blocky shadows.

    Parameters
    ----------
    points_rel : ndarray, shape (H, W, 3)
        Camera-relative surface points (NaN where nothing is seen).
    object_id : ndarray, shape (H, W)
    resolution : int

    Returns
    -------
    ndarray, shape (H, W), float64
        NaN where it cannot be computed.

    References
    ----------
    .. [1] Lloyd, D. B. et al. "Warping and partitioning for low error shadow
       maps", EGSR 2006; Lloyd, D. B. et al. "Logarithmic perspective shadow
       maps", ACM TOG 27(4), 2008.
    """
    valid = object_id >= 0
    p = np.where(valid[..., None], points_rel, 0.0)
    uv, face = map_coordinates(lv, p)
    key = np.where(valid, object_id * 8 + face, -1)

    def deriv(axis):
        fwd = np.full(uv.shape, np.nan)
        bwd = np.full(uv.shape, np.nan)
        sl_a = [slice(None)] * 2
        sl_b = [slice(None)] * 2
        sl_a[axis] = slice(1, None)
        sl_b[axis] = slice(None, -1)
        same = (key[tuple(sl_a)] == key[tuple(sl_b)]) & (key[tuple(sl_a)] >= 0)
        diff = uv[tuple(sl_a)] - uv[tuple(sl_b)]
        diff[~same] = np.nan
        fwd[tuple(sl_b)] = diff
        bwd[tuple(sl_a)] = diff
        both = np.stack([fwd, bwd])
        with np.errstate(invalid="ignore"):
            out = np.nanmean(both, axis=0) if np.isfinite(both).any() else fwd
        return out

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        dx = deriv(1)  # d(u,v)/dx (columns)
        dy = -deriv(0)  # rows grow downward; y up
    a, c = dx[..., 0], dx[..., 1]
    b, d = dy[..., 0], dy[..., 1]
    # singular values of [[a, b], [c, d]]
    s1 = a * a + b * b + c * c + d * d
    s2 = np.sqrt(np.maximum((a * a + b * b - c * c - d * d) ** 2 + 4 * (a * c + b * d) ** 2, 0.0))
    sigma_min = np.sqrt(np.maximum((s1 - s2) / 2.0, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        m = 1.0 / (resolution * sigma_min)
    m[~valid | ~np.isfinite(m)] = np.nan
    return m
