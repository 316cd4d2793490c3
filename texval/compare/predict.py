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


class AcnePrediction:
    """The predicted acne rate as a function of bias, evaluated in O(log N) per bias.

    The rate at bias b is the mean over N pixels of the piecewise function
    :func:`acne_probability`: 1/2 - b/hi below (hi - lo)/2, then
    (edge - b)^2 / (2 hi lo) up to edge = (hi + lo)/2, then 0. Sorting the
    pixels by both breakpoints and keeping suffix sums of 1/hi, k, e k and
    e^2 k (k = 1 / (2 hi lo)) gives every b's mean exactly, without
    evaluating every pixel at every bias. Pixels with lo < 1e-6 hi are
    treated as lo = 0 (a purely linear ramp): the quadratic piece is then
    narrower than a millionth of the ramp.

    Parameters
    ----------
    A, C : ndarray
        Depth change per texel along the map axes (:func:`depth_slopes`).
    eligible : ndarray of bool
        The acne-eligible receiver pixels.
    """

    def __init__(self, A: np.ndarray, C: np.ndarray, eligible: np.ndarray):
        a = np.asarray(A, np.float64)[eligible]
        c = np.asarray(C, np.float64)[eligible]
        ok = np.isfinite(a) & np.isfinite(c)
        a, c = a[ok], c[ok]
        self.n = a.size
        hi = np.maximum(a, c)
        lo = np.minimum(a, c)
        lo = np.where(lo < 1e-6 * hi, 0.0, lo)
        top = (hi - lo) / 2.0
        edge = (hi + lo) / 2.0
        self.max_edge = float(edge.max()) if self.n else 0.0
        with np.errstate(divide="ignore"):
            inv_hi = np.where(hi > 0, 1.0 / hi, 0.0)
            k = np.where((lo > 0) & (hi > 0), 1.0 / (2.0 * hi * lo), 0.0)
        zero = hi <= 0  # flat towards the light: never acne at b >= 0
        top = np.where(zero, -np.inf, top)
        edge = np.where(zero, -np.inf, edge)

        def suffix(order, *vals):
            m = np.stack(vals)[:, order[::-1]]
            cs = np.cumsum(m, axis=1)[:, ::-1]
            return list(np.concatenate([cs, np.zeros((len(vals), 1))], axis=1))

        e = np.where(np.isfinite(edge), edge, 0.0)
        ot = np.argsort(top, kind="stable")
        self.o_top = top[ot]
        self.s_top_half, self.s_top_invhi, self.s_top_k, self.s_top_ek, self.s_top_eek = suffix(
            ot, np.full(self.n, 0.5), inv_hi, k, e * k, e * e * k
        )
        oe = np.argsort(edge, kind="stable")
        self.o_edge = edge[oe]
        self.s_edge_k, self.s_edge_ek, self.s_edge_eek = suffix(oe, k, e * k, e * e * k)

    def rate(self, b: float) -> float:
        """Predicted acne rate at bias ``b`` (metres, >= 0)."""
        if self.n == 0:
            return 0.0
        b = max(float(b), 0.0)
        it = int(np.searchsorted(self.o_top, b, side="right"))  # pixels with top > b start here
        ie = int(np.searchsorted(self.o_edge, b, side="right"))
        linear = self.s_top_half[it] - b * self.s_top_invhi[it]
        k = self.s_edge_k[ie] - self.s_top_k[it]
        ek = self.s_edge_ek[ie] - self.s_top_ek[it]
        eek = self.s_edge_eek[ie] - self.s_top_eek[it]
        quad = eek - 2.0 * b * ek + b * b * k
        return float(min(max((linear + max(quad, 0.0)) / self.n, 0.0), 0.5))

    def critical(self, target: float = ACNE_TARGET) -> float | None:
        """Smallest bias with predicted rate <= ``target`` (bisection to 1e-9 relative)."""
        if self.n == 0:
            return None
        if self.rate(0.0) <= target:
            return 0.0
        lo, hi = 0.0, self.max_edge + 1e-12
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if self.rate(mid) <= target:
                hi = mid
            else:
                lo = mid
            if hi - lo <= 1e-9 * hi:
                break
        return hi


def predicted_acne_rate(A: np.ndarray, C: np.ndarray, eligible: np.ndarray, b: float) -> float:
    """Mean acne probability over the eligible pixels at bias b (direct evaluation)."""
    a, c = A[eligible], C[eligible]
    ok = np.isfinite(a) & np.isfinite(c)
    if not ok.any():
        return 0.0
    return float(acne_probability(a[ok], c[ok], b).mean())


