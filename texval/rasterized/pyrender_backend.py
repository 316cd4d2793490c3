"""pyrender as a peer backend: its own shadow maps, with its shadow factor extracted honestly.

pyrender (here the ``scikit-robot-pyrender`` 0.1.50 fork, whose shadow code
is upstream's) is used as a user would use it; nothing in it is patched
(one method of this renderer's own ``Renderer`` instance is wrapped while
a pass is timed, see Timing).
Everything below was read in its source (``renderer.py``, ``light.py``,
``offscreen.py``, ``constants.py``, ``shaders/mesh.frag``,
``platforms/egl.py``) and checked by measurement on Mesa llvmpipe.

Scene
    The same triangles, camera and lights as every backend. One
    ``pyrender.Mesh`` per object from ``obj.mesh.vertices`` rebased on the
    camera (:func:`texval.conventions.rebase`: float64 subtract, then
    float32), its faces and shading normals; the camera is at the origin,
    ``PerspectiveCamera(yfov, aspectRatio=W/H, znear, zfar)`` with pose
    ``inv(look_at_matrix(0, look_at - position, up))``. Each object exists
    twice in one ``pyrender.Scene``: a white copy (``baseColorFactor`` 1,
    metallic 0, roughness 1) for the visibility renders, and a copy with the
    object's albedo (diffuse; glossy ``albedo * (1 - s)``; a texture's mean;
    black for mirror and emissive) for the ordinary frame; ``is_visible``
    picks the set, so both stay uploaded. Colours are passed as floats:
    pyrender divides integer colour vectors by 255. Lights:
    ``SpotLight(innerConeAngle = outer * (1 - 1e-4), outerConeAngle =
    cutoff)`` with its pose's -z along the spot axis; ``DirectionalLight``
    with -z along the direction; ``PointLight``. Light colour is
    ``rgb / max(rgb)`` and intensity ``max(rgb)``. pyrender draws every
    visible mesh into its shadow maps: an object with ``casts_shadows =
    false`` still casts (pyrender has no per-object switch).

Import and EGL
    :func:`_import_pyrender` (called by the first :meth:`PyrenderRenderer.render`,
    never at import time) sets ``PYOPENGL_PLATFORM=egl`` before pyrender
    (and so PyOpenGL) is imported; it stays set for the process, because
    pyrender's ``OffscreenRenderer`` reads it whenever it makes a context.
    If PyOpenGL already chose another platform in this process, or the
    variable names another platform, it raises :class:`TexvalError`; if EGL
    cannot be loaded or a context cannot be made, :class:`EnvironmentMissing`
    naming :data:`texval.rasterized.gl.EGL_PACKAGES`.

Output encoding and linear output
    pyrender has no linear or float colour output: ``mesh.frag`` ends with
    ``frag_color = clamp(pow(color, 1/2.2), 0, 1)`` unconditionally (no
    define or ``RenderFlags`` member skips it; ``FLAT`` skips lighting,
    ``SEG`` writes flat colours), the main framebuffer is an 8-bit ``GL_RGBA``
    renderbuffer, and the read-back is ``GL_UNSIGNED_BYTE``. Reading it as
    float would give the same 8-bit values. So colours are decoded with
    :func:`texval.conventions.decode_gamma22` (``(c/255)^2.2``), not sRGB.

Shadow factor V (per light)
    The light alone, no ambient, the white objects: one render without
    shadows (``RenderFlags.NONE``) and one with (``SHADOWS_SPOT`` or
    ``SHADOWS_DIRECTIONAL``). pyrender multiplies the light's whole
    contribution by ``1 - shadow`` (``res = res * (1.0 - shadow)``), so
    ``V = decode(shadowed) / decode(unshadowed)`` is exactly its shadow
    factor, whatever its BRDF, where the unshadowed 8-bit level ``L_u`` is at
    least :data:`UNSHADOWED_MIN_LEVEL` (16 of 255); elsewhere ``V = 1`` (no
    light reaches: outside the cone or facing away; pyrender clamps
    ``n.l`` to at least 0.001, which puts back faces at level 11 at most, below
    the threshold). On spot_cube 45 of 186,937 reference receivers (38 of
    186,112 on directional_cube) fall below it. The light's intensity in
    these renders is chosen so that nothing clips: ``PEAK_TARGET /
    (BRDF_BOUND * E_max)``, ``E_max`` the largest irradiance at a visible
    pixel (``1 / d^2`` at the nearest visible point for a spot, 1 for a
    directional light), ``BRDF_BOUND = 0.5`` an upper bound of pyrender's
    BRDF at albedo 1 (diffuse ``0.96 (1 - F) / pi <= 0.306``, GGX specular at
    roughness 1 below ``F / (2 pi)``); should a pixel still reach 255 the
    intensity is quartered and the pair rendered again. NaN where the pixel
    sees nothing.

    Precision: 8-bit rounding of ``pow(c, 1/2.2)`` (half a level) gives, to
    first order, ``|dV| <= 2.2 * 0.5 * V * (1/L_s + 1/L_u)``: at the
    receivers' median ``L_u`` (125 on spot_cube, 157 on directional_cube)
    about 0.01 at ``V = 0.5``, about 0.08 at the threshold; ``V = 0`` and
    ``V = 1`` are exact (``L_s = 0``, ``L_s = L_u``). Checked against an
    independent evaluation of pyrender's ``shadow_calc`` in numpy from its
    own shadow map (read back with ``glGetTexImage``) at the floor pixels:
    mean ``|dV|`` 0.004 (spot_cube) and 2e-5 (directional_cube), the 0.5
    classification equal on 99.4 % and 99.998 % of them. ``extra
    ["unshadowed_level"]`` keeps ``L_u`` per pixel.

MSAA
    Real in this fork: ``_configure_main_framebuffer`` allocates the main
    colour and depth renderbuffers with ``glRenderbufferStorageMultisample(...,
    4, ...)`` (``meta["msaa_samples"]`` reads ``GL_RENDERBUFFER_SAMPLES``
    back: 4 on llvmpipe), ``_forward_pass`` calls ``glEnable(GL_MULTISAMPLE)``
    for every render except ``RenderFlags.SEG``, and the read-back resolves
    colour with a blit and depth with a ``GL_NEAREST`` blit (one sample). No
    flag or argument changes the sample count, and ``SEG`` turns lighting
    off, so it cannot be disabled for the lit renders without patching.
    Handling: (1) coverage, object ids and depth come from a ``SEG`` render
    (``GL_MULTISAMPLE`` off: pixel-centre coverage; the object index + 1 in
    the segmentation colour); on both cube scenes its coverage and object
    ids equal moderngl's pixel-centre G-buffer on every pixel, and positions
    rebuilt from its 24-bit depth along the pixel-centre rays agree to 2e-5 m;
    (2) without sample shading the fragment shader runs once per pixel and
    triangle with inputs at the pixel centre, so inside a surface V is the
    pixel-centre value (the numpy check above uses pixel centres); only
    pixels on a geometric silhouette average the samples of two surfaces
    (resolved in encoded space, so V there is a gamma-weighted mix, still in
    [0, 1]). The metric always uses the reference's pixel-centre geometry
    and receivers.

Spot falloff
    pyrender's spot is glTF's smooth cone: ``clamp(cos * las + lao, 0, 1)^2``
    with ``las = 1 / max(0.001, cos(inner) - cos(outer))``. With ``inner``
    just under ``outer`` the 0.001 clamp sets the ramp: it spans cosines
    ``[cos(outer), cos(outer) + 0.001]``, 0.08 degrees inside a 45 degree
    cutoff. The falloff multiplies both renders alike, so the ratio cancels
    it inside the cone (down to the level threshold); outside, no light
    reaches (V = 1, and those pixels are not receivers).

Resolution
    pyrender's map size is ``SHADOW_TEX_SZ`` (2048), imported by value into
    ``pyrender.light`` (texture size, read when a light's texture is made)
    and ``pyrender.renderer`` (``glViewport`` of the shadow pass). For each
    :meth:`PyrenderRenderer.render` both module attributes are set to
    ``config.resolution`` and put back to their previous values when it
    returns (so other pyrender users in the process keep 2048); nothing
    else global is changed. Shadow textures are made lazily, once per light
    object, so a light whose texture has another size gets
    ``shadow_texture = None`` (which deletes it) before rendering.
    ``extra["shadow_map"]`` reports the texture's size and depth format as
    GL reports them after the render (``GL_TEXTURE_WIDTH``,
    ``GL_TEXTURE_DEPTH_SIZE``, ``GL_TEXTURE_DEPTH_TYPE``).

Bias, filter, depth format (fixed)
    ``shadow_calc`` in ``mesh.frag``: with ``z`` the fragment's window depth
    in the light's map and ``w_clip`` its clip w, ``compare = z - max(0.001 *
    (1 - n.l), 0.0001) / w_clip`` (``n.l`` from the interpolated shading
    normal, clamped to [0, 1]); shadowed where ``compare > stored``; the
    filter is 3 x 3 taps one texel apart, each a manual bilinear blend of 4
    nearest compares (``texture2DShadowLerp``); beyond the far plane
    unshadowed; the texture wraps (``GL_REPEAT``). In metres of light depth
    that bias is ``b`` for a directional light times ``(far - near)`` (its
    map spans ``0.01 s .. 10 s``, ``s`` the scene's bounding-box diagonal:
    ``b * 9.99 s``), and for a spot ``b * w / near`` with ``near = 0.01 s``:
    it shrinks as the scene grows. On spot_cube (s = 14.2 m, near 0.142 m)
    the floor's receivers get a median 8.4 mm (5 to 95 %: 3 to 25 mm) against
    a 7.3 mm texel, while the 3 x 3 bilinear taps compare against depths up
    to two texels away (about 11 mm of depth at the median slope, n.l = 0.8):
    8 % of its lit receivers come out below V = 0.5 (rings of partial
    self-shadowing), which the numpy evaluation of the shader reproduces
    (8.4 % against 8.1 % extracted on the
floor). The depth texture is ``GL_DEPTH_COMPONENT`` with ``GL_FLOAT``
    data, which Mesa allocates as 24-bit normalized (``d24``). Hence
    ``meta["settings"]``: ``bias``, ``slope_bias``, ``normal_offset``:
    ``"fixed"``; ``filter``: ``"pyrender-pcf3-bilinear"``; ``depth_format``
    as measured; ``resolution``.

Light frusta and texel_world
    From pyrender's ``_get_light_cam_matrices`` and the lights'
    ``_get_shadow_camera(scene.scale)``: spot, a perspective camera at the
    light with ``yfov = 2 * outer + pi / 16`` (square), near ``0.01 s``, far
    ``10 s``; directional, an orthographic camera with ``xmag = ymag = s``
    (a window ``2 s`` wide) at ``centroid - direction * s``. Per pixel, as
    :meth:`texval.rasterized.lightspace.LightView.texel_world`: spot
    ``2 w tan(yfov / 2) / R`` with ``w`` the depth along the spot axis at the
    pixel's surface point; directional ``2 s / R``. ``depth`` is the
    contract's w (spot: along the axis; directional: from the map's near
    plane). ``meta["light_views"]`` echoes near, far, window / tan_half.

Timing
    ``timing_ms["frame"]``: one ordinary frame (the objects' albedos, the
    requested lights, shadows for the spot and directional ones): the
    ``OffscreenRenderer.render`` call including its read-back, rendered
    twice in a row and the second one timed. The first compiles shaders
    (about 1.2 s on a renderer's first frame) and re-creates the lights'
    shadow textures, which pyrender deletes whenever a light leaves the
    scene (every visibility render removes the others); a user rendering
    frame after frame pays neither. ``pass_ms`` (also
    ``timing_ms["depth_pass_<i>"]``) is pyrender's shadow-map pass of that
    light alone, timed with ``glFinish`` before and after by wrapping
    ``_shadow_mapping_pass`` on this renderer's own ``Renderer`` instance
    for the one shadowed visibility render (an instance attribute, removed
    right after; the class is untouched). ``timing_ms`` also has ``seg``,
    ``visibility_<i>`` (the two renders and V) and ``total``.

GL contexts
    pyrender leaves its EGL context current after every render
    (``make_uncurrent`` does nothing), and a moderngl context of the same
    thread then drew into pyrender's context (measured: a segmentation
    fault in the next moderngl render). Every pyrender call here is
    bracketed by :func:`_egl_current` / :func:`_egl_restore`
    (``eglGetCurrentDisplay/Surface/Context`` before, ``eglMakeCurrent``
    after, through PyOpenGL's EGL bindings); with nothing current before,
    the thread is left with no context. Further, pyrender's
    ``EGLPlatform.delete_context`` calls ``eglTerminate`` on the display, and
    that EGLDisplay (one per device) is the one moderngl uses: terminating
    it breaks moderngl (``EGL_BAD_DISPLAY``) and any later pyrender renderer.
    :meth:`PyrenderRenderer.release` (and the OffscreenRenderer subclass
    made here, also on garbage collection) destroys only pyrender's context
    and leaves the display initialized until the process ends.

Frame
    ``position`` from the SEG depth along pixel-centre rays (world, float64,
    NaN where nothing is seen); ``normal`` estimated from those positions
    (one-sided differences within one object, facing the camera; NaN where
    unknown): pyrender does not expose interpolated normals; ``object_id``
    from the SEG render; ``shaded``: the ordinary frame decoded with
    ``pow(c, 2.2)``, pyrender's own BRDF (0.96 albedo ``(1 - F) / pi`` plus
    GGX specular), clipped at 1 by its 8-bit output: an image, not
    texval's radiance.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import sys
import time

import numpy as np

from texval.conventions import any_perpendicular, decode_gamma22, look_at_matrix, rebase
from texval.errors import EnvironmentMissing, TexvalError
from texval.rasterized.capabilities import Capabilities
from texval.results import Frame, LightFrame
from texval.scenes.model import Scene, Texture

log = logging.getLogger(__name__)

#: Unshadowed pixels below this 8-bit level (of 255) are "no light reaches": V = 1.
UNSHADOWED_MIN_LEVEL = 16
#: Peak linear value aimed at in the unshadowed visibility render (below 1 so nothing clips).
PEAK_TARGET = 0.9
#: Upper bound of pyrender's BRDF (albedo 1, metallic 0, roughness 1) per unit irradiance:
#: diffuse 0.96 (1 - F) / pi <= 0.306 plus its GGX specular <= F / (2 pi) <= 0.16.
BRDF_BOUND = 0.5
#: innerConeAngle = outerConeAngle * SPOT_INNER_FRACTION (a hard edge, as far as pyrender allows).
SPOT_INNER_FRACTION = 1.0 - 1e-4
#: pyrender's shadow filter, as sweep rows name it.
FILTER_NAME = "pyrender-pcf3-bilinear"
#: pyrender's fixed depth bias (mesh.frag, shadow_calc).
BIAS_FORMULA = "compare = z - max(0.001 * (1 - n.l), 0.0001) / w_clip (z: window depth 0..1 in the light's map); shadowed where compare > stored"
POINT_REASON = "pyrender has no point-light shadows (PointLight._generate_shadow_texture raises NotImplementedError)"
AREA_REASON = "pyrender has no area lights (only directional, point and spot lights)"

_GL_RENDERBUFFER = 0x8D41
_GL_RENDERBUFFER_SAMPLES = 0x8CAB
_GL_TEXTURE_WIDTH = 0x1000
_GL_TEXTURE_HEIGHT = 0x1001
_GL_TEXTURE_DEPTH_SIZE = 0x884A
_GL_TEXTURE_DEPTH_TYPE = 0x8C16
_GL_UNSIGNED_NORMALIZED = 0x8C17
_GL_FLOAT = 0x1406

_PYRENDER = None


# -- import and EGL -------------------------------------------------------------
def _opengl_platform_name() -> str | None:
    """Class name of PyOpenGL's chosen platform, or None when PyOpenGL has not chosen one yet."""
    mod = sys.modules.get("OpenGL.platform")
    if mod is None:
        return None
    plat = getattr(mod, "PLATFORM", None)
    return type(plat).__name__ if plat is not None else None


