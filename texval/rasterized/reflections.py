"""Reflection mapping in moderngl: cube maps, sphere maps and box-projected cube maps.

One frame of :meth:`ReflectionRenderer.render` is:

0. the scene's *shadow maps*: every light's map fitted and rendered by
   :class:`texval.rasterized.shadows.ShadowRenderer` (``fit`` and
   ``depth_pass``) with the shadow settings (:class:`~texval.rasterized.config.ShadowSettings`)
   given, which should be the main view's (``texval compare`` passes its
   ``--resolution``, ``--bias``, ``--filter``, ...). Spot and point maps
   serve the capture and the view alike. A directional light gets two maps
   of those settings: the view's fitted to the receivers the camera sees
   (exactly the main view's), the capture's to the whole scene, since a cube
   map sees all of it (a map fitted to the camera would leave what only the
   mirror shows unshadowed);
1. the *capture*: six 90-degree renders from the capture point into a float
   cube map (RGBA32F, linear filtering, ``GL_TEXTURE_CUBE_MAP_SEAMLESS``,
   which :func:`texval.rasterized.gl.gl_context` enables), faces +X, -X, +Y,
   -Y, +Z, -Z with up vectors -Y, -Y, +Z, -Z, -Y, -Y. Only non-mirror
   objects are drawn into it (no mirror object at all is in the map, so a
   mirror never sees itself or another mirror). The capture point is the
   centre of the mirror object's bounds unless ``config.probe`` says
   otherwise. Each face is shaded by multipass forward lighting: a base pass
   writes the emission and the depth, then for each light the shadow
   module's lighting shader (``light.frag`` with ``SHADED_OUT``: the same
   map lookup, filter, bias, normal offset and BRDFs as the main view, see
   :meth:`texval.rasterized.shadows.ShadowRenderer.shade_pass`) adds
   ``V * f * E`` with additive blending on the fragments of equal depth;
2. for ``method="sphere"`` only, a sphere map *regenerated for the current
   view* from that cube map: a 2R x 2R texture whose texel (s, t) holds the
   cube map in the direction the sphere-map formula assigns to (s, t), in
   the eye space of the current camera (the reflection of the view vector
   (0, 0, 1) off an orthographically seen mirror sphere whose normal is
   (x, y, sqrt(1 - x^2 - y^2)), x = 2s - 1, y = 2t - 1). Outside the disc the
   texels hold the direction (0, 0, -1) (the rim's value). The side 2R gives
   the sphere map the cube map's angular density near the view direction
   (there d(texel)/d(angle) is R/4 per radian for the sphere map's side,
   R/2 for a cube face);
3. the *main pass* from the camera: non-mirror objects shaded as in the
   capture (emission, then the lights with the same shadow maps, seen from
   the camera); mirror objects reflect the direction toward the eye about
   their interpolated (shading) normal and look the result up (``cube``:
   the cube map with r; ``sphere``: the sphere map with r in eye space;
   ``box``: the cube map with the direction from the capture point to where
   p + t r leaves the proxy box, by default the scene bounds; a capture
   point outside the proxy box is refused, box projection being undefined
   there).

Shading of non-mirror surfaces, in the map and in the view: ``emissive``
gives its radiance (texture or constant) on its front side only, black
behind (as Mitsuba's ``area`` emitter), and reflects no light; ``diffuse``
and ``glossy`` reflect the scene's lights (Lambertian, or the format's GGX
blend of ``brdf.glsl``), each shadowed by its map; there is no ambient and
no indirect light (the reference models the same: emission plus direct
light). A glossy BRDF depends on the view direction: in the cube map it is
evaluated toward the capture point, for every mirror point that later looks
the texel up. That is the technique's own approximation (a cube map stores
one radiance per direction from one point); the reference evaluates it
toward the true mirror point, so the difference counts in the error. A
mirror seen from behind its shading normal is black (Mitsuba's conductor
is one-sided). Opacity maps are not applied in the map or the view.

Everything is camera-relative float32 (:func:`texval.conventions.rebase`);
read-backs are float32 and turned to image order. Every number the shaders
use is a uniform; the method is a define.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from texval.conventions import flip_gl_rows, look_at_matrix, perspective_matrix, rebase
from texval.errors import OptionError
from texval.rasterized.envmap import SPHERE_SINGULAR_ST, cube_face_views
from texval.rasterized.config import ShadowSettings
from texval.rasterized.gl import release_framebuffer
from texval.rasterized.programs import glsl, make_program, set_uniform as _set
from texval.rasterized.shadows import UNIT_EMISSION, camera_view_proj
from texval.scenes.model import Scene, Texture

METHOD_CODES = {"cube": 0, "sphere": 1, "box": 2}

GL_FRAMEBUFFER = 0x8D40
GL_COLOR_ATTACHMENT0 = 0x8CE0
GL_TEXTURE_CUBE_MAP_POSITIVE_X = 0x8515

#: Texture units of the environment maps: clear of the lighting pass's
#: depth samplers (0-2) and material maps (3-7).
UNIT_ENV_CUBE, UNIT_ENV_SPHERE = 8, 9
#: Sphere-map directions with m below this take SPHERE_SINGULAR_ST.
SPHERE_SINGULAR_EPS = 1e-6
#: Cube-capture near plane as a fraction of the capture's far distance.
CAPTURE_NEAR_FRACTION = 1e-3


@dataclass(frozen=True, eq=False)
class ReflectionFrame:
    """One reflection-mapped view.

    Attributes
    ----------
    image : ndarray, shape (H, W, 3), float32
        Linear radiance of the whole view (row 0 at the top).
    mirror_mask : ndarray, shape (H, W), bool
        Pixels whose centre sees the mirror object the map was made for.
    lookup_dir : ndarray, shape (H, W, 3), float32
        World direction the map was looked up with on mirror pixels (after
        box projection for ``box``; r for ``cube`` and ``sphere``); NaN
        elsewhere.
    reflected : ndarray, shape (H, W, 3), float32
        The reflected direction r on mirror pixels, NaN elsewhere.
    object_id : ndarray, shape (H, W), int32
        Object index per pixel, -1 where nothing is seen.
    capture : ndarray, shape (3,), float64
        World capture point of the cube map.
    proxy_box : ndarray, shape (2, 3), float64, or None
        ``[min, max]`` of the box projection (``box`` only).
    timing_ms : dict
        ``shadow_maps`` (the lights' depth passes), ``capture`` (six faces
        with their lighting), ``sphere_build`` (sphere only), ``main_pass``
        and ``frame`` (the whole call, read-backs included).
    meta : dict
        ``settings`` (the config echoed, with ``lighting``: the lights and
        the shadow-map settings of :func:`capture_lighting`), ``mirror``,
        ``sphere_resolution``, ``gl_renderer``.
    cube_faces : ndarray, shape (6, R, R, 3), float32, or None
        The captured cube map (faces +X..-Z, row 0 is t = 0), only when
        :meth:`ReflectionRenderer.render` was asked to keep it.
    """

    image: np.ndarray
    mirror_mask: np.ndarray
    lookup_dir: np.ndarray
    reflected: np.ndarray
    object_id: np.ndarray
    capture: np.ndarray
    proxy_box: np.ndarray | None
    timing_ms: dict
    meta: dict = field(default_factory=dict)
    cube_faces: np.ndarray | None = None


def default_capture(scene: Scene, mirror: int) -> np.ndarray:
    """Centre of the mirror object's axis-aligned bounds (world, float64)."""
    v = scene.objects[mirror].mesh.vertices
    return 0.5 * (v.min(axis=0) + v.max(axis=0))


