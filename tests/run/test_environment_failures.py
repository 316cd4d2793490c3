"""A full disk under ``compare --out`` and ``sweep --out`` is one line naming the file and the cause, exit code 3,
no traceback, and nothing partial in DIR: on a small tmpfs, and (independently of mounting) under a file-size
limit in a subprocess."""

from __future__ import annotations

import errno
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from strict_files import check_strict_tree, leftovers, tiny_scene
from test_reruns import sweep_outputs
from texval.cli import main
from texval.kit.io import loads_strict
from texval.kit.outputs import MANIFEST_NAME

FS_SIZE = 2 * 1024 * 1024
SWEEP = ["--quiet", "--resolution", "256,512", "--bias", "0.01,0.05"]
#: One unit: the default run's sweep.
SWEEP1 = ["--quiet", "--resolution", "256", "--bias", "0.01,0.05"]
NO_SPACE = os.strerror(errno.ENOSPC)


@pytest.fixture
def small_fs(tmp_path):
    """A 2 MiB tmpfs mounted at tmp_path/fs (texval's tests run as root); skipped, with the reason, where mounting
    is not permitted (test_compare_under_a_file_size_limit covers the same path without a mount)."""
    fs = tmp_path / "fs"
    fs.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount command")
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={FS_SIZE}", "tmpfs", str(fs)], capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({p.stderr.strip() or p.returncode}); the file-size limit test covers it")
    try:
        yield fs
    finally:
        if subprocess.run(["umount", str(fs)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(fs)], capture_output=True)


def fill(fs: Path, leave: int) -> Path:
    """Take the tmpfs's free space but ``leave`` bytes with one filler file."""
    st = os.statvfs(fs)
    free = st.f_bavail * st.f_frsize
    filler = fs / "filler"
    with open(filler, "ab") as fh:
        fh.write(bytes(max(0, free - leave)))
    st = os.statvfs(fs)
    assert st.f_bavail * st.f_frsize <= leave + st.f_frsize
    return filler


def one_error_line(err: str, out: Path) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("texval: error:") or "Traceback" in ln or "Error" in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    line = lines[0]
    assert line.startswith(f"texval: error: cannot write {out}/"), line
    assert NO_SPACE in line and ".texval-staging-" not in line and ".tmp" not in line, line
    return line


def snapshot(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file() and p.name != MANIFEST_NAME}