def _import_pyrender():
    """Import pyrender on PyOpenGL's EGL platform (the one place that sets ``PYOPENGL_PLATFORM``).

    Raises
    ------
    TexvalError
        PyOpenGL already chose another platform in this process, or
        ``PYOPENGL_PLATFORM`` names another platform.
    EnvironmentMissing
        EGL or pyrender cannot be loaded; the message names the Debian packages.
    """
    global _PYRENDER
    if _PYRENDER is not None:
        return _PYRENDER
    from texval.rasterized.gl import EGL_PACKAGES

    env = os.environ.get("PYOPENGL_PLATFORM")
    chosen = _opengl_platform_name()
    if chosen is not None and chosen != "EGLPlatform":
        raise TexvalError(
            f"the pyrender backend needs PyOpenGL on EGL, but OpenGL was already imported in this process with the "
            f"{chosen} platform (PYOPENGL_PLATFORM={env!r}); PyOpenGL fixes its platform at its first import: run the "
            "pyrender backend in a process that has not imported OpenGL, or set PYOPENGL_PLATFORM=egl before anything does"
        )
    if env is not None and env != "egl":
        raise TexvalError(f"the pyrender backend renders headless through EGL, but PYOPENGL_PLATFORM={env!r}: unset it or set it to 'egl'")
    os.environ["PYOPENGL_PLATFORM"] = "egl"
    try:
        import pyrender
        from OpenGL import EGL  # noqa: F401  (PyOpenGL's EGL bindings: saving and restoring contexts)
        from pyrender.platforms import egl as _egl  # noqa: F401  (loads libEGL now, not at the first render)
    except Exception as exc:  # ImportError, OSError from ctypes, RuntimeError from pyrender's EGL loader
        raise EnvironmentMissing(f"cannot load pyrender on EGL ({type(exc).__name__}: {exc}); install the Debian packages {EGL_PACKAGES}") from exc
    _PYRENDER = pyrender
    return pyrender


