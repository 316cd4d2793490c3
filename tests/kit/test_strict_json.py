"""The one JSON writer: strict JSON (no NaN, no Infinity), a non-finite value refused with its key path, and
failed writes as one :class:`~texval.errors.OutputError` naming the file and the system's cause."""

from __future__ import annotations

import errno
import json
import math
import os
import resource
import subprocess
import sys

import numpy as np
import pytest

from texval.errors import NonFiniteJSON, OutputError, TexvalError
from texval.kit.io import atomic_write, json_text, loads_strict, non_finite, write_json

DOC = {"scene": "s", "lights": [{"acne_rate": 0.25, "status": "ok"}],
       "reflectors": [{"object": 6, "parallax_error_deg_mean": 1.5, "flip_mean": None, "flip_mean_reason": "why"}]}


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan"), np.float64("-inf")])
def test_writer_refuses_a_non_finite_value_naming_its_key_path(bad, tmp_path):
    doc = json.loads(json.dumps(DOC))
    doc["reflectors"][0]["parallax_error_deg_mean"] = bad
    with pytest.raises(NonFiniteJSON) as e:
        write_json(tmp_path / "result.json", doc)
    msg = str(e.value)
    assert "result.json: reflectors[0].parallax_error_deg_mean is" in msg, msg
    assert "parallax_error_deg_mean_reason" in msg and msg.startswith("internal error:"), msg
    assert e.value.key == "reflectors[0].parallax_error_deg_mean"
    assert (math.isnan(e.value.value) and math.isnan(bad)) or e.value.value == bad
    assert not isinstance(e.value, TexvalError)  # a bug at the value's source, not the user's input
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary file


@pytest.mark.parametrize(("doc", "path"), [
    ([0.0, [1.0, math.nan]], "[1][1]"),
    ({"a": ({"b": math.inf},)}, "a[0].b"),
    ({1: -math.inf}, "1"),
    (math.nan, ""),
])
def test_key_paths_of_lists_tuples_and_the_top_level(doc, path):
    found = non_finite(doc)
    assert found is not None and found[0] == path
    with pytest.raises(NonFiniteJSON, match="the document is nan" if path == "" else path.replace("[", r"\[")):
        json_text(doc, where="x.json")


def test_writer_writes_finite_documents_as_the_standard_library_does(tmp_path):
    doc = {**DOC, "big": 1e308, "tiny": 5e-324, "neg": -0.0, "np": np.float64(0.1), "t": (1, 2)}
    f = write_json(tmp_path / "r.json", doc)
    text = f.read_text()
    assert text == json.dumps(doc, indent=2) + "\n"
    assert loads_strict(text)["np"] == 0.1 and non_finite(doc) is None
    assert json_text(doc, sort_keys=True) == json.dumps(doc, sort_keys=True)


@pytest.mark.parametrize("const", ["NaN", "Infinity", "-Infinity"])
def test_strict_parser_rejects_what_python_accepts(const):
    text = f'{{"a": [1, {const}]}}'
    assert json.loads(text)["a"][0] == 1  # Python's parser takes it ...
    with pytest.raises(ValueError, match=f"{const} is not JSON"):
        loads_strict(text)  # ... a strict one does not
    assert loads_strict('{"a": null, "b": 1e308}') == {"a": None, "b": 1e308}


def test_exr_header_and_cache_header_are_strict(tmp_path):
    from texval.kit.cache import write_entry
    from texval.kit.images import read_exr, write_exr

    img = np.full((4, 6, 3), 0.5, np.float32)
    with pytest.raises(NonFiniteJSON, match=r"a.exr header texval:settings: bias is nan"):
        write_exr(tmp_path / "a.exr", img, {"settings": {"bias": math.nan}})
    with pytest.raises(NonFiniteJSON, match=r"cache header of e.npz: spp is inf"):
        write_entry(tmp_path / "e.npz", {"x": np.zeros(3)}, {"spp": math.inf})
    assert list(tmp_path.iterdir()) == []
    write_exr(tmp_path / "a.exr", img, {"settings": {"bias": 0.02}, "scene": "s"})
    _, attrs = read_exr(tmp_path / "a.exr")
    assert loads_strict(attrs["settings"]) == {"bias": 0.02} and attrs["scene"] == "s"


def test_a_refused_write_names_the_file_and_the_cause(tmp_path, monkeypatch):
    """An OSError of the system (here ENOSPC from the write itself) becomes an OutputError: the final name, the
    system's words, its errno; the temporary file is removed and an earlier file is kept."""
    f = tmp_path / "result.json"
    f.write_text("old\n")
    real_fsync = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OutputError) as e:
        write_json(f, DOC)
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert str(e.value) == f"cannot write {f}: No space left on device"
    assert e.value.errno == errno.ENOSPC and e.value.exit_code == 3 and isinstance(e.value, OSError)
    assert f.read_text() == "old\n" and sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


_FSIZE_CHILD = r"""
import sys
import numpy as np
from texval.errors import OutputError
from texval.kit.images import write_exr, write_png
from texval.kit.io import atomic_write
rng = np.random.default_rng(0)
for name, fn in (("a.exr", lambda p: write_exr(p, rng.random((64, 64, 3), np.float32))),
                 ("a.png", lambda p: write_png(p, rng.integers(0, 255, (64, 64, 3), np.uint8))),
                 ("a.json", lambda p: atomic_write(p, "x" * 20000))):
    try:
        fn(sys.argv[1] + "/" + name)
        print(name, "written")
    except OutputError as exc:
        print(name, exc.errno, exc)
"""


def test_each_writer_names_a_file_size_limit(tmp_path):
    """Under RLIMIT_FSIZE (EFBIG, no mount needed) the EXR (OpenImageIO, which gives no reason itself), PNG (Pillow)
    and plain writers each raise the OutputError of the limit, and leave nothing in the directory."""
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    p = subprocess.run([sys.executable, "-c", _FSIZE_CHILD, str(tmp_path)], capture_output=True, text=True,
                       preexec_fn=limit, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert len(lines) == 3, p.stdout
    for line, name in zip(lines, ("a.exr", "a.png", "a.json")):
        assert line == f"{name} {errno.EFBIG} cannot write {tmp_path / name}: File too large", p.stdout
    assert list(tmp_path.iterdir()) == []
    # the same writers without the limit write the files (the limit, not the writers, refused them)
    p = subprocess.run([sys.executable, "-c", _FSIZE_CHILD, str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.stdout.split() == ["a.exr", "written", "a.png", "written", "a.json", "written"], p.stdout + p.stderr
