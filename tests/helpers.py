"""Helpers shared by the tests (not fixtures): the forward renderer's settings as the tests build them."""

from __future__ import annotations


def ShadowMapConfig(**kw):  # noqa: N802 - reads like the config it mostly is
    """The forward renderer's settings: the shadow map's config and the opacity map's alpha test, combined.

    ``alpha_threshold`` and ``shadow_alpha`` go to
    :class:`~texval.techniques.opacity_map.config.OpacityMapConfig`, the
    rest to :class:`~texval.techniques.shadow_map.config.ShadowMapConfig`
    (each validates its own, naming the flag), as the session combines them.
    """
    from texval.techniques.session import raster_settings

    return raster_settings(**kw)


def build_result(scene, backend, config, ref, ras, lights) -> dict:
    """The shadow part of a result: ``settings`` as the backend reports them, the contract's ``lights`` entries, ``timing_ms``."""
    from texval.techniques.shadow_map.entry import light_entry
    from texval.techniques.shadow_map.evaluate import timing

    from texval import __version__

    return {"backend": backend, "settings": ras.meta.get("settings", config.to_dict()),
            "lights": [light_entry(scene, ref, ras, i) for i in lights], "timing_ms": timing(ref, ras),
            "versions": {"texval": __version__, **{k: ref.meta[k] for k in ("mitsuba", "drjit", "variant")},
                         **{k: v for k, v in ras.meta.get("versions", {}).items() if k == "three"}}}


def compare(scene, *, backend="moderngl", config=None, reflection=None, lightmap=None, reference_spp=None, **kw) -> dict:
    """:func:`texval.run.compare.compare` with the option groups given as the tests name them."""
    from texval.kit.options import Combined
    from texval.run.compare import compare as run_compare
    from texval.techniques.radiance import RadianceConfig

    configs = {}
    if config is not None:
        for part in (config.parts if isinstance(config, Combined) else (config,)):
            configs[type(part)] = part
    for c in (reflection, lightmap):
        if c is not None:
            configs[type(c)] = c
    if reference_spp is not None:
        configs[RadianceConfig] = RadianceConfig(reference_spp=reference_spp)
    return run_compare(scene, backend=backend, configs=configs, **kw)


def sweep(scene, out, *, progress=None, use_cache=True, backends=("moderngl",), light=None, **axes):
    """:func:`texval.run.sweep.sweep` of ``scene`` with axes given by field name: ``bias=(...)``, ``lightmap_resolution=(...)``."""
    from texval.run.sweep import sweep as run_sweep
    from texval.techniques.light_map.config import LightmapConfig
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig
    from texval.techniques.session import Session
    from texval.techniques.shadow_map.config import ShadowMapConfig as Shadow

    groups = {Shadow: {}, ReflectionConfig: {}, LightmapConfig: {}, RadianceConfig: {}}
    names = {"lightmap_resolution": (LightmapConfig, "resolution"), "lightmap_filter": (LightmapConfig, "filter"),
             "reflection": (ReflectionConfig, "method"), "cube_resolution": (ReflectionConfig, "cube_resolution"),
             "probe": (ReflectionConfig, "probe"), "reference_spp": (RadianceConfig, "reference_spp")}
    for k, v in axes.items():
        cls, field = names.get(k, (Shadow, k))
        groups[cls][field] = v
    with Session(scene, backends=backends, axes=groups, light=light, use_cache=use_cache) as s:
        return run_sweep(s, out, progress=progress)


def plate_scene_text(name: str, *, resolution: int, size=(0.8, 0.6), radiance: float = 10.0, height: float = 3.0,
                     albedo: float = 0.5) -> str:
    """The area-light plate scene: the floor seen from 1.2 m straight above; a plate at 1.5 m covers x < 0 (a
    penumbra across x = 0); a rect light parallel to the floor at ``height``, centred above the camera."""
    return f"""format = 1
name = "{name}"
[camera]
position = [0.0, 1.2, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov_y = 60.0
resolution = [{resolution}, {resolution}]
[[lights]]
type = "rect"
position = [0.0, {height}, 0.0]
look_at = [0.0, 0.0, 0.0]
size = [{size[0]}, {size[1]}]
radiance = [{radiance}, {radiance}, {radiance}]
[materials.grey]
type = "diffuse"
albedo = [{albedo}, {albedo}, {albedo}]
[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "grey"
[[objects]]
shape = "box"
size = [3.0, 0.02, 3.0]
translate = [-1.5, 1.5, 0.0]
material = "grey"
"""


def tap_pass(renderer, scene, config, light=0):
    """(shadow (H,W,4), taps (H,W,K), light view, G-buffer ids, camera-relative positions, interpolated normals)."""
    lt = scene.lights[light]
    gpos, gnrm, gid, _ = renderer.gbuffer(scene, config)
    lv = renderer.fit(scene, lt, config, gpos, gnrm, gid)
    tex, _ = renderer.depth_pass(scene, lt, lv, config)
    try:
        shadow, taps = renderer.light_pass(scene, lt, lv, tex, config, taps=True)
    finally:
        tex.release()
    return shadow, taps, lv, gid, gpos, gnrm


def page_backend_missing(backend: str) -> str | None:
    """Why the page backend ``backend`` (``threejs`` or ``babylon``) cannot run here (its one-line
    ``EnvironmentMissing`` message: no Chromium, or the npm package missing or stale), or None when it can."""
    from texval.errors import EnvironmentMissing

    if backend == "threejs":
        from texval.rasterized.threejs.session import find_chromium, find_three as find_package
    else:
        from texval.rasterized.babylon.session import find_babylon as find_package, find_chromium
    try:
        find_chromium()
        find_package()
    except EnvironmentMissing as exc:
        return str(exc)
    return None
