"""The reports' image viewer: the float data it reads and the block that embeds it in a page.

A viewer (``texval/reports/static/viewer.js`` and ``viewer.css``, inlined in
the page by the templates: it works opened from disk, with no server and no
network) shows one comparison's images on a canvas: flip (keys 1-9, Space
between the last two), swipe, zoom to 32 screen pixels per image pixel
(nearest neighbour), pan by drag, an exposure (EV) and a tone map (clamp, or
the ACES fit FLIP uses) for HDR images, a readout of the pixel under the
cursor and, where the section says which pixels are wrong, keys that step
through them largest error first. ``docs/reports.md`` describes it for users.

How the data reaches the page
    Every array is one ``<script type="application/octet-stream">`` element
    (a browser neither runs nor shows it) holding base64 text, with its name,
    shape, dtype and codec as ``data-`` attributes (:func:`block`). Linear
    images are IEEE half floats (``f2``: 11 significant bits, about 3.3
    decimal digits, range up to 65504: enough for radiance and visibility;
    a value above 65504 is stored as 65504, below -65504 as -65504, and NaN
    stays NaN); classes, object numbers and masks are ``u1``/``u2``/``i2``; an
    array whose values need more is ``f4``. The bytes of each array are split
    into byte planes (all first bytes, then all second bytes, ...), then
    zlib-compressed (codec ``shuffle-deflate``); the page undoes both with the
    browser's ``DecompressionStream("deflate")``. Planes compress far better
    than interleaved halves: a 0/1 visibility image shrinks to a few kB.
    The viewer's description (images, readout, pixel lists) is one
    ``<script type="application/json">`` element. An array two sections
    embed with the same bytes is written once on the page
    (:func:`texval.reports.assets.dedupe`).
"""

from __future__ import annotations

import base64
import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: dtype codes of :func:`data_block` and the numpy types they are.
DTYPES = {"f2": np.float16, "f4": np.float32, "u1": np.uint8, "u2": np.uint16, "i2": np.int16, "i4": np.int32}

#: Largest finite half float.
HALF_MAX = 65504.0

#: Pixel classes of a shadow comparison (the ``class`` array a technique writes), by code.
SHADOW_CLASSES = ("not a receiver", "agree", "acne", "leak", "boundary band")


def encode(array: np.ndarray, dtype: str) -> str:
    """``array`` as ``dtype`` (:data:`DTYPES`), byte planes shuffled, zlib-compressed, base64 text."""
    a = np.asarray(array)
    if dtype == "f2":
        a = np.clip(np.asarray(a, np.float32), -HALF_MAX, HALF_MAX)  # NaN passes clip unchanged
    a = np.ascontiguousarray(a.astype(DTYPES[dtype]))
    planes = a.view(np.uint8).reshape(-1, a.dtype.itemsize).T.tobytes()
    return base64.b64encode(zlib.compress(planes, 6)).decode("ascii")


def decode(text: str, dtype: str, shape) -> np.ndarray:
    """The inverse of :func:`encode` (tests and scripts read a page's data with it)."""
    t = np.dtype(DTYPES[dtype])
    raw = np.frombuffer(zlib.decompress(base64.b64decode(text)), np.uint8)
    return raw.reshape(t.itemsize, -1).T.copy().view(t).reshape(tuple(shape))


