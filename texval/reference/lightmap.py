"""Light-map bake with Mitsuba: direct irradiance at texel centres.

Layout
    A light map covers one object's uv square [0, 1]^2. Texel (row r,
    column c) has its centre at ``uv = ((c + 0.5) / width, 1 - (r + 0.5) / height)``:
    row 0 is v = 1, the convention of the scene's textures. The texel counts
    follow the world size of the uv map: ``width = max(1, ceil(L_u * texels_per_metre))``
    with ``L_u`` the mean world length of dP/du over the triangles (their
    uv->world Jacobians, weighted by uv area), ``height`` likewise with
    dP/dv (an 8 m x 4 m plane at 10 texels/m gets 80 x 40 texels). Texel
    centres are located in uv space (per triangle, the centres inside its uv
    bounding box, barycentric test, vectorised) and mapped to the world by
    barycentric interpolation of the vertices and of the shading normals.
    uvs outside [0, 1] are not covered by the map.
Irradiance
    ``E = sum over lights of w * max(0, n . l) * T`` at each covered texel
    centre, W/m^2: ``w`` the weight of Mitsuba's own ``sample_direction``
    of the light's emitter (``intensity / d^2`` with the spot's cone and
    falloff, or the directional irradiance), n the interpolated shading
    normal, T the shadow transmittance through opacity maps of
    :mod:`texval.reference.transparency` from the shadow casters, for the
    lights with ``casts_shadows`` (other lights are unshadowed). Shadow rays
    start with Mitsuba's own offset (``spawn_ray_to`` of an interaction with
    the texel's p and n), camera-relative as everywhere.
Dilation
    Texels whose centre no triangle covers (uv-island borders, gaps) take
    the value of the nearest covered texel
    (``scipy.ndimage.distance_transform_edt(..., return_indices=True)``), so
    that bilinear filtering across island borders does not bleed black.
Cache
    :func:`cached_bake` stores bakes in ``<cache root>/lightmap/`` (the root
    of :mod:`texval.reference.cache`), keyed on the scene digest, the object,
    texels_per_metre, the variant and versions; written atomically, every
    array checked against its digest on reading, a corrupt entry recomputed
    with a warning.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texval.reference.mitsuba_kit import from_np, to_np
from texval.errors import OptionError
from texval.reference.cache import read_entry, write_entry
from texval.scenes.model import Scene, SceneObject


OPTION = "--lightmap-resolution"
MAX_SIDE = 8192
LIGHTMAP_FORMAT = 1


def lightmappable(scene: Scene) -> list[int]:
    """Objects that can be light-mapped: a mesh with uvs and a diffuse material without opacity.

    Parameters
    ----------
    scene : Scene

    Returns
    -------
    list of int
        Object indices, in file order.
    """
    out = []
    for o in scene.objects:
        m = scene.material_of(o)
        if o.mesh.uvs is not None and m.type == "diffuse" and m.opacity is None:
            out.append(o.index)
    return out


@dataclass(frozen=True, eq=False)
class LightmapLayout:
    """Texel layout of one object's light map (see the module docstring).

    Attributes
    ----------
    object : int
        Object index.
    width, height : int
        Texels along u and along v.
    texels_per_metre : float
    position : ndarray, shape (height, width, 3), float64
        World position of each texel centre (metres); NaN where not covered.
    normal : ndarray, shape (height, width, 3), float64
        Normalised interpolated shading normal; 0 where not covered.
    covered : ndarray, shape (height, width), bool
        Texel centres inside some triangle's uv footprint.
    """

    object: int
    width: int
    height: int
    texels_per_metre: float
    position: np.ndarray
    normal: np.ndarray
    covered: np.ndarray


@dataclass(frozen=True, eq=False)
class Lightmap:
    """A baked light map.

    Attributes
    ----------
    layout : LightmapLayout
    irradiance : ndarray, shape (height, width, 3), float32
        Direct irradiance at the texel centres, W/m^2; uncovered texels
        dilated from the nearest covered one.
    bake_ms : float
        Wall time of the bake (milliseconds).
    variant : str
        Mitsuba variant.
    """

    layout: LightmapLayout
    irradiance: np.ndarray
    bake_ms: float
    variant: str


def _texel_counts(obj: SceneObject, tpm: float) -> tuple[int, int]:
    m = obj.mesh
    uv = m.uvs[m.faces]  # (F, 3, 2)
    p = m.vertices[m.faces]  # (F, 3, 3)
    duv = np.stack([uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]], axis=2)  # (F, 2, 2): columns are edges
    dp = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # (F, 3, 2)
    det = duv[:, 0, 0] * duv[:, 1, 1] - duv[:, 0, 1] * duv[:, 1, 0]
    ok = np.abs(det) > 1e-14
    if not ok.any():
        raise OptionError(OPTION, f"object {obj.index} has degenerate texture coordinates (zero uv area)")
    inv = np.zeros_like(duv)
    inv[ok, 0, 0] = duv[ok, 1, 1] / det[ok]
    inv[ok, 0, 1] = -duv[ok, 0, 1] / det[ok]
    inv[ok, 1, 0] = -duv[ok, 1, 0] / det[ok]
    inv[ok, 1, 1] = duv[ok, 0, 0] / det[ok]
    jac = dp @ inv  # (F, 3, 2): [dP/du, dP/dv]
    area = 0.5 * np.abs(det) * ok
    lu = float(np.sum(area * np.linalg.norm(jac[:, :, 0], axis=1)) / area.sum())
    lv = float(np.sum(area * np.linalg.norm(jac[:, :, 1], axis=1)) / area.sum())
    # a hair below the product so that 8 m * 10 / m is 80 texels, not 81
    w = max(1, math.ceil(lu * tpm * (1.0 - 1e-9)))
    h = max(1, math.ceil(lv * tpm * (1.0 - 1e-9)))
    return w, h


def lightmap_layout(obj: SceneObject, texels_per_metre: float) -> LightmapLayout:
    """Texel layout of ``obj``'s light map.

    Parameters
    ----------
    obj : SceneObject
        Must have uvs.
    texels_per_metre : float
        > 0.

    Returns
    -------
    LightmapLayout

    Raises
    ------
    OptionError
        (``--lightmap-resolution``) texels_per_metre <= 0 or not finite, a
        map over 8192 texels on a side, or an object without uvs.
    """
    tpm = float(texels_per_metre)
    if not (math.isfinite(tpm) and tpm > 0):
        raise OptionError(OPTION, f"texels per metre must be a positive number, got {texels_per_metre!r}")
    m = obj.mesh
    if m.uvs is None:
        raise OptionError(OPTION, f"object {obj.index} ({obj.shape}) has no texture coordinates to light-map")
    w, h = _texel_counts(obj, tpm)
    if w > MAX_SIDE or h > MAX_SIDE:
        raise OptionError(
            OPTION, f"{tpm:g} texels/m gives a {w} x {h} light map for object {obj.index}; at most {MAX_SIDE} a side"
        )
    uv = m.uvs[m.faces]  # (F, 3, 2)
    # candidate texels per triangle: centres inside the uv bounding box
    umin, umax = uv[..., 0].min(axis=1), uv[..., 0].max(axis=1)
    vmin, vmax = uv[..., 1].min(axis=1), uv[..., 1].max(axis=1)
    c0 = np.clip(np.ceil(umin * w - 0.5), 0, w - 1).astype(np.int64)
    c1 = np.clip(np.floor(umax * w - 0.5), -1, w - 1).astype(np.int64)
    r0 = np.clip(np.ceil((1.0 - vmax) * h - 0.5), 0, h - 1).astype(np.int64)
    r1 = np.clip(np.floor((1.0 - vmin) * h - 0.5), -1, h - 1).astype(np.int64)
    nc = np.maximum(c1 - c0 + 1, 0)
    nr = np.maximum(r1 - r0 + 1, 0)
    cnt = nc * nr
    tri = np.repeat(np.arange(len(uv)), cnt)
    start = np.repeat(np.cumsum(cnt) - cnt, cnt)
    k = np.arange(len(tri)) - start
    col = c0[tri] + k % np.maximum(nc[tri], 1)
    row = r0[tri] + k // np.maximum(nc[tri], 1)
    pu = (col + 0.5) / w
    pv = 1.0 - (row + 0.5) / h
    a, b, c = uv[tri, 0], uv[tri, 1], uv[tri, 2]
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    qx, qy = pu - a[:, 0], pv - a[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = (qx * e2[:, 1] - qy * e2[:, 0]) / det
        l2 = (e1[:, 0] * qy - e1[:, 1] * qx) / det
    l0 = 1.0 - l1 - l2
    eps = 1e-9  # centres on a shared edge belong to either triangle
    inside = (np.abs(det) > 1e-14) & (l0 >= -eps) & (l1 >= -eps) & (l2 >= -eps)
    tri, row, col = tri[inside], row[inside], col[inside]
    bary = np.stack([l0[inside], l1[inside], l2[inside]], axis=1)
    f = m.faces[tri]
    pos = np.einsum("nk,nkc->nc", bary, m.vertices[f])
    nrm = np.einsum("nk,nkc->nc", bary, m.normals[f])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    position = np.full((h, w, 3), np.nan)
    normal = np.zeros((h, w, 3))
    covered = np.zeros((h, w), dtype=bool)
    position[row, col] = pos
    normal[row, col] = nrm
    covered[row, col] = True
    for a_ in (position, normal, covered):
        a_.setflags(write=False)
    return LightmapLayout(
        object=int(obj.index), width=int(w), height=int(h), texels_per_metre=tpm,
        position=position, normal=normal, covered=covered,
    )


def _dilate(values: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """Fill uncovered texels with the nearest covered texel's value."""
    from scipy import ndimage

    if covered.all() or not covered.any():
        return values
    _, (ri, ci) = ndimage.distance_transform_edt(~covered, return_indices=True)
    return values[ri, ci]


