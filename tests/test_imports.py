"""The shape of probskin's import graph: one-way layers, thin package ``__init__`` files.

The graph is built statically (:mod:`ast`, nothing is imported) from every module of the
package. A node is a module (``probskin.readers.trc``) or a package (``probskin.readers``, its
``__init__.py``); an edge is an import statement naming another probskin module:
``import probskin.x``, ``from probskin.x import y`` (to ``probskin.x.y`` when that is a
module, else to ``probskin.x``) and relative imports. Importing ``probskin.a.b`` also runs
``probskin.a``'s ``__init__``; that implicit edge is left out, since every package would
otherwise form a circle with the modules it re-exports.

The main check counts module-level imports (those outside any function or method, including
under ``if`` or ``try`` at module level): they fix the order in which modules load, and a
circle among them is what breaks an import. Imports inside functions are deliberate lazy loads
(casadi, emcee, ezc3d, the CLI's subcommands); a second check counts them too, and finds no
circle either (:func:`test_no_circle_counting_the_imports_inside_functions`): a lazy import
that points back up a layer is a circle all the same, only one that breaks later.

``probskin.estimation.estimate`` and ``probskin.inference.sample`` are modules whose main
function shares their name; the package attribute is the function, so tests that patch a
helper take the module from :func:`importlib.import_module`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import probskin

ROOT = Path(probskin.__file__).parent
#: Lines a package ``__init__.py`` may have: a docstring and re-exports, no code.
MAX_INIT_LINES = 60


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in sorted(ROOT.rglob("*.py"))}


def _all_imports(tree: ast.Module):
    """Every import statement of a module, inside functions too."""
    return (node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom)))


def _module_level(tree: ast.Module):
    """The import statements of a module that run when it is imported (not inside a def)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            todo.extend(child for child in ast.iter_child_nodes(node) if isinstance(child, ast.stmt))


def import_graph(lazy: bool = False) -> dict[str, set[str]]:
    """Module -> the probskin modules it imports at module level (also in functions if ``lazy``)."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in (_all_imports if lazy else _module_level)(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                targets = [f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules else source
                           for alias in node.names]
            edges.update(t for t in targets if t in modules and t != name)
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of the graph as a list of modules (first == last), or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[str] = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_graph_sees_the_imports_it_should():
    graph = import_graph()
    assert "probskin.readers.trial" in graph["probskin.readers.trc"]
    assert "probskin.estimation.estimate" in graph["probskin.estimation"]
    assert "probskin.conventions" in graph["probskin.estimation.estimate"]  # from probskin import conventions
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_circle_among_module_level_imports():
    cycle = find_cycle(import_graph())
    assert cycle is None, f"Expected no circle in probskin's module-level imports, got {' -> '.join(cycle)}"


def test_no_circle_counting_the_imports_inside_functions():
    cycle = find_cycle(import_graph(lazy=True))
    assert cycle is None, f"Expected no circle in probskin's imports, lazy ones included, got {' -> '.join(cycle)}"


def test_trc_and_c3d_import_the_trial_type_not_the_dispatch():
    graph = import_graph()
    for reader in ("probskin.readers.trc", "probskin.readers.c3d"):
        assert "probskin.readers.markers" not in graph[reader]
        assert "probskin.readers.trial" in graph[reader]


def test_package_init_files_are_thin():
    long = {name: n for name, path in _modules().items()
            if path.name == "__init__.py" and (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_INIT_LINES}
    assert not long, f"Expected every __init__.py within {MAX_INIT_LINES} lines, got {long}"


#: Lines a module should stay within (the issue's "about 600").
MAX_MODULE_LINES = 600
def test_no_module_over_600_lines():
    long = {name for name, path in _modules().items()
            if len(path.read_text(encoding="utf-8").splitlines()) > MAX_MODULE_LINES}
    assert not long, f"Expected no module over {MAX_MODULE_LINES} lines, got {sorted(long)}"


def test_the_lazy_namespace_lists_its_names_for_tab_completion():
    names = dir(probskin)
    assert set(probskin.__all__) <= set(names)
    assert "estimate" in names and "load_posterior" in names and "__version__" in names
    assert names == sorted(names)
