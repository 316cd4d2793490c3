"""What the caches save: the same sweep run twice, as whole processes, with an empty cache first.

    .venv/bin/python benchmarks/bench_cache.py [--scene spot_cube] [--resolution R,...] [--bias B,...] [--repeat N]

Prints the wall time of (1) a first default sweep with empty reference and
scene caches, (2) the identical sweep again in the same directory (resume:
every unit is on disk, the scene model comes from the scene cache; the
median of ``--repeat`` reruns, their range in brackets), (3) the same sweep
into a new directory (the reference comes from the cache, the rasterization
is redone), (4) the reference stage alone, missed and hit, and (5) the
start-up floor: ``texval --help`` (Python, the command line and the
registry), the median of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

REF = """
import sys, time
from texval.scenes import load_scene
from texval.reference.cache import cached_reference
s = load_scene(sys.argv[1])
t0 = time.perf_counter(); f, hit = cached_reference(s, shaded=True)
print(hit, time.perf_counter() - t0)
"""


def wall(cmd, env):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if p.returncode:
        sys.exit(p.stderr)
    return time.perf_counter() - t0, p.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="spot_cube")
    ap.add_argument("--resolution", default=None, help="the sweep's --resolution (default: its own axis)")
    ap.add_argument("--bias", default=None, help="the sweep's --bias (default: its own axis)")
    ap.add_argument("--repeat", type=int, default=5, help="reruns of the identical sweep and of texval --help (median)")
    a = ap.parse_args(argv)
    axes = [*(["--resolution", a.resolution] if a.resolution else []), *(["--bias", a.bias] if a.bias else [])]
    tv = [sys.executable, "-m", "texval", "sweep", a.scene, "--quiet", *axes]
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "TEXVAL_CACHE_DIR": os.path.join(tmp, "cache")}
        t1, _ = wall([*tv, "--out", os.path.join(tmp, "a")], env)
        reruns = [wall([*tv, "--out", os.path.join(tmp, "a")], env)[0] for _ in range(max(1, a.repeat))]
        t2 = statistics.median(reruns)
        t3, _ = wall([*tv, "--out", os.path.join(tmp, "b")], env)
        env2 = {**os.environ, "TEXVAL_CACHE_DIR": os.path.join(tmp, "cache2")}
        _, miss = wall([sys.executable, "-c", REF, a.scene], env2)
        _, hit = wall([sys.executable, "-c", REF, a.scene], env2)
        helps = [wall([sys.executable, "-m", "texval", "sweep", "--help"], env)[0] for _ in range(max(1, a.repeat))]
    print(f"{a.scene}, {' '.join(axes) or 'default axes (64 biases x 256..2048)'}:")
    print(f"  first sweep, empty caches           {t1:6.2f} s")
    print(f"  identical sweep again, same DIR     {t2:6.2f} s   ({t1 / t2:.1f}x faster)"
          f"  [{min(reruns):.2f}-{max(reruns):.2f} s over {len(reruns)}]")
    print(f"  same sweep, new DIR (cached ref)    {t3:6.2f} s   ({t1 / t3:.1f}x faster)")
    ms, mh = float(miss.split()[1]), float(hit.split()[1])
    print(f"  reference stage: computed {ms:.3f} s, from cache {mh:.3f} s ({ms / mh:.1f}x faster)")
    print(f"  start-up floor, texval sweep --help {statistics.median(helps):6.2f} s")


if __name__ == "__main__":
    main()