@dataclass
class ViewerData:
    """One viewer's arrays and description, rendered by ``viewer.html.j2`` (:func:`block`).

    ``images`` are the pictures the keys choose, in key order: dicts with
    ``label``, ``kind`` (``hdr``: linear RGB or grey under the exposure and
    tone map; ``unit``: linear values in [0, 1] shown as they are; ``signed``:
    a diverging false colour from ``-range`` to ``range`` with a colour bar;
    ``heat``: 0 to ``range`` in magma; ``overlay``: the ``class`` array over
    the grey reference), ``data`` (an array name) and ``unit`` (the colour
    bar's label). ``readout`` lists what the pixel readout prints: dicts with
    ``label``, ``data`` (an array) and ``kind``: absent for the value itself,
    ``name`` (``names[value]``, "nothing" out of range), ``bool`` (yes/no) or
    ``class`` (``classes[value]`` and the distance, px, to the nearest
    non-zero pixel of the array ``edge``). ``lists`` are the problem pixels the keys step
    through: ``{"label", "key", "class": code, "order": array, "then": mask}``
    (largest error first: the viewer sorts that class's pixels by the
    absolute value of ``order``, descending; ties by the distance to the
    nearest non-zero pixel of ``then``, farthest first, then row by row).
    """

    id: str
    title: str
    width: int
    height: int
    images: list = field(default_factory=list)
    readout: list = field(default_factory=list)
    lists: list = field(default_factory=list)
    classes: tuple = SHADOW_CLASSES
    arrays: dict = field(default_factory=dict)
    exposure: float = 1.0
    notes: list = field(default_factory=list)

    def add(self, name: str, array, dtype: str = "f2") -> str:
        """Add an array (H, W) or (H, W, C) under ``name``; returns ``name``."""
        a = np.asarray(array)
        if a.shape[:2] != (self.height, self.width):
            raise ValueError(f"viewer array {name} has shape {a.shape}; the viewer's images are {self.height} x {self.width}")
        self.arrays[name] = (a, dtype)
        return name

    def config(self) -> str:
        """The description as JSON (for the page's ``application/json`` element; ``</`` escaped)."""
        doc = {"id": self.id, "title": self.title, "width": self.width, "height": self.height, "images": self.images,
               "readout": self.readout, "lists": self.lists, "classes": list(self.classes), "exposure": self.exposure,
               "arrays": {k: {"shape": list(a.shape), "dtype": d} for k, (a, d) in self.arrays.items()}}
        return json.dumps(doc, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def block(views):
    """The HTML of one viewer or of several (a list): containers, descriptions and data blocks (``viewer.html.j2``).

    An array that several of the viewers hold under the same name (the same numpy object: a shaded image all the
    lights of a report share) is written once, its block naming every viewer that reads it (``data-viewer`` is a
    space-separated list)."""
    from markupsafe import Markup

    from texval.reports.render import render

    views = [views] if isinstance(views, ViewerData) else [v for v in views if v is not None]
    seen: dict = {}
    for v in views:
        for k, (a, d) in v.arrays.items():
            seen.setdefault((k, id(a), d), {"name": k, "array": a, "dtype": d, "viewers": []})["viewers"].append(v.id)
    data = [{"name": x["name"], "shape": ",".join(map(str, x["array"].shape)), "dtype": x["dtype"],
             "viewers": " ".join(x["viewers"]), "b64": encode(x["array"], x["dtype"])} for x in seen.values()]
    return render("viewer.html.j2", views=[{"v": v, "config": Markup(v.config())} for v in views], data=data)


#: The colour bar's label of a FLIP map (FLIP's own unit: 0 indistinguishable, 1 the largest difference).
FLIP_UNIT = "FLIP (0: indistinguishable, 1: most different; grey: not scored)"


def add_flip(v: ViewerData, path, reason: str | None, label: str = "FLIP") -> None:
    """Add the FLIP map the metric averaged (``path``, a one-channel EXR, NaN where not scored) to viewer ``v``:
    an image in magma from 0 to 1 (:data:`FLIP_UNIT`) and a readout row. Without the file, a note says why
    (``reason``: the metric's ``*_reason``, or that the file is missing)."""
    from texval.kit.images import read_exr

    f = None
    if path is not None and Path(path).is_file():
        try:
            f = read_exr(path)[0][..., 0]
        except OSError:
            f = None
    missing = f"{Path(path).name} is missing or unreadable" if path is not None else "no FLIP map was computed"
    add_flip_map(v, f, reason or missing, label)


def add_flip_map(v: ViewerData, f, reason: str | None, label: str = "FLIP") -> None:
    """:func:`add_flip` from the map itself (``f``, (H, W), NaN where not scored; None: a note says ``reason``)."""
    if f is None or np.shape(f) != (v.height, v.width):
        v.notes.append(f"No {label} map: {reason or 'no FLIP map was computed'}.")
        return
    name = v.add("flip", np.asarray(f, np.float32))
    v.images.append({"label": label, "kind": "heat", "data": name, "range": 1.0, "unit": FLIP_UNIT})
    v.readout.append({"label": label, "data": name})


def exr_viewer(vid: str, title: str, images: list, *, kind: str = "hdr", error_range: float | None = None,
               error_unit: str = "", error_label: str = "|error|", flip: tuple | None = None):
    """The viewer of EXRs written by ``compare --out``: ``images`` is ``[(label, path), ...]``, the first the
    reference (:func:`images_viewer` describes the images and the readout).

    ``flip``, ``(path, reason)``, adds the FLIP map of that EXR after the errors (:func:`add_flip`; ``reason`` is
    printed where the file is absent: FLIP is null).

    Returns the block, or ``""`` when a file is missing or unreadable or the sizes differ (the section's static
    figures say what is missing)."""
    from texval.kit.images import read_exr

    try:
        arrays = [(label, read_exr(path)[0]) for label, path in images]
    except OSError:
        return ""
    v = images_viewer(vid, title, arrays, kind=kind, error_range=error_range, error_unit=error_unit, error_label=error_label)
    if v is None:
        return ""
    if flip is not None:
        add_flip(v, *flip)
    return block(v)


def images_viewer(vid: str, title: str, arrays: list, *, kind: str = "hdr", error_range: float | None = None,
                  error_unit: str = "", error_label: str = "|error|") -> ViewerData | None:
    """A viewer of float images ``arrays`` = ``[(label, array (H, W) or (H, W, C)), ...]``, the first the reference;
    each later image adds its error against the reference after the images (``hdr``: the mean |error| of linear RGB
    in magma, 0 to ``error_range`` or the 99th percentile; ``unit``: visibilities in [0, 1], the signed error in a
    diverging colour map, -``error_range`` to ``error_range``). The readout prints every image's value and every
    error. None when there are fewer than two images or their sizes differ."""
    from texval.kit.images import exposure

    arrays = [(label, np.asarray(a, np.float32)) for label, a in arrays]
    arrays = [(label, a[..., None] if a.ndim == 2 else a) for label, a in arrays]
    if len(arrays) < 2 or len({a.shape[:2] for _, a in arrays}) != 1:
        return None
    h, w = arrays[0][1].shape[:2]
    v = ViewerData(id=vid, title=title, width=w, height=h)
    ref = arrays[0][1]
    v.exposure = float(exposure(np.nan_to_num(ref))) if kind == "hdr" else 1.0
    if not np.isfinite(v.exposure) or v.exposure <= 0:
        v.exposure = 1.0
    for n, (label, a) in enumerate(arrays):
        name = v.add(f"img{n}", a[..., 0] if kind == "unit" else a)
        v.images.append({"label": label, "kind": kind, "data": name, "exposure": v.exposure})
        v.readout.append({"label": label + (", linear RGB W/(m² sr)" if kind == "hdr" else ""), "data": name})
    for n, (label, a) in enumerate(arrays[1:], start=1):
        if kind == "hdr":
            err = np.abs(a[..., :3] - ref[..., :3]).mean(axis=2)
            finite = err[np.isfinite(err)]
            top = error_range or (float(np.percentile(finite, 99)) if finite.size else 0.0) or 1.0
            img = {"kind": "heat", "range": float(top)}
        else:
            err = a[..., 0] - ref[..., 0]
            img = {"kind": "signed", "range": float(error_range or 1.0)}
        name = v.add(f"err{n}", np.where(np.isfinite(err), err, np.nan))
        what = f"{error_label}: {label}" if len(arrays) > 2 else error_label
        v.images.append({"label": what, "data": name, "unit": error_unit, **img})
        v.readout.append({"label": what, "data": name})
    return v


#: Where a sweep unit's viewer data lives, relative to the sweep directory (``viewer.js`` derives the same path from
#: the unit's key: keep the two in step).
UNIT_SCRIPT = "viewer/{key}.js"


def unit_script(v: ViewerData, key: str, shared: tuple = ()) -> bytes:
    """The viewer data of sweep unit ``key`` as a script file (:data:`UNIT_SCRIPT`), loaded by the sweep page when a
    plot point or a table row naming the unit is clicked.

    A ``<script src>`` that the page adds runs from disk (``file://``), where ``fetch`` is refused, so the data is a
    script: it stores ``{"config": ..., "arrays": [{"name", "shape", "dtype", "b64"}, ...]}`` (the description and
    the blocks of :func:`block`, same encoding) under ``window.texvalUnitData[key]``. JSON is ASCII-escaped, so the
    file is plain ASCII.

    ``shared`` names other such scripts (their keys) whose arrays the viewer also reads: arrays that many units
    show (a light's reference), written once (:func:`shared_script`) and loaded once by the page."""
    doc = {"config": json.loads(v.config()), "shared": list(shared),
           "arrays": [{"name": k, "shape": list(a.shape), "dtype": d, "b64": encode(a, d)} for k, (a, d) in v.arrays.items()]}
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False)
    return (f"(window.texvalUnitData = window.texvalUnitData || {{}})[{json.dumps(key)}] = {text};\n").encode("ascii")