class ReflectionRenderer:
    """Renders reflection-mapped frames of scenes in one GL context.

    The scene's lights and their shadow maps come from a
    :class:`texval.rasterized.shadows.ShadowRenderer` on the same context
    (its fit, depth pass and lighting shader), which also holds the scene's
    GPU buffers.

    Parameters
    ----------
    ctx : moderngl.Context
        From :func:`texval.rasterized.gl.gl_context`.
    """

    #: The programs of the passes (kinds of the forward renderer's program cache). scene.vert is the vertex
    #: shader of the lighting passes too, so that their depth equals the base pass's (depth test <=).
    PROGRAMS = {
        "reflect_capture": ("scene.vert", "reflect_capture.frag"),
        "reflect_main": ("scene.vert", "reflect_main.frag"),
        "reflect_sphere": ("reflect_fullscreen.vert", "reflect_sphere.frag"),
    }

    def __init__(self, ctx, forward=None):
        """``forward``: the forward renderer (its program and geometry caches) to use; default a new one, released here."""
        from texval.rasterized.shadows import ShadowRenderer

        self.ctx = ctx
        self._own = forward is None
        self.shadows = ShadowRenderer(ctx) if forward is None else forward
        for kind, (vert, frag) in self.PROGRAMS.items():
            self.shadows.register_program(kind, vert, frag)

    # -- programs -----------------------------------------------------------
    def program(self, kind: str, **defines):
        """A reflection program (``capture``, ``main``, ``sphere``) from the forward renderer's cache."""
        return self.shadows.program(f"reflect_{kind}", **defines)

    def _fullscreen(self, prog):
        vao = self.ctx.vertex_array(prog, [])
        import moderngl

        vao.render(moderngl.TRIANGLES, vertices=3)
        vao.release()

    def _emission_uniforms(self, prog, scene, obj, textures):
        """Emission uniforms of an object (its radiance, constant or map, on UNIT_EMISSION; 0 unless emissive)."""
        mat = scene.material_of(obj)
        emit = mat.radiance if mat.type == "emissive" else np.zeros(3)
        _set(prog, "emission_tex", UNIT_EMISSION)
        if isinstance(emit, Texture):
            textures[id(emit)].use(UNIT_EMISSION)
            _set(prog, "use_emission_tex", True)
        else:
            _set(prog, "use_emission_tex", False)
            _set(prog, "emission", np.asarray(emit, np.float32).ravel()[:3])

    # -- lights -------------------------------------------------------------
    def shadow_maps(self, scene: Scene, shadow: ShadowSettings) -> tuple[list, list, float]:
        """Every light's shadow maps for the view and for the capture.

        Returns
        -------
        view_maps, capture_maps : list of (light, LightView, depth texture, moment texture or None, cascades or None)
            In light order. Spot and point maps do not depend on the viewer,
            so both lists hold the same map; a directional light's view map
            is fitted to the receivers the camera sees (as the main view's),
            its capture map to the whole scene (the cube map sees all of it).
            The caller releases them with :meth:`release_maps`.
        ms : float
            Time of the depth passes (and of the camera G-buffer that fits
            the view's directional maps).
        """
        t0 = time.perf_counter()
        g = (None, None, None)
        if any(lt.type == "directional" for lt in scene.lights):
            gpos, gnrm, gid, _ = self.shadows.gbuffer(scene, shadow)
            g = (gpos, gnrm, gid)
        view_maps, capture_maps = [], []

        def one_map(light, lv):
            # the moment maps' lookup needs the prefiltered moments beside the depth map
            if shadow.is_moment_map:
                tex, mtex, _ = self.shadows.moment_pass(scene, light, lv, shadow)
                return (light, lv, tex, mtex, None)
            return (light, lv, self.shadows.depth_pass(scene, light, lv, shadow)[0], None, None)

        for light in scene.lights:
            if light.type == "directional" and shadow.cascades > 1:
                # the view's cascades are fitted to the camera, as the main view's; the capture (seen from the
                # probe, not the camera) takes the single map of the whole scene below
                casc = self.shadows.fit_cascades(scene, light, shadow)
                view_maps.append((light, casc[1][0], self.shadows.cascade_pass(scene, light, casc[1], shadow)[0], None, casc))
            else:
                view_maps.append(one_map(light, self.shadows.fit(scene, light, shadow, *g)))
            if light.type == "directional":
                capture_maps.append(one_map(light, self.shadows.fit(scene, light, shadow, whole_scene=True)))
            else:
                capture_maps.append(view_maps[-1])
        self.ctx.finish()
        return view_maps, capture_maps, (time.perf_counter() - t0) * 1e3

    @staticmethod
    def release_maps(*map_lists) -> None:
        """Release the depth textures of :meth:`shadow_maps` (each once)."""
        seen = set()
        for maps in map_lists:
            for _, _, *textures, _ in maps:
                for tex in textures:
                    if tex is not None and id(tex) not in seen:
                        seen.add(id(tex))
                        tex.release()

    def _add_lights(self, scene: Scene, fbo, maps, shadow: ShadowSettings, view_proj, eye) -> None:
        """Add every light's shadowed radiance into ``fbo`` over the depth its base pass wrote."""
        import moderngl

        if not maps:
            return
        ctx = self.ctx
        fbo.depth_mask = False
        fbo.use()
        ctx.depth_func = "<="
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        try:
            for light, lv, tex, mtex, casc in maps:
                self.shadows.shade_pass(scene, light, lv, tex, shadow, view_proj=view_proj, eye=eye, moments=mtex, cascades=casc)
        finally:
            ctx.disable(moderngl.BLEND)
            ctx.blend_func = moderngl.DEFAULT_BLENDING
            ctx.depth_func = "<"
            fbo.depth_mask = True

    # -- passes -------------------------------------------------------------
    def capture_cube(self, scene: Scene, capture, resolution: int, maps=(), shadow: ShadowSettings | None = None,
                     *, exclude=()):
        """Render the cube map seen from world point ``capture``.

        Each face: the non-mirror objects' emission (front side), then each
        light of ``maps`` added with its shadow map (glossy surfaces seen
        from ``capture``). Objects whose index is in ``exclude`` are not
        drawn (a glossy receiver's own probe leaves the receiver out, as a
        mirror's leaves every mirror out).

        Returns
        -------
        cube : moderngl.TextureCube
            RGBA32F, R x R per face, linear filtering, no mipmaps. The caller
            releases it.
        ms : float
            Time of the six face renders with their lighting (GPU finished).
        """
        import moderngl

        ctx = self.ctx
        objs, textures = self.shadows.buffers(scene)
        R = int(resolution)
        origin = scene.camera.position
        c_rel = np.asarray(capture, np.float64) - origin
        b = scene.bounds - origin
        corners = np.array([[b[i, 0], b[j, 1], b[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        far = 1.01 * float(np.max(np.linalg.norm(corners - c_rel, axis=1))) + 1e-3
        near = CAPTURE_NEAR_FRACTION * far
        proj = perspective_matrix(90.0, 1.0, near, far)
        cube = ctx.texture_cube((R, R), 4, dtype="f4")
        cube.filter = (moderngl.LINEAR, moderngl.LINEAR)
        dummy = ctx.renderbuffer((R, R), 4, dtype="f4")
        depth = ctx.depth_renderbuffer((R, R))
        fbo = ctx.framebuffer(color_attachments=[dummy], depth_attachment=depth)
        prog = self.program("capture")
        drawn = [t for t in objs if scene.material_of(t[0]).type != "mirror" and t[0].index not in set(exclude)]
        ctx.finish()
        t0 = time.perf_counter()
        for face, (fwd, up) in enumerate(cube_face_views()):
            fbo.use()
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.CULL_FACE)
            ctx.extra.glBindFramebuffer(GL_FRAMEBUFFER, fbo.glo)
            ctx.extra.glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_CUBE_MAP_POSITIVE_X + face, cube.glo, 0)
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            view_proj = proj @ look_at_matrix(c_rel, c_rel + fwd, up)
            _set(prog, "view_proj", view_proj.T)
            self.shadows.draw(prog, drawn, lambda p, o: self._emission_uniforms(p, scene, o, textures))
            self._add_lights(scene, fbo, maps, shadow, view_proj, c_rel)
        ctx.finish()
        ms = (time.perf_counter() - t0) * 1e3
        release_framebuffer(ctx, fbo)
        dummy.release()
        depth.release()
        return cube, ms

    def read_cube(self, cube) -> np.ndarray:
        """The faces of an RGBA32F cube map, shape (6, R, R, 4); row 0 is t = 0."""
        R = cube.size[0]
        return np.stack([np.frombuffer(cube.read(f), np.float32).reshape(R, R, 4) for f in range(6)])

    def sphere_map(self, scene: Scene, cube, size: int):
        """Sphere map of side ``size`` for the scene's camera, built from ``cube`` (see module docstring)."""
        import moderngl

        ctx = self.ctx
        cam = scene.camera
        w2e = look_at_matrix(np.zeros(3), cam.look_at - cam.position, cam.up)[:3, :3]
        tex = ctx.texture((size, size), 4, dtype="f4")
        tex.repeat_x = tex.repeat_y = False
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        fbo = ctx.framebuffer(color_attachments=[tex])
        prog = self.program("sphere")
        cube.use(UNIT_ENV_CUBE)
        _set(prog, "env_cube", UNIT_ENV_CUBE)
        # a GLSL mat3 uniform is column-major: write the transpose of eye_to_world (= w2e)
        _set(prog, "eye_to_world", w2e.astype(np.float64))
        _set(prog, "size", float(size))
        fbo.use()
        ctx.disable(moderngl.DEPTH_TEST)
        self._fullscreen(prog)
        release_framebuffer(ctx, fbo)
        return tex

    # -- whole frame ----------------------------------------------------------
    def render(self, scene: Scene, config, mirror: int, shadow: ShadowSettings | None = None,
               *, keep_cube: bool = False) -> ReflectionFrame:
        """One reflection-mapped frame of ``scene`` for mirror object ``mirror`` (see module docstring).

        ``config`` is a reflection config (``method``, ``cube_resolution``,
        ``probe``, ``proxy_box``, ``to_dict()``:
        :class:`texval.techniques.reflection_map.config.ReflectionConfig`).
        ``shadow`` (the forward renderer's settings, :class:`texval.rasterized.config.ShadowSettings`)
        sets the shadow maps of the lights in the capture and in the view: pass
        the main view's; it is needed when the scene has lights.
        ``keep_cube`` reads the captured cube map back into the frame's
        ``cube_faces`` (after the timed part).
        """
        import moderngl

        if not 0 <= mirror < len(scene.objects) or scene.material_of(scene.objects[mirror]).type != "mirror":
            raise OptionError("mirror", f"object {mirror} is not a mirror object; mirrors: {scene.mirror_objects()}")
        if shadow is None and scene.lights:
            raise ValueError("the scene has lights: pass the shadow-map settings that light the capture and the view")
        t_frame = time.perf_counter()
        ctx = self.ctx
        objs, textures = self.shadows.buffers(scene)
        cam = scene.camera
        w, h = cam.width, cam.height
        capture = np.asarray(config.probe, np.float64) if config.probe is not None else default_capture(scene, mirror)
        box = None
        if config.method == "box":
            box = proxy_box(scene, config)
            check_capture_in_box(capture, box, probe_given=config.probe is not None, mirror=mirror)
        R = config.cube_resolution
        view_maps, capture_maps, t_maps = self.shadow_maps(scene, shadow)
        try:
            cube, t_capture = self.capture_cube(scene, capture, R, capture_maps, shadow)
            timing = {"shadow_maps": t_maps, "capture": t_capture}
            sphere = None
            size = 2 * R
            if config.method == "sphere":
                ctx.finish()
                t0 = time.perf_counter()
                sphere = self.sphere_map(scene, cube, size)
                ctx.finish()
                timing["sphere_build"] = (time.perf_counter() - t0) * 1e3

            t0 = time.perf_counter()
            color = [ctx.texture((w, h), 4, dtype="f4") for _ in range(3)]
            depth = ctx.depth_texture((w, h))
            fbo = ctx.framebuffer(color_attachments=color, depth_attachment=depth)
            lit_fbo = ctx.framebuffer(color_attachments=[color[0]], depth_attachment=depth)
            view_proj = camera_view_proj(scene)
            prog = self.program("main", METHOD=METHOD_CODES[config.method])
            _set(prog, "view_proj", view_proj.T)
            if sphere is not None:
                sphere.use(UNIT_ENV_SPHERE)
                _set(prog, "env_sphere", UNIT_ENV_SPHERE)
                w2e = look_at_matrix(np.zeros(3), cam.look_at - cam.position, cam.up)[:3, :3]
                _set(prog, "world_to_eye", w2e.T.astype(np.float64))  # column-major
                _set(prog, "singular_st", np.asarray(SPHERE_SINGULAR_ST, np.float32))
                _set(prog, "singular_eps", float(SPHERE_SINGULAR_EPS))
            else:
                cube.use(UNIT_ENV_CUBE)
                _set(prog, "env_cube", UNIT_ENV_CUBE)
            if box is not None:
                origin = cam.position
                _set(prog, "capture", rebase(capture, origin))
                _set(prog, "box_min", rebase(box[0], origin))
                _set(prog, "box_max", rebase(box[1], origin))
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.CULL_FACE)
            def per_object(p, o):
                _set(p, "object_id", o.index)
                _set(p, "is_mirror", scene.material_of(o).type == "mirror")
                self._emission_uniforms(p, scene, o, textures)

            self.shadows.draw(prog, objs, per_object)
            # the view's own lit surfaces, with the same maps (mirrors are not drawn: a light adds nothing there)
            self._add_lights(scene, lit_fbo, view_maps, shadow, view_proj, np.zeros(3))
            out = [
                flip_gl_rows(np.frombuffer(fbo.read(attachment=i, components=4, dtype="f4"), np.float32).reshape(h, w, 4))
                for i in range(3)
            ]
            timing["main_pass"] = (time.perf_counter() - t0) * 1e3
            faces = self.read_cube(cube)[..., :3].copy() if keep_cube else None
            release_framebuffer(ctx, lit_fbo)
            release_framebuffer(ctx, fbo)
            depth.release()
            for c in color:
                c.release()
            cube.release()
            if sphere is not None:
                sphere.release()
        finally:
            self.release_maps(view_maps, capture_maps)
        col, dirs, refl = out
        object_id = np.rint(col[..., 3]).astype(np.int32) - 1
        mirror_px = dirs[..., 3] > 0.5
        lookup = np.where(mirror_px[..., None], dirs[..., :3], np.nan).astype(np.float32)
        refl = np.where(mirror_px[..., None], refl[..., :3], np.nan).astype(np.float32)
        timing["frame"] = (time.perf_counter() - t_frame) * 1e3
        return ReflectionFrame(
            image=np.ascontiguousarray(col[..., :3]),
            mirror_mask=object_id == mirror,
            lookup_dir=lookup,
            reflected=refl,
            object_id=object_id,
            capture=capture,
            proxy_box=box,
            timing_ms=timing,
            meta={
                "settings": {**config.to_dict(), "lighting": capture_lighting(scene, shadow)},
                "mirror": int(mirror),
                "sphere_resolution": size if config.method == "sphere" else None,
                "gl_renderer": ctx.info.get("GL_RENDERER", ""),
            },
            cube_faces=faces,
        )

    def release(self):
        """Release the forward renderer when this renderer made it (its programs are in that cache)."""
        if self._own:
            self.shadows.release()


def capture_lighting(scene: Scene, shadow: ShadowSettings | None) -> dict:
    """How the reflection map's surroundings are lit, for the result: the lights and the shadow-map settings."""
    return {
        "lights": list(range(len(scene.lights))),
        "shadow_map": shadow.to_dict() if scene.lights else None,
        "glossy_view": "from the capture point in the map, from the camera in the view",
    }


def proxy_box(scene: Scene, config) -> np.ndarray:
    """The box projection's proxy, ``[min, max]`` (2, 3) float64: ``config.proxy_box`` or the scene bounds."""
    if config.proxy_box is not None:
        return np.asarray(config.proxy_box, np.float64).reshape(2, 3)
    return scene.bounds.copy()


def check_capture_in_box(capture, box, *, probe_given: bool, mirror: int) -> None:
    """Refuse a capture point outside the proxy box (box projection is undefined there).

    Raises
    ------
    OptionError
        On ``--probe`` when the probe was given, else on ``--proxy-box``
        (the default capture point, the mirror's centre, lies outside it).
    """
    c = np.asarray(capture, np.float64)
    box = np.asarray(box, np.float64)
    if np.all(c >= box[0]) and np.all(c <= box[1]):
        return
    fmt = lambda v: ",".join(f"{x:g}" for x in v)  # noqa: E731
    where = f"box [{fmt(box[0])}] .. [{fmt(box[1])}]"
    if probe_given:
        raise OptionError("--probe", f"{fmt(c)} lies outside the proxy {where}: box projection is undefined there")
    raise OptionError(
        "--proxy-box",
        f"the {where} does not contain the capture point {fmt(c)} (the centre of mirror object {mirror}): "
        "box projection is undefined there; give a --probe inside it",
    )


def check_probes(scene: Scene, config, mirrors=None) -> None:
    """For ``method="box"``, refuse a capture point outside the proxy box for any mirror (before rendering)."""
    if config.method != "box":
        return
    box = proxy_box(scene, config)
    for k in scene.mirror_objects() if mirrors is None else mirrors:
        c = np.asarray(config.probe, np.float64) if config.probe is not None else default_capture(scene, k)
        check_capture_in_box(c, box, probe_given=config.probe is not None, mirror=k)


def lookup_cube(ctx, faces: np.ndarray, dirs, *, linear: bool = False) -> np.ndarray:
    """Sample a cube map on the GPU along given directions (a test probe).

    Parameters
    ----------
    ctx : moderngl.Context
        From :func:`texval.rasterized.gl.gl_context`.
    faces : ndarray, shape (6, R, R, 4), float32
        Face texels, faces +X..-Z, row 0 of each face being t = 0.
    dirs : array_like, shape (N, 3)
        Directions (cast to float32, as the GPU sees them).
    linear : bool
        Bilinear (seamless) filtering instead of nearest.

    Returns
    -------
    ndarray, shape (N, 4), float32
        ``texture(cube, dir)`` per direction.
    """
    import moderngl

    faces = np.ascontiguousarray(faces, dtype=np.float32)
    R = faces.shape[1]
    d = np.asarray(dirs, np.float32).reshape(-1, 3)
    n = len(d)
    width = min(n, 1024)
    rows = -(-n // width)
    buf = np.zeros((rows * width, 4), np.float32)
    buf[:n, :3] = d
    buf[n:, :3] = (1.0, 0.0, 0.0)
    cube = ctx.texture_cube((R, R), 4, faces.tobytes(), dtype="f4")
    f = moderngl.LINEAR if linear else moderngl.NEAREST
    cube.filter = (f, f)
    dtex = ctx.texture((width, rows), 4, buf.tobytes(), dtype="f4")
    dtex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    out = ctx.texture((width, rows), 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[out])
    prog = make_program(ctx, glsl("reflect_fullscreen.vert"), glsl("reflect_probe.frag"))
    dtex.use(5)
    cube.use(6)
    prog["dirs"].value = 5
    prog["cube"].value = 6
    fbo.use()
    ctx.disable(moderngl.DEPTH_TEST)
    vao = ctx.vertex_array(prog, [])
    vao.render(moderngl.TRIANGLES, vertices=3)
    res = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(rows * width, 4)[:n].copy()
    release_framebuffer(ctx, fbo)
    for x in (vao, prog, out, dtex, cube):
        x.release()
    return res
