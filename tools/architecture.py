"""The package's shape, read from its source: module sizes, long functions, the import graph.

    python tools/architecture.py [granchan/]   # modules > 400 lines, functions > 80 lines, cycles

Standard library only; nothing is imported or run, every file is parsed with
:mod:`ast`. ``tests/test_architecture.py`` asserts on the same functions.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "granchan"
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


def modules(package: Path = PACKAGE) -> dict[str, Path]:
    """{dotted module name: file} of every ``*.py`` below ``package``."""
    found = {}
    for path in sorted(package.rglob("*.py")):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def line_count(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def long_modules(limit: int = MAX_MODULE_LINES, package: Path = PACKAGE) -> dict[str, int]:
    """{module: lines} of the modules longer than ``limit`` lines."""
    sizes = {name: line_count(path) for name, path in modules(package).items()}
    return {name: n for name, n in sizes.items() if n > limit}


def long_functions(limit: int = MAX_FUNCTION_LINES,
                   package: Path = PACKAGE) -> list[tuple[str, str, int, int]]:
    """(module, qualified function name, first line, lines) of functions past ``limit``
    lines (decorators and docstring included)."""
    found = []
    for name, path in modules(package).items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for qualname, node in _functions(tree):
            lines = node.end_lineno - node.lineno + 1
            if lines > limit:
                found.append((name, qualname, node.lineno, lines))
    return found


def _functions(tree: ast.AST, prefix: str = ""):
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            qualname = prefix + node.name
            if not isinstance(node, ast.ClassDef):
                yield qualname, node
            yield from _functions(node, qualname + ".")


def imports(name: str, path: Path, known=None) -> set[str]:
    """The modules ``name`` imports, at any depth (inside functions too), absolute.

    known: the package's modules; then only those are returned, and
    ``from a.b import c`` is an import of ``a.b.c`` where that is a module,
    else of ``a.b``. Without it: every module of any package (``from a.b
    import c`` is ``a.b``; ``__future__`` left out).
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module != "__future__":
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            if known is None:
                found.add(base)
                continue
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base)
    if known is None:
        return found
    return {target for target in found if target in known and target != name}


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """{module: the package's modules it imports} (other packages left out)."""
    known = modules(package)
    return {name: imports(name, path, known) for name, path in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):  # recursion depth is bounded by the package's ~80 modules
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(found, key=sorted)


def main(argv: list[str]) -> int:
    package = Path(argv[0]).resolve() if argv else PACKAGE
    long = long_modules(package=package)
    print(f"modules over {MAX_MODULE_LINES} lines: {len(long)}")
    for name, lines in sorted(long.items(), key=lambda item: -item[1]):
        print(f"  {lines:5d}  {name}")
    functions = long_functions(package=package)
    print(f"functions over {MAX_FUNCTION_LINES} lines: {len(functions)}")
    for module, function, line, lines in sorted(functions, key=lambda item: -item[3]):
        print(f"  {lines:5d}  {module}:{line} {function}")
    found = cycles(import_graph(package))
    print(f"import cycles: {len(found)}")
    for component in found:
        print("  " + " <-> ".join(sorted(component)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
