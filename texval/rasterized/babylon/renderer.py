"""Babylon.js (9, the UMD ``babylonjs`` build) as a backend: its own ShadowGenerator, in headless Chromium.

Babylon is used as an application would use it; none of its code is
patched. The browser side is ``page/texval_babylon.js``; the session is
:mod:`texval.rasterized.babylon.session` (three.js's server and Chromium).

Handedness (reconciled here, in one place)
    Babylon is left-handed by default. The page sets
    ``scene.useRightHandedSystem = true``, so world coordinates are texval's
    right-handed ones unchanged (no axis is mirrored, no winding flipped);
    the camera is a ``TargetCamera`` at the origin (the scene is rebased on
    the camera) with texval's ``up`` and target, and its projection is
    frozen to texval's :func:`~texval.conventions.perspective_matrix`
    (``freezeProjectionMatrix``; Babylon's row-vector matrices are the
    transposes of texval's). Read-backs are GL order (row 0 at the bottom)
    and are turned over with :func:`~texval.conventions.flip_gl_rows`.
    Babylon builds its light views with ``LookAtLH`` and ``Vector3.Up()``
    even in a right-handed scene: that mirrors the shadow map, never the
    image, and is why the fitted directional window is re-expressed in that
    basis (:func:`babylon_light_basis`). ``test_babylon.py`` checks it on a
    scene that is not mirror-symmetric (an L of boxes, lit from one side).

Scene and G-buffer
    The model's triangles, rebased on the camera in float64 then cast
    (:func:`texval.conventions.rebase`), one ``Mesh`` per object, unindexed
    (three corners per face) with the shading normals, uvs and the face
    index as a vertex attribute. Three passes of a ``ShaderMaterial`` (the
    camera-relative position and object id, the normal, the face index)
    into a float ``RenderTargetTexture``; ``Frame.position`` is the float64
    hit of each pixel-centre ray with the triangle Babylon drew there (as the
    three.js backend does; Babylon's interpolated position is kept in
    ``meta["interpolated_position"]``).

Shadow factor V
    Each light alone, every object a white ``StandardMaterial``
    (``specularColor`` black, no ambient, image processing off, double-sided),
    rendered with ``receiveShadows`` on and off: ``V = shadowed /
    unshadowed``. In Babylon's ``lightFragment`` the light's diffuse term is
    multiplied by the shadow factor and nothing else differs between the two
    renders, so the ratio is V. Where the unshadowed render is 0 V is 1; NaN
    where nothing is seen. Objects draw both faces in the camera and depth
    passes (``backFaceCulling`` false).

Lights and frusta
    ``SpotLight`` (angle = 2 cutoff, exponent 0: its shadow camera's fov is
    the cone, as texval's fit), ``PointLight`` (a cube map of radial
    distance), ``DirectionalLight``. ``fitted``: ``shadowMinZ`` /
    ``shadowMaxZ`` from :func:`texval.rasterized.threejs.fit.fit_shadow_camera`
    and, for a directional light, its window's bounding box in Babylon's
    light basis with ``autoUpdateExtends`` off and ``shadowOrthoScale`` 0;
    ``default``: Babylon's own, as an untuned app gets them: the depth range
    of Babylon's default camera (minZ 1, maxZ 10000, which lights inherit),
    the directional light at ``-direction`` in world space with its
    auto-extended box (read back for the texel size).

Bias
    ``extra["bias_m"]``: :func:`texval.rasterized.babylon.config.bias_metres`.
"""

from __future__ import annotations

import dataclasses
import logging
import time
import weakref

import numpy as np

from texval.conventions import flip_gl_rows, look_at_matrix, perspective_matrix, rebase
from texval.errors import OptionError
from texval.rasterized.babylon.config import (
    BOX_PROBE_REASON,
    CASCADE_FILTERS,
    LIT_CAPTURE_REASON,
    REFLECTION_METHODS,
    REFLECTION_UNSUPPORTED,
    BabylonShadowConfig,
    bias_metres,
)
from texval.rasterized.threejs.fit import fit_shadow_camera
from texval.rasterized.threejs.renderer import pixel_hits, sample_offset_px
from texval.results import Frame, LightFrame
from texval.scenes.model import Scene, Texture

log = logging.getLogger(__name__)

TIMED_REPEATS = 3
#: Babylon's Camera defaults (minZ 1, maxZ 10000): the depth range an untuned app's lights inherit
#: (``getDepthMinZ`` / ``getDepthMaxZ`` fall back to the active camera's). texval's own camera has the scene's tight
#: near / far, so the ``default`` frustum sets these on the light explicitly.
BABYLON_CAMERA_MINZ = 1.0
BABYLON_CAMERA_MAXZ = 10000.0
BIAS_CONVENTION = ("Babylon's ShadowGenerator.bias is added to the caster's normalised depth (w - near) / (far - near) "
                   "(point: (|d| + near) / (near + far)); in metres see texval.rasterized.babylon.config.bias_metres")