def shared_script(key: str, arrays: dict) -> bytes:
    """A script of arrays only (``{name: (array, dtype)}``), read by the units that name ``key`` in their ``shared``
    (:func:`unit_script`)."""
    doc = {"config": None, "shared": [],
           "arrays": [{"name": k, "shape": list(np.shape(a)), "dtype": d, "b64": encode(a, d)} for k, (a, d) in arrays.items()]}
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False)
    return (f"(window.texvalUnitData = window.texvalUnitData || {{}})[{json.dumps(key)}] = {text};\n").encode("ascii")


def unit_files(key: str, title: str, images: list, *, attributes: dict | None = None, flip: tuple | None = None,
               **kwargs) -> dict:
    """The files a sweep unit writes for its viewer: each image's EXR and the viewer data (:func:`unit_script`).

    ``images`` is ``[(label, path, array), ...]`` (the first the reference; ``path``, relative to the sweep
    directory, is where its EXR goes, None to write none: an image another file already holds; a file that several
    units write, a reference, gets the same bytes from each: its header names no unit); ``kwargs`` go to
    :func:`images_viewer`; ``flip``, ``(map, reason)``, adds the unit's FLIP map, cropped as the images (None
    beside the metric's ``flip_mean_reason`` where FLIP did not run: :func:`add_flip_map`). Returns ``{relative path:
    bytes}`` (empty when the images do not make a viewer)."""
    from texval.kit.images import exr_bytes

    v = images_viewer(f"tv-unit-{key}", title, [(label, a) for label, _, a in images], **kwargs)
    if v is None:
        return {}
    if flip is not None:
        add_flip_map(v, *flip)
    files = {path: exr_bytes(np.asarray(a, np.float32), {**(attributes or {}), "image": label})
             for label, path, a in images if path is not None}
    files[UNIT_SCRIPT.format(key=key)] = unit_script(v, key)
    return files


