"""Property test: ``texval compare`` on generated format-1 scenes (strategies in ``tests/scenes/strategies.py``).

Every scene is written as a real TOML file (and, for one in eight, also as a
``.glb`` by ``texval scenes --format gltf``; one in eight also measures
light maps, one in ten writes ``--out``; each draws image-based lighting's
options, :func:`tests.scenes.strategies.ibl_options`, and one in six with an
emissive object has no lights, so that its receivers are lit by emissive surroundings only; one in two of those
is compared on Babylon.js, whose own image-based lighting then grades them, where Chromium runs; the others with delta
lights go through image-based lighting's lit path) and compared by one child
process (``tests/scenes/compare_worker.py``) that serves the whole batch: a
C extension that aborts or crashes kills the child, which the test reports
with the scene, instead of taking the test run down. The properties:

* nothing is raised but texval's own errors, and of those only the
  documented whole-run refusals of :data:`DOCUMENTED_REFUSALS`;
* the result JSON is strict (no NaN or Infinity);
* every rate and share is in [0, 1];
* every metric is a finite number, or null beside its ``*_reason`` (or in an
  entry whose ``status`` is not ``ok``, beside its ``reason``);
* a light with ``casts_shadows = false`` has V* = 1 on all its receivers;
* the rates do not change when the lights or the objects are listed in
  another order, nor under a uniform scale of the whole scene
  (:data:`tests.tolerances.GENERATED_SCALE_RATE_TOL`);
* the child never dies by a signal.

The default run measures :data:`DEFAULT_SCENES` scenes (and
:data:`INVARIANCE_SCENES` pairs for each invariance), reporting the first
failing scene as drawn; the slow variant
measures ``$TEXVAL_GENERATED_SCENES`` (default 1000), with random seeds when
``$TEXVAL_GENERATED_RANDOM=1`` (else the same derandomised draws each run),
and shrinks a failing scene to a minimal one. The scenes of failures found
so far are kept in ``tests/scenes/generated_cases/`` (:func:`test_generated_case`).
"""

from __future__ import annotations

import json
import math
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from tests.scenes.strategies import AREA_TYPES, ibl_options, permuted, scaled, scene_docs, to_toml, write_scene
from tests.tolerances import GENERATED_SCALE_RATE_TOL

DEFAULT_SCENES = 150
SLOW_SCENES = int(os.environ.get("TEXVAL_GENERATED_SCENES", "1000"))
RANDOM = os.environ.get("TEXVAL_GENERATED_RANDOM") == "1"
#: One compare of a generated scene may take this long before the child is called hung.
SCENE_TIMEOUT_S = 300.0
WORKER = Path(__file__).parent / "scenes" / "compare_worker.py"
REPO = Path(__file__).resolve().parent.parent

#: The whole-run refusals a valid scene may get (texval's error, exit 2 on the command line), each documented:
#: a scene whose lights all have casts_shadows = false and which has no mirror and no textured technique has
#: nothing to measure (``texval.run.compare``).
#: A light-map resolution (texels per metre) that makes some object's map larger than the GL limit is a bad option
#: for that scene (the 10 km objects at the test's 8 texels/m).
DOCUMENTED_REFUSALS = (re.compile(r"option SCENE: scene '[^']*' has .*: nothing to measure$"),
                       re.compile(r"option --lightmap-resolution: .* light map for object \d+; at most \d+ a side$"))
#: Texels per metre of the light maps, in the scenes that measure them (one in eight, where a plane is light-mappable).
LIGHTMAP_RESOLUTION = 8.0

#: Keys of metric entries whose values are rates or shares, by their name.
RATE_KEY = re.compile(r"(^|_)(rate|share)$")
#: Entries (result lists) that hold metrics.
METRIC_LISTS = ("lights", "reflectors", "images", "area_lights", "ibl")
#: Keys of a metric entry that are not metrics (identifiers, settings echoed per entry).
NOT_METRICS = {"index", "object", "type", "method", "status", "reason", "technique", "flip_mode", "entry_id", "light",
               "filter", "probe", "name", "material", "unit"}


