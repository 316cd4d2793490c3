"""Conventions reconciled between the backends, in one documented place.

Coordinates
    The scene model is world space in float64. Every backend renders in
    *camera-relative* coordinates: the camera position is subtracted in
    float64 and only then cast to float32 (:func:`rebase`). Far from the
    origin (tens of km) float32 world coordinates lose millimetres and
    Mitsuba's ray offsets grow with the coordinates' magnitude; relative to
    the camera, the geometry that matters is close to zero.

Images
    Every image is linear float32, row 0 the top of the image (scene
    format: pixel (i, j) is column i from the left, row j from the top,
    sampled at its centre). OpenGL reads back with row 0 at the bottom:
    :func:`flip_gl_rows` turns it over.

Light-space depth w (results contract)
    directional: distance along the light's direction (from the map's near
    plane); spot: distance along the spot axis; point: Euclidean distance to
    the light. A fragment is lit when ``w <= w' + bias``. Area lights are
    taken from their centre (``position``), as a shadow map from the
    light's centre sees them: ``rect`` and ``disk`` like a spot along their
    emitting normal z, ``sphere`` like a point.

Encodings
    PNG previews use the sRGB curve (:func:`encode_srgb`, the IEC formula in numpy).
    pyrender writes 8-bit ``pow(c, 1/2.2)``, undone by
    :func:`decode_gamma22` (not the sRGB curve).

Spot lights
    Hard-edged cones: intensity inside the half-angle ``cutoff``, none
    outside (the contract). Mitsuba's ``spot`` gets ``beam_width`` just under
    ``cutoff_angle`` (:data:`SPOT_BEAM_FRACTION`).

Light units of glTF (``KHR_lights_punctual``)
    texval renders in linear RGB radiometric units: radiant intensity in
    W/sr (spot, point) and irradiance in W/m^2 (directional), per channel.
    glTF gives photometric ones: a linear ``color`` (each channel in
    [0, 1]) and an ``intensity`` in candela (lm/sr, spot and point) or lux
    (lm/m^2, directional). One watt of 555 nm light is 683 lumens (the SI
    definition of the candela: 1/683 W/sr at 540 THz), so each channel is
    ``color * intensity / 683`` (:func:`photometric_to_radiometric`), and
    back ``intensity = 683 * max(rgb)``, ``color = rgb / max(rgb)``
    (:func:`radiometric_to_photometric`). This treats every RGB channel as
    if it were 555 nm light; it is a fixed convention, not a spectral
    conversion, and it is the one Blender's glTF exporter uses
    (``PBR_WATTS_TO_LUMENS = 683``), so intensities from Blender come back in
    Blender's watts per steradian. The round trip is exact up to floating
    point rounding. glTF's emission (``emissiveFactor`` times the emissive
    texture times ``KHR_materials_emissive_strength``) has no physical unit
    in the glTF specification; texval takes it as radiance in W/(m^2 sr)
    unconverted (:data:`GLTF_EMISSION_TO_RADIANCE`), as Blender writes its
    emission strength unconverted, so an emissive value of 1 glows as
    bright as a white Lambertian surface under pi W/m^2.
three.js (r187) lights and shadow bias
    Since r155 three's lights are "physically correct" and its shaders are
    unit-agnostic: a ``PointLight`` / ``SpotLight`` of ``color`` c and
    ``intensity`` I (nominally candela) with ``decay`` 2 and ``distance`` 0
    gives a surface the irradiance ``c I cos(theta) / d^2``
    (``getDistanceAttenuation`` in ``lights_pars_begin``: ``1 / max(d^decay,
    0.01)``, so it differs only closer than 0.1 m), and a
    ``DirectionalLight`` (nominally lux) ``c I cos(theta)``; Lambert adds
    ``albedo / pi`` of it. So texval's radiant intensity (W/sr) and
    irradiance (W/m^2) map to three's numbers unchanged
    (:func:`threejs_light`: ``color = rgb / max(rgb)``, ``intensity =
    max(rgb)``, linear sRGB). A spot's ``angle`` is the cutoff and its
    ``penumbra`` 0: ``getSpotAttenuation`` is then ``smoothstep(cos(angle),
    cos(angle), cos(theta))``, a step (GLSL leaves equal edges undefined;
    SwiftShader gives 0 outside, 1 inside, and V is a ratio in which the
    attenuation cancels anyway). three's ``shadow.bias`` is in window-depth
    units of the shadow map: :func:`threejs_bias_metres`.
"""

from __future__ import annotations

import numpy as np

#: Mitsuba spot: beam_width = cutoff * SPOT_BEAM_FRACTION (a hard edge).
SPOT_BEAM_FRACTION = 1.0 - 1e-4

#: Luminous efficacy of 555 nm light, lumens per watt: glTF's candela and
#: lux are divided by it to give W/sr and W/m^2 (see the module docstring).
LUMENS_PER_WATT = 683.0

#: glTF emission to format 1 radiance, W/(m^2 sr) per unit of emission.
GLTF_EMISSION_TO_RADIANCE = 1.0


