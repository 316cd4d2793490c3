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
from texval.rasterized.babylon.config import BabylonShadowConfig, bias_metres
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


#: Light types whose Babylon.js PCSS (contact-hardening) shadows are not graded, with the reason: reported
#: ``unsupported`` rather than measured as a full leak. On spot lights this build's blocker search found no
#: blocker on any library scene at any bias or light size tried (V = 1 on every receiver), while the same
#: filter on directional lights works; Babylon.js documents contact hardening for directional and spot lights only.
PCSS_UNMEASURED = {
    "spot": "Babylon.js's PCSS (contact hardening) on spot lights finds no blocker in this build (V = 1 on every "
            "receiver), so its shadows are not graded; use --babylon-filter pcf or a directional light",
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
        chunks, objects = [], []
        voff = 0
        for o in scene.objects:
            m = o.mesh
            mat = scene.material_of(o)
            f = np.asarray(m.faces, np.int64)
            n = 3 * len(f)
            uv = m.uvs if m.uvs is not None else np.zeros((len(m.vertices), 2))
            corner = f.ravel()
            block = np.empty((n, 9), np.float32)
            block[:, 0:3] = rebase(m.vertices, origin)[corner]
            block[:, 3:6] = np.asarray(m.normals, np.float32)[corner]
            block[:, 6:8] = np.asarray(uv, np.float32)[corner]
            block[:, 8] = np.repeat(np.arange(len(f)), 3)
            chunks.append(block.ravel())
            alb = mat.albedo if mat.type in ("diffuse", "glossy") else np.zeros(3)
            alb = np.asarray(alb, np.float64).ravel()[:3].tolist() if isinstance(alb, (np.ndarray, list, tuple)) else [1.0, 1.0, 1.0]
            emit = mat.radiance if mat.type == "emissive" else np.zeros(3)
            emit = np.asarray(emit, np.float64).ravel()[:3].tolist() if isinstance(emit, (np.ndarray, list, tuple)) else [1.0, 1.0, 1.0]
            objects.append({"index": o.index, "n_faces": len(f), "voff": voff, "casts_shadows": bool(o.casts_shadows),
                            "material": {"albedo": alb, "emission": emit}})
            voff += 9 * n
        s.put("vertices", np.concatenate(chunks).astype(np.float32))
        proj = perspective_matrix(cam.fov_y, cam.width / cam.height, cam.near, cam.far)
        s.call("loadScene", {"width": cam.width, "height": cam.height, "objects": objects, "camera": {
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
            if config.filter == "pcss" and lt.type in PCSS_UNMEASURED:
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