class WorkerDied(AssertionError):
    pass


class Worker:
    """The child process of ``compare_worker.py`` (started again after it died)."""

    def __init__(self):
        self.proc = None
        self.log = None

    def start(self):
        fd, name = tempfile.mkstemp(prefix="compare-worker-", suffix=".log")
        os.close(fd)
        self.log = Path(name)
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        self.proc = subprocess.Popen([sys.executable, str(WORKER)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=open(self.log, "wb"), env=env, cwd=REPO, text=True, bufsize=1)

    def stderr_tail(self) -> str:
        return self.log.read_text(errors="replace")[-12000:]

    def ask(self, req: dict) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.proc.stdout], [], [], SCENE_TIMEOUT_S)
        line = self.proc.stdout.readline() if ready else ""
        if not line:
            if not ready:
                self.proc.kill()
            rc = self.proc.wait()
            self.proc = None
            how = f"by signal {signal.Signals(-rc).name}" if rc < 0 else f"with exit code {rc}"
            raise WorkerDied(f"the compare process died {how} (hung: {not ready}) on {req['scene']}:\n{self.stderr_tail()}")
        return json.loads(line)

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.close()


_DIR = Path(tempfile.mkdtemp(prefix="texval-generated-"))
_COUNT = [0]


def _scene_file(doc: dict) -> Path:
    _COUNT[0] += 1
    return write_scene(doc, _DIR / f"s{_COUNT[0]:05d}")


def _reject_constant(name):
    raise ValueError(f"not strict JSON: {name}")


def strict_loads(text: str):
    """``json.loads`` that rejects NaN, Infinity and -Infinity, as JavaScript's JSON.parse and jq do."""
    return json.loads(text, parse_constant=_reject_constant)


def _non_finite(v, where):
    if isinstance(v, dict):
        return [w for k, x in v.items() for w in _non_finite(x, f"{where}.{k}")]
    if isinstance(v, list):
        return [w for i, x in enumerate(v) for w in _non_finite(x, f"{where}[{i}]")]
    return [where] if isinstance(v, float) and not math.isfinite(v) else []


def _metric_entries(result: dict):
    for k in METRIC_LISTS:
        for i, e in enumerate(result.get(k) or []):
            if isinstance(e, dict):
                yield f"{k}[{i}]", e


def problems(doc: dict, ans: dict) -> list[str]:
    """What is wrong with one answer of the worker (empty: every property holds)."""
    out = []
    if ans["status"] == "raised":
        return [f"raised {ans['error']}: {ans['message']}\n{ans['traceback']}"]
    if ans["status"] == "refused":
        msg = ans["message"]
        if "\n" in msg.strip():
            out.append(f"refusal is not one line: {msg!r}")
        if not any(r.search(msg) for r in DOCUMENTED_REFUSALS):
            out.append(f"refused whole ({ans['error']}): {msg}")
        return out
    if "result_file" in ans:
        try:
            strict_loads(ans["result_file"])
        except ValueError as e:
            out.append(f"result.json written by --out: {e}")
    try:
        result = strict_loads(ans["result"])
    except ValueError as e:
        loose = json.loads(ans["result"])
        return [f"result JSON: {e} at {', '.join(_non_finite(loose, 'result'))}"]

    def walk(v, where, siblings):
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, f"{where}.{k}", v)
        elif isinstance(v, list):
            for i, x in enumerate(v):
                walk(x, f"{where}[{i}]", siblings)
        elif isinstance(v, float) and not math.isfinite(v):
            out.append(f"{where} = {v}")

    walk(result, "result", None)
    for where, e in _metric_entries(result):
        ok = e.get("status", "ok") == "ok"
        if not ok and not e.get("reason"):
            out.append(f"{where}: status {e.get('status')!r} without a reason")
        stack = [(where, e)]
        while stack:
            w, d = stack.pop()
            for k, v in d.items():
                if k in NOT_METRICS or k.endswith("_reason") or k == "settings":  # settings are inputs, not metrics
                    continue
                if isinstance(v, dict):
                    stack.append((f"{w}.{k}", v))
                    continue
                if v is None and ok and not d.get(f"{k}_reason"):
                    out.append(f"{w}.{k} is null without {k}_reason")
                if RATE_KEY.search(k) and isinstance(v, (int, float)) and not isinstance(v, bool) and not 0.0 <= v <= 1.0:
                    out.append(f"{w}.{k} = {v} is not in [0, 1]")
    for i, vmin in (ans.get("vstar_min") or {}).items():
        if vmin is not None and vmin != 1.0:
            out.append(f"light {i} has casts_shadows = false but V* = {vmin} on some receiver")
    return out


