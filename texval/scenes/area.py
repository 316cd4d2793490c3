"""Geometry of area lights (scene format 1: ``rect``, ``disk``, ``sphere``), in numpy.

Everything here is world space, float64, and pure: the frame of a light,
its tessellated emitter mesh (the same triangles for Mitsuba and for any
rasterizer), and the maps from the unit square to points on the light.
The model classes (:class:`texval.scenes.model.RectLight`,
:class:`~texval.scenes.model.DiskLight`,
:class:`~texval.scenes.model.SphereLight`) call these; the reference's
Dr.Jit estimator (:mod:`texval.reference.area`) implements the same maps on
the device, and its tests check the two against each other.

Local frame (``rect`` and ``disk``, scene-format.md)
    ``z = normalize(look_at - position)`` (the emitting normal),
    ``x = normalize(cross([0, 1, 0], z))``, or ``normalize(cross([1, 0, 0], z))``
    when z is parallel to +-y (here: ``|cross([0, 1, 0], z)| <= 1e-9``, z
    within 1e-9 rad of +-y), and ``y = cross(z, x)``. A rectangle's ``size``
    = [w, h] runs along x and y.

Tessellation (:func:`light_mesh`)
    ``rect``: its 4 corners, 2 triangles (exact). ``disk``: a fan of
    :data:`DISK_SEGMENTS` triangles around the centre, rim vertices on the
    circle: the polygon's area is 0.99990 of the disk's and its rim is at
    most 7.5e-5 r inside the circle. ``sphere``: trimesh's icosphere with
    :data:`SPHERE_SUBDIVISIONS` subdivisions (20480 faces), vertices on the
    sphere: its area is 0.99970 of the sphere's and no face lies more than
    2.9e-4 r inside it. Faces are counter-clockwise seen from the emitting
    side (``rect``, ``disk``: +z; ``sphere``: outwards), stored unwelded and
    flat (the face normal at each corner), so that a one-sided emitter on
    them emits exactly from the geometric front.

Sampling (:func:`sample_area`)
    Uniform by area on the exact shape: ``rect`` bilinear, ``disk`` the
    concentric map of Shirley and Chiu (1997), which keeps strata of the
    square compact on the disk, ``sphere`` uniform on the whole sphere.
    :func:`jittered_grid` gives stratified points of the unit square. The
    shapes differ from their tessellations by the bounds above, far below
    any estimator's noise.

References
----------
.. [1] P. Shirley and K. Chiu, "A Low Distortion Map Between Disk and
   Square", Journal of Graphics Tools 2(3), 1997, 45-52.
"""

from __future__ import annotations

import math

import numpy as np

#: Triangles of a disk light's fan.
DISK_SEGMENTS = 256

#: Icosphere subdivisions of a sphere light (20 * 4^5 = 20480 faces).
SPHERE_SUBDIVISIONS = 5

#: z counts as parallel to +-y when |cross([0, 1, 0], z)| is at most this.
PARALLEL_EPS = 1e-9


