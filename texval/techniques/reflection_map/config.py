"""The settings of a reflection map: a frozen config whose fields declare their options."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from texval.errors import OptionError
from texval.kit.options import flag, option

METHODS = ("cube", "sphere", "box")


def requirement(method: str):
    """What a reflection map of ``method`` needs of a backend: that reflection lookup."""
    from texval.rasterized.capabilities import Requirement

    return Requirement((("reflection", method),))
MAX_CUBE_RESOLUTION = 8192
#: The cube resolution of ``texval bench``'s reflection cases whose setting is "default"; the environment
#: variable ``TEXVAL_DEFAULT_CUBE_RESOLUTION`` overrides it (how the bench test injects a worse reflection setting).
DEFAULT_CUBE_RESOLUTION = 256


def parse_probes(text: str | None) -> list:
    """``--probe`` axis: ``center`` or points ``x,y,z`` separated by ``;`` (e.g. ``0,2,0;1,2,0``)."""
    if text is None or text.strip() in ("", "center", "centre"):
        return [None]
    out = []
    for item in text.split(";"):
        item = item.strip()
        if item in ("center", "centre"):
            out.append(None)
            continue
        parts = item.split(",")
        try:
            p = tuple(float(x) for x in parts)
        except ValueError:
            raise OptionError("--probe", f"{item!r} is not x,y,z") from None
        if len(p) != 3 or not all(np.isfinite(p)):
            raise OptionError("--probe", f"{item!r} is not three finite numbers x,y,z")
        out.append(p)
    return out


def _floats(value, n: int, option: str) -> tuple | None:
    if value is None:
        return None
    if isinstance(value, str):
        try:
            value = [float(x) for x in value.split(",")]
        except ValueError:
            raise OptionError(option, f"must be {n} comma-separated numbers, got {value!r}") from None
    try:
        vals = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise OptionError(option, f"must be {n} numbers, got {value!r}") from None
    if len(vals) != n:
        raise OptionError(option, f"must be {n} numbers, got {len(vals)}")
    if not all(math.isfinite(x) for x in vals):
        raise OptionError(option, f"must be finite numbers, got {value!r}")
    return vals


@dataclass(frozen=True)
class ReflectionConfig:
    """Settings of a reflection map.

    Attributes
    ----------
    method : {"cube", "sphere", "box"}
        ``--reflection``: plain cube map, sphere map regenerated for the
        view, or box-projected (parallax-corrected) cube map.
    cube_resolution : int
        ``--cube-resolution``: texels per cube-map face side (the sphere map
        is twice this on a side).
    probe : tuple of 3 floats or None
        ``--probe x,y,z``: the world capture point; default the centre of
        the mirror object's bounds.
    proxy_box : tuple of 6 floats or None
        ``--proxy-box xmin,ymin,zmin,xmax,ymax,zmax``: the box of the box
        projection (only with ``method="box"``); default the scene bounds.
    """

    method: str = field(default="cube", metadata=option(
        "--reflection", "Reflection map for mirror objects: cube, sphere or box.", kind=str, choices=METHODS,
        sweep="axis", sweep_default="cube,sphere,box", sweep_help="Reflection method axis (scenes with mirrors)."))
    cube_resolution: int = field(default=256, metadata=option(
        "--cube-resolution", "Cube-map face size in texels.", kind=int,
        sweep="axis", sweep_default="256", sweep_help="Cube-map resolution axis (scenes with mirrors)."))
    probe: tuple | None = field(default=None, metadata=option(
        "--probe", "Capture point x,y,z (default: centre of the mirror's bounds).", kind=str,
        sweep="axis", sweep_default=None, axis_parse=parse_probes,
        sweep_help="Capture points x,y,z separated by ';' ('center' = the mirror's centre)."))
    proxy_box: tuple | None = field(default=None, metadata=option(
        "--proxy-box", "Box projection proxy xmin,ymin,zmin,xmax,ymax,zmax (default: scene bounds).", kind=str))

    def __post_init__(self):
        cls = type(self)
        if self.method not in METHODS:
            raise OptionError(flag(cls, "method"), f"must be one of {', '.join(METHODS)}, got {self.method!r}")
        r = self.cube_resolution
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or not 1 <= int(r) <= MAX_CUBE_RESOLUTION:
            raise OptionError(flag(cls, "cube_resolution"), f"must be an integer in 1..{MAX_CUBE_RESOLUTION}, got {r!r}")
        object.__setattr__(self, "cube_resolution", int(r))
        object.__setattr__(self, "probe", _floats(self.probe, 3, flag(cls, "probe")))
        box = _floats(self.proxy_box, 6, flag(cls, "proxy_box"))
        if box is not None:
            if not all(box[i] < box[i + 3] for i in range(3)):
                raise OptionError(flag(cls, "proxy_box"), f"needs xmin < xmax, ymin < ymax and zmin < zmax, got {box}")
            if self.method != "box":
                raise OptionError(flag(cls, "proxy_box"), f"applies only to --reflection box, not {self.method}")
        object.__setattr__(self, "proxy_box", box)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["probe"] = list(self.probe) if self.probe is not None else None
        d["proxy_box"] = list(self.proxy_box) if self.proxy_box is not None else None
        return d