def bake_lightmap(scene: Scene, obj_index: int, texels_per_metre: float) -> Lightmap:
    """Bake the direct irradiance of one object's light map (see the module docstring).

    Parameters
    ----------
    scene : Scene
    obj_index : int
        An object of :func:`lightmappable`.
    texels_per_metre : float

    Returns
    -------
    Lightmap

    Raises
    ------
    OptionError
        Bad ``texels_per_metre`` (``--lightmap-resolution``), or an object
        that cannot be light-mapped (``--lightmap-object``).
    TexvalError
        In the ``scalar_rgb`` variant (no vectorised ray queries).
    """
    import drjit as dr

    from texval.errors import TexvalError
    from texval.reference.convert import to_mitsuba_dict
    from texval.reference.transparency import ObjectIds, light_target, shadow_rays, transmittance
    from texval.reference.variants import mitsuba, versions

    if obj_index not in lightmappable(scene):
        raise TexvalError(
            f"scene {scene.name!r}: object {obj_index} cannot be light-mapped (needs uvs and a diffuse material "
            f"without opacity); candidates: {lightmappable(scene)}"
        )
    layout = lightmap_layout(scene.objects[obj_index], texels_per_metre)
    mi = mitsuba()
    var = versions()["variant"]
    if var == "scalar_rgb":
        raise TexvalError("light-map bakes need vectorised ray queries; install libllvm19 for the llvm_ad_rgb variant")
    t0 = time.perf_counter()
    origin = scene.camera.position
    casters = [o.index for o in scene.objects if o.casts_shadows]
    # the emitters (for sample_direction) live in a scene of the casters
    ms = mi.load_dict(to_mitsuba_dict(mi, scene, origin, objects=casters, lights=True, sensor=False))
    ids = ObjectIds(mi, ms) if casters else None
    emitters = {e.id(): e for e in ms.emitters()}
    cov = layout.covered
    p = (layout.position[cov] - origin).astype(np.float32)
    n = layout.normal[cov].astype(np.float32)
    npts = len(p)
    it = dr.zeros(mi.SurfaceInteraction3f, npts)
    it.p = mi.Point3f(*(from_np(mi.Float, p[:, c], np.float32) for c in range(3)))
    it.n = mi.Normal3f(*(from_np(mi.Float, n[:, c], np.float32) for c in range(3)))
    it.sh_frame = mi.Frame3f(it.n)
    e_tot = np.zeros((npts, 3))
    for i, lt in enumerate(scene.lights):
        em = emitters[f"light{i}"]
        ds, wt = em.sample_direction(it, mi.Point2f(0.5, 0.5), True)
        cos = dr.maximum(dr.dot(it.n, ds.d), 0.0)
        e = wt * cos
        dr.eval(e)
        e = np.nan_to_num(to_np(e, np.float64).T)
        if lt.casts_shadows and casters:
            live = np.flatnonzero(np.any(e > 0, axis=1))
            T = np.zeros(npts)
            if len(live):
                so, sd, sm = shadow_rays(mi, it, lt, origin)
                T[live], _ = transmittance(mi, ms, so[live], sd[live], sm[live], light_target(lt, origin), ids=ids)
            e *= T[:, None]
        e_tot += e
    irr = np.zeros((layout.height, layout.width, 3), dtype=np.float32)
    irr[cov] = e_tot
    irr = np.ascontiguousarray(_dilate(irr, cov), dtype=np.float32)
    return Lightmap(layout=layout, irradiance=irr, bake_ms=(time.perf_counter() - t0) * 1e3, variant=var)


