"""Shader sources and uniforms, shared by the moderngl techniques.

Shaders are the ``.glsl`` files in ``texval/rasterized/glsl``; techniques
choose variants with ``#define`` lines inserted after ``#version`` and pass
every number as a uniform.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import numpy as np


@lru_cache(maxsize=None)
def glsl(name: str) -> str:
    """Source of a shader file shipped in ``texval/rasterized/glsl``."""
    return resources.files("texval.rasterized").joinpath("glsl", name).read_text()


def with_defines(src: str, defines: dict) -> str:
    """``src`` with one ``#define K V`` line per item right after its ``#version`` line."""
    head, rest = src.split("\n", 1)
    return head + "\n" + "".join(f"#define {k} {v}\n" for k, v in defines.items()) + rest


def set_uniform(prog, name: str, value) -> None:
    """Set a uniform if the program uses it (arrays go as float32 bytes)."""
    if name in prog:
        u = prog[name]
        if isinstance(value, np.ndarray):
            u.write(np.ascontiguousarray(value, dtype=np.float32).tobytes())
        else:
            u.value = value
