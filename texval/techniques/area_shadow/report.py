"""The area-light section of ``texval compare``'s report.html: the metrics, V*, V, V - V* and the penumbra-width maps."""

from __future__ import annotations

from pathlib import Path

from texval.kit.html import e, figure_file, g, table


def compare_section(out: Path, result: dict) -> str:
    area = [x for x in result.get("lights", []) if "visibility_mae" in x]
    if not area:
        return ""
    s = result["settings"]
    parts = ['<h2 id="area-shadows">Area-light shadows</h2>']
    parts.append(f'<p class="desc">Filter {e(s.get("filter"))} at {e(s.get("resolution"))} texels, bias {e(g(s.get("bias"), "m"))}; '
                 f"reference V* at {e(s.get('reference_samples'))} light samples per pixel (16 stratified batches, its standard "
                 "error from their spread). Penumbra: 0.02 &lt; V* &lt; 0.98; widths are the local 10-90 % transition width "
                 f"0.8 / |grad V| after a Gaussian of {e(g(s.get('penumbra_smoothing')))} px over the receivers; "
                 f"significant: Šidák-corrected t-test at alpha {e(g(s.get('significance')))}.</p>")
    rows = [[e(x["index"]), e(x["type"]), e(x["filter"]), e(g(x["visibility_mae"])), e(x["penumbra_pixels"]),
             e(g(x["penumbra_width_error_px"])), e(g(x["penumbra_width_signed_error_px"])), e(g(x["significant_share"])),
             e(g(x["acne_rate"])), e(g(x["leak_rate"])), e(g(x["reference_noise"])), e(g(x["timing_ms"]["technique"]))]
            for x in area]
    parts.append(table(["light", "type", "filter", "visibility MAE", "penumbra px", "width error (px)", "signed (px)",
                        "significant share", "acne", "leak", "reference noise", "technique ms"], rows, left=3))
    if any(x.get("radiance_mae") is not None for x in area):
        parts.append('<p class="desc">Shaded image: L* = V* U* and L = V U, U* the reference\'s unshadowed radiance of the '
                     "light (the V* samples without visibility), U the raster's own shading; L - L* = (V - V*) U* + V (U - U*) "
                     "exactly, and the means of |L - L*|, of the visibility part and of the shading part (W/(m<sup>2</sup> sr)) "
                     "are:</p>")
        parts.append(table(["light", "filter", "radiance MAE", "visibility part", "shading part", "shading part of an exact U",
                            "mean L*"],
                           [[e(x["index"]), e(x["filter"]), e(g(x["radiance_mae"])), e(g(x["radiance_error_visibility"])),
                             e(g(x["radiance_error_shading"])), e(g(x["radiance_shading_noise"])),
                             e(g(x["radiance_reference_mean"]))] for x in area], left=2))
    for x in area:
        i = x["index"]
        figs = [figure_file(out / f"area_reference_L{i}.png", f"light {i}: reference V*"),
                figure_file(out / f"area_raster_L{i}.png", f"light {i}: raster V ({x['filter']})"),
                figure_file(out / f"area_difference_L{i}.png", f"light {i}: V - V*, MAE {g(x['visibility_mae'])}"),
                figure_file(out / f"area_width_reference_L{i}.png", f"light {i}: penumbra width of V* (px)"),
                figure_file(out / f"area_width_raster_L{i}.png",
                            f"light {i}: penumbra width of V (px), error {g(x['penumbra_width_error_px'])} px")]
        if (out / f"area_contact_L{i}.png").is_file():
            figs.append(figure_file(out / f"area_contact_L{i}.png", f"light {i}: contact hardening, V* and V", cls="wide"))
        parts.append('<div class="thumbs">' + "".join(figs) + "</div>")
    return "\n".join(parts)
