"""The scene model shared by every backend.

A :class:`Scene` is a tree of frozen dataclasses holding numpy data (never GPU
handles or Mitsuba objects). Geometry is already triangulated and in world
space, in float64, so that every backend consumes the same triangles. Each
backend has one pure converter from this model (see
:func:`texval.reference.convert.to_mitsuba_dict` and
:mod:`texval.rasterized.convert`).

Conventions (scene format 1): right-handed world, +y up, metres, degrees,
linear RGB. Arrays are made read-only on construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Union

import numpy as np

from texval.scenes.geometry import meshes_box


def _ro(a, dtype=np.float64) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Camera:
    """Pinhole camera.

    Attributes
    ----------
    position, look_at, up : ndarray, shape (3,), float64
        Eye point, target and up vector in world space (metres).
    fov_y : float
        Full vertical field of view in degrees.
    resolution : tuple of int
        ``(width, height)`` in pixels.
    near, far : float
        Clip distances in metres (fitted to the scene bounds when the file
        leaves them out).
    """

    position: np.ndarray
    look_at: np.ndarray
    up: np.ndarray
    fov_y: float
    resolution: tuple[int, int]
    near: float
    far: float

    def __post_init__(self):
        for k in ("position", "look_at", "up"):
            object.__setattr__(self, k, _ro(getattr(self, k)))

    @property
    def width(self) -> int:
        return int(self.resolution[0])

    @property
    def height(self) -> int:
        return int(self.resolution[1])

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Orthonormal camera basis ``(right, true_up, forward)`` in float64."""
        f = self.look_at - self.position
        f = f / np.linalg.norm(f)
        r = np.cross(f, self.up)
        r = r / np.linalg.norm(r)
        u = np.cross(r, f)
        return r, u, f


@dataclass(frozen=True, eq=False)
class SpotLight:
    """Spot light with a hard-edged cone of half-angle ``cutoff`` degrees.

    ``inner_cutoff`` (degrees or None) records a glTF spot's
    ``innerConeAngle``; it is informational only: the cone stays hard at
    ``cutoff`` in every backend (scene format 1).
    """

    position: np.ndarray
    look_at: np.ndarray
    cutoff: float
    intensity: np.ndarray  # W/sr, shape (3,)
    casts_shadows: bool = True
    inner_cutoff: float | None = None
    type: str = field(default="spot", init=False)

    def __post_init__(self):
        for k in ("position", "look_at", "intensity"):
            object.__setattr__(self, k, _ro(getattr(self, k)))

    @property
    def axis(self) -> np.ndarray:
        a = self.look_at - self.position
        return a / np.linalg.norm(a)


@dataclass(frozen=True, eq=False)
class PointLight:
    """Isotropic point light, radiant intensity in W/sr."""

    position: np.ndarray
    intensity: np.ndarray
    casts_shadows: bool = True
    type: str = field(default="point", init=False)

    def __post_init__(self):
        for k in ("position", "intensity"):
            object.__setattr__(self, k, _ro(getattr(self, k)))


@dataclass(frozen=True, eq=False)
class DirectionalLight:
    """Directional light; ``direction`` is the (unit) way the light travels."""

    direction: np.ndarray
    irradiance: np.ndarray  # W/m^2 at normal incidence
    casts_shadows: bool = True
    type: str = field(default="directional", init=False)

    def __post_init__(self):
        d = np.asarray(self.direction, dtype=np.float64)
        object.__setattr__(self, "direction", _ro(d / np.linalg.norm(d)))
        object.__setattr__(self, "irradiance", _ro(self.irradiance))


class AreaLight:
    """Methods shared by the area lights (:class:`RectLight`, :class:`DiskLight`, :class:`SphereLight`).

    One class per shape, like the delta lights, so that each has exactly
    the keys of its format-1 type (a disk has no ``size``, a sphere no
    ``look_at``) and code can switch on ``light.type`` or
    ``isinstance(light, AreaLight)``. Geometry lives in
    :mod:`texval.scenes.area`: the local frame, the tessellated emitter
    mesh (the same triangles for every backend) and area sampling.
    ``radiance`` is W/(m^2 sr), 3 floats; ``rect`` and ``disk`` emit from
    the side that faces ``look_at`` only, a sphere outwards.
    """

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The light's local frame ``(x, y, z)`` (:func:`texval.scenes.area.local_frame`; a sphere: world axes)."""
        from texval.scenes.area import local_frame

        if self.type == "sphere":
            return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
        return local_frame(self.position, self.look_at)

    def mesh(self) -> "Mesh":
        """The tessellated emitter, world space (:func:`texval.scenes.area.light_mesh`)."""
        from texval.scenes.area import light_mesh

        return light_mesh(self, Mesh)

    def sample_area(self, u):
        """Points uniform by area on the exact shape: ``(points, normals, pdf)`` (:func:`texval.scenes.area.sample_area`)."""
        from texval.scenes.area import sample_area

        return sample_area(self, u)


