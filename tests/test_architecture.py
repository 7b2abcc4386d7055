"""The shape of the code, enforced: layers, no import cycles, imports at module level, no private names across
subpackages, one job per subpackage said in its ``__init__``.

The layers are the import-linter contract in ``pyproject.toml`` (``make lint`` runs ``lint-imports`` on it); the
tests read that contract and check it here on grimp's graph of every import, those inside functions included,
so a wrong-way import or a cycle fails the suite with the modules named.  The package stands in five folders of
the repository (``core/`` and the four rooms, :mod:`package_layout`); grimp reads it through a view laid out as
the wheel lays it out.  Each checker is first shown to catch what it is for, on a small package made for the
purpose.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import grimp
import package_layout
import pytest

from eombench.benchmarks.runner.provenance import SHARED_SOURCES, source_files

ROOT = package_layout.ROOT
MODULES = package_layout.modules()
CONTRACTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
LAYERS = next(c for c in CONTRACTS if c["type"] == "layers")["layers"]


def _layer_of(module: str, layers: list[list[str]]) -> tuple[int, str] | None:
    for level, siblings in enumerate(layers):
        for sibling in siblings:
            if module == sibling or module.startswith(sibling + "."):
                return level, sibling
    return None


def wrong_way_imports(graph, layers: list[str]) -> list[str]:
    """Every direct import from a layer to one above it, or between independent siblings of one layer
    (``a | b``); ``layers`` from top to bottom, as import-linter reads them."""
    split = [[s.strip() for s in layer.split("|")] for layer in layers]
    found = []
    for importer in sorted(graph.modules):
        mine = _layer_of(importer, split)
        if mine is None:
            continue
        for imported in sorted(graph.find_modules_directly_imported_by(importer)):
            theirs = _layer_of(imported, split)
            if theirs is None:
                continue
            if theirs[0] < mine[0] or (theirs[0] == mine[0] and theirs[1] != mine[1]):
                found.append(f"{importer} imports {imported}")
    return found


def import_cycles(graph) -> list[list[str]]:
    """The strongly connected groups of two or more modules (Tarjan), each a cycle of imports."""
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.find_modules_directly_imported_by(v):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10_000))
    try:
        for module in sorted(graph.modules):
            if module not in index:
                visit(module)
    finally:
        sys.setrecursionlimit(limit)
    return groups


def modules_in(package: Path) -> list[tuple[str, Path]]:
    """``(module name, file)`` of every module of the package in the one folder ``package``."""
    out = []
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(package.parent).with_suffix("").parts
        out.append((".".join(parts[:-1] if parts[-1] == "__init__" else parts), path))
    return out


def _absolute(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")[: len(module.split(".")) - node.level + (1 if is_package else 0)]
    return ".".join(base + ([node.module] if node.module else []))


def function_level_imports(modules: list[tuple[str, Path]]) -> list[tuple[str, int, str, bool, bool]]:
    """``(module, line, imported, internal, has_reason)`` for each import inside a function of ``modules``
    (``(name, file)``): a reason is a comment on its line or on the line above it."""
    top = modules[0][0].split(".")[0]
    out = []
    for module, path in modules:
        source = path.read_text(encoding="utf-8")
        lines = source.splitlines()
        for function in ast.walk(ast.parse(source)):
            if not isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(function):
                if not isinstance(node, ast.Import | ast.ImportFrom):
                    continue
                names = ([_absolute(module, node, path.name == "__init__.py")] if isinstance(node, ast.ImportFrom)
                         else [a.name for a in node.names])
                above = lines[node.lineno - 2].strip() if node.lineno > 1 else ""
                reason = "#" in lines[node.lineno - 1] or above.startswith("#")
                for name in names:
                    out.append((module, node.lineno, name, name.split(".")[0] == top, reason))
    return sorted(set(out))


def _subpackage(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:3] if len(parts) > 3 and parts[1] == "benchmarks" else parts[:2])


def private_imports_across_subpackages(modules: list[tuple[str, Path]]) -> list[str]:
    """``from a.b import _name`` where ``a.b`` lies in another subpackage than the importer."""
    top = modules[0][0].split(".")[0]
    found = []
    for module, path in modules:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                source = _absolute(module, node, path.name == "__init__.py")
                if source.split(".")[0] != top or _subpackage(source) == _subpackage(module):
                    continue
                found += [f"{module} imports {source}.{a.name}" for a in node.names if a.name.startswith("_")]
    return found


def lazy_name_uses(modules: list[tuple[str, Path]], names: set[str], holder: str) -> list[str]:
    """Every use, outside the module ``holder`` that defines them, of a name the package root gives lazily
    (``from eombench import form``, ``eombench.form``): a way up the layers that grimp cannot see, since the root
    resolves it with ``importlib`` on first use."""
    top = modules[0][0].split(".")[0]
    found = []
    for module, path in modules:
        if module in (holder, top):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and _absolute(module, node, path.name == "__init__.py") == top:
                found += [f"{module} imports {top}.{a.name}" for a in node.names if a.name in names]
            elif (isinstance(node, ast.Attribute) and node.attr in names and isinstance(node.value, ast.Name)
                  and node.value.id == top):
                found.append(f"{module} uses {top}.{node.attr}")
    return sorted(set(found))


# ---------------------------------------------------------------------------
# The checkers catch what they are for
# ---------------------------------------------------------------------------


@pytest.fixture
def planted(tmp_path, monkeypatch):
    """A package ``planted`` with layers top > middle > bottom, one wrong-way import inside a function (bottom
    imports top), a cycle (middle.a ↔ middle.b), and a private name imported across subpackages."""
    files = {
        "__init__.py": "",
        "top/__init__.py": "",
        "top/verb.py": "from planted.middle import a\nfrom planted.bottom.core import _helper\n",
        "middle/__init__.py": "",
        "middle/a.py": "from planted.middle import b\n",
        "middle/b.py": "def late():\n    from planted.middle import a\n    return a\n",
        "bottom/__init__.py": "",
        "bottom/core.py": "def _helper():\n    from planted.top import verb  # the wrong way\n    return verb\n",
    }
    for name, text in files.items():
        (tmp_path / "planted" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "planted" / name).write_text(text)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path / "planted"


def test_the_lazy_name_checker_finds_a_lower_module_that_reaches_the_api_through_the_root(tmp_path):
    files = {"__init__.py": "import importlib\n\ndef __getattr__(name):\n    return importlib.import_module('p.api')\n",
             "api.py": "def form():\n    return 1\n",
             "low.py": "import p\n\ndef f():\n    return p.form()\n",
             "lower.py": "from p import form\n",
             "fine.py": "import p\nX = p.__name__\n"}
    for name, text in files.items():
        (tmp_path / "p" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "p" / name).write_text(text)
    modules = [("p", tmp_path / "p" / "__init__.py")] + [(f"p.{n[:-3]}", tmp_path / "p" / n) for n in files
                                                           if n != "__init__.py"]
    assert lazy_name_uses(modules, {"form"}, "p.api") == ["p.low uses p.form", "p.lower imports p.form"]


def test_the_checkers_find_a_planted_wrong_way_import_a_cycle_and_a_private_import(planted):
    graph = grimp.build_graph("planted", cache_dir=None)
    assert wrong_way_imports(graph, ["planted.top", "planted.middle", "planted.bottom"]) == [
        "planted.bottom.core imports planted.top.verb"]
    assert wrong_way_imports(graph, ["planted.top", "planted.middle | planted.bottom"]) == [
        "planted.bottom.core imports planted.top.verb"]
    assert sorted(import_cycles(graph)) == [["planted.bottom.core", "planted.top.verb"],
                                            ["planted.middle.a", "planted.middle.b"]]
    inside = function_level_imports(modules_in(planted))
    assert [(m, name, reason) for m, _, name, _, reason in inside] == [
        ("planted.bottom.core", "planted.top", True), ("planted.middle.b", "planted.middle", False)]
    assert private_imports_across_subpackages(modules_in(planted)) == [
        "planted.top.verb imports planted.bottom.core._helper"]


# ---------------------------------------------------------------------------
# eombench holds to them
# ---------------------------------------------------------------------------


_GRAPH_OF_THE_VIEW = """
import json, grimp
graph = grimp.build_graph("eombench", cache_dir=None)
print(json.dumps([[m, sorted(graph.find_modules_directly_imported_by(m))] for m in sorted(graph.modules)]))
"""


@pytest.fixture(scope="module")
def graph():
    """grimp's graph of eombench, read in a process that finds the package in its view (grimp walks the one folder
    of the package it finds), rebuilt here import by import."""
    with package_layout.view_environment() as env:
        done = subprocess.run([sys.executable, "-c", _GRAPH_OF_THE_VIEW], env=env, cwd=ROOT, capture_output=True,
                              text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    graph = grimp.ImportGraph()
    for module, imported in json.loads(done.stdout):
        graph.add_module(module)
        for other in imported:
            graph.add_import(importer=module, imported=other)
    return graph


def test_the_graph_holds_every_module_of_the_five_folders(graph):
    """The view leaves nothing out: grimp's modules are the modules of core/ and the four rooms (a namespace folder
    inside a package, such as reports/fonts, is no module to grimp and imports nothing of eombench)."""
    namespaces = {name for name, path in MODULES if not (path.parent / "__init__.py").exists()}
    assert set(graph.modules) == {name for name, _ in MODULES} - namespaces
    assert {"eombench.methods.builtin.crba", "eombench.benchmarks.cli.app", "eombench.graph.dag"} <= graph.modules


def test_no_import_goes_the_wrong_way_through_the_layers(graph):
    assert LAYERS[0] == "eombench.benchmarks.cli | eombench.api" and LAYERS[-1].startswith("eombench.errors")
    assert wrong_way_imports(graph, LAYERS) == []


def test_no_import_cycle_between_modules_counting_imports_inside_functions(graph):
    assert import_cycles(graph) == []


def test_the_cells_child_side_never_loads_the_supervisor_or_a_runner(graph):
    (contract,) = [c for c in CONTRACTS if c["type"] == "forbidden"]
    for source in contract["source_modules"]:
        for forbidden in contract["forbidden_modules"]:
            assert not graph.chain_exists(importer=source, imported=forbidden, as_packages=True), (source, forbidden)


def test_imports_between_eombench_modules_are_at_module_level_and_every_lazy_import_says_why():
    inside = function_level_imports(MODULES)
    assert [f"{m}:{line} imports {name}" for m, line, name, internal, _ in inside if internal] == []
    assert [f"{m}:{line} imports {name}" for m, line, name, _, reason in inside if not reason] == []


_LAZY_NAMES = """
import json, sys
import eombench
loaded_with_the_package = "eombench.api" in sys.modules
resolved = {name: getattr(eombench, name) for name in eombench.LAZY}
import eombench.api
print(json.dumps({"loaded_with_the_package": loaded_with_the_package, "lazy": eombench.LAZY,
                  "same": {name: value is getattr(eombench.api, name) for name, value in resolved.items()},
                  "api_all": sorted(eombench.api.__all__), "dir": sorted(set(eombench.LAZY) - set(dir(eombench)))}))