def local_frame(position, look_at) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frame ``(x, y, z)`` of a ``rect`` or ``disk`` light (see the module docstring).

    Parameters
    ----------
    position, look_at : array_like, shape (3,)
        Different points (the loader refuses equal ones).

    Returns
    -------
    x, y, z : ndarray, shape (3,), float64
        Orthonormal and right-handed; z is the emitting normal.
    """
    z = np.asarray(look_at, np.float64) - np.asarray(position, np.float64)
    z = z / np.linalg.norm(z)
    c = np.cross([0.0, 1.0, 0.0], z)
    if np.linalg.norm(c) <= PARALLEL_EPS:
        c = np.cross([1.0, 0.0, 0.0], z)
    x = c / np.linalg.norm(c)
    y = np.cross(z, x)
    return x, y, z


def _flat(v: np.ndarray, f: np.ndarray):
    """Unwelded flat-shaded triangles: one vertex per corner with its face normal."""
    t = v[f]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return t.reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3), np.repeat(n, 3, axis=0)


def light_mesh(light, mesh_cls):
    """The tessellated emitter of an area light, world space, as a ``mesh_cls`` (:class:`texval.scenes.model.Mesh`).

    The class is passed in (by :meth:`texval.scenes.model.AreaLight.mesh`), so
    that this module does not import the model that imports it (no cycle).

    Returns
    -------
    Mesh
        See the module docstring ("Tessellation"); no texture coordinates.
    """
    c = np.asarray(light.position, np.float64)
    if light.type == "sphere":
        from texval.scenes.primitives import icosphere

        v, f = icosphere(SPHERE_SUBDIVISIONS)
        v = c + float(light.radius) * v / np.linalg.norm(v, axis=1, keepdims=True)
    else:
        x, y, _ = light.frame()
        if light.type == "rect":
            a, b = 0.5 * np.asarray(light.size, np.float64)
            v = np.array([c - a * x - b * y, c + a * x - b * y, c + a * x + b * y, c - a * x + b * y])
            f = np.array([[0, 1, 2], [0, 2, 3]])
        else:
            phi = 2.0 * np.pi * np.arange(DISK_SEGMENTS) / DISK_SEGMENTS
            r = float(light.radius)
            rim = c + r * (np.cos(phi)[:, None] * x + np.sin(phi)[:, None] * y)
            v = np.concatenate([c[None], rim])
            k = np.arange(DISK_SEGMENTS)
            f = np.stack([np.zeros_like(k), 1 + k, 1 + (k + 1) % DISK_SEGMENTS], axis=1)
    vv, ff, nn = _flat(v, f)
    return mesh_cls(vertices=vv, faces=ff, normals=nn)


def concentric_disk(u) -> np.ndarray:
    """Shirley and Chiu's concentric map of ``u`` in [0, 1)^2 to the unit disk.

    Parameters
    ----------
    u : array_like, shape (N, 2)

    Returns
    -------
    ndarray, shape (N, 2)
        Points of the unit disk; uniform ``u`` gives uniform points (the map
        preserves area up to the factor pi / 4).

    References
    ----------
    .. [1] P. Shirley and K. Chiu, "A Low Distortion Map Between Disk and
       Square", Journal of Graphics Tools 2(3), 1997, 45-52.
    """
    u = np.asarray(u, np.float64)
    a = 2.0 * u[:, 0] - 1.0
    b = 2.0 * u[:, 1] - 1.0
    first = np.abs(a) > np.abs(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(first, a, b)
        phi = np.where(first, (np.pi / 4) * (b / a), np.pi / 2 - (np.pi / 4) * (a / b))
    zero = (a == 0) & (b == 0)
    phi = np.where(zero, 0.0, phi)
    r = np.where(zero, 0.0, r)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def sample_area(light, u) -> tuple[np.ndarray, np.ndarray, float]:
    """Points uniform by area on an area light (the exact shape, not its tessellation).

    Parameters
    ----------
    light : RectLight, DiskLight or SphereLight
    u : array_like, shape (N, 2)
        Points of [0, 1)^2 (for example :func:`jittered_grid`).

    Returns
    -------
    points : ndarray, shape (N, 3), float64, world space
    normals : ndarray, shape (N, 3)
        The emitting normal at each point (the frame's z; outwards on a sphere).
    pdf : float
        Density per unit area, ``1 / light.area``.
    """
    u = np.asarray(u, np.float64).reshape(-1, 2)
    c = np.asarray(light.position, np.float64)
    if light.type == "sphere":
        cz = 1.0 - 2.0 * u[:, 0]
        sz = np.sqrt(np.maximum(0.0, 1.0 - cz * cz))
        phi = 2.0 * np.pi * u[:, 1]
        n = np.stack([sz * np.cos(phi), sz * np.sin(phi), cz], axis=1)
        return c + float(light.radius) * n, n, 1.0 / light.area
    x, y, z = light.frame()
    if light.type == "rect":
        w, h = np.asarray(light.size, np.float64)
        s, t = (u[:, 0] - 0.5) * w, (u[:, 1] - 0.5) * h
    else:
        d = float(light.radius) * concentric_disk(u)
        s, t = d[:, 0], d[:, 1]
    p = c + s[:, None] * x + t[:, None] * y
    return p, np.broadcast_to(z, p.shape).copy(), 1.0 / light.area


def grid_shape(n: int) -> tuple[int, int]:
    """``(a, b)`` with ``a * b = n`` and ``a <= b`` as close as possible: the strata of n samples."""
    n = int(n)
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    a = int(math.isqrt(n))
    while n % a:
        a -= 1
    return a, n // a


def jittered_grid(n: int, rng) -> np.ndarray:
    """n stratified points of [0, 1)^2: one uniform point in each cell of an a x b grid.

    Parameters
    ----------
    n : int
        Number of points; the grid is :func:`grid_shape` (a prime n gives
        1 x n strips).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n, 2)
        Cell k (k = i + a j) holds point k.
    """
    a, b = grid_shape(n)
    k = np.arange(a * b)
    j = rng.random((a * b, 2))
    return np.stack([(k % a + j[:, 0]) / a, (k // a + j[:, 1]) / b], axis=1)
