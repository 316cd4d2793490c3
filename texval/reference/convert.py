"""The one converter from the scene model to a Mitsuba ``load_dict`` input.

Everything is camera-relative (``origin`` subtracted in float64, then cast to
float32, see :mod:`texval.conventions`). Meshes are handed to Mitsuba as the
model's own triangles and vertex normals, so the reference sees exactly the
triangles the rasterizers draw.

Material mapping (scene format 1):

=========  ==============================================================
diffuse    ``diffuse`` (reflectance = albedo)
mirror     ``conductor`` with ``material="none"`` (ideal, reflectance 1)
emissive   an ``area`` emitter (front side only) with a black ``diffuse``
glossy     ``blendbsdf`` of ``diffuse`` and ``roughconductor`` (GGX,
           ``material="none"``: Fresnel 1), weight = specular
opacity    wraps the BSDF in ``mask``
=========  ==============================================================

Lights: spot, point and directional lights become Mitsuba's ``spot``,
``point`` and ``directional`` emitters (:func:`emitter_dict`). An area light
(``rect``, ``disk``, ``sphere``) becomes an ``area`` emitter on a mesh of its
tessellation (:func:`area_light_shape`; the same triangles as
:meth:`texval.scenes.model.AreaLight.mesh`, flat, one-sided: Mitsuba's
``area`` emitter radiates from the front of the geometric normal only, and
the mesh has no vertex normals). In Mitsuba a shape is always seen by
camera rays and always blocks other rays, while in format 1 an area light
lights the scene but is not drawn (and so casts no shadow of another
light). No flag of Mitsuba 3 changes that (``hide_emitters`` hides the
emission seen directly, not the shape, and would hide emissive objects
too), so texval keeps the emitter shapes out of every scene that camera,
shadow or BSDF rays test against: :func:`to_mitsuba_dict` refuses area
lights (:class:`~texval.errors.Unsupported`, naming the light) unless a
caller asks for the shapes with ``area_emitters=True``, and texval's own
estimators (:mod:`texval.reference.area`,
:mod:`texval.reference.direct_estimator`) hold each light's shape in a
scene of its own (:func:`area_light_scene`) that only their light sampling
and the BSDF-sampled rays aimed at that light use.

Textures go to ``bitmap`` with ``raw=True`` (the model already holds linear
values), bilinear filtering and clamp-to-edge. Texture coordinates are passed
as ``(u, 1 - v)`` because Mitsuba's bitmap puts v = 0 at image row 0, while
the format puts v = 1 there.
"""

from __future__ import annotations

import numpy as np

from texval.conventions import SPOT_BEAM_FRACTION, rebase
from texval.errors import TexvalError, Unsupported
from texval.scenes.model import Scene, Texture, is_area_light


def _spectrum(mi, value, *, linear=True):
    if isinstance(value, Texture):
        # mi.Bitmap refuses read-only arrays (the model's are read-only): copy
        data = np.array(value.data, dtype=np.float32, order="C", copy=True)
        return {
            "type": "bitmap",
            "bitmap": mi.Bitmap(data),
            "raw": True,
            "filter_type": "bilinear",
            "wrap_mode": "clamp",
        }
    v = np.asarray(value, np.float64).ravel()
    if v.size == 1:
        return {"type": "rgb", "value": [float(v[0])] * 3}
    return {"type": "rgb", "value": [float(x) for x in v[:3]]}


def _float_tex(mi, value):
    if isinstance(value, Texture):
        return _spectrum(mi, value)
    return float(np.asarray(value).ravel()[0])


def bsdf_dict(mi, material) -> dict:
    """Mitsuba BSDF dictionary for a model material (see module table)."""
    t = material.type
    if t == "diffuse":
        b = {"type": "diffuse", "reflectance": _spectrum(mi, material.albedo)}
    elif t == "mirror":
        b = {"type": "conductor", "material": "none"}
    elif t == "emissive":
        b = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}
    elif t == "glossy":
        b = {
            "type": "blendbsdf",
            "weight": _float_tex(mi, material.specular),
            "bsdf_0": {"type": "diffuse", "reflectance": _spectrum(mi, material.albedo)},
            "bsdf_1": {
                "type": "roughconductor",
                "material": "none",
                "distribution": "ggx",
                "alpha": float(material.roughness),
                "sample_visible": True,
            },
        }
    else:  # pragma: no cover - the loader refuses other types
        raise ValueError(f"unknown material type {t!r}")
    if material.opacity is not None:
        b = {"type": "mask", "opacity": _spectrum(mi, material.opacity), "bsdf": b}
    return b


