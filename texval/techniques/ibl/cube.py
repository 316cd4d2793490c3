"""Cube maps in numpy for image-based lighting: sampling, the prefiltered mip chain, SH9 and convolved irradiance.

Faces are arrays (6, R, R, 3) in the layout of
:meth:`texval.rasterized.reflections.ReflectionRenderer.read_cube` (faces +X..-Z,
row j at t = (j + 0.5) / R, column i at s = (i + 0.5) / R, OpenGL's face
table of :func:`texval.rasterized.envmap.cube_face_coords`).

References
----------
.. [1] B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH 2013 course
   notes (prefiltering with n = v = r, weights n.l).
.. [2] R. Ramamoorthi, P. Hanrahan, "An efficient representation for
   irradiance environment maps", SIGGRAPH 2001 (SH9 irradiance, eq. 7-8
   constants).
.. [3] Filament documentation, "Physically based rendering", section
   "Image based lights" (lod = maxLod r (2 - r) in perceptual roughness).
"""

from __future__ import annotations

import numpy as np

from texval.rasterized.envmap import cube_direction, cube_face_coords
from texval.techniques.ibl.config import FIS_LOD_BIAS
from texval.techniques.ibl.lobe import hammersley, sample_ggx_normals, to_world

#: Face side of the roughest mip of the prefiltered chain (three.js's PMREM also stops at 8 texels).
MIN_MIP_SIZE = 8
#: ``--irradiance convolve`` sums the capture averaged down to at most this many texels a side.
CONVOLVE_SIZE = 32
LOD_MAPPINGS = ("filament", "linear")


def texel_directions(R: int) -> np.ndarray:
    """Unit directions of the texel centres of a cube of side ``R``, shape (6, R, R, 3)."""
    c = (np.arange(R) + 0.5) / R
    t, s = np.meshgrid(c, c, indexing="ij")
    return np.stack([cube_direction(f, s, t) for f in range(6)])


def texel_solid_angles(R: int) -> np.ndarray:
    """Exact solid angle (sr) of every texel of a cube of side ``R``, shape (6, R, R); they sum to 4 pi."""
    e = np.linspace(-1.0, 1.0, R + 1)

    def area(x, y):
        return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))

    y0, x0 = np.meshgrid(e[:-1], e[:-1], indexing="ij")
    y1, x1 = np.meshgrid(e[1:], e[1:], indexing="ij")
    w = area(x1, y1) - area(x0, y1) - area(x1, y0) + area(x0, y0)
    return np.broadcast_to(w, (6, R, R)).copy()


