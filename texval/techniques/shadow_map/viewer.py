"""The shadow maps' image viewer in the compare report: what each pixel is, written by ``compare --out``, shown by the page.

``compare --out`` writes, per light it scores, ``pixels_L{i}.npz`` (numpy,
no pickled objects) beside the visibility EXRs (:func:`write_pixels`):

``class`` (uint8)
    What texval decided at the pixel (:data:`texval.reports.viewer.SHADOW_CLASSES`):
    0 not a receiver, 1 agree, 2 acne (lit in the reference, V < 0.5 here, more
    than 2 px from the reference's shadow edge: the numerator of
    ``acne_rate``), 3 leak (shadowed in the reference, V >= 0.5 here: the
    numerator of ``leak_rate``), 4 boundary band (lit in the reference, V < 0.5
    here, within 2 px of the edge: not counted as acne). The masks are
    :func:`texval.compare.shadow.error_masks`', the metrics' own.
``edge`` (uint8)
    The reference boundary pixels (:func:`texval.compare.shadow.boundary_pixels`:
    the lit side of each shadow edge). The page computes the distance it
    prints, Euclidean between pixel centres to the nearest of them, itself
    (``scipy.ndimage.distance_transform_edt(edge == 0)`` gives the same).
``receivers`` (uint8), ``object_id`` (int32, -1 where nothing is seen), ``objects`` and ``materials``
    The reference's receiver mask and object buffer, and each object's name
    (``object N (SHAPE)``, N its 0-based place in the scene file) and material name by object number.

:func:`compare_viewer` reads those, the shaded EXRs and the visibility EXRs,
and builds the report's viewer of one light: 1 reference (shaded), 2 test
(shaded), 3 the error V - V* (false colour, -1..1), 4 V*, 5 V, 6 the
overlay (acne red, leaks blue, the boundary band amber, over the grey
reference), 7 the HDR-FLIP map ``edge_flip`` averages (``edge_flip_L{i}.exr``:
the edge band's values, magma 0 to 1; where there is none the viewer says
why), with the readout and the acne and leak lists (``a``, ``l``).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

#: The FLIP map ``edge_flip`` averages, per light, in ``compare --out`` and ``score --out`` (written by
#: :func:`texval.techniques.shadow_map.evaluate.write_outputs`).
EDGE_FLIP_NAME = "edge_flip_L{index}.exr"
#: Class codes of ``pixels_L{i}.npz`` (names: :data:`texval.reports.viewer.SHADOW_CLASSES`).
NOT_RECEIVER, AGREE, ACNE, LEAK, BAND = range(5)


def pixel_classes(masks: dict, receivers: np.ndarray) -> np.ndarray:
    """The ``class`` image from :func:`texval.compare.shadow.error_masks`' masks and the receiver mask."""
    cls = np.where(np.asarray(receivers, bool), AGREE, NOT_RECEIVER).astype(np.uint8)
    cls[masks["acne_all"] & ~masks["acne"]] = BAND
    cls[masks["acne"]] = ACNE
    cls[masks["leak"]] = LEAK
    return cls


def reference_edge(v_ref: np.ndarray, receivers: np.ndarray) -> np.ndarray:
    """The reference boundary pixels (the ``edge`` array)."""
    from texval.compare.shadow import boundary_pixels

    return boundary_pixels(np.asarray(v_ref) > 0.5, mask=receivers)


def write_pixels(out: Path, scene, ref, index: int, masks: dict) -> Path:
    """Write ``out/pixels_L{index}.npz`` (module docstring), atomically."""
    from texval.kit.io import atomic_write

    rl = ref.light(index)
    rec = np.asarray(rl.receivers, bool)
    edge = reference_edge(np.nan_to_num(rl.visibility, nan=0.0), rec)
    buf = io.BytesIO()
    np.savez_compressed(buf, **{
        "class": pixel_classes(masks, rec),
        "edge": edge.astype(np.uint8),
        "receivers": rec.astype(np.uint8),
        "object_id": np.asarray(ref.object_id, np.int32),
        "objects": np.array([f"object {o.index} ({o.shape})" for o in scene.objects] or [""], dtype=str),
        "materials": np.array([o.material for o in scene.objects] or [""], dtype=str),
    })
    return atomic_write(Path(out) / f"pixels_L{index}.npz", buf.getvalue())