def _addr(p) -> int | None:
    """Address behind an EGL handle (None for EGL_NO_*)."""
    if p is None:
        return None
    try:
        return ctypes.cast(p, ctypes.c_void_p).value
    except (TypeError, ctypes.ArgumentError):
        return getattr(p, "value", None)


def _egl_current():
    """The calling thread's current EGL ``(display, draw, read, context)``."""
    from OpenGL import EGL

    return (EGL.eglGetCurrentDisplay(), EGL.eglGetCurrentSurface(EGL.EGL_DRAW), EGL.eglGetCurrentSurface(EGL.EGL_READ), EGL.eglGetCurrentContext())


def _egl_release(display) -> None:
    from OpenGL import EGL

    if display is not None and _addr(display) is not None:
        EGL.eglMakeCurrent(display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT)


def _egl_restore(saved, own_display, own_context=None) -> None:
    """Make ``saved`` current again; with nothing (or pyrender's ``own_context``) saved, leave no context current."""
    from OpenGL import EGL

    dpy, draw, read, ctx = saved
    if _addr(ctx) is None or (own_context is not None and _addr(ctx) == _addr(own_context)):
        _egl_release(own_display)
        return
    try:
        EGL.eglMakeCurrent(dpy, draw, read, ctx)
    except Exception as exc:  # the saved context was destroyed meanwhile (its owner released it)
        log.debug("could not restore the previous EGL context (%s); leaving none current", exc)
        _egl_release(own_display)


