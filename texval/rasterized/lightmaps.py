"""Light maps in moderngl: shading from baked irradiance.

A light map of an object is an irradiance image E (h, w, 3), float32, in
W/m^2, over the object's texture coordinates with the format's texture
convention (row 0 is v = 1, sampled at ``(u, 1 - v)``, clamp-to-edge). The
rasterized frame of the light-mapped objects is then one pass from the
camera (:func:`render_lightmapped`): every object is drawn with depth
testing (so occlusion is right; opacity maps are alpha-tested), and the
fragments of light-mapped objects write

    L = kd(u, v) / pi * E(u, v)

(``kd`` the albedo of a diffuse material; the Lambertian lobe
``(1 - s) * albedo`` of a glossy one), with E fetched from a float32 GL
texture by ``config.filter`` (``nearest`` or ``bilinear``). The other
objects write 0 and mask False, so that a complete frame is
:func:`compose_lightmapped` of this image and a dynamically shaded one.

How big a map is follows from ``config.resolution`` (texels per metre of
the object's surface, :func:`lightmap_shape`); :func:`texel_positions` gives
the world positions of the texel centres of a planar object, for a baker.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from texval.conventions import flip_gl_rows
from texval.errors import OptionError
from texval.rasterized.shadows import (
    UNIT_ALBEDO,
    UNIT_LIGHTMAP,
    UNIT_OPACITY,
    UNIT_SPECULAR,
    ShadowRenderer,
    camera_view_proj,
)
from texval.scenes.model import Scene

LIGHTMAP_FILTERS = ("nearest", "bilinear")


@dataclass(frozen=True)
class LightmapConfig:
    """Settings of light-mapped shading, echoed in results.

    Attributes
    ----------
    resolution : float
        Texels per metre of surface (> 0): a planar object of extent
        ``a x b`` metres along u and v gets a ``ceil(b * resolution) x
        ceil(a * resolution)`` map (:func:`lightmap_shape`).
    filter : str
        Texture filter of the irradiance lookup: ``nearest`` or
        ``bilinear`` (clamp-to-edge in both).
    alpha_threshold : float
        Alpha test of materials with an opacity map, in [0, 1], as in
        :class:`texval.rasterized.config.ShadowMapConfig`.
    """

    resolution: float
    filter: str = "bilinear"
    alpha_threshold: float = 0.5

    def __post_init__(self):
        r = self.resolution
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
            raise OptionError("--lightmap-resolution", f"must be a finite number of texels per metre > 0, got {r!r}")
        object.__setattr__(self, "resolution", float(r))
        if self.filter not in LIGHTMAP_FILTERS:
            raise OptionError("--lightmap-filter", f"must be one of {', '.join(LIGHTMAP_FILTERS)}, got {self.filter!r}")
        a = self.alpha_threshold
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not (0.0 <= a <= 1.0):
            raise OptionError("--alpha-threshold", f"must be a number in [0, 1], got {a!r}")
        object.__setattr__(self, "alpha_threshold", float(a))

    def to_dict(self) -> dict:
        return asdict(self)


def _uv_affine(obj) -> np.ndarray:
    """Least-squares affine map world = [u, v, 1] @ A, shape (3, 3), of an object whose
    uvs are an affine function of position (planes); ValueError otherwise."""
    m = obj.mesh
    if m.uvs is None:
        raise ValueError(f"object {obj.index} ({obj.shape}) has no texture coordinates: it cannot be light-mapped")
    X = np.hstack([m.uvs, np.ones((len(m.uvs), 1))])
    A, *_ = np.linalg.lstsq(X, m.vertices, rcond=None)
    scale = max(float(np.ptp(m.vertices, axis=0).max()), 1e-12)
    if np.abs(X @ A - m.vertices).max() > 1e-9 * scale:
        raise ValueError(f"object {obj.index}: texture coordinates are not an affine map of position (not planar)")
    return A


def lightmap_shape(obj, config: LightmapConfig) -> tuple[int, int]:
    """``(h, w)`` of a light map of a planar object at ``config.resolution`` texels per metre.

    ``w`` spans u, ``h`` spans v (world lengths of the uv square's edges);
    each at least 1.
    """
    A = _uv_affine(obj)
    du, dv = np.linalg.norm(A[0]), np.linalg.norm(A[1])
    return max(1, math.ceil(dv * config.resolution - 1e-9)), max(1, math.ceil(du * config.resolution - 1e-9))


def texel_positions(obj, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """World positions (h, w, 3) float64 and uvs (h, w, 2) of a planar object's texel centres.

    Row 0 of the map is v = 1 (texel row j covers v in
    ``[1 - (j + 1) / h, 1 - j / h]``), column i covers u in ``[i / w, (i + 1) / w]``.
    """
    h, w = shape
    A = _uv_affine(obj)
    u = (np.arange(w) + 0.5) / w
    v = 1.0 - (np.arange(h) + 0.5) / h
    uv = np.stack(np.meshgrid(u, v, indexing="xy"), axis=-1)
    X = np.concatenate([uv, np.ones((h, w, 1))], axis=-1)
    return X @ A, uv


def _check_maps(scene: Scene, maps: dict) -> dict:
    out = {}
    for k, E in maps.items():
        if not isinstance(k, (int, np.integer)) or not 0 <= int(k) < len(scene.objects):
            raise ValueError(f"light map key {k!r} is not an object index of scene {scene.name!r}")
        o = scene.objects[int(k)]
        if o.mesh.uvs is None:
            raise ValueError(f"object {o.index} ({o.shape}) has no texture coordinates: it cannot be light-mapped")
        mat = scene.material_of(o)
        if mat.type not in ("diffuse", "glossy"):
            raise ValueError(f"object {o.index}: a light map needs a diffuse or glossy material, not {mat.type!r}")
        E = np.ascontiguousarray(E, dtype=np.float32)
        if E.ndim != 3 or E.shape[2] != 3 or E.shape[0] < 1 or E.shape[1] < 1:
            raise ValueError(f"light map of object {o.index} must have shape (h, w, 3), got {E.shape}")
        if not np.all(np.isfinite(E)):
            raise ValueError(f"light map of object {o.index} has non-finite values")
        out[int(k)] = E
    return out


def render_lightmapped(renderer: ShadowRenderer, scene: Scene, maps: dict, config: LightmapConfig):
    """Camera frame of the light-mapped objects of ``scene``.

    Parameters
    ----------
    renderer : ShadowRenderer
        Its GL context, scene buffers and framebuffers are used.
    scene : Scene
    maps : dict of int -> ndarray (h, w, 3) float32
        Object index -> irradiance in W/m^2, row 0 at v = 1.
    config : LightmapConfig

    Returns
    -------
    image : ndarray (H, W, 3) float32
        ``kd / pi * E`` on light-mapped objects, 0 elsewhere.
    mask : ndarray (H, W) bool
        Pixels whose visible surface is a light-mapped object.
    ms : float
        Wall time of the draw and the read-back (after a ``ctx.finish()``
        that ends the texture uploads); programs are compiled before.

    Raises
    ------
    ValueError
        A key that is not an object index, an object without uvs or with a
        material other than diffuse/glossy, or a map of the wrong shape.
    """
    import moderngl

    maps = _check_maps(scene, maps)
    ctx = renderer.ctx
    objs, textures = renderer._upload(scene)
    w, h = scene.camera.width, scene.camera.height
    fbo = renderer._camera_fbo(w, h, 1)
    prog = renderer.program("lightmap")
    flt = moderngl.NEAREST if config.filter == "nearest" else moderngl.LINEAR
    gl_maps = {}
    try:
        for k, E in maps.items():
            t = ctx.texture((E.shape[1], E.shape[0]), 3, E.tobytes(), dtype="f4", alignment=4)
            t.repeat_x = t.repeat_y = False  # clamp to edge
            t.filter = (flt, flt)
            gl_maps[k] = t
        set_ = renderer._set
        set_(prog, "view_proj", camera_view_proj(scene).T)
        set_(prog, "alpha_threshold", float(config.alpha_threshold))
        for name, unit in (
            ("albedo_tex", UNIT_ALBEDO),
            ("specular_tex", UNIT_SPECULAR),
            ("opacity_tex", UNIT_OPACITY),
            ("lightmap", UNIT_LIGHTMAP),
        ):
            set_(prog, name, unit)

        def per_object(p, o):
            mat = scene.material_of(o)
            renderer._set_opacity(p, mat, textures)
            if o.index in gl_maps:
                gl_maps[o.index].use(UNIT_LIGHTMAP)
                set_(p, "use_lightmap", True)
                renderer._set_material(p, mat, textures)
            else:
                set_(p, "use_lightmap", False)

        ctx.finish()
        t0 = time.perf_counter()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        renderer._draw(prog, objs, per_object)
        out = flip_gl_rows(np.frombuffer(fbo.read(attachment=0, components=4, dtype="f4"), np.float32).reshape(h, w, 4))
        ms = (time.perf_counter() - t0) * 1e3
    finally:
        for t in gl_maps.values():
            t.release()
    return np.ascontiguousarray(out[..., :3]), out[..., 3] > 0.5, ms


def compose_lightmapped(image: np.ndarray, mask: np.ndarray, dynamic: np.ndarray) -> np.ndarray:
    """A complete frame: the light-mapped ``image`` where ``mask``, ``dynamic`` (H, W, 3) elsewhere."""
    if image.shape != dynamic.shape or mask.shape != image.shape[:2]:
        raise ValueError(f"shapes differ: image {image.shape}, mask {mask.shape}, dynamic {dynamic.shape}")
    return np.where(mask[..., None], image, dynamic).astype(np.float32)
