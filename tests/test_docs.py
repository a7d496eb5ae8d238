"""The documentation site's sources hang together (issue 29), checked without building it (CI
builds it, warnings as errors: .ci/run): every page of the nav exists, every module of both
packages is in the API reference, the README's links into docs/ resolve, and the Results page
includes the README's generated table rather than a copy of it."""

from __future__ import annotations

import re
from pathlib import Path

import yaml  # pyyaml: a dependency of dask, which the test extra installs

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CONFIG = yaml.safe_load((ROOT / "mkdocs.yml").read_text())


def _external() -> list[str]:
    """The files docs/hooks.py takes from outside docs/, by their repository paths."""
    text = (DOCS / "hooks.py").read_text()
    block = text[text.index("EXTERNAL = (") : text.index(")", text.index("EXTERNAL = ("))]
    return [p for g in re.findall(r'"([^"]+)"', block) for p in _glob(g)]


def _glob(pattern: str) -> list[str]:
    return [p.relative_to(ROOT).as_posix() for p in ROOT.glob(pattern)]


def _nav_pages(nav) -> list[str]:
    out = []
    for item in nav:
        value = item if isinstance(item, str) else next(iter(item.values()))
        out += _nav_pages(value) if isinstance(value, list) else [value]
    return out


def test_every_page_of_the_nav_exists():
    external = set(_external())
    assert "data/vot2016-n1024/REPORT.md" in external
    assert "data/vot2016-n4096/REPORT.md" in external  # the README's headline campaign
    assert "notebooks/analysis_walkthrough.ipynb" in external
    missing = [
        p for p in _nav_pages(CONFIG["nav"]) if not (DOCS / p).is_file() and p not in external
    ]
    assert not missing, missing


def test_every_page_of_docs_is_in_the_nav():
    pages = set(_nav_pages(CONFIG["nav"]))
    excluded = set(CONFIG["exclude_docs"].split())
    orphans = [p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")]
    assert not [p for p in orphans if p not in pages and p not in excluded]


def _modules() -> list[str]:
    out = []
    for pkg, folder in (("bagnoldwf", ROOT / "bagnoldwf"), ("bagnold_analysis", ROOT / "analysis")):
        for path in folder.rglob("*.py"):
            parts = [pkg, *path.relative_to(folder).with_suffix("").parts]
            if parts[-1] == "__main__" or any(p.startswith("_") and p != "__init__" for p in parts):
                continue
            out.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


def test_every_module_is_in_the_api_reference():
    """A ``::: name`` directive documents the module, and its submodules unless it says
    ``show_submodules: false``."""
    directives = []
    for page in (DOCS / "reference").glob("*.md"):
        text = page.read_text()
        for m in re.finditer(r"^::: (\S+)\n((?:    .*\n)*)", text + "\n", re.M):
            directives.append((m.group(1), "show_submodules: false" not in m.group(2)))
    covered = {name for name, _ in directives}
    deep = [name for name, sub in directives if sub]
    missing = [m for m in _modules()
               if m not in covered and not any(m.startswith(d + ".") for d in deep)]  # fmt: skip
    assert not missing, f"add them to a page of docs/reference/: {missing}"


def test_readme_links_into_the_docs_resolve():
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(((?:docs|data)/[^)#]+)\)", text)
    assert any(link.startswith("docs/") for link in links)
    assert not [link for link in links if not (ROOT / link).exists()]


def test_results_page_includes_the_readmes_generated_table():
    """The README's Results block (written by ``bagnold-analysis report --readme``) sits inside
    the snippet section that docs/results.md includes, so the site shows the same table."""
    text = (ROOT / "README.md").read_text()
    start, end = text.index("[start:results]"), text.index("[end:results]")
    assert start < text.index("<!-- results:begin -->") < text.index("<!-- results:end -->") < end
    assert '--8<-- "README.md:results"' in (DOCS / "results.md").read_text()


def test_the_docs_give_the_readmes_two_commands():
    readme = (ROOT / "README.md").read_text()
    block = readme[readme.index("```bash\n") + 8 :]
    first, second = block.splitlines()[:2]
    assert first.startswith("python3 -m venv .venv") and second == "python -m pytest"
    for page in ("index.md", "getting-started.md"):
        text = (DOCS / page).read_text()
        assert first in text and second in text, page


def _analysis_map() -> set[str]:
    """The modules that docs/developers.md's table of the analysis package names, as paths under
    analysis/ (a row with an empty first cell is in the folder of the row above)."""
    text = (DOCS / "developers.md").read_text()
    table = text[text.index("The analysis package (`analysis/`") :].split("\n\n")[1]
    named, floor = set(), ""
    for line in table.splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        floor = cells[0] or floor
        folder = re.match(r"`(\w+)/`", floor)
        for module in re.findall(r"`(\w+\.py)`", cells[1]):
            named.add(f"{folder.group(1)}/{module}" if folder else module)
    return named


def test_the_module_map_names_every_module_of_the_analysis():
    tree = {
        p.relative_to(ROOT / "analysis").as_posix()
        for p in (ROOT / "analysis").rglob("*.py")
        if p.name != "__init__.py" or p.parent == ROOT / "analysis"
    }
    named = _analysis_map()
    assert tree - named == set(), f"add them to docs/developers.md: {sorted(tree - named)}"
    assert named - tree == set(), f"not in the tree: {sorted(named - tree)}"
