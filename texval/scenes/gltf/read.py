"""Read glTF 2.0 scenes (``.gltf`` and ``.glb``) into the :mod:`texval.scenes.model`.

:func:`read_gltf` gives the same frozen :class:`~texval.scenes.model.Scene`
as a TOML file of scene format 1: world-space float64 triangles, the camera,
the lights and format-1 materials. Anything it cannot represent exactly is
refused with a :class:`~texval.errors.SceneError` naming the file and the JSON
path (``scene.gltf: meshes[0].primitives[1].attributes.POSITION: accessor 7
does not exist``), or, where the difference cannot change a rendered pixel of
what texval measures, passed with a warning (logged, and returned).

Module layout
    This module holds the entry points; :mod:`~texval.scenes.gltf.container`
    reads the GLB chunks (the one GLB reader of texval), the JSON, buffers
    and accessors, :mod:`~texval.scenes.gltf.traversal` the node hierarchy,
    meshes and primitives, :mod:`~texval.scenes.gltf.materials` images,
    textures and materials, and :mod:`~texval.scenes.gltf.lights` the lights
    and the camera. Every value is checked with the validation kit
    :mod:`texval.scenes.validate`, the TOML reader's own, so one fault reads
    the same in both formats.

Library choice
    The JSON is read with the standard library and checked key by key;
    pygltflib 1.16.5 writes (:mod:`texval.scenes.gltf.write`). Neither glTF
    library reads strictly enough for texval's rule that bad input gets one
    line naming the key: pygltflib's reader (dataclasses-json) coerces
    values (an accessor ``count`` of 5.7 becomes 5, ``"5"`` becomes 5) and
    fails with tracebacks that name no JSON path, and its GLB reader accepts
    truncated chunks; trimesh's glTF loader reads geometry and the node
    graph leniently (cycles, out-of-range indices and wrong accessor types
    surface as numpy errors or are skipped), reads only the first camera and
    drops ``KHR_lights_punctual``. The accessor decoding that both would
    otherwise do is a few lines of numpy here, with the range checks that
    give the JSON path. trimesh stays the independent second reader in the
    tests (the triangles of every file written are checked against it).

What is read
    * The scene ``scene`` (else ``scenes[0]``); its node trees depth first, in
      order. Node transforms: ``matrix`` (column-major) or TRS, ``T * R * S``
      with the unit quaternion ``[x, y, z, w]`` (a norm off 1 by up to
      1e-3, float32 rounding, is normalised; more is an error); a parent's
      world matrix times the child's. A node reached twice (a cycle or two
      parents) is an error.
    * Mesh primitives: mode 4 (triangles), 5 (strip) and 6 (fan), the last
      two split into triangles as the specification orders them, dropping
      the strips' stitching triangles that repeat an index; modes 0-3
      (points, lines) are skipped with a warning (they are not surfaces).
      ``POSITION`` (VEC3 float), ``NORMAL`` (VEC3 float), ``TEXCOORD_0``
      (VEC2 float, or normalised unsigned byte/short), ``indices`` (unsigned
      byte/short/int). One object per placed primitive, in traversal order,
      ``shape = "mesh"``, its ``transform`` the node's world matrix. As in
      the TOML loader: a primitive without ``NORMAL`` is flat shaded and
      stored unwelded (a zero-area triangle is then an error); with
      ``NORMAL`` the file's normals are used; a negative-determinant
      transform flips the winding; arrays are read-only float64. Sparse
      accessors, skins and non-zero morph weights are errors; animations are
      ignored with a warning (the rest pose is read).
    * Texture coordinates: glTF's UV (0, 0) is the top-left of the image,
      format 1's v = 1 is image row 0 (the top), so ``v_texval = 1 -
      v_gltf``; images are kept with row 0 at the top. Only ``TEXCOORD_0``.
      texval samples bilinearly with clamp-to-edge: coordinates outside
      [0, 1] under a repeating sampler (the glTF default) get a warning.
    * The camera: the first placed camera in traversal order, or the one
      ``camera`` names (:func:`parse_camera`). Perspective only: ``yfov``
      (to degrees, in (1, 179)), ``znear``, ``zfar`` (absent means infinite:
      ``far`` is fitted to the scene bounds as the TOML loader does). The
      view looks down the node's -z with +y up. Resolution: the camera's
      ``extras.resolution`` ``[W, H]``, else ``view_resolution``, else 512
      pixels high at ``aspectRatio`` (square without one); a resolution
      whose aspect differs from ``aspectRatio`` by more than half a pixel of
      width is an error. ``look_at`` is 1 m in front of the camera.
    * Lights (``KHR_lights_punctual``), in traversal order: ``spot`` (hard
      cone at ``outerConeAngle``, which must be under pi/2; the
      ``innerConeAngle`` kept as ``SpotLight.inner_cutoff``, degrees, and not
      rendered), ``point``, ``directional`` (the node's -z). Intensities
      converted by :func:`texval.conventions.photometric_to_radiometric`
      (candela and lux at 1/683 W per lumen). A node's
      ``extras.texval.casts_shadows`` (false) sets ``casts_shadows`` of its
      object or light. What texval's lights cannot model is named, with the
      light (its ``name``, else its index), in one warning line each:

      =====================================  ===================================================
      in the file                            read as
      =====================================  ===================================================
      inner = outer (to 1e-6 relative)       the hard cone it means, with one note line (the
                                             specification asks for inner < outer; three.js's
                                             ``GLTFExporter`` writes equal angles for a
                                             penumbra-0 ``SpotLight``)
      outer x SPOT_BEAM_FRACTION <= inner    a hard cone, silently (the band texval writes and
                                             gives Mitsuba,
                                             :data:`~texval.conventions.SPOT_BEAM_FRACTION`)
      a smaller inner (glTF's default 0)     a hard cone at the outer angle: the smooth falloff
                                             in between is not modelled (warning)
      inner > outer                          error
      ``range`` covering every vertex        no range: inverse square everywhere, where a
                                             renderer may fade toward the range (the warning
                                             gives the suggested window 1 - (d/range)^4 at the
                                             farthest vertex)
      ``range`` short of a vertex            error: the light would not reach part of the scene
      ``range`` on a directional light       ignored (the specification does not define it)
      ``spot`` on a point/directional        ignored
      other keys, a light's ``extensions``   ignored
      =====================================  ===================================================

    * Materials (``pbrMetallicRoughness``; a primitive without one gets
      glTF's default material: white, metallic 1, roughness 1):

      ==========================================  =============================================
      glTF                                        format 1
      ==========================================  =============================================
      ``emissiveFactor`` non-zero                 ``emissive``, radiance = factor x texture x
                                                  ``KHR_materials_emissive_strength``
                                                  (unconverted, see :mod:`texval.conventions`);
                                                  a base colour that is not black is an error
      metallic m = 0                              ``diffuse``, albedo = base colour factor x
                                                  texture (the dielectric's 4 % specular
                                                  reflection, F0 = 0.04, is dropped)
      m = 1 and roughness r = 0                   ``mirror`` (a tinted base colour is dropped,
                                                  with a warning: format 1's mirror reflects 1)
      other m with r > 0                          ``glossy``: albedo = base colour, specular
                                                  weight s = m (with a metallic-roughness
                                                  texture: s = metallicFactor x its blue
                                                  channel, the specular map), GGX alpha = r^2
      0 < m < 1 (or a varying m) with r = 0       error: a partial mirror has no format-1 form
      ==========================================  =============================================

      s = m makes the diffuse part exact, (1 - m) x base colour / pi as in
      glTF; the specular lobe is format 1's white GGX (Fresnel 1), where
      glTF tints a metal by its base colour and uses Schlick's Fresnel.
      Roughness is one number in format 1: a metallic-roughness texture
      whose green channel varies by more than 2/255 is an error.
      ``alphaMode`` MASK gives the opacity map (base colour alpha factor x
      texture alpha, linear) and ``Material.alpha_cutoff`` = ``alphaCutoff``
      (default 0.5), which :func:`scene_alpha_cutoff` hands to the runner as
      the default alpha threshold; BLEND is an error unless its alpha is 1
      everywhere (then it is opaque); OPAQUE ignores alpha. Normal maps are
      ignored with a warning, occlusion maps (indirect light only) silently.
      Colour textures (base colour, emission) are decoded from sRGB when
      stored in 8 bits, by the TOML reader's own
      :func:`~texval.scenes.images.read_texture`; data channels (alpha,
      metallic, roughness) are linear.
    * Textures from external files (URIs relative to the file,
      percent-decoded), data URIs (base64) and buffer views (GLB).
      ``Texture.path`` is the file holding the bytes: the image file, or the
      glTF file itself for embedded images. Every external file read
      (buffers and images) is listed in ``Scene.mesh_files``, so
      :meth:`Scene.files` names every file the scene depends on, and the
      scene cache checks them all.
    * ``extensionsRequired`` naming an extension outside
      :data:`SUPPORTED_EXTENSIONS` is an error naming it; such an extension
      in ``extensionsUsed`` only is a warning.
    * Names: the scene's ``name`` when it matches ``[a-z0-9_-]+``, else the
      file's stem made to match; ``extras.description`` of the scene. A
      material keeps its glTF name when it has a unique one, else
      ``material_<i>``.
    * A scene without triangles, or without any light (no placed
      ``KHR_lights_punctual`` light and no emissive material), is an error.
"""