def read_pixels(path: Path) -> dict | None:
    """The arrays of a ``pixels_L{i}.npz`` (None when it is missing or unreadable: the viewer goes without them)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError):
        return None


def _read(path: Path):
    from texval.kit.images import read_exr

    if not path.is_file():
        return None
    try:
        return read_exr(path)[0]
    except OSError:
        return None


def compare_viewer(out: Path, entry: dict, *, backend: str, shared: dict):
    """The viewer of one light's shadows (module docstring), or None when its visibility EXRs are missing.

    ``shared`` carries the shaded images between the lights of one report, so that the page holds them once.
    """
    from texval.kit.images import exposure
    from texval.reports.viewer import ViewerData, add_flip

    i = entry["index"]
    vs, v = _read(out / f"reference_visibility_L{i}.exr"), _read(out / f"raster_visibility_L{i}.exr")
    if vs is None or v is None:
        return None
    vs, v = vs[..., 0], v[..., 0]
    h, w = vs.shape
    px = read_pixels(out / f"pixels_L{i}.npz")
    if px is not None and px["class"].shape != (h, w):
        px = None
    view = ViewerData(id=f"tv-shadow-L{i}", title=f"light {i} ({entry.get('type')}), {backend}", width=w, height=h)
    if "ref" not in shared:
        ref_s, ras_s = _read(out / "reference_shaded.exr"), _read(out / "raster_shaded.exr")
        ex = float(exposure(np.nan_to_num(ref_s))) if ref_s is not None else 1.0
        shared.update(ref=ref_s, ras=ras_s, exposure=ex if np.isfinite(ex) and ex > 0 else 1.0)
    view.exposure = float(shared["exposure"])
    images, readout = [], []
    for key, label in (("ref", "reference"), ("ras", f"test ({backend})")):
        if shared[key] is not None and shared[key].shape[:2] == (h, w):
            name = view.add(f"{key}_shaded", shared[key])
            images.append({"label": f"{label} shaded", "kind": "hdr", "data": name, "exposure": view.exposure})
            readout.append({"label": f"{label}, linear RGB W/(m² sr)", "data": name, "field": f"{key}_shaded"})
    rec = px["receivers"].astype(bool) if px is not None else np.ones((h, w), bool)
    view.add("vstar", vs)
    view.add("v", v)
    view.add("error", np.where(rec, v - vs, np.nan))
    view.add("abs_error", np.where(rec, np.abs(v - vs), 0.0))
    images.insert(2 if len(images) >= 2 else len(images),
                  {"label": "error V - V*", "kind": "signed", "data": "error", "range": 1.0,
                   "unit": "V - V* (visibility; negative: darker than the reference)"})
    images += [{"label": "V* (reference)", "kind": "unit", "data": "vstar"}, {"label": "V (test)", "kind": "unit", "data": "v"}]
    readout += [{"label": "V* (reference visibility)", "data": "vstar"}, {"label": "V (test visibility)", "data": "v"},
                {"label": "error V - V*", "data": "error"}]
    if px is not None:
        view.add("class", px["class"], "u1")
        view.add("edge", px["edge"], "u1")
        view.add("receivers", px["receivers"], "u1")
        view.add("object_id", px["object_id"].astype(np.int16), "i2")
        base = "ref_shaded" if "ref_shaded" in view.arrays else "vstar"
        images.append({"label": "overlay", "kind": "overlay", "data": base, "exposure": view.exposure if base == "ref_shaded" else 1.0})
        objects, materials = [str(x) for x in px["objects"]], [str(x) for x in px["materials"]]
        readout += [{"label": "object", "kind": "name", "data": "object_id", "names": objects},
                    {"label": "material", "kind": "name", "data": "object_id", "names": materials},
                    {"label": "receiver", "kind": "bool", "data": "receivers"},
                    {"label": "class", "kind": "class", "data": "class", "edge": "edge", "field": "class"}]
        view.lists = [{"label": "acne", "key": "a", "class": ACNE, "order": "abs_error", "then": "edge"},
                      {"label": "leak", "key": "l", "class": LEAK, "order": "abs_error", "then": "edge"}]
    else:
        view.notes.append(f"pixels_L{i}.npz is missing: the viewer has no classes, object names or acne and leak lists.")
    view.images, view.readout = images, readout
    add_flip(view, out / EDGE_FLIP_NAME.format(index=i), flip_reason(entry), label="edge FLIP")
    return view


def flip_reason(entry: dict) -> str | None:
    """Why light ``entry`` has no edge FLIP map: its ``edge_flip_reason``, or an empty band (``edge_flip`` 0, FLIP not run)."""
    if entry.get("edge_flip") is None:
        return entry.get("edge_flip_reason") or "edge_flip is null"
    if entry.get("edge_flip") == 0.0 and not entry.get("edge_pixels"):
        return "the edge band is empty (no reference shadow edge on the receivers): edge_flip is 0 and FLIP did not run"
    return None


#: The key of the script that holds a light's reference arrays for the sweep's overlay viewers (written by every
#: unit of that light, the same bytes; the page reads it once).
SWEEP_SHARED = "shadow_reference_L{light}"


def _sweep_shared(ref: dict, light: int) -> dict:
    """The light's shared arrays and their script, made once per payload (``ref`` is the light's payload)."""
    from texval.kit.images import exposure
    from texval.reports.viewer import shared_script

    if "viewer_shared" not in ref:
        vs = np.nan_to_num(np.asarray(ref["visibility"], np.float32), nan=0.0)
        rec = np.asarray(ref["receivers"], bool)
        arrays = {"vstar": (vs, "f2"), "receivers": (rec.astype(np.uint8), "u1"),
                  "edge": (reference_edge(vs, rec).astype(np.uint8), "u1")}
        shaded = ref.get("shaded")
        ex = 1.0
        if shaded is not None and np.shape(shaded)[:2] == vs.shape:
            arrays["ref_shaded"] = (np.asarray(shaded, np.float32), "f2")
            ex = float(exposure(np.nan_to_num(shaded)))
            ex = ex if np.isfinite(ex) and ex > 0 else 1.0
        key = SWEEP_SHARED.format(light=light)
        ref["viewer_shared"] = {"key": key, "names": set(arrays), "exposure": ex,
                                "file": {f"viewer/{key}.js": shared_script(key, arrays)}}
    return ref["viewer_shared"]


def sweep_overlay_files(key: str, title: str, ref: dict, light: int, v: np.ndarray, masks: dict) -> dict:
    """The viewer data of one overlay of the shadow sweep (``viewer/{key}.js``, and the light's shared script): V at
    the overlay's bias and the classes of ``masks`` (:func:`texval.compare.shadow.error_masks`, the metrics' own),
    shown as compare's viewer shows a light: the reference shaded (where the sweep has it), V - V*, V*, V, the
    overlay, with the readout and the acne and leak lists."""
    from texval.reports.viewer import UNIT_SCRIPT, ViewerData, unit_script

    sh = _sweep_shared(ref, light)
    rec = np.asarray(ref["receivers"], bool)
    vs = np.nan_to_num(np.asarray(ref["visibility"], np.float32), nan=0.0)
    h, w = vs.shape
    view = ViewerData(id=f"tv-unit-{key}", title=title, width=w, height=h, exposure=sh["exposure"])
    view.add("v", np.asarray(v, np.float32))
    view.add("error", np.where(rec, v - vs, np.nan))
    view.add("abs_error", np.where(rec, np.abs(v - vs), 0.0))
    view.add("class", pixel_classes(masks, rec), "u1")
    shaded = "ref_shaded" in sh["names"]
    images = [{"label": "reference shaded", "kind": "hdr", "data": "ref_shaded", "exposure": sh["exposure"]}] if shaded else []
    images += [{"label": "error V - V*", "kind": "signed", "data": "error", "range": 1.0,
                "unit": "V - V* (visibility; negative: darker than the reference)"},
               {"label": "V* (reference)", "kind": "unit", "data": "vstar"},
               {"label": "V (test, at this bias)", "kind": "unit", "data": "v"},
               {"label": "overlay", "kind": "overlay", "data": "ref_shaded" if shaded else "vstar",
                "exposure": sh["exposure"] if shaded else 1.0}]
    view.images = images
    view.readout = ([{"label": "reference, linear RGB W/(m² sr)", "data": "ref_shaded"}] if shaded else []) + [
        {"label": "V* (reference visibility)", "data": "vstar"}, {"label": "V (test visibility)", "data": "v"},
        {"label": "error V - V*", "data": "error"}, {"label": "receiver", "kind": "bool", "data": "receivers"},
        {"label": "class", "kind": "class", "data": "class", "edge": "edge", "field": "class"}]
    view.lists = [{"label": "acne", "key": "a", "class": ACNE, "order": "abs_error", "then": "edge"},
                  {"label": "leak", "key": "l", "class": LEAK, "order": "abs_error", "then": "edge"}]
    return {**sh["file"], UNIT_SCRIPT.format(key=key): unit_script(view, key, shared=(sh["key"],))}