def predicted_critical_bias(A: np.ndarray, C: np.ndarray, eligible: np.ndarray, target: float = ACNE_TARGET) -> float | None:
    """Smallest bias whose predicted acne rate is at most ``target``; None without eligible pixels."""
    return AcnePrediction(A, C, eligible).critical(target)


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
    the image coordinates (x, y) in pixels comes from one-sided differences
    (forward, or backward at the last pixel of a surface) between
    neighbouring pixels that see the same object and, for cube maps, the
    same face. m > 1 means one shadow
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
        # forward difference where the next pixel sees the same surface, else backward
        n = uv.shape[axis]
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(0, n - 1), slice(1, n)
        lo, hi = tuple(lo), tuple(hi)
        diff = uv[hi] - uv[lo]
        same = (key[hi] == key[lo]) & (key[lo] >= 0)
        out = np.full(uv.shape, np.nan)
        fwd = out[lo]
        np.copyto(fwd, diff, where=same[..., None])
        bwd = out[hi]
        np.copyto(bwd, diff, where=(same & ~np.isfinite(bwd[..., 0]))[..., None])
        return out

    dx = deriv(1)  # d(u, v) / dx (columns)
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


def predicted_critical_bias_for(scene, ref_frame, light_index: int, resolution: int) -> float | None:
    """Predicted critical bias of one light's plain map (filter none) at ``resolution``, from the reference alone.

    The map is fitted as the rasterizer fits it (:mod:`texval.rasterized.lightspace`),
    except that a directional window is fitted to the reference's visible
    light-facing points instead of the rasterizer's G-buffer (the same
    points to 1e-4 m), so no GL context is needed. The texel width at each
    receiver is :meth:`LightView.texel_world`; the rest is
    :class:`AcnePrediction` over the acne-eligible receivers, as in a sweep
    unit. None when the light has no eligible receiver.
    """
    from texval.compare.shadow import BOUNDARY_MARGIN_PX, boundary_distance
    from texval.conventions import rebase
    from texval.rasterized.lightspace import fit_directional, fit_point, fit_spot

    light = scene.lights[light_index]
    lf = ref_frame.light(light_index)
    origin = scene.camera.position
    valid = ref_frame.object_id >= 0
    pos_rel = rebase(np.where(valid[..., None], ref_frame.position, 0.0), origin).astype(np.float64)
    allv = np.concatenate([o.mesh.vertices for o in scene.objects]) - origin
    if light.type == "spot":
        lv = fit_spot(light, origin, allv)
    elif light.type == "point":
        lv = fit_point(light, origin, allv)
    else:
        casters = [o for o in scene.objects if o.casts_shadows]
        cv = np.concatenate([o.mesh.vertices for o in casters]) - origin if casters else allv
        facing = valid & (np.einsum("hwc,c->hw", np.nan_to_num(ref_frame.normal).astype(np.float64), -light.direction) > 0)
        lv = fit_directional(light, cv, pos_rel[facing], resolution)
    texel = lv.texel_world(pos_rel, resolution)
    A, C = depth_slopes(lv, light, pos_rel, np.nan_to_num(ref_frame.normal), texel)
    vref = lf.visibility > 0.5
    eligible = lf.receivers & vref & (boundary_distance(vref, mask=lf.receivers, reach=BOUNDARY_MARGIN_PX) > BOUNDARY_MARGIN_PX)
    return AcnePrediction(A, C, eligible).critical(ACNE_TARGET)


# -- the acne prediction per bias mode (issue 14) --------------------------------

#: Steps of the depth formats' window depth: d24 fixed point, d32f float32
#: (relative: one unit in the last place at 1, the coarsest step in [0, 1]).
DEPTH_STEPS = {"d24": 2.0**-24, "d32f": 2.0**-24}


def signed_depth_slopes(lv: LightView, light, points_rel: np.ndarray, normals: np.ndarray, texel: np.ndarray):
    """Signed depth change of the plane with normal ``normals`` across one texel along the map's u and v axes.

    Same geometry as :func:`depth_slopes` (whose values are the absolute
    values of these), with the sign kept: ``a = t (n.u) / (n.l) (l.a)``.

    Returns
    -------
    a, c : ndarray, shape (...)
        Metres of light-space depth per texel along u and v.
    """
    if lv.type == "directional":
        l = np.broadcast_to(-light.direction, points_rel.shape)
    else:
        l = lv.position - points_rel
        l = l / np.linalg.norm(l, axis=-1, keepdims=True)
    u, v, a = _map_axes(lv, light, points_rel)
    n = normals.astype(np.float64)
    nl = np.einsum("...c,...c->...", n, l)
    nl = np.where(np.abs(nl) < 1e-12, 1e-12, nl)
    scale = np.abs(np.einsum("...c,...c->...", l, a)) if lv.type == "spot" else 1.0
    return (texel * np.einsum("...c,...c->...", n, u) / nl * scale,
            texel * np.einsum("...c,...c->...", n, v) / nl * scale)


