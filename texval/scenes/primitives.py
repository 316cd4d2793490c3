"""The box and the icosphere of the scene format, in numpy: trimesh's own arrays, without importing trimesh.

Importing trimesh takes about 1.3 s (it imports scipy.spatial), more than
loading and triangulating a library scene and more than the reference's
rays of a 512 x 512 view, so the loader builds its two primitives here.
:func:`box` and :func:`icosphere` give exactly (bit for bit, same vertex and
face order) what ``trimesh.creation.box(extents=...)`` and
``trimesh.creation.icosphere(subdivisions=..., radius=1.0)`` give:
the same base arrays (trimesh's ``creation.json``), the same midpoint
subdivision (``trimesh.remesh.subdivide``: one midpoint per unique edge,
the edges ordered as trimesh's row hash orders them, by larger then smaller
vertex index) and the same projection to the sphere after each step, in the
same float64 operations. ``tests/scenes/test_primitives.py`` checks them
against trimesh itself. Mesh files still go through trimesh
(:mod:`texval.scenes.meshes`).
"""

from __future__ import annotations

import functools

import numpy as np

_BOX_VERTICES = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 1.0, 1.0],
                 [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]]
_BOX_FACES = [[1, 3, 0], [4, 1, 0], [0, 3, 2], [2, 4, 0], [1, 7, 3], [5, 1, 4],
              [5, 7, 1], [3, 7, 2], [6, 4, 2], [2, 7, 6], [6, 5, 4], [7, 5, 6]]
_A, _B = 0.5257311121191336, 0.85065080835204
_ICO_VERTICES = [[-_A, _B, 0.0], [_A, _B, 0.0], [-_A, -_B, 0.0], [_A, -_B, 0.0],
                 [0.0, -_A, _B], [0.0, _A, _B], [0.0, -_A, -_B], [0.0, _A, -_B],
                 [_B, 0.0, -_A], [_B, 0.0, _A], [-_B, 0.0, -_A], [-_B, 0.0, _A]]
_ICO_FACES = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
              [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
              [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]


def box(extents) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box of edge lengths ``extents`` centred at the origin: vertices (8, 3) float64, faces (12, 3) int64."""
    v = np.array(_BOX_VERTICES, order="C", dtype=np.float64)
    v -= 0.5
    v *= np.asarray(extents, dtype=np.float64)
    return v, np.array(_BOX_FACES, order="C", dtype=np.int64)


def _subdivide(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every face split in four at its edges' midpoints (``trimesh.remesh.subdivide`` of all faces)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape((-1, 2)), axis=1)
    # trimesh's hashable_rows of two int columns: each offset by 2**31, the second shifted into the high 32 bits
    off = (edges.T + 2**31).astype(np.uint64)
    rows = off[0] ^ (off[1] << np.uint64(32))
    _, unique, inverse = np.unique(rows, return_index=True, return_inverse=True)
    mid = vertices[edges[unique]].mean(axis=1)
    m = inverse.reshape((-1, 3)) + len(vertices)
    f = np.column_stack([faces[:, 0], m[:, 0], m[:, 2], m[:, 0], faces[:, 1], m[:, 1],
                         m[:, 2], m[:, 1], faces[:, 2], m[:, 0], m[:, 1], m[:, 2]]).reshape((-1, 3))
    return np.vstack((vertices, mid)), f


def _to_radius(vertices: np.ndarray, radius: float) -> None:
    scalar = np.sqrt(np.dot(vertices**2, [1, 1, 1]))
    unit = vertices / scalar.reshape((-1, 1))
    vertices += unit * (radius - scalar).reshape((-1, 1))


def icosphere(subdivisions: int, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The icosahedron subdivided ``subdivisions`` times, projected to ``radius`` after each step: vertices float64, faces int64.

    20 * 4**subdivisions faces, 10 * 4**subdivisions + 2 vertices. Built
    once a process for each ``(subdivisions, radius)`` (a scene of 32
    spheres of subdivision 7 builds one); every call returns new arrays.
    """
    v, f = _icosphere(int(subdivisions), float(radius))
    return v.copy(), f.copy()


@functools.lru_cache(maxsize=8)
def _icosphere(subdivisions: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
    v = np.array(_ICO_VERTICES, dtype=np.float64)
    f = np.array(_ICO_FACES, dtype=np.int64)
    for _ in range(int(subdivisions)):
        v, f = _subdivide(v, f)
        _to_radius(v, radius)
    if int(subdivisions) <= 0:
        _to_radius(v, radius)
    return v, f
