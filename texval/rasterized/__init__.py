"""Rasterized techniques (moderngl) and the pyrender peer.

OpenGL is imported lazily; contexts come only from
:func:`texval.rasterized.gl.gl_context`.
"""
