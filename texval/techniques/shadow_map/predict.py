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


def _uv_derivatives(lv: LightView, points_rel: np.ndarray, object_id: np.ndarray):
    """d(u, v)/dx and d(u, v)/dy (y up) per pixel, shape (H, W, 2) each, map coordinates in [0, 1].

    Forward differences where the next pixel sees the same object and face,
    else backward; NaN where neither does.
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

    return deriv(1), -deriv(0)  # columns; rows grow downward, y up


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
    dx, dy = _uv_derivatives(lv, points_rel, object_id)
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


def predicted_critical_bias_for(scene, ref_frame, light_index: int, resolution: int, mode: str = "constant") -> float | None:
    """Predicted critical bias of one light's plain map (filter none) at ``resolution``, from the reference alone.

    ``mode`` ``receiver-plane`` or ``adaptive``: the float32 residual alone
    (:func:`residual_sigma`, :class:`ResidualPrediction` with A = C = 0),
    the flat-facet floor of the mode (the shading-normal slopes of adaptive
    need the raster's interpolated normals).

    The map is fitted as the rasterizer fits it (:mod:`texval.rasterized.lightspace`),
    except that a directional window is fitted to the reference's visible
    light-facing points instead of the rasterizer's G-buffer (the same
    points to 1e-4 m), so no GL context is needed. The texel width at each
    receiver is :meth:`LightView.texel_world`; the rest is
    :class:`AcnePrediction` over the acne-eligible receivers, as in a sweep
    unit. None when the light has no eligible receiver.
    """
    from texval.compare.shadow import metric_sets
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
    vref = lf.visibility > 0.5
    eligible = metric_sets(vref, mask=lf.receivers)["acne"]
    if mode != "constant":
        sigma = residual_sigma(mode, lv, light, pos_rel, np.nan_to_num(ref_frame.normal), ref_frame.object_id, resolution)
        zero = np.zeros(sigma.shape)
        return ResidualPrediction(zero, zero, sigma, eligible).critical(ACNE_TARGET)
    A, C = depth_slopes(lv, light, pos_rel, np.nan_to_num(ref_frame.normal), texel)
    return AcnePrediction(A, C, eligible).critical(ACNE_TARGET)


# -- the acne prediction per bias mode ------------------------------------------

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
        depth exactly within a facet. What remains is float32 rounding
        (:func:`residual_sigma`, combined with these slopes by
        :class:`ResidualPrediction`) and, on curved meshes, the change of
        facet between the receiver and the tap's texel centre, which this
        per-pixel model leaves out.
    ``adaptive``
        ``|a_geometric - a_shading|`` and likewise along v: the tangent
        plane of the interpolated normal against the facet's plane, the
        residual of Dou et al.'s extrapolation (0 on flat-shaded surfaces).
        On smooth meshes it over-predicts the measured critical bias 4 to
        14 times (spot_cube's sphere: 2.0e-3 / 9.9e-4 m predicted at 1024
        / 2048 texels, 2.5e-4 m measured at both), and the measured value
        does not shrink with the texel as this term does: the sweep does
        not claim a prediction there
        (:func:`texval.techniques.shadow_map.sweep.mode_prediction_scope`).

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
                                 eligible, depth_format: str = "d24", target: float = ACNE_TARGET, *,
                                 object_id=None, resolution: int | None = None):
    """Predicted critical bias of a bias mode (filter none), from the reference's geometry.

    ``constant``: :class:`AcnePrediction` of the surface's slopes (as
    :func:`predicted_critical_bias_for`). ``receiver-plane`` and
    ``adaptive``: :class:`ResidualPrediction` of the slopes the mode leaves
    (:func:`bias_mode_slopes`) and the float32 residual
    (:func:`residual_sigma`, which needs ``object_id`` and ``resolution``
    and image-shaped inputs). None without eligible pixels.

    Measured against predicted (``texval sweep grazing --out G --bias
    log:1e-6:0.1:61 --resolution 1024,2048 --bias-mode
    constant,receiver-plane,adaptive``, filter none), metres:

    - grazing, 1024 texels: receiver-plane 2.61e-5 / 2.27e-5, adaptive
      2.15e-5 / 1.99e-5;
    - grazing, 2048 texels: receiver-plane 2.15e-5 / 1.86e-5, adaptive
      1.21e-5 / 1.99e-5

    (constant: 0.0681 / 0.0662 and 0.0383 / 0.0331). Receiver-plane on
    ``spot_cube`` (``--bias log:1e-7:1e-3:41``): 3.98e-6 / 3.92e-6 (1024),
    3.16e-6 / 3.73e-6 (2048); on ``point_ring`` (a cube map) 1.26e-5 /
    8.53e-6 and 7.94e-6 / 8.23e-6; on ``directional_cube`` 3.16e-6 / 5.88e-6
    and 3.16e-6 / 5.02e-6 (ratios 0.54 and 0.63: the model is high there;
    its gradient term adds 1.3e-6 / 0.5e-6 to the 4.55e-6 of the others).
    On grazing's floor the measured residual is 6-8e-6 m RMS (the model's
    6.0-7.1e-6): the receiver point's interpolation error along n (1.2
    ulps of its y RMS, 5.8e-7 m) times 1/cos(84 deg) = 9.6, and the stored
    depth's, 2.8e-6 m RMS about a per-triangle offset of -3.8e-6 m at 1024
    texels and +4.5e-6 m at 2048. The offset is a draw of the depth pass's
    roundings that the model (zero mean) cannot know; it is why adaptive's
    critical bias halves from 1024 to 2048 texels while the prediction
    stays (ratio 0.61).
    """
    A, C = bias_mode_slopes(mode, lv, light, points_rel, geometric_normals, shading_normals, texel)
    if mode == "constant":
        return AcnePrediction(A, C, eligible).critical(target)
    if object_id is None or resolution is None:
        raise ValueError("predicted_critical_bias_mode needs object_id and resolution for receiver-plane and adaptive")
    sigma = residual_sigma(mode, lv, light, points_rel, geometric_normals, object_id, resolution, depth_format)
    return ResidualPrediction(A, C, sigma, eligible).critical(target)


# -- the float32 residual of receiver-plane and adaptive -----------------------

#: Unit roundoff of float32 (round to nearest): a rounded result is within half
#: a unit in the last place, np.spacing(x) / 2, of the exact one.
FP32_U = 2.0**-24
#: Roundings of one perspective-correct interpolated attribute (per pixel): the
#: plane of a / w (2 products, 2 sums), the plane of 1 / w (2 products, 2 sums),
#: the reciprocal and the final product.
K_INTERP = 10
#: Roundings of a vertex's clip-space x (or y): 3 products and 3 sums of
#: M v (the product with v_w = 1 is exact), taken at the spacing of an NDC
#: value in [1/2, 1), 2^-24 (smaller values round finer, vertices outside the
#: map coarser); then the viewport's x_ndc + 1, at the spacing of a value in
#: [1, 2), 2^-23. In texels (x R / 2) these are R 2^-25 and R 2^-24.
K_CLIP = 6
#: Roundings of the adaptive mode's unprojection ``light_vp_inv * vec4(ndc, z, 1)``
#: per component: 2 products (the products with -1 or 0 and with 1 are exact) and
#: 3 sums, plus the division by q.w.
K_UNPROJECT = 6
#: Per-pixel roundings of an interpolated attribute that differ between two
#: neighbouring pixels of the same triangle (the plane coefficients are shared,
#: so only the final product differs): what dFdx / dFdy of the receiver point
#: carry, the receiver-plane mode's gradient.
K_DERIVATIVE = 1
#: Midpoint cells per axis of the sub-texel offset when slopes and rounding combine (ResidualPrediction).
RESIDUAL_CELLS = 8

RESIDUAL_FORMULA = (
    "receiver-plane and adaptive: w_ref - w' = A du + C dv + e per pixel, A, C the slopes the mode leaves "
    "(bias_mode_slopes: 0 on flat facets, the shading-normal tilt for adaptive), e ~ N(0, sigma^2) the float32 "
    "residual (residual_sigma): the interpolated receiver point off its plane, amplified by (d.a) / |n.d|, the "
    "depth pass's vertex window coordinates times the surface's depth slope per texel, the stored depth's step, "
    "the adaptive unprojection of the texel centre and the receiver-plane gradient from screen derivatives. "
    "Each rounding is uniform within half a unit in the last place (variance spacing^2 / 12), independent."
)


def fp32_spacing(x) -> np.ndarray:
    """The float32 unit in the last place at |x| (float64 result)."""
    return np.spacing(np.abs(np.asarray(x, np.float64)).astype(np.float32)).astype(np.float64)


def _ray_dirs(lv: LightView, light, points_rel: np.ndarray) -> np.ndarray:
    """Unit direction of the light's ray through each point (from the light)."""
    if lv.type == "directional":
        return np.broadcast_to(np.asarray(light.direction, np.float64), points_rel.shape)
    d = points_rel - lv.position
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)