def run(worker, doc: dict, *, gltf=False, options=None, out=False) -> dict:
    """The worker's answer for ``doc``; with ``out``, compare also writes its files (images through OpenImageIO,
    result.json, report.html), and the answer's ``result_file`` is the text of the result.json it wrote."""
    gltf = gltf and not any(lt["type"] in AREA_TYPES for lt in doc["lights"])  # glTF has no area lights (refused, documented)
    vstar = [i for i, lt in enumerate(doc["lights"]) if lt.get("casts_shadows") is False]
    path = _scene_file(doc)
    out_dir = path.parent / "out" if out else None
    ans = worker.ask({"scene": str(path), "gltf": gltf, "options": options or {}, "vstar": vstar,
                      "out": str(out_dir) if out else None})
    if out and ans["status"] == "ok":
        ans["result_file"] = (out_dir / "result.json").read_text()
    return ans


def light_mappable(doc: dict) -> bool:
    """Whether the scene has an object light maps apply to (a plane of a diffuse material without an opacity map);
    ``--lightmap-resolution`` on a scene without one is refused as an option that does not apply."""
    mats = doc["materials"]
    return any(o["shape"] == "plane" and mats[o["material"]]["type"] == "diffuse" and "opacity" not in mats[o["material"]]
               for o in doc["objects"])


def _babylon_missing() -> str | None:
    from tests.helpers import page_backend_missing

    global _BABYLON_MISSING
    if _BABYLON_MISSING is ...:
        _BABYLON_MISSING = page_backend_missing("babylon")
    return _BABYLON_MISSING


_BABYLON_MISSING = ...


def check(worker, doc: dict, gltf: bool, lightmap: bool, out: bool, ibl: dict | None = None):
    if ibl and ibl.get("backend") == "babylon" and (doc["lights"] or _babylon_missing() is not None):
        ibl = {**ibl, "backend": "moderngl"}  # Babylon's image-based lighting grades scenes lit by emission only
    lightmap = lightmap and light_mappable(doc) and not (ibl and ibl.get("backend") == "babylon")  # moderngl's bake only
    options = {**({"lightmap_resolution": LIGHTMAP_RESOLUTION} if lightmap else {}), **(ibl or {})}
    ans = run(worker, doc, gltf=gltf, options=options or None, out=out)
    bad = problems(doc, ans)
    lm = f", --lightmap-resolution {LIGHTMAP_RESOLUTION:g}" if lightmap else ""
    lm += "".join(f", {k} {v}" for k, v in (ibl or {}).items())
    assert not bad, "\n".join(bad) + f"\n--- scene{' (as .glb)' if gltf else ''}{lm} ---\n{to_toml(doc)}"


COMMON = dict(deadline=None, database=None, derandomize=not RANDOM,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture])


#: The default run reports the first failing scene as drawn (shrinking it costs minutes of compares); the slow
#: variant shrinks it to a minimal scene.
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)


@settings(max_examples=DEFAULT_SCENES, phases=NO_SHRINK, **COMMON)
@given(doc=scene_docs(), gltf=st.integers(0, 7).map(lambda k: k == 0), lightmap=st.integers(0, 7).map(lambda k: k == 0),
       out=st.integers(0, 9).map(lambda k: k == 0), ibl=ibl_options())
