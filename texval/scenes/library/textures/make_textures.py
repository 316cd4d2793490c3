"""Generate the textures (and the bowl mesh) of the reflection library scenes.

Run once from anywhere::

    python texval/scenes/library/textures/make_textures.py

Deterministic: only Pillow drawing primitives and numpy arithmetic, no
fonts, no randomness. Writes, next to this script, six 256 x 256 sRGB PNGs,
one per wall of the box room of ``reflect_room``, ``reflect_room_offset``
and ``reflect_concave``, each with its own base colour and pattern so that a
reflection that looks up the wrong wall, or the wrong place on a wall, shows:

=====================  ======================================================
``room_floor.png``     blue-to-cream gradient, 4 x 4 checker of +-25 %
``room_ceiling.png``   orange-to-violet radial gradient, three soft rings
``room_wall_nx.png``   red gradient, darker at the floor, 8 wide stripes
``room_wall_px.png``   green gradient, a 4 x 4 grid of light lines, white disc
``room_wall_nz.png``   yellow-to-brown gradient, wide diagonal bands
``room_wall_pz.png``   cyan-to-teal gradient, a magenta cross
=====================  ======================================================

The patterns are coarse (features of 1-2 m on the walls) over smooth
gradients: a lookup that is off by a few degrees gives an error that grows
with the angle instead of saturating at the pattern's contrast, and every
wall, its orientation and the place on it stay recognisable.

and, one directory up, ``reflect_concave_bowl.ply``: the inside of a
hemisphere of radius 1 (centre at the origin, rim in the plane y = 0, the
bowl below it) with smooth vertex normals pointing to the centre, faces
counter-clockwise seen from inside (the front is the concave side).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
SIZE = 256


def _grad(c00, c10, c01, c11):
    """Bilinear blend of four corner colours (top-left, top-right, bottom-left, bottom-right), float 0..255."""
    u = np.linspace(0.0, 1.0, SIZE)[None, :, None]
    v = np.linspace(0.0, 1.0, SIZE)[:, None, None]
    c = [np.asarray(x, np.float64) for x in (c00, c10, c01, c11)]
    return (1 - v) * ((1 - u) * c[0] + u * c[1]) + v * ((1 - u) * c[2] + u * c[3])


def _save(arr):
    return Image.fromarray(np.round(np.clip(arr, 0, 255)).astype(np.uint8), "RGB")


_X = np.arange(SIZE)[None, :]
_Y = np.arange(SIZE)[:, None]


def floor():
    # blue to cream gradient, 4 x 4 checker of +-25 % brightness
    base = _grad((40, 70, 200), (90, 140, 230), (200, 190, 150), (240, 230, 200))
    chk = (((_X // 64) + (_Y // 64)) % 2)[..., None]
    return _save(base * (0.75 + 0.5 * chk))


def ceiling():
    # violet to orange radial gradient with three soft rings
    r = np.hypot(_X - SIZE / 2 + 0.5, _Y - SIZE / 2 + 0.5) / (SIZE / 2)
    t = np.clip(r, 0, 1)[..., None]
    base = (1 - t) * np.array([255, 170, 60]) + t * np.array([90, 40, 110])
    ring = 0.8 + 0.2 * np.cos(2 * np.pi * 1.5 * r)[..., None]
    return _save(base * ring)


def wall_nx():
    # red, darker toward the floor, with 4 wide vertical stripes
    base = _grad((250, 90, 70), (230, 60, 110), (90, 20, 20), (80, 15, 40))
    stripe = ((_X // 32) % 2)[..., None]
    return _save(base * (0.8 + 0.3 * stripe))


def wall_px():
    # green gradient with a 4 x 4 grid of lighter lines and a white disc
    base = _grad((30, 120, 40), (120, 220, 90), (10, 60, 30), (60, 160, 60))
    grid = ((_X % 64) < 6) | ((_Y % 64) < 6)
    disc = np.hypot(_X - 128, _Y - 128) < 36
    out = np.where(grid[..., None], base * 1.4 + 20, base)
    return _save(np.where(disc[..., None], 245.0, out))


def wall_nz():
    # yellow to brown gradient, wide diagonal bands
    base = _grad((250, 220, 60), (200, 150, 40), (150, 100, 30), (90, 55, 20))
    band = (((_X + _Y) // 48) % 2)[..., None]
    return _save(base * (0.7 + 0.4 * band))


def wall_pz():
    # cyan to teal gradient with a magenta cross
    base = _grad((60, 220, 230), (20, 120, 150), (40, 160, 200), (10, 70, 90))
    cross = ((np.abs(_X - 128) < 12) & (np.abs(_Y - 128) < 90)) | ((np.abs(_Y - 128) < 12) & (np.abs(_X - 128) < 90))
    return _save(np.where(cross[..., None], np.array([230.0, 40, 200]), base))


TEXTURES = {
    "room_floor.png": floor,
    "room_ceiling.png": ceiling,
    "room_wall_nx.png": wall_nx,
    "room_wall_px.png": wall_px,
    "room_wall_nz.png": wall_nz,
    "room_wall_pz.png": wall_pz,
}


def bowl_mesh(n_phi: int = 96, n_theta: int = 32):
    """Inner surface of the unit hemisphere y <= 0: (vertices, faces, normals)."""
    # theta from the bottom pole (0) to the rim (pi / 2); one pole vertex
    verts = [np.array([0.0, -1.0, 0.0])]
    for i in range(1, n_theta + 1):
        th = 0.5 * np.pi * i / n_theta
        for k in range(n_phi):
            ph = 2.0 * np.pi * k / n_phi
            verts.append(np.array([np.sin(th) * np.cos(ph), -np.cos(th), np.sin(th) * np.sin(ph)]))
    v = np.array(verts)
    faces = []

    def ring(i, k):
        return 1 + (i - 1) * n_phi + (k % n_phi)

    for k in range(n_phi):
        faces.append([0, ring(1, k), ring(1, k + 1)])
    for i in range(1, n_theta):
        for k in range(n_phi):
            a, b = ring(i, k), ring(i, k + 1)
            c, d = ring(i + 1, k), ring(i + 1, k + 1)
            faces.append([a, c, d])
            faces.append([a, d, b])
    f = np.array(faces, dtype=np.int64)
    # orient counter-clockwise seen from inside: the face normal points to the centre
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    centroid = v[f].mean(axis=1)
    flip = np.sum(fn * centroid, axis=1) > 0
    f[flip] = f[flip][:, ::-1]
    n = -v / np.linalg.norm(v, axis=1, keepdims=True)
    return v, f, n


def main() -> None:
    for name, fn in TEXTURES.items():
        fn().save(HERE / name, optimize=False)
    import trimesh
    from trimesh.exchange.ply import export_ply

    v, f, n = bowl_mesh()
    mesh = trimesh.Trimesh(vertices=v, faces=f, vertex_normals=n, process=False)
    (HERE.parent / "reflect_concave_bowl.ply").write_bytes(export_ply(mesh, encoding="binary", vertex_normal=True))


if __name__ == "__main__":
    main()