def crop_box(mask: np.ndarray, pad: int = 4) -> tuple[slice, slice]:
    """The bounding box of ``mask`` with ``pad`` pixels around it (the whole image when it is empty): a unit's viewer
    shows the pixels its metric scores, not the whole frame."""
    m = np.asarray(mask, bool)
    if not m.any():
        return slice(None), slice(None)
    ys, xs = np.nonzero(m)
    h, w = m.shape
    return slice(max(int(ys.min()) - pad, 0), min(int(ys.max()) + pad + 1, h)), slice(max(int(xs.min()) - pad, 0), min(int(xs.max()) + pad + 1, w))


def _ident(row: dict, fields) -> tuple:
    def norm(x):
        if x is None or x == "":
            return ""
        if isinstance(x, (int, float)) and not isinstance(x, bool):
            return round(float(x), 6)
        return str(x)

    return tuple(norm(row.get(f)) for f in fields)


def unit_keys(index: list, fields):
    """A function from a CSV row to the key of its sweep unit ("" when the unit has no viewer data), from a sweep's
    image index (its items hold ``row``, ``key`` and ``viewer``; an older index without them gives ""); a row is
    matched by its values of ``fields``, numbers compared to 6 decimals."""
    keys = {_ident(item["row"], fields): item.get("key") or "" for item in index if item.get("viewer")}
    return lambda row: keys.get(_ident(row, fields), "")
