"""Shadow mapping in moderngl: the rasterized side of a shadow comparison.

One frame is:

1. a G-buffer pass from the camera (camera-relative positions, normals,
   object ids and emission, read back as float32);
2. for each light, its own depth pass into a square map (a cube map of six
   faces for a point light) of ``config.depth_format``, fitted as
   :mod:`texval.rasterized.lightspace` describes, drawing only the objects
   that cast shadows, with ``config.slope_bias`` as polygon offset (the
   one depth pass of every map kind, :mod:`texval.rasterized.depth_pass`);
3. for each light, a lighting pass from the camera that looks the fragment
   up in the map (``config.filter``, ``config.bias``,
   ``config.normal_offset``) and writes the shadow factor V, the fragment's
   light-space depth w, the stored depth w' of its nearest texel, the
   texel's world width and the unshadowed radiance (Lambertian for
   ``diffuse``, the format's GGX blend of ``brdf.glsl`` for ``glossy``).

Where no light's map is fitted to the G-buffer (every light but a directional
one without cascades), pass 1 is not drawn on its own: the first light's
lighting pass writes the G-buffer's targets too (``GBUFFER_OUT`` in
``light.frag``: the same vertex shader, depth test, alpha test and output
values), so the camera's geometry is drawn once less, which is what a large
scene on a software rasterizer pays for. The two ways give the same arrays
bit for bit (``tests/rasterized/test_merged_gbuffer.py``).

Materials with an ``opacity`` map are alpha-tested (discarded where the
opacity at ``(u, 1 - v)`` is below ``config.alpha_threshold``) in the
G-buffer and lighting passes, and in the depth passes when
``config.shadow_alpha`` is set (without it cut-out objects cast solid
shadows).

No multisampling: every value is the one at the pixel centre, as in the
reference. All programs are compiled from the ``.glsl`` files next to this
module with the light type and filter as defines; every number is a uniform.
"""

from __future__ import annotations

import time

import numpy as np

from texval.conventions import flip_gl_rows, look_at_matrix, perspective_matrix
from texval.errors import TexvalError
from texval.rasterized.config import DEFAULT_ALPHA_THRESHOLD, LIGHT_TYPES, ShadowSettings
from texval.rasterized.geometry import SceneBuffers, vertex_array
from texval.rasterized.gl import release_framebuffer
from texval.rasterized.programs import glsl, make_program, set_uniform, with_defines
from texval.rasterized.lightspace import LightView, fit_directional, fit_point, fit_spot
from texval.rasterized.bias_modes import BIAS_MODE_CODES, bias_uniforms
from texval.rasterized.cascades import CascadedMaps
from texval.rasterized.depth_pass import CasterPass, depth_texture
from texval.rasterized.moments import MOMENT_KINDS, MomentMaps
from texval.results import Frame, LightFrame
from texval.scenes.model import Scene, Texture

FILTER_CODES = {"none": 0, "pcf3": 1, "pcf5": 1, "hw": 2, "depth-bilinear": 3, "vsm": 4, "evsm": 4, "msm": 4}

#: Texture units of the material maps. The light pass keeps its depth
#: samplers on units 0-2; every sampler2D uniform is pointed at its own unit
#: even when unused, because a sampler2D left on unit 0 beside a samplerCube
#: there is GL_INVALID_OPERATION on llvmpipe.
UNIT_ALBEDO, UNIT_EMISSION, UNIT_OPACITY, UNIT_SPECULAR, UNIT_LIGHTMAP = 3, 4, 5, 6, 7

#: Include line of a shader that the renderer replaces with the named snippet.
_INCLUDE = '//#include "{}"'

#: Fragment shader of each program kind.
FRAGMENT_SHADERS = {"gbuffer": "gbuffer.frag", "depth": "depth.frag", "light": "light.frag", "lightmap": "lightmap.frag"}


def expand_includes(src: str, snippets=("brdf.glsl", "moments.glsl", "bias_modes.glsl", "cascades.glsl")) -> str:
    """``src`` with each ``//#include "NAME"`` line replaced by that shader snippet."""
    for name in snippets:
        marker = _INCLUDE.format(name)
        if marker in src:
            src = src.replace(marker, glsl(name))
    return src


