"""The package's shape, read from its source: the layers import downward only, no module takes
another's private name, project imports sit at a module's top unless a comment says why, and no
function is over 60 lines (the module map in docs/developers.md describes these folders); in the
analysis package, the table sits under the scaling fits and the laws, which never import each
other, only the figures import matplotlib and the markdown of the report reads its numbers only;
every package folder ships in the wheel."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"bagnoldwf": ROOT / "bagnoldwf", "bagnold_analysis": ROOT / "analysis"}
MAX_FUNCTION_LINES = 60
#: the layers, lowest first: a module imports only from its own layer or those before it (the
#: core's modules among themselves; the CLI on top of everything)
LAYERS = (
    ("bagnoldwf.errors", "bagnoldwf.stats", "bagnoldwf.model", "bagnoldwf.options",
     "bagnoldwf.scene", "bagnoldwf.samples", "bagnoldwf.deck", "bagnoldwf.configuration",
     "bagnoldwf.reference", "bagnoldwf.resources", "bagnoldwf.correlation"),
    ("bagnoldwf.store",),
    ("bagnoldwf.engine",),
    # the analysis package: its ground (the paper's values, errors, least squares, agreement),
    # the table, the scaling fits beside the laws, the figures beside the validation, the report,
    # the command line (and the package's lazy face)
    ("bagnold_analysis.paper", "bagnold_analysis.errors", "bagnold_analysis.lsq",
     "bagnold_analysis.agreement", "bagnold_analysis.files", "bagnold_analysis.finite"),
    ("bagnold_analysis.table",),
    ("bagnold_analysis.scaling", "bagnold_analysis.laws"),
    ("bagnold_analysis.validation", "bagnold_analysis.figures"),
    ("bagnold_analysis.report",),
    ("bagnold_analysis.console", "bagnold_analysis.cli", "bagnold_analysis"),
    ("bagnoldwf.campaign",),
    ("bagnoldwf.studies",),
    ("bagnoldwf.cli", "bagnoldwf"),
)  # fmt: skip


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, root in PACKAGES.items():
        for path in root.rglob("*.py"):
            parts = [pkg, *path.relative_to(root).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path):
    """(target module, imported names, top level?, node) of each project import of a module."""
    tree = ast.parse(path.read_text())
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    top = set(map(id, tree.body))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            names = [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            target, names = node.names[0].name, []
        else:
            continue
        if target.split(".")[0] in PACKAGES:
            yield target, names, id(node) in top, node


def _layer(module: str) -> int:
    best = None
    for k, prefixes in enumerate(LAYERS):
        for pre in prefixes:
            if module == pre or module.startswith(pre + "."):
                if best is None or len(pre) > best[1]:
                    best = (k, len(pre))
    assert best is not None, f"{module} is in no layer of LAYERS"
    return best[0]


def _graph() -> dict[str, set[str]]:
    g = {}
    for name, path in MODULES.items():
        deps = set()
        for target, names, _top, _node in _imports(name, path):
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
            deps.update(subs)  # from package import module
            if target in MODULES and len(subs) < len(names) or not names:
                deps.add(target)
        deps.discard(name)
        g[name] = deps
    return g


def test_no_import_circle():
    g = _graph()
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for d in sorted(g.get(m, ())):
            # a package's __init__ importing its own submodules is its public face, not a circle
            if m == d.rsplit(".", 1)[0] or d == m.rsplit(".", 1)[0]:
                continue
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join([*stack, m, d]))
            if d not in state:
                visit(d, [*stack, m])
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m, [])


def test_layers_import_downward_only():
    wrong = []
    for name, deps in _graph().items():
        for d in deps:
            if _layer(d) > _layer(name):
                wrong.append(f"{name} imports {d}")
    assert not wrong, wrong


def test_no_private_name_crosses_modules():
    wrong = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text())
        imported = {}  # local name -> project module
        for target, _names, _top, node in _imports(name, path):
            for a in getattr(node, "names", []):
                full = f"{target}.{a.name}"
                if a.name.startswith("_") and not a.name.startswith("__"):
                    wrong.append(f"{name} imports {full}")
                if full in MODULES:
                    imported[a.asname or a.name] = full
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in imported
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                wrong.append(f"{name} uses {imported[node.value.id]}.{node.attr}")
    assert not wrong, wrong


def test_project_imports_at_module_top_unless_a_comment_says_why():
    wrong = []
    for name, path in MODULES.items():
        lines = path.read_text().splitlines()
        for target, _names, top, node in _imports(name, path):
            if top:
                continue
            if "#" not in lines[node.lineno - 1] and "#" not in lines[node.end_lineno - 1]:
                wrong.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {target}")
    assert not wrong, wrong


@pytest.mark.parametrize("pkg", sorted(PACKAGES))
def test_no_function_over_60_lines(pkg):
    long = []
    for path in PACKAGES[pkg].rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    assert not long, long


def test_a_module_over_500_lines_says_why():
    wrong = []
    for path in MODULES.values():
        text = path.read_text()
        if len(text.splitlines()) > 500 and "lines:" not in ast.get_docstring(ast.parse(text)):
            wrong.append(str(path.relative_to(ROOT)))
    assert not wrong, wrong


def test_only_the_engine_imports_lammps_and_only_the_store_h5py():
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import | ast.ImportFrom):
                mods = [a.name for a in node.names] if isinstance(node, ast.Import) else []
                mods += [node.module or ""] if isinstance(node, ast.ImportFrom) else []
                for m in mods:
                    if m.split(".")[0] == "lammps":
                        assert name.startswith("bagnoldwf.engine"), f"{name} imports lammps"
                    if m.split(".")[0] == "h5py":
                        assert name.startswith("bagnoldwf.store"), f"{name} imports h5py"


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def test_scaling_and_laws_never_import_each_other():
    pairs = (("bagnold_analysis.scaling", "bagnold_analysis.laws"),) * 2
    wrong = [
        f"{m} imports {d}"
        for (a, b), flip in zip(pairs, (False, True), strict=True)
        for m, deps in _graph().items()
        for d in deps
        if _in(m, b if flip else a) and _in(d, a if flip else b)
    ]
    assert not wrong, wrong


def test_only_the_figures_import_matplotlib_in_the_analysis():
    wrong = []
    for name, path in MODULES.items():
        if not name.startswith("bagnold_analysis") or _in(name, "bagnold_analysis.figures"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import | ast.ImportFrom):
                mods = [a.name for a in node.names] if isinstance(node, ast.Import) else []
                mods += [node.module or ""] if isinstance(node, ast.ImportFrom) else []
                wrong += [f"{name} imports {m}" for m in mods if m.split(".")[0] == "matplotlib"]
    assert not wrong, wrong


def test_figures_take_results_and_never_fit():
    """A figure draws what it is given: from the fits and laws it takes types and constants
    (capitalised names: FitResult, ScanResult, LawFit), never a function that fits."""
    wrong = []
    for name, path in MODULES.items():
        if not _in(name, "bagnold_analysis.figures"):
            continue
        for target, names, _top, _node in _imports(name, path):
            if _in(target, "bagnold_analysis.scaling") or _in(target, "bagnold_analysis.laws"):
                wrong += [
                    f"{name} imports {target}.{n}" for n in names or [""] if not n[:1].isupper()
                ]
    assert not wrong, wrong


def test_every_package_folder_ships_in_the_wheel():
    """pyproject.toml lists its packages by hand (package-dir renames analysis/): a folder with an
    __init__.py that is not listed would be missing from the installed package."""
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    dirs = {pkg: ROOT / folder for pkg, folder in tool.get("package-dir", {}).items()}
    listed = set(tool["packages"])
    found = set()
    for pkg, root in PACKAGES.items():
        assert dirs.get(pkg, ROOT / pkg) == root, f"{pkg} is not installed from {root}"
        for init in root.rglob("__init__.py"):
            found.add(".".join([pkg, *init.parent.relative_to(root).parts]))
    assert found - listed == set(), f"package folders missing from pyproject.toml: {found - listed}"
    assert listed - found == set(), f"listed packages without a folder: {listed - found}"


#: the modules of the report's markdown: each renders the numbers record it is given
MARKDOWN = ("bagnold_analysis.report.markdown", "bagnold_analysis.report.campaign_markdown",
            "bagnold_analysis.report.cells")  # fmt: skip
#: what the markdown may take from outside itself besides constants: rules over records and the
#: formatters of their values (text from a record's numbers, never from a table or a fit)
RECORD_RULES = {"bagnold_analysis.scaling.choices": {"headline"},
                "bagnold_analysis.report.numbers": {"rate_arg"},
                "bagnold_analysis.table.row_rules": {"describe_excluded", "describe_rates"}}  # fmt: skip


def test_the_report_markdown_is_a_function_of_the_numbers_record_alone():
    """The markdown imports no table, fit or law: from outside the markdown and the paper it
    takes constants (capitalised names) and the rules that read records (the headline), so
    that REPORT.md's block is what its numbers.json says and nothing else."""
    wrong = []
    for name in MARKDOWN:
        for target, names, _top, _node in _imports(name, MODULES[name]):
            if target in MARKDOWN or target == "bagnold_analysis.paper" or not names:
                if not names and target not in MARKDOWN:
                    wrong.append(f"{name} imports {target}")
                continue
            ok = RECORD_RULES.get(target, set())
            wrong += [f"{name} imports {target}.{n}" for n in names
                      if not n[:1].isupper() and n not in ok and f"{target}.{n}" not in MODULES]  # fmt: skip
    assert not wrong, wrong