@dataclass(frozen=True, eq=False)
class RectLight(AreaLight):
    """One-sided rectangle centred at ``position``, emitting toward ``look_at``;
    ``size`` = [w, h] metres along the local x and y (see :class:`AreaLight`)."""

    position: np.ndarray
    look_at: np.ndarray
    size: np.ndarray  # (2,) metres
    radiance: np.ndarray  # W/(m^2 sr), shape (3,)
    casts_shadows: bool = True
    type: str = field(default="rect", init=False)

    def __post_init__(self):
        for k in ("position", "look_at", "size", "radiance"):
            object.__setattr__(self, k, _ro(getattr(self, k)))

    @property
    def area(self) -> float:
        return float(self.size[0] * self.size[1])


@dataclass(frozen=True, eq=False)
class DiskLight(AreaLight):
    """One-sided disk of ``radius`` centred at ``position``, emitting toward ``look_at`` (see :class:`AreaLight`)."""

    position: np.ndarray
    look_at: np.ndarray
    radius: float
    radiance: np.ndarray
    casts_shadows: bool = True
    type: str = field(default="disk", init=False)

    def __post_init__(self):
        for k in ("position", "look_at", "radiance"):
            object.__setattr__(self, k, _ro(getattr(self, k)))

    @property
    def area(self) -> float:
        return float(np.pi * self.radius**2)


@dataclass(frozen=True, eq=False)
class SphereLight(AreaLight):
    """Sphere of ``radius`` centred at ``position``, emitting outwards (see :class:`AreaLight`)."""

    position: np.ndarray
    radius: float
    radiance: np.ndarray
    casts_shadows: bool = True
    type: str = field(default="sphere", init=False)

    def __post_init__(self):
        for k in ("position", "radiance"):
            object.__setattr__(self, k, _ro(getattr(self, k)))

    @property
    def area(self) -> float:
        return float(4.0 * np.pi * self.radius**2)


Light = Union[SpotLight, PointLight, DirectionalLight, RectLight, DiskLight, SphereLight]

#: Light types of scene format 1 that are points or directions (no extent).
DELTA_LIGHT_TYPES = ("spot", "point", "directional")

#: Light types of scene format 1 with an emitting surface.
AREA_LIGHT_TYPES = ("rect", "disk", "sphere")


def is_area_light(light) -> bool:
    """Whether ``light`` is an area light (``rect``, ``disk`` or ``sphere``)."""
    return isinstance(light, AreaLight)


@dataclass(frozen=True, eq=False)
class Texture:
    """An image texture.

    Attributes
    ----------
    path : Path
        Absolute path of the image file.
    data : ndarray, shape (H, W, C), float32
        Linear values, row 0 the top of the image (v = 1). Colour textures
        stored in 8 bits are decoded from sRGB; data textures keep only
        their first channel (C = 1).
    kind : {"color", "data"}
    """

    path: Path
    data: np.ndarray
    kind: str

    def __post_init__(self):
        object.__setattr__(self, "data", _ro(self.data, np.float32))


Value = Union[np.ndarray, Texture]  # constant (3,) or (1,) array, or a texture

#: Material types whose shading depends on the scene's lights: the only
#: shadow receivers (results contract). ``emissive`` surfaces look the same
#: lit or not, and a ``mirror`` shows its surroundings, never the light.
RECEIVER_TYPES = ("diffuse", "glossy")