def camera_view_proj(scene: Scene) -> np.ndarray:
    """Camera-relative view-projection matrix of the scene camera, float64 (4, 4)."""
    cam = scene.camera
    view = look_at_matrix(np.zeros(3), cam.look_at - cam.position, cam.up)
    proj = perspective_matrix(cam.fov_y, cam.width / cam.height, cam.near, cam.far)
    return proj @ view


class ShadowRenderer(MomentMaps, CascadedMaps):
    """Renders shadow-mapped frames of scenes in one GL context.

    Moment shadow maps (``vsm``, ``evsm``, ``msm``) come from the
    :class:`texval.rasterized.moments.MomentMaps` passes, cascaded maps of
    directional lights (``cascades`` > 1) from
    :class:`texval.rasterized.cascades.CascadedMaps`.

    Parameters
    ----------
    ctx : moderngl.Context
        From :func:`texval.rasterized.gl.gl_context`.
    """

    def __init__(self, ctx):
        self.ctx = ctx
        self._programs: dict = {}
        self._geometry = None
        self._fbos: dict = {}  # (w, h, n_colour) -> (framebuffer, colour textures, depth)
        self._vaos: dict = {}  # (program glo, object index) -> vertex array
        self._kinds: dict = {}  # program kind -> (vertex file, fragment file, package)
        #: (light type, filter) pairs already drawn once (for timing without compilation)
        self.warmed: set = set()

    # -- programs -----------------------------------------------------------
    def program(self, kind: str, **defines):
        """The compiled program of ``kind`` with ``defines`` (one cache per renderer).

        ``kind`` is one of :data:`FRAGMENT_SHADERS` (drawn with ``scene.vert``)
        or a kind given to :meth:`register_program`.
        """
        key = (kind, tuple(sorted(defines.items())))
        if key not in self._programs:
            vert, frag, package = self._kinds.get(kind) or ("scene.vert", FRAGMENT_SHADERS[kind], "texval.rasterized")
            self._programs[key] = make_program(
                self.ctx, glsl(vert, package),
                with_defines(expand_includes(glsl(frag, package)), defines),
            )
        return self._programs[key]

    def register_program(self, kind: str, vertex: str, fragment: str, package: str = "texval.rasterized") -> None:
        """Make ``kind`` a program of :meth:`program`: the shader files ``vertex`` and ``fragment`` of ``package``."""
        self._kinds[kind] = (vertex, fragment, package)

    # -- geometry -----------------------------------------------------------
    def _upload(self, scene: Scene):
        """The scene's GPU buffers and textures (cached per scene): (objs, textures)."""
        if self._geometry is None or self._geometry.scene is not scene:
            self._release_geometry()
            self._geometry = SceneBuffers(self.ctx, scene)
        return self._geometry.objs, self._geometry.textures

    def buffers(self, scene: Scene):
        """The scene's GPU buffers and textures, ``(objs, textures)`` (see :class:`SceneBuffers`), cached per scene."""
        return self._upload(scene)

    def _release_geometry(self):
        if self._geometry is None:
            return
        for vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        self._geometry.release()
        self._geometry = None

    def _camera_fbo(self, w: int, h: int, n: int):
        """A cached float32 framebuffer with ``n`` RGBA colour targets and a depth buffer."""
        key = (w, h, n)
        if key not in self._fbos:
            color = [self.ctx.texture((w, h), 4, dtype="f4") for _ in range(n)]
            depth = self.ctx.depth_texture((w, h))
            self._fbos[key] = (self.ctx.framebuffer(color_attachments=color, depth_attachment=depth), color, depth)
        return self._fbos[key][0]

    def _vao(self, prog, vbo, ibo):
        return vertex_array(self.ctx, prog, vbo, ibo)

    def _draw(self, prog, objs, per_object=None):
        for o, vbo, ibo in objs:
            if per_object is not None and per_object(prog, o) is False:
                continue
            key = (prog.glo, o.index)
            if key not in self._vaos:
                self._vaos[key] = self._vao(prog, vbo, ibo)
            self._vaos[key].render()

    _set = staticmethod(set_uniform)

    def _set_opacity(self, prog, mat, textures, enabled: bool = True) -> None:
        """Alpha-test uniforms of one object: its opacity map on :data:`UNIT_OPACITY`, or none."""
        self._set(prog, "opacity_tex", UNIT_OPACITY)
        if enabled and isinstance(mat.opacity, Texture):
            textures[id(mat.opacity)].use(UNIT_OPACITY)
            self._set(prog, "use_opacity_tex", True)
        else:
            self._set(prog, "use_opacity_tex", False)

    # -- the public forward-renderer API: techniques use these, never the private members --
    def framebuffer(self, w: int, h: int, n: int):
        """A cached float32 framebuffer of ``w`` x ``h`` with ``n`` RGBA colour targets and a depth buffer."""
        return self._camera_fbo(w, h, n)

    def draw(self, prog, objs, per_object=None) -> None:
        """Draw ``objs`` (``(object, vbo, ibo)`` of :meth:`buffers`) with ``prog``, through cached vertex arrays.

        ``per_object(prog, obj)`` sets the object's uniforms first; it returns
        False to skip the object.
        """
        self._draw(prog, objs, per_object)

    def set(self, prog, name: str, value) -> None:
        """Set a uniform (:func:`texval.rasterized.programs.set_uniform`: an undeclared name raises)."""
        set_uniform(prog, name, value)

    def set_opacity(self, prog, mat, textures, enabled: bool = True) -> None:
        """Alpha-test uniforms of a material: its opacity map on :data:`UNIT_OPACITY`, or none."""
        self._set_opacity(prog, mat, textures, enabled)

    def set_material(self, prog, mat, textures, *, lobe: bool = True) -> None:
        """Reflectance uniforms of a material (albedo, specular weight and, with ``lobe``, the GGX alpha)."""
        self._set_material(prog, mat, textures, lobe)

    def read(self, fbo, h: int, w: int, attachment: int = 0) -> np.ndarray:
        """One RGBA float32 target of ``fbo`` in image order (row 0 at the top), shape (h, w, 4)."""
        return flip_gl_rows(np.frombuffer(fbo.read(attachment=attachment, components=4, dtype="f4"), np.float32).reshape(h, w, 4))

    # -- passes -------------------------------------------------------------
    def gbuffer(self, scene: Scene, config: ShadowSettings | None = None):
        """Camera G-buffer: (position_rel (H,W,3) f32, normal (H,W,3), object_id (H,W), emission (H,W,3)).

        Opacity maps are alpha-tested at ``config.alpha_threshold`` (the
        default config's when ``config`` is None).
        """
        import moderngl

        alpha_threshold = DEFAULT_ALPHA_THRESHOLD if config is None else config.alpha_threshold
        ctx = self.ctx
        objs, textures = self._upload(scene)
        w, h = scene.camera.width, scene.camera.height
        fbo = self._camera_fbo(w, h, 3)
        prog = self.program("gbuffer")
        self._set(prog, "view_proj", camera_view_proj(scene).T)
        self._set(prog, "emission_tex", UNIT_EMISSION)
        self._set(prog, "alpha_threshold", float(alpha_threshold))

        def per_object(p, o):
            self._set_opacity(p, scene.material_of(o), textures)
            self._set_gbuffer_object(p, scene, o, textures)

        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        self._draw(prog, objs, per_object)
        return gbuffer_arrays(*(self.read(fbo, h, w, i) for i in range(3)))

    def _set_gbuffer_object(self, prog, scene: Scene, o, textures) -> None:
        """The G-buffer outputs' per-object uniforms: the object's id and its emitted radiance (value or map on
        :data:`UNIT_EMISSION`)."""
        mat = scene.material_of(o)
        self._set(prog, "object_id", o.index)
        emit = mat.radiance if mat.type == "emissive" else np.zeros(3)
        if isinstance(emit, Texture):
            textures[id(emit)].use(UNIT_EMISSION)
            self._set(prog, "emission_tex", UNIT_EMISSION)
            self._set(prog, "use_emission_tex", True)
        else:
            self._set(prog, "use_emission_tex", False)
            self._set(prog, "emission", np.asarray(emit, np.float32)[:3])

    def fit(self, scene: Scene, light, config: ShadowSettings, gpos=None, gnrm=None, gid=None, *, whole_scene: bool = False) -> LightView:
        """The light's fitted map projection (camera-relative).

        A directional map is fitted to the receivers of the camera's
        G-buffer (``gpos``, ``gnrm``, ``gid``), or with ``whole_scene`` to
        every vertex of the scene (for a view that sees all of it, such as a
        cube-map capture); spot and point maps do not depend on the view.
        """
        origin = scene.camera.position
        allv, cv = self._vertices(scene)
        if light.type == "spot":
            return fit_spot(light, origin, allv)
        if light.type == "point":
            return fit_point(light, origin, allv)
        if whole_scene:
            return fit_directional(light, cv, allv, config.resolution)
        # the receivers the camera sees: diffuse or glossy surfaces facing
        # the light (emissive and mirror surfaces do not show shadows)
        receiving = scene.receiver_objects()
        valid = (gid >= 0) & receiving[np.clip(gid, 0, len(receiving) - 1)]
        facing = valid & (np.einsum("hwc,c->hw", gnrm.astype(np.float64), -light.direction) > 0)
        rec = gpos[facing].astype(np.float64)
        return fit_directional(light, cv, rec, config.resolution)

    def _vertices(self, scene: Scene):
        """Camera-relative float64 vertices of all objects and of the casters (cached per scene)."""
        cached = getattr(self, "_verts", None)
        if cached is not None and cached[0] is scene:
            return cached[1], cached[2]
        origin = scene.camera.position
        # in place, and the casters' copy only where some object casts none (10.5 M triangles: 1 s of fresh pages)
        allv = np.concatenate([o.mesh.vertices for o in scene.objects])
        allv -= origin
        casters = [o for o in scene.objects if o.casts_shadows]
        if not casters or len(casters) == len(scene.objects):
            cv = allv
        else:
            cv = np.concatenate([o.mesh.vertices for o in casters])
            cv -= origin
        self._verts = (scene, allv, cv)
        return allv, cv

    def depth_pass(self, scene: Scene, light, lv: LightView, config: ShadowSettings):
        """Render the light's map (:class:`texval.rasterized.depth_pass.CasterPass`); returns (depth texture, milliseconds)."""
        ctx = self.ctx
        R = config.resolution
        cube = light.type == "point"
        tex = depth_texture(ctx, (R, R), config.depth_format, cube=cube)
        ctx.finish()
        t0 = time.perf_counter()
        casters = CasterPass(self, scene, light, config, lv)
        if cube:
            dummy = ctx.depth_texture((R, R))
            fbo = ctx.framebuffer(depth_attachment=dummy)
            casters.draw_cube(fbo, tex, lv.view_proj)
            release_framebuffer(ctx, fbo)
            dummy.release()
        else:
            fbo = ctx.framebuffer(depth_attachment=tex)
            fbo.use()
            fbo.clear(depth=1.0)
            with casters.state():
                casters.draw(lv.view_proj[0])
            release_framebuffer(ctx, fbo)
        ctx.finish()
        return tex, (time.perf_counter() - t0) * 1e3

    def light_pass(self, scene: Scene, light, lv: LightView, tex, config: ShadowSettings, *, taps: bool = False, moments=None,
                   cascades=None, gbuffer: bool = False):
        """Shadow lookup from the camera.

        Returns
        -------
        shadow : ndarray, shape (H, W, 4), float32
            V, w, w' (nearest texel), texel width.
        second : ndarray, float32
            Without ``taps``: (H, W, 4) unshadowed radiance and cube face.
            With ``taps``: (H, W, K) the per-tap differences ``w - w'_i``
            (K = 1, or k*k for PCF); tap i is lit when its value <= bias.
            Not available for the ``hw`` filter, whose compare happens in
            the sampler, nor for the moment maps.
        *gbuffer_out
            With ``gbuffer`` (not with ``taps``): the camera G-buffer of
            :meth:`gbuffer` as four more items, written by the same draw
            (the same vertex shader, depth test, alpha test and outputs as
            the G-buffer pass, so the same fragments and values).

        ``moments`` is the prefiltered moment map of :meth:`moment_pass`,
        required for the moment filters. ``cascades`` is ``(splits,
        views)`` of :meth:`fit_cascades` when ``tex`` is a cascade atlas of
        :meth:`cascade_pass`; the cube-face channel of the second output
        then holds the cascade index.
        """
        import moderngl

        if taps and config.filter == "hw":
            raise ValueError("the hw filter compares in the sampler: it has no per-tap differences")
        if config.is_moment_map and (taps or moments is None):
            raise ValueError(f"the {config.filter} filter needs its moment map (moments=) and has no per-tap differences")
        if taps and gbuffer:
            raise ValueError("the per-tap differences and the G-buffer do not share a pass")
        ctx = self.ctx
        objs, textures = self._upload(scene)
        w, h = scene.camera.width, scene.camera.height
        n_targets = 1 + -(-config.pcf_taps**2 // 4) if taps else (5 if gbuffer else 2)
        fbo = self._camera_fbo(w, h, n_targets)
        defines = {"TAPS_OUT": n_targets - 1} if taps else ({"GBUFFER_OUT": 1} if gbuffer else {})
        prog = self._light_program(light, config, cascades=cascades, **defines)
        samplers = self._bind_light(prog, scene, light, lv, tex, config, view_proj=camera_view_proj(scene), eye=np.zeros(3),
                                    moments=moments, cascades=cascades)
        per_object = self._light_per_object(scene, textures)
        if gbuffer:
            self._set(prog, "emission_tex", UNIT_EMISSION)
            light_object = per_object

            def per_object(p, o):
                light_object(p, o)
                self._set_gbuffer_object(p, scene, o, textures)

        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        self._draw(prog, objs, per_object)
        out = [self.read(fbo, h, w, i) for i in range(n_targets)]
        if taps:
            out = [out[0], np.concatenate(out[1:], axis=2)[..., : config.pcf_taps**2]]
        elif gbuffer:
            out = [out[0], out[1], *gbuffer_arrays(*out[2:])]
        for s in samplers:
            s.release()
        return out

    def shade_pass(self, scene: Scene, light, lv: LightView, tex, config: ShadowSettings, *, view_proj, eye, objects=None,
                   moments=None, cascades=None) -> None:
        """Draw one light's shadowed radiance, ``V * f * E``, into the bound framebuffer.

        The lighting pass of :meth:`light_pass` (the same shader, lookup,
        filter and BRDF) with one output: ``(V * radiance, 0)`` at location
        0, for a caller that adds the lights up with blending (multipass
        forward lighting) over a pass that wrote the depth. It sets no GL
        state besides the program's: the caller binds the framebuffer and
        sets depth test, depth writes and blending.

        Parameters
        ----------
        view_proj : ndarray, shape (4, 4)
            The viewer's camera-relative view-projection.
        eye : array_like, shape (3,)
            The viewer's camera-relative position: the glossy BRDF's view
            direction is toward it.
        objects : iterable of int, optional
            Object indices to draw (default: every diffuse or glossy object,
            the only ones a light changes).
        moments, cascades
            As in :meth:`light_pass`.
        """
        if config.is_moment_map and moments is None:
            raise ValueError(f"the {config.filter} filter needs its moment map (moments=)")
        objs, textures = self._upload(scene)
        keep = set(objects) if objects is not None else {
            o.index for o in scene.objects if scene.material_of(o).type in ("diffuse", "glossy")
        }
        prog = self._light_program(light, config, cascades=cascades, SHADED_OUT=1)
        samplers = self._bind_light(prog, scene, light, lv, tex, config, view_proj=view_proj, eye=eye,
                                    moments=moments, cascades=cascades)
        self._draw(prog, [t for t in objs if t[0].index in keep], self._light_per_object(scene, textures))
        for s in samplers:
            s.release()

    def _light_program(self, light, config: ShadowSettings, *, cascades=None, **defines):
        if config.is_moment_map:
            defines["MOMENT_KIND"] = MOMENT_KINDS[config.filter]
        if config.bias_mode != "constant":
            defines["BIAS_MODE"] = BIAS_MODE_CODES[config.bias_mode]
        if cascades is not None:
            defines["CASCADES"] = len(cascades[1])
        return self.program(
            "light", LIGHT_TYPE=LIGHT_TYPES[light.type], FILTER=FILTER_CODES[config.filter], PCF_K=config.pcf_taps, **defines
        )

    def _light_per_object(self, scene: Scene, textures):
        def per_object(p, o):
            mat = scene.material_of(o)
            self._set_opacity(p, mat, textures)
            self._set_material(p, mat, textures)

        return per_object

    def _bind_light(self, prog, scene: Scene, light, lv: LightView, tex, config: ShadowSettings, *, view_proj, eye,
                    moments=None, cascades=None) -> tuple:
        """Samplers (units 0-2, returned for the caller to release) and uniforms of a lighting pass."""
        import moderngl

        ctx = self.ctx
        s_near = ctx.sampler(texture=tex, filter=(moderngl.NEAREST, moderngl.NEAREST), repeat_x=False, repeat_y=False, repeat_z=False)
        s_lin = ctx.sampler(texture=tex, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False, repeat_y=False, repeat_z=False)
        s_cmp = ctx.sampler(texture=tex, filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False, repeat_y=False, repeat_z=False, compare_func="<=")
        for unit, s in enumerate((s_near, s_lin, s_cmp)):
            s.use(unit)
        for unit, name in enumerate(("depth_nearest", "depth_linear", "depth_compare")):
            self._set(prog, name, unit)
        # a sampler2D left on unit 0 beside a samplerCube there is GL_INVALID_OPERATION:
        # every sampler2D gets its own unit, used or not
        for name, unit in (("albedo_tex", UNIT_ALBEDO), ("specular_tex", UNIT_SPECULAR), ("opacity_tex", UNIT_OPACITY)):
            self._set(prog, name, unit)
        set_ = self._set
        set_(prog, "view_proj", np.asarray(view_proj, np.float64).T)
        set_(prog, "eye", np.asarray(eye, np.float32))
        set_(prog, "light_vp", lv.view_proj[0].T)
        set_(prog, "light_pos", lv.position.astype(np.float32))
        set_(prog, "light_axis", (lv.axis if light.type != "point" else np.zeros(3)).astype(np.float32))
        rgb = light.irradiance if light.type == "directional" else light.intensity
        set_(prog, "light_rgb", np.asarray(rgb, np.float32))
        set_(prog, "cos_cutoff", float(np.cos(np.radians(light.cutoff))) if light.type == "spot" else -2.0)
        set_(prog, "near", float(lv.near))
        set_(prog, "far", float(lv.far))
        set_(prog, "tan_half", float(lv.tan_half))
        set_(prog, "window", float(lv.window))
        set_(prog, "resolution", float(config.resolution))
        set_(prog, "bias", float(config.bias))
        set_(prog, "normal_offset", float(config.normal_offset))
        set_(prog, "alpha_threshold", float(config.alpha_threshold))
        set_(prog, "shadowed", bool(light.casts_shadows))
        if moments is not None:
            self.bind_moments(prog, moments, config, light)
        for k, v in bias_uniforms(lv, config).items():
            set_(prog, k, v)
        if cascades is not None:
            self.bind_cascades(prog, scene, cascades[0], cascades[1], config)
        return s_near, s_lin, s_cmp

    def _set_material(self, prog, mat, textures, lobe: bool = True) -> None:
        """Reflectance uniforms of one material: albedo (value or map on
        :data:`UNIT_ALBEDO`), and for ``glossy`` the specular weight (value or
        map on :data:`UNIT_SPECULAR`) and the GGX alpha. Materials other than
        diffuse and glossy reflect nothing (albedo 0)."""
        set_ = self._set
        alb = mat.albedo if mat.type in ("diffuse", "glossy") else np.zeros(3)
        if isinstance(alb, Texture):
            textures[id(alb)].use(UNIT_ALBEDO)
            set_(prog, "use_albedo_tex", True)
        else:
            set_(prog, "use_albedo_tex", False)
            set_(prog, "albedo", np.asarray(alb, np.float32)[:3])
        glossy = mat.type == "glossy"
        set_(prog, "glossy", glossy)
        spec = mat.specular if glossy else np.zeros(1)
        if isinstance(spec, Texture):
            textures[id(spec)].use(UNIT_SPECULAR)
            set_(prog, "use_specular_tex", True)
        else:
            set_(prog, "use_specular_tex", False)
            set_(prog, "specular", float(np.asarray(spec).ravel()[0]))
        if lobe:  # the GGX alpha: only programs that evaluate the specular lobe (not the light-map pass) declare it
            set_(prog, "roughness", float(mat.roughness) if glossy else 1.0)

    # -- whole frame ----------------------------------------------------------
    def warm_up(self, scene: Scene, config: ShadowSettings, *, lights=None) -> None:
        """Prepare a timed :meth:`render` of ``scene``: compile what it will use and upload its buffers, untimed.

        The untimed frame is drawn of ``scene``'s objects cut to their first
        few triangles (:func:`few_triangles`): the same programs, GL states
        and textures, so the shaders' compilation (llvmpipe's variants
        included) is left out of the timed frame, without rasterizing a
        large scene twice. The whole scene's buffers are then uploaded, as
        the full warm frame did.
        """
        self.render(few_triangles(scene), config, lights=lights)
        self.buffers(scene)

    def render(self, scene: Scene, config: ShadowSettings, *, lights=None) -> Frame:
        """One shadow-mapped frame (see module docstring).

        Returns
        -------
        Frame
            ``backend="moderngl"``; per light ``visibility`` is V,
            ``depth`` is w, ``stored_depth`` is w' at the nearest texel and
            ``texel_world`` the texel width; ``extra`` holds ``cube_face``
            for point lights and ``radiance`` (unshadowed). ``timing_ms``
            has ``gbuffer`` (only where the G-buffer is a pass of its own,
            see below), ``depth_pass_<i>``, ``light_pass_<i>``,
            ``frame`` (everything, read-backs and scoring outputs included)
            and ``technique`` (the depth and lighting passes with the
            read-back of their result, plus the G-buffer pass when a
            directional map is fitted to it: what a renderer using the
            technique pays).

        Where no light's map is fitted to the G-buffer (spot and point
        lights, cascades), the G-buffer is written by the first light's
        lighting pass (:meth:`light_pass` with ``gbuffer``): the same
        fragments and values as the G-buffer pass, with the camera's
        geometry drawn once for both; ``light_pass_<i>`` then includes the
        G-buffer's three extra outputs.
        """
        t_frame = time.perf_counter()
        origin = scene.camera.position
        if lights is None:
            lights = [i for i, lt in enumerate(scene.lights) if lt.casts_shadows]
        for i in lights:
            if scene.lights[i].type not in LIGHT_TYPES:
                raise TexvalError(
                    f"light {i} ({scene.lights[i].type}) of scene {scene.name!r}: moderngl shadow maps support "
                    f"{', '.join(LIGHT_TYPES)} lights, not area lights (yet)"
                )
        # one camera pass for the G-buffer and the first light's lighting where no light's map is fitted to the
        # G-buffer (the depth pass does not wait for it): a large scene's geometry is drawn from the camera once
        # less; else the G-buffer pass first
        merged = bool(lights) and not any(fit_needs_gbuffer(scene.lights[i], config) for i in lights)
        timing = {}
        gpos = gnrm = gid = None
        if not merged:
            t0 = time.perf_counter()
            gpos, gnrm, gid, emit = self.gbuffer(scene, config)
            timing["gbuffer"] = (time.perf_counter() - t0) * 1e3
            valid = gid >= 0
            shaded = emit.copy()
        frames = []
        fits = {}
        for i in lights:
            light = scene.lights[i]
            mtex = cascades = None
            if light.type == "directional" and config.cascades > 1:
                cascades = self.fit_cascades(scene, light, config)
                lv = cascades[1][0]
                tex, ms = self.cascade_pass(scene, light, cascades[1], config)
            else:
                lv = self.fit(scene, light, config, gpos, gnrm, gid)
                if config.is_moment_map:
                    tex, mtex, ms = self.moment_pass(scene, light, lv, config)
                else:
                    tex, ms = self.depth_pass(scene, light, lv, config)
            t0 = time.perf_counter()
            shadow, rad, *gbuf = self.light_pass(scene, light, lv, tex, config, moments=mtex, cascades=cascades,
                                                 gbuffer=gpos is None)
            timing[f"light_pass_{i}"] = (time.perf_counter() - t0) * 1e3
            if gbuf:
                gpos, gnrm, gid, emit = gbuf
                valid = gid >= 0
                shaded = emit.copy()
            timing[f"depth_pass_{i}"] = ms
            tex.release()
            if mtex is not None:
                mtex.release()
            V = np.where(valid, shadow[..., 0], np.nan).astype(np.float32)
            shaded += rad[..., :3] * np.nan_to_num(V)[..., None]
            extra = {"radiance": rad[..., :3], "light_view": lv}
            if light.type == "point":
                extra["cube_face"] = np.where(valid, np.rint(rad[..., 3]), -1).astype(np.int8)
            if cascades is not None:
                extra["cascade_index"] = np.where(valid, np.rint(rad[..., 3]), -1).astype(np.int8)
                extra["cascade_splits"], extra["cascade_views"] = cascades
            fits[i] = {"near": lv.near, "far": lv.far, "window": lv.window, "tan_half": lv.tan_half}
            frames.append(
                LightFrame(
                    index=i,
                    type=light.type,
                    visibility=V,
                    depth=np.where(valid, shadow[..., 1], np.nan).astype(np.float32),
                    stored_depth=np.where(valid, shadow[..., 2], np.nan).astype(np.float32),
                    texel_world=np.where(valid, shadow[..., 3], np.nan).astype(np.float32),
                    pass_ms=ms,
                    extra=extra,
                )
            )
        position = gpos.astype(np.float64) + origin
        position[~valid] = np.nan
        timing["frame"] = (time.perf_counter() - t_frame) * 1e3
        # what a renderer using the technique pays: each light's depth pass and
        # lighting pass (with the read-back of its result), plus the G-buffer
        # pass when a directional map is fitted to it; not the scoring extras
        timing["technique"] = sum(timing[f"depth_pass_{i}"] + timing[f"light_pass_{i}"] for i in lights) + (
            timing["gbuffer"] if any(fit_needs_gbuffer(scene.lights[i], config) for i in lights) else 0.0
        )
        return Frame(
            backend="moderngl",
            position=position,
            normal=gnrm,
            object_id=gid,
            shaded=shaded.astype(np.float32),
            lights=tuple(frames),
            timing_ms=timing,
            meta={"settings": config.to_dict(), "light_views": fits, "gl_renderer": self.ctx.info.get("GL_RENDERER", "")},
        )

    def release(self):
        self._release_geometry()
        for fbo, color, depth in self._fbos.values():
            release_framebuffer(self.ctx, fbo)
            depth.release()
            for c in color:
                c.release()
        self._fbos.clear()
        for p in self._programs.values():
            p.release()
        self._programs.clear()


#: The general forward renderer (G-buffer, depth, lighting and shading passes, program and geometry caches);
#: ``ShadowRenderer`` is its historical name.
ForwardRenderer = ShadowRenderer


#: Triangles an object keeps in :meth:`ShadowRenderer.warm_up`'s untimed frame.
WARM_UP_FACES = 8


def gbuffer_arrays(pos: np.ndarray, nrm: np.ndarray, emit: np.ndarray):
    """The G-buffer's three RGBA targets as (position_rel (H,W,3), normal (H,W,3), object_id (H,W), emission (H,W,3))."""
    object_id = np.rint(nrm[..., 3]).astype(np.int32) - 1
    return pos[..., :3], nrm[..., :3], object_id, emit[..., :3]


def fit_needs_gbuffer(light, config: ShadowSettings) -> bool:
    """Whether ``light``'s map is fitted to the camera's G-buffer (a directional map without cascades): its
    depth pass then waits for the G-buffer."""
    return light.type == "directional" and config.cascades == 1


def few_triangles(scene: Scene, faces: int = WARM_UP_FACES) -> Scene:
    """``scene`` with every object's mesh cut to its first ``faces`` triangles (their vertices only); all else kept."""
    import dataclasses

    objs = []
    for o in scene.objects:
        m = o.mesh
        f = np.asarray(m.faces)[:faces]
        used, inv = np.unique(f, return_inverse=True)
        mesh = dataclasses.replace(m, vertices=np.asarray(m.vertices)[used], faces=inv.reshape(f.shape).astype(f.dtype),
                                   normals=np.asarray(m.normals)[used],
                                   uvs=None if m.uvs is None else np.asarray(m.uvs)[used])
        objs.append(dataclasses.replace(o, mesh=mesh))
    return dataclasses.replace(scene, objects=tuple(objs))