#: who writes in the analysis package: the one writer of text files, the one of PNGs, and their
#: callers at the edge (the command line, the report's writer, the figures' catalogue)
WRITES = {"bagnold_analysis.files": {"open", "fdopen", "replace", "unlink"},
          "bagnold_analysis.figures.common": {"savefig"}}  # fmt: skip
WRITERS = {"bagnold_analysis.cli", "bagnold_analysis.report.writer",
           "bagnold_analysis.figures.catalogue"}  # fmt: skip
WRITING = {"write_text", "write_bytes", "to_csv", "to_json", "savefig", "dump", "fdopen",
           "replace", "rename", "unlink"}  # fmt: skip


def _writes(path: Path) -> set[str]:
    """The writing calls of a module: the methods of WRITING (to_csv with a path, replace of
    os), and open() in a mode that writes."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        n = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
        if n == "open":
            if node.args and getattr(node.args[0], "attr", None) == "devnull":
                continue  # stdout onto /dev/null (a reader that left): no file written
            mode = node.args[1] if len(node.args) > 1 else next(
                (k.value for k in node.keywords if k.arg == "mode"), None)  # fmt: skip
            flags = isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name)  # os.open
            if flags or (isinstance(mode, ast.Constant) and set(str(mode.value)) & set("wax+")):
                out.add("open")
        elif n in WRITING:
            if n == "to_csv" and not node.args:
                continue  # to a string
            if n == "replace" and not (isinstance(f, ast.Attribute)
                                       and getattr(f.value, "id", None) == "os"):  # fmt: skip
                continue  # str.replace
            if n == "dump" and any(getattr(a, "attr", None) == "stdout" for a in node.args):
                continue  # an answer on stdout
            out.add(n)
    return out


def test_one_module_writes_the_analysis_files():
    """Text files are written by files.write_text_atomic only (whole or not at all), PNGs by
    figures.common.save only; in the report only the writer writes (or removes a stale
    figure) and draws, so that the numbers are computed without a side effect."""
    wrong = []
    for name, path in MODULES.items():
        if not name.startswith("bagnold_analysis"):
            continue
        extra = _writes(path) - WRITES.get(name, set())
        if name == "bagnold_analysis.report.writer":
            extra -= {"unlink"}
        wrong += [f"{name} calls {w}" for w in sorted(extra)]
        for target, _names, _top, _node in _imports(name, path):
            if target == "bagnold_analysis.files" and name not in WRITERS:
                wrong.append(f"{name} imports {target}")
            if (_in(name, "bagnold_analysis.report") and name != "bagnold_analysis.report.writer"
                    and _in(target, "bagnold_analysis.figures")):  # fmt: skip
                wrong.append(f"{name} draws ({target})")
    assert not wrong, wrong