def depth_quantum(lv: LightView, points_rel: np.ndarray, depth_format: str = "d24") -> np.ndarray:
    """One step of the stored depth, in metres of light-space depth at ``points_rel``.

    directional: ``(far - near) step``; point: ``far step`` (distance / far
    is stored); spot: the hyperbolic window depth's step ``dw/dz step`` with
    ``dw/dz = w^2 (far - near) / (far near)``.
    """
    step = DEPTH_STEPS[depth_format]
    if lv.type == "directional":
        return np.full(points_rel.shape[:-1], (lv.far - lv.near) * step)
    if lv.type == "point":
        return np.full(points_rel.shape[:-1], lv.far * step)
    w = (points_rel - lv.position) @ lv.axis
    return w * w * (lv.far - lv.near) / (lv.far * lv.near) * step


def bias_mode_slopes(mode: str, lv: LightView, light, points_rel, geometric_normals, shading_normals, texel):
    """The per-texel depth slopes (A, C) whose sub-texel error a bias mode leaves uncorrected.

    The acne model of :class:`AcnePrediction` (w - w' = A du + C dv with du,
    dv uniform in [-1/2, 1/2]) applies to each mode with its residual slopes:

    ``constant``
        :func:`depth_slopes` of the surface (geometric normal): the whole
        slope.
    ``receiver-plane``
        0: the plane is the rasterized triangle's, which holds the stored
        depth exactly within a facet. The residual is then the depth
        quantum (:func:`depth_quantum`) and, on curved meshes, the change
        of facet between the receiver and the tap's texel centre, which
        this per-pixel model leaves out.
    ``adaptive``
        ``|a_geometric - a_shading|`` and likewise along v: the tangent
        plane of the interpolated normal against the facet's plane, the
        residual of Dou et al.'s extrapolation (0 on flat-shaded surfaces).

    Parameters
    ----------
    mode : {"constant", "receiver-plane", "adaptive"}
    lv : LightView
    light : Light
    points_rel : ndarray, shape (..., 3)
        Camera-relative receiver points.
    geometric_normals, shading_normals : ndarray, shape (..., 3)
        The reference's geometric normals and the raster's interpolated
        normals at the same pixels.
    texel : ndarray, shape (...)
        texel_world, metres.

    Returns
    -------
    A, C : ndarray, shape (...), metres per texel, >= 0.

    References
    ----------
    .. [1] Isidoro, J. "Shadow mapping: GPU-based tips and techniques", GDC 2006.
    .. [2] Dou, H. et al. "Adaptive depth bias for shadow maps", JCGT 3(4), 2014.
    """
    if mode == "constant":
        return depth_slopes(lv, light, points_rel, geometric_normals, texel)
    if mode == "receiver-plane":
        z = np.zeros(np.shape(texel))
        return z, z.copy()
    if mode == "adaptive":
        ag, cg = signed_depth_slopes(lv, light, points_rel, geometric_normals, texel)
        n_s = shading_normals.astype(np.float64)
        n_s = n_s / np.maximum(np.linalg.norm(n_s, axis=-1, keepdims=True), 1e-12)
        a_s, c_s = signed_depth_slopes(lv, light, points_rel, n_s, texel)
        return np.abs(ag - a_s), np.abs(cg - c_s)
    raise ValueError(f"bias mode must be constant, receiver-plane or adaptive, got {mode!r}")


def predicted_critical_bias_mode(mode: str, lv: LightView, light, points_rel, geometric_normals, shading_normals, texel,
                                 eligible, depth_format: str = "d24", target: float = ACNE_TARGET):
    """Predicted critical bias of a bias mode: the residual slopes' critical bias plus half a depth step.

    The stored depth is rounded to its format's step, so a residual of half a
    step remains where the slopes leave none (receiver-plane on a plane);
    the 99.9th percentile of the step over the eligible pixels is used.
    None without eligible pixels.

    For receiver-plane and adaptive this is a lower bound, not a
    prediction: on ``grazing`` (filter none) it gives 4.0e-7 m at 1024 and
    2048 texels where the measured critical bias is 1.2e-5 to 2.6e-5 m (30
    to 65 times more; the float32 plane reconstruction from screen-space
    derivatives, which the model leaves out). The sweep reports those modes
    as not predicted (``prediction`` of its summary entries).
    """
    A, C = bias_mode_slopes(mode, lv, light, points_rel, geometric_normals, shading_normals, texel)
    crit = AcnePrediction(A, C, eligible).critical(target)
    if crit is None:
        return None
    q = depth_quantum(lv, points_rel, depth_format)[eligible]
    q = q[np.isfinite(q)]
    return float(crit + (0.5 * np.quantile(q, 0.999) if q.size else 0.0))