@dataclass(frozen=True, eq=False)
class Material:
    """A material of format 1.

    Attributes
    ----------
    name : str
    type : {"diffuse", "mirror", "emissive", "glossy"}
    albedo : ndarray (3,) or Texture or None
        Diffuse and glossy.
    radiance : ndarray (3,) or Texture or None
        Emissive (front side only).
    specular : ndarray (1,) or Texture or None
        Glossy weight s.
    roughness : float or None
        Glossy GGX alpha.
    opacity : Texture or None
        Optional alpha map; 0 is fully transparent.
    alpha_cutoff : float or None
        The alpha-test threshold the scene file asks for (a glTF material's
        ``alphaCutoff`` with ``alphaMode`` MASK), or None. The threshold
        used is a technique setting (``ShadowMapConfig.alpha_threshold``);
        a runner takes this as its default
        (:func:`texval.scenes.gltf.scene_alpha_cutoff`).
    """

    name: str
    type: str
    albedo: Value | None = None
    radiance: Value | None = None
    specular: Value | None = None
    roughness: float | None = None
    opacity: Texture | None = None
    alpha_cutoff: float | None = None

    def __post_init__(self):
        for k in ("albedo", "radiance", "specular"):
            v = getattr(self, k)
            if v is not None and not isinstance(v, Texture):
                object.__setattr__(self, k, _ro(v))

    @property
    def receives_shadows(self) -> bool:
        """Whether surfaces of this material are shadow receivers (:data:`RECEIVER_TYPES`)."""
        return self.type in RECEIVER_TYPES

    @property
    def textures(self) -> tuple[Texture, ...]:
        return tuple(
            v
            for v in (self.albedo, self.radiance, self.specular, self.opacity)
            if isinstance(v, Texture)
        )


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in world space.

    Flat-shaded shapes (planes, boxes, meshes without normals) are stored
    unwelded, one vertex per face corner, with the face normal at each
    corner, so that interpolating the vertex normals reproduces flat shading
    in every backend.

    Attributes
    ----------
    vertices : ndarray, shape (N, 3), float64
        World positions in metres.
    faces : ndarray, shape (M, 3), int32
        Counter-clockwise seen from the front (the geometric normal is
        ``cross(v1 - v0, v2 - v0)``).
    normals : ndarray, shape (N, 3), float64
        Unit shading normals per vertex.
    uvs : ndarray, shape (N, 2), float64, or None
        Texture coordinates; v = 1 is texture row 0.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "vertices", _ro(self.vertices))
        object.__setattr__(self, "faces", _ro(self.faces, np.int32))
        object.__setattr__(self, "normals", _ro(self.normals))
        if self.uvs is not None:
            object.__setattr__(self, "uvs", _ro(self.uvs))

    def face_normals(self) -> np.ndarray:
        """Unit geometric normals per face, shape (M, 3)."""
        v = self.vertices[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


@dataclass(frozen=True, eq=False)
class SceneObject:
    """One object: its world-space mesh, material and flags.

    ``index`` is the object's 0-based position in the file; it is the object
    id reported per pixel by every backend.
    """

    index: int
    shape: str
    material: str
    mesh: Mesh
    transform: np.ndarray  # (4, 4) object-to-world, T * Rz * Ry * Rx * S
    casts_shadows: bool = True

    def __post_init__(self):
        object.__setattr__(self, "transform", _ro(self.transform))


@dataclass(frozen=True, eq=False)
class Scene:
    """A whole scene of format 1, validated and triangulated.

    Attributes
    ----------
    name, description : str
    source : Path or None
        The file it was read from.
    camera : Camera
    lights : tuple of Light
    materials : dict of str -> Material
    objects : tuple of SceneObject
    mesh_files : tuple of Path
        Mesh files the objects were read from (for cache keys).
    """

    name: str
    description: str
    source: Path | None
    camera: Camera
    lights: tuple
    materials: dict
    objects: tuple
    mesh_files: tuple = ()

    @property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds of all geometry, shape (2, 3): ``[min, max]``."""
        return meshes_box([o.mesh.vertices for o in self.objects])

    def material_of(self, obj: SceneObject) -> Material:
        return self.materials[obj.material]

    def receiver_objects(self) -> np.ndarray:
        """Per object index, whether its material is a shadow receiver, shape (N,) bool.

        See :data:`RECEIVER_TYPES`; index it with per-pixel object ids
        (``-1``, nothing seen, must be masked out by the caller).
        """
        return np.array([self.material_of(o).receives_shadows for o in self.objects], dtype=bool)

    def mirror_objects(self) -> list[int]:
        """Indices of the objects with a ``mirror`` material (the reflection map's objects)."""
        return [o.index for o in self.objects if self.material_of(o).type == "mirror"]

    def translated(self, offset) -> "Scene":
        """A new scene with everything moved by ``offset`` (3 floats, float64).

        Camera position and look-at, light positions and look-ats, mesh
        vertices and object transforms move; directions, normals, clip
        distances, materials and the name stay as they are. Used to test
        precision far from the origin.
        """
        off = np.asarray(offset, dtype=np.float64).reshape(-1)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ValueError(f"offset must be 3 finite floats, got {offset!r}")
        t = np.eye(4)
        t[:3, 3] = off
        camera = replace(self.camera, position=self.camera.position + off, look_at=self.camera.look_at + off)
        lights = []
        for light in self.lights:
            if isinstance(light, (SpotLight, RectLight, DiskLight)):
                light = replace(light, position=light.position + off, look_at=light.look_at + off)
            elif isinstance(light, (PointLight, SphereLight)):
                light = replace(light, position=light.position + off)
            lights.append(light)
        objects = tuple(
            replace(
                o,
                mesh=replace(o.mesh, vertices=o.mesh.vertices + off),
                transform=t @ o.transform,
            )
            for o in self.objects
        )
        return replace(self, camera=camera, lights=tuple(lights), objects=objects)

    def files(self) -> list[Path]:
        """Every file the scene depends on (the scene itself, meshes, textures)."""
        out = [self.source] if self.source else []
        out += list(self.mesh_files)
        for m in self.materials.values():
            out += [t.path for t in m.textures]
        return out
