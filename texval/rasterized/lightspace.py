"""Shadow-map projections fitted to each light, in camera-relative float64.

spot
    Perspective with a square frustum of full angle ``2 * cutoff`` along the
    spot axis: the frustum's inscribed cone is the light's cone, so every lit
    point is in the map, and texels are square (aspect 1). ``near`` and
    ``far`` bracket the scene's vertices along the axis (near at least
    ``far / NEAR_RATIO`` so that depth precision stays bounded).
directional
    Orthographic along the light direction. The window is fitted tightly to
    the receivers the camera sees: the camera's visible surface points
    (read back from the G-buffer pass) of diffuse or glossy materials
    (emissive and mirror surfaces receive no shadows) whose normal faces the
    light are
    projected onto the light's view plane, and the map covers their bounding
    square (square so the texels are square), grown by one texel on each
    side. Casters outside that window cannot shadow those receivers (the
    light's rays are parallel). The depth range runs from the nearest
    shadow-casting vertex to the farthest visible receiver along the light.
point
    A cube map of six 90-degree faces in the order +X, -X, +Y, -Y, +Z, -Z
    with the usual up vectors (-Y for the side faces, +Z for +Y, -Z for -Y).
    The depth pass writes the Euclidean distance divided by ``far``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from texval.conventions import any_perpendicular, look_at_matrix, orthographic_matrix, perspective_matrix

#: The spot map's near plane is at least far / NEAR_RATIO.
NEAR_RATIO = 1000.0
#: Relative margin added to fitted depth ranges.
DEPTH_MARGIN = 0.01

CUBE_DIRS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
CUBE_UPS = np.array([[0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, -1, 0]], float)


@dataclass(frozen=True, eq=False)
class LightView:
    """A fitted shadow-map projection.

    Attributes
    ----------
    type : str
    view_proj : ndarray, shape (F, 4, 4), float64
        Camera-relative world to clip space, one per face (F = 1, or 6 for a
        point light).
    near, far : float
        Depth range in metres (light-space depth w for spot/directional;
        Euclidean distance for point).
    position : ndarray, shape (3,)
        Camera-relative light position (zero for directional).
    axis : ndarray, shape (3,)
        Spot axis or light direction (unit).
    tan_half : float
        tan of half the map's field of view (spot: tan(cutoff); point: 1).
    window : float
        Directional only: world width of the map window (metres).
    w_offset : float
        Directional only: light-space depth w of the map's near plane.
    """

    type: str
    view_proj: np.ndarray
    near: float
    far: float
    position: np.ndarray
    axis: np.ndarray
    tan_half: float = 0.0
    window: float = 0.0
    w_offset: float = 0.0

    def texel_world(self, points: np.ndarray, resolution: int) -> np.ndarray:
        """World width of a texel at camera-relative ``points`` (..., 3), metres."""
        if self.type == "directional":
            return np.full(points.shape[:-1], self.window / resolution)
        d = points - self.position
        if self.type == "spot":
            w = d @ self.axis
        else:
            w = np.abs(d).max(axis=-1)  # depth along the axis of the face in use
        return 2.0 * w * self.tan_half / resolution


def fit_spot(light, origin, vertices) -> LightView:
    """Perspective map fitted to the spot's cone (see module docstring)."""
    pos = light.position - origin
    axis = light.axis
    depth = (vertices - pos) @ axis
    far = max(float(depth.max()) * (1 + DEPTH_MARGIN), 1e-3)
    pos_d = depth[depth > 0]
    near = max(float(pos_d.min()) * (1 - DEPTH_MARGIN) if pos_d.size else 0.0, far / NEAR_RATIO)
    view = look_at_matrix(pos, pos + axis, any_perpendicular(axis))
    proj = perspective_matrix(2.0 * light.cutoff, 1.0, near, far)
    return LightView("spot", (proj @ view)[None], near, far, pos, axis, tan_half=float(np.tan(np.radians(light.cutoff))))


def fit_directional(light, caster_vertices, receiver_points, resolution: int) -> LightView:
    """Orthographic map fitted to the visible receivers (see module docstring).

    Parameters
    ----------
    caster_vertices : ndarray, shape (N, 3)
        Camera-relative vertices of shadow-casting objects.
    receiver_points : ndarray, shape (M, 3)
        Camera-relative visible receiver points (diffuse or glossy
        surfaces) facing the light.
    """
    d = light.direction
    up = any_perpendicular(d)
    view = look_at_matrix(np.zeros(3), d, up)
    if len(receiver_points) == 0:
        receiver_points = caster_vertices
    rp = receiver_points @ view[:3, :3].T
    lo, hi = rp[:, :2].min(axis=0), rp[:, :2].max(axis=0)
    centre = (lo + hi) / 2
    half = max(float((hi - lo).max()) / 2, 1e-6)
    half *= 1.0 + 2.0 / max(resolution, 1)  # one texel of margin on each side
    w_r = receiver_points @ d
    w_c = caster_vertices @ d if len(caster_vertices) else w_r
    span = max(float(w_r.max() - min(w_c.min(), w_r.min())), 1e-3)
    near = float(min(w_c.min(), w_r.min())) - DEPTH_MARGIN * span
    far = float(w_r.max()) + DEPTH_MARGIN * span
    proj = orthographic_matrix(centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half, near, far)
    return LightView("directional", (proj @ view)[None], near, far, np.zeros(3), d, window=2 * half, w_offset=0.0)