#: Floats per triangle corner in the vertices blob: position 3, shading normal 3, uv 2, face index 1, face normal 3.
CORNER_FLOATS = 12


def face_normals(vertices, faces) -> np.ndarray:
    """Unit normals of the faces' winding, (F, 3) float32: the emissive front side (computed in float64)."""
    v = np.asarray(vertices, np.float64)[faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0).astype(np.float32)


def texture_rgba(t: Texture) -> np.ndarray:
    """A texture as float32 RGBA rows from v = 0 up (what ``RawTexture`` with ``invertY`` false samples at (u, v))."""
    d = np.asarray(t.data, np.float32)
    h, w, c = d.shape
    rgba = np.ones((h, w, 4), np.float32)
    if c == 1:
        rgba[..., :3] = d[..., :1]
    else:
        rgba[..., : min(c, 4)] = d[..., :4]
    return np.ascontiguousarray(rgba[::-1])


def _rgba(arr, w, h):
    return flip_gl_rows(np.asarray(arr, np.float32).reshape(h, w, 4))


def babylon_light_basis(direction) -> tuple[np.ndarray, np.ndarray]:
    """The x and y axes of Babylon's light view, ``LookAtLH(eye, eye + d, Vector3.Up())``: x = Y x d, y = d x x."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    if abs(abs(d[1]) - 1.0) < 1e-12:  # Babylon nudges z by 1e-13 when d is vertical
        d = d + np.array([0.0, 0.0, 1e-13])
    x = np.cross([0.0, 1.0, 0.0], d)
    x /= np.linalg.norm(x)
    return x, np.cross(d, x)


def _directional_window(cam):
    """The fitted window (texval's light basis) as its bounding box in Babylon's basis (same eye and axis)."""
    view = look_at_matrix(np.zeros(3), cam.axis, cam.up)
    xt, yt = view[0, :3], view[1, :3]
    xb, yb = babylon_light_basis(cam.axis)
    corners = [u * xt + v * yt for u in (cam.left, cam.right) for v in (cam.bottom, cam.top)]
    ub = [float(c @ xb) for c in corners]
    vb = [float(c @ yb) for c in corners]
    return dataclasses.replace(cam, left=min(ub), right=max(ub), bottom=min(vb), top=max(vb))


#: Light types whose Babylon.js PCSS (contact hardening) shadows are not graded, with the reason: reported
#: ``unsupported`` rather than measured as a leak. Babylon's ``computeShadowWithPCSS`` works in the shadow map's
#: normalised depth (z - minZ) / (maxZ - minZ): its filter radius grows with the receiver-blocker gap in those units
#: (``penumbraRatio = depthMetric - avgBlockerDepth + AAOffset``, not divided by the blocker's distance) and it then
#: lightens the shadow by that same gap (``shadow = mix(shadow, 1., depthMetric - avgBlockerDepth)``). Both assume the
#: depth range of Babylon's default camera (1 to 10000): with texval's tight fitted spot frustum (spot_cube: 2.9 to
#: 10 m) the gap is 0.3-0.5, the shadows fade toward 1 (mean V 0.9998, measured) and nothing is fully shadowed, while
#: with ``--babylon-frustum default`` the same light gives mean V 0.974 against PCF's 0.976. So spot PCSS is graded
#: with Babylon's default frustum and refused with the fitted one.
PCSS_UNMEASURED = {
    "spot": "Babylon.js's PCSS (contact hardening) on a spot light assumes Babylon's default depth range (1 to 10000): it "
            "widens its filter and fades the shadow by the receiver-blocker gap in normalised depth, which texval's fitted "
            "frustum makes 0.3-0.5, so nothing is fully shadowed; use --babylon-frustum default (graded) or --babylon-filter pcf",
    "point": "Babylon.js has no PCSS (contact hardening) for point lights' cube shadows",
}


class BabylonRenderer:
    """Renders ``scene`` with Babylon.js in one browser session (``render`` -> Frame; see the module docstring)."""

    name = "babylon"

    def __init__(self, session=None, **session_kw):
        self._session = session
        self._session_kw = session_kw

    @property
    def session(self):
        if self._session is None or not self._session.alive:
            from texval.rasterized.babylon.session import shared_session

            self._session = shared_session(**self._session_kw)
        return self._session

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()
        return False

    def release(self) -> None:
        self._session = None

    def _load(self, scene: Scene) -> None:
        s = self.session
        loaded = s.loaded_scene() if s.loaded_scene is not None else None
        if loaded is scene:
            return
        s.clear_blobs()
        cam = scene.camera
        origin = cam.position
        chunks, objects, textures = [], [], []
        tex_ids: dict[int, int] = {}

        def tex(t):
            if not isinstance(t, Texture):
                return None
            if id(t) not in tex_ids:
                tex_ids[id(t)] = k = len(tex_ids)
                s.put(f"tex{k}", texture_rgba(t))
                textures.append({"id": k, "width": int(t.data.shape[1]), "height": int(t.data.shape[0])})
            return tex_ids[id(t)]

        voff = 0
        for o in scene.objects:
            m = o.mesh
            mat = scene.material_of(o)
            f = np.asarray(m.faces, np.int64)
            n = 3 * len(f)
            uv = m.uvs if m.uvs is not None else np.zeros((len(m.vertices), 2))
            corner = f.ravel()
            v = rebase(m.vertices, origin)
            block = np.empty((n, CORNER_FLOATS), np.float32)
            block[:, 0:3] = v[corner]
            block[:, 3:6] = np.asarray(m.normals, np.float32)[corner]
            block[:, 6:8] = np.asarray(uv, np.float32)[corner]
            block[:, 8] = np.repeat(np.arange(len(f)), 3)
            block[:, 9:12] = np.repeat(face_normals(m.vertices, f), 3, axis=0)
            chunks.append(block.ravel())
            alb = mat.albedo if mat.type in ("diffuse", "glossy") else np.zeros(3)
            alb = np.asarray(alb, np.float64).ravel()[:3].tolist() if isinstance(alb, (np.ndarray, list, tuple)) else [1.0, 1.0, 1.0]
            emit = mat.radiance if mat.type == "emissive" else np.zeros(3)
            objects.append({"index": o.index, "n_faces": len(f), "voff": voff, "casts_shadows": bool(o.casts_shadows),
                            "material": {"albedo": alb, "emission_tex": tex(emit), "emission": [1.0, 1.0, 1.0] if isinstance(emit, Texture)
                                         else np.asarray(emit, np.float64).ravel()[:3].tolist()}})
            voff += CORNER_FLOATS * n
        s.put("vertices", np.concatenate(chunks).astype(np.float32))
        proj = perspective_matrix(cam.fov_y, cam.width / cam.height, cam.near, cam.far)
        s.call("loadScene", {"width": cam.width, "height": cam.height, "objects": objects, "textures": textures,
                             "corner_floats": CORNER_FLOATS, "camera": {
            "up": np.asarray(cam.up, np.float64).tolist(), "target": (cam.look_at - cam.position).tolist(),
            "near": float(cam.near), "far": float(cam.far), "proj": proj.ravel().tolist()}})
        s.clear_blobs()
        s.loaded_scene = weakref.ref(scene)

    def gbuffer(self, scene: Scene):
        """(position_rel float64 exact pixel-centre hits, normal, object_id, ms, Babylon's interpolated position_rel)."""
        self._load(scene)
        w, h = scene.camera.width, scene.camera.height
        rep, arr = self.session.call("gbuffer", {})
        pos = _rgba(arr["position"], w, h)
        nrm = _rgba(arr["normal"], w, h)
        tri = _rgba(arr["triangle"], w, h)
        object_id = np.rint(pos[..., 3]).astype(np.int32) - 1
        face = np.rint(tri[..., 0]).astype(np.int64)
        if np.any((np.rint(tri[..., 1]).astype(np.int32) - 1) != object_id):
            log.warning("babylon G-buffer: the triangle and position passes disagree")
        return pixel_hits(scene, object_id, face), nrm[..., :3], object_id, float(rep["ms"]), pos[..., :3]

    def _camera(self, scene, lt, config, receivers):
        cam = fit_shadow_camera(scene, lt, "fitted", config.resolution, receivers)
        if lt.type == "directional" and config.frustum == "fitted":
            cam = _directional_window(cam)
        if config.frustum == "default":
            c = scene.camera
            cam = dataclasses.replace(cam, frustum="default", near=BABYLON_CAMERA_MINZ, far=BABYLON_CAMERA_MAXZ)
            if lt.type == "directional":  # Babylon's DirectionalLight sits at -direction in world space (rebased here)
                d = np.asarray(lt.direction, np.float64)
                cam = dataclasses.replace(cam, position=-d / np.linalg.norm(d) - c.position, target=-d / np.linalg.norm(d) - c.position + d)
        return cam

    def _light_spec(self, scene, lt, cam, config, cast=True) -> dict:
        origin = scene.camera.position
        rgb = np.asarray(lt.irradiance if lt.type == "directional" else lt.intensity, np.float64)
        peak = float(rgb.max())
        spec = {"type": lt.type, "color": (rgb / peak).tolist() if peak > 0 else [1.0, 1.0, 1.0], "intensity": max(peak, 0.0),
                "cast_shadow": bool(cast and lt.casts_shadows), "near": None, "far": None, "ortho": None}
        fitted = config.frustum == "fitted"
        spec["near"], spec["far"] = float(cam.near), float(cam.far)
        if lt.type == "spot":
            spec.update(position=(lt.position - origin).tolist(), direction=np.asarray(lt.axis, np.float64).tolist(),
                        angle=float(2.0 * np.radians(lt.cutoff)))
        elif lt.type == "point":
            spec["position"] = (lt.position - origin).tolist()
        else:
            spec.update(direction=np.asarray(lt.direction, np.float64).tolist(), position=cam.position.tolist())
            if fitted:
                spec["ortho"] = {"left": cam.left, "right": cam.right, "bottom": cam.bottom, "top": cam.top}
        return spec

    def render(self, scene: Scene, config: BabylonShadowConfig | None = None, *, lights=None) -> Frame:
        """One Babylon frame of ``scene`` and Babylon's shadow factor V for each light (see the module docstring)."""
        config = BabylonShadowConfig() if config is None else config
        if not isinstance(config, BabylonShadowConfig):
            raise OptionError("--backend", f"the babylon backend takes a BabylonShadowConfig, got {type(config).__name__}")
        s = self.session
        t_frame = time.perf_counter()
        lights = [i for i, lt in enumerate(scene.lights) if lt.casts_shadows] if lights is None else list(lights)
        if config.resolution > int(s.info.get("max_texture_size", 16384)):
            raise OptionError("--resolution", f"{config.resolution} exceeds the browser's MAX_TEXTURE_SIZE {s.info.get('max_texture_size')}")
        origin = scene.camera.position
        w, h = scene.camera.width, scene.camera.height
        t0 = time.perf_counter()
        self._load(scene)
        timing = {"startup": float(s.startup_ms), "load": (time.perf_counter() - t0) * 1e3}
        rel64, nrm, object_id, gb_ms, interp = self.gbuffer(scene)
        timing["gbuffer"] = gb_ms
        valid = object_id >= 0
        settings = config.to_dict()
        frames, views, specs = [], {}, []
        cutouts = [o.index for o in scene.objects if isinstance(scene.material_of(o).opacity, Texture)]
        for i in lights:
            lt = scene.lights[i]
            if cutouts:  # solid casters would be measured as Babylon's cut-out shadows: refuse rather than mislead
                frames.append(LightFrame(index=i, type=lt.type, visibility=None, status="unsupported", reason=(
                    f"objects {cutouts} have opacity maps: Babylon's alpha-tested shadows (opacityTexture) are not wired for babylon")))
                continue
            if lt.type not in ("spot", "point", "directional"):
                frames.append(LightFrame(index=i, type=lt.type, visibility=None, status="unsupported",
                                         reason="Babylon.js's ShadowGenerator has no area-light shadows"))
                continue
            why = cascade_unsupported(lt.type, config)
            if why is not None:
                frames.append(LightFrame(index=i, type=lt.type, visibility=None, status="unsupported", reason=why))
                continue
            if config.filter == "pcss" and lt.type in PCSS_UNMEASURED and not (lt.type == "spot" and config.frustum == "default"):
                frames.append(LightFrame(index=i, type=lt.type, visibility=None, status="unsupported",
                                         reason=PCSS_UNMEASURED[lt.type]))
                continue
            receivers = None
            if lt.type == "directional":
                facing = valid & (np.einsum("hwc,c->hw", nrm.astype(np.float64), -lt.direction) > 0)
                receivers = rel64[facing]
            cam = self._camera(scene, lt, config, receivers)
            spec = self._light_spec(scene, lt, cam, config)
            specs.append(spec)
            t0 = time.perf_counter()
            rep, arr = s.call("visibility", {"light": spec, "settings": settings, "repeat": TIMED_REPEATS})
            info = rep["info"]
            if lt.type == "directional" and config.frustum == "default" and info.get("ortho"):
                l_, r_, b_, t_ = info["ortho"]
                cam = dataclasses.replace(cam, left=l_, right=r_, bottom=b_, top=t_)
            if info.get("depth_values") and lt.type != "directional":
                cam = dataclasses.replace(cam, near=float(info["depth_values"][0]), far=float(info["depth_values"][1]))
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
            bias_m = bias_metres(config.bias, lt.type, cam.near, cam.far, (h, w))
            views[i] = {**cam.echo(), "shadow_map": info.get("shadow_map"), "depth_values": info.get("depth_values")}
            if info.get("cascades"):
                texel, bias_m, index = cascade_texels(scene, rel64, info["cascades"], config)
                views[i]["cascades"] = [{"view_z": c["view_z"]} for c in info["cascades"]]
                views[i]["cascade_pixels"] = [int(np.count_nonzero(index == k)) for k in range(len(info["cascades"]))]
            frames.append(LightFrame(
                index=i, type=lt.type, visibility=V.astype(np.float32), depth=depth.astype(np.float32),
                texel_world=texel.astype(np.float32), pass_ms=pass_ms,
                extra={"unshadowed": un.astype(np.float32), "bias_m": bias_m.astype(np.float32)},
            ))
        rep, arr = s.call("shaded", {"lights": specs, "settings": settings, "repeat": TIMED_REPEATS})
        shaded = _rgba(arr["shaded"], w, h)[..., :3].copy()
        shaded[~valid] = 0.0
        timing["technique"] = float(rep["timing"]["technique_ms"])
        timing["compile_frame"] = float(rep["timing"]["first_ms"])
        timing["frame"] = (time.perf_counter() - t_frame) * 1e3
        off = sample_offset_px(scene, interp)[valid]
        off = off[np.isfinite(off)]
        info = s.info
        return Frame(
            backend="babylon", position=rel64 + origin, normal=nrm, object_id=object_id, shaded=shaded.astype(np.float32),
            lights=tuple(frames), timing_ms=timing,
            meta={
                "settings": settings,
                "versions": {"babylon": info.get("version"), "chromium": info.get("browser"), "playwright": info.get("playwright")},
                "light_views": views, "gl_renderer": info.get("gl_renderer", ""), "bias_convention": BIAS_CONVENTION,
                "interpolated_position": np.where(valid[..., None], interp.astype(np.float64) + origin, np.nan),
                "interpolated_offset_px": {"max": float(off.max()) if off.size else None, "median": float(np.median(off)) if off.size else None},
                "console": list(s.console),
                "shaded": "Babylon's own image: StandardMaterial with the albedo (no distance falloff: Babylon's standard "
                          "lights have none), Babylon's shadows, linear float",
            },
        )

    # -- reflections ---------------------------------------------------------------
    def reflection_unsupported(self, scene: Scene, config) -> str | None:
        """Why Babylon's reflection of ``scene`` with ``config`` is not graded, or None (see :meth:`render_reflection`)."""
        if config.method not in REFLECTION_METHODS:
            return REFLECTION_UNSUPPORTED.get(config.method, f"{config.method} reflections are not implemented for babylon")
        if scene.lights:
            return LIT_CAPTURE_REASON
        if config.method == "box" and config.probe is not None:
            from texval.rasterized.reflections import proxy_box

            centre = proxy_box(scene, config).mean(axis=0)
            if not np.allclose(np.asarray(config.probe, np.float64), centre, rtol=0.0, atol=1e-9 * (1.0 + np.abs(centre).max())):
                return BOX_PROBE_REASON.format(centre=", ".join(f"{x:g}" for x in centre))
        return None

    def render_reflection(self, scene: Scene, config, mirror: int, *, babylon_invert_z: bool = False):
        """Babylon's reflection of mirror object ``mirror``: ``method`` cube or box (Babylon's local cube map).

        A ``ReflectionProbe(name, size, scene, generateMipMaps=false,
        useFloat=true, linearSpace=true)``: Babylon's defaults are an 8-bit,
        gamma-space cube with mipmaps, so float and linear space are set
        explicitly (Babylon's ``useFloat`` takes half float, RGBA16F, where
        the GPU renders it, as SwiftShader does: ``meta["cube_texture_type"]``
        echoes Babylon's texture type, 2 half float, 1 float), and no mipmaps,
        as texval's and three's captures (bilinear, no mip blur). The probe
        renders the emissive surroundings (mirrors left out) with Babylon's
        own face views at the capture point; its near / far are the active
        camera's minZ / maxZ (Babylon's rule), set for the capture to
        moderngl's (far 1.01 times the largest distance from the capture
        point to the scene's bounding-box corners, near 1e-3 of it). The
        mirror is a ``StandardMaterial`` with ``reflectionTexture`` the
        probe's cube, lighting off and every other term black, so its colour
        is Babylon's per-pixel lookup along ``reflect(view, normal)``; it
        is drawn double-sided (with back-face culling, Babylon's right-handed
        scene culled the front of texval's counter-clockwise faces: the
        sphere's far inside was drawn), and the scene's image-processing
        configuration is enabled with ``applyByPostProcess`` for the pass
        (no post process is attached): StandardMaterial shades in gamma
        space, turns a linear reflection texture to gamma and back to linear
        only with that flag, so the output is linear radiance.

        Two settings of Babylon's are corrected, both measured on
        ``reflect_room`` against texval's moderngl cube map of the same
        capture (MAE over the mirror, 128 x 128 view, 64-texel faces): the
        gamma round trip above (0.31 without it), and ``invertZ``. Babylon's
        probe sets ``cubeTexture.invertZ = scene.useRightHandedSystem``, and
        StandardMaterial then omits its z flip (``REFLECTIONMAP_OPPOSITEZ =
        rightHanded ? !invertZ : invertZ``), so in a right-handed scene its
        reflections come out mirrored in z (MAE 0.20 against 0.003 with
        ``invertZ`` false, which texval sets; ``babylon_invert_z=True``
        renders Babylon's own, for the test that shows it).

        ``box``: the cube texture's ``boundingBoxSize`` / ``boundingBoxPosition``
        (Babylon's local mode, ``parallaxCorrectNormal``): p + t r is
        intersected with the box, and the cube is looked up with the
        direction from ``boundingBoxPosition`` to that point. Babylon
        documents ``boundingBoxPosition`` as where the probe rendered, so the
        capture point is the proxy box's centre (``--proxy-box``, default the
        scene bounds); a ``--probe`` elsewhere is unsupported
        (:meth:`reflection_unsupported`). A scene with lights is unsupported
        too: this capture draws emission only.

        Returns
        -------
        texval.rasterized.reflections.ReflectionFrame
            ``reflected``: r = 2 (v . n) n - v from the G-buffer position and
            interpolated normal (what Babylon computes per pixel);
            ``lookup_dir``: r (cube) or the box-projected direction, float64
            here; ``timing_ms``: ``capture``, ``main_pass``, ``frame``,
            ``startup``.

        Raises
        ------
        OptionError
            A method or scene :meth:`reflection_unsupported` refuses, or an
            object that is not a mirror.
        """
        from texval.rasterized.reflections import ReflectionFrame, default_capture, proxy_box

        why = self.reflection_unsupported(scene, config)
        if why is not None:
            raise OptionError("--reflection", f"{config.method} is unsupported by the babylon backend here: {why}")
        mirrors = scene.mirror_objects()
        if mirror not in mirrors:
            raise OptionError("mirror", f"object {mirror} is not a mirror object; mirrors: {mirrors}")
        t_frame = time.perf_counter()
        self._load(scene)
        cam = scene.camera
        origin = cam.position
        w, h = cam.width, cam.height
        box = proxy_box(scene, config) if config.method == "box" else None
        if box is not None:
            capture = box.mean(axis=0)
        else:
            capture = np.asarray(config.probe, np.float64) if config.probe is not None else default_capture(scene, mirror)
        c_rel = capture - origin
        near, far = capture_range(scene, capture)
        rel, nrm, object_id, _, _ = self.gbuffer(scene)
        rep, arr = self.session.call("reflect", {
            "capture": c_rel.tolist(), "near": near, "far": far, "resolution": int(config.cube_resolution),
            "mirror": int(mirror), "mirrors": [int(k) for k in mirrors],
            "box": None if box is None else {"size": (box[1] - box[0]).tolist(), "position": c_rel.tolist()},
            "invert_z": bool(babylon_invert_z),
        })
        img = _rgba(arr["image"], w, h)[..., :3].copy()
        mask = object_id == mirror
        p = rel.astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):  # background pixels: no position, no normal
            v = -p / np.linalg.norm(p, axis=-1, keepdims=True)
            n = nrm.astype(np.float64)
            n /= np.linalg.norm(n, axis=-1, keepdims=True)
            r = 2.0 * np.sum(v * n, axis=-1, keepdims=True) * n - v
        r = np.where(mask[..., None], r, np.nan)
        lookup = r if box is None else box_lookup(p, r, box - origin, c_rel)
        timing = {"capture": float(rep["timing"]["capture_ms"]), "main_pass": float(rep["timing"]["main_pass_ms"]),
                  "startup": float(self.session.startup_ms), "frame": (time.perf_counter() - t_frame) * 1e3}
        info = rep["info"]
        return ReflectionFrame(
            image=img, mirror_mask=mask, lookup_dir=lookup.astype(np.float32), reflected=r.astype(np.float32), object_id=object_id,
            capture=capture, proxy_box=box, timing_ms=timing,
            meta={"settings": {**config.to_dict(), "lighting": {"lights": [], "shadow_map": None}}, "mirror": int(mirror),
                  "backend": "babylon", "cube_near": near, "cube_far": far,
                  "cube_texture_type": info.get("texture_type"), "cube_gamma_space": info.get("gamma_space"),
                  "cube_invert_z": info.get("invert_z"), "reflectionmap_opposite_z": info.get("opposite_z"),
                  "versions": {"babylon": self.session.info.get("version")}, "gl_renderer": self.session.info.get("gl_renderer", "")},
        )


    # -- image-based lighting -----------------------------------------------------------
    def render_ibl(self, scene: Scene, config, receiver: int, roughness: float, samples: int) -> dict:
        """Babylon's image-based lighting of object ``receiver``: ``HDRFiltering`` over a ``ReflectionProbe`` capture.

        The capture is :meth:`render_reflection`'s (a float, linear-space
        probe without mipmaps at ``config.probe`` or the centre of the
        receiver's bounds (``box``: the proxy box's centre), ``config.cube_resolution``, the emissive
        surroundings with the receiver left out, near / far as moderngl's,
        ``invertZ`` false). ``HDRFiltering(engine, {quality: samples})``
        ``.prefilter`` turns it into Babylon's prefiltered mip chain: mip l of
        the ``log2(size) + 1`` mips holds GGX importance sampling (n = v,
        Hammersley points, weights N.L) at alphaG = 2^(l / 0.8) / size (mip 0
        the capture itself), each sample read from the capture's box mip at
        lod = log4(Omega_s / Omega_p) + 1 (filtered importance sampling), into
        a half-float cube where the GPU renders half float. The receiver is a
        ``PBRMaterial`` at metallic 1, white albedo and ``roughness`` (Babylon's
        perceptual roughness: the square root of format 1's GGX alpha; Babylon
        adds 0.0005 to alphaG = roughness^2), radiance and horizon occlusion
        off, no light, image processing applied by a (missing) post process
        and ``skipFinalColorClamp`` (no 0..30 clamp), so the output is linear
        radiance. Babylon reads mip
        0.8 log2(size alphaG) (the prefilter's inverse) and multiplies it by
        its environment-BRDF LUT (a 256 x 256 RGBD PNG in the package; with
        F0 = F90 = 1 its height-correlated reflectance is the LUT's second
        channel, the GGX directional albedo) and, with
        ``brdf.useEnergyConservation`` (Babylon's default), by
        1 + F0 (1 / LUT.y - 1) = 1 / LUT.y: the multiple-scattering factor,
        which at F0 = 1 cancels the LUT exactly. Both are drawn: ``image``
        with it, ``image_no_ms`` without. ``method="box"``: the prefiltered
        cube keeps the probe's ``boundingBoxSize`` / ``boundingBoxPosition``
        (Babylon's local lookup, as :meth:`render_reflection`'s, at every
        roughness), the capture point is the proxy box's centre, and what
        :meth:`reflection_unsupported` refuses (a ``--probe`` elsewhere, a
        scene with lights) raises.

        Returns
        -------
        dict
            ``image`` and ``image_no_ms`` (H, W, 3) float32 linear, ``object_id``
            (H, W), ``capture``, ``roughness`` and ``samples`` as the page got
            them, ``info`` (Babylon's texture type, lod scale and offset, shader
            defines read back) and ``timing_ms`` (``capture``, ``prefilter``,
            ``main_pass``, ``frame``).
        """
        from texval.rasterized.reflections import default_capture

        from texval.rasterized.reflections import proxy_box

        why = self.reflection_unsupported(scene, config)
        if why is not None:
            raise OptionError("--reflection", f"{config.method} is unsupported by the babylon backend here: {why}")
        t_frame = time.perf_counter()
        self._load(scene)
        w, h = scene.camera.width, scene.camera.height
        box = proxy_box(scene, config) if config.method == "box" else None
        if box is not None:
            capture = box.mean(axis=0)
        else:
            capture = np.asarray(config.probe, np.float64) if config.probe is not None else default_capture(scene, receiver)
        c_rel = capture - scene.camera.position
        near, far = capture_range(scene, capture)
        _, _, object_id, _, _ = self.gbuffer(scene)
        rep, arr = self.session.call("ibl", {"capture": c_rel.tolist(), "near": near, "far": far,
                                             "resolution": int(config.cube_resolution), "receiver": int(receiver),
                                             "roughness": float(roughness), "samples": int(samples), "invert_z": False,
                                             "box": None if box is None else {"size": (box[1] - box[0]).tolist(),
                                                                              "position": c_rel.tolist()}})
        t = rep["timing"]
        return {"image": _rgba(arr["image"], w, h)[..., :3].copy(), "image_no_ms": _rgba(arr["image_no_ms"], w, h)[..., :3].copy(),
                "object_id": object_id, "capture": capture, "roughness": float(roughness), "samples": int(samples),
                "info": rep["info"],
                "timing_ms": {"capture": float(t["capture_ms"]), "prefilter": float(t["prefilter_ms"]),
                              "main_pass": float(t["main_pass_ms"]), "frame": (time.perf_counter() - t_frame) * 1e3}}

    def environment_brdf_lut(self, scene: Scene, step: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Babylon's default environment-BRDF LUT at every ``step``-th texel, as its PBRMaterial samples it.

        Returns (lut, nv, roughness, info): ``lut`` (rows, columns, 2) float32, its first two channels (the
        second is the GGX directional albedo that multiplies the prefiltered radiance at F0 = F90 = 1), ``nv``
        and ``roughness`` the texel centres' N.V (columns) and perceptual roughness (rows), ``info`` its size
        and Babylon's texture type. The scene is loaded for the page's read-back cap (at least 8 x 8 pixels).
        """
        self._load(scene)
        rep, arr = self.session.call("brdfLut", {"step": int(step)})
        info = rep["info"]
        cols = len(range(step // 2, info["width"], step))
        lut = np.asarray(arr["lut"], np.float32).reshape(info["rows"], cols, 2)
        nv = (np.arange(step // 2, info["width"], step) + 0.5) / info["width"]
        rough = (np.arange(step // 2, info["height"], step) + 0.5) / info["height"]
        return lut, nv, rough, info

def cascade_unsupported(light_type: str, config: BabylonShadowConfig) -> str | None:
    """Why a light is not graded with ``config``'s cascades, or None (Babylon's CascadedShadowGenerator rules)."""
    if config.cascades <= 1:
        return None
    if light_type != "directional":
        return f"Babylon.js's CascadedShadowGenerator takes directional lights only (--babylon-cascades {config.cascades} on a {light_type} light)"
    if config.filter not in CASCADE_FILTERS:
        return (f"Babylon.js's CascadedShadowGenerator filters with none, pcf or pcss only (it refuses --babylon-filter "
                f"{config.filter})")
    return None


def cascade_texels(scene: Scene, rel64, cascades, config: BabylonShadowConfig):
    """Per pixel: the texel size (m), Babylon's bias in metres and the cascade index, from Babylon's read-back cascades.

    A pixel's cascade is the first whose camera-space far depth (``viewFrustumZ``) is at least the pixel's depth along
    the view axis (Babylon's selection, blend band aside). Each cascade's light transform (Babylon's row-vector matrix,
    transposed here) is orthographic: its texel is 2 / (|row x| resolution) and its depth is stored as
    (z_clip + 1) / 2, so ``bias`` is 2 bias / |row z| metres.
    """
    cam = scene.camera
    fwd = np.asarray(cam.look_at - cam.position, np.float64)
    fwd /= np.linalg.norm(fwd)
    d = np.einsum("hwc,c->hw", np.asarray(rel64, np.float64), fwd)
    far = np.asarray([float(c["view_z"]) for c in cascades])
    with np.errstate(invalid="ignore"):
        index = np.minimum(np.searchsorted(far, np.nan_to_num(d, nan=0.0)), len(cascades) - 1)
    texel = np.empty(len(cascades))
    bias = np.empty(len(cascades))
    for k, c in enumerate(cascades):
        g = np.asarray(c["transform"], np.float64).reshape(4, 4).T
        texel[k] = 2.0 / (np.linalg.norm(g[0, :3]) * config.resolution)
        bias[k] = 2.0 * config.bias / np.linalg.norm(g[2, :3])
    invalid = ~np.isfinite(d)
    return np.where(invalid, np.nan, texel[index]), np.where(invalid, np.nan, bias[index]), np.where(invalid, -1, index)


def capture_range(scene: Scene, capture) -> tuple[float, float]:
    """Near / far of a cube capture at ``capture`` as moderngl's and three's: far 1.01 times the farthest bounds corner."""
    from texval.rasterized.reflections import CAPTURE_NEAR_FRACTION

    b = scene.bounds
    corners = np.array([[b[i, 0], b[j, 1], b[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)], np.float64)
    far = 1.01 * float(np.max(np.linalg.norm(corners - np.asarray(capture, np.float64), axis=1))) + 1e-3
    return CAPTURE_NEAR_FRACTION * far, far


def box_lookup(p, r, box, centre) -> np.ndarray:
    """Babylon's ``parallaxCorrectNormal`` in float64: from ``centre`` to where p + t r leaves ``box`` ([min, max]).

    The smallest of the per-axis exit distances max((min - p) / r, (max - p) / r), as Babylon's shader computes it
    (r components of 0 give infinite distances, never the smallest; 0 / 0 on a flat box's face is left out).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / r
        t = np.fmin.reduce(np.fmax((box[1] - p) * inv, (box[0] - p) * inv), axis=-1)
    return p + r * t[..., None] - np.asarray(centre, np.float64)
