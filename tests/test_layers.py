"""The house rules, read from the source: layer imports, no import cycle, no file over 400 lines.

The layers (dependencies point one way; every import counts, module-level or inside a function,
``TYPE_CHECKING`` blocks included, since a newcomer reads them as dependencies too):

- the plant ``hil/engine`` imports no ``hil.io``, ``hil.can``, ``hil.rt``, ``hil.ecu``, ``hil.runner``;
- the reference ECU ``hil/ecu`` imports no ``hil.engine``, ``hil.io``, ``hil.runner``; it knows
  only ``hil.can``, its own modules, ``hil.errors``, ``hil.config``, ``hil.rt`` and the scalar
  tables of ``hil.lookup``;
- the CAN layer ``hil/can`` imports no ``hil.engine``, ``hil.io``, ``hil.ecu``, ``hil.runner``.

The cycle check is static, on the graph of the imports that run when a module is loaded
(module level and class bodies, not ``if TYPE_CHECKING:`` blocks; a function-level import runs
later, once every module is loaded, and is the sanctioned way to break a cycle).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hil"
MAX_LINES = 400

FORBIDDEN: dict[str, tuple[str, ...]] = {
    "hil.engine": ("hil.io", "hil.can", "hil.rt", "hil.ecu", "hil.runner"),
    "hil.ecu": ("hil.engine", "hil.io", "hil.runner"),
    "hil.can": ("hil.engine", "hil.io", "hil.ecu", "hil.runner"),
}

#: the only hil packages a layer may import at all
ALLOWED: dict[str, tuple[str, ...]] = {
    "hil.ecu": ("hil.can", "hil.ecu", "hil.errors", "hil.config", "hil.rt", "hil.lookup"),
}

#: files that may break a rule, and why (none: every layer keeps its rules)
KNOWN: dict[str, str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES.get(name, Path()).name == "__init__.py"


def _imports(name: str, path: Path, *, top_level_only: bool = False) -> Iterator[tuple[int, str]]:
    """``(line, module)`` of every ``hil`` import of the module ``name``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    nodes: list[ast.AST] = list(ast.walk(tree))
    if top_level_only:  # what runs at import: module level and class bodies, no functions
        nodes = []
        todo: list[ast.stmt] = list(tree.body)
        while todo:
            stmt = todo.pop()
            if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            if isinstance(stmt, ast.If) and _is_type_checking(stmt.test):
                todo.extend(stmt.orelse)
                continue
            if isinstance(stmt, ast.Import | ast.ImportFrom):
                nodes.append(stmt)
            for field in ("body", "orelse", "finalbody", "handlers"):
                todo.extend(getattr(stmt, field, []))
    for node in nodes:
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "hil":
                    yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = name.split(".")
                if not _is_package(name):
                    base = base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            if target.split(".")[0] != "hil":
                continue
            yield node.lineno, target
            for alias in node.names:  # ``from hil.io import codec`` imports hil.io.codec
                sub = f"{target}.{alias.name}"
                if sub in MODULES:
                    yield node.lineno, sub


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _violations() -> list[tuple[str, str]]:
    found = []
    for name, path in MODULES.items():
        for layer, banned in FORBIDDEN.items():
            if not _within(name, layer):
                continue
            for line, target in _imports(name, path):
                allowed = ALLOWED.get(layer)
                if any(_within(target, b) for b in banned) or (
                    allowed is not None and target != "hil"
                    and not any(_within(target, a) for a in allowed)
                ):
                    rel = str(path.relative_to(ROOT))
                    found.append((rel, f"{rel}:{line}: {layer} imports {target}"))
    return found


def test_layers_import_only_downwards() -> None:
    bad = [text for rel, text in _violations() if rel not in KNOWN]
    assert not bad, "layer rule broken:\n" + "\n".join(bad)


def test_known_exceptions_are_gone() -> None:
    left = sorted({rel for rel, _ in _violations() if rel in KNOWN})
    assert not left, f"still breaking a layer rule: {left} ({KNOWN})"


def test_the_layer_check_sees_function_level_and_relative_imports(tmp_path: Path) -> None:
    src = "import os\n\ndef f():\n    from hil.io import codec\n    from . import layout\n"
    path = tmp_path / "m.py"
    path.write_text(src, encoding="utf-8")
    got = [t for _, t in _imports("hil.engine.m", path)]
    assert "hil.io" in got and "hil.io.codec" in got and "hil.engine.layout" in got


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        deps = set()
        for _, target in _imports(name, path, top_level_only=True):
            # importing hil.a.b runs hil.a first; an import of a name inside a module is that module
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != name:
                deps.add(target)
        graph[name] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative enough here)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_at_module_level() -> None:
    graph = _graph()
    # a submodule always imports its parent package first: that is not a cycle of ours
    for name in graph:
        parent = name.rpartition(".")[0]
        graph[name].discard(parent)
    cycles = _cycles(graph)
    assert not cycles, f"import cycles at module level: {cycles}"


def test_the_cycle_check_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_file_over_400_lines() -> None:
    long = {str(p.relative_to(ROOT)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"files over {MAX_LINES} lines (split them): {long}"


#: the modules that hold a configuration section's schema beside the record it builds; each needs
#: only the generic field types (and its own package), so hil.config.schema can gather them all
#: without a cycle while every package may import hil.config
SCHEMA_MODULES = ("hil.engine.schema", "hil.io.actuator_schema", "hil.io.schema", "hil.io.policy",
                  "hil.ecu.schema", "hil.rt.schema", "hil.can.settings")


def test_schema_modules_need_only_the_field_types() -> None:
    bad = []
    for name in SCHEMA_MODULES:
        own = ".".join(name.split(".")[:2])
        for line, target in _imports(name, MODULES[name]):
            if target not in ("hil.config.fields", "hil.errors", "hil.resources") and \
                    not _within(target, own):
                bad.append(f"{MODULES[name].relative_to(ROOT)}:{line}: imports {target}")
    assert not bad, "a schema module may import only hil.config.fields, hil.errors, " \
        "hil.resources and its own package:\n" + "\n".join(bad)


def test_config_machinery_imports_no_layer_when_loaded() -> None:
    # hil.config.schema gathers every section; the loader reaches it only when called
    bad = []
    for name in ("hil.config", "hil.config.fields", "hil.config.loader"):
        for line, target in _imports(name, MODULES[name], top_level_only=True):
            if not (_within(target, "hil.config") and target != "hil.config.schema") and \
                    target not in ("hil.errors", "hil.resources"):
                bad.append(f"{MODULES[name].relative_to(ROOT)}:{line}: imports {target}")
    assert not bad, "\n".join(bad)


def test_the_plant_reads_the_config_only_through_its_schema_module() -> None:
    # the plant's records are built from a plain mapping; only its schema needs the field types
    users = sorted({name for name in MODULES if _within(name, "hil.engine")
                    for _, target in _imports(name, MODULES[name]) if _within(target, "hil.config")})
    assert users == ["hil.engine.schema"]