from __future__ import annotations

import os
from pathlib import Path

from texval.errors import SceneError
from texval.scenes.gltf.container import (  # noqa: F401 (the constants stay importable from here)
    BYTE,
    CLAMP_TO_EDGE,
    FLOAT,
    SHORT,
    UNSIGNED_BYTE,
    UNSIGNED_INT,
    UNSIGNED_SHORT,
)
from texval.scenes.gltf.lights import (  # noqa: F401
    DEFAULT_VIEW_HEIGHT,
    MAX_RESOLUTION,
    SPOT_EQUAL_CONE_RTOL,
    parse_camera,
    parse_view_resolution,
)
from texval.scenes.gltf.traversal import SUPPORTED_EXTENSIONS, GltfReader, quaternion_matrix  # noqa: F401
from texval.scenes.model import Scene

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "DEFAULT_VIEW_HEIGHT",
    "read_gltf",
    "load_gltf",
    "scene_alpha_cutoff",
    "parse_camera",
    "parse_view_resolution",
]


def scene_alpha_cutoff(scene: Scene) -> float | None:
    """The alpha-test threshold the scene's file asks for, or None.

    That is the ``alpha_cutoff`` of its materials (glTF ``alphaCutoff`` with
    ``alphaMode`` MASK). texval's alpha threshold is one technique setting
    (``ShadowMapConfig.alpha_threshold``, ``--alpha-threshold``), so a runner
    uses this as the option's default when the user gives none. Raises
    SceneError when the materials ask for different cutoffs: one threshold
    cannot honour them all, and the user must choose.
    """
    used = {o.material for o in scene.objects}
    cut = {n: scene.materials[n].alpha_cutoff for n in sorted(used) if scene.materials[n].alpha_cutoff is not None}
    values = sorted(set(cut.values()))
    if not values:
        return None
    if len(values) > 1:
        listing = ", ".join(f"'{n}' {c:g}" for n, c in cut.items())
        raise SceneError(
            str(scene.source or scene.name),
            "materials",
            f"the materials' alpha cutoffs differ ({listing}); texval alpha-tests every material at one "
            "threshold: choose it with --alpha-threshold",
        )
    return float(values[0])