def test_generated_scenes_compare(worker, doc, gltf, lightmap, out, ibl):
    check(worker, doc, gltf, lightmap, out, ibl)


def test_the_draws_reach_lit_image_based_lighting(worker):
    """The strategy draws lit scenes that image-based lighting measures: the first draw (not shrunk: a minimal one
    would be black) with an emissive object, delta lights only, a constant glossy or diffuse material, no opacity map
    and a view of at least 48 pixels is compared, and an entry of its ``ibl`` list is ``ok`` against the
    lit-surroundings reference (the other such draws run in :func:`test_generated_scenes_compare`). On the code
    that refused lit scenes every entry was ``unsupported``."""
    from hypothesis import find

    def lit_ibl(d):
        w, h = d["camera"]["resolution"]
        mats = d["materials"]
        used = [mats[o["material"]] for o in d["objects"]]
        plain = not any("opacity" in m for m in mats.values())
        receiver = any(m["type"] in ("glossy", "diffuse") and not any(str(v).endswith(".png") for v in m.values()) for m in used)
        delta = bool(d["lights"]) and all(lt["type"] not in AREA_TYPES for lt in d["lights"])
        return w * h >= 48 and plain and receiver and delta and any(m["type"] == "emissive" for m in used)

    doc = find(scene_docs(), lit_ibl, settings=settings(database=None, derandomize=True, max_examples=5000,
                                                        phases=[Phase.generate]))
    ans = run(worker, doc, options={"ibl": "split-sum", "ibl_samples": 4, "method": "cube"})
    assert ans["status"] == "ok", ans
    res = json.loads(ans["result"])
    ok = [e for e in res["ibl"] if e["status"] == "ok"]
    assert ok and all(e["reference_integrator"] == "texval_lit_surroundings" for e in ok), (res["ibl"], to_toml(doc))
    assert not problems(doc, ans)


@pytest.mark.slow
@settings(max_examples=SLOW_SCENES, **COMMON)
@given(doc=scene_docs(), gltf=st.integers(0, 7).map(lambda k: k == 0), lightmap=st.integers(0, 7).map(lambda k: k == 0),
       out=st.integers(0, 9).map(lambda k: k == 0), ibl=ibl_options())
def test_generated_scenes_compare_many(worker, doc, gltf, lightmap, out, ibl):
    check(worker, doc, gltf, lightmap, out, ibl)


def _has_emissive_object(doc: dict) -> bool:
    mats = doc["materials"]
    return any(mats[o["material"]]["type"] == "emissive" for o in doc["objects"])


def emissive_lit(doc: dict) -> dict:
    """``doc`` lit by its emissive objects only (its lights removed), its glossy materials of constant specular weight
    set to 1: the receivers Babylon's image-based lighting peer draws (a specular map stays, and stays unsupported)."""
    mats = {k: ({**m, "specular": 1.0} if m["type"] == "glossy" and not isinstance(m.get("specular"), str) else m)
            for k, m in doc["materials"].items()}
    return {**doc, "lights": [], "materials": mats}


#: Generated emissive-only scenes compared on Babylon.js in the default run (the slow run: ten times as many).
BABYLON_SCENES = 6


@pytest.mark.skipif(_babylon_missing() is not None, reason="Babylon.js backend unavailable here")
@settings(max_examples=BABYLON_SCENES, phases=NO_SHRINK, **COMMON)
@given(doc=scene_docs().filter(_has_emissive_object).map(emissive_lit), ibl=ibl_options())
def test_generated_emissive_scenes_on_babylon(worker, doc, ibl):
    """Generated scenes lit by their emissive objects only, compared on Babylon.js: its image-based lighting peer
    grades the glossy receivers (specular 1), the other entries are unsupported with reasons; every property holds."""
    check(worker, doc, False, False, False, {**ibl, "backend": "babylon"})