def photometric_to_radiometric(color, intensity) -> np.ndarray:
    """glTF light ``color * intensity`` (candela or lux) to W/sr or W/m^2.

    Parameters
    ----------
    color : array_like, shape (3,)
        Linear RGB, each channel in [0, 1].
    intensity : float
        Candela (spot, point) or lux (directional).

    Returns
    -------
    ndarray, shape (3,), float64
        Radiant intensity in W/sr (spot, point) or irradiance in W/m^2
        (directional), per channel: ``color * intensity / 683``.
    """
    return np.asarray(color, np.float64).reshape(3) * float(intensity) / LUMENS_PER_WATT


def radiometric_to_photometric(rgb) -> tuple[np.ndarray, float]:
    """Inverse of :func:`photometric_to_radiometric`: ``(color, intensity)``.

    ``intensity = 683 * max(rgb)`` (candela or lux) and ``color = rgb /
    max(rgb)``, so the brightest channel of ``color`` is 1 (all-zero
    ``rgb`` gives white at intensity 0).
    """
    v = np.asarray(rgb, np.float64).reshape(3)
    peak = float(v.max())
    if peak <= 0.0:
        return np.ones(3), 0.0
    return v / peak, peak * LUMENS_PER_WATT


def rebase(points, origin) -> np.ndarray:
    """Camera-relative float32 coordinates: ``(points - origin)`` in float64, then cast.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        World positions in metres.
    origin : array_like, shape (3,)
        The camera position, float64.
    """
    return (np.asarray(points, np.float64) - np.asarray(origin, np.float64)).astype(np.float32)


def flip_gl_rows(img: np.ndarray) -> np.ndarray:
    """OpenGL read-back (row 0 at the bottom) to image order (row 0 at the top)."""
    return np.ascontiguousarray(img[::-1])