def read_gltf(path: str | os.PathLike, *, camera=None, view_resolution=None) -> tuple[Scene, list[str]]:
    """Read a ``.gltf`` or ``.glb`` file: ``(scene, warnings)``.

    Parameters
    ----------
    path : path-like
        The glTF file; URIs in it are relative to its folder.
    camera : int or str or None
        The camera: its index in ``cameras``, or its name (a camera's
        ``name``, else the name of the node that places it); a string of
        digits is an index. None: the first camera placed in the scene.
    view_resolution : (int, int) or str or None
        ``(W, H)`` (or ``"W,H"``) when the camera has no
        ``extras.resolution``; None: 512 pixels high at the camera's aspect.

    Returns
    -------
    scene : Scene
    warnings : list of str
        One line each (``file: json.path: what``), also logged as warnings.

    Raises
    ------
    SceneError
        For anything texval cannot read exactly (see the module docstring).
    OptionError
        For a malformed ``camera`` or ``view_resolution``.
    """
    r = GltfReader(Path(path), camera=camera, view_resolution=view_resolution)
    scene = r.read()
    return scene, list(r.warnings)


def load_gltf(path: str | os.PathLike, *, camera=None, view_resolution=None) -> Scene:
    """:func:`read_gltf` without the warnings (they are logged)."""
    return read_gltf(path, camera=camera, view_resolution=view_resolution)[0]

