"""Environment-map geometry in numpy (float64): cube maps, sphere maps, box projection.

These are the reference formulas the reflection shaders
(``texval/rasterized/glsl/reflect_*.frag``) implement, kept here so that
tests can check the GPU against them and metrics can reproduce a lookup.

Cube maps
    Faces are numbered 0..5 for +X, -X, +Y, -Y, +Z, -Z (the order of
    ``GL_TEXTURE_CUBE_MAP_POSITIVE_X + i``). :func:`cube_face_coords` follows
    the major-axis table of the OpenGL 4.6 specification (section 8.13,
    table 8.19): the face is the axis of the largest absolute component
    ``ma``, and the two others give ``sc, tc``; ``s = (sc / |ma| + 1) / 2``,
    ``t = (tc / |ma| + 1) / 2``.

Ties
    On an edge or a corner several components share the largest magnitude,
    and the specification leaves the choice to the implementation. Mesa
    llvmpipe (measured by ``tests/test_envmap.py``) gives
    precedence Z over Y over X: the face is Z when ``|z| >= |x|`` and
    ``|z| >= |y|``, else Y when ``|y| >= |x|``, else X. That rule is the
    default ``ties="zyx"`` here; ``ties="xyz"`` (X over Y over Z, the order
    of the table, what many other drivers do) is offered for comparison.

Sphere maps
    ``m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2)``, ``s = rx / m + 1/2``,
    ``t = ry / m + 1/2``, with ``r`` in eye space (the viewer looks down -z).
    The map is singular at ``r = (0, 0, -1)``, the direction straight away
    from the viewer, which maps onto the whole rim of the disc. Here that
    direction (and any with ``m`` below ``1e-12``) gets the limit taken along
    +x: ``(s, t) = (1, 1/2)``. The sphere maps texval builds store the
    environment seen along ``-z`` on the whole rim and outside the disc, so
    every rim point holds the same value and the choice costs nothing.
"""

from __future__ import annotations

import numpy as np

#: Face numbers of the cube-map faces.
FACE_NAMES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

#: The singular sphere-map direction's (s, t): the limit along +x (see module docstring).
SPHERE_SINGULAR_ST = (1.0, 0.5)

# (sc, tc) as (component index, sign) per face, from the GL major-axis table
_SC = ((2, -1.0), (2, 1.0), (0, 1.0), (0, 1.0), (0, 1.0), (0, -1.0))
_TC = ((1, -1.0), (1, -1.0), (2, 1.0), (2, -1.0), (1, -1.0), (1, -1.0))


