"""Hypothesis strategies over scene format 1, written out as real TOML files.

:func:`scene_docs` draws a scene as a plain document (the TOML's tables as
dicts and lists); :func:`write_scene` writes it, with the textures it names,
as a ``.toml`` file that the loader reads like any user's file. The draws
cover the corners of the format (the scene-format contract's tables):

* every light type (spot, point, directional, rect, disk, sphere), 1 to 4 of
  them, some with ``casts_shadows = false``, some facing away from
  everything, one inside a closed box;
* every material type at its extremes: albedo 0 and 1, specular 0 and 1 (as a
  number and as an all-0 or all-1 specular map), roughness near 0 and 1,
  emission 0, mirrors, and opacity maps that are all 0 or all 1;
* objects outside every light and view, behind the camera, 1 mm and 10 km in
  size, coplanar planes and intersecting boxes;
* views from 1 x 1 pixel to wide non-square ones (kept small: the property
  test renders hundreds of scenes).

:func:`permuted` and :func:`scaled` make the variants of a document that the
invariance properties compare: the same world with its lights or objects
listed in another order, and the whole world scaled uniformly (lengths times
``s``, point and spot intensities times ``s**2`` so that the irradiance at
every scaled point is unchanged; radiance and directional irradiance do not
change with scale).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

from hypothesis import strategies as st

#: Views: 1 x 1 up to wide non-square, all small (the reference renders each pixel exactly).
RESOLUTIONS = [(1, 1), (1, 2), (3, 1), (2, 2), (5, 3), (7, 7), (8, 6), (12, 9), (16, 4), (24, 3), (6, 16), (16, 12)]

LIGHT_TYPES = ("spot", "point", "directional", "rect", "disk", "sphere")
AREA_TYPES = ("rect", "disk", "sphere")
#: The draw of a light's type: every type, the delta lights twice as often (an area light's reference is a Monte
#: Carlo estimate, several times the cost of an exact one).
LIGHT_DRAW = ("spot", "spot", "point", "point", "directional", "directional", *AREA_TYPES)
#: The draw of the number of lights (1 to 4, fewer more often).
LIGHT_COUNTS = (1, 1, 1, 2, 2, 3, 4)

#: Texture files a document may name (written by :func:`write_scene`): constant grey images.
TEXTURES = {"zero.png": 0, "one.png": 255, "half.png": 128}


def _f(x: float) -> float:
    """A float rounded to 6 significant digits (short TOML; the value the file holds is the value used)."""
    return float(f"{x:.6g}")


def _vec(draw, lo, hi, n=3):
    return [_f(draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))) for _ in range(n)]


def _colour(draw, lo=0.0, hi=1.0):
    """A colour at an extreme (all lo, all hi) or in between."""
    kind = draw(st.sampled_from(["lo", "hi", "mid", "mixed"]))
    if kind == "lo":
        return [lo] * 3
    if kind == "hi":
        return [hi] * 3
    if kind == "mid":
        v = _f(draw(st.floats(lo, hi)))
        return [v] * 3
    return [_f(draw(st.floats(lo, hi))) for _ in range(3)]


@st.composite
def materials(draw, name: str, textured_ok: bool):
    """One material table: its type, then every key at an extreme or in between."""
    t = draw(st.sampled_from(["diffuse", "diffuse", "glossy", "glossy", "mirror", "emissive"]))
    m: dict = {"type": t}
    if t in ("diffuse", "glossy"):
        m["albedo"] = _colour(draw)
    if t == "glossy":
        if textured_ok and draw(st.integers(0, 5)) == 0:  # a specular map: the radiance reference, the costly one
            m["specular"] = draw(st.sampled_from(["zero.png", "one.png"]))
        else:
            m["specular"] = draw(st.sampled_from([0.0, 1.0, 0.5, _f(draw(st.floats(0.0, 1.0)))]))
        m["roughness"] = draw(st.sampled_from([1e-3, 0.01, 1.0, 0.3, _f(draw(st.floats(1e-3, 1.0)))]))
    if t == "emissive":
        m["radiance"] = draw(st.sampled_from([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.2, 0.5, 4.0]]))
    if textured_ok and draw(st.integers(0, 9)) == 0:
        m["opacity"] = draw(st.sampled_from(["zero.png", "one.png", "half.png"]))
    return m


def _size(draw, lo=0.05, hi=4.0):
    """A length: usually ordinary, sometimes 1 mm or 10 km."""
    return draw(st.sampled_from([1e-3, 1e4, None, None, None, None])) or _f(draw(st.floats(lo, hi)))


@st.composite
def lights(draw, i: int):
    """One light table (positions within a few metres of the origin, or far)."""
    t = draw(st.sampled_from(LIGHT_DRAW))
    away = draw(st.integers(0, 5)) == 0  # facing away from everything (up into the sky)
    pos = _vec(draw, -6.0, 6.0)
    pos[1] = _f(abs(pos[1]) + 1.0)
    look = [0.0, 20.0 + pos[1], 0.0] if away else _vec(draw, -1.5, 1.5)
    if look == pos:
        look = [pos[0], pos[1] - 1.0, pos[2]]
    lt: dict = {"type": t}
    power = draw(st.sampled_from([0.0, 1.0, 40.0, 400.0]))
    if t == "spot":
        lt.update(position=pos, look_at=look, cutoff=draw(st.sampled_from([0.5, 10.0, 45.0, 89.5, _f(draw(st.floats(1.0, 89.0)))])),
                  intensity=[power] * 3)
    elif t == "point":
        lt.update(position=pos, intensity=[power] * 3)
    elif t == "directional":
        d = [0.0, 1.0, 0.0] if away else _vec(draw, -1.0, 1.0)
        if not away and abs(d[1]) < 0.05:
            d[1] = -0.5
        else:
            d[1] = -abs(d[1])
        lt.update(direction=d, irradiance=[draw(st.sampled_from([0.0, 1.0, 3.0]))] * 3)
    elif t == "rect":
        lt.update(position=pos, look_at=look, size=[_f(draw(st.floats(0.01, 3.0))), _f(draw(st.floats(0.01, 3.0)))],
                  radiance=[draw(st.sampled_from([0.0, 1.0, 10.0]))] * 3)
    elif t == "disk":
        lt.update(position=pos, look_at=look, radius=_f(draw(st.floats(0.01, 1.5))), radiance=[draw(st.sampled_from([0.0, 1.0, 10.0]))] * 3)
    else:
        lt.update(position=pos, radius=_f(draw(st.floats(0.01, 1.0))), radiance=[draw(st.sampled_from([0.0, 1.0, 10.0]))] * 3)
    if draw(st.integers(0, 3)) == 0:
        lt["casts_shadows"] = False
    return lt


@st.composite
def objects(draw, material_names, textured_names, camera):
    """One object table: a plane, box or sphere, placed ordinarily, far away, behind the camera or tiny/huge."""
    shape = draw(st.sampled_from(["plane", "box", "sphere"]))
    usable = [n for n in material_names if shape == "plane" or n not in textured_names]
    o: dict = {"shape": shape, "material": draw(st.sampled_from(usable))}
    if shape == "plane":
        s = _size(draw, 0.2, 12.0)
        o["size"] = [s, draw(st.sampled_from([s, _f(draw(st.floats(0.2, 12.0)))]))]
    elif shape == "box":
        o["size"] = [_size(draw) for _ in range(3)]
    else:
        o["radius"] = _size(draw, 0.05, 2.0)
        o["subdivisions"] = draw(st.integers(0, 2))
    where = draw(st.sampled_from(["near", "near", "near", "far", "behind"]))
    if where == "near":
        t = _vec(draw, -2.5, 2.5)
    elif where == "far":
        t = [_f(draw(st.sampled_from([-1.0, 1.0])) * draw(st.floats(200.0, 5000.0))), _f(draw(st.floats(-50.0, 50.0))), 3000.0]
    else:  # behind the camera: beyond its position, away from look_at
        p, a = camera["position"], camera["look_at"]
        t = [_f(p[k] + 2.0 * (p[k] - a[k])) for k in range(3)]
    if t != [0.0, 0.0, 0.0]:
        o["translate"] = t
    if draw(st.booleans()):
        o["rotate"] = [_f(draw(st.floats(-180.0, 180.0))) for _ in range(3)]
    if draw(st.integers(0, 4)) == 0:
        o["scale"] = draw(st.sampled_from([0.5, 2.0, [1.0, 0.25, 3.0]]))
    if draw(st.integers(0, 4)) == 0:
        o["casts_shadows"] = False
    return o


@st.composite
def scene_docs(draw):
    """A format-1 scene document (see the module docstring)."""
    cam_pos = _vec(draw, -8.0, 8.0)
    cam_pos[1] = _f(abs(cam_pos[1]) + 0.5)
    look = _vec(draw, -1.0, 1.0)
    if abs(cam_pos[0] - look[0]) < 1e-3 and abs(cam_pos[2] - look[2]) < 1e-3:
        cam_pos[0] = _f(cam_pos[0] + 1.0)  # up = +y must not be parallel to the view direction
    w, h = draw(st.sampled_from(RESOLUTIONS))
    camera = {"position": cam_pos, "look_at": look, "fov_y": draw(st.sampled_from([10.0, 45.0, 60.0, 120.0, 178.0])),
              "resolution": [w, h]}
    n_mat = draw(st.integers(1, 4))
    mats, textured = {}, set()
    for k in range(n_mat):
        m = draw(materials(f"m{k}", textured_ok=True))
        mats[f"m{k}"] = m
        if any(isinstance(v, str) and v.endswith(".png") for v in m.values()):
            textured.add(f"m{k}")
    if len(textured) == len(mats):  # boxes and spheres need an untextured material
        mats["plain"] = {"type": "diffuse", "albedo": _colour(draw)}
    names = list(mats)
    objs = []
    if draw(st.integers(0, 3)) > 0:  # usually a floor
        objs.append({"shape": "plane", "size": [_size(draw, 4.0, 20.0)] * 2, "material": draw(st.sampled_from(names))})
    objs += draw(st.lists(objects(names, textured, camera), min_size=0 if objs else 1, max_size=4))
    special = draw(st.sampled_from(["none", "none", "coplanar", "intersecting", "light_in_box"]))
    light_list = [draw(lights(i)) for i in range(draw(st.sampled_from(LIGHT_COUNTS)))]
    if special == "coplanar":
        y = _f(draw(st.floats(0.0, 1.0)))
        mat = draw(st.sampled_from(names))  # one material: which of two coplanar surfaces is seen is not defined
        for dx in (0.0, 0.5):
            objs.append({"shape": "plane", "size": [2.0, 2.0], "translate": [dx, y, 0.0], "material": mat})
    elif special == "intersecting":
        plain = [n for n in names if n not in textured]
        for c in ([0.0, 0.5, 0.0], [0.4, 0.8, 0.3]):
            objs.append({"shape": "box", "size": [1.0, 1.0, 1.0], "translate": c, "material": draw(st.sampled_from(plain)),
                         "rotate": [0.0, 30.0, 0.0]})
    elif special == "light_in_box":
        plain = [n for n in names if n not in textured]
        objs.append({"shape": "box", "size": [1.0, 1.0, 1.0], "translate": [0.0, 3.0, 0.0], "material": draw(st.sampled_from(plain))})
        lt = light_list[0]
        for k in ("position",):
            if k in lt:
                lt[k] = [0.0, 3.0, 0.0]
        if lt["type"] in ("rect", "disk", "spot") and lt.get("look_at") == lt["position"]:
            lt["look_at"] = [0.0, 0.0, 0.0]
        if "size" in lt:
            lt["size"] = [0.2, 0.2]
        if "radius" in lt:
            lt["radius"] = 0.1
    emissive = any(mats[o["material"]]["type"] == "emissive" for o in objs)  # an emissive object, not just a material
    if emissive and special != "light_in_box" and draw(st.integers(0, 5)) == 0:
        light_list = []  # lit by emissive surroundings only (image-based lighting's unlit path; with delta lights, its lit path)
    return {"format": 1, "name": "generated", "camera": camera, "lights": light_list, "materials": mats, "objects": objs}


@st.composite
def ibl_options(draw):
    """The options of image-based lighting for one compare of a generated scene (few samples: the default run's cost).

    ``backend``: one in two draws Babylon.js, whose own image-based lighting (its peer) then grades the receivers; the
    test keeps it only for scenes without lights, where image-based lighting applies, and where Chromium runs
    (:func:`tests.test_generated_scenes.check`)."""
    return {"ibl": draw(st.sampled_from(["split-sum", "split-sum", "lobe", "off"])), "ibl_samples": draw(st.sampled_from([1, 4, 8])),
            "ibl_lod": draw(st.sampled_from(["filament", "linear"])), "irradiance": draw(st.sampled_from(["sh9", "convolve"])),
            "ibl_filtered": draw(st.sampled_from(["off", "on"])), "method": draw(st.sampled_from(["cube", "cube", "box", "sphere"])),
            "backend": draw(st.sampled_from(["moderngl", "babylon"]))}


# -- variants ----------------------------------------------------------------------------------------

def permuted(doc: dict, light_order, object_order) -> dict:
    """The same world with ``lights`` and ``objects`` listed in the given orders (``new[k] = old[order[k]]``)."""
    d = copy.deepcopy(doc)
    d["lights"] = [doc["lights"][i] for i in light_order]
    d["objects"] = [doc["objects"][i] for i in object_order]
    return d


def scaled(doc: dict, s: float) -> dict:
    """The whole world scaled by ``s`` about the origin (see the module docstring)."""
    d = copy.deepcopy(doc)

    def mul(v):
        return [x * s for x in v] if isinstance(v, list) else v * s

    cam = d["camera"]
    cam["position"], cam["look_at"] = mul(cam["position"]), mul(cam["look_at"])
    for k in ("near", "far"):
        if k in cam:
            cam[k] = cam[k] * s
    for lt in d["lights"]:
        for k in ("position", "look_at", "size"):
            if k in lt:
                lt[k] = mul(lt[k])
        if "radius" in lt:
            lt["radius"] = lt["radius"] * s
        if lt["type"] in ("spot", "point"):
            lt["intensity"] = [x * s * s for x in lt["intensity"]]
    for o in d["objects"]:
        if "translate" in o:
            o["translate"] = mul(o["translate"])
        if o["shape"] in ("plane", "box"):
            o["size"] = mul(o["size"])
        elif o["shape"] == "sphere":
            o["radius"] = o["radius"] * s
    return d


# -- TOML --------------------------------------------------------------------------------------------

def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"not a finite number: {v}")
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML value for {type(v).__name__}")


def to_toml(doc: dict) -> str:
    """The TOML text of a scene document (scalars first, then [camera], [[lights]], [materials.X], [[objects]])."""
    lines = [f"{k} = {_value(doc[k])}" for k in ("format", "name", "description") if k in doc]
    lines += ["", "[camera]"] + [f"{k} = {_value(v)}" for k, v in doc["camera"].items()]
    for lt in doc.get("lights", []):
        lines += ["", "[[lights]]"] + [f"{k} = {_value(v)}" for k, v in lt.items()]
    for name, m in doc["materials"].items():
        lines += ["", f"[materials.{name}]"] + [f"{k} = {_value(v)}" for k, v in m.items()]
    for o in doc["objects"]:
        lines += ["", "[[objects]]"] + [f"{k} = {_value(v)}" for k, v in o.items()]
    return "\n".join(lines) + "\n"


def write_textures(directory: Path) -> None:
    """The constant 4 x 4 greyscale PNGs of :data:`TEXTURES` in ``directory`` (once)."""
    from PIL import Image

    for name, q in TEXTURES.items():
        p = Path(directory) / name
        if not p.exists():
            Image.new("L", (4, 4), q).save(p)


def write_scene(doc: dict, directory: Path, stem: str = "scene") -> Path:
    """``doc`` as ``directory/stem.toml``, with the textures it may name beside it."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    write_textures(directory)
    path = directory / f"{stem}.toml"
    path.write_text(to_toml(doc))
    return path
