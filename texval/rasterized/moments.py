"""Moment shadow maps: VSM, EVSM and four-moment MSM, filterable shadow maps.

The depth pass of a moment filter (``config.filter`` in ``vsm``, ``evsm``,
``msm``) draws the casters as usual, keeping the depth buffer (so
``stored_depth`` w' stays the nearest caster's depth and the per-tap
difference ``w - w'`` keeps its meaning), and also writes, to an RGBA32F
colour target, the moments of the nearest caster's *normalized linear
light-space depth*

    z = (w - near) / (far - near)  in [0, 1],

w being the contract's light-space depth (distance along the spot axis,
along the directional light, or the Euclidean distance to a point light) and
near, far the fitted map's range. Linear rather than window depth: a spot
map's hyperbolic depth crowds the moments near 1, where float32 keeps the
fewest digits for E[z^2] - E[z]^2. Then the moment map is prefiltered and
looked up bilinearly, and the lighting pass turns the moments into V:

``vsm`` (Donnelly and Lauritzen 2006)
    moments (z, z^2); V = the one-tailed Chebyshev bound
    sigma^2 / (sigma^2 + (t - mu)^2) for t > mu (1 otherwise), sigma^2
    floored at ``moment_min_variance``.
``evsm`` (Lauritzen 2008, "Summed-area variance shadow maps" / GPU Gems 3
ch. 8; Lauritzen and McCool 2008)
    depth warped to z' = 2 z - 1 in [-1, 1]; moments (e^(c+ z'),
    e^(2 c+ z'), -e^(-c- z'), e^(-2 c- z')) with ``evsm_exponents``
    (c+, c-), default (40, 5) for 32-bit floats (e^(2 c+) < FLT_MAX needs
    c+ < 44.3); V = the smaller Chebyshev bound of the two warps, each
    variance floored at ``moment_min_variance`` carried through the warp
    (c e^(c z'))^2.
``msm`` (Peters and Klein 2015, Hamburger 4MSM)
    moments (z, z^2, z^3, z^4), biased towards (0.5, 0.5, 0.5, 0.5) by
    ``msm_moment_bias`` alpha (default 3e-5; Peters and Klein use 6e-5 for
    their 16-bit quantized maps, these are float32); V = 1 - the sharpest
    lower bound of the shadow intensity consistent with the four moments
    (their Algorithm 2: Cholesky solve of the Hankel system, two roots,
    three cases).

All three apply ``light_bleeding_reduction`` A last, V -> clamp((V - A) /
(1 - A), 0, 1) (Lauritzen 2007), default 0 so the raw technique is measured.
The receiver's depth compared is z(w - bias): ``bias`` moves it toward the
light by the same metres as for the depth-compare filters. ``slope_bias``
offsets only the depth buffer, not the moments; ``normal_offset`` moves the
receiver as for every filter. Texels that no caster covers hold the moments
of z = 1 (the far plane).

Prefilter
    A separable Gaussian of ``filter_radius`` R texels: standard deviation
    R / 2, taps at -ceil(R)..ceil(R), weights normalized to 1 (uniforms),
    two passes (horizontal, vertical) in ``moment_blur.frag``, clamped to
    the map's edge (edge texels repeat). R = 0 skips it.

Point lights
    The six faces are rendered and blurred one by one (each face a 2D
    RGBA32F target, blurred into the cube map's face), then looked up with
    a ``samplerCube`` (linear, ``GL_TEXTURE_CUBE_MAP_SEAMLESS``). Seams: the
    blur does not cross a face edge, so within ceil(R) texels of an edge the
    kernel is one-sided (the edge texel repeated) and the filtered edge is
    narrower there than inside a face; the bilinear lookup itself is
    seamless.

The per-tap output of the sweep (``TAPS_OUT``) does not apply: V is not a
compare against w' + bias, so :meth:`ShadowRenderer.light_pass` refuses
``taps=True`` for moment filters, as for ``hw``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from texval.rasterized.config import MAX_FILTER_RADIUS, MOMENT_FILTERS, ShadowSettings
from texval.rasterized.depth_pass import CasterPass, depth_texture
from texval.rasterized.gl import release_framebuffer

#: MOMENT_KIND define of each moment filter (moments.glsl).
MOMENT_KINDS = {"vsm": 1, "evsm": 2, "msm": 3}
#: Size of the blur shader's weight array.
MAX_TAPS = 2 * int(math.ceil(MAX_FILTER_RADIUS)) + 1
#: Texture unit of the moment map in the lighting pass (0-2: depth samplers,
#: 3-7: material maps).
UNIT_MOMENTS = 8


def gaussian_weights(radius: float) -> np.ndarray:
    """Normalized 1-D Gaussian weights of the prefilter: sigma = radius / 2, taps -ceil(radius)..ceil(radius).

    Parameters
    ----------
    radius : float
        R in texels, >= 0. 0 gives the single weight 1.

    Returns
    -------
    ndarray, shape (2 ceil(R) + 1,), float64, summing to 1.
    """
    n = int(math.ceil(radius))
    if n == 0:
        return np.ones(1)
    k = np.arange(-n, n + 1, dtype=np.float64)
    sigma = radius / 2.0
    w = np.exp(-0.5 * (k / sigma) ** 2)
    return w / w.sum()


def far_moments(config: ShadowSettings) -> tuple:
    """The moments of z = 1 (what a texel without caster holds), as the depth pass writes them."""
    z = 1.0
    if config.filter == "vsm":
        return (z, z * z, 0.0, 0.0)
    if config.filter == "evsm":
        cp, cn = config.evsm_exponents
        p, n = math.exp(cp * (2 * z - 1)), -math.exp(-cn * (2 * z - 1))
        return (p, p * p, n, n * n)
    return (z, z, z, z)


def moment_uniforms(config: ShadowSettings) -> dict:
    """The uniforms of moments.glsl, from the config."""
    return {
        "evsm_exponents": tuple(float(c) for c in config.evsm_exponents),
        "msm_moment_bias": float(config.msm_moment_bias),
        "moment_min_variance": float(config.moment_min_variance),
        "light_bleeding_reduction": float(config.light_bleeding_reduction),
    }


class MomentMaps:
    """The moment-map passes of :class:`texval.rasterized.shadows.ShadowRenderer` (a mixin).

    :meth:`moment_pass` renders and prefilters a light's moment map;
    :meth:`bind_moments` points the lighting pass at it.
    """

    def _moment_program(self, name: str, **defines):
        key = ("moment-" + name, tuple(sorted(defines.items())))
        if key not in self._programs:
            from texval.rasterized.programs import glsl, with_defines

            self._programs[key] = self.ctx.program(
                vertex_shader=glsl("reflect_fullscreen.vert"),
                fragment_shader=with_defines(glsl("moment_blur.frag"), defines),
            )
        return self._programs[key]

    def _blur(self, src, dst_fbo, direction, weights):
        import moderngl

        prog = self._moment_program("blur", MAX_TAPS=MAX_TAPS)
        src.use(0)
        self._set(prog, "src", 0)
        self._set(prog, "direction", tuple(direction))
        self._set(prog, "taps_half", (len(weights) - 1) // 2)
        w = np.zeros(MAX_TAPS, np.float32)
        w[: len(weights)] = weights
        prog["weights"].write(w.tobytes())
        dst_fbo.use()
        self.ctx.disable(moderngl.DEPTH_TEST)
        vao = self.ctx.vertex_array(prog, [])
        vao.render(moderngl.TRIANGLES, vertices=3)
        vao.release()

    def moment_pass(self, scene, light, lv, config: ShadowSettings):
        """Render the light's depth and moment maps and prefilter the moments.

        Returns
        -------
        depth : moderngl.Texture or TextureCube
            The depth map, as :meth:`depth_pass` makes it.
        moments : moderngl.Texture or TextureCube
            RGBA32F prefiltered moments (a cube map for a point light).
        ms : float
            Milliseconds of the depth pass plus the prefilter.
        """
        import moderngl

        if config.filter not in MOMENT_FILTERS:
            raise ValueError(f"filter {config.filter!r} is not a moment shadow map")
        ctx = self.ctx
        R = config.resolution
        cube = light.type == "point"
        depth = depth_texture(ctx, (R, R), config.depth_format, cube=cube)
        moments = ctx.texture_cube((R, R), 4, dtype="f4") if cube else ctx.texture((R, R), 4, dtype="f4")
        moments.filter = (moderngl.LINEAR, moderngl.LINEAR)
        if not cube:
            moments.repeat_x = moments.repeat_y = False  # clamp to edge
        scratch = [ctx.texture((R, R), 4, dtype="f4") for _ in range(2)]
        for t in scratch:
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        weights = gaussian_weights(config.filter_radius)
        clear = far_moments(config)
        ctx.finish()
        t0 = time.perf_counter()
        casters = CasterPass(self, scene, light, config, lv, MOMENTS=1, MOMENT_KIND=MOMENT_KINDS[config.filter])
        for k, v in moment_uniforms(config).items():
            self._set(casters.program, k, v)

        # a cube map's faces are drawn into a stand-in depth buffer with the cube's face attached over it
        dummy = ctx.depth_texture((R, R)) if cube else None
        fb_a = ctx.framebuffer(color_attachments=[scratch[0]], depth_attachment=dummy if cube else depth)
        fb_b = ctx.framebuffer(color_attachments=[scratch[1]])
        blurred = len(weights) > 1
        try:
            if cube:
                fb_face = ctx.framebuffer(color_attachments=[scratch[1]])

                def blur_face(face):
                    # blur rows into scratch 1, then columns into the cube face
                    # (a weight of 1 copies when there is no prefilter)
                    self._blur(scratch[0], fb_b, (1, 0), weights)
                    ctx.extra.attach_cube_face_color(fb_face.glo, moments.glo, face)
                    self._blur(scratch[1], fb_face, (0, 1), weights)

                casters.draw_cube(fb_a, depth, lv.view_proj, clear=clear, after_face=blur_face)
                release_framebuffer(self.ctx, fb_face)
            else:
                fb_a.use()
                fb_a.clear(*clear, depth=1.0)
                with casters.state():
                    casters.draw(lv.view_proj[0])
                fb_m = ctx.framebuffer(color_attachments=[moments])
                if blurred:
                    self._blur(scratch[0], fb_b, (1, 0), weights)
                    self._blur(scratch[1], fb_m, (0, 1), weights)
                else:
                    self._blur(scratch[0], fb_m, (1, 0), weights)
                release_framebuffer(self.ctx, fb_m)
            ctx.finish()
            ms = (time.perf_counter() - t0) * 1e3
        finally:
            release_framebuffer(self.ctx, fb_a)
            release_framebuffer(self.ctx, fb_b)
            if dummy is not None:
                dummy.release()
            for t in scratch:
                t.release()
            ctx.enable(moderngl.DEPTH_TEST)
        return depth, moments, ms

    def bind_moments(self, prog, moments, config: ShadowSettings, light) -> None:
        """Point the lighting program's moment sampler at ``moments`` and set the moment uniforms."""
        moments.use(UNIT_MOMENTS)
        self._set(prog, "moment_cube" if light.type == "point" else "moment_map", UNIT_MOMENTS)
        for k, v in moment_uniforms(config).items():
            self._set(prog, k, v)
