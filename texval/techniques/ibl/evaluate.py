"""Image-based lighting of one scene: the images of every receiver and their error parts.

For each receiver object (``glossy`` or ``diffuse`` with constant albedo and
specular weight) the probe capture of
:meth:`texval.rasterized.reflections.ReflectionRenderer.capture_cube` is
rendered from the capture point (``--probe``, default the centre of the
receiver's bounds) with the receiver itself left out, read back, and
turned into, on the receiver's pixels (the raster G-buffer's points,
interpolated normals and view vectors at the pixel centres):

``split``
    (1 - s) albedo / pi E(n) + s P(r, lod(alpha)) DFG(N.V, alpha): E of
    ``--irradiance``, P the trilinear lookup of the prefiltered mip chain
    (:func:`texval.techniques.ibl.cube.prefiltered_chain`, ``--ibl-samples``,
    ``--ibl-lod``), r = reflect(-v, n) (box-projected from the pixel's
    point with ``--reflection box``), DFG the table of
    :func:`texval.techniques.ibl.lobe.dfg_table`.
``exact_prefilter``
    the same with P prefiltered exactly at the pixel's alpha along r
    (``lod_error`` isolates the mips and the mapping).
``lobe``
    (1 - s) albedo / pi E_convolve(n) + s times the exact lobe integral over
    the capture at the pixel's own v (:func:`texval.techniques.ibl.cube.lobe_integral`).
``sh9`` / ``convolve``
    the diffuse part's two irradiances (``irradiance_error``);
    ``convolve_irradiance`` is E(n) itself (three.js's multiple-scattering term).

Pixels whose interpolated normal faces away from the viewer are black in
all of them, as in Mitsuba (its diffuse and rough-conductor BSDFs are
one-sided).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from texval.scenes.model import Texture


def receivers(scene) -> list[int]:
    """Objects lit by their surroundings that image-based lighting grades: ``glossy`` and ``diffuse`` ones."""
    return [o.index for o in scene.objects if scene.material_of(o).type in ("glossy", "diffuse")]


def material_reason(mat) -> str | None:
    """Why a receiver's material is not measured (texture-mapped albedo or specular weight), or None."""
    if isinstance(mat.albedo, Texture) or isinstance(getattr(mat, "specular", None), Texture):
        return (f"material {mat.name!r} has a texture-mapped albedo or specular weight; image-based lighting is measured "
                "on constant materials")
    return None


def material_params(mat) -> tuple[np.ndarray, float, float | None]:
    """(albedo (3,), specular weight s, GGX alpha or None) of a constant glossy or diffuse material."""
    albedo = np.asarray(mat.albedo, np.float64).ravel()[:3]
    if mat.type == "glossy":
        return albedo, float(np.asarray(mat.specular, np.float64).ravel()[0]), float(mat.roughness)
    return albedo, 0.0, None


@dataclass
class ReceiverImages:
    """The images of one receiver, full-view (H, W, 3) float64, zero off its pixels; ``pixels`` (H, W) bool."""

    object: int
    pixels: np.ndarray
    nv: np.ndarray
    split: np.ndarray
    exact_prefilter: np.ndarray | None
    lobe: np.ndarray
    sh9: np.ndarray
    convolve: np.ndarray
    capture: np.ndarray
    convolve_irradiance: np.ndarray | None = None
    diffuse_weight: float = 1.0
    timing_ms: dict = field(default_factory=dict)


def _lookup_fn(source, points, rcfg, capture, box):
    """``lookup(d, lod)`` of radiance along world directions from each point: the plain cube, or box-projected from ``points``."""
    from texval.techniques.ibl.cube import source_lookup

    if rcfg.method != "box":
        return source_lookup(source)
    from texval.rasterized.envmap import box_projected_direction

    return source_lookup(source, lambda d: box_projected_direction(points, d, capture, box[0], box[1]))