def fit_point(light, origin, vertices) -> LightView:
    """Six-face cube map around the point light (see module docstring)."""
    pos = light.position - origin
    dist = np.linalg.norm(vertices - pos, axis=1)
    far = max(float(dist.max()) * (1 + DEPTH_MARGIN), 1e-3)
    near = far / (NEAR_RATIO * 10)
    proj = perspective_matrix(90.0, 1.0, near, far)
    vps = np.stack([proj @ look_at_matrix(pos, pos + CUBE_DIRS[i], CUBE_UPS[i]) for i in range(6)])
    return LightView("point", vps, near, far, pos, np.zeros(3), tan_half=1.0)


def cube_face(directions: np.ndarray) -> np.ndarray:
    """Cube face index (0..5: +X, -X, +Y, -Y, +Z, -Z) of the major axis of each direction."""
    a = np.abs(directions)
    axis = np.argmax(a, axis=-1)
    sign = np.take_along_axis(directions, axis[..., None], axis=-1)[..., 0] < 0
    return 2 * axis + sign.astype(int)


def cube_edge_distance(directions: np.ndarray) -> np.ndarray:
    """Angular-ish distance of each direction to the nearest cube-face edge.

    Returns ``1 - max(|s|, |t|)`` where (s, t) in [-1, 1] are the face
    coordinates: 0 on a face edge, 1 at the face centre.
    """
    a = np.abs(directions)
    m = a.max(axis=-1, keepdims=True)
    st = np.sort(a / np.maximum(m, 1e-300), axis=-1)[..., :2]  # the two minor components
    return 1.0 - st.max(axis=-1)


# -- cascaded shadow maps ----------------------------------------------------------
#
# A directional light's view range [camera.near, camera.far] (the scene's
# camera clip distances: the shadow distance) is split at view depths
# d_0 = near < d_1 < ... < d_N = far along the camera's forward axis, and
# cascade i gets its own orthographic map of the frustum slice [d_i, d_i+1]:
#
# split (Zhang et al. 2006)
#     uniform: d_i = near + (far - near) i / N; log: d_i = near (far / near)^(i / N);
#     practical:L: d_i = L log_i + (1 - L) uniform_i, L in [0, 1].
# fit
#     tight: the bounding square, in the light's view plane, of the slice's
#     8 corners, grown by one texel on each side (square texels, as the
#     single map's fit). It follows the camera's rotation and translation,
#     so texel size and grid change from frame to frame (shimmer).
#     stable: the slice's minimal bounding sphere (its centre on the view
#     axis; the radius depends on the projection alone, so it does not
#     change as the camera moves or turns), a window of 2 r plus one texel
#     on each side, texel = 2 r / (R - 2), and the window's centre snapped
#     to a multiple of the texel in *world* light-space coordinates (the
#     light's basis is fixed), so the texel grid stays where it is in the
#     world while the camera moves.
# depth range
#     from the nearest shadow-casting vertex (or slice corner) to the
#     farthest slice corner along the light, clipped to the farthest scene
#     vertex, with DEPTH_MARGIN.

#: Split schemes of --split.
SPLIT_SCHEMES = ("uniform", "log", "practical")
#: Cascade fits of --cascade-fit.
CASCADE_FITS = ("tight", "stable")
#: Most cascades.
MAX_CASCADES = 8


def parse_split(text: str) -> tuple:
    """``"uniform"``, ``"log"`` or ``"practical:L"`` as ``(scheme, L)`` (L None except for practical); ValueError otherwise."""
    s = str(text).strip()
    if s in ("uniform", "log"):
        return s, None
    if s.startswith("practical:"):
        try:
            lam = float(s.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"practical:L needs a number L in [0, 1], got {s!r}") from None
        if not (0.0 <= lam <= 1.0):
            raise ValueError(f"practical:L needs L in [0, 1], got {lam:g}")
        return "practical", lam
    raise ValueError(f"must be uniform, log or practical:L, got {s!r}")


def cascade_splits(near: float, far: float, n: int, split: str = "practical:0.5") -> np.ndarray:
    """View depths d_0 = near < ... < d_n = far of the cascades (see the section comment above).

    Parameters
    ----------
    near, far : float
        The camera's clip distances (metres, 0 < near < far).
    n : int
        Number of cascades, 1..MAX_CASCADES.
    split : str
        ``uniform``, ``log`` or ``practical:L``.

    Returns
    -------
    ndarray, shape (n + 1,), float64

    References
    ----------
    .. [1] Zhang, F., Sun, H., Xu, L. and Lun, L. K. "Parallel-split shadow
           maps for large-scale virtual environments", VRCIA 2006 (the
           practical split scheme).
    """
    scheme, lam = parse_split(split)
    if not (0 < near < far):
        raise ValueError(f"need 0 < near < far, got {near}, {far}")
    i = np.arange(n + 1) / n
    uni = near + (far - near) * i
    log = near * (far / near) ** i
    if scheme == "uniform":
        d = uni
    elif scheme == "log":
        d = log
    else:
        d = lam * log + (1.0 - lam) * uni
    d[0], d[-1] = near, far
    return d


