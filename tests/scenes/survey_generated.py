"""Survey: run N generated scenes through the property checks and count every failure kind (not a test).

``.venv/bin/python tests/scenes/survey_generated.py N SEED [OUT.json]`` draws N scenes with the strategies of
``tests/scenes/strategies.py`` (the default test's mix: one in eight as ``.glb``, one in eight with light maps,
one in ten with ``--out``), compares each in the test's child process, and prints the time, the answers by
status and each failure kind (numbers and indices folded) with its count, most frequent first. Unlike the
property test it does not stop at the first failing scene; OUT.json keeps every failing scene's TOML.
"""

from __future__ import annotations

import collections
import json
import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import seed as hseed  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import tests.test_generated_scenes as T  # noqa: E402
from tests.scenes.strategies import scene_docs, to_toml  # noqa: E402


def kind(problem: str) -> str:
    """A failure's first line, with numbers and list indices folded, and the innermost frame of a traceback."""
    first = problem.split("\n")[0]
    if first.startswith("raised"):
        frames = [ln.strip() for ln in problem.split("\n") if ln.strip().startswith("File")]
        first = first[:150] + (" @ " + frames[-1] if frames else "")
    elif first.startswith("the compare process died"):
        frames = re.findall(r'File "([^"]+)", line (\d+) in (\w+)', problem)
        first = first.split(" on ")[0] + (f" @ {frames[0]}" if frames else "")
    first = re.sub(r"\[\d+\]", "[N]", first)
    return re.sub(r"-?\d+\.\d+(e-?\d+)?", "X", first)


def main(n: int, seed: int, out: str | None) -> None:
    worker = T.Worker()
    found, status = [], collections.Counter()
    t0 = time.perf_counter()

    @hseed(seed)
    @settings(max_examples=n, deadline=None, database=None, phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(doc=scene_docs(), gltf=st.integers(0, 7).map(lambda k: k == 0), lightmap=st.integers(0, 7).map(lambda k: k == 0),
           out=st.integers(0, 9).map(lambda k: k == 0))
    def survey(doc, gltf, lightmap, out):
        opts = {"lightmap_resolution": T.LIGHTMAP_RESOLUTION} if lightmap and T.light_mappable(doc) else None
        try:
            ans = T.run(worker, doc, gltf=gltf, options=opts, out=out)
            bad = T.problems(doc, ans)
            status[ans["status"]] += 1
        except T.WorkerDied as e:
            bad = [str(e)]
            status["died"] += 1
        if bad:
            found.append({"problems": bad, "toml": to_toml(doc), "gltf": gltf, "options": opts})

    try:
        survey()
    finally:
        worker.close()
    print(f"{n} scenes in {time.perf_counter() - t0:.1f} s; answers: {dict(status)}; {len(found)} with a failure")
    kinds = collections.Counter(kind(p) for f in found for p in f["problems"])
    for k, c in kinds.most_common():
        print(f"{c:5d}  {k[:300]}")
    if out:
        Path(out).write_text(json.dumps(found, indent=1))


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] if len(sys.argv) > 3 else None)