def look_at_matrix(eye, target, up) -> np.ndarray:
    """Right-handed view matrix (world to eye, camera looks down -z), float64 (4, 4)."""
    eye = np.asarray(eye, np.float64)
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, np.float64))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = r, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective_matrix(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (NDC z in [-1, 1]), float64 (4, 4)."""
    t = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = t / aspect
    m[1, 1] = t
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic_matrix(left, right, bottom, top, near, far) -> np.ndarray:
    """OpenGL orthographic projection, float64 (4, 4)."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[0, 3] = -(right + left) / (right - left)
    m[1, 3] = -(top + bottom) / (top - bottom)
    m[2, 3] = -(far + near) / (far - near)
    return m


def any_perpendicular(v) -> np.ndarray:
    """A unit vector perpendicular to ``v`` (an up vector for light views)."""
    v = np.asarray(v, np.float64)
    a = np.array([0.0, 1.0, 0.0]) if abs(v[1]) < 0.9 * np.linalg.norm(v) else np.array([1.0, 0.0, 0.0])
    p = np.cross(v, a)
    return p / np.linalg.norm(p)


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear RGB to 8-bit sRGB: clip to [0, 1], the IEC 61966-2-1 curve, round.

    ``V = 12.92 L`` for ``L <= 0.0031308``, else ``1.055 L^(1/2.4) - 0.055``;
    then ``round(255 V)``: bit for bit colour-science's
    ``cctf_encoding(L, function="sRGB")`` (tested), without importing
    colour-science (about 2.8 s here: it imports its plotting module and
    matplotlib).

    References
    ----------
    .. [1] IEC 61966-2-1:1999, Multimedia systems and equipment - Colour
       measurement and management - Part 2-1: Default RGB colour space - sRGB.
    """
    x = np.clip(np.nan_to_num(np.asarray(linear, np.float64)), 0.0, 1.0)
    v = np.where(x <= 0.0031308, x * 12.92, 1.055 * np.abs(x) ** (1 / 2.4) - 0.055)
    return np.round(v * 255.0).astype(np.uint8)


def decode_gamma22(encoded_8bit: np.ndarray) -> np.ndarray:
    """pyrender's 8-bit ``pow(c, 1/2.2)`` output back to linear float32."""
    return (np.asarray(encoded_8bit, np.float64) / 255.0) ** 2.2


def light_vectors(light, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit direction toward the light and distance, per point (float64).

    Parameters
    ----------
    light : Light
        Any light of the model; an area light is taken at its centre
        (``position``).
    points : ndarray, shape (..., 3), world space

    Returns
    -------
    l : ndarray, shape (..., 3)
        Unit vectors from the points toward the light (its centre).
    dist : ndarray, shape (...)
        Distance to the light in metres (inf for a directional light).
    """
    if light.type == "directional":
        l = np.broadcast_to(-light.direction, points.shape).copy()
        return l, np.full(points.shape[:-1], np.inf)
    d = light.position - points
    dist = np.linalg.norm(d, axis=-1)
    return d / np.maximum(dist, 1e-300)[..., None], dist


def light_space_depth(light, points: np.ndarray, origin_plane: float = 0.0) -> np.ndarray:
    """Light-space depth w of world points, float64, as the contract defines it.

    For a directional light, ``origin_plane`` is the offset of the map's near
    plane along the direction (w is measured from the world origin minus it).
    """
    if light.type == "directional":
        return points @ light.direction - origin_plane
    if light.type == "spot":
        return (points - light.position) @ light.axis
    if light.type in ("rect", "disk"):
        return (points - light.position) @ light.frame()[2]
    return np.linalg.norm(points - light.position, axis=-1)


def threejs_light(light, origin) -> dict:
    """three.js light parameters of a texval light, camera-relative (see module docstring).

    Returns
    -------
    dict
        ``type``, ``color`` (3 floats, linear sRGB, max 1), ``intensity``,
        ``decay`` (2), ``distance`` (0: no cut-off), and for a spot
        ``position``, ``target`` (position + axis), ``angle`` (radians) and
        ``penumbra`` (0); for a point light ``position``; for a directional
        light ``direction`` (its position and target come with the fitted
        shadow camera).
    """
    rgb = np.asarray(light.irradiance if light.type == "directional" else light.intensity, np.float64)
    peak = float(rgb.max())
    color = (rgb / peak).tolist() if peak > 0 else [1.0, 1.0, 1.0]
    out = {"type": light.type, "color": color, "intensity": max(peak, 0.0), "decay": 2.0, "distance": 0.0}
    if light.type == "directional":
        out["direction"] = np.asarray(light.direction, np.float64).tolist()
        return out
    pos = np.asarray(light.position, np.float64) - np.asarray(origin, np.float64)
    out["position"] = pos.tolist()
    if light.type == "spot":
        out.update(target=(pos + light.axis).tolist(), angle=float(np.radians(light.cutoff)), penumbra=0.0)
    return out


def threejs_window_depth(depth, near: float, far: float, light_type: str) -> np.ndarray:
    """The window depth z in [0, 1] that three's shadow map holds for view depth ``depth`` (metres).

    Spot lights and point-light cube faces use a perspective camera, so
    ``z = far (w - near) / (w (far - near))`` (OpenGL clip z mapped by three's
    shadow matrix ``0.5 z + 0.5``; for a point light w is the depth along the
    cube face's axis, ``max(|dx|, |dy|, |dz|)``, as ``getPointShadow``
    computes it); a directional light's orthographic camera gives
    ``z = (w - near) / (far - near)``.
    """
    w = np.asarray(depth, np.float64)
    if light_type == "directional":
        return (w - near) / (far - near)
    return far * (w - near) / (w * (far - near))


def threejs_bias_metres(bias: float, light_type: str, near: float, far: float, depth, *, radial_scale=1.0) -> np.ndarray:
    """Metres of light-space depth that three's ``shadow.bias`` amounts to at receivers of depth ``depth``.

    three r187 (``shadowmap_pars_fragment``, ``getShadow`` and
    ``getPointShadow``, no reversed depth buffer) adds ``shadowBias`` to the
    receiver's window depth z and lights it when ``z + bias <= z'`` (z' the
    stored depth). texval's contract lights it when ``w <= w' + b``. The
    ``b`` equivalent to ``bias`` at a receiver of view depth w is therefore
    ``b = w - z^-1(z(w) + bias)``:

    * directional (orthographic, z linear): ``b = -bias (far - near)``, the
      same at every depth;
    * spot and point (perspective, z hyperbolic, see
      :func:`threejs_window_depth`): ``z^-1(z) = far near / (far - z (far -
      near))``, so ``b`` grows about as ``-bias (far - near) w^2 / (far
      near)``: the same bias is far larger at distant receivers and for a
      small ``near``. Where ``z(w) + bias`` reaches ``far / (far - near)``
      (the depth of infinity) ``b`` is ``-inf``.

    A negative three bias is a positive texval bias (toward the light).

    Parameters
    ----------
    bias : float
        three's ``shadow.bias``.
    light_type : {"spot", "point", "directional"}
    near, far : float
        The shadow camera's clip distances (metres).
    depth : array_like
        Receivers' view depth along the shadow camera's axis (metres; for a
        point light the depth along the cube face's axis).
    radial_scale : array_like, optional
        Factor from the camera axis to the contract's light-space depth along
        the ray: 1 for spot and directional lights, ``|d| / max|d_i|`` for a
        point light (whose contract depth is the Euclidean distance).

    Returns
    -------
    ndarray
        Metres of the contract's light-space depth w (float64).
    """
    w = np.asarray(depth, np.float64)
    if light_type == "directional":
        return np.broadcast_to(-float(bias) * (far - near), w.shape).astype(np.float64) * radial_scale
    if float(bias) == 0.0:  # exactly 0 (the round trip through z would leave float64 rounding, ~1e-16 m)
        return (w * 0.0) * radial_scale
    z = threejs_window_depth(w, near, far, light_type) + float(bias)
    den = far - z * (far - near)
    with np.errstate(divide="ignore", invalid="ignore"):
        w_flip = np.where(den > 0, far * near / np.where(den > 0, den, 1.0), np.inf)
    return (w - w_flip) * radial_scale
