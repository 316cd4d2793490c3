"""Scenes of format 1: the model, the loaders and the scene library.

``load_scene("spot_cube")`` reads a library scene; ``load_scene("x.toml")``
reads a file, ``load_scene("x.glb")`` (or ``.gltf``) a glTF 2.0 scene
(:mod:`texval.scenes.gltf`, which also writes any scene as ``.glb``).
Importing this package is light: OpenImageIO and colour are imported only
when a scene is loaded, trimesh only when a scene names a mesh file
(boxes and spheres come from :mod:`texval.scenes.primitives`).
"""

from __future__ import annotations

import os
from pathlib import Path

from texval.errors import SceneError
from texval.scenes.model import (
    AREA_LIGHT_TYPES,
    DELTA_LIGHT_TYPES,
    AreaLight,
    Camera,
    DirectionalLight,
    DiskLight,
    Light,
    Material,
    Mesh,
    PointLight,
    RectLight,
    Scene,
    SceneObject,
    SphereLight,
    SpotLight,
    Texture,
    is_area_light,
)

__all__ = [
    "load_scene",
    "load_scene_file",
    "library_names",
    "library_path",
    "LIBRARY_DIR",
    "AREA_LIGHT_TYPES",
    "DELTA_LIGHT_TYPES",
    "AreaLight",
    "Camera",
    "DirectionalLight",
    "DiskLight",
    "Light",
    "Material",
    "Mesh",
    "PointLight",
    "RectLight",
    "Scene",
    "SceneObject",
    "SphereLight",
    "SpotLight",
    "Texture",
    "is_area_light",
]

LIBRARY_DIR = Path(__file__).resolve().parent / "library"


def library_names() -> list[str]:
    """Names of the library scenes, sorted."""
    return sorted(p.stem for p in LIBRARY_DIR.glob("*.toml"))


def library_path(name: str) -> Path:
    """The file of library scene ``name``; SceneError listing the names if none."""
    p = LIBRARY_DIR / f"{name}.toml"
    if not name or "/" in name or "\\" in name or not p.is_file():
        raise SceneError(name, "", f"no such library scene; library scenes: {', '.join(library_names())}")
    return p


GLTF_SUFFIXES = (".gltf", ".glb")


def load_scene_file(path: str | os.PathLike, *, camera=None, view_resolution=None) -> Scene:
    """Read a scene file: TOML (:func:`texval.scenes.loader.load_scene_file`)
    or, by its ``.gltf``/``.glb`` suffix, glTF 2.0
    (:func:`texval.scenes.gltf.read_gltf`, which takes ``camera`` and
    ``view_resolution``; for a TOML file they are an OptionError).

    A valid scene's model is kept in the cache (``scenes/`` under
    :func:`texval.reference.cache.cache_root`), keyed by the file's bytes,
    the loaders' own source and the ``camera``/``view_resolution``
    arguments, and reused while the file and every mesh, buffer and texture
    it names are unchanged (their SHA-256 is checked on every use). That
    saves triangulating again (and, for scenes with mesh files, importing
    trimesh, about 1.3 s) when a sweep is resumed. A glTF file's warnings are kept with it and logged
    again on every load. ``TEXVAL_SCENE_CACHE=0`` turns it off. Invalid
    scenes are never cached: they are refused on every load.
    """
    from texval.scenes import scene_cache

    is_gltf = Path(path).suffix.lower() in GLTF_SUFFIXES
    if is_gltf:
        from texval.scenes.gltf.read import parse_camera, parse_view_resolution

        options = {"camera": parse_camera(camera), "view_resolution": parse_view_resolution(view_resolution)}
    else:
        from texval.errors import OptionError

        if camera is not None:
            raise OptionError("--camera", f"applies to glTF scenes only, not to {path}")
        if view_resolution is not None:
            raise OptionError("--view-resolution", f"applies to glTF scenes only, not to {path}")
        options = None
    cached = scene_cache.get(path, options)
    if cached is not None:
        return cached
    if is_gltf:
        from texval.scenes.gltf.read import read_gltf

        scene, warnings = read_gltf(path, **options)
        scene_cache.put(path, scene, options, warnings)
        return scene
    from texval.scenes.loader import load_scene_file as _load

    scene = _load(path)
    scene_cache.put(path, scene)
    return scene


def load_scene(name_or_path: str | os.PathLike, *, camera=None, view_resolution=None) -> Scene:
    """Load a library scene by name (``"spot_cube"``) or a scene file by path
    (TOML, or glTF by the ``.gltf``/``.glb`` suffix; ``camera`` and
    ``view_resolution`` go to the glTF reader, see :func:`load_scene_file`).

    A library name wins over a file of the same name in the current
    directory; something that is neither raises SceneError listing the
    library names.
    """
    if not isinstance(name_or_path, Path):
        s = os.fspath(name_or_path)
        if s in library_names():
            return load_scene_file(library_path(s), camera=camera, view_resolution=view_resolution)
        p = Path(s)
    else:
        p = name_or_path
    if p.is_file():
        return load_scene_file(p, camera=camera, view_resolution=view_resolution)
    raise SceneError(
        str(name_or_path),
        "",
        f"neither a scene file nor a library scene; library scenes: {', '.join(library_names())}",
    )