# -- cache --------------------------------------------------------------------
def lightmap_key(scene: Scene, obj_index: int, texels_per_metre: float) -> str:
    """Cache key of a bake (scene digest, object, texels/m, versions, variant)."""
    from texval.reference.cache import reference_key

    return reference_key(scene, {"kind": "lightmap", "lightmap_format": LIGHTMAP_FORMAT, "object": int(obj_index),
                                 "texels_per_metre": float(texels_per_metre)})


def save_lightmap(path: Path, lm: Lightmap) -> None:
    """Write a bake atomically (temporary file in the same directory, then ``os.replace``)."""
    lay = lm.layout
    arrays = {"position": lay.position, "normal": lay.normal, "covered": lay.covered, "irradiance": lm.irradiance}
    header = {
        "format": LIGHTMAP_FORMAT,
        "object": lay.object,
        "width": lay.width,
        "height": lay.height,
        "texels_per_metre": lay.texels_per_metre,
        "bake_ms": lm.bake_ms,
        "variant": lm.variant,
    }
    write_entry(path, arrays, header)


def load_lightmap(path: Path) -> Lightmap:
    """Read a cached bake, verifying every array's digest.

    Raises
    ------
    texval.reference.cache.CorruptEntry
        Truncated, unreadable, of another format, or not matching its digests.
    """
    from texval.reference.cache import CorruptEntry

    header, arrays = read_entry(path, LIGHTMAP_FORMAT)
    try:
        for a in arrays.values():
            a.setflags(write=False)
        layout = LightmapLayout(
            object=int(header["object"]), width=int(header["width"]), height=int(header["height"]),
            texels_per_metre=float(header["texels_per_metre"]), position=arrays["position"],
            normal=arrays["normal"], covered=arrays["covered"],
        )
        return Lightmap(layout=layout, irradiance=arrays["irradiance"], bake_ms=float(header["bake_ms"]),
                        variant=str(header["variant"]))
    except KeyError as exc:
        raise CorruptEntry(f"{path}: missing {exc}") from exc


def cached_bake(scene: Scene, obj_index: int, texels_per_metre: float, *, use_cache: bool = True):
    """:func:`bake_lightmap`, from the cache when possible.

    Returns
    -------
    lightmap : Lightmap
    hit : bool
        Whether it came from the cache.
    """
    from texval.reference.cache import cache_root, cached_entry

    if not use_cache:
        return bake_lightmap(scene, obj_index, texels_per_metre), False
    path = cache_root() / "lightmap" / f"{lightmap_key(scene, obj_index, texels_per_metre)}.npz"
    return cached_entry(path, load_lightmap, lambda: bake_lightmap(scene, obj_index, texels_per_metre), save_lightmap, "light-map")