@pytest.mark.slow
@pytest.mark.skipif(_babylon_missing() is not None, reason="Babylon.js backend unavailable here")
@settings(max_examples=10 * BABYLON_SCENES, **COMMON)
@given(doc=scene_docs().filter(_has_emissive_object).map(emissive_lit), ibl=ibl_options())
def test_generated_emissive_scenes_on_babylon_many(worker, doc, ibl):
    check(worker, doc, False, False, False, {**ibl, "backend": "babylon"})


def rates(result: dict, light_order=None) -> dict:
    """(light's original index, key) -> value of every rate of the shadow entries."""
    out = {}
    for e in result.get("lights") or []:
        i = e.get("index")
        orig = light_order[i] if light_order is not None and isinstance(i, int) else i
        for k, v in e.items():
            if RATE_KEY.search(k) and isinstance(v, (int, float)):
                out[(orig, k)] = v
        out[(orig, "receiver_pixels")] = e.get("receiver_pixels")
    return out


#: Scenes of each invariance test in the default run (each costs two compares).
INVARIANCE_SCENES = int(os.environ.get("TEXVAL_GENERATED_INVARIANCE_SCENES", "20"))


def _both_ok(a: dict, b: dict, doc: dict) -> bool:
    assert a["status"] == b["status"], f"{a['status']} vs {b['status']}: {a.get('message')} / {b.get('message')}\n{to_toml(doc)}"
    return a["status"] == "ok"


@settings(max_examples=INVARIANCE_SCENES, phases=NO_SHRINK, **COMMON)
@given(doc=scene_docs(), data=st.data())
def test_generated_rates_do_not_depend_on_the_order_of_lights_and_objects(worker, doc, data):
    # Area lights keep their place: their reference V* is a Monte Carlo estimate whose random stream is keyed by
    # the light's index (independent streams per light), so moving one changes its rates within the reference's
    # noise, by design. The delta lights (exact V*) are permuted among themselves, and all objects.
    delta = [i for i, lt in enumerate(doc["lights"]) if lt["type"] not in AREA_TYPES]
    moved = data.draw(st.permutations(delta), label="delta-light order")
    lo = list(range(len(doc["lights"])))
    for slot, i in zip(delta, moved):
        lo[slot] = i
    oo = data.draw(st.permutations(range(len(doc["objects"]))), label="object order")
    a, b = run(worker, doc), run(worker, permuted(doc, lo, oo))
    if not _both_ok(a, b, doc):
        return
    ra, rb = rates(json.loads(a["result"])), rates(json.loads(b["result"]), light_order=lo)
    assert ra == rb, f"rates changed with the order {lo} / {oo}:\n" + "\n".join(
        f"  light {k[0]} {k[1]}: {ra.get(k)} vs {rb.get(k)}" for k in sorted(set(ra) | set(rb), key=str) if ra.get(k) != rb.get(k)
    ) + f"\n--- scene ---\n{to_toml(doc)}"


@settings(max_examples=INVARIANCE_SCENES, phases=NO_SHRINK, **COMMON)
@given(doc=scene_docs(), k=st.sampled_from([-3, 3]))
def test_generated_rates_do_not_change_under_a_uniform_scale(worker, doc, k):
    s = 2.0 ** k
    a, b = run(worker, doc), run(worker, scaled(doc, s), options={"bias": 0.02 * s})
    if not _both_ok(a, b, doc):
        return
    ra, rb = rates(json.loads(a["result"])), rates(json.loads(b["result"]))
    assert ra.keys() == rb.keys()
    bad = [f"  light {key[0]} {key[1]}: {ra[key]} vs {rb[key]}" for key in sorted(ra, key=str)
           if key[1] != "receiver_pixels" and ra[key] is not None and rb[key] is not None
           and abs(ra[key] - rb[key]) > GENERATED_SCALE_RATE_TOL]
    assert not bad, f"rates changed under a scale of {s:g}:\n" + "\n".join(bad) + f"\n--- scene ---\n{to_toml(doc)}"