def _make_offscreen(pyrender, width: int, height: int):
    """A pyrender OffscreenRenderer whose ``delete()`` leaves the shared EGL display initialized.

    pyrender's ``EGLPlatform.delete_context`` calls ``eglTerminate`` on the
    display, the same EGLDisplay (one per device) that moderngl's contexts
    use. This subclass does what ``OffscreenRenderer.delete`` does except
    that call; its ``__del__`` (inherited) calls this ``delete``.
    """
    from texval.rasterized.gl import EGL_PACKAGES

    class SharedDisplayOffscreenRenderer(pyrender.OffscreenRenderer):
        def delete(self):
            plat, rend = getattr(self, "_platform", None), getattr(self, "_renderer", None)
            if plat is None:
                return
            from OpenGL import EGL

            try:
                plat.make_current()
                if rend is not None:
                    rend.delete()
            finally:
                if getattr(plat, "_egl_context", None) is not None:
                    _egl_release(plat._egl_display)
                    EGL.eglDestroyContext(plat._egl_display, plat._egl_context)
                plat._egl_context = None
                plat._egl_display = None  # no eglTerminate: the display is shared
                self._renderer = None
                self._platform = None

    try:
        return SharedDisplayOffscreenRenderer(width, height)
    except Exception as exc:  # EGLError, AssertionError (eglInitialize), RuntimeError, ValueError (no device)
        raise EnvironmentMissing(
            f"cannot create an EGL OpenGL 4.1 core context for pyrender ({type(exc).__name__}: {exc}); install the Debian packages {EGL_PACKAGES}"
        ) from exc


# -- scene conversion -----------------------------------------------------------
def _albedo_factor(mat) -> np.ndarray:
    """Constant linear RGB for the ordinary frame's baseColorFactor (see module docstring)."""
    if mat.type not in ("diffuse", "glossy") or mat.albedo is None:
        return np.zeros(3)
    alb = mat.albedo
    if isinstance(alb, Texture):
        rgb = np.asarray(alb.data, np.float64).reshape(-1, alb.data.shape[-1]).mean(axis=0)
    else:
        rgb = np.asarray(alb, np.float64).ravel()
    rgb = np.resize(rgb, 3)
    if mat.type == "glossy" and mat.specular is not None:
        s = mat.specular
        s = float(np.mean(s.data)) if isinstance(s, Texture) else float(np.asarray(s).ravel()[0])
        rgb = rgb * (1.0 - s)
    return np.clip(rgb, 0.0, 1.0)


def _material(pyrender, rgb):
    c = np.ones(4, np.float32)  # floats: pyrender divides integer colour vectors by 255
    c[:3] = np.asarray(rgb, np.float32)
    return pyrender.MetallicRoughnessMaterial(baseColorFactor=c, metallicFactor=0.0, roughnessFactor=1.0)


def _light_pose(light, origin) -> np.ndarray:
    """Camera-relative pose (light to world) with -z along the spot axis or the light's direction."""
    if light.type == "directional":
        d = light.direction
        return np.linalg.inv(look_at_matrix(np.zeros(3), d, any_perpendicular(d)))
    pos = np.asarray(light.position, np.float64) - origin
    if light.type == "spot":
        a = light.axis
        return np.linalg.inv(look_at_matrix(pos, pos + a, any_perpendicular(a)))
    pose = np.eye(4)
    pose[:3, 3] = pos
    return pose


