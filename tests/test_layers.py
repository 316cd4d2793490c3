"""The layers as a checked contract, the private-name rule, and the seam: the generic drivers name no technique."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "texval"
LINT = Path(sys.executable).parent / "lint-imports"


def lint(cwd: Path, pythonpath: Path | None = None):
    env = {**os.environ, "PYTHONPATH": str(pythonpath)} if pythonpath else None
    return subprocess.run([str(LINT), "--no-cache"], cwd=cwd, capture_output=True, text=True, env=env, timeout=300)


def test_import_linter_contracts_are_kept():
    """lint-imports with the contract of pyproject.toml: the layers, independent technique folders, generic modules
    that import no technique folder, no cycles."""
    p = lint(ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "Contracts: 4 kept, 0 broken." in p.stdout, p.stdout


@pytest.mark.parametrize("plant,broken", [
    ("texval/kit/io.py", "layers"),                     # the bottom kit imports the command line: upward
    ("texval/scenes/model.py", "layers"),               # the scene model imports a technique: upward
    ("texval/compare/shadow.py", "layers"),             # metrics import the reports: siblings that must be independent
    ("texval/techniques/light_map/config.py", "technique folders"),  # one technique folder imports another
    ("texval/techniques/session.py", "generic modules"),  # the session imports the shadow map's light selection
    ("texval/kit/io.py#cycle", "cycles"),              # a module imports one that imports it back (kit.images imports kit.io)
])
def test_import_linter_catches_a_planted_violation(tmp_path, plant, broken):
    """The same contract on a copy of the package with one planted import (a function-level import: those count)."""
    shutil.copytree(PACKAGE, tmp_path / "texval", ignore=shutil.ignore_patterns("__pycache__", "library"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = {
        "texval/kit/io.py": "texval.cli",
        "texval/scenes/model.py": "texval.techniques.registry",
        "texval/compare/shadow.py": "texval.reports.plots",
        "texval/techniques/light_map/config.py": "texval.techniques.opacity_map.config",
        "texval/techniques/session.py": "texval.techniques.shadow_map.lights",
        "texval/kit/io.py#cycle": "texval.kit.images",
    }[plant]
    f = tmp_path / plant.split("#")[0]
    f.write_text(f.read_text() + f"\n\ndef _planted():\n    import {target}  # noqa: F401\n")
    p = lint(tmp_path, tmp_path)
    assert p.returncode != 0, p.stdout
    assert re.search(rf"{broken}[^\n]*\n?[^\n]*BROKEN", p.stdout), p.stdout



def test_every_technique_folder_is_in_the_independence_contract():
    """A new technique folder is a folder, a registry line and its name in the contract: the contract lists exactly
    the folders under texval/techniques/, and each registered technique lives in one."""
    import tomllib

    from texval.techniques.registry import TECHNIQUES

    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    listed = next(c["modules"] for c in contracts if c["type"] == "independence")
    folders = sorted(f"texval.techniques.{d.name}" for d in (PACKAGE / "techniques").iterdir()
                     if (d / "__init__.py").is_file())
    assert sorted(listed) == folders
    # and the generic modules may import none of them
    assert sorted(next(c["forbidden_modules"] for c in contracts if c["type"] == "forbidden")) == folders
    for t in TECHNIQUES:
        assert ".".join(type(t).__module__.split(".")[:3]) in listed, t.name


# -- private names -------------------------------------------------------------------------

#: Private members of *other* projects' objects that texval reads, each with its reason (nothing of texval's own).
THIRD_PARTY_PRIVATE = {
    ("rasterized/pyrender_backend.py", "_platform"): "pyrender's OffscreenRenderer keeps its EGL platform there (saving and restoring contexts)",
    ("rasterized/pyrender_backend.py", "_egl_display"): "pyrender's EGLPlatform display",
    ("rasterized/pyrender_backend.py", "_egl_context"): "pyrender's EGLPlatform context",
    ("rasterized/pyrender_backend.py", "_renderer"): "pyrender's OffscreenRenderer has no public renderer",
    ("rasterized/pyrender_backend.py", "_shadow_mapping_pass"): "timing pyrender's shadow pass alone (wrapped, not patched)",
    ("rasterized/pyrender_backend.py", "_get_light_cam_matrices"): "pyrender's shadow-map matrices, read back for the check of its V",
    ("rasterized/pyrender_backend.py", "_get_shadow_camera"): "pyrender's shadow camera (texel size)",
    ("rasterized/pyrender_backend.py", "_texid"): "the GL name of pyrender's shadow texture",
    ("scenes/meshes.py", "_cache"): "trimesh's geometry cache, cleared after an in-place transform",
}


def _private_uses(path: Path):
    """(line, text, attribute) of every private name this module takes from another: imports and attribute access."""
    tree = ast.parse(path.read_text())
    modules = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "texval":
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    yield node.lineno, f"from {node.module} import {a.name}", None
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "texval":
                    modules.add(a.asname or a.name.split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            v = node.value
            if isinstance(v, ast.Name) and v.id in ("self", "cls"):
                continue
            if isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id == "super":
                continue
            if isinstance(v, ast.Attribute) and isinstance(v.value, ast.Name) and v.value.id == "self" \
                    and not v.attr.startswith("_"):
                pass  # self.public._private: another object's private member
            yield node.lineno, ast.unparse(node), node.attr


def test_no_private_name_crosses_a_module():
    """No module imports a ``_name`` from another, or reads ``other._name`` (texval's own objects: never)."""
    bad = []
    for p in sorted(PACKAGE.rglob("*.py")):
        rel = p.relative_to(PACKAGE).as_posix()
        for line, text, attr in _private_uses(p):
            if attr is not None and (rel, attr) in THIRD_PARTY_PRIVATE:
                continue
            bad.append(f"texval/{rel}:{line}: {text}")
    assert not bad, "\n".join(bad)


def test_private_name_check_catches_a_planted_use(tmp_path):
    """The check's two forms, planted: an import of a private name, and a private member of a texval object."""
    f = tmp_path / "m.py"
    f.write_text("from texval.kit.io import _tmp\n\ndef f(renderer):\n    return renderer._upload(1)\n")
    found = [t for _, t, _ in _private_uses(f)]
    assert found == ["from texval.kit.io import _tmp", "renderer._upload"]


# -- the seam ------------------------------------------------------------------------------

DRIVERS = sorted((PACKAGE / "run").glob("*.py")) + [PACKAGE / "cli.py"]


def forbidden_words() -> dict:
    """Strings a generic driver may not contain, derived from the registry: every technique's name, the
    ``images`` technique names and result keys (quoted), its config classes and their fields' flags, and its sweep
    CSVs (but ``sweep.csv``, the sweep's own table by the results contract)."""
    from texval.kit.options import options
    from texval.techniques.registry import TECHNIQUES, option_groups

    words = {}
    for t in TECHNIQUES:
        words[t.name] = f"technique {t.name}"
        for q in ('"', "'"):
            words[f"{q}{t.result_key}{q}"] = f"result key of {t.name}"
            if getattr(t, "entry_technique", None):
                words[f"{q}{t.entry_technique}{q}"] = f"images technique of {t.name}"
        if t.sweep_csv and t.sweep_csv != "sweep.csv":
            words[t.sweep_csv] = f"sweep CSV of {t.name}"
        words[type(t).__name__] = f"class of {t.name}"
    for cls in option_groups():
        words[cls.__name__] = "a technique config"
        for _, o in options(cls):
            words[o.flag] = f"flag of {cls.__name__}"
    return words


def test_drivers_name_no_technique():
    """compare, sweep, the Dask path, the report pages, bench, the listing and the CLI are loops over the registry."""
    words = forbidden_words()
    assert len(words) > 30
    bad = []
    for p in DRIVERS:
        text = p.read_text()
        for w, why in words.items():
            if w.startswith("--"):
                hit = re.search(rf"(?<![\w-]){re.escape(w)}(?![\w-])", text)
            else:
                hit = re.search(rf"(?<![\w]){re.escape(w)}(?![\w])", text)
            if hit:
                line = text.count("\n", 0, hit.start()) + 1
                bad.append(f"{p.relative_to(ROOT)}:{line}: {w!r} ({why})")
    assert not bad, "\n".join(bad)


def test_drivers_check_catches_a_named_technique(tmp_path):
    """The same scan finds a technique's name, a result key, a config class and a flag planted in driver code."""
    words = forbidden_words()
    for planted in ('if name == "shadow_map":', 'result["reflectors"]', "LightmapConfig()", 'flag = "--cube-resolution"'):
        assert any(re.search(rf"(?<![\w-]){re.escape(w)}(?![\w-])", planted) for w in words), planted
