"""The documentation site builds cleanly: ``mkdocs build --strict`` (MkDocs Material and
mkdocstrings with numpydoc docstrings, the ``docs`` dependency group).

A broken link or anchor between pages, a page missing from the navigation, a page the
navigation names that does not exist, or a docstring that mkdocstrings cannot render is a
warning, and ``--strict`` makes every warning fail the build.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MKDOCS = Path(sys.executable).with_name("mkdocs")


def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    return subprocess.run(
        [str(MKDOCS), "build", "--strict", "--config-file", str(config), "--site-dir", str(site)],
        cwd=config.parent, env=env, capture_output=True, text=True, timeout=300,
    )


def test_mkdocs_build_strict_passes_and_renders_every_page(tmp_path):
    assert MKDOCS.exists(), f"{MKDOCS} missing: run `uv sync --frozen` (the docs group)"
    proc = _build(ROOT / "mkdocs.yml", tmp_path / "site")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    site = tmp_path / "site"
    pages = sorted(p.relative_to(ROOT / "docs") for p in (ROOT / "docs").rglob("*.md"))
    assert len(pages) >= 20
    for page in pages:
        out = site / (page.parent if page.stem == "index" else page.with_suffix("")) / "index.html"
        assert out.is_file(), f"{page} was not rendered"
    # the API pages hold the rendered docstrings, not an empty shell
    api = (site / "api" / "shadow-metrics" / "index.html").read_text(encoding="utf-8")
    assert 'id="texval.compare.shadow.acne_rate"' in api
    # the design page shows the layer drawing, copied into the site
    design = (site / "design" / "index.html").read_text(encoding="utf-8")
    assert 'src="../images/layers.svg"' in design
    assert (site / "images" / "layers.svg").is_file()
    assert not (site / "layers_svg.py").exists()


def test_layer_drawing_matches_the_import_linter_contract(tmp_path):
    """docs/images/layers.svg is what docs/layers_svg.py draws from pyproject.toml's layers, and a
    contract with another layer order draws another picture."""
    spec = importlib.util.spec_from_file_location("layers_svg", ROOT / "docs" / "layers_svg.py")
    drawing = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(drawing)
    rows = drawing.layers()
    assert rows[0] == ["texval.__main__"] and rows[-1] == ["texval.errors", "texval.conventions", "texval.results"]
    assert ["texval.reference", "texval.rasterized"] in rows
    expected = drawing.svg(rows)
    assert (ROOT / "docs" / "images" / "layers.svg").read_text(encoding="utf-8") == expected, (
        "the layer drawing is stale: run python docs/layers_svg.py")
    for row in rows:
        for module in row:
            assert f">{module}<" in expected
    assert drawing.svg(rows[::-1]) != expected


def test_mkdocs_strict_build_fails_on_a_broken_link(tmp_path):
    """The check has teeth: the same site with one link to a missing page fails the strict build."""
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# x\n\nSee [the missing page](missing.md).\n", encoding="utf-8")
    config = tmp_path / "mkdocs.yml"
    config.write_text("site_name: t\ndocs_dir: docs\n", encoding="utf-8")
    proc = _build(config, tmp_path / "site")
    assert proc.returncode != 0
    assert re.search(r"missing\.md", proc.stdout + proc.stderr)


PROCESS_WORDS = re.compile(r"issue ?[0-9]|issue-?[0-9]|this session|this stop|loaded machine|today", re.IGNORECASE)


def test_docs_and_readme_speak_of_the_product_not_of_how_it_was_built():
    files = [ROOT / "README.md", ROOT / "mkdocs.yml", *sorted((ROOT / "docs").rglob("*.md"))]
    hits = [f"{f.relative_to(ROOT)}:{n}: {line.strip()}"
            for f in files for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1)
            if PROCESS_WORDS.search(line)]
    assert not hits, "\n".join(hits)


_PATH = re.compile(r"(?<![\w./-])((?:texval|tests|benchmarks|docs)/[\w./-]*\w)")
_DOTTED = re.compile(r"(?<![\w.])(texval(?:\.\w+)+)")


def _module_file(parts: list[str]) -> Path | None:
    base = ROOT.joinpath(*parts)
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def stale_references(files) -> list[str]:
    """The file paths (``texval/...``, ``tests/...``, ``benchmarks/...``, ``docs/...``) and dotted names
    (``texval.a.b.name``) that ``files`` mention but the tree does not hold: a module that moved, a
    function renamed, a benchmark deleted."""
    bad = []
    for f in files:
        text = f.read_text(encoding="utf-8")
        for m in _PATH.finditer(text):
            path = m.group(1)
            if "*" not in path and "{" not in path and not (ROOT / path).exists():
                bad.append(f"{f.name}: {path}")
        for m in _DOTTED.finditer(text):
            parts = m.group(1).split(".")
            k, module = next(((k, mf) for k in range(len(parts), 0, -1) if (mf := _module_file(parts[:k]))),
                             (0, None))
            if module is None:
                bad.append(f"{f.name}: {m.group(1)}: no such module")
            elif k < len(parts) and not re.search(rf"\b{re.escape(parts[k])}\b", module.read_text(encoding="utf-8")):
                bad.append(f"{f.name}: {m.group(1)}: {module.relative_to(ROOT)} has no {parts[k]}")
    return sorted(set(bad))


def test_docs_name_only_files_and_modules_that_exist(tmp_path):
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    assert stale_references(files) == []
    # and the check sees a moved module, a renamed function and a deleted file
    page = tmp_path / "page.md"
    page.write_text("`texval.compare.nothere`, `texval.compare.shadow.no_such_metric`, "
                    "`benchmarks/no_such_bench.py`, `texval.compare.shadow.acne_rate`, `texval/kit/io.py`\n",
                    encoding="utf-8")
    assert stale_references([page]) == [
        "page.md: benchmarks/no_such_bench.py",
        "page.md: texval.compare.nothere: texval/compare/__init__.py has no nothere",
        "page.md: texval.compare.shadow.no_such_metric: texval/compare/shadow.py has no no_such_metric",
    ]


def test_design_page_support_matrix_is_what_texval_techniques_prints():
    """The support matrix on the design page is `texval techniques`' output, line for line."""
    proc = subprocess.run([str(Path(sys.executable).with_name("texval")), "techniques"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    design = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    start = design.index("```\ntechnique ") + 4
    block = design[start:design.index("```", start)]
    assert block == proc.stdout, "docs/design.md's support matrix is stale: paste `texval techniques` there"
    assert "shadow_map      moderngl  spot           yes" in block
