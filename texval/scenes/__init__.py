"""Scenes of format 1: the model, the loader and the scene library.

``load_scene("spot_cube")`` reads a library scene; ``load_scene("x.toml")``
reads a file. Importing this package is light: trimesh, OpenImageIO and
colour are imported only when a scene is loaded.
"""

from __future__ import annotations

import os
from pathlib import Path

from texval.errors import SceneError
from texval.scenes.model import (
    Camera,
    DirectionalLight,
    Light,
    Material,
    Mesh,
    PointLight,
    Scene,
    SceneObject,
    SpotLight,
    Texture,
)

__all__ = [
    "load_scene",
    "load_scene_file",
    "library_names",
    "library_path",
    "LIBRARY_DIR",
    "Camera",
    "DirectionalLight",
    "Light",
    "Material",
    "Mesh",
    "PointLight",
    "Scene",
    "SceneObject",
    "SpotLight",
    "Texture",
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


def load_scene_file(path: str | os.PathLike) -> Scene:
    """Read a scene file (see :func:`texval.scenes.loader.load_scene_file`).

    A valid scene's model is kept in the cache (``scenes/`` under
    :func:`texval.reference.cache.cache_root`), keyed by the file's bytes
    and the loader's own source, and reused while the file and every mesh
    and texture it names are unchanged (their SHA-256 is checked on every
    use). That saves triangulating again, and importing trimesh (about 2 s),
    when a sweep is resumed. ``TEXVAL_SCENE_CACHE=0`` turns it off. Invalid
    scenes are never cached: they are refused on every load.
    """
    from texval.scenes import scene_cache

    cached = scene_cache.get(path)
    if cached is not None:
        return cached
    from texval.scenes.loader import load_scene_file as _load

    scene = _load(path)
    scene_cache.put(path, scene)
    return scene


def load_scene(name_or_path: str | os.PathLike) -> Scene:
    """Load a library scene by name (``"spot_cube"``) or a scene file by path.

    A library name wins over a file of the same name in the current
    directory; something that is neither raises SceneError listing the
    library names.
    """
    if not isinstance(name_or_path, Path):
        s = os.fspath(name_or_path)
        if s in library_names():
            return load_scene_file(library_path(s))
        p = Path(s)
    else:
        p = name_or_path
    if p.is_file():
        return load_scene_file(p)
    raise SceneError(
        str(name_or_path),
        "",
        f"neither a scene file nor a library scene; library scenes: {', '.join(library_names())}",
    )
