"""The furnace at several roughnesses: texval's split sum, three.js's PMREM and Babylon.js's HDRFiltering against Mitsuba.

    .venv/bin/python benchmarks/ibl_peers_furnace.py [--alphas 0.02,0.1,0.3,0.6,1] [--size 128] [--reference-spp 256]
                                                     [--cube-resolution 64] [--ibl-samples 64]
                                                     [--backends moderngl,threejs,babylon] [--json]

``glossy_furnace`` (a GGX sphere of specular 1 inside a closed cube of walls
emitting radiance 1) with its alpha replaced by each of ``--alphas`` and its
view ``--size`` pixels a side, compared by ``texval compare``'s own code
(:func:`texval.run.compare.compare`) on each backend. One row per alpha and
backend: the receiver entry's ``radiance_mae``, ``reference_noise``,
``significant_share`` and, for the peers, ``multiscatter_mae``,
``radiance_mae_without_multiscatter`` and ``multiscatter_explained`` (three's
term is texval's prediction, Babylon's is measured: its energy conservation
switched off for a second image). Inside uniform walls the split sum is
exact, so texval's error is the reference's noise; a peer's error beyond it
is its multiple-scattering compensation (and, for Babylon, its
height-correlated Smith albedo; see ``docs/techniques/ibl.md``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path


def furnace_scene(alpha: float, size: int, tmp: Path):
    """``glossy_furnace`` with GGX alpha ``alpha`` and a ``size`` x ``size`` view, loaded from a copy in ``tmp``."""
    from texval.scenes import library_path, load_scene_file

    text = library_path("glossy_furnace").read_text()
    text = text.replace("roughness = 0.3", f"roughness = {alpha!r}").replace("resolution = [128, 128]", f"resolution = [{size}, {size}]")
    p = tmp / f"glossy_furnace_{alpha:g}.toml"
    p.write_text(text)
    return load_scene_file(p)


KEYS = ("radiance_mae", "reference_noise", "significant_share", "multiscatter_mae", "radiance_mae_without_multiscatter",
        "multiscatter_explained")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alphas", default="0.02,0.1,0.3,0.6,1")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--reference-spp", type=int, default=256)
    ap.add_argument("--cube-resolution", type=int, default=64)
    ap.add_argument("--ibl-samples", type=int, default=64)
    ap.add_argument("--backends", default="moderngl,threejs,babylon")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from texval.run.compare import compare
    from texval.techniques.ibl.config import IblConfig
    from texval.techniques.radiance import RadianceConfig
    from texval.techniques.reflection_map.config import ReflectionConfig

    rows = []
    with tempfile.TemporaryDirectory() as d:
        for alpha in (float(x) for x in a.alphas.split(",")):
            scene = furnace_scene(alpha, a.size, Path(d))
            for b in a.backends.split(","):
                res = compare(scene, backend=b, configs={
                    IblConfig: IblConfig(samples=a.ibl_samples), ReflectionConfig: ReflectionConfig(cube_resolution=a.cube_resolution),
                    RadianceConfig: RadianceConfig(reference_spp=a.reference_spp)}, progress=lambda m: None)
                (e,) = res["ibl"]
                rows.append({"alpha": alpha, "backend": b, "status": e["status"], **{k: e.get(k) for k in KEYS}})
    if a.json:
        json.dump(rows, sys.stdout, indent=2)
        print()
        return 0
    print("| alpha | backend | radiance_mae | without multiscatter | multiscatter_mae | explained | reference_noise | significant |")
    print("|---|---|---|---|---|---|---|---|")
    f = lambda v: "" if v is None else f"{v:.4f}"  # noqa: E731
    for r in rows:
        print(f"| {r['alpha']:g} | {r['backend']} | {f(r['radiance_mae'])} | {f(r['radiance_mae_without_multiscatter'])} | "
              f"{f(r['multiscatter_mae'])} | {f(r['multiscatter_explained'])} | {f(r['reference_noise'])} | {f(r['significant_share'])} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
