"""Mitsuba helpers of the reference, one of each: pixel-centre rays, shape ids, the shadow casters' scene.

``pixel_rays``
    Primary rays through the pixel centres: ``sensor.sample_ray(0, 0.5,
    ((i + 0.5) / W, (j + 0.5) / H), (0.5, 0.5))``, which lands on exactly the
    GL pixel centres (``../shared/rendering-facts.md``).
``ObjectIds``
    The object index of each hit: shapes are named ``obj{k}`` by
    :func:`texval.reference.convert.to_mitsuba_dict`; their registry ids
    (``si.shape`` reinterpreted as integers) map to ``k``.
``shadow_scene``
    The Mitsuba scene that shadow rays test: the scene itself when every
    object casts shadows, else one of the shadow casters only (None when
    nothing casts).
``built_scene`` / ``camera_sensor``
    Each Mitsuba scene is built once a process: the geometry of a scene
    (every object with its real BSDF, the emissive objects' area emitters,
    the delta lights' emitters ``light{i}``, no sensor) is loaded on first
    use and then shared by the visibility pass, V*_ss, the caster counts and
    the shaded and radiance passes; the casters-only scene likewise. The
    sensor is loaded on its own (:func:`camera_sensor`, cheap), so that the
    K x K sub-pixel camera of V*_ss reuses the same geometry. Ray queries do
    not depend on BSDFs or emitters (``ray_intersect`` and ``ray_test`` see
    triangles only; opacity maps are walked by
    :mod:`texval.reference.transparency` through the real ``mask`` BSDFs
    that the shared scene holds), so every pass gets the hits it got from
    its own build. The table holds the :data:`MAX_BUILT` scenes used last
    (keyed by the identity of the scene model's objects, materials and
    lights, and the camera-relative origin; the key objects are held, so
    an identity is never reused); :func:`release_scenes` empties it.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

#: Mitsuba scenes kept by :func:`built_scene` (the most recently used).
MAX_BUILT = 4
_BUILT: OrderedDict = OrderedDict()
#: Scene builds done by :func:`built_scene` in this process (benchmarks and tests read it).
BUILD_COUNT = {"n": 0}


def to_np(x, dtype=None) -> np.ndarray:
    """A Dr.Jit array (or anything numpy takes) as a new numpy array of ``dtype``.

    Through the array's own ``numpy()`` (one buffer copy), never numpy's
    element-wise protocol: ``np.array(Point3f of 4 M points, dtype=float64)``
    takes 1.2 s, this 30 ms. Values are the same; an ``Array3f`` comes back
    with shape (3, N).
    """
    f = None if isinstance(x, np.ndarray) else getattr(x, "numpy", None)
    return np.array(f() if f is not None else x, dtype=dtype)


def opaque(mi, cls, values):
    """``cls(*values)`` (``mi.Point3f``, ``mi.Vector3f``, ``mi.Float``...) of width 1 whose values are kernel inputs.

    A plain ``mi.Point3f(x, y, z)`` is a literal: its values are written
    into the code of every kernel that uses it, so another light position,
    camera or box makes another kernel, compiled again (and a miss in
    Dr.Jit's kernel cache). Opaque values are passed at launch: one kernel
    serves every scene. The arithmetic is the same (float32 values of the
    same floats).
    """
    import drjit as dr

    return cls(*[dr.opaque(mi.Float, float(v)) for v in np.atleast_1d(np.asarray(values, np.float64))])


def from_np(cls, a, dtype):
    """A Dr.Jit array of type ``cls`` (``mi.Float``, ``mi.UInt32``, ``mi.Bool``...) from a 1-D numpy array.

    Through a 64-byte-aligned copy: Dr.Jit uses a numpy buffer in place and
    writes its alignment into the kernel's code, so kernels fed from numpy
    buffers of varying alignment are compiled again on every call (no hit
    in the kernel cache, in memory or on disk); aligned, they are found.
    """
    a = np.ascontiguousarray(a, dtype=dtype).reshape(-1)
    buf = np.empty(a.nbytes + 64, np.uint8)
    off = (-buf.ctypes.data) % 64
    out = buf[off:off + a.nbytes].view(a.dtype)
    out[...] = a
    return cls(out)


def release_scenes() -> None:
    """Forget every Mitsuba scene that :func:`built_scene` holds."""
    _BUILT.clear()


def built_scene(mi, scene, origin, *, objects=None):
    """The shared Mitsuba scene of ``scene``'s objects (all, or the indices ``objects``), built once a process.

    Real BSDFs (opacity maps as ``mask`` BSDFs), the emissive objects' area
    emitters and, for the whole scene, the delta lights' emitters
    ``light{i}`` (``i`` the light's index in ``scene``); no sensor (see
    :func:`camera_sensor`). Area lights are never part of it (they are not
    drawn and block nothing).
    """
    from texval.reference.convert import to_mitsuba_dict
    from texval.scenes.model import is_area_light

    origin = np.asarray(origin, np.float64)
    subset = None if objects is None else tuple(sorted(set(int(i) for i in objects)))
    if subset is not None and subset == tuple(range(len(scene.objects))):
        subset = None
    key = (id(scene.objects), id(scene.materials), id(scene.lights), origin.tobytes(), subset)
    hit = _BUILT.get(key)
    if hit is not None:
        _BUILT.move_to_end(key)
        return hit[1]
    if subset is None:
        delta = [i for i, lt in enumerate(scene.lights) if not is_area_light(lt)]
        d = to_mitsuba_dict(mi, scene, origin, lights=delta, sensor=False, area_lights=True)
    else:
        d = to_mitsuba_dict(mi, scene, origin, objects=subset, lights=False, sensor=False, area_lights=True)
    ms = mi.load_dict(d)
    BUILD_COUNT["n"] += 1
    _BUILT[key] = ((scene.objects, scene.materials, scene.lights), ms)
    while len(_BUILT) > MAX_BUILT:
        _BUILT.popitem(last=False)
    return ms


def camera_sensor(mi, scene, origin):
    """``scene``'s camera as a Mitsuba sensor of its own (pixel-centre samples, :func:`texval.reference.convert.sensor_dict`)."""
    from texval.reference.convert import sensor_dict

    return mi.load_dict(sensor_dict(mi, scene, np.asarray(origin, np.float64), spp=1))


def pixel_rays(mi, sensor, w: int, h: int, index=None):
    """``mi.Ray3f`` through the centres of the ``w`` x ``h`` pixels, row-major from the top-left.

    ``index`` (integer array of flat pixel indices ``j * w + i``) traces
    those pixels only, in that order, with the same arithmetic: the ray of
    a pixel is the same whichever others are traced with it.
    """
    import drjit as dr

    if index is None:
        idx = dr.arange(mi.UInt32, w * h)
    else:
        idx = from_np(mi.UInt32, index, np.uint32)
    i = idx % w
    j = idx // w
    film = mi.Point2f((mi.Float(i) + 0.5) / w, (mi.Float(j) + 0.5) / h)
    ray, _ = sensor.sample_ray(0.0, 0.5, film, mi.Point2f(0.5, 0.5))
    return ray


class ObjectIds:
    """Object indices of the shapes of a scene built by :func:`texval.reference.convert.to_mitsuba_dict`.

    The shapes' registry ids (``si.shape`` reinterpreted as integers) are
    mapped to the object index ``k`` of their shape id ``obj{k}``.
    """

    def __init__(self, mi, ms):
        import drjit as dr

        self.mi = mi
        reg = to_np(dr.reinterpret_array(mi.UInt32, ms.shapes_dr()), np.int64)
        self.lut = np.full(int(reg.max()) + 2, -1, dtype=np.int32)
        for r, s in zip(reg, ms.shapes()):
            self.lut[r] = int(s.id()[3:])

    def raw(self, si):
        """The registry ids of the shapes hit (a drjit UInt32 array)."""
        import drjit as dr

        return dr.reinterpret_array(self.mi.UInt32, si.shape)

    def lookup(self, sid: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Object indices (N,) int32 from registry ids, -1 where ``valid`` is False."""
        sid = np.asarray(sid, dtype=np.int64)
        return np.where(valid, self.lut[np.clip(sid, 0, len(self.lut) - 1)], -1).astype(np.int32)

    def __call__(self, si, valid: np.ndarray) -> np.ndarray:
        """Object indices (N,) int32 of the hits of ``si``."""
        return self.lookup(to_np(self.raw(si)), valid)


def shadow_scene(mi, scene, origin, ms=None, *, seen=None, material_override=None):
    """The scene shadow rays test (see module docstring).

    Parameters
    ----------
    mi : module
    scene : Scene
    origin : ndarray, shape (3,)
        The camera-relative origin.
    ms : mitsuba.Scene, optional
        The scene of the primary rays: returned itself when it holds exactly the casters.
    seen : iterable of int, optional
        The objects ``ms`` holds (default: all of them).
    material_override : dict, optional
        Passed to :func:`texval.reference.convert.to_mitsuba_dict` for the casters' scene.

    Returns
    -------
    mitsuba.Scene or None
    """
    from texval.reference.convert import to_mitsuba_dict

    casters = [o.index for o in scene.objects if o.casts_shadows]
    held = sorted(range(len(scene.objects)) if seen is None else set(seen))
    if ms is not None and casters == held:
        return ms
    if not casters:
        return None
    if material_override is None or material_override == {"type": "diffuse"}:
        # ray queries ignore BSDFs: the shared casters' scene (real BSDFs) serves both
        return built_scene(mi, scene, origin, objects=casters)
    return mi.load_dict(to_mitsuba_dict(mi, scene, origin, objects=casters, lights=False, sensor=False,
                                        material_override=material_override))