def receiver_images(scene, k: int, faces: np.ndarray, gbuf, icfg, rcfg, capture, box=None, *, dfg=None) -> ReceiverImages:
    """The images of receiver ``k`` from its capture ``faces`` (6, R, R, 3) and the camera G-buffer ``gbuf``.

    ``gbuf`` is (position relative to the camera (H, W, 3), normal (H, W, 3),
    object id (H, W)). ``dfg`` overrides the DFG table (tests).
    """
    from texval.techniques.ibl import cube as C
    from texval.techniques.ibl.lobe import dfg_lookup, dfg_table

    pos_rel, nrm, ids = gbuf
    H, W = ids.shape
    sel = ids == k
    p = np.asarray(pos_rel, np.float64)[sel]
    n = np.asarray(nrm, np.float64)[sel]
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    v = -p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-300)
    mu = np.sum(n * v, axis=-1)
    front = mu > 0
    pw = p + scene.camera.position
    mat = scene.material_of(scene.objects[k])
    albedo, s, alpha = material_params(mat)
    timing = {}

    t0 = time.perf_counter()
    sh = C.sh9_irradiance(C.sh9_project(faces), n)
    timing["sh9"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    cv = C.convolved_irradiance(faces, n)
    timing["convolve"] = (time.perf_counter() - t0) * 1e3
    e_sel = sh if icfg.irradiance == "sh9" else cv
    diffuse = (1.0 - s) * albedo / np.pi

    split_px = diffuse * e_sel
    lobe_px = diffuse * cv
    exact_px = None
    if alpha is not None and s > 0:
        look = _lookup_fn(faces, pw, rcfg, capture, box)
        r = 2.0 * mu[:, None] * n - v
        rl = r if rcfg.method != "box" else box_direction(pw, r, capture, box)
        t0 = time.perf_counter()
        filtered = icfg.filtered == "on"
        chain = C.prefiltered_chain(faces, icfg.samples, icfg.lod, filtered=filtered)
        timing["prefilter"] = (time.perf_counter() - t0) * 1e3
        table = dfg_table() if dfg is None else dfg
        d = dfg_lookup(table, mu, alpha)[:, None]
        t0 = time.perf_counter()
        pref = C.chain_lookup(chain, rl, C.lod_of_alpha(alpha, len(chain) - 1, icfg.lod))
        timing["lookup"] = (time.perf_counter() - t0) * 1e3
        split_px = split_px + s * pref * d
        exact = C.prefilter_dirs(faces, r, alpha, icfg.samples, lookup=look, filtered=filtered)
        exact_px = diffuse * e_sel + s * exact * d
        t0 = time.perf_counter()
        lobe_px = lobe_px + s * C.lobe_integral(faces, n, v, alpha, icfg.samples, lookup=look)
        timing["lobe"] = (time.perf_counter() - t0) * 1e3

    def full(x):
        out = np.zeros((H, W, 3))
        if x is not None:
            out[sel] = np.where(front[:, None], x, 0.0)
        return out

    nv = np.full((H, W), np.nan)
    nv[sel] = mu
    return ReceiverImages(object=k, pixels=sel, nv=nv, split=full(split_px),
                          exact_prefilter=full(exact_px) if exact_px is not None else None,
                          lobe=full(lobe_px), sh9=full(diffuse * sh), convolve=full(diffuse * cv),
                          capture=np.asarray(capture, np.float64), convolve_irradiance=full(cv), diffuse_weight=float(np.max(diffuse)), timing_ms=timing)


def box_direction(points, r, capture, box):
    """Box-projected lookup directions of reflected directions ``r`` from ``points``."""
    from texval.rasterized.envmap import box_projected_direction

    return box_projected_direction(points, r, capture, box[0], box[1])


def capture_faces(renderer, scene, k: int, rcfg, maps=(), shadow=None) -> tuple[np.ndarray, np.ndarray, float]:
    """The receiver's probe capture: (faces (6, R, R, 3) float64, capture point, ms), the receiver left out.

    In a lit scene ``maps`` are the lights' capture shadow maps
    (:meth:`texval.rasterized.reflections.ReflectionRenderer.shadow_maps`) and ``shadow`` their settings: the
    capture then holds the surroundings' emission plus the lights' direct light with those shadows (glossy
    surfaces shaded toward the capture point), as the lit mirror room's capture.
    """
    from texval.rasterized.reflections import default_capture

    capture = np.asarray(rcfg.probe, np.float64) if rcfg.probe is not None else default_capture(scene, k)
    cube, ms = renderer.capture_cube(scene, capture, rcfg.cube_resolution, maps, shadow, exclude=(k,))
    faces = renderer.read_cube(cube)[..., :3].astype(np.float64)
    cube.release()
    return faces, capture, ms
