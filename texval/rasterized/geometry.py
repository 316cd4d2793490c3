"""GPU buffers of a scene, shared by the moderngl techniques.

Vertices are uploaded camera-relative (:func:`texval.conventions.rebase`:
float64 subtraction, then float32) with their normals and texture
coordinates, one vertex and index buffer per object; textures as float32
with bilinear filtering and clamp-to-edge (the scene format's rule).
"""

from __future__ import annotations

import numpy as np

from texval.conventions import rebase

#: Vertex layout: position, normal, uv (float32).
ATTRIBUTES = (("in_pos", "3f"), ("in_normal", "3f"), ("in_uv", "2f"))


class SceneBuffers:
    """Vertex/index buffers per object and textures per material texture of one scene.

    Attributes
    ----------
    scene : Scene
    objs : list of (SceneObject, vbo, ibo)
    textures : dict of id(Texture) -> moderngl.Texture
    """

    def __init__(self, ctx, scene):
        import moderngl

        self.scene = scene
        origin = scene.camera.position
        self.objs = []
        for o in scene.objects:
            m = o.mesh
            uv = m.uvs if m.uvs is not None else np.zeros((len(m.vertices), 2))
            data = np.hstack([rebase(m.vertices, origin), m.normals.astype(np.float32), uv.astype(np.float32)])
            vbo = ctx.buffer(np.ascontiguousarray(data, dtype=np.float32).tobytes())
            ibo = ctx.buffer(np.ascontiguousarray(m.faces, dtype=np.int32).tobytes())
            self.objs.append((o, vbo, ibo))
        self.textures = {}
        for mat in scene.materials.values():
            for t in mat.textures:
                if id(t) not in self.textures:
                    d = np.ascontiguousarray(t.data, dtype=np.float32)
                    h, w, c = d.shape
                    tex = ctx.texture((w, h), c, d.tobytes(), dtype="f4")
                    tex.repeat_x = tex.repeat_y = False  # clamp to edge
                    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
                    self.textures[id(t)] = tex

    def release(self) -> None:
        for _, vbo, ibo in self.objs:
            vbo.release()
            ibo.release()
        for t in self.textures.values():
            t.release()
        self.objs, self.textures = [], {}


def vertex_array(ctx, prog, vbo, ibo):
    """A VAO of ``prog`` over the :data:`ATTRIBUTES` layout; attributes the program
    does not use (moderngl drops them) are skipped with padding."""
    fmt, attrs = [], []
    for name, f in ATTRIBUTES:
        if name in prog:
            fmt.append(f)
            attrs.append(name)
        else:
            fmt.append(f"{f[0]}x4")
    return ctx.vertex_array(prog, [(vbo, " ".join(fmt), *attrs)], index_buffer=ibo, index_element_size=4)
