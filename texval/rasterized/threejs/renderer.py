"""three.js (r187) as a backend: its own shadow maps and cube-map reflections, in headless Chromium.

three.js is used as an application would use it; none of its code is
patched. The browser side is ``page/texval_three.js``; the session (server,
Chromium, Playwright) is :mod:`texval.rasterized.threejs.session`.

Scene
    The scene model's triangles, one ``THREE.Mesh`` per object with a
    ``BufferGeometry`` of its vertices rebased on the camera
    (:func:`texval.conventions.rebase`: float64 subtraction, then float32),
    its shading normals, uvs (zeros where the mesh has none) and its faces
    as a uint32 index: no re-triangulation. They travel as raw float32 /
    uint32 bytes from the loopback server, once per scene. Textures are
    float32 RGBA ``DataTexture`` s (linear, bilinear, clamp-to-edge), their
    rows turned over so that three samples (u, v) where moderngl samples
    (u, 1 - v) of the unflipped image. The camera is a
    ``PerspectiveCamera`` whose ``matrixWorldInverse`` and
    ``projectionMatrix`` are texval's :func:`~texval.conventions.look_at_matrix`
    (eye at the origin) and :func:`~texval.conventions.perspective_matrix`
    (``matrixAutoUpdate`` and ``matrixWorldAutoUpdate`` off), not three's fov,
    so the pixel centres are moderngl's.
    Renderer: ``antialias: false``, ``NoToneMapping``, ``LinearSRGBColorSpace``
    output, every pass into a ``FloatType`` RGBA render target with nearest
    filtering, read back with ``readRenderTargetPixels`` (row 0 at the
    bottom; turned over with :func:`~texval.conventions.flip_gl_rows`).

G-buffer
    Three passes of a small ``ShaderMaterial`` (double-sided, alpha-tested
    like three's ``alphaTest``): camera-relative position with the object
    id, the interpolated normal, and (on an unindexed copy of the same
    triangles, ``BufferGeometry.toNonIndexed``) each pixel's triangle index.
    ``Frame.position`` is the float64 hit of the pixel-centre ray with that
    triangle (:func:`pixel_hits`) plus the camera position: SwiftShader
    interpolates from vertices snapped to its sub-pixel grid, so three's own
    interpolated positions sit about 0.01-0.02 px off the pixel centres
    (``meta["interpolated_position"]``, world, and its offset
    ``meta["interpolated_offset_px"]``; on spot_cube's floor at 256 x 256
    that is 1.2 mm, against 6e-6 m for moderngl on llvmpipe). three's
    shadow lookup uses its interpolated position: a 0.02 px shift, far
    below what the shadow metrics resolve.

Shadow factor V (per light)
    The light alone, no ambient light, every object a white
    ``MeshLambertMaterial``: one render with ``receiveShadow`` true and one
    with it false (in r187 ``receiveShadow`` is a per-object uniform, so
    both renders use the same program). ``V = shadowed / unshadowed``.
    This is exact: in three's Lambert (``meshlambert.glsl.js``) the light's
    contribution is added by ``lights_fragment_begin`` as
    ``RE_Direct_Lambert``: ``irradiance = dot(n, l) * directLight.color``,
    ``directDiffuse += irradiance * BRDF_Lambert(diffuseColor)``, where
    ``directLight.color`` has just been multiplied by the light's shadow
    factor (``getShadow`` / ``getPointShadow`` of ``shadowmap_pars_fragment``,
    or 1 when ``receiveShadow`` is false); with one light, no
    ``AmbientLight``, no light probe, no emission, no light map and no tone
    mapping nothing else adds to the output, so the ratio is the shadow
    factor (to float32 rounding, about 1e-7). Where the unshadowed render is
    0 (or not finite) no light reaches the pixel (it faces away, or lies
    outside the spot's cone): V is undefined there and set to 1 (such a
    pixel is never one of the reference's receivers); NaN where the pixel
    sees nothing. ``extra["unshadowed"]`` keeps the unshadowed render.

Materials and shadow sides
    three draws a material's own side in the camera pass and, for basic and
    PCF maps, the opposite side into the shadow map (``shadowSide`` null).
    The objects here are ``side: DoubleSide`` in the camera passes (so
    coverage is every backend's and the reference's) with ``shadowSide`` set
    to what three r187 would pick for a ``FrontSide`` material
    (``ThreejsShadowConfig.shadow_side_resolved``: back faces for basic and
    PCF, front faces for VSM), or the side asked for. Objects with
    ``casts_shadows = false`` get ``castShadow`` false; under VSM three still
    draws receivers (``receiveShadow``) into the map (``WebGLShadowMap``).

Lights
    :func:`texval.conventions.threejs_light` maps texval's lights to
    ``SpotLight`` (angle = cutoff, penumbra 0, decay 2), ``PointLight``
    (decay 2; a cube shadow map of perspective depth per face) and
    ``DirectionalLight``; :mod:`texval.rasterized.threejs.fit` sets their
    shadow cameras. Point lights with VSM are ``unsupported``: r187's
    ``WebGLShadowMap`` skips them ("VSM shadow maps are not supported for
    PointLights") and ``lights_fragment_begin`` applies no shadow.

Depth and texel size
    ``depth`` is the contract's w of the G-buffer position (spot: along the
    axis; point: Euclidean; directional: from the map's near plane);
    ``texel_world`` is ``2 w_axis tan(fov / 2) / R`` (spot, point with w_axis
    along the cube face's axis) or window / R (directional).
    ``extra["bias_m"]`` is ``config.bias`` in metres of w at each pixel
    (:func:`texval.conventions.threejs_bias_metres`). three's stored depth is
    not read back (``stored_depth`` None).

Timing
    ``timing_ms["technique"]``: one warm frame of what a three.js app pays:
    ``renderer.render`` of the scene with every requested light, shadows on
    (their shadow passes and the lit pass), and ``readRenderTargetPixels``
    of the float result; the median of ``TIMED_REPEATS`` runs after one
    untimed render (compilation excluded). ``depth_pass_<i>`` /
    ``pass_ms``: light i's warm shadowed render minus the same render with
    ``shadowMap.autoUpdate`` off (the lit pass alone). ``frame``: this
    whole ``render`` call (G-buffer, visibility pairs, the shaded frame,
    transfers). ``startup``: the session's one-time start (browser, page,
    WebGL), not part of any frame; ``compile_<i>``: the first render of each
    light (programs compiled, map allocated).

Frame
    ``backend="threejs"``; ``shaded``: the ordinary frame on three's
    ``MeshLambertMaterial`` (albedo or albedo map, emission; glossy objects
    get only their albedo, mirrors black): three's image, with three's
    shadows. ``meta``: ``settings`` (every :class:`ThreejsShadowConfig`
    field and the resolved shadow side), ``versions`` (``three`` =
    ``THREE.REVISION``, ``chromium``, ``playwright``), ``light_views`` (each
    shadow camera), ``gl_renderer``, ``bias_convention``.
"""