"""


def test_the_roots_lazy_names_resolve_all_from_the_api_which_the_package_does_not_load():
    """The package root gives the API's names lazily (PEP 562), through ``importlib``, which no import checker
    sees: each name must resolve, be the API's own object, come from ``eombench.api`` (the top layer) alone, and
    ``import eombench`` must leave the API unloaded; and no module below uses a lazy name to reach the API."""
    done = subprocess.run([sys.executable, "-c", _LAZY_NAMES], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout)
    assert found["loaded_with_the_package"] is False
    assert set(found["lazy"].values()) == {"eombench.api"}
    assert sorted(found["lazy"]) == found["api_all"] and all(found["same"].values()) and found["dir"] == []
    layers = [[s.strip() for s in layer.split("|")] for layer in LAYERS]
    assert _layer_of("eombench.api", layers) == (0, "eombench.api")
    assert lazy_name_uses(MODULES, set(found["lazy"]) - {"__version__"}, "eombench.api") == []


def test_no_private_name_is_imported_across_subpackages():
    assert private_imports_across_subpackages(MODULES) == []


def test_every_subpackage_says_its_job_and_every_layer_what_it_may_import():
    layers = {s.strip() for layer in LAYERS for s in layer.split("|")}
    for module, init in MODULES:
        if init.name != "__init__.py":
            continue
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
        assert len(doc.split()) >= 8, f"{module} has no docstring saying its job"
        if module in layers and module not in ("eombench.errors", "eombench.cache"):
            assert "import" in doc, f"{module}'s docstring does not say what it may import"


# ---------------------------------------------------------------------------
# The hashed sources follow the code
# ---------------------------------------------------------------------------


def test_every_hashed_source_is_a_file_of_this_package_and_a_missing_one_fails():
    files = source_files()
    assert len(files) == len(set(files)) == len(SHARED_SOURCES)
    folders = [folder for _, folder in package_layout.roots()]
    assert all(Path(f).is_file() and any(folder in Path(f).parents for folder in folders) for f in files)
    with pytest.raises(ModuleNotFoundError, match="eombench.methods.moved_away"):
        source_files(("eombench.methods.base", "eombench.methods.moved_away"))
    with pytest.raises(FileNotFoundError, match="missing.cpp"):
        source_files(("eombench.graph:missing.cpp",))
