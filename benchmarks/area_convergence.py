"""Area-light shadows converging: the visibility MAE of ``accumulate`` against the number of maps, beside the reference's noise.

    .venv/bin/python benchmarks/area_convergence.py [--scenes area_soft,area_cube] [--maps 1,4,16,64,256,1024]
                                                    [--view 512] [--resolution 2048] [--reference-samples 256]
                                                    [--accumulate-weights geometry] [--accumulate-receiver-plane on]
                                                    [--bias B] [--bias-mode constant] [--pcss] [--json]

For each scene (its first area light) and each N of ``--maps``, one
``texval compare SCENE --filter accumulate --light-samples N`` (the library
function :func:`texval.run.compare.compare`, the view set to ``--view``
pixels square; V* computed once per scene through the reference cache).
Each row: N, the visibility MAE, its signed part, the acne rate, the
reference's noise MAE (``reference_noise_mae``, sqrt(2/pi) times the mean
standard error of V*: the MAE an exact V would show), the ratio MAE / noise
MAE and the technique's milliseconds. ``--pcss`` adds PCSS rows under
``--bias-mode constant`` (with its own ``--pcss-receiver-plane on``),
``receiver-plane`` and ``adaptive``. The defaults are ``compare``'s; the
settings the accumulate rows used (weights, tap bias mode, bias) are printed
from the result's ``settings.area_maps``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys


def _view(scene, res):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, resolution=(res, res)))


def run(scene_name: str, view: int, resolution: int, reference_samples: int, maps, *, weights: str, receiver_plane: bool,
        bias, bias_mode: str, pcss: bool) -> list[dict]:
    from texval.run.compare import compare
    from texval.scenes import load_scene
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig

    sc = _view(load_scene(scene_name), view)
    extra = {} if bias is None else {"bias": float(bias)}
    rows = []

    def one(filt, mode, n, **akw):
        r = compare(sc, configs={ShadowMapConfig: ShadowMapConfig(filter=filt, resolution=resolution, bias_mode=mode, **extra),
                                 AreaShadowConfig: AreaShadowConfig(light_samples=n, reference_samples=reference_samples, **akw)})
        e = next(x for x in r["lights"] if x.get("technique") == "area_shadow" and x.get("status") == "ok")
        used = r["settings"]["area_maps"][str(e["index"])]
        return {"scene": scene_name, "filter": filt, "bias_mode": mode, "maps": n if filt == "accumulate" else None,
                "visibility_mae": e["visibility_mae"], "visibility_bias": e["visibility_bias"], "acne_rate": e["acne_rate"],
                "reference_noise_mae": e["reference_noise_mae"], "ratio": e["visibility_mae"] / e["reference_noise_mae"],
                "technique_ms": e["timing_ms"]["technique"], "tap_bias_mode": used.get("tap_bias_mode"),
                "weights": used.get("accumulate_weights"), "bias": used.get("bias")}

    for n in maps:
        rows.append(one("accumulate", bias_mode, n, accumulate_weights=weights, accumulate_receiver_plane=receiver_plane))
    if pcss:
        for mode in ("constant", "receiver-plane", "adaptive"):
            rows.append(one("pcss", mode, 64))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="area_soft,area_cube")
    ap.add_argument("--maps", default="1,4,16,64,256,1024")
    ap.add_argument("--view", type=int, default=512)
    ap.add_argument("--resolution", type=int, default=2048)
    ap.add_argument("--reference-samples", type=int, default=256)
    ap.add_argument("--accumulate-weights", default="geometry")
    ap.add_argument("--accumulate-receiver-plane", default="on", choices=("on", "off"))
    ap.add_argument("--bias", type=float, default=None)
    ap.add_argument("--bias-mode", default="constant")
    ap.add_argument("--pcss", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows = []
    for name in a.scenes.split(","):
        got = run(name, a.view, a.resolution, a.reference_samples, [int(x) for x in a.maps.split(",")],
                  weights=a.accumulate_weights, receiver_plane=a.accumulate_receiver_plane == "on", bias=a.bias,
                  bias_mode=a.bias_mode, pcss=a.pcss)
        rows += got
        if not a.json:
            print(f"\n{name} ({a.view} x {a.view}, {a.resolution}-texel maps, V* at {a.reference_samples} samples)")
            print("| method | maps | visibility MAE | signed | acne | noise MAE | MAE / noise | technique ms |")
            print("| --- | --- | --- | --- | --- | --- | --- | --- |")
            for r in got:
                m = (f"accumulate ({r['weights']}, {r['tap_bias_mode']}, bias {r['bias']:g})" if r["filter"] == "accumulate"
                     else f"pcss, --bias-mode {r['bias_mode']} ({r['tap_bias_mode']})")
                print(f"| {m} | {r['maps'] or ''} | {r['visibility_mae']:.5f} | {r['visibility_bias']:+.5f} | {r['acne_rate']:.5f} | "
                      f"{r['reference_noise_mae']:.5f} | {r['ratio']:.2f} | {r['technique_ms']:.0f} |", flush=True)
    if a.json:
        print(json.dumps(rows, indent=1, allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