# -- regressions: the minimal scenes of failures the generator found -------------------------------------------------

NON_CASTING_LIGHT = """\
format = 1
name = "non_casting_light"

[camera]
position = [0.0, 5.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 45.0
resolution = [8, 8]

[[lights]]
type = "{type}"
{light}
casts_shadows = {casts}

[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
{opacity}

[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "grey"

[[objects]]
shape = "box"
size = [2.0, 0.2, 2.0]
translate = [0.0, 1.0, 0.0]
material = "{box_material}"
"""

LIGHTS = {"directional": 'direction = [0.0, -1.0, 0.0]\nirradiance = [1.0, 1.0, 1.0]',
          "point": 'position = [0.0, 4.0, 0.0]\nintensity = [10.0, 10.0, 10.0]',
          "spot": 'position = [0.0, 4.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\ncutoff = 60.0\nintensity = [10.0, 10.0, 10.0]'}


@pytest.mark.parametrize("opacity", [False, True], ids=["ray-test", "opacity-maps"])
@pytest.mark.parametrize("kind", sorted(LIGHTS))
def test_reference_vstar_of_a_light_that_casts_no_shadows_is_one(tmp_path, kind, opacity):
    """The reference traced shadow rays toward a light with casts_shadows = false when asked for its V*
    (render_reference(lights=[i])), and found the box above the floor: V* = 0 under it. With the light casting
    shadows (the control) the same rays are blocked. The opacity-map path (a cut-out material in the scene, not on
    the box) takes the transmittance code, which had the same fault."""
    from texval.reference import render_reference
    from texval.scenes import load_scene

    from tests.scenes.strategies import write_textures

    write_textures(tmp_path)
    vmin = {}
    for casts in ("true", "false"):
        text = NON_CASTING_LIGHT.format(type=kind, light=LIGHTS[kind], casts=casts, box_material="grey",
                                        opacity='[materials.cut]\ntype = "diffuse"\nalbedo = [0.5, 0.5, 0.5]\nopacity = "one.png"'
                                        if opacity else "")
        if opacity:
            text += '\n[[objects]]\nshape = "plane"\nsize = [0.5, 0.5]\ntranslate = [5.0, 0.0, 5.0]\nmaterial = "cut"\n'
        (tmp_path / f"{casts}.toml").write_text(text)
        sc = load_scene(tmp_path / f"{casts}.toml")
        (lf,) = render_reference(sc, lights=[0], shaded=False).lights
        assert lf.receivers.sum() >= 40  # the floor around and under the box
        vmin[casts] = float(lf.visibility[lf.receivers].min())
    assert vmin["true"] == 0.0  # the box shadows the floor's centre
    assert vmin["false"] == 1.0


CUTOUT_UNDER_DIRECTIONAL = """\
format = 1
name = "cutout_directional"

[camera]
position = [0.0, 5.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov_y = 45.0
resolution = [8, 8]

[[lights]]
type = "directional"
direction = [0.0, -1.0, 0.0]
irradiance = [1.0, 1.0, 1.0]

[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[materials.cut]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
opacity = "{opacity}"

[[objects]]
shape = "plane"
size = [6.0, 6.0]
material = "grey"

[[objects]]
shape = "plane"
size = [2.0, 2.0]
translate = [0.0, 1.0, 0.0]
material = "cut"
"""


def test_reference_directional_light_through_opacity_maps(tmp_path):
    """A directional light in a scene with opacity maps raised IndexError in the reference: the shadow rays'
    constant direction came back from Mitsuba unbroadcast (width 1) and was indexed per receiver. An all-1 opacity
    map is an opaque plane (V* = 0 under it), an all-0 map lets all light through (V* = 1 on every receiver)."""
    from texval.reference import render_reference
    from texval.scenes import load_scene

    from tests.scenes.strategies import write_textures

    write_textures(tmp_path)
    vmin = {}
    for name in ("one.png", "zero.png"):
        p = tmp_path / f"{name}.toml"
        p.write_text(CUTOUT_UNDER_DIRECTIONAL.format(opacity=name))
        (lf,) = render_reference(load_scene(p), shaded=False).lights
        floor = lf.receivers & (render_reference(load_scene(p), shaded=False).object_id == 0)
        assert floor.sum() >= 10
        vmin[name] = float(lf.visibility[floor].min())
    assert vmin == {"one.png": 0.0, "zero.png": 1.0}


