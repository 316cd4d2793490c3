"""Image-based lighting's section of the ``texval compare`` report: the entries, parts by N.V, images side by side."""

from __future__ import annotations

from pathlib import Path

from texval.kit.html import e as _e
from texval.kit.html import figure_file
from texval.kit.html import g as _g
from texval.kit.html import table as _table

PART_TITLES = (("radiance_mae", "radiance MAE"), ("split_sum_error", "split sum"), ("capture_error", "capture"),
               ("lod_error", "lod"), ("irradiance_error", "irradiance"))


def compare_section(out: Path, result: dict) -> str:
    """HTML of the ``ibl`` entries (one table, one N.V table and the reference | split sum | lobe | error images per receiver)."""
    es = result.get("ibl") or []
    if not es:
        return ""
    s = (result.get("settings") or {}).get("ibl") or {}
    parts = ['<h2 id="ibl">Image-based lighting</h2>',
             f'<p class="desc">--ibl {_e(s.get("ibl"))}, {_e(s.get("ibl_samples"))} samples, lod {_e(s.get("ibl_lod"))}, '
             f'irradiance {_e(s.get("irradiance"))}, {_e(s.get("method"))} capture of {_e(s.get("cube_resolution"))} texels, '
             "against Mitsuba's radiance of the receivers from their emissive surroundings on the same pixels. Parts: "
             "split sum against the exact lobe over the capture (v = n, separated integral), lobe against the reference "
             "(the capture's parallax, resolution and view), mips against exact prefiltering, SH9 against convolution.</p>"]
    head = ["object", "material", "alpha", "pixels", "noise", "significant", *(t for _, t in PART_TITLES)]
    rows = []
    for x in es:
        if x.get("status") != "ok":
            rows.append([_e(x["object"]), _e(x.get("material")), f"unsupported: {_e(x.get('reason', ''))}"] + [""] * 8)
            continue
        rows.append([_e(x["object"]), _e(x["material"]), _e(_g(x["roughness"])), _e(x["receiver_pixels"]),
                     _e(_g(x["reference_noise"])), _e(_g(x["significant_share"])), *(_e(_g(x[k])) for k, _ in PART_TITLES)])
    parts.append(_table(head, rows, left=2))
    for x in es:
        if x.get("status") != "ok":
            continue
        k = x["object"]
        parts.append(f"<h3>Object {k} by N.V</h3>")
        parts.append(_table(["N.V", "pixels", *(t for _, t in PART_TITLES)],
                            [[f"{b['nv_min']:g}-{b['nv_max']:g}", _e(b["pixels"]), *(_e(_g(b[kk])) for kk, _ in PART_TITLES)]
                             for b in x["by_nv"]], left=1))
        figs = [figure_file(out / "radiance_reference.png", "reference (Mitsuba)"),
                figure_file(out / f"ibl_split_O{k}.png", f"object {k}: split sum"),
                figure_file(out / f"ibl_lobe_O{k}.png", f"object {k}: lobe over the capture"),
                figure_file(out / f"ibl_error_O{k}.png", f"object {k}: |split sum - reference|")]
        parts.append('<div class="thumbs">' + "".join(figs) + "</div>")
    return "\n".join(parts)