from __future__ import annotations

import logging
import time
import weakref

import numpy as np

from texval.conventions import flip_gl_rows, look_at_matrix, perspective_matrix, rebase, threejs_bias_metres, threejs_light
from texval.errors import OptionError
from texval.rasterized.threejs.config import POINT_VSM_REASON, REFLECTION_UNSUPPORTED, ThreejsShadowConfig  # noqa: F401
from texval.rasterized.threejs.fit import ShadowCamera, fit_shadow_camera
from texval.rasterized.threejs.session import ThreejsSession
from texval.results import Frame, LightFrame
from texval.scenes.model import Scene, Texture

log = logging.getLogger(__name__)

#: Warm repetitions of the technique frame (median kept).
TIMED_REPEATS = 3
BIAS_CONVENTION = ("three's shadow.bias is added to the receiver's shadow-map window depth z in [0, 1] before the compare "
                   "(lit when z + bias <= z'): negative values move toward the light; in metres see "
                   "texval.conventions.threejs_bias_metres")


def _cube_range(scene: Scene, capture) -> tuple[np.ndarray, float, float]:
    """(capture point relative to the camera, near, far) of a ``CubeCamera`` at ``capture``: far 1.01 times the largest
    distance to the scene's bounding-box corners, near 1e-3 of it (as moderngl's capture)."""
    c_rel = np.asarray(capture, np.float64) - scene.camera.position
    b = scene.bounds - scene.camera.position
    corners = np.array([[b[i, 0], b[j, 1], b[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    far = 1.01 * float(np.max(np.linalg.norm(corners - c_rel, axis=1))) + 1e-3
    return c_rel, 1e-3 * far, far


def _rgba(arr: np.ndarray, w: int, h: int) -> np.ndarray:
    return flip_gl_rows(np.asarray(arr, np.float32).reshape(h, w, 4))


def pixel_rays(scene: Scene) -> np.ndarray:
    """Camera-relative directions through the pixel centres (float64, unit length along the view axis), (H, W, 3).

    From the same :func:`~texval.conventions.look_at_matrix` and
    :func:`~texval.conventions.perspective_matrix` the page renders with:
    pixel (i, j) has NDC ``(2 (i + 0.5) / W - 1, 1 - 2 (j + 0.5) / H)``.
    """
    cam = scene.camera
    w, h = cam.width, cam.height
    t = np.tan(np.radians(cam.fov_y) / 2.0)
    x = (2.0 * (np.arange(w) + 0.5) / w - 1.0) * t * (w / h)
    y = (1.0 - 2.0 * (np.arange(h) + 0.5) / h) * t
    d_cam = np.stack(np.broadcast_arrays(x[None, :], y[:, None], -np.ones((h, 1))), axis=-1)
    view = look_at_matrix(np.zeros(3), cam.look_at - cam.position, cam.up)
    return d_cam @ view[:3, :3]  # eye to world: the rotation's transpose, applied on the right


def sample_offset_px(scene: Scene, rel: np.ndarray) -> np.ndarray:
    """Screen distance (pixels) of camera-relative points from their pixel's centre, (H, W)."""
    cam = scene.camera
    w, h = cam.width, cam.height
    view = look_at_matrix(np.zeros(3), cam.look_at - cam.position, cam.up)
    proj = perspective_matrix(cam.fov_y, w / h, cam.near, cam.far)
    p = np.concatenate([np.asarray(rel, np.float64), np.ones(rel.shape[:-1] + (1,))], axis=-1) @ (proj @ view).T
    with np.errstate(invalid="ignore", divide="ignore"):
        x = (p[..., 0] / p[..., 3] + 1.0) * 0.5 * w
        y = (1.0 - p[..., 1] / p[..., 3]) * 0.5 * h
    jj, ii = np.mgrid[0:h, 0:w]
    return np.hypot(x - (ii + 0.5), y - (jj + 0.5))


def pixel_hits(scene: Scene, object_id: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Camera-relative float64 hit of each pixel-centre ray with the triangle (object, face) three drew there.

    SwiftShader interpolates attributes from vertices snapped to its
    sub-pixel grid, so three's own interpolated position sits up to about
    0.02 px off the pixel centre (1.2 mm on spot_cube at 256 x 256); the
    triangle three rasterized is exact, and its plane meets the pixel-centre
    ray where the reference's primary ray meets the same triangle.
    """
    origin = scene.camera.position
    out = np.full(object_id.shape + (3,), np.nan)
    rays = pixel_rays(scene)
    for o in scene.objects:
        sel = object_id == o.index
        if not sel.any():
            continue
        f = np.clip(face[sel], 0, len(o.mesh.faces) - 1)
        v = o.mesh.vertices[o.mesh.faces[f]] - origin  # (n, 3, 3) float64, rebased before anything else
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        d = rays[sel]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.einsum("ij,ij->i", v[:, 0], n) / np.einsum("ij,ij->i", d, n)
        out[sel] = d * t[:, None]
    return out


class ThreejsRenderer:
    """Renders ``scene`` with three.js in one browser session.

    Parameters
    ----------
    session : ThreejsSession, optional
        A running session to use; by default the process's shared one
        (:func:`~texval.rasterized.threejs.session.shared_session`, started on
        first use). :meth:`release` never closes a session: the shared one
        closes at exit (or with ``close_shared_session``).
    **session_kw
        ``chromium``, ``node_modules``: passed to ``shared_session``.
    """

    name = "threejs"

    def __init__(self, session: ThreejsSession | None = None, **session_kw):
        self._session = session
        self._session_kw = session_kw
        self._scene = None

    @property
    def session(self) -> ThreejsSession:
        if self._session is None or not self._session.alive:
            from texval.rasterized.threejs.session import shared_session

            self._session = shared_session(**self._session_kw)
            self._scene = None
        return self._session

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()
        return False

    def release(self) -> None:
        """Forget the session and the uploaded scene (the session itself stays open for the next renderer)."""
        self._session = None
        self._scene = None

    # -- scene ---------------------------------------------------------------------
    def _load(self, scene: Scene) -> None:
        s = self.session
        loaded = s.loaded_scene() if s.loaded_scene is not None else None
        if loaded is scene:
            return
        s.clear_blobs()
        origin = scene.camera.position
        cam = scene.camera
        tex_ids: dict[int, int] = {}
        textures = []

        def tex(t):
            if not isinstance(t, Texture):
                return None
            if id(t) not in tex_ids:
                k = len(tex_ids)
                tex_ids[id(t)] = k
                d = np.asarray(t.data, np.float32)
                hgt, wid, c = d.shape
                rgba = np.ones((hgt, wid, 4), np.float32)
                if c == 1:
                    rgba[..., :3] = d[..., :1]  # a data texture: its one channel in r, g (three's alphaMap reads g) and b
                else:
                    rgba[..., : min(c, 4)] = d[..., :4]
                s.put(f"tex{k}", np.ascontiguousarray(rgba[::-1]))
                textures.append({"id": k, "width": wid, "height": hgt})
            return tex_ids[id(t)]

        chunks, idx, objects = [], [], []
        voff = foff = 0
        for o in scene.objects:
            m = o.mesh
            mat = scene.material_of(o)
            n = len(m.vertices)
            uv = m.uvs if m.uvs is not None else np.zeros((n, 2))
            chunks += [rebase(m.vertices, origin).ravel(), m.normals.astype(np.float32).ravel(), uv.astype(np.float32).ravel()]
            idx.append(np.asarray(m.faces, np.uint32).ravel())
            alb = mat.albedo if mat.type in ("diffuse", "glossy") else np.zeros(3)
            if mat.type == "glossy" and not isinstance(alb, Texture) and not isinstance(mat.specular, Texture):
                alb = np.asarray(alb) * (1.0 - float(np.asarray(mat.specular).ravel()[0]))
            emit = mat.radiance if mat.type == "emissive" else np.zeros(3)
            objects.append({
                "index": o.index, "n_vertices": n, "n_faces": len(m.faces), "voff": voff, "foff": foff, "casts_shadows": bool(o.casts_shadows),
                "material": {
                    "type": mat.type,
                    "albedo": [1.0, 1.0, 1.0] if isinstance(alb, Texture) else np.asarray(alb, np.float64).ravel()[:3].tolist(),
                    "albedo_tex": tex(alb),
                    "emission": [1.0, 1.0, 1.0] if isinstance(emit, Texture) else np.asarray(emit, np.float64).ravel()[:3].tolist(),
                    "emission_tex": tex(emit),
                    "opacity": tex(mat.opacity),
                },
            })
            voff += 8 * n
            foff += 3 * len(m.faces)
        s.put("vertices", np.concatenate(chunks).astype(np.float32))
        s.put("indices", np.concatenate(idx).astype(np.uint32))
        view = look_at_matrix(np.zeros(3), cam.look_at - cam.position, cam.up)
        proj = perspective_matrix(cam.fov_y, cam.width / cam.height, cam.near, cam.far)
        s.call("loadScene", {
            "width": cam.width, "height": cam.height, "objects": objects, "textures": textures,
            "camera": {"view": view.ravel().tolist(), "proj": proj.ravel().tolist()},
        })
        s.clear_blobs()
        s.loaded_scene = weakref.ref(scene)

    def gbuffer(self, scene: Scene, alpha_threshold: float = 0.5):
        """The camera's G-buffer.

        Returns
        -------
        position_rel : ndarray (H, W, 3), float64
            Camera-relative hit of the pixel-centre ray with the triangle
            three rasterized there (NaN where nothing is seen).
        normal : ndarray (H, W, 3), float32
            Interpolated normal.
        object_id : ndarray (H, W), int32
        ms : float
            Time of the three passes in the page.
        interpolated : ndarray (H, W, 3), float32
            three's own interpolated camera-relative position (what its
            shadow lookup uses).
        """
        self._load(scene)
        w, h = scene.camera.width, scene.camera.height
        rep, arr = self.session.call("gbuffer", {"alpha_threshold": float(alpha_threshold)})
        pos = _rgba(arr["position"], w, h)
        nrm = _rgba(arr["normal"], w, h)
        tri = _rgba(arr["triangle"], w, h)
        object_id = np.rint(pos[..., 3]).astype(np.int32) - 1
        tri_obj = np.rint(tri[..., 1]).astype(np.int32) - 1
        face = np.rint(tri[..., 0]).astype(np.int64)
        if np.any(tri_obj != object_id):  # the two passes rasterize the same triangles: they must agree
            log.warning("three.js G-buffer: the triangle pass and the position pass disagree on %d pixels", int(np.count_nonzero(tri_obj != object_id)))
        exact = pixel_hits(scene, object_id, face)
        return exact, nrm[..., :3], object_id, float(rep["ms"]), pos[..., :3]

    # -- shadows ------------------------------------------------------------------
    def _light_spec(self, scene: Scene, light, cam: ShadowCamera, cast: bool = True) -> dict:
        spec = threejs_light(light, scene.camera.position)
        spec["cast_shadow"] = bool(cast and light.casts_shadows)
        if light.type == "directional":
            spec["position"] = cam.position.tolist()
            spec["target"] = cam.target.tolist()
        spec["shadow_camera"] = cam.spec()
        return spec

    def _settings(self, config: ThreejsShadowConfig) -> dict:
        return config.to_dict()

    def render(self, scene: Scene, config: ThreejsShadowConfig | None = None, *, lights=None) -> Frame:
        """One three.js frame of ``scene`` and three's shadow factor V for each light.

        Parameters
        ----------
        scene : Scene
        config : ThreejsShadowConfig, optional
            Default: :class:`ThreejsShadowConfig` ().
        lights : iterable of int, optional
            Light indices (default: every light that casts shadows).

        Returns
        -------
        Frame
            See the module docstring.
        """
        config = ThreejsShadowConfig() if config is None else config
        if not isinstance(config, ThreejsShadowConfig):
            raise OptionError("--backend", f"the threejs backend takes a ThreejsShadowConfig, got {type(config).__name__}")
        s = self.session  # started (once) before the frame's clock: start-up is reported apart
        t_frame = time.perf_counter()
        if lights is None:
            lights = [i for i, lt in enumerate(scene.lights) if lt.casts_shadows]
        lights = list(lights)
        max_tex = int(s.info.get("max_texture_size", 16384))
        if config.resolution > max_tex:
            raise OptionError("--resolution", f"{config.resolution} exceeds the browser's MAX_TEXTURE_SIZE {max_tex} (three would shrink the map silently)")
        origin = scene.camera.position
        w, h = scene.camera.width, scene.camera.height
        t0 = time.perf_counter()
        self._load(scene)
        timing = {"startup": float(s.startup_ms), "load": (time.perf_counter() - t0) * 1e3}
        rel64, nrm, object_id, gb_ms, interp = self.gbuffer(scene, config.alpha_threshold)
        timing["gbuffer"] = gb_ms
        valid = object_id >= 0
        interp_px = sample_offset_px(scene, interp)[valid]
        interp_px = interp_px[np.isfinite(interp_px)]
        settings = self._settings(config)
        frames, views, cams = [], {}, {}
        for i in lights:
            lt = scene.lights[i]
            if lt.type == "point" and config.shadow_type == "vsm":
                frames.append(LightFrame(index=i, type=lt.type, visibility=None, status="unsupported", reason=POINT_VSM_REASON))
                continue
            receivers = None
            if lt.type == "directional":
                facing = valid & (np.einsum("hwc,c->hw", nrm.astype(np.float64), -lt.direction) > 0)
                receivers = rel64[facing]
            cam = fit_shadow_camera(scene, lt, config.frustum, config.resolution, receivers)
            cams[i] = cam
            t0 = time.perf_counter()
            rep, arr = s.call("visibility", {"light": self._light_spec(scene, lt, cam), "settings": settings, "repeat": TIMED_REPEATS})
            sh = _rgba(arr["shadowed"], w, h)[..., 1].astype(np.float64)
            un = _rgba(arr["unshadowed"], w, h)[..., 1].astype(np.float64)
            lit = np.isfinite(un) & (un > 0)
            V = np.ones((h, w), np.float64)
            np.divide(sh, un, out=V, where=lit)
            V = np.clip(np.nan_to_num(V, nan=1.0), 0.0, 1.0)
            V[~valid] = np.nan
            tm = rep["timing"]
            pass_ms = max(float(tm["full_ms"]) - float(tm["lit_ms"]), 0.0)
            timing[f"visibility_{i}"] = (time.perf_counter() - t0) * 1e3
            timing[f"depth_pass_{i}"] = pass_ms
            timing[f"compile_{i}"] = float(tm["first_ms"])
            with np.errstate(invalid="ignore"):
                depth = cam.contract_depth(rel64)
                texel = cam.texel_world(rel64, config.resolution)
                bias_m = threejs_bias_metres(config.bias, lt.type, cam.near, cam.far, cam.view_depth(rel64), radial_scale=cam.radial_scale(rel64))
            views[i] = {**cam.echo(), "shadow_map": rep["info"]["shadow_map"], "three_camera": rep["info"]["camera"]}
            frames.append(LightFrame(
                index=i, type=lt.type, visibility=V.astype(np.float32), depth=depth.astype(np.float32),
                texel_world=texel.astype(np.float32), pass_ms=pass_ms,
                extra={"unshadowed": un.astype(np.float32), "bias_m": bias_m.astype(np.float32),
                       "shadow_matrix": np.asarray(rep["info"]["shadow_matrix"], np.float64).reshape(4, 4).T},
            ))
        # the ordinary frame, every requested light together (what a three.js app renders)
        specs = [self._light_spec(scene, scene.lights[i], cams[i]) for i in lights if i in cams]
        rep, arr = s.call("shaded", {"lights": specs, "settings": settings, "repeat": TIMED_REPEATS})
        shaded = _rgba(arr["shaded"], w, h)[..., :3].copy()
        shaded[~valid] = 0.0
        timing["technique"] = float(rep["timing"]["technique_ms"])
        timing["compile_frame"] = float(rep["timing"]["first_ms"])
        timing["frame"] = (time.perf_counter() - t_frame) * 1e3
        position = rel64 + origin
        info = s.info
        return Frame(
            backend="threejs",
            position=position,
            normal=nrm,
            object_id=object_id,
            shaded=shaded.astype(np.float32),
            lights=tuple(frames),
            timing_ms=timing,
            meta={
                "settings": settings,
                "versions": {"three": info.get("revision"), "chromium": info.get("browser"), "playwright": info.get("playwright")},
                "light_views": views,
                "gl_renderer": info.get("gl_renderer", ""),
                "bias_convention": BIAS_CONVENTION,
                "interpolated_position": np.where(valid[..., None], interp.astype(np.float64) + origin, np.nan),
                "interpolated_offset_px": {"max": float(interp_px.max()) if interp_px.size else None,
                                           "median": float(np.median(interp_px)) if interp_px.size else None},
                "console": list(s.console),
                "shaded": "three.js's own image: MeshLambertMaterial with the albedo, three's shadows, linear float",
            },
        )

    # -- reflections ---------------------------------------------------------------
    def render_reflection(self, scene: Scene, config, mirror: int):
        """three's cube-map reflection of mirror object ``mirror`` (``method="cube"`` only).

        A ``CubeCamera`` (near / far as moderngl's capture: far 1.01 times the
        largest distance from the capture point to the scene's bounding-box
        corners, near 1e-3 of it) at the capture point (``config.probe`` or
        the centre of the mirror's bounds) renders the emissive environment,
        mirrors hidden, into a ``FloatType`` ``WebGLCubeRenderTarget`` of
        ``config.cube_resolution`` (linear filtering, no mipmaps). The mirror
        is a ``MeshLambertMaterial`` with that ``envMap``, ``combine:
        MixOperation`` and ``reflectivity`` 1, so its colour is exactly the
        envMap sample along three's per-pixel ``reflect(cameraToFrag,
        worldNormal)`` (``envmap_fragment``; a ``MeshBasicMaterial`` would
        interpolate the reflected vector per vertex instead). Non-mirror
        surfaces show their emission on their front side and are black
        otherwise, as in texval's moderngl reflections.

        Returns
        -------
        texval.rasterized.reflections.ReflectionFrame
            ``lookup_dir`` and ``reflected`` are r = 2 (v . n) n - v from the
            G-buffer position and interpolated normal (what three computes
            per pixel); ``timing_ms``: ``capture``, ``main_pass``, ``frame``,
            ``startup``.

        Raises
        ------
        OptionError
            ``box`` and ``sphere`` (see :data:`REFLECTION_UNSUPPORTED`).
        """
        from texval.rasterized.reflections import ReflectionFrame, default_capture

        if config.method != "cube":
            raise OptionError("--reflection", f"{config.method} is unsupported by the threejs backend: {REFLECTION_UNSUPPORTED[config.method]}")
        mirrors = scene.mirror_objects()
        if mirror not in mirrors:
            raise OptionError("mirror", f"object {mirror} is not a mirror object; mirrors: {mirrors}")
        t_frame = time.perf_counter()
        self._load(scene)
        cam = scene.camera
        origin = cam.position
        w, h = cam.width, cam.height
        capture = np.asarray(config.probe, np.float64) if config.probe is not None else default_capture(scene, mirror)
        c_rel, near, far = _cube_range(scene, capture)
        rel, nrm, object_id, _, _ = self.gbuffer(scene)
        rep, arr = self.session.call("reflect", {
            "capture": c_rel.tolist(), "near": near, "far": far, "resolution": int(config.cube_resolution),
            "mirror": int(mirror), "mirrors": [int(k) for k in mirrors],
        })
        img = _rgba(arr["image"], w, h)[..., :3].copy()
        mask = object_id == mirror
        p = rel.astype(np.float64)
        v = -p / np.linalg.norm(p, axis=-1, keepdims=True)
        n = nrm.astype(np.float64)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        r = 2.0 * np.sum(v * n, axis=-1, keepdims=True) * n - v
        r = np.where(mask[..., None], r, np.nan).astype(np.float32)
        timing = {"capture": float(rep["timing"]["capture_ms"]), "main_pass": float(rep["timing"]["main_pass_ms"]),
                  "startup": float(self.session.startup_ms), "frame": (time.perf_counter() - t_frame) * 1e3}
        return ReflectionFrame(
            image=img, mirror_mask=mask, lookup_dir=r, reflected=r.copy(), object_id=object_id, capture=capture, proxy_box=None,
            timing_ms=timing,
            meta={"settings": config.to_dict(), "mirror": int(mirror), "backend": "threejs", "cube_near": near, "cube_far": far,
                  "versions": {"three": self.session.info.get("revision")}, "gl_renderer": self.session.info.get("gl_renderer", "")},
        )

    # -- image-based lighting -----------------------------------------------------------
    def render_ibl(self, scene: Scene, config, receiver: int, roughness: float) -> dict:
        """three's image-based lighting of object ``receiver``: ``PMREMGenerator`` over a ``CubeCamera`` capture.

        The capture is :meth:`render_reflection`'s (``config.probe`` or the
        centre of the receiver's bounds, ``config.cube_resolution``, the
        emissive environment with the receiver hidden); ``PMREMGenerator.
        fromCubemap`` prefilters it, and the receiver is drawn with a
        ``MeshStandardMaterial`` of linear white, metalness 1 (F0 = F90 = 1,
        Schlick's Fresnel 1) and ``roughness`` (three's perceptual roughness:
        the square root of format 1's GGX alpha), without lights or tone
        mapping; the other objects show their emission. ``method="cube"`` only.

        Returns
        -------
        dict
            ``image`` (H, W, 3) float32 linear, ``object_id`` (H, W),
            ``capture`` (world point), ``roughness`` (as the page got it) and ``timing_ms`` (``capture``,
            ``prefilter``, ``main_pass``, ``frame``).
        """
        from texval.rasterized.reflections import default_capture

        if config.method != "cube":
            raise OptionError("--reflection", f"{config.method} is unsupported by the threejs backend: {REFLECTION_UNSUPPORTED[config.method]}")
        t_frame = time.perf_counter()
        self._load(scene)
        w, h = scene.camera.width, scene.camera.height
        capture = np.asarray(config.probe, np.float64) if config.probe is not None else default_capture(scene, receiver)
        c_rel, near, far = _cube_range(scene, capture)
        _, _, object_id, _, _ = self.gbuffer(scene)
        rep, arr = self.session.call("ibl", {"capture": c_rel.tolist(), "near": near, "far": far, "resolution": int(config.cube_resolution),
                                             "receiver": int(receiver), "roughness": float(roughness)})
        t = rep["timing"]
        return {"image": _rgba(arr["image"], w, h)[..., :3].copy(), "object_id": object_id, "capture": capture,
                "roughness": float(roughness),
                "timing_ms": {"capture": float(t["capture_ms"]), "prefilter": float(t["prefilter_ms"]),
                              "main_pass": float(t["main_pass_ms"]), "frame": (time.perf_counter() - t_frame) * 1e3}}
