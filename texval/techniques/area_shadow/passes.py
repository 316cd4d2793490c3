"""Raster shadows of area lights in moderngl: hard from the centre, PCSS, and the average of N maps.

Built on the forward renderer's public API only (``gbuffer``, ``depth_pass``,
``light_pass``, ``register_program``, ``program``, ``buffers``,
``framebuffer``, ``draw``, ``set``, ``set_opacity``, ``read``); the GLSL is
``glsl/area.frag`` of this folder. The code lives with the technique rather
than in ``texval/rasterized/`` so that the technique is one folder.

The maps (:func:`fit_area_view`)
    A perspective depth map whose apex is a point on the light's plane and
    whose axis is the light's emitting normal z, with the map's axes along
    the light's local x and y. The field of view is fitted to the receivers
    the camera sees (diffuse or glossy surfaces in front of the light's
    plane that face it, from the G-buffer) grown by the light's half extents,
    so one fit serves every point of the light: a map from any point of the
    light contains every visible receiver, and so every caster between them
    and that point. The half angle is capped at the config's
    ``map_half_angle_max`` (a wider map spends its texels on grazing
    receivers); receivers beyond it are outside the map, where V = 1.
    Depth w is along z; ``near`` is the nearest caster or receiver in front
    of the plane (it is also PCSS's search plane), ``far`` the farthest
    receiver. Each map is the forward renderer's spot depth pass (the
    ``--resolution``, ``--slope-bias``, ``--depth-format``, cull and alpha
    settings apply).
hard (``--filter none|pcf3|pcf5|hw|depth-bilinear``)
    The map from the light's centre, looked up by the forward renderer's
    lighting pass with a spot-light proxy there (:class:`ProxySpot`): the
    baseline every engine starts from.
``pcss``
    Fernando's percentage-closer soft shadows (``glsl/area.frag``, MODE 0)
    on the centre's map, tap counts and pattern from the config; the
    light's shape, not a square, is the search region and the kernel.
``accumulate``
    N maps from stratified points on the light
    (:func:`texval.scenes.area.jittered_grid` mapped by the light's own
    ``sample_area``), each looked up with the accumulate filter and added
    by blending over a depth pre-pass (MODE 1 and 2), read back once. With
    the config's ``accumulate_weights`` ``geometry`` (the default) each
    map's V_j is weighted per pixel by its point's geometry term G_j toward
    the receiver, V = sum G_j V_j / sum G_j (V*'s own weights); ``equal``
    is the plain mean. The taps compare with the bias mode of
    :func:`tap_bias_mode` (receiver-plane by default), so V tends to V* as
    N grows, up to the maps' texels.
Bias modes (``pcss`` and ``accumulate``)
    ``--bias-mode receiver-plane`` or ``adaptive``: each tap is compared
    with the receiver plane's depth at the centre of the texel it reads
    (``bias_modes.glsl`` of :mod:`texval.rasterized.bias_modes`, included
    in ``area.frag`` with the map as a spot map), plus ``--bias``.

Shading (``render_area(..., shading=True)``, untimed)
    U, the technique's unshadowed radiance of the light toward the camera
    (the radiance split of :func:`texval.techniques.area_shadow.metrics.radiance_split`):
    the forward renderer's lighting pass with the spot proxy at a point of
    the light (its BRDF, intensity L_e A) times cos(theta_light) of that
    point toward the pixel (a one-sided flat emitter's intensity is
    L_e A cos(theta_light); the spot proxy has no such falloff, so the factor
    is applied to the read-back, per pixel, from the G-buffer's positions),
    over the light's whole front half-space (the proxy's cone is opened to
    90 degrees: the maps' cap limits the shadows, not the light).
    Hard maps and ``pcss``: one point, the centre (the point-light
    stand-in). ``accumulate``: the mean over its N points (an estimate of
    the light's integral uniform by area, so U converges to the
    reference's U* as N grows).

Timing (``technique``): the G-buffer pass the fit reads, the depth passes,
the lighting passes and the one read-back, as a renderer using the
technique pays them (after ``ctx.finish()``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from texval.conventions import look_at_matrix, perspective_matrix
from texval.rasterized.lightspace import DEPTH_MARGIN, NEAR_RATIO, LightView

#: The package whose ``glsl`` folder holds this technique's shaders.
PACKAGE = "texval.techniques.area_shadow"
#: Cutoff (degrees) of the spot proxy of :func:`stand_in_radiance`: the light's whole front half-space.
HEMISPHERE_CUTOFF = 90.0
#: MODE define of area.frag.
MODES = {"pcss": 0, "accumulate": 1, "depth": 2}
#: WEIGHTS define of area.frag (``AreaShadowConfig.accumulate_weights``).
WEIGHT_CODES = {"equal": 0, "geometry": 1}
#: PCSS under ``--bias-mode constant`` with ``pcss_receiver_plane``: a tap's ray closer than this |cos| to the
#: receiver's tangent plane meets it too far away, and the tap is compared with the receiver's own depth.
TAP_RAY_MIN_COS = 1e-6


def tap_bias_mode(settings, area_cfg) -> str:
    """The bias mode of the soft filters' taps (:mod:`texval.rasterized.bias_modes`).

    ``--bias-mode`` when it is ``receiver-plane`` or ``adaptive``; under
    ``constant``, ``accumulate`` takes ``receiver-plane`` when the config's
    ``accumulate_receiver_plane`` is on (its default), so that acne on
    receivers lit at grazing angles does not hold its error above the
    reference's as N grows; PCSS keeps its own ``pcss_receiver_plane``
    rule (the tap's ray against the tangent plane) under ``constant``.
    """
    mode = settings.bias_mode
    if settings.filter == "accumulate" and mode == "constant" and area_cfg.accumulate_receiver_plane:
        return "receiver-plane"
    return mode


def _bias_defines(mode: str) -> dict:
    from texval.rasterized.bias_modes import BIAS_MODE_CODES

    return {} if mode == "constant" else {"BIAS_MODE": BIAS_MODE_CODES[mode]}


def _set_bias_uniforms(renderer, prog, lv, settings, mode: str) -> None:
    from texval.rasterized.bias_modes import bias_uniforms

    if mode != "constant":
        for k, v in bias_uniforms(lv, settings.with_(bias_mode=mode)).items():
            renderer.set(prog, k, v)


@dataclass(frozen=True, eq=False)
class ProxySpot:
    """What the forward renderer's passes read of a spot light, standing at a point of an area light.

    ``intensity`` (W/sr) is the light's radiance times its area: the
    radiance of the lighting pass's second output is a point-light
    approximation, used for previews only (V is what is scored).
    """

    position: np.ndarray
    axis: np.ndarray
    cutoff: float
    intensity: np.ndarray
    casts_shadows: bool = True
    type: str = "spot"


def light_offsets(light, u) -> np.ndarray:
    """Points ``u`` of [0, 1)^2 on the light's shape (its own ``sample_area``), as (x, y) metres from its centre."""
    pts, _, _ = light.sample_area(np.asarray(u, np.float64))
    x, y, _ = light.frame()
    d = pts - np.asarray(light.position, np.float64)
    return np.stack([d @ x, d @ y], axis=1)


def half_extents(light) -> tuple[float, float]:
    """Half the light's extent along its local x and y."""
    if light.type == "rect":
        return float(light.size[0]) / 2, float(light.size[1]) / 2
    return float(light.radius), float(light.radius)


def pattern(kind: str, n: int, seed: int) -> np.ndarray:
    """``n`` points of [0, 1)^2: ``grid`` cell centres or ``jittered`` (one per cell) of the a x b grid of n cells."""
    from texval.scenes.area import grid_shape, jittered_grid

    if kind == "jittered":
        return jittered_grid(n, np.random.default_rng(seed))
    a, b = grid_shape(n)
    k = np.arange(a * b)
    return np.stack([(k % a + 0.5) / a, (k // a + 0.5) / b], axis=1)


def receiver_points(scene, light, gpos, gnrm, gid) -> np.ndarray:
    """Camera-relative visible receiver points in front of the light's plane that face its centre."""
    origin = scene.camera.position
    x, y, z = light.frame()
    c = np.asarray(light.position, np.float64) - origin
    receiving = scene.receiver_objects()
    valid = (gid >= 0) & receiving[np.clip(gid, 0, max(len(receiving) - 1, 0))]
    p = gpos[valid].astype(np.float64)
    n = gnrm[valid].astype(np.float64)
    front = ((p - c) @ z > 0) & (np.einsum("ij,ij->i", n, c - p) > 0)
    return p[front]


def fit_area_view(scene, light, receivers, resolution: int, apex=None, *, caster_vertices=None,
                  max_half_angle: float = 75.0) -> LightView:
    """The map of the module docstring, its apex at ``apex`` (camera-relative; default the light's centre).

    Parameters
    ----------
    receivers : ndarray, shape (M, 3)
        Camera-relative receiver points (:func:`receiver_points`).
    caster_vertices : ndarray, shape (K, 3), optional
        Camera-relative vertices of the casters (default: the scene's).
    max_half_angle : float
        Cap of the half field of view, degrees (``map_half_angle_max``).
    """
    origin = scene.camera.position
    x, y, z = light.frame()
    c = np.asarray(light.position, np.float64) - origin
    pos = c if apex is None else np.asarray(apex, np.float64)
    if caster_vertices is None:
        casters = [o for o in scene.objects if o.casts_shadows]
        caster_vertices = (np.concatenate([o.mesh.vertices for o in casters]) - origin) if casters else np.zeros((0, 3))
    hx, hy = half_extents(light)
    if len(receivers) == 0:
        receivers = caster_vertices
    d = receivers - c
    depth = d @ z
    keep = depth > 1e-6
    d, depth = d[keep], depth[keep]
    t_max = float(np.tan(np.radians(max_half_angle)))
    t = np.maximum((np.abs(d @ x) + hx) / depth, (np.abs(d @ y) + hy) / depth) if depth.size else np.zeros(0)
    inside = t <= t_max  # receivers beyond the cap are outside the map (lit: no shadow information)
    if not inside.any():
        tan_half, far = t_max, 1.0
    else:
        tan_half = min(float(t[inside].max()) * (1.0 + 2.0 / max(resolution, 1)), t_max)  # a texel of margin on each side
        far = float(depth[inside].max()) * (1 + DEPTH_MARGIN)
    cd = (caster_vertices - c) @ z
    cand = np.concatenate([cd[cd > 1e-6], depth[inside]])
    near = max(float(cand.min()) * (1 - DEPTH_MARGIN) if cand.size else far / NEAR_RATIO, far / NEAR_RATIO)
    view = look_at_matrix(pos, pos + z, y)
    proj = perspective_matrix(2.0 * float(np.degrees(np.arctan(tan_half))), 1.0, near, far)
    return LightView("spot", (proj @ view)[None], near, far, pos, z, tan_half=tan_half)


def proxy(light, lv: LightView) -> ProxySpot:
    """The spot proxy at the map's apex (its cone holds the whole square map)."""
    cutoff = float(np.degrees(np.arctan(lv.tan_half * np.sqrt(2.0))))
    return ProxySpot(lv.position, lv.axis, cutoff, np.asarray(light.radiance, np.float64) * light.area)


def _finish_ms(ctx, t0) -> float:
    ctx.finish()
    return (time.perf_counter() - t0) * 1e3


def _program(renderer, **defines):
    renderer.register_program("area", "area.vert", "area.frag", PACKAGE)  # idempotent
    return renderer.program("area", **defines)


def _bind(renderer, prog, scene, light, lv: LightView, tex, settings, view_proj):
    """The depth sampler (unit 0; returned for release) and the uniforms every mode reads."""
    import moderngl

    ctx = renderer.ctx
    s = ctx.sampler(texture=tex, filter=(moderngl.NEAREST, moderngl.NEAREST), repeat_x=False, repeat_y=False)
    s.use(0)
    x, y, _ = light.frame()
    c = np.asarray(light.position, np.float64) - scene.camera.position
    for name, v in (("depth_nearest", 0), ("opacity_tex", 5), ("view_proj", np.asarray(view_proj, np.float64).T),
                    ("light_vp", lv.view_proj[0].T), ("light_pos", lv.position.astype(np.float32)),
                    ("light_axis", lv.axis.astype(np.float32)), ("light_x", x.astype(np.float32)), ("light_y", y.astype(np.float32)),
                    ("light_centre", c.astype(np.float32)), ("near", float(lv.near)), ("far", float(lv.far)),
                    ("tan_half", float(lv.tan_half)), ("resolution", float(settings.resolution)), ("bias", float(settings.bias)),
                    ("normal_offset", float(settings.normal_offset)), ("alpha_threshold", float(settings.alpha_threshold))):
        renderer.set(prog, name, v)
    return s


def _per_object(renderer, scene, textures):
    def per_object(p, o):
        renderer.set_opacity(p, scene.material_of(o), textures)

    return per_object


def stand_in_radiance(renderer, scene, light, lv: LightView, tex, settings, gpos) -> np.ndarray:
    """(H, W, 3) float32: the unshadowed radiance of a Lambertian emitter point at ``lv``'s apex (module docstring, Shading)."""
    # the whole front half-space (cutoff 90 degrees), not the map's cone: the map's cap limits shadows, not light
    front = ProxySpot(lv.position, lv.axis, HEMISPHERE_CUTOFF, np.asarray(light.radiance, np.float64) * light.area)
    _, rad = renderer.light_pass(scene, front, lv, tex, settings.with_(filter="none", bias_mode="constant"))
    d = gpos.astype(np.float64) - lv.position
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_l = np.maximum((d @ lv.axis) / np.linalg.norm(d, axis=-1), 0.0)
    return (rad[..., :3] * np.nan_to_num(cos_l)[..., None]).astype(np.float32)


def render_area(renderer, scene, index: int, settings, area_cfg, *, shading: bool = False) -> dict:
    """One area light's raster visibility with ``settings.filter`` (see the module docstring).

    Parameters
    ----------
    renderer : texval.rasterized.shadows.ForwardRenderer
    settings : ShadowSettings
        The forward renderer's settings (``filter``, ``resolution``, ``bias``, ...).
    area_cfg : AreaShadowConfig

    Returns
    -------
    dict
        ``visibility`` (H, W) float32 (NaN where the camera sees nothing),
        ``texel_world`` (H, W) of the centre's map, ``blocker_depth`` (PCSS:
        the mean blocker depth w_b, NaN where no blocker was found),
        ``timing_ms`` (``gbuffer``, ``depth``, ``lighting``, ``technique``),
        ``settings`` (what was used: the tap patterns, the map's fit), and
        with ``shading`` ``unshadowed`` (H, W, 3) float32, U (module
        docstring; NaN where the camera sees nothing) and ``shading_ms``,
        the time of its passes (outside ``timing_ms``).
    """
    import moderngl

    from texval.rasterized.shadows import camera_view_proj

    ctx = renderer.ctx
    light = scene.lights[index]
    w, h = scene.camera.width, scene.camera.height
    filt = settings.filter
    ctx.finish()
    t0 = time.perf_counter()
    gpos, gnrm, gid, _ = renderer.gbuffer(scene, settings)
    gbuffer_ms = _finish_ms(ctx, t0)
    valid = gid >= 0
    rec = receiver_points(scene, light, gpos, gnrm, gid)
    lv = fit_area_view(scene, light, rec, settings.resolution, max_half_angle=area_cfg.map_half_angle_max)
    used = {"map_half_angle_deg": float(np.degrees(np.arctan(lv.tan_half))), "map_near": float(lv.near),
            "map_far": float(lv.far)}
    vp = camera_view_proj(scene)
    objs, textures = renderer.buffers(scene)
    blocker = None
    if filt == "accumulate":
        from texval.scenes.area import jittered_grid

        n = area_cfg.light_samples
        u = jittered_grid(n, np.random.default_rng(area_cfg.light_sample_seed))
        offs = light_offsets(light, u)
        x, y, _ = light.frame()
        k = {"none": 1, "pcf3": 3, "pcf5": 5}[area_cfg.accumulate_filter]
        fbo = renderer.framebuffer(w, h, 1)
        prog_depth = _program(renderer, MODE=MODES["depth"], PCF_K=1)
        mode = tap_bias_mode(settings, area_cfg)
        prog = _program(renderer, MODE=MODES["accumulate"], PCF_K=k, WEIGHTS=WEIGHT_CODES[area_cfg.accumulate_weights],
                        **_bias_defines(mode))
        depth_ms = light_ms = 0.0
        U_sum = shading_ms = 0.0
        # the depth pre-pass: the blended passes then add only the visible surface (depth test <=, no writes)
        t1 = time.perf_counter()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        dummy = ctx.depth_texture((1, 1))
        s = _bind(renderer, prog_depth, scene, light, lv, dummy, settings, vp)
        renderer.draw(prog_depth, objs, _per_object(renderer, scene, textures))
        s.release()
        dummy.release()
        light_ms += _finish_ms(ctx, t1)
        for j in range(n):
            apex = lv.position + offs[j, 0] * x + offs[j, 1] * y
            lvj = LightView("spot", _translated(lv, apex), lv.near, lv.far, apex, lv.axis, tan_half=lv.tan_half)
            tex, ms = renderer.depth_pass(scene, proxy(light, lvj), lvj, settings)
            depth_ms += ms
            t1 = time.perf_counter()
            fbo.use()
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<="
            fbo.depth_mask = False
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE, moderngl.ONE
            s = _bind(renderer, prog, scene, light, lvj, tex, settings, vp)
            renderer.set(prog, "weight", 1.0 / n)
            _set_bias_uniforms(renderer, prog, lvj, settings, mode)
            renderer.draw(prog, objs, _per_object(renderer, scene, textures))
            s.release()
            ctx.disable(moderngl.BLEND)
            fbo.depth_mask = True
            ctx.depth_func = "<"
            light_ms += _finish_ms(ctx, t1)
            if shading:
                t1 = time.perf_counter()
                U_sum = U_sum + stand_in_radiance(renderer, scene, light, lvj, tex, settings, gpos)
                shading_ms += (time.perf_counter() - t1) * 1e3
            tex.release()
        U = U_sum / n if shading else None
        t1 = time.perf_counter()
        out = renderer.read(fbo, h, w)
        light_ms += _finish_ms(ctx, t1)
        # sum G V / sum G (geometry weights), the equal-weight mean where no point's G reaches the pixel
        g = out[..., 1]
        V = np.where(g > 0, out[..., 0] / np.where(g > 0, g, 1.0), out[..., 2])
        used.update(light_samples=n, accumulate_filter=area_cfg.accumulate_filter, light_sample_seed=area_cfg.light_sample_seed,
                    accumulate_weights=area_cfg.accumulate_weights, tap_bias_mode=mode, bias=float(settings.bias))
    else:
        tex, depth_ms = renderer.depth_pass(scene, proxy(light, lv), lv, settings)
        t1 = time.perf_counter()
        if filt == "pcss":
            nb, nf = area_cfg.pcss_blocker_taps, area_cfg.pcss_filter_taps
            mode = tap_bias_mode(settings, area_cfg)
            prog = _program(renderer, MODE=MODES["pcss"], N_BLOCKER=nb, N_FILTER=nf, PCF_K=1, **_bias_defines(mode))
            fbo = renderer.framebuffer(w, h, 1)
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.CULL_FACE)
            s = _bind(renderer, prog, scene, light, lv, tex, settings, vp)
            seed = area_cfg.light_sample_seed
            renderer.set(prog, "receiver_plane", bool(area_cfg.pcss_receiver_plane))
            renderer.set(prog, "tap_ray_min_cos", TAP_RAY_MIN_COS)
            _set_bias_uniforms(renderer, prog, lv, settings, mode)
            renderer.set(prog, "blocker_offsets", light_offsets(light, pattern(area_cfg.pcss_pattern, nb, seed)))
            renderer.set(prog, "filter_offsets", light_offsets(light, pattern(area_cfg.pcss_pattern, nf, seed + 1)))
            renderer.draw(prog, objs, _per_object(renderer, scene, textures))
            s.release()
            out = renderer.read(fbo, h, w)
            V = out[..., 0]
            blocker = np.where(valid & (out[..., 2] > 0), out[..., 2], np.nan).astype(np.float32)
            used.update(pcss_blocker_taps=nb, pcss_filter_taps=nf, pcss_pattern=area_cfg.pcss_pattern,
                        pcss_receiver_plane=area_cfg.pcss_receiver_plane, tap_bias_mode=mode, bias=float(settings.bias),
                        pcss_tap_ray_min_cos=TAP_RAY_MIN_COS, pcss_search_plane="near", light_sample_seed=seed)
        else:
            shadow, _ = renderer.light_pass(scene, proxy(light, lv), lv, tex, settings)
            V = shadow[..., 0]
        light_ms = _finish_ms(ctx, t1)
        t1 = time.perf_counter()
        U = stand_in_radiance(renderer, scene, light, lv, tex, settings, gpos) if shading else None
        shading_ms = (time.perf_counter() - t1) * 1e3 if shading else 0.0
        tex.release()
    texel = np.where(valid, lv.texel_world(gpos.astype(np.float64), settings.resolution), np.nan).astype(np.float32)
    return {
        "visibility": np.where(valid, V, np.nan).astype(np.float32),
        "texel_world": texel,
        "blocker_depth": blocker,
        "timing_ms": {"gbuffer": gbuffer_ms, "depth": depth_ms, "lighting": light_ms,
                      "technique": gbuffer_ms + depth_ms + light_ms},
        "settings": used,
        **({"unshadowed": np.where(valid[..., None], U, np.nan).astype(np.float32), "shading_ms": shading_ms}
           if shading else {}),
    }


def _translated(lv: LightView, apex) -> np.ndarray:
    """The view-projection of ``lv`` with its apex moved to ``apex`` (same axes and frustum)."""
    t = np.eye(4)
    t[:3, 3] = lv.position - np.asarray(apex, np.float64)
    return (lv.view_proj[0] @ t)[None]