def _make_light(pyrender, lt):
    rgb = np.asarray(lt.irradiance if lt.type == "directional" else lt.intensity, np.float64)
    peak = float(rgb.max()) if rgb.max() > 0 else 1.0
    color = (rgb / peak).astype(np.float32)
    if lt.type == "spot":
        outer = float(np.radians(lt.cutoff))
        return pyrender.SpotLight(color=color, intensity=peak, innerConeAngle=outer * SPOT_INNER_FRACTION, outerConeAngle=outer)
    if lt.type == "directional":
        return pyrender.DirectionalLight(color=color, intensity=peak)
    return pyrender.PointLight(color=color, intensity=peak)


class _PyScene:
    """One texval scene in pyrender: white and albedo mesh sets, the camera, two light objects per light."""

    def __init__(self, pyrender, scene: Scene):
        self.scene = scene
        cam = scene.camera
        self.origin = np.asarray(cam.position, np.float64)
        self.ps = pyrender.Scene(ambient_light=np.zeros(3, np.float32), bg_color=np.zeros(4, np.float32))
        self.white, self.real = [], []
        white = _material(pyrender, np.ones(3))
        for o in scene.objects:
            m = o.mesh
            pos = rebase(m.vertices, self.origin)
            nrm = np.ascontiguousarray(m.normals, np.float32)
            faces = np.ascontiguousarray(m.faces, np.int64)
            for mat, nodes in ((white, self.white), (_material(pyrender, _albedo_factor(scene.material_of(o))), self.real)):
                prim = pyrender.Primitive(positions=pos, normals=nrm, indices=faces, material=mat)
                nodes.append(self.ps.add(pyrender.Mesh([prim], name=f"obj{o.index}")))
        self.cam_pose = np.linalg.inv(look_at_matrix(np.zeros(3), cam.look_at - cam.position, cam.up))
        camera = pyrender.PerspectiveCamera(yfov=float(np.radians(cam.fov_y)), aspectRatio=cam.width / cam.height, znear=cam.near, zfar=cam.far)
        self.ps.add(camera, pose=self.cam_pose)
        #: light index -> (light for the visibility renders, light for the ordinary frame, pose)
        self.lights = {
            i: (_make_light(pyrender, lt), _make_light(pyrender, lt), _light_pose(lt, self.origin))
            for i, lt in enumerate(scene.lights)
            if lt.type in ("spot", "point", "directional")  # area lights: unsupported (AREA_REASON)
        }

    def show(self, white: bool):
        for n in self.white:
            n.mesh.is_visible = white
        for n in self.real:
            n.mesh.is_visible = not white


