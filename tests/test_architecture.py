"""The package's structure, as docs/architecture.md describes it, checked on the source.

- the import direction between the packages (import-linter contracts in pyproject.toml);
- no import cycle between vestim's modules, counting imports inside functions too (so no
  function-local import dodges one);
- no private name (``_x``) imported from another module;
- no estimator named by a string outside ``vestim/estimators`` (consumers iterate the registry).
"""

import ast
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src" / "vestim"


def _modules():
    for path in sorted(SOURCE.rglob("*.py")):
        parts = path.relative_to(SOURCE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        yield name, path, ast.parse(path.read_text(encoding="utf-8"))


def _imported(name: str, path: Path, node: ast.AST):
    """The vestim modules one import statement names (relative imports resolved)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names if alias.name.split(".")[0] == "vestim"]
    if isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
            base = ".".join(package[: len(package) - node.level + 1] + ([base] if base else []))
        if base.split(".")[0] != "vestim":
            return []
        return [base] + [f"{base}.{alias.name}" for alias in node.names]
    return []


def test_import_contracts_hold():
    importlinter = pytest.importorskip("importlinter", reason="import-linter is a test dependency (pip install '.[test]')")
    from importlinter.cli import lint_imports

    assert importlinter is not None
    assert lint_imports(config_filename=str(SOURCE.parents[1] / "pyproject.toml")) == 0


def test_no_import_cycles_even_inside_functions():
    modules = {name: (path, tree) for name, path, tree in _modules()}
    graph = {name: set() for name in modules}
    for name, (path, tree) in modules.items():
        for node in ast.walk(tree):
            for target in _imported(name, path, node):
                if target in modules and target != name and not name.startswith(target + "."):
                    graph[name].add(target)
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(target):] + [target]))
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module)


def test_no_private_name_is_imported_from_another_module():
    crossing = []
    for name, path, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("vestim"):
                crossing += [f"{name} imports {node.module}.{alias.name}" for alias in node.names if alias.name.startswith("_") and not alias.name.startswith("__")]
    assert not crossing, crossing


def test_no_estimator_is_named_outside_the_estimators_package():
    from vestim.estimators import names

    known = set(names())
    named = []
    for name, path, tree in _modules():
        if name.startswith("vestim.estimators"):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in known:
                named.append(f"{name}:{node.lineno}: {node.value!r}")
    assert not named, named


def test_test_modules_have_unique_names():
    """pytest imports test modules by basename (no __init__.py in tests/): two of one name break the collection."""
    from collections import Counter

    names = Counter(path.name for path in Path(__file__).resolve().parent.rglob("test_*.py"))
    assert not [name for name, count in names.items() if count > 1]