def make_mesh(mi, name: str, mesh, origin, *, bsdf=None, emitter=None, smooth=True):
    """A ``mi.Mesh`` holding the model mesh's triangles, camera-relative.

    With ``smooth=False`` the vertex normals are left out, so shading uses
    the face normals (used by the scalar visibility pass).
    """
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    has_uv = mesh.uvs is not None
    m = mi.Mesh(
        name,
        len(mesh.vertices),
        len(mesh.faces),
        props=props,
        has_vertex_normals=smooth,
        has_vertex_texcoords=has_uv,
    )
    p = mi.traverse(m)
    # the buffers' own types (drjit.llvm.ad.Float / drjit.scalar.ArrayXf, ...)
    # take flat numpy arrays in every variant
    fbuf, ubuf = type(p["vertex_positions"]), type(p["faces"])
    p["vertex_positions"] = fbuf(rebase(mesh.vertices, origin).ravel())
    p["faces"] = ubuf(np.ascontiguousarray(mesh.faces, dtype=np.uint32).ravel())
    if smooth:
        p["vertex_normals"] = fbuf(mesh.normals.astype(np.float32).ravel())
    if has_uv:
        uv = np.stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]], axis=1).astype(np.float32)
        p["vertex_texcoords"] = fbuf(uv.ravel())
    p.update()
    return m


def sensor_dict(mi, scene: Scene, origin=None, *, spp: int = 1) -> dict:
    """Perspective sensor at the origin (camera-relative), pixel-centre samples.

    The ``stratified`` sampler with one sample and ``jitter=False`` puts the
    only sample of each pixel at its centre, and the ``box`` filter keeps it
    to that pixel, so a 1-spp render is the value at the pixel centre.
    """
    cam = scene.camera
    origin = cam.position if origin is None else np.asarray(origin, np.float64)
    eye = (cam.position - origin).astype(float)
    target = (cam.look_at - origin).astype(float)
    sampler = (
        {"type": "stratified", "sample_count": 1, "jitter": False}
        if spp == 1
        else {"type": "independent", "sample_count": int(spp)}
    )
    return {
        "type": "perspective",
        "fov": float(cam.fov_y),
        "fov_axis": "y",
        "near_clip": float(cam.near),
        "far_clip": float(cam.far),
        "to_world": mi.ScalarTransform4f().look_at(
            origin=[float(x) for x in eye], target=[float(x) for x in target], up=[float(x) for x in cam.up]
        ),
        "film": {
            "type": "hdrfilm",
            "width": cam.width,
            "height": cam.height,
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
        "sampler": sampler,
    }


def emitter_dict(mi, light, origin, *, unit=False) -> dict:
    """Mitsuba emitter for a model light; ``unit=True`` gives intensity 1 (visibility pass)."""

    if is_area_light(light):
        raise TexvalError(f"a {light.type} area light has no point-emitter form: use area_light_shape")

    def rgb(v):
        return {"type": "rgb", "value": [1.0, 1.0, 1.0] if unit else [float(x) for x in v]}

    if light.type == "directional":
        return {"type": "directional", "direction": [float(x) for x in light.direction], "irradiance": rgb(light.irradiance)}
    pos = [float(x) for x in (light.position - origin)]
    if light.type == "point":
        return {"type": "point", "position": pos, "intensity": rgb(light.intensity)}
    target = [float(x) for x in (light.look_at - origin)]
    return {
        "type": "spot",
        "cutoff_angle": float(light.cutoff),
        "beam_width": float(light.cutoff) * SPOT_BEAM_FRACTION,
        "intensity": rgb(light.intensity),
        "to_world": mi.ScalarTransform4f().look_at(origin=pos, target=target, up=_up_for(light)),
    }


def area_light_shape(mi, light, origin, name: str = "light"):
    """An area light as a ``mi.Mesh`` carrying a one-sided ``area`` emitter, camera-relative.

    The mesh is :meth:`texval.scenes.model.AreaLight.mesh` (flat, no vertex
    normals, so the emitting side is the geometric front), its emitter
    ``{"type": "area", "radiance": light.radiance}`` and its BSDF black
    (the shape reflects nothing). See the module docstring for why such a
    shape never goes into a scene that camera or shadow rays test.
    """
    emitter = mi.load_dict({"type": "area", "radiance": _spectrum(mi, light.radiance)})
    black = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}})
    return make_mesh(mi, name, light.mesh(), origin, bsdf=black, emitter=emitter, smooth=False)