def sample(faces: np.ndarray, dirs) -> np.ndarray:
    """Bilinear lookup of ``faces`` (6, R, R, C) along ``dirs`` (..., 3), within each face (clamped at its edges)."""
    d = np.asarray(dirs, np.float64)
    R = faces.shape[1]
    f, s, t = cube_face_coords(d)
    x = np.clip(s * R - 0.5, 0.0, R - 1.0)
    y = np.clip(t * R - 0.5, 0.0, R - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), max(R - 2, 0))
    y0 = np.minimum(np.floor(y).astype(np.int64), max(R - 2, 0))
    x1, y1 = np.minimum(x0 + 1, R - 1), np.minimum(y0 + 1, R - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    return ((1 - fx) * (1 - fy) * faces[f, y0, x0] + fx * (1 - fy) * faces[f, y0, x1]
            + (1 - fx) * fy * faces[f, y1, x0] + fx * fy * faces[f, y1, x1])


def downsample(faces: np.ndarray, size: int) -> np.ndarray:
    """Box-average each face down to ``size`` texels a side (``R`` a multiple of ``size``); unchanged when ``R <= size``."""
    R = faces.shape[1]
    if R <= size:
        return faces
    k = R // size
    if k * size != R:
        raise ValueError(f"cube side {R} is not a multiple of {size}")
    return faces.reshape(6, size, k, size, k, -1).mean(axis=(2, 4))


def mip_count(R: int) -> int:
    """Levels of the prefiltered chain of a cube of side R: R, R/2, ... down to MIN_MIP_SIZE (at least one)."""
    n = 1
    while R % 2 == 0 and R // 2 >= MIN_MIP_SIZE:
        R //= 2
        n += 1
    return n


def lod_of_alpha(alpha, max_lod: int, mapping: str):
    """Mip level of GGX ``alpha``: ``filament`` max_lod r (2 - r), ``linear`` max_lod r, r = sqrt(alpha) (perceptual)."""
    r = np.sqrt(np.clip(np.asarray(alpha, np.float64), 0.0, 1.0))
    if mapping == "filament":
        return max_lod * r * (2.0 - r)
    if mapping == "linear":
        return max_lod * r
    raise ValueError(f"lod mapping must be one of {LOD_MAPPINGS}, got {mapping!r}")


def alpha_of_lod(lod, max_lod: int, mapping: str):
    """The inverse of :func:`lod_of_alpha`: the GGX alpha mip ``lod`` is filtered for (0 when max_lod is 0)."""
    x = np.asarray(lod, np.float64) / max_lod if max_lod > 0 else np.zeros_like(np.asarray(lod, np.float64))
    r = 1.0 - np.sqrt(np.clip(1.0 - x, 0.0, 1.0)) if mapping == "filament" else x
    if mapping not in LOD_MAPPINGS:
        raise ValueError(f"lod mapping must be one of {LOD_MAPPINGS}, got {mapping!r}")
    return r * r


def source_pyramid(source: np.ndarray) -> list:
    """The box-filtered mips of ``source`` (6, R, R, C): R, R/2, ... while the side is even (at least one level)."""
    out = [source]
    while out[-1].shape[1] % 2 == 0 and out[-1].shape[1] > 1:
        out.append(downsample(out[-1], out[-1].shape[1] // 2))
    return out


def pyramid_levels(R: int) -> int:
    """The number of levels of :func:`source_pyramid` of a cube of side ``R``."""
    n = 1
    while R % 2 == 0 and R > 1:
        R //= 2
        n += 1
    return n


def fis_lod(pdf, samples: int, R: int, levels: int):
    """The source mip a filtered importance sample reads (Křivánek & Colbert 2008).

    lod = 0.5 log2(Omega_s / Omega_p) + :data:`~texval.techniques.ibl.config.FIS_LOD_BIAS`, clamped to
    [0, levels - 1]: Omega_s = 1 / (samples pdf) the sample's share of the
    lobe's solid angle (pdf in 1/sr), Omega_p = 4 pi / (6 R^2) the mean
    solid angle of a texel of the full-resolution source.
    """
    omega_s = 1.0 / (samples * np.maximum(np.asarray(pdf, np.float64), 1e-300))
    omega_p = 4.0 * np.pi / (6.0 * R * R)
    return np.clip(0.5 * np.log2(np.maximum(omega_s / omega_p, 1e-300)) + FIS_LOD_BIAS, 0.0, levels - 1)


def prefilter_dirs(source: np.ndarray, dirs, alpha, samples: int, lookup=None, filtered: bool = False) -> np.ndarray:
    """Karis's prefiltered radiance along ``dirs`` (..., 3) for GGX ``alpha`` (broadcast), n = v = r.

    sum_k L(l_k) (n.l_k) / sum_k (n.l_k) over ``samples`` Hammersley
    microfacet normals m_k of D(m) cos(theta_m), l_k = reflect(-r, m_k).
    ``lookup(l, lod)`` returns the source radiance along world directions l,
    from the source's box-filtered mip ``lod`` (:func:`source_pyramid`,
    trilinear; ``lod`` None: the source itself); default the bilinear
    :func:`sample` of ``source`` (a box projection passes its own).
    ``filtered``: filtered importance sampling, each sample read at
    :func:`fis_lod` of its pdf D(m) / 4 (with v = n, pdf_l = D(m) cos_m /
    (4 v.m) = D(m) / 4). Directions with alpha 0 return the source itself.
    """
    from texval.techniques.ibl.lobe import ggx_d

    r = np.asarray(dirs, np.float64)
    a = np.broadcast_to(np.asarray(alpha, np.float64), r.shape[:-1])
    look = source_lookup(source) if lookup is None else lookup
    levels = pyramid_levels(source.shape[1]) if filtered else 1
    u = hammersley(int(samples))
    acc = np.zeros(r.shape[:-1] + (source.shape[-1],))
    wsum = np.zeros(r.shape[:-1])
    for k in range(len(u)):
        ak = np.maximum(a, 1e-7)
        m_loc = sample_ggx_normals(u[k], ak)
        m = to_world(m_loc, r)
        vm = np.sum(r * m, axis=-1)
        l = 2.0 * vm[..., None] * m - r
        nl = np.sum(r * l, axis=-1)
        w = np.where(nl > 0, nl, 0.0)
        lod = fis_lod(ggx_d(m_loc[..., 2], ak) / 4.0, len(u), source.shape[1], levels) if filtered else None
        acc += w[..., None] * look(l, lod)
        wsum += w
    out = acc / np.maximum(wsum, 1e-300)[..., None]
    mirror = a <= 0
    if np.any(mirror):
        out[mirror] = look(r[mirror], None)
    return out


def source_lookup(source: np.ndarray, project=None):
    """``lookup(d, lod)`` of ``source`` along world directions (``project(d)`` first, e.g. a box projection):
    bilinear in the source (``lod`` None) or trilinear in its box-filtered mips (:func:`source_pyramid`)."""
    pyr = []

    def look(d, lod=None):
        dd = d if project is None else project(d)
        if lod is None:
            return sample(source, dd)
        if not pyr:
            pyr.extend(source_pyramid(source))
        return chain_lookup(pyr, dd, lod)

    return look


def prefiltered_chain(source: np.ndarray, samples: int, mapping: str, filtered: bool = False) -> list:
    """The prefiltered mips of ``source`` (6, R, R, 3): level l of side R / 2^l filtered for alpha_of_lod(l).

    Level 0 (alpha 0 under both mappings) is the source itself; ``filtered``
    as in :func:`prefilter_dirs`.
    """
    R = source.shape[1]
    n = mip_count(R)
    out = [source]
    for level in range(1, n):
        size = R >> level
        a = float(alpha_of_lod(level, n - 1, mapping))
        out.append(prefilter_dirs(source, texel_directions(size), a, samples, filtered=filtered))
    return out


def chain_lookup(chain: list, dirs, lod) -> np.ndarray:
    """Trilinear lookup: bilinear in mips floor(lod) and floor(lod) + 1, linear between them (lod clamped to the chain)."""
    lod = np.clip(np.asarray(lod, np.float64), 0.0, len(chain) - 1)
    lo = np.floor(lod).astype(np.int64)
    fr = (lod - lo)[..., None]
    out = np.zeros(np.shape(dirs)[:-1] + (chain[0].shape[-1],))
    d = np.asarray(dirs, np.float64)
    for level in np.unique(lo):
        sel = lo == level
        a = sample(chain[level], d[sel])
        b = sample(chain[min(level + 1, len(chain) - 1)], d[sel])
        out[sel] = (1 - fr[sel]) * a + fr[sel] * b
    return out


# -- diffuse ---------------------------------------------------------------------------------
#: Ramamoorthi & Hanrahan's cosine-lobe factors A_l: pi, 2 pi / 3, pi / 4.
SH_BAND_FACTORS = (np.pi, 2.0 * np.pi / 3.0, np.pi / 4.0)


def sh9_basis(d) -> np.ndarray:
    """The nine real spherical harmonics Y_lm (l <= 2) of unit directions ``d`` (..., 3), shape (..., 9)."""
    d = np.asarray(d, np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([
        np.full_like(x, 0.282095),
        0.488603 * y, 0.488603 * z, 0.488603 * x,
        1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3.0 * z * z - 1.0), 1.092548 * x * z, 0.546274 * (x * x - y * y),
    ], axis=-1)


def sh9_project(faces: np.ndarray) -> np.ndarray:
    """SH coefficients L_lm (9, C) of the radiance of ``faces``: sum of L Y_lm dOmega over the texels."""
    R = faces.shape[1]
    Y = sh9_basis(texel_directions(R)) * texel_solid_angles(R)[..., None]
    return np.einsum("fijk,fijc->kc", Y, faces)


def sh9_irradiance(coeffs: np.ndarray, normals) -> np.ndarray:
    """Irradiance E(n) = sum_lm A_l L_lm Y_lm(n) (Ramamoorthi & Hanrahan 2001), shape (..., C)."""
    band = np.array([SH_BAND_FACTORS[0]] + [SH_BAND_FACTORS[1]] * 3 + [SH_BAND_FACTORS[2]] * 5)
    return sh9_basis(normals) @ (band[:, None] * coeffs)


def convolved_irradiance(faces: np.ndarray, normals, size: int = CONVOLVE_SIZE) -> np.ndarray:
    """Irradiance sum of L max(0, n.w) dOmega over the texels of ``faces`` brought to ``size``, shape (..., C).

    A side that is a multiple of ``size`` is box-averaged down to it; another
    side above ``size`` is sampled bilinearly at the texel centres of a cube
    of side ``size``; a smaller one is used as it is.
    """
    R0 = faces.shape[1]
    if R0 <= size or R0 % size == 0:
        f = downsample(faces, size)
    else:
        f = sample(faces, texel_directions(size))
    R = f.shape[1]
    w = texel_directions(R).reshape(-1, 3)
    L = (f.reshape(-1, f.shape[-1]) * texel_solid_angles(R).reshape(-1, 1))
    n = np.asarray(normals, np.float64)
    flat = n.reshape(-1, 3)
    out = np.empty((len(flat), f.shape[-1]))
    for s0 in range(0, len(flat), 512):
        c = np.maximum(flat[s0:s0 + 512] @ w.T, 0.0)
        out[s0:s0 + 512] = c @ L
    return out.reshape(n.shape[:-1] + (f.shape[-1],))


def lobe_integral(source: np.ndarray, n, v, alpha, samples: int, lookup=None) -> np.ndarray:
    """The exact GGX lobe's reflected radiance, integral of f_ggx L cos_o, at each point's own n and v.

    Importance-sampled with ``samples`` Hammersley normals of D(m) cos(theta_m)
    about n: each l = reflect(-v, m) above the surface weighs
    G1(v) G1(l) (v.m) / (cos_v cos_m) (f cos_o / pdf of that sampling).
    ``lookup(l, lod)`` as in :func:`prefilter_dirs` (always read at lod None: the lobe integral never filters).
    """
    from texval.techniques.ibl.lobe import smith_g1

    n = np.asarray(n, np.float64)
    v = np.asarray(v, np.float64)
    a = np.broadcast_to(np.asarray(alpha, np.float64), n.shape[:-1])
    look = source_lookup(source) if lookup is None else lookup
    cv = np.clip(np.sum(n * v, axis=-1), 1e-7, 1.0)
    u = hammersley(int(samples))
    acc = np.zeros(n.shape[:-1] + (source.shape[-1],))
    for k in range(len(u)):
        m = to_world(sample_ggx_normals(u[k], np.maximum(a, 1e-7)), n)
        vm = np.sum(v * m, axis=-1)
        l = 2.0 * vm[..., None] * m - v
        cl = np.sum(n * l, axis=-1)
        cm = np.sum(n * m, axis=-1)
        g = smith_g1(cv, vm, a) * smith_g1(cl, vm, a)
        w = np.where((cl > 0) & (vm > 0), g * vm / (cv * np.maximum(cm, 1e-12)), 0.0)
        acc += w[..., None] * look(l, None)
    return acc / len(u)