def map_jacobian(lv: LightView, points_rel: np.ndarray, object_id: np.ndarray, resolution: int) -> np.ndarray:
    """d(map texels) / d(image pixels) per pixel, shape (H, W, 2, 2) (columns: x, y up), NaN where unknown.

    One-sided differences between neighbouring pixels of the same object and
    face, as :func:`aliasing_map` takes them.
    """
    dx, dy = _uv_derivatives(lv, points_rel, object_id)
    return np.stack([dx, dy], axis=-1) * resolution


def residual_sigma(mode: str, lv: LightView, light, points_rel: np.ndarray, normals: np.ndarray, object_id: np.ndarray,
                   resolution: int, depth_format: str = "d24") -> np.ndarray:
    """Standard deviation of the float32 residual of ``w_ref - w'`` per pixel (metres), from the reference's geometry.

    Every term is a sum of independent roundings, each uniform within half a
    unit in the last place of the rounded value (variance ``spacing^2 / 12``,
    :func:`fp32_spacing`), propagated to light-space depth at the texel
    centre. With n the geometric normal, d the light's ray direction and a
    the depth axis (d = a for a directional light), a plane shifted by delta
    along n has, at a fixed texel centre, its depth shifted by
    ``g delta`` with ``g = (d.a) / |n.d|``: 1 / cos(theta) for a directional
    light, 9.6 on ``grazing``.

    point (both modes)
        The receiver point is a perspective-correct interpolated float32
        attribute (:data:`K_INTERP` roundings per coordinate at the spacing
        of that coordinate); the plane goes through it, so its error along n
        reaches the depth times g.
    map (both modes)
        The stored depth is the depth pass's plane through the caster's
        vertices, placed at window coordinates rounded in the clip transform
        and the viewport (:data:`K_CLIP` roundings at R 2^-25 texels, one at
        R 2^-24); a window shift s of the vertices moves the stored depth by
        s times the surface's depth slope per texel, ``t sqrt(1 - (n.d)^2)
        / |n.d| (d.a)``, independent of R (the slope halves as R doubles,
        the spacing doubles). A cube map's depth pass computes the distance
        from the interpolated position at the texel centre, which the same
        shift moves. Plus the depth format's step (uniform rounding).
    unprojection (adaptive)
        The ray through the texel centre: ``light_vp_inv * vec4(ndc, z, 1)``
        (:data:`K_UNPROJECT` roundings per component at the spacing of the
        result). Directional: the ray's origin o on the near plane moves the
        depth by ``(a - n (d.a) / (n.d)) . delta_o``. Spot: the point at
        NDC z = 0 (light depth 2 far near / (far + near)) moves the ray's
        direction by ``(I - d d^T) delta_q / |q - light|``, the depth by
        ``|p - light| (a - n (d.a) / (n.d)) . delta_d``.
    gradient (receiver-plane)
        dFdx, dFdy of the receiver point differ from the exact steps by the
        final rounding of each of the two interpolated values
        (:data:`K_DERIVATIVE`; the shared plane coefficients cancel), along
        n. The plane's tilt error reaches the texel centre over its offset
        in pixels, ``J^-1 (du, dv)`` with J = d(texels)/d(pixels)
        (:func:`map_jacobian`) and (du, dv) uniform in the texel: mean
        square ``|J^-1|_F^2 / 12``.

    Left out: the float32 arithmetic of the plane's evaluation (a few
    spacings of the depth, not amplified by g; receiver-plane's rounded map
    coordinate of the receiver, 1e-6 m RMS on grazing in a float32
    emulation of the shader), the clipping of triangles
    (more roundings of the same size as the clip transform's) and any
    correlation between pixels (the setup's shared coefficients make the
    point term a smooth field over a triangle, so the measured tail is
    shorter than the normal model's). Cube maps (point lights): the depth
    axis is the ray itself (d.a = 1; the map stores the distance), and
    adaptive has no unprojection (the texel centre's direction is built
    from face coordinates, a rounding at the spacing of 1, not amplified).

    Measured on ``grazing``'s floor (84 degrees, camera-relative y = -6.5 m,
    where a float32 ulp is 4.8e-7 m), against the raster's G-buffer and
    taps: the interpolated point's offset along n is 1.21 ulps RMS (the
    model: sqrt(K_INTERP / 12) = 0.91), so the point term is 5.6e-6 m
    (model 4.2e-6); the stored depth is off by 2.8e-6 m RMS about a
    per-triangle offset of -3.8e-6 m (1024 texels) and +4.5e-6 m (2048),
    4.8-5.2e-6 m RMS in all (model 3.7e-6 at both); the tap residual
    w_ref - w' is 6.3-7.9e-6 m RMS (model 6.0-7.1e-6). A float32 emulation
    of the adaptive shader on the G-buffer's points reproduces w_ref to 1.3e-6
    m at the 99.9th percentile (its error: 1.6e-5), the point term the largest.

    Parameters
    ----------
    points_rel, normals : ndarray, shape (H, W, 3)
        Camera-relative reference points (float64) and geometric normals.
    object_id : ndarray, shape (H, W)
    resolution : int
    depth_format : str

    Returns
    -------
    ndarray, shape (H, W), metres (NaN where nothing is seen).

    References
    ----------
    .. [1] Higham, N. J. "Accuracy and Stability of Numerical Algorithms",
       2nd ed., SIAM 2002, sections 2.2 (the model of rounding) and 2.8
       (statistical error analysis: independent roundings add in variance).
    .. [2] Goldberg, D. "What every computer scientist should know about
       floating-point arithmetic", ACM Computing Surveys 23(1), 1991.
    .. [3] Dou, H. et al. "Adaptive depth bias for shadow maps", JCGT 3(4), 2014.
    .. [4] Isidoro, J. "Shadow mapping: GPU-based tips and techniques", GDC 2006.
    """
    if mode not in ("receiver-plane", "adaptive"):
        raise ValueError(f"residual_sigma is for receiver-plane and adaptive, got {mode!r}")
    p = np.asarray(points_rel, np.float64)
    n = np.asarray(normals, np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    d = _ray_dirs(lv, light, p)
    # the depth axis: the spot axis or light direction; a cube map stores the distance along the ray itself
    a = d if lv.type == "point" else np.broadcast_to(np.asarray(lv.axis, np.float64), p.shape)
    nd_s = np.einsum("...c,...c->...", n, d)
    nd_s = np.where(np.abs(nd_s) < 1e-12, 1e-12, nd_s)
    nd = np.abs(nd_s)
    da = np.abs(np.einsum("...c,...c->...", d, a))
    g = da / nd
    sp_n2 = np.einsum("...c->...", (n * fp32_spacing(p)) ** 2)  # sum_i (n_i spacing(p_i))^2
    var = K_INTERP / 12.0 * sp_n2 * g**2
    # map: vertex window coordinates times the slope per texel
    texel = lv.texel_world(p, resolution)
    slope = texel * np.sqrt(np.maximum(1.0 - nd**2, 0.0)) / nd * da
    s_win2 = (K_CLIP * (resolution * FP32_U / 2) ** 2 + (resolution * FP32_U) ** 2) / 12.0
    var = var + s_win2 * slope**2 + depth_quantum(lv, p, depth_format) ** 2 / 12.0
    amp = a - n * (da / nd_s)[..., None]  # d(depth) / d(ray origin), per unit of origin shift
    if mode == "adaptive" and lv.type != "point":
        if lv.type == "directional":
            o = p - (np.einsum("...c,...c->...", p, a) - lv.near)[..., None] * a
            var = var + K_UNPROJECT / 12.0 * np.einsum("...c->...", (fp32_spacing(o) * amp) ** 2)
        else:
            w_mid = 2.0 * lv.far * lv.near / (lv.far + lv.near)
            qlen = w_mid / np.maximum(da, 1e-12)
            q = lv.position + d * qlen[..., None]
            dist = np.linalg.norm(p - lv.position, axis=-1)
            # (I - d d^T) amp, scaled by |p - light| / |q - light|
            v = amp - d * np.einsum("...c,...c->...", d, amp)[..., None]
            v = v * (dist / qlen)[..., None]
            var = var + K_UNPROJECT / 12.0 * np.einsum("...c->...", (fp32_spacing(q) * v) ** 2)
    elif mode == "receiver-plane":
        J = map_jacobian(lv, p, object_id, resolution)
        ok = np.all(np.isfinite(J), axis=(-2, -1))
        Jf = np.where(ok[..., None, None], J, np.eye(2))
        det = Jf[..., 0, 0] * Jf[..., 1, 1] - Jf[..., 0, 1] * Jf[..., 1, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_f2 = np.einsum("...ij->...", Jf**2) / det**2  # |J^-1|_F^2 = |J|_F^2 / det^2 for 2 x 2
        inv_f2 = np.where(ok & np.isfinite(inv_f2), inv_f2, np.nan)
        var = var + 2.0 * K_DERIVATIVE / 12.0 * sp_n2 * g**2 * inv_f2 / 12.0
    return np.where(object_id >= 0, np.sqrt(var), np.nan)


class ResidualPrediction:
    """Predicted acne rate of receiver-plane or adaptive: slopes plus a normal float32 residual.

    Pixel i's ``w_ref - w'`` is ``A_i du + C_i dv + e_i`` with (du, dv)
    uniform in [-1/2, 1/2]^2 (as in :class:`AcnePrediction`) and e_i normal
    with standard deviation sigma_i (:func:`residual_sigma`). The rate at b
    is the mean over the eligible pixels of ``P(A du + C dv + e > b)``: the
    normal tail where A = C = 0, else the mean over RESIDUAL_CELLS^2
    midpoint cells of the offset of the normal tail with each cell's own
    spread added to the variance ((A^2 + C^2) / (12 k^2), a cell's uniform
    spread), which tends to the exact trapezoid as sigma -> 0.
    """

    def __init__(self, A, C, sigma, eligible):
        a = np.asarray(A, np.float64)[eligible]
        c = np.asarray(C, np.float64)[eligible]
        s = np.asarray(sigma, np.float64)[eligible]
        ok = np.isfinite(a) & np.isfinite(c) & np.isfinite(s)
        a, c, s = a[ok], c[ok], np.maximum(s[ok], 1e-30)
        self.n = a.size
        flat = (a == 0) & (c == 0)
        self.s_flat = s[flat]
        k = RESIDUAL_CELLS
        off = (np.arange(k) + 0.5) / k - 0.5
        du, dv = np.meshgrid(off, off, indexing="ij")
        a, c, s = a[~flat], c[~flat], s[~flat]
        self.mean_cells = (a[:, None] * du.ravel()[None, :] + c[:, None] * dv.ravel()[None, :])
        self.s_cells = np.sqrt(s[:, None] ** 2 + ((a**2 + c**2) / (12.0 * k * k))[:, None])
        self.top = float(max(np.max(0.5 * (a + c) + 10 * s, initial=0.0), np.max(10 * self.s_flat, initial=0.0)))

    def rate(self, b: float) -> float:
        """Predicted acne rate at bias ``b`` (metres)."""
        from scipy.special import ndtr

        if self.n == 0:
            return 0.0
        b = float(b)
        tot = float(ndtr(-b / self.s_flat).sum())
        if self.mean_cells.size:
            tot += float(ndtr((self.mean_cells - b) / self.s_cells).mean(axis=1).sum())
        return tot / self.n

    def critical(self, target: float = ACNE_TARGET) -> float | None:
        """Smallest bias with predicted rate <= ``target`` (bisection to 1e-6 relative)."""
        if self.n == 0:
            return None
        if self.rate(0.0) <= target:
            return 0.0
        lo, hi = 0.0, self.top
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.rate(mid) <= target:
                hi = mid
            else:
                lo = mid
            if hi - lo <= 1e-6 * hi:
                break
        return hi
