"""The Python package's layers (issue 11): the CLI is the top and nothing imports it, and the
import graph among growpath's modules has no cycle.

The graph is read from the source with `ast` (no module is imported), counting every import
statement wherever it stands: at the top, inside functions (lazy imports) or under `if`.
`from growpath.x import name` is an edge to the submodule growpath.x.name when there is one, else to
growpath.x itself. A package's own __init__ is not counted as imported by its submodules (Python
runs it first, but that is not a dependency the code states).
"""

import ast
import os
from pathlib import Path

PACKAGE = "growpath"
# The source folder; GROWPATH_LAYOUT_SOURCE points the test at another tree (e.g. an older checkout).
SOURCE = Path(os.environ.get("GROWPATH_LAYOUT_SOURCE", Path(__file__).resolve().parents[1] / "python" / PACKAGE))
# Compiled extension modules (built by maturin from crates/growpath-python): leaves of the graph.
NATIVE_MODULES = {f"{PACKAGE}._core"}


def module_files():
    """Dotted module name -> source file, for every .py file of the package."""
    modules = {}
    for path in sorted(SOURCE.rglob("*.py")):
        parts = (PACKAGE,) + path.relative_to(SOURCE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def imported_modules(name, path, known):
    """The growpath modules that the module `name` (source file `path`) imports."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    targets = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                targets.add(deepest_module(alias.name, known))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:
                submodule = f"{source}.{alias.name}"
                targets.add(submodule if submodule in known else deepest_module(source, known))
    return {target for target in targets if target is not None and target != name}


def deepest_module(dotted, known):
    """The longest prefix of `dotted` that is a growpath module (None outside the package)."""
    parts = dotted.split(".")
    for end in range(len(parts), 0, -1):
        prefix = ".".join(parts[:end])
        if prefix in known:
            return prefix
    return None


def import_graph():
    files = module_files()
    known = set(files) | NATIVE_MODULES
    return {name: imported_modules(name, path, known) for name, path in files.items()}


def import_cycles(graph):
    """The groups of modules that import each other in a circle (strongly connected components of
    more than one module, Tarjan's algorithm), each sorted; [] for a graph without cycles."""
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(module):
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in sorted(graph.get(module, ())):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == module:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return sorted(groups)


def test_the_graph_sees_the_package():
    graph = import_graph()
    assert f"{PACKAGE}.cli" in graph and f"{PACKAGE}.planner" in graph, sorted(graph)
    # The reader finds top-level and lazy (inside a function) imports alike.
    assert f"{PACKAGE}.planner" in graph[f"{PACKAGE}.cli"]
    assert f"{PACKAGE}.report" in graph[f"{PACKAGE}.cli"]  # imported inside a command function
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a", "e"}, "e": {"d"}}) == [["a", "b", "c"], ["d", "e"]]
    assert import_cycles({"a": {"b"}, "b": set(), "c": {"a", "b"}}) == []


def test_nothing_imports_the_cli():
    # Only the entry point of ``python -m growpath`` stands above the command line.
    graph = import_graph()
    importers = sorted(module for module, targets in graph.items() if f"{PACKAGE}.cli" in targets and module != f"{PACKAGE}.__main__")
    assert importers == [], f"{PACKAGE}.cli is the top layer, yet imported by {importers}"


def test_no_import_cycle():
    graph = import_graph()
    cycles = import_cycles(graph)
    described = ["; ".join(f"{m} -> {', '.join(sorted(graph[m] & set(group)))}" for m in group) for group in cycles]
    assert cycles == [], "modules importing each other in a circle: " + " | ".join(described)
