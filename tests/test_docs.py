"""The documentation: every Python block runs, fences are labelled, the front page stays small."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import quad_env

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted(
    {
        ROOT / "README.md",
        ROOT / "CONTRIBUTING.md",
        ROOT / "CHANGELOG.md",
        *ROOT.glob("models/*/README.md"),
        *(ROOT / "docs").rglob("*.md"),
    }
)
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```\s*$", re.S | re.M)
#: Languages a fence may name; Python is run, the others are shown.
LANGUAGES = {"python", "console", "text", "bibtex", "json", "yaml", "toml", "c"}


def fences(path: Path) -> list[tuple[str, str]]:
    return [(lang.strip(), code) for lang, code in FENCE.findall(path.read_text())]


def python_blocks(path: Path) -> list[str]:
    return [code for lang, code in fences(path) if lang == "python"]


WITH_CODE = [p for p in PAGES if python_blocks(p)]


def test_the_docs_have_python_to_run():
    # the pages this suite runs; a page that loses its examples shows up here
    names = {p.relative_to(ROOT).as_posix() for p in WITH_CODE}
    assert {"README.md", "docs/getting-started.md", "docs/tabulated.md"} <= names
    assert sum(len(python_blocks(p)) for p in WITH_CODE) >= 15


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_fence_names_its_language(page):
    # an unlabelled fence could hide Python that nothing runs
    for lang, code in fences(page):
        assert lang in LANGUAGES, f"{page.name}: a ``` fence labelled {lang!r}:\n{code[:200]}"


@pytest.mark.parametrize("page", WITH_CODE, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_python_block_of_the_page_runs_in_order(page, tmp_path, monkeypatch):
    # one namespace per page, as a reader runs them; files a block writes land in tmp_path
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__docs__"}
    for i, code in enumerate(python_blocks(page), start=1):
        exec(compile(code, f"{page.relative_to(ROOT)} block {i}", "exec"), namespace)


def test_readme_is_a_front_page():
    assert len((ROOT / "README.md").read_bytes()) <= 12 * 1024


def test_one_version_for_the_package_the_citation_and_the_changelog():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in pyproject["project"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "quad_env.__version__"}
    version = quad_env.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", version)
    assert f'version: "{version}"' in (ROOT / "CITATION.cff").read_text()
    assert f"## [{version}] - " in (ROOT / "CHANGELOG.md").read_text()
    assert f"version {version}" in (ROOT / "README.md").read_text()


def test_every_shipped_policy_is_packaged_with_its_model_card():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for folder in sorted(p for p in (ROOT / "models").iterdir() if p.is_dir()):
        if folder.name.startswith((".", "__")):
            continue
        package = f"controllers.models.{folder.name}"
        assert package in setuptools["packages"], package
        assert "README.md" in setuptools["package-data"][package], package
        card = (folder / "README.md").read_text()
        assert "python -m train" in card and "## Limits" in card, folder.name


def test_every_package_is_typed():
    for package in ("quad_env", "controllers", "train", "evaluate"):
        assert (ROOT / package / "py.typed").is_file(), package