class PyrenderRenderer:
    """Renders texval scenes with pyrender and extracts its shadow factor V per pixel.

    Cheap to construct: pyrender is imported, and its EGL context made, on
    the first :meth:`render`, for the scene camera's resolution; the
    OffscreenRenderer is kept while that size stays the same. One instance
    per thread (EGL contexts belong to a thread); :meth:`release` when done.
    See the module docstring for every convention.
    """

    def __init__(self):
        self._pyrender = None
        self._osr = None
        self._size = None
        self._scene = None  # _PyScene of the last scene rendered

    # -- resources ------------------------------------------------------------
    def _offscreen(self, width: int, height: int):
        self._pyrender = _import_pyrender()
        if self._osr is not None and self._size == (width, height):
            return self._osr
        self._delete_offscreen()
        saved = _egl_current()
        osr = _make_offscreen(self._pyrender, width, height)
        _egl_restore(saved, osr._platform._egl_display, osr._platform._egl_context)
        self._osr, self._size = osr, (width, height)
        return osr

    def _delete_offscreen(self):
        osr, self._osr, self._size, self._scene = self._osr, None, None, None
        if osr is None or osr._platform is None:
            return
        saved = _egl_current()
        dpy, ctx = osr._platform._egl_display, osr._platform._egl_context
        try:
            osr.delete()
        finally:
            _egl_restore(saved, dpy, ctx)

    def release(self):
        """Delete the OffscreenRenderer and its GL objects (the shared EGL display stays initialized)."""
        self._delete_offscreen()

    def __del__(self):
        try:
            self.release()
        except Exception:
            pass

    @property
    def offscreen(self):
        """The current pyrender OffscreenRenderer (None before the first render or after release)."""
        return self._osr

    def scene_light(self, index: int, which: str = "visibility"):
        """The pyrender light object used for light ``index`` of the last scene (``visibility`` or ``frame``)."""
        if self._scene is None:
            raise KeyError(index)
        return self._scene.lights[index][0 if which == "visibility" else 1]

    @contextlib.contextmanager
    def _current(self):
        """pyrender's context current inside; the caller's EGL context current again afterwards."""
        saved = _egl_current()
        plat = self._osr._platform
        try:
            plat.make_current()
            yield
        finally:
            _egl_restore(saved, plat._egl_display, plat._egl_context)

    # -- GL queries (pyrender's context current) -------------------------------------
    @staticmethod
    def _texture_info(texture) -> dict:
        from OpenGL import GL

        GL.glBindTexture(GL.GL_TEXTURE_2D, texture._texid)
        try:
            q = lambda p: int(GL.glGetTexLevelParameteriv(GL.GL_TEXTURE_2D, 0, p))  # noqa: E731
            return {"width": q(_GL_TEXTURE_WIDTH), "height": q(_GL_TEXTURE_HEIGHT), "depth_bits": q(_GL_TEXTURE_DEPTH_SIZE), "depth_type": q(_GL_TEXTURE_DEPTH_TYPE)}
        finally:
            GL.glBindTexture(GL.GL_TEXTURE_2D, 0)

    @staticmethod
    def _read_depth_texture(texture) -> np.ndarray:
        """Window depths of a shadow texture, (R, R) float32, row 0 at v = 0 (GL order)."""
        from OpenGL import GL

        GL.glBindTexture(GL.GL_TEXTURE_2D, texture._texid)
        try:
            buf = GL.glGetTexImage(GL.GL_TEXTURE_2D, 0, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
        finally:
            GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        return np.frombuffer(buf, np.float32).reshape(texture.height, texture.width).copy()

    def _msaa_samples(self) -> int | None:
        from OpenGL import GL

        rb = getattr(self._osr._renderer, "_main_cb_ms", None)
        if rb is None:
            return None
        GL.glBindRenderbuffer(_GL_RENDERBUFFER, rb)
        try:
            return int(GL.glGetRenderbufferParameteriv(_GL_RENDERBUFFER, _GL_RENDERBUFFER_SAMPLES))
        finally:
            GL.glBindRenderbuffer(_GL_RENDERBUFFER, 0)

    # -- renders ----------------------------------------------------------------
    def _render(self, ps, flags, **kw):
        return self._osr.render(ps, flags, **kw)

    def _render_timing_shadow_pass(self, ps, flags):
        """Render with ``flags`` and time pyrender's shadow-map pass (``glFinish`` on both sides)."""
        from OpenGL import GL

        rend = self._osr._renderer
        orig = rend._shadow_mapping_pass
        times = []

        def timed(scene, light_node, fl):
            GL.glFinish()
            t0 = time.perf_counter()
            orig(scene, light_node, fl)
            GL.glFinish()
            times.append((time.perf_counter() - t0) * 1e3)

        rend._shadow_mapping_pass = timed  # this instance only, removed below
        try:
            out = self._render(ps, flags)
        finally:
            del rend._shadow_mapping_pass
        return out, float(sum(times))

    def _pixel_rays(self, scene: Scene, cam_pose) -> np.ndarray:
        """Camera-relative directions through the pixel centres, unit length along the view axis, (H, W, 3)."""
        cam = scene.camera
        w, h = cam.width, cam.height
        t = np.tan(np.radians(cam.fov_y) / 2.0)
        x = (2.0 * (np.arange(w) + 0.5) / w - 1.0) * t * (w / h)
        y = (1.0 - 2.0 * (np.arange(h) + 0.5) / h) * t
        d_cam = np.stack(np.broadcast_arrays(x[None, :], y[:, None], -np.ones((h, 1))), axis=-1)
        return d_cam @ cam_pose[:3, :3].T

    # -- the frame ------------------------------------------------------------------
    def render(self, scene: Scene, config, *, lights=None, keep_maps: bool = False) -> Frame:
        """One pyrender frame of ``scene`` and pyrender's shadow factor V for each light.

        Parameters
        ----------
        scene : Scene
        config : ShadowMapConfig
            Only ``resolution`` is used: pyrender's bias, filter and depth
            format are fixed (``meta["settings"]`` says so).
        lights : iterable of int, optional
            Light indices (default: every light that casts shadows).
        keep_maps : bool
            Also read each shadow map back: ``extra["shadow_map_depth"]``
            (window depths, (R, R), row 0 at v = 0), ``extra["light_matrix"]``
            (pyrender's camera-relative world-to-clip matrix of the map) and
            ``stored_depth`` (w' of the nearest texel, metres).

        Returns
        -------
        Frame
            ``backend="pyrender"``. Per light: ``visibility`` V (NaN where
            nothing is seen), ``depth`` w, ``texel_world``, ``pass_ms`` (the
            light's shadow-map pass), ``extra["unshadowed_level"]`` (8-bit
            level of the unshadowed render: V's precision) and
            ``extra["shadow_map"]`` (the GL texture's size and depth format);
            point and area lights: ``status="unsupported"``, ``visibility=None``.
            ``timing_ms["frame"]``: one ordinary warm frame with shadows.
        """
        if lights is None:
            lights = [i for i, lt in enumerate(scene.lights) if lt.casts_shadows]
        lights = list(lights)
        cam = scene.camera
        R = int(config.resolution)
        self._offscreen(cam.width, cam.height)
        py_light, py_renderer = sys.modules["pyrender.light"], sys.modules["pyrender.renderer"]
        saved_size = (py_light.SHADOW_TEX_SZ, py_renderer.SHADOW_TEX_SZ)
        with self._current():
            try:
                py_light.SHADOW_TEX_SZ = py_renderer.SHADOW_TEX_SZ = R
                return self._render_frame(scene, lights, R, keep_maps)
            finally:
                py_light.SHADOW_TEX_SZ, py_renderer.SHADOW_TEX_SZ = saved_size

    def _render_frame(self, scene: Scene, lights, R: int, keep_maps: bool) -> Frame:
        pyrender = self._pyrender
        F = pyrender.RenderFlags
        t_total = time.perf_counter()
        if self._scene is None or self._scene.scene is not scene:
            self._scene = _PyScene(pyrender, scene)
        pys = self._scene
        ps, origin = pys.ps, pys.origin
        shadow_flag = {"spot": F.SHADOWS_SPOT, "directional": F.SHADOWS_DIRECTIONAL}
        for i in lights:  # a changed resolution: new shadow textures (pyrender makes them once per light)
            if scene.lights[i].type in shadow_flag:
                for pl in pys.lights[i][:2]:
                    if pl.shadow_texture is not None and pl.shadow_texture.width != R:
                        pl.shadow_texture = None  # deletes the old texture (our context is current)
        timing = {}

        # coverage, object ids and depth at the pixel centres: SEG renders with GL_MULTISAMPLE off
        t0 = time.perf_counter()
        pys.show(white=False)
        seg_map = {n: np.array([(k + 1) & 255, ((k + 1) >> 8) & 255, ((k + 1) >> 16) & 255]) for k, n in enumerate(pys.real)}
        seg, depth = self._render(ps, F.SEG, seg_node_map=seg_map)
        code = seg[..., 0].astype(np.int64) | (seg[..., 1].astype(np.int64) << 8) | (seg[..., 2].astype(np.int64) << 16)
        valid = depth > 0
        object_id = np.where(valid, code - 1, -1).astype(np.int32)
        rel = self._pixel_rays(scene, pys.cam_pose) * depth[..., None].astype(np.float64)
        rel[~valid] = np.nan
        timing["seg"] = (time.perf_counter() - t0) * 1e3

        frames, views, tex_info = [], {}, {}
        pys.show(white=True)
        scale = float(ps.scale)
        for i in lights:
            lt = scene.lights[i]
            if lt.type not in shadow_flag:
                reason = POINT_REASON if lt.type == "point" else AREA_REASON
                frames.append(LightFrame(index=i, type=lt.type, visibility=None, status="unsupported", reason=reason))
                continue
            pl, _, pose = pys.lights[i]
            t0 = time.perf_counter()
            pl.color = np.ones(3, np.float32)
            pl.intensity = self._visibility_intensity(lt, pose, rel, valid)
            node = ps.add(pl, pose=pose)
            extra = {}
            try:
                for _attempt in range(4):
                    c0, _ = self._render(ps, F.NONE)
                    if not np.any(c0[..., 1][valid] == 255):
                        break
                    log.warning("pyrender visibility render of light %d clipped; quartering its intensity", i)
                    pl.intensity = pl.intensity / 4.0
                (c1, _), pass_ms = self._render_timing_shadow_pass(ps, shadow_flag[lt.type])
                info = self._texture_info(pl.shadow_texture)
                if keep_maps:
                    v_l, p_l = self._osr._renderer._get_light_cam_matrices(ps, node, shadow_flag[lt.type])
                    extra["light_matrix"] = p_l @ v_l
                    extra["shadow_map_depth"] = self._read_depth_texture(pl.shadow_texture)
            finally:
                ps.remove_node(node)
            lu, ls = c0[..., 1], c1[..., 1]
            V = np.ones(lu.shape, np.float64)
            np.divide(decode_gamma22(ls), decode_gamma22(lu), out=V, where=lu >= UNSHADOWED_MIN_LEVEL)
            V = np.clip(V, 0.0, 1.0)
            V[~valid] = np.nan
            timing[f"visibility_{i}"] = (time.perf_counter() - t0) * 1e3
            timing[f"depth_pass_{i}"] = pass_ms
            tex_info[i] = info
            w, tw, view = _light_depth_and_texel(lt, pose, pl._get_shadow_camera(scale), ps, origin, rel, R)
            views[i] = view
            stored = None
            if keep_maps:
                stored = _stored_depth(extra["light_matrix"], extra["shadow_map_depth"], rel, lt.type, view)
            extra.update(unshadowed_level=lu.copy(), shadow_map=info, visibility_intensity=float(pl.intensity))
            frames.append(
                LightFrame(
                    index=i,
                    type=lt.type,
                    visibility=V.astype(np.float32),
                    depth=w.astype(np.float32),
                    stored_depth=stored,
                    texel_world=tw.astype(np.float32),
                    pass_ms=pass_ms,
                    extra=extra,
                )
            )

        # the ordinary frame, twice: the first compiles and re-creates shadow textures, the second is timed
        frame_flags = 0
        for i in lights:
            frame_flags |= shadow_flag.get(scene.lights[i].type, 0)
        pys.show(white=False)
        nodes = [ps.add(pys.lights[i][1], pose=pys.lights[i][2]) for i in lights if i in pys.lights]
        try:
            self._render(ps, frame_flags)
            t0 = time.perf_counter()
            color, _ = self._render(ps, frame_flags)
            timing["frame"] = (time.perf_counter() - t0) * 1e3
            # what an application using pyrender pays for the technique: that same ordinary frame
            # (its shadow passes, the lit pass, the read-back); nothing else of texval's is in it
            timing["technique"] = timing["frame"]
        finally:
            for n in nodes:
                ps.remove_node(n)
        msaa = self._msaa_samples()
        from OpenGL import GL

        gl_renderer = GL.glGetString(GL.GL_RENDERER)
        timing["total"] = (time.perf_counter() - t_total) * 1e3

        depth_format = "unknown"
        if tex_info:
            inf = next(iter(tex_info.values()))
            key = (inf["depth_bits"], inf["depth_type"])
            depth_format = {(24, _GL_UNSIGNED_NORMALIZED): "d24", (32, _GL_FLOAT): "d32f"}.get(key, f"{key[0]}-bit, type {key[1]:#x}")
        settings = {"resolution": R, "bias": "fixed", "slope_bias": "fixed", "normal_offset": "fixed", "filter": FILTER_NAME, "depth_format": depth_format, "cull": "none"}
        shaded = decode_gamma22(color).astype(np.float32)
        shaded[~valid] = 0.0
        return Frame(
            backend="pyrender",
            position=rel + origin,
            normal=_normals_from_positions(rel, object_id),
            object_id=object_id,
            shaded=shaded,
            lights=tuple(frames),
            timing_ms=timing,
            meta={
                "settings": settings,
                "bias_formula": BIAS_FORMULA,
                "light_views": views,
                "msaa_samples": msaa,
                "unshadowed_min_level": UNSHADOWED_MIN_LEVEL,
                "gl_renderer": gl_renderer.decode(errors="replace") if gl_renderer else "",
                "pyrender_version": str(getattr(pyrender, "__version__", "")),
                "shaded": "pyrender's own image: 8-bit pow(c, 1/2.2) decoded, clipped at 1, its glTF metallic-roughness BRDF",
            },
        )

    @staticmethod
    def _visibility_intensity(lt, pose, rel, valid) -> float:
        """Light intensity that keeps the unshadowed visibility render below PEAK_TARGET (see module docstring)."""
        e_max = 1.0
        if lt.type != "directional":
            d2 = np.sum((rel[valid] - pose[:3, 3]) ** 2, axis=-1)
            if d2.size:
                e_max = 1.0 / max(float(d2.min()), 1e-12)
        return PEAK_TARGET / (BRDF_BOUND * e_max)


def _light_depth_and_texel(lt, pose, cam_l, ps, origin, rel, R):
    """Light-space depth w, texel width per pixel and the view echo, from pyrender's shadow camera."""
    axis = -pose[:3, 2]
    if lt.type == "spot":
        w = (rel - pose[:3, 3]) @ axis
        tan_half = float(np.tan(cam_l.yfov / 2.0))
        tw = 2.0 * w * tan_half / R
        view = {"near": float(cam_l.znear), "far": float(cam_l.zfar), "tan_half": tan_half, "yfov_deg": float(np.degrees(cam_l.yfov)), "window": 0.0}
        return w, tw, view
    s = float(ps.scale)
    loc = np.asarray(ps.centroid, np.float64) - axis * s  # pyrender: c - direction * s
    w = (rel - loc) @ axis - float(cam_l.znear)
    window = 2.0 * float(cam_l.xmag)
    tw = np.where(np.isnan(w), np.nan, window / R)
    view = {"near": float(cam_l.znear), "far": float(cam_l.zfar), "window": window, "tan_half": 0.0, "map_origin": (loc + origin).tolist()}
    return w, tw, view


def _stored_depth(light_matrix, dmap, rel, light_type, view) -> np.ndarray:
    """w' (metres) of the nearest texel of pyrender's map at each pixel (REPEAT wrap, as its sampler)."""
    R = dmap.shape[0]
    h = np.concatenate([rel, np.ones(rel.shape[:-1] + (1,))], axis=-1) @ np.asarray(light_matrix, np.float64).T
    uv = h[..., :2] / h[..., 3:4] * 0.5 + 0.5
    ok = np.all(np.isfinite(uv), axis=-1)
    ij = np.where(ok[..., None], np.floor(np.nan_to_num(uv) * R), 0).astype(np.int64) % R
    z = dmap[ij[..., 1], ij[..., 0]].astype(np.float64)
    n, f = view["near"], view["far"]
    if light_type == "spot":
        w = 2.0 * f * n / ((f + n) - (2.0 * z - 1.0) * (f - n))
    else:
        w = z * (f - n)
    return np.where(ok, w, np.nan).astype(np.float32)


def _normals_from_positions(rel: np.ndarray, object_id: np.ndarray) -> np.ndarray:
    """Geometric normals estimated from camera-relative positions, facing the camera (NaN where unknown)."""

    def tangent(axis):
        fwd = np.full_like(rel, np.nan)
        same = np.zeros(object_id.shape, bool)
        if axis == 1:
            fwd[:, :-1] = rel[:, 1:] - rel[:, :-1]
            same[:, :-1] = (object_id[:, 1:] == object_id[:, :-1]) & (object_id[:, :-1] >= 0)
            bwd = np.roll(fwd, 1, axis=1)
            same_b = np.roll(same, 1, axis=1)
            bwd[:, 0], same_b[:, 0] = np.nan, False
        else:
            fwd[:-1] = rel[1:] - rel[:-1]
            same[:-1] = (object_id[1:] == object_id[:-1]) & (object_id[:-1] >= 0)
            bwd = np.roll(fwd, 1, axis=0)
            same_b = np.roll(same, 1, axis=0)
            bwd[0], same_b[0] = np.nan, False
        lf = np.where(same, np.linalg.norm(np.nan_to_num(fwd), axis=-1), np.inf)
        lb = np.where(same_b, np.linalg.norm(np.nan_to_num(bwd), axis=-1), np.inf)
        use_f = same & (lf <= lb)
        return np.where(use_f[..., None], fwd, np.where(same_b[..., None], bwd, np.nan))

    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.cross(tangent(1), tangent(0))
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        flip = np.einsum("hwc,hwc->hw", n, rel) > 0
    n[flip] *= -1.0
    n[object_id < 0] = np.nan
    return n.astype(np.float32)


#: What the pyrender peer can do, with the reason for what it cannot
#: (the backend registry, :mod:`texval.rasterized.backends`, reads it).
MAPS_REASON = "texval's pyrender peer has no light maps, alpha-tested shadows or texval's glossy BRDF"
REFLECTION_REASON = "pyrender has no environment or reflection mapping"
CAPABILITIES = Capabilities(
    "pyrender",
    lights=("spot", "directional"),
    maps=("shadow-2d",),
    filters=(FILTER_NAME,),
    missing={
        **{("bias_mode", m): f"pyrender's depth bias is fixed: {BIAS_FORMULA}" for m in ("constant", "receiver-plane", "adaptive")},
        ("light", "point"): POINT_REASON,
        **{("light", t): AREA_REASON for t in ("rect", "disk", "sphere")},
        ("map", "area"): AREA_REASON,
        ("map", "shadow-cube"): POINT_REASON,
        **{("map", m): MAPS_REASON for m in ("light-map", "opacity", "specular")},
        ("map", "ibl-prefilter"): REFLECTION_REASON,
        **{("reflection", m): REFLECTION_REASON for m in ("cube", "sphere", "box")},
    },
)