CASES = Path(__file__).parent / "scenes" / "generated_cases"


@pytest.mark.parametrize("case", sorted(p.name for p in CASES.glob("*.toml")))
def test_generated_case(worker, case):
    """The saved scenes of failures the generator found (each file's comment says what failed): every property
    holds on them."""
    import tomllib

    path = CASES / case
    text = path.read_text()
    doc = tomllib.loads(text)
    opts = re.search(r"^# texval compare options: (\{.*\})$", text, re.M)  # the options the failure needs, if any
    vstar = [i for i, lt in enumerate(doc.get("lights", [])) if lt.get("casts_shadows") is False]
    gltf = re.search(r"^# texval compare through glTF$", text, re.M) is not None  # written as .glb first
    ans = worker.ask({"scene": str(path), "gltf": gltf, "options": json.loads(opts.group(1)) if opts else {},
                      "vstar": vstar, "out": None})
    bad = problems(doc, ans)
    assert not bad, "\n".join(bad)


TINY_SPHERE = """\
format = 1
name = "tiny_sphere"

[camera]
position = [0.0, 3.0, 4.0]
look_at = [0.0, 0.5, 0.0]
fov_y = 45.0
resolution = [4, 3]

[materials.grey]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[[objects]]
shape = "plane"
size = [10.0, 10.0]
material = "grey"

[[objects]]
shape = "sphere"
radius = {radius}
subdivisions = 2
material = "grey"
"""


@pytest.mark.parametrize("radius", [1e-30, 1e-3, 1e4, 1e30])
def test_sphere_of_any_radius_loads(tmp_path, radius):
    """A sphere of radius 1e-30 m loaded as NaN vertices (trimesh re-normalises the vertices it scaled), and the
    scene was refused with "camera.far: must be greater than the fitted near distance (nan)". Every radius is the
    unit icosphere scaled: vertices within 1 ulp of radius times those of radius 1, normals the unit vectors."""
    from texval.scenes import load_scene

    meshes = {}
    for r in (1.0, radius):
        p = tmp_path / f"r{r:g}.toml"
        p.write_text(TINY_SPHERE.format(radius=repr(r)))
        meshes[r] = load_scene(p).objects[1].mesh
    v, unit = meshes[radius].vertices, meshes[1.0].vertices
    assert np.isfinite(v).all() and np.isfinite(meshes[radius].normals).all()
    np.testing.assert_allclose(v, unit * radius, rtol=4e-16, atol=0)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), radius, rtol=1e-15)
    np.testing.assert_allclose(meshes[radius].normals, unit, rtol=0, atol=1e-15)


def test_scale_property_sees_a_constant_in_world_units(worker):
    """Control of the scale property: the same world scaled by 1/8 with the bias left at 0.02 m (8 times larger
    relative to the scene) changes the acne rate, while scaling the bias with it changes no rate at all."""
    doc = tomllib.loads((Path(__file__).parent.parent / "texval" / "scenes" / "library" / "spot_cube.toml").read_text())
    doc["camera"]["resolution"] = [16, 12]
    s = 0.125
    base = rates(json.loads(run(worker, doc)["result"]))
    same = rates(json.loads(run(worker, scaled(doc, s), options={"bias": 0.02 * s})["result"]))
    fixed = rates(json.loads(run(worker, scaled(doc, s), options={"bias": 0.02})["result"]))
    assert base[(0, "acne_rate")] > 0.05  # 64-texel maps at 0.02 m: acne on the floor
    assert same == base
    assert fixed[(0, "acne_rate")] < base[(0, "acne_rate")] - 0.05
