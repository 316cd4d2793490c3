"""Read scene files of format 1 into the :mod:`texval.scenes.model`.

This module is the public face of the TOML reader; the work is done in

* :mod:`texval.scenes.toml_reader`: the keys of the file, checked with the
  validation kit :mod:`texval.scenes.validate` (shared with the glTF reader);
* :mod:`texval.scenes.images`: image files and textures;
* :mod:`texval.scenes.meshes`: mesh files through trimesh;
* :mod:`texval.scenes.geometry`: transforms, flat shading, clip distances.

:func:`load_scene_file` reads one TOML file (see ``scene-format.md``),
validates every key before anything is built, triangulates the objects in
world space (float64) and reads the textures. A file that breaks a rule is
refused with a :class:`~texval.errors.SceneError` naming the file, the key
path (``objects[2].rotate``, ``lights[0].cutoff``, ``materials.grey.albedo``,
``camera.fov_y``) and what was wrong. Nothing is ever silently fixed.

Geometry (before the object's transform):

* ``plane``: rectangle ``size = [sx, sz]`` in the xz plane centred at the
  origin, normal +y, two triangles; ``u = x / sx + 0.5`` (along +x),
  ``v = 0.5 - z / sz`` (along -z).
* ``box``: trimesh's ``creation.box``, flat shaded.
* ``sphere``: trimesh's ``creation.icosphere``, smooth normals (the
  normalised vertex position). Both are built by
  :mod:`texval.scenes.primitives`, which gives trimesh's arrays bit for bit
  without importing trimesh.
* ``mesh``: PLY, OBJ, glTF or GLB through trimesh (``process=False``, the
  file's node transforms applied). The file's UVs are kept; its vertex
  normals are used only when the file really has them (PLY ``nx/ny/nz``
  vertex properties, OBJ ``vn`` lines, glTF ``NORMAL`` attributes),
  otherwise the mesh is flat shaded.

Flat-shaded geometry is stored unwelded (one vertex per face corner with the
face normal). Faces are counter-clockwise seen from the front. The
object-to-world matrix is ``T * Rz * Ry * Rx * S``; normals are transformed
with the inverse transpose and renormalised, and a transform with negative
determinant has its winding flipped so that the geometric normal keeps
pointing to the front.
"""

from __future__ import annotations

from texval.scenes.geometry import fit_near_far, object_to_world, rotation_matrix, transform_geometry
from texval.scenes.images import read_image, read_texture
from texval.scenes.meshes import MESH_SUFFIXES
from texval.scenes.toml_reader import FORMAT, MAX_SUBDIVISIONS, load_scene_file

__all__ = [
    "load_scene_file",
    "rotation_matrix",
    "object_to_world",
    "transform_geometry",
    "fit_near_far",
    "read_texture",
    "read_image",
    "MESH_SUFFIXES",
    "FORMAT",
    "MAX_SUBDIVISIONS",
]