def _as_dirs(dirs) -> np.ndarray:
    d = np.asarray(dirs, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise ValueError(f"directions must have shape (..., 3), got {d.shape}")
    return d


def cube_major_axis(dirs, ties: str = "zyx") -> np.ndarray:
    """Major axis (0 = x, 1 = y, 2 = z) of each direction, with the tie rule ``ties``.

    Parameters
    ----------
    dirs : array_like, shape (..., 3)
    ties : {"zyx", "xyz"}
        Precedence among equal magnitudes. ``"zyx"`` is Mesa llvmpipe's
        (measured); ``"xyz"`` prefers X, then Y.

    Returns
    -------
    ndarray of int, shape (...)
    """
    a = np.abs(_as_dirs(dirs))
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    if ties == "zyx":
        return np.where((az >= ax) & (az >= ay), 2, np.where(ay >= ax, 1, 0))
    if ties == "xyz":
        return np.where((ax >= ay) & (ax >= az), 0, np.where(ay >= az, 1, 2))
    raise ValueError(f"ties must be 'zyx' or 'xyz', got {ties!r}")


def cube_face_coords(dirs, ties: str = "zyx") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cube-map face and face coordinates of directions (OpenGL conventions).

    Parameters
    ----------
    dirs : array_like, shape (..., 3)
        Directions, not necessarily unit; the zero vector is not allowed
        (it gives NaN coordinates).
    ties : {"zyx", "xyz"}
        Tie rule on edges and corners (see :func:`cube_major_axis`); the
        default is the one Mesa llvmpipe applies.

    Returns
    -------
    face : ndarray of int, shape (...)
        0..5 for +X, -X, +Y, -Y, +Z, -Z.
    s, t : ndarray of float64, shape (...)
        Face coordinates in [0, 1]; texel ``(floor(s R), floor(t R))`` of a
        face of R x R texels, texel row 0 being ``t = 0``.

    Notes
    -----
    With ``ma`` the major component and ``sc, tc`` from the table

    ====  =====  =====  ====
    face  sc     tc     ma
    ====  =====  =====  ====
    +X    -rz    -ry    rx
    -X    +rz    -ry    rx
    +Y    +rx    +rz    ry
    -Y    +rx    -rz    ry
    +Z    +rx    -ry    rz
    -Z    -rx    -ry    rz
    ====  =====  =====  ====

    ``s = (sc / |ma| + 1) / 2`` and ``t = (tc / |ma| + 1) / 2``.

    References
    ----------
    .. [1] M. Segal and K. Akeley, *The OpenGL Graphics System: A
       Specification*, version 4.6 (core profile), section 8.13 "Cube Map
       Texture Selection", table 8.19, Khronos Group, 2019.
    """
    d = _as_dirs(dirs)
    axis = cube_major_axis(d, ties)
    ma = np.take_along_axis(d, axis[..., None], axis=-1)[..., 0]
    face = 2 * axis + (ma < 0)
    sc = np.zeros(d.shape[:-1])
    tc = np.zeros(d.shape[:-1])
    for f in range(6):
        sel = face == f
        (si, ss), (ti, ts) = _SC[f], _TC[f]
        sc = np.where(sel, ss * d[..., si], sc)
        tc = np.where(sel, ts * d[..., ti], tc)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = 0.5 * (sc / np.abs(ma) + 1.0)
        t = 0.5 * (tc / np.abs(ma) + 1.0)
    return face.astype(np.int64), s, t


def cube_direction(face, s, t) -> np.ndarray:
    """Unit direction of face coordinates: the inverse of :func:`cube_face_coords`.

    Parameters
    ----------
    face : array_like of int, shape (...)
        0..5 for +X, -X, +Y, -Y, +Z, -Z.
    s, t : array_like of float, shape (...)
        Face coordinates in [0, 1].

    Returns
    -------
    ndarray, shape (..., 3), float64
        Unit directions.

    References
    ----------
    .. [1] The OpenGL 4.6 specification, section 8.13, table 8.19 (see
       :func:`cube_face_coords`).
    """
    face = np.asarray(face, dtype=np.int64)
    s, t = np.broadcast_arrays(np.asarray(s, np.float64), np.asarray(t, np.float64))
    face = np.broadcast_to(face, s.shape)
    if np.any((face < 0) | (face > 5)):
        raise ValueError("face must be in 0..5")
    sc, tc = 2.0 * s - 1.0, 2.0 * t - 1.0
    out = np.zeros(s.shape + (3,))
    for f in range(6):
        sel = face == f
        if not np.any(sel):
            continue
        axis, sign = f // 2, (-1.0 if f % 2 else 1.0)
        (si, ss), (ti, ts) = _SC[f], _TC[f]
        v = np.zeros(sel.sum() * 3).reshape(-1, 3)
        v[:, axis] = sign
        v[:, si] = ss * sc[sel]
        v[:, ti] = ts * tc[sel]
        out[sel] = v
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def cube_face_views() -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """``(forward, up)`` of the six 90-degree cube-map cameras, faces +X..-Z.

    The up vectors are -Y for the four side faces, +Z for +Y and -Z for -Y:
    with a right-handed look-at and an OpenGL perspective, the rendered
    image's row 0 (bottom, as read back) is ``t = 0`` of that face.
    """
    e = np.eye(3)
    fwd = (e[0], -e[0], e[1], -e[1], e[2], -e[2])
    up = (-e[1], -e[1], e[2], -e[2], -e[1], -e[1])
    return tuple(zip(fwd, up))


def sphere_map_coords(r_eye) -> tuple[np.ndarray, np.ndarray]:
    """Sphere-map coordinates of eye-space reflection directions.

    Parameters
    ----------
    r_eye : array_like, shape (..., 3)
        Reflected directions in eye space (viewer at the origin looking
        down -z), not necessarily unit.

    Returns
    -------
    s, t : ndarray, shape (...), float64
        ``s = rx / m + 1/2``, ``t = ry / m + 1/2`` with
        ``m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2)`` for unit ``r``. Always
        finite: the singular direction ``(0, 0, -1)`` (``m < 1e-12``) gets
        :data:`SPHERE_SINGULAR_ST` = (1, 1/2), its limit along +x.

    Notes
    -----
    The directions are normalised first (the formula assumes unit ``r``).

    References
    ----------
    .. [1] G. S. Miller and C. R. Hoffman, "Illumination and Reflection
       Maps: Simulated Objects in Simulated and Real Environments", SIGGRAPH
       1984 Course Notes: Advanced Computer Graphics Animation.
    .. [2] P. Haeberli and M. Segal, "Texture Mapping as a Fundamental
       Drawing Primitive", Eurographics Workshop on Rendering, 1993.
    .. [3] The OpenGL 1.x specification, section 2.10.4 (``GL_SPHERE_MAP``
       texture-coordinate generation).
    """
    r = _as_dirs(r_eye)
    n = np.linalg.norm(r, axis=-1, keepdims=True)
    r = r / np.where(n > 0, n, 1.0)
    m = 2.0 * np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2 + (r[..., 2] + 1.0) ** 2)
    sing = m < 1e-12
    mm = np.where(sing, 1.0, m)
    s = np.where(sing, SPHERE_SINGULAR_ST[0], r[..., 0] / mm + 0.5)
    t = np.where(sing, SPHERE_SINGULAR_ST[1], r[..., 1] / mm + 0.5)
    return s, t


def sphere_map_direction(s, t) -> tuple[np.ndarray, np.ndarray]:
    """Eye-space direction a sphere-map texel encodes (inverse of :func:`sphere_map_coords`).

    Parameters
    ----------
    s, t : array_like, shape (...)

    Returns
    -------
    r_eye : ndarray, shape (..., 3)
        Unit reflected direction of an orthographically viewed mirror sphere
        whose normal is ``(x, y, sqrt(1 - x^2 - y^2))``, ``x = 2 s - 1``,
        ``y = 2 t - 1``: ``r = (2 nz x, 2 nz y, 2 nz^2 - 1)``. Outside the
        unit disc ``nz`` is taken as 0, giving ``(0, 0, -1)``.
    inside : ndarray of bool, shape (...)
        ``x^2 + y^2 <= 1``.
    """
    x = 2.0 * np.asarray(s, np.float64) - 1.0
    y = 2.0 * np.asarray(t, np.float64) - 1.0
    q = x * x + y * y
    inside = q <= 1.0
    nz = np.sqrt(np.clip(1.0 - q, 0.0, None))
    r = np.stack([2 * nz * x, 2 * nz * y, 2 * nz * nz - 1.0], axis=-1)
    return r / np.linalg.norm(r, axis=-1, keepdims=True), inside


def reflect(v, n) -> np.ndarray:
    """Mirror reflection ``r = 2 (v . n) n - v``.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Direction toward the viewer (unit).
    n : array_like, shape (..., 3)
        Surface normal (unit).

    Returns
    -------
    ndarray, shape (..., 3), float64
        The reflected direction (unit when ``v`` and ``n`` are).

    References
    ----------
    .. [1] T. Akenine-Moeller, E. Haines, N. Hoffman et al., *Real-Time
       Rendering*, 4th ed., CRC Press, 2018, section 10.4.
    """
    v = _as_dirs(v)
    n = _as_dirs(n)
    return 2.0 * np.sum(v * n, axis=-1, keepdims=True) * n - v


def box_exit_distance(p, r, box_min, box_max) -> np.ndarray:
    """Distance ``t >= 0`` along ``p + t r`` to where the ray leaves the box.

    For a point inside the box this is the one intersection of the ray with
    the box's boundary; for a point outside it is the far intersection (or a
    negative/invalid value when the line misses the box). Zero components of
    ``r`` are handled (their slab never bounds the ray).
    """
    p, r = _as_dirs(p), _as_dirs(r)
    bmin = np.asarray(box_min, np.float64)
    bmax = np.asarray(box_max, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_far = np.where(r > 0, (bmax - p) / r, np.where(r < 0, (bmin - p) / r, np.inf))
    return np.min(t_far, axis=-1)


def box_projected_direction(p, r, capture, box_min, box_max, *, return_hit: bool = False):
    """Parallax-corrected (box-projected) cube-map lookup direction.

    Parameters
    ----------
    p : array_like, shape (..., 3)
        Surface points, inside the proxy box.
    r : array_like, shape (..., 3)
        Reflected directions (need not be unit).
    capture : array_like, shape (3,) or (..., 3)
        The point the cube map was rendered from.
    box_min, box_max : array_like, shape (3,)
        The proxy box (axis-aligned).
    return_hit : bool
        Also return the hit point on the box.

    Returns
    -------
    direction : ndarray, shape (..., 3), float64
        Unit vector from ``capture`` to the point where ``p + t r`` leaves
        the box. When ``capture == p`` this is ``r / |r|``.
    hit : ndarray, shape (..., 3), float64
        Only with ``return_hit``.

    References
    ----------
    .. [1] S. Lagarde and A. Zanuttini, "Local Image-based Lighting With
       Parallax-corrected Cubemap", SIGGRAPH 2012 Talks; and S. Lagarde,
       "Image-based Lighting approaches and parallax-corrected cubemap",
       2012, https://seblagarde.wordpress.com/2012/09/29/image-based-lighting-approaches-and-parallax-corrected-cubemap/
    .. [2] K. Bjorke, "Image-Based Lighting", in *GPU Gems*, chapter 19,
       Addison-Wesley, 2004.
    """
    p, r = _as_dirs(p), _as_dirs(r)
    t = box_exit_distance(p, r, box_min, box_max)
    hit = p + t[..., None] * r
    d = hit - np.asarray(capture, np.float64)
    nrm = np.linalg.norm(d, axis=-1, keepdims=True)
    rn = r / np.linalg.norm(r, axis=-1, keepdims=True)
    # capture on the hit point itself (degenerate): fall back to r
    d = np.where(nrm > 1e-12, d / np.where(nrm > 0, nrm, 1.0), rn)
    return (d, hit) if return_hit else d


def angle_between_deg(a, b) -> np.ndarray:
    """Angle in degrees between direction arrays (..., 3), robust near 0 and 180."""
    a, b = _as_dirs(a), _as_dirs(b)
    c = np.linalg.norm(np.cross(a, b), axis=-1)
    d = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(c, d))
