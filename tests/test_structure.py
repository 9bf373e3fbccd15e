"""The package's shape: imports point down the layers, never in a circle; modules stay small.

Layers (docs/architecture.md): apps → rules → pipeline / models → acquisition / kinematics /
config → core. Every import counts, at module level or inside a function (a function-level
import is still a dependency, only a later one), including ``TYPE_CHECKING`` blocks and
``importlib.import_module("epicycle....")`` with a literal name. Read with :mod:`ast`, so the
test sees the source as written, whatever is installed.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "epicycle"
MAX_MODULE_LINES = 800

#: Layer of each top-level part of the package (higher may import lower or equal, not higher).
LAYERS = {
    "apps": 5,
    "rules": 4,
    "pipeline": 3,
    "models": 3,
    "acquisition": 2,
    "kinematics": 2,
    "config": 2,
    "": 2,  # the root package: ``import epicycle`` re-exports config and core
    "core": 1,
    "errors": 1,
    "resources": 1,
    "jit": 1,
    "threads": 1,
}


def module_name(path: Path) -> str:
    """Dotted name of a source file of the package."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def all_modules() -> dict[str, Path]:
    """Every module of the package by dotted name."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


MODULES = all_modules()


def layer(module: str) -> int:
    """Layer of a dotted module name (its first part below ``epicycle``)."""
    part = module.split(".")[1] if "." in module else ""
    if part not in LAYERS:
        raise AssertionError(f"{module}: no layer assigned (add it to LAYERS and docs)")
    return LAYERS[part]


def _resolve_from(source: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    is_pkg = MODULES[source].name == "__init__.py"
    base = source.split(".")
    base = base if is_pkg else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(source: str, text: str | None = None) -> Iterator[tuple[str, int]]:
    """(imported module, line) for every import by ``source`` (its file, or ``text``)."""
    tree = ast.parse(MODULES[source].read_text(encoding="utf-8") if text is None else text)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            target = _resolve_from(source, node)
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                # ``from pkg import module`` depends on the module, else on the package
                yield (sub if sub in MODULES else target), node.lineno
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            yield node.args[0].value, node.lineno


def graph() -> dict[str, set[str]]:
    """Module → the package modules it imports."""
    out: dict[str, set[str]] = {}
    for source in MODULES:
        deps = set()
        for target, _ in imports_of(source):
            if target.split(".")[0] == "epicycle" and target != source:
                # an imported name that is not a module file belongs to the nearest module
                while target not in MODULES and "." in target:
                    target = target.rsplit(".", 1)[0]
                deps.add(target)
        out[source] = deps
    return out


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan 1972, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    comp.append(top)
                    if top == node:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def test_every_module_has_a_layer() -> None:
    for module in MODULES:
        layer(module)


def test_no_import_points_up_a_layer() -> None:
    upward = []
    for source in MODULES:
        for target, line in imports_of(source):
            if target.split(".")[0] == "epicycle" and layer(target) > layer(source):
                upward.append(f"{MODULES[source].relative_to(PACKAGE.parent)}:{line} {target}")
    assert upward == []


def test_no_import_cycle() -> None:
    assert cycles(graph()) == []


def test_cycle_finder_finds_a_cycle_and_accepts_a_tree() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_function_level_relative_and_string_imports_are_seen() -> None:
    src = (
        "import importlib\n"
        "def f():\n"
        "    from epicycle.apps import cli\n"
        "    from . import thresholds\n"
        "    importlib.import_module('epicycle.pipeline.tsa')\n"
    )
    found = dict(imports_of("epicycle.rules.diagnosis", src))
    assert found == {
        "importlib": 1,
        "epicycle.apps.cli": 3,
        "epicycle.rules.thresholds": 4,
        "epicycle.pipeline.tsa": 5,
    }
    assert layer("epicycle.apps.cli") > layer("epicycle.rules.diagnosis")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_is_at_most_800_lines(module: str) -> None:
    n = len(MODULES[module].read_text(encoding="utf-8").splitlines())
    assert n <= MAX_MODULE_LINES, f"{module}: {n} lines (split it by job)"


# --------------------------------------------------------------------------- documentation

DOCS = PACKAGE.parent / "docs"
#: Public functions with four or more parameters and still no ``Parameters`` section, when the
#: docstring rule came in: the list may only shrink (document one, delete its line).
UNDOCUMENTED = Path(__file__).with_name("undocumented_parameters.txt")


def test_cited_design_notes_exist() -> None:
    cited, stale = set(), []
    for module, path in MODULES.items():
        text = path.read_text(encoding="utf-8")
        cited.update(re.findall(r"docs/([\w-]+\.md)", text))
        # documents named in capitals (SPEC §3, ARCHITECTURE) that the repository does not hold
        bare = re.findall(r"\b(?:SPEC §|ARCHITECTURE\b|STYLE\.md)", text)
        stale += [f"{module}: {m}" for m in bare]
    assert cited, "the package cites no design note"
    assert sorted(n for n in cited if not (DOCS / n).is_file()) == []
    assert stale == []


def _public_functions() -> Iterator[tuple[str, ast.FunctionDef]]:
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
                yield f"{module}.{node.name}", node
            elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                for fn in node.body:
                    if isinstance(fn, ast.FunctionDef) and not fn.name.startswith("_"):
                        yield f"{module}.{node.name}.{fn.name}", fn


def undocumented_parameters() -> set[str]:
    """Public functions with ≥ 4 parameters whose docstring has no ``Parameters`` section."""
    out = set()
    for name, fn in _public_functions():
        args = [a.arg for a in (*fn.args.args, *fn.args.kwonlyargs) if a.arg not in {"self", "cls"}]
        if len(args) >= 4 and "Parameters\n" not in (ast.get_docstring(fn) or ""):
            out.add(name)
    return out


def test_public_functions_with_many_parameters_document_them() -> None:
    known = set(UNDOCUMENTED.read_text(encoding="utf-8").split())
    found = undocumented_parameters()
    assert sorted(found - known) == [], "add a numpydoc Parameters section"
    assert sorted(known - found) == [], f"documented now: delete from {UNDOCUMENTED.name}"
