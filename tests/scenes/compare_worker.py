"""A child process that runs ``texval compare`` on scene after scene, for the generated-scene property test.

The test (``tests/test_generated_scenes.py``) starts one of these and sends it
one request per line on standard input; it answers one JSON line per request
on the file descriptor that was standard output when it started (standard
output itself is pointed at standard error, so nothing a library prints can
corrupt the answers). One process runs the whole batch, so the cost of
starting Python, Mitsuba and the GL context is paid once; and a library that
ends the process (an abort or a segmentation fault inside a C extension) is
seen by the test as this child dying by a signal, never as the test run
dying.

Request: ``{"scene": PATH, "gltf": bool, "options": {...}, "vstar": [i, ...], "out": DIR or null}``.
With ``gltf`` the TOML scene is first written as ``.glb`` by
``texval scenes --format gltf`` (the command line's own function, in this
process) and the ``.glb`` is compared. ``vstar`` lists lights whose
reference V* is also rendered, to report its minimum over their receivers.

Answer: ``{"status": "ok", "result": TEXT, "vstar_min": {...}}``, where TEXT
is the result as ``texval compare --json`` prints it; ``{"status":
"refused", "error": CLASS, "message": ...}`` for texval's own errors (the
documented refusals, exit 2 on the command line); ``{"status": "raised",
"error": CLASS, "message": ..., "traceback": ...}`` for anything else.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback


def configs(options: dict) -> dict:
    """The option groups of a compare with the test's small settings (``options`` overrides)."""
    from texval.techniques.area_shadow.config import AreaShadowConfig
    from texval.techniques.ibl.config import IblConfig
    from texval.techniques.light_map.config import LightmapConfig
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig
    from texval.techniques.shadow_map.config import ShadowMapConfig, ShadowReferenceConfig

    o = {"resolution": 64, "bias": 0.02, "cube_resolution": 16, "light_samples": 4, "reference_samples": 16,
         "pcss_blocker_taps": 4, "pcss_filter_taps": 4, "reference_spp": 64, "reference_supersample": 2, "shimmer": "off",
         "lightmap_resolution": None, "ibl": "split-sum", "ibl_samples": 8, "ibl_lod": "filament", "irradiance": "sh9",
         "ibl_filtered": "off", "method": "cube", **options}
    return {
        ShadowMapConfig: ShadowMapConfig(resolution=o["resolution"], bias=o["bias"], filter=o.get("filter", "none")),
        ShadowReferenceConfig: ShadowReferenceConfig(reference_supersample=o["reference_supersample"], shimmer=o["shimmer"]),
        ReflectionConfig: ReflectionConfig(cube_resolution=o["cube_resolution"], method=o["method"]),
        IblConfig: IblConfig(mode=o["ibl"], samples=o["ibl_samples"], lod=o["ibl_lod"], irradiance=o["irradiance"],
                             filtered=o["ibl_filtered"]),
        AreaShadowConfig: AreaShadowConfig(light_samples=o["light_samples"], reference_samples=o["reference_samples"],
                                           pcss_blocker_taps=o["pcss_blocker_taps"], pcss_filter_taps=o["pcss_filter_taps"]),
        RadianceConfig: RadianceConfig(reference_spp=o["reference_spp"]),
        LightmapConfig: LightmapConfig(resolution=o["lightmap_resolution"]),
    }


def vstar_min(scene, lights) -> dict:
    """Light index -> the minimum of the reference V* over its receivers (None without receivers)."""
    from texval.reference import render_reference

    frame = render_reference(scene, lights=lights, shaded=False)
    out = {}
    for i in lights:
        lf = frame.lights[i] if isinstance(frame.lights, dict) else next(x for x in frame.lights if x.index == i)
        m = lf.receivers
        out[str(i)] = float(lf.visibility[m].min()) if m.any() else None
    return out


def handle(req: dict) -> dict:
    from pathlib import Path

    from texval.errors import TexvalError
    from texval.run.compare import compare
    from texval.scenes import load_scene

    t0 = time.perf_counter()
    try:
        path = Path(req["scene"])
        if req.get("gltf"):
            import contextlib
            import io

            from texval.cli import main

            glb = path.with_suffix(".glb")
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                rc = main(["scenes", "--format", "gltf", str(path), str(glb)])
            if rc != 0:
                return {"status": "refused", "error": f"texval scenes --format gltf: exit {rc}", "message": err.getvalue().strip()}
            path = glb
        sc = load_scene(path)
        options = req.get("options", {})
        result = compare(sc, backend=options.get("backend", "moderngl"), configs=configs(options),
                         out=Path(req["out"]) if req.get("out") else None, progress=lambda m: None)
        ans = {"status": "ok", "result": json.dumps(result, indent=2)}
        if req.get("vstar"):
            ans["vstar_min"] = vstar_min(sc, req["vstar"])
    except TexvalError as e:
        ans = {"status": "refused", "error": type(e).__name__, "message": str(e)}
    except Exception as e:  # noqa: BLE001 - reported to the test, which fails on it
        ans = {"status": "raised", "error": type(e).__name__, "message": str(e), "traceback": traceback.format_exc()}
    ans["ms"] = (time.perf_counter() - t0) * 1e3
    return ans


def main() -> None:
    import faulthandler

    faulthandler.enable()  # a crash in a C extension prints the Python stack on standard error
    answers = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # whatever a library prints goes to standard error
    sys.stdout = sys.stderr
    for line in sys.stdin:
        if not line.strip():
            continue
        ans = handle(json.loads(line))
        answers.write(json.dumps(ans) + "\n")
        answers.flush()


if __name__ == "__main__":
    main()