def area_light_scene(mi, light, origin):
    """A Mitsuba scene holding only ``light``'s emitter shape (:func:`area_light_shape`), camera-relative.

    Its single emitter is the light (``scene.emitters()[0]``); rays that
    intersect this scene see the light and nothing else.
    """
    return mi.load_dict({"type": "scene", "light": area_light_shape(mi, light, origin)})


def _up_for(light):
    from texval.conventions import any_perpendicular

    return [float(x) for x in any_perpendicular(light.axis)]


def to_mitsuba_dict(
    mi,
    scene: Scene,
    origin,
    *,
    objects=None,
    lights=True,
    sensor=True,
    spp: int = 1,
    integrator: dict | None = None,
    material_override: dict | None = None,
    smooth=True,
    area_lights: bool | None = None,
    area_emitters: bool = False,
) -> dict:
    """The scene as a Mitsuba ``load_dict`` dictionary.

    Parameters
    ----------
    mi : module
        Mitsuba with a variant set.
    scene : Scene
    origin : ndarray, shape (3,)
        Camera-relative origin (the camera position), float64.
    objects : iterable of int, optional
        Object indices to include (default all).
    lights : bool or iterable of int
        Which lights become emitters (True: all; False: none).
    material_override : dict, optional
        One BSDF dictionary used for every object (visibility passes).
    area_lights : bool, optional
        Whether ``emissive`` objects get their ``area`` emitter; default:
        when ``lights`` is not False and there is no ``material_override``.
    area_emitters : bool
        Area lights (``rect``, ``disk``, ``sphere``) among ``lights``
        become their emitter shapes (:func:`area_light_shape`, ids
        ``light{i}``), which camera and shadow rays then see and which
        block other lights: only for callers that account for that (a cost
        benchmark). Without it an area light among ``lights`` is an error.

    Raises
    ------
    Unsupported
        An area light among ``lights`` without ``area_emitters``: naming the
        light, because Mitsuba would draw its shape and let it cast shadows
        (the technique that asked reports ``unsupported``; texval's own
        estimators, :mod:`texval.reference.area` and
        :mod:`texval.reference.radiance`, handle area lights).
    """
    d: dict = {"type": "scene"}
    if integrator is not None:
        d["integrator"] = integrator
    if sensor:
        d["sensor"] = sensor_dict(mi, scene, origin, spp=spp)
    idx = set(range(len(scene.objects))) if objects is None else set(objects)
    if area_lights is None:
        area_lights = material_override is None and lights is not False
    for obj in scene.objects:
        if obj.index not in idx:
            continue
        mat = scene.material_of(obj)
        bsdf = mi.load_dict(material_override or bsdf_dict(mi, mat))
        emitter = None
        if mat.type == "emissive" and area_lights:
            emitter = mi.load_dict({"type": "area", "radiance": _spectrum(mi, mat.radiance)})
        d[f"obj{obj.index}"] = make_mesh(mi, f"obj{obj.index}", obj.mesh, origin, bsdf=bsdf, emitter=emitter, smooth=smooth)
    if lights is not False:
        which = range(len(scene.lights)) if lights is True else lights
        for i in which:
            lt = scene.lights[i]
            if is_area_light(lt):
                if not area_emitters:
                    raise Unsupported(
                        f"light {i} ({lt.type}) of scene {scene.name!r} is an area light, and this measurement's ground "
                        "truth is lit by point, spot and directional lights only"
                    )
                d[f"light{i}"] = area_light_shape(mi, lt, origin, f"light{i}")
            else:
                d[f"light{i}"] = emitter_dict(mi, lt, origin)
    return d