def camera_basis(camera):
    """Unit forward, right and up vectors of the camera (world)."""
    f = np.asarray(camera.look_at, np.float64) - np.asarray(camera.position, np.float64)
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(camera.up, np.float64))
    r /= np.linalg.norm(r)
    return f, r, np.cross(r, f)


def slice_corners(camera, d0: float, d1: float) -> np.ndarray:
    """The 8 camera-relative corners of the view frustum between view depths d0 and d1, shape (8, 3)."""
    f, r, u = camera_basis(camera)
    ty = np.tan(np.radians(camera.fov_y) / 2.0)
    tx = ty * camera.width / camera.height
    out = []
    for d in (d0, d1):
        for sx in (-1, 1):
            for sy in (-1, 1):
                out.append(d * (f + sx * tx * r + sy * ty * u))
    return np.array(out)


def slice_sphere(camera, d0: float, d1: float) -> tuple:
    """Minimal bounding sphere of the frustum slice: (centre camera-relative (3,), radius).

    The centre lies on the view axis at the depth z that equalises the
    distances to the near and far corner rings, clamped to [d0, d1].
    """
    f, _, _ = camera_basis(camera)
    ty = np.tan(np.radians(camera.fov_y) / 2.0)
    tx = ty * camera.width / camera.height
    k = tx * tx + ty * ty  # squared half-diagonal per unit depth
    a2, b2 = d0 * d0 * k, d1 * d1 * k
    z = (d1 * d1 - d0 * d0 + b2 - a2) / (2.0 * (d1 - d0))
    z = min(max(z, d0), d1)
    r = float(np.sqrt(max((z - d0) ** 2 + a2, (d1 - z) ** 2 + b2)))
    return z * f, r


def light_basis(direction) -> np.ndarray:
    """The directional light's view rotation (3, 3): rows right, up, -direction (fixed for a light)."""
    return look_at_matrix(np.zeros(3), np.asarray(direction, np.float64), any_perpendicular(direction))[:3, :3]


def fit_cascade(light, camera, d0: float, d1: float, caster_vertices, all_vertices, resolution: int, fit: str = "tight") -> LightView:
    """Orthographic map of one cascade, camera-relative (see the section comment).

    Parameters
    ----------
    light : DirectionalLight
    camera : Camera
    d0, d1 : float
        The slice's view depths.
    caster_vertices, all_vertices : ndarray, shape (N, 3)
        Camera-relative vertices of the casters and of the whole scene.
    resolution : int
    fit : {"tight", "stable"}

    Returns
    -------
    LightView
        ``window`` is the map's world width; ``texel_world`` is
        ``window / resolution``.
    """
    d = np.asarray(light.direction, np.float64)
    rot = light_basis(d)
    corners = slice_corners(camera, d0, d1)
    R = int(resolution)
    if fit == "stable":
        c, r = slice_sphere(camera, d0, d1)
        texel = 2.0 * r / max(R - 2, 1)
        half = R * texel / 2.0
        cam = np.asarray(camera.position, np.float64)
        cw = rot @ (c + cam)  # the centre in world light-space coordinates
        snapped = np.round(cw[:2] / texel) * texel
        centre = snapped - (rot @ cam)[:2]
    elif fit == "tight":
        lp = corners @ rot.T
        lo, hi = lp[:, :2].min(axis=0), lp[:, :2].max(axis=0)
        centre = (lo + hi) / 2.0
        half = max(float((hi - lo).max()) / 2.0, 1e-6) * (1.0 + 2.0 / max(R, 1))
    else:
        raise ValueError(f"fit must be tight or stable, got {fit!r}")
    w_c = corners @ d
    w_k = caster_vertices @ d if len(caster_vertices) else w_c
    w_all = all_vertices @ d
    lo_w = float(min(w_k.min(), w_c.min()))
    hi_w = float(min(w_c.max(), w_all.max()))
    hi_w = max(hi_w, lo_w + 1e-3)
    span = hi_w - lo_w
    near, far = lo_w - DEPTH_MARGIN * span, hi_w + DEPTH_MARGIN * span
    view = np.eye(4)
    view[:3, :3] = rot
    proj = orthographic_matrix(centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half, near, far)
    return LightView("directional", (proj @ view)[None], near, far, np.zeros(3), d / np.linalg.norm(d), window=2.0 * half)


def fit_cascades(light, camera, n: int, split: str, fit: str, caster_vertices, all_vertices, resolution: int):
    """Every cascade of a directional light: (splits (n + 1,), list of LightView)."""
    splits = cascade_splits(float(camera.near), float(camera.far), n, split)
    views = [fit_cascade(light, camera, splits[i], splits[i + 1], caster_vertices, all_vertices, resolution, fit) for i in range(n)]
    return splits, views
