"""Image-based lighting's section of the ``texval compare`` report: the entries, parts by N.V, images side by side."""

from __future__ import annotations

from pathlib import Path

from texval.kit.html import g as _g

PART_TITLES = (("radiance_mae", "radiance MAE"), ("split_sum_error", "split sum"), ("capture_error", "capture"),
               ("lod_error", "lod"), ("irradiance_error", "irradiance"))


def _fig(path: Path, caption: str, cls: str = "view") -> dict:
    """A figure for the kit's ``figure`` macro: the PNG's bytes, None when it is missing."""
    return {"data": path.read_bytes() if path.is_file() else None, "caption": caption, "cls": cls, "name": path.name}


def compare_section(out: Path, result: dict) -> str:
    """HTML of the ``ibl`` entries (one table, one N.V table and the reference | split sum | lobe | error images per receiver)."""
    es = result.get("ibl") or []
    if not es:
        return ""
    from texval.reports.render import render

    rows, objects = [], []
    for x in es:
        if x.get("status") != "ok":
            rows.append([x["object"], x.get("material"), f"unsupported: {x.get('reason', '')}"] + [""] * 8)
            continue
        rows.append([x["object"], x["material"], _g(x["roughness"]), x["receiver_pixels"], _g(x["reference_noise"]),
                     _g(x["significant_share"]), *(_g(x[k]) for k, _ in PART_TITLES)])
        k = x["object"]
        objects.append({
            "object": k,
            "nv_rows": [[f"{b['nv_min']:g}-{b['nv_max']:g}", b["pixels"], *(_g(b[kk]) for kk, _ in PART_TITLES)]
                        for b in x["by_nv"]],
            "figs": [_fig(out / "radiance_reference.png", "reference (Mitsuba)"),
                     _fig(out / f"ibl_split_O{k}.png", f"object {k}: split sum"),
                     _fig(out / f"ibl_lobe_O{k}.png", f"object {k}: lobe over the capture"),
                     _fig(out / f"ibl_error_O{k}.png", f"object {k}: |split sum - reference|")],
            "viewer": _viewer(out, k),
        })
    head = ["object", "material", "alpha", "pixels", "noise", "significant", *(t for _, t in PART_TITLES)]
    given = (result.get("settings") or {}).get("ibl") or {}  # absent when every receiver is unsupported
    settings = {k: given.get(k, "-") for k in ("ibl", "ibl_samples", "ibl_lod", "irradiance", "method", "cube_resolution")}
    return render("ibl_compare.html.j2", s=settings, head=head, rows=rows,
                  nv_head=["N.V", "pixels", *(t for _, t in PART_TITLES)], objects=objects)


def _viewer(out: Path, k: int):
    """The image viewer of one receiver: the reference, the split sum and the lobe (HDR), and their errors."""
    from texval.kit.images import RADIANCE_ERROR_LABEL
    from texval.reports.viewer import exr_viewer

    return exr_viewer(f"tv-ibl-O{k}", f"image-based lighting, object {k}",
                      [("reference (Mitsuba)", out / "radiance_reference.exr"), ("split sum", out / f"ibl_split_O{k}.exr"),
                       ("lobe over the capture", out / f"ibl_lobe_O{k}.exr")],
                      error_unit=RADIANCE_ERROR_LABEL + f" (every pixel; the split sum and the lobe are 0 off object {k})")