def test_compare_on_a_full_disk_keeps_the_earlier_outputs(small_fs, tmp_path, capsys):
    scene = tiny_scene("spot_cube", tmp_path / "scenes", size=(48, 36))
    out = small_fs / "out"
    assert main(["compare", str(scene), "--out", str(out)]) == 0
    before = snapshot(out)
    assert "result.json" in before and "reference_shaded.exr" in before
    used = sum(len(b) for b in before.values())
    fill(small_fs, used // 3)  # room for a third of this run's files
    capsys.readouterr()
    assert main(["compare", str(scene), "--out", str(out)]) == 3
    line = one_error_line(capsys.readouterr().err, out)
    assert line.endswith(f"(no output in {out} was changed)"), line
    assert snapshot(out) == before  # the staging directory was removed; the earlier run's files are untouched
    assert leftovers(out) == [] and loads_strict((out / MANIFEST_NAME).read_text())
    # a fresh directory on the full disk: nothing of this run is left in it but the (complete) manifest
    assert main(["compare", str(scene), "--out", str(small_fs / "fresh")]) == 3
    one_error_line(capsys.readouterr().err, small_fs / "fresh")
    assert snapshot(small_fs / "fresh") == {} and leftovers(small_fs / "fresh") == []


def test_sweep_on_a_full_disk_stops_at_one_line(small_fs, tmp_path, capsys):
    scene = tiny_scene("spot_cube", tmp_path / "scenes", size=(48, 36))
    out = small_fs / "s"
    fill(small_fs, 24 * 1024)  # the unit's images do not fit
    assert main(["sweep", str(scene), "--out", str(out), *SWEEP1]) == 3
    one_error_line(capsys.readouterr().err, out)
    assert leftovers(out) == []
    assert check_strict_tree(out)  # sweep.json at least, whole
    listed = set(loads_strict((out / MANIFEST_NAME).read_text())["files"])
    assert set(snapshot(out)) <= listed


@pytest.mark.slow
def test_sweep_on_a_full_disk_resumes_once_there_is_room(small_fs, tmp_path, capsys):
    """The sweep stops at the file that did not fit; what it left is whole (strict JSON, listed in the manifest),
    and the same sweep run again with room finishes with the outputs of a fresh run."""
    scene = tiny_scene("spot_cube", tmp_path / "scenes", size=(48, 36))
    fresh = tmp_path / "fresh"
    assert main(["sweep", str(scene), "--out", str(fresh), *SWEEP]) == 0
    need = sum(len(b) for b in snapshot(fresh).values())
    out = small_fs / "s"
    filler = fill(small_fs, need // 2)
    capsys.readouterr()
    assert main(["sweep", str(scene), "--out", str(out), *SWEEP]) == 3
    one_error_line(capsys.readouterr().err, out)
    assert leftovers(out) == []
    check_strict_tree(out)
    listed = set(loads_strict((out / MANIFEST_NAME).read_text())["files"])
    assert set(snapshot(out)) <= listed  # every file left is texval's, known to the next run
    filler.unlink()
    assert main(["sweep", str(scene), "--out", str(out), *SWEEP]) == 0
    assert sweep_outputs(out) == sweep_outputs(fresh)
    assert leftovers(out) == []


_LIMITED = r"""
import resource, sys
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]), int(sys.argv[1])))
from texval.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("command", ["compare", pytest.param("sweep", marks=pytest.mark.slow)])
def test_a_file_size_limit_is_one_line_too(command, tmp_path, capsys):
    """Without a mount: RLIMIT_FSIZE (EFBIG) in a subprocess, after the reference is cached by an unlimited run."""
    scene = tiny_scene("spot_cube", tmp_path / "scenes", size=(48, 36))
    args = ["--out", str(tmp_path / "warm")] + (SWEEP if command == "sweep" else [])
    assert main([command, str(scene), *args]) == 0  # the caches (outside DIR) are written here, without a limit
    out = tmp_path / "out"
    args = ["--out", str(out)] + (SWEEP if command == "sweep" else [])
    limit = 6000  # below the shaded EXR and the sweep's images at 48 x 36, above every cache read
    p = subprocess.run([sys.executable, "-c", _LIMITED, str(limit), command, str(scene), *args], capture_output=True,
                       text=True, timeout=300, env={**os.environ})
    assert p.returncode == 3, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if "error" in ln.lower()]
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert lines[0].startswith(f"texval: error: cannot write {out}/") and os.strerror(errno.EFBIG) in lines[0], lines[0]
    assert leftovers(out) == []
    check_strict_tree(out)
    assert resource.getrlimit(resource.RLIMIT_FSIZE)[0] == resource.RLIM_INFINITY  # the limit stayed in the child


def test_a_raw_environment_oserror_is_one_line_and_a_bug_is_not(tmp_path, monkeypatch, capsys):
    """An OSError of the machine raised outside texval's writers (ENOSPC from a mkdir) is one line and exit 3; one
    that is a bug's (ENOENT) keeps its traceback."""
    import texval.scenes.export as export

    target = tmp_path / "e" / "scene.glb"

    def full(scene, out):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(target))

    monkeypatch.setattr(export, "export_scene", full)
    assert main(["export", "spot_cube", str(tmp_path / "e")]) == 3
    assert capsys.readouterr().err.splitlines()[-1] == f"texval: error: {target}: {NO_SPACE}"

    def bug(scene, out):
        raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), str(target))

    monkeypatch.setattr(export, "export_scene", bug)
    with pytest.raises(FileNotFoundError):
        main(["export", "spot_cube", str(tmp_path / "e")])


def test_output_errors_cross_processes_whole():
    """A Dask worker's OutputError arrives as it was raised (file, cause, errno, exit code)."""
    import pickle

    from texval.errors import NonFiniteJSON, OutputError

    e = pickle.loads(pickle.dumps(OutputError("/d/f.exr", NO_SPACE, errno.ENOSPC)))
    assert (str(e), e.errno, e.exit_code, isinstance(e, OSError)) == (f"cannot write /d/f.exr: {NO_SPACE}", errno.ENOSPC, 3, True)
    n = pickle.loads(pickle.dumps(NonFiniteJSON("r.json", "a[0].b", float("inf"))))
    assert str(n).startswith("internal error: r.json: a[0].b is inf") and n.key == "a[0].b"
