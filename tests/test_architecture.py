"""The package's structure: layers point inward, no import cycles, no borrowing of private names.

Imports are read with ``ast`` from the source (run-time imports, including those
inside functions; imports under ``if TYPE_CHECKING:`` are for annotations only
and are not counted). See docs/architecture.md.
"""
from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "toolkit"

#: Lowest first; a module may import its own layer and the layers below it.
LAYERS = (
    ("base", ("toolkit", "toolkit.errors", "toolkit.conventions", "toolkit.limits", "toolkit.transforms")),
    ("model", ("toolkit.model", "toolkit.canonical")),
    ("ops", ("toolkit.ops",)),
    ("io", ("toolkit.io",)),
    ("pipeline", ("toolkit.pipeline", "toolkit.capture", "toolkit.validation", "toolkit.creation",
                  "toolkit.inspector")),
    ("batch", ("toolkit.batch",)),
    ("cli", ("toolkit.cli", "toolkit.demo", "toolkit.__main__")),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int:
    best, rank = -1, None
    for k, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, rank = len(prefix), k
    if rank is None:
        raise AssertionError(f"{module} is in no layer of tests/test_architecture.py (and docs/architecture.md)")
    return rank


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                skip.update(id(n) for n in ast.walk(child))
    return skip


def imports(module: str) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) for every run-time import of toolkit code."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    skip = _type_checking_nodes(tree)
    found = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source != "toolkit" and not source.startswith("toolkit."):
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                if sub in MODULES:
                    found.append((sub, None, node.lineno))
                else:
                    found.append((source, alias.name, node.lineno))
        elif isinstance(node, ast.Import):
            found += [(a.name, None, node.lineno) for a in node.names if a.name.split(".")[0] == "toolkit"]
    return found


def graph() -> dict[str, set[str]]:
    return {m: {target for target, _, _ in imports(m) if target != m} for m in MODULES}


def test_every_module_has_a_layer():
    for module in MODULES:
        layer_of(module)


def test_no_upward_imports():
    upward = []
    for module in MODULES:
        for target, _, line in imports(module):
            if layer_of(target) > layer_of(module):
                upward.append(f"{MODULES[module].relative_to(PACKAGE.parent)}:{line}: {module} "
                              f"({LAYERS[layer_of(module)][0]}) imports {target} ({LAYERS[layer_of(target)][0]})")
    assert not upward, "imports that point outward:\n" + "\n".join(upward)


def test_no_import_cycles():
    edges = graph()
    # Tarjan's strongly connected components.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in MODULES:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in MODULES:
        if module not in index:
            visit(module)
    # A package importing its own submodules (to re-export them) while they import the package's
    # registry is the one allowed pattern: toolkit.io <-> toolkit.io.<format> goes through functions.
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def _owner(module: str) -> str:
    """The package a private module belongs to (``toolkit.io`` for ``toolkit.io._atomic``)."""
    return module.rsplit(".", 1)[0]


def test_no_private_names_of_other_modules():
    borrowed = []
    for module in MODULES:
        package = module if MODULES[module].name == "__init__.py" else _owner(module)
        for target, name, line in imports(module):
            where = f"{MODULES[module].relative_to(PACKAGE.parent)}:{line}"
            leaf = target.rsplit(".", 1)[-1]
            if leaf.startswith("_") and not leaf.startswith("__") and _owner(target) != package:
                borrowed.append(f"{where}: private module {target}")
            if name and name.startswith("_") and not name.startswith("__") and target != module:
                borrowed.append(f"{where}: {target}.{name}")
    assert not borrowed, "imports of another module's private names:\n" + "\n".join(borrowed)


def test_wheel_lists_every_package():
    """pyproject lists the packages explicitly (for the schemas mapping): a new subpackage must be added."""
    config = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    on_disk = {module_name(p.parent / "__init__.py") for p in PACKAGE.rglob("__init__.py")}
    assert on_disk <= listed, f"add to [tool.setuptools] packages: {sorted(on_disk - listed)}"
    assert config["package-dir"]["toolkit._schemas"] == "schemas"


@pytest.mark.parametrize("name", __import__("toolkit").__all__)
def test_public_names_resolve(name):
    import toolkit

    assert getattr(toolkit, name) is not None


@pytest.mark.parametrize("name", [n for n in __import__("toolkit").__all__ if n[0].islower() and n != "__version__"]
                         + ["Inspector"])
def test_public_functions_have_a_runnable_example(name):
    """Their examples run as doctests (``--doctest-modules`` on toolkit/, see pyproject)."""
    import toolkit

    doc = getattr(toolkit, name).__doc__ or ""
    examples = [line for line in doc.splitlines() if line.strip().startswith(">>>")]
    assert examples, f"toolkit.{name} has no example in its docstring"
    assert not all("doctest: +SKIP" in line for line in examples), f"toolkit.{name}'s example never runs"
