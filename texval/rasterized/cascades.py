"""Cascaded shadow maps for directional lights (``config.cascades`` > 1).

Fits
    :func:`texval.rasterized.lightspace.fit_cascades`: the camera's view
    range [near, far] (the scene camera's clip distances, the shadow
    distance) is split by ``config.split`` and each slice gets an
    orthographic map of ``config.resolution`` texels, fitted ``tight`` or
    ``stable`` (the section comment in :mod:`texval.rasterized.lightspace`
    gives the formulas).
Depth pass
    The N maps are tiles of one depth atlas of min(N, 4) x ceil(N / 4)
    tiles (cascade k at tile (k mod 4, k div 4)): each cascade is drawn into
    its tile's viewport with its own view-projection, with
    ``config.slope_bias`` as polygon offset, by the single map's
    :class:`texval.rasterized.depth_pass.CasterPass`.
Lookup (``cascades.glsl``)
    The receiver's cascade is the slice holding its view depth (distance
    along the camera's forward axis). Its map is looked up like the single
    map (``none``, ``pcf3``/``pcf5`` with taps clamped to the tile, ``hw``
    as a 2 x 2 bilinear compare done by hand within the tile, since the
    sampler's filter would cross into the neighbouring tile). With
    ``cascade_blend`` W > 0 the last W of each slice's view-depth range is
    cross-faded linearly into the next cascade's V.
Bias
    ``cascade_bias = scaled``: cascade k compares ``w - w' <= bias s_k``
    with s_k = texel_k / texel_0 (``bias`` is the first cascade's);
    ``constant``: s_k = 1. The per-tap output (``TAPS_OUT``) is
    ``(w - w'_i) / s_k``, so a tap is lit exactly when it is <= ``bias`` and
    the sweep's one-pass bias axis holds for every cascade (with W = 0: a
    blended pixel mixes two cascades, which one set of taps cannot tell).
Outputs
    ``LightFrame.extra["cascade_index"]`` (int8 per pixel, -1 where nothing
    is seen), ``extra["cascade_views"]`` (the N LightViews),
    ``extra["cascade_splits"]`` (the N + 1 view depths), and
    ``texel_world`` per pixel from the pixel's cascade.
"""

from __future__ import annotations

import time

import numpy as np

from texval.rasterized.lightspace import MAX_CASCADES, camera_basis, fit_cascades
from texval.rasterized.depth_pass import CasterPass, depth_texture
from texval.rasterized.gl import release_framebuffer


def atlas_layout(n: int, resolution: int):
    """(width, height) of the atlas and the texel offset (x, y) of each of ``n`` tiles."""
    cols = min(n, 4)
    rows = -(-n // 4)
    tiles = [((k % 4) * resolution, (k // 4) * resolution) for k in range(n)]
    return (cols * resolution, rows * resolution), tiles


def bias_scales(views, config) -> np.ndarray:
    """s_k of each cascade: texel_k / texel_0 (``scaled``) or 1 (``constant``)."""
    if config.cascade_bias == "constant":
        return np.ones(len(views))
    t = np.array([v.window for v in views])
    return t / t[0]


class CascadedMaps:
    """The cascaded-map passes of :class:`texval.rasterized.shadows.ShadowRenderer` (a mixin)."""

    def fit_cascades(self, scene, light, config):
        """(splits (N + 1,), list of N LightViews) for a directional light."""
        allv, cv = self._vertices(scene)
        return fit_cascades(light, scene.camera, config.cascades, config.split, config.cascade_fit, cv, allv, config.resolution)

    def cascade_pass(self, scene, light, views, config):
        """Render every cascade into its tile of one depth atlas; returns (atlas depth texture, milliseconds).

        The casters are drawn by :class:`texval.rasterized.depth_pass.CasterPass`, as for the single map.
        """
        ctx = self.ctx
        R = config.resolution
        (aw, ah), tiles = atlas_layout(len(views), R)
        tex = depth_texture(ctx, (aw, ah), config.depth_format)
        ctx.finish()
        t0 = time.perf_counter()
        casters = CasterPass(self, scene, light, config)
        fbo = ctx.framebuffer(depth_attachment=tex)
        fbo.use()
        fbo.clear(depth=1.0)
        with casters.state():
            for lv, (x, y) in zip(views, tiles):
                fbo.viewport = (x, y, R, R)
                ctx.viewport = (x, y, R, R)
                casters.draw(lv.view_proj[0])
        release_framebuffer(self.ctx, fbo)
        ctx.finish()
        return tex, (time.perf_counter() - t0) * 1e3

    def bind_cascades(self, prog, scene, splits, views, config) -> None:
        """The uniforms of cascades.glsl."""
        n = len(views)
        vps = np.zeros((MAX_CASCADES, 4, 4), np.float32)
        vps[:n] = np.stack([v.view_proj[0].T for v in views])
        prog["cascade_vp"].write(vps.tobytes())
        sp = np.zeros(MAX_CASCADES + 1, np.float32)
        sp[: n + 1] = splits
        prog["cascade_split"].write(sp.tobytes())
        for name, vals in (("cascade_near", [v.near for v in views]), ("cascade_far", [v.far for v in views]),
                           ("cascade_window", [v.window for v in views]), ("cascade_bias_scale", bias_scales(views, config))):
            a = np.ones(MAX_CASCADES, np.float32)
            a[:n] = vals
            if name in prog:
                prog[name].write(a.tobytes())
        _, tiles = atlas_layout(n, config.resolution)
        t = np.zeros((MAX_CASCADES, 2), np.int32)
        t[:n] = tiles
        if "cascade_tile" in prog:
            prog["cascade_tile"].write(t.tobytes())
        f, _, _ = camera_basis(scene.camera)
        self._set(prog, "view_forward", f.astype(np.float32))
        self._set(prog, "cascade_blend", float(config.cascade_blend))
