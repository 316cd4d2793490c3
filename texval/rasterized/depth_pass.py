"""The light's depth pass in moderngl: the one place its texture and raster state are set.

Every shadow map of the forward renderer draws its casters through
:class:`CasterPass`: the plain map
(:meth:`texval.rasterized.shadows.ShadowRenderer.depth_pass`, which the
area-light passes call too), the cascade atlas
(:meth:`texval.rasterized.cascades.CascadedMaps.cascade_pass`) and the
moment maps (:meth:`texval.rasterized.moments.MomentMaps.moment_pass`).
A change to any of these settings reaches all three:

Texture
    :func:`depth_texture`: a square map, a cube map (point lights, six
    square faces) or a cascade atlas, of ``config.depth_format`` (``d24``:
    24-bit fixed point, ``d32f``: 32-bit float).
Casters
    The objects with ``casts_shadows``, drawn with ``depth.frag`` for the
    light type (plus the moment map's defines), depth test on.
Alpha test
    With ``config.shadow_alpha`` a caster with an opacity map is discarded
    where the opacity is below ``config.alpha_threshold``; without it a
    cut-out object casts a solid shadow.
Cull state
    ``config.cull``: ``none`` draws both faces, ``front`` or ``back`` culls
    those faces.
Bias state
    ``config.slope_bias`` S: a square map or atlas draws with
    ``glPolygonOffset(S, 0)``; a cube map writes its depth in the shader
    (the Euclidean distance over ``far``), which bypasses polygon offset, so
    it draws with no offset and the shader adds ``S * max(|dz/dx|,
    |dz/dy|)`` itself.

After the pass, culling is off and the polygon offset is 0, the state every
other pass of the renderer draws with.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from texval.rasterized.config import LIGHT_TYPES

#: The --depth-format whose storage is the one ``ctx.depth_texture`` allocates.
NATIVE_DEPTH_FORMAT = "d24"


def depth_texture(ctx, size: tuple, depth_format: str, *, cube: bool = False):
    """An empty depth texture of ``size`` = (width, height) texels in ``depth_format``.

    Parameters
    ----------
    ctx : moderngl.Context
    size : tuple of int
        (width, height); a cube map's faces are square (width used).
    depth_format : str
        ``d24`` or ``d32f`` (:data:`texval.rasterized.config.DEPTH_FORMATS`).
    cube : bool
        A cube map of six faces (point lights).

    Returns
    -------
    moderngl.Texture or moderngl.TextureCube
    """
    w, h = int(size[0]), int(size[1])
    if cube:
        tex = ctx.depth_texture_cube((w, w))
        # a cube map's storage is always re-specified (each face, in the chosen format)
        ctx.extra.set_depth_storage(tex.glo, w, depth_format, cube=True)
        return tex
    tex = ctx.depth_texture((w, h))
    if depth_format != NATIVE_DEPTH_FORMAT:
        ctx.extra.set_depth_storage_2d(tex.glo, w, h, depth_format)
    return tex


class CasterPass:
    """The casters of one light, ready to draw into a depth target (see the module docstring).

    Parameters
    ----------
    renderer : texval.rasterized.shadows.ShadowRenderer
        Its programs, scene buffers and draw calls are used.
    scene : Scene
    light : Light
        A spot, directional or point light (``LIGHT_TYPES``).
    config : ShadowSettings
        ``cull``, ``slope_bias``, ``shadow_alpha``, ``alpha_threshold``.
    lv : LightView, optional
        The map's fit: its ``position``, ``axis``, ``near`` and ``far`` go to
        the shader (a cube map's depth and a moment map's linear depth need
        them). Not needed by a square or cascaded depth-only map.
    **defines
        More defines of ``depth.frag`` (the moment maps' ``MOMENTS`` and
        ``MOMENT_KIND``).
    """

    def __init__(self, renderer, scene, light, config, lv=None, **defines):
        self.renderer = renderer
        self.ctx = renderer.ctx
        self.config = config
        self.cube = light.type == "point"
        objs, textures = renderer.buffers(scene)
        self.casters = [t for t in objs if t[0].casts_shadows]
        self.program = renderer.program("depth", LIGHT_TYPE=LIGHT_TYPES[light.type], **defines)
        set_ = renderer.set
        set_(self.program, "alpha_threshold", float(config.alpha_threshold))
        if lv is not None:
            set_(self.program, "light_pos", lv.position.astype(np.float32))
            set_(self.program, "light_axis", (lv.axis if not self.cube else np.zeros(3)).astype(np.float32))
            set_(self.program, "near", float(lv.near))
            set_(self.program, "far", float(lv.far))
        set_(self.program, "slope_bias", float(config.slope_bias))

        def alpha_test(p, o):
            renderer.set_opacity(p, scene.material_of(o), textures, enabled=config.shadow_alpha)

        self._alpha_test = alpha_test

    @contextmanager
    def state(self):
        """Depth test, ``config.cull`` and the bias state for the draws inside; culling off and offset 0 after."""
        import moderngl

        ctx = self.ctx
        ctx.enable(moderngl.DEPTH_TEST)
        if self.config.cull == "none":
            ctx.disable(moderngl.CULL_FACE)
        else:
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = self.config.cull
        # a cube map adds the slope term in the shader (gl_FragDepth bypasses polygon offset)
        ctx.polygon_offset = (0.0, 0.0) if self.cube else (float(self.config.slope_bias), 0.0)
        try:
            yield self
        finally:
            ctx.polygon_offset = (0.0, 0.0)
            ctx.disable(moderngl.CULL_FACE)

    def draw(self, view_proj) -> None:
        """Draw the casters with ``view_proj`` (4, 4) into the bound framebuffer (inside :meth:`state`)."""
        self.renderer.set(self.program, "view_proj", np.asarray(view_proj).T)
        self.renderer.draw(self.program, self.casters, self._alpha_test)

    def draw_cube(self, fbo, cube_tex, view_projs, clear=(0.0, 0.0, 0.0, 0.0), after_face=None) -> None:
        """Draw the six faces of ``cube_tex``, each attached in turn as the depth target of ``fbo``.

        Parameters
        ----------
        fbo : moderngl.Framebuffer
            Made with a square stand-in depth attachment of the face size;
            its colour targets (if any) are cleared to ``clear`` per face.
        cube_tex : moderngl.TextureCube
            From :func:`depth_texture` with ``cube=True``.
        view_projs : ndarray, shape (6, 4, 4)
            The faces' view-projections (+X, -X, +Y, -Y, +Z, -Z).
        after_face : callable, optional
            ``after_face(face)``, called after each face's draw with the
            raster state reset (the moment maps blur the face there).
        """
        for face in range(6):
            fbo.use()
            self.ctx.extra.attach_cube_face(fbo.glo, cube_tex.glo, face)
            fbo.clear(*clear, depth=1.0)
            with self.state():
                self.draw(view_projs[face])
            if after_face is not None:
                after_face(face)
