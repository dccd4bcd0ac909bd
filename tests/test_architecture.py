"""The package's import graph, read from the source with ast (nothing is imported): no cycle
among wgpu_il's modules, no core module importing a tool, no `_private` name imported from
another module, no module longer than MAX_LINES (the renderer: RENDERER_MAX_LINES). Imports
inside functions count too: a lazy import still ties the two modules together."""

import ast
import functools
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "wgpu_il"
#: ../shared/design/STYLE.md: modules under ~700 lines
MAX_LINES = 700
#: renderer.py was cut from 743 to 636 lines by moving the light plan (frame/plan.py), the size
#: table (frame/sizes.py), read-back naming (frame/readback.py) and Frame (frame/result.py) out
#: of it; this keeps it from growing back (a new concern gets a module of its own, as those did)
RENDERER = PACKAGE / "renderer.py"
RENDERER_MAX_LINES = 650
#: the renderer and what it is built from; none of it may depend on a tool
CORE = ("wgpu_il.renderer", "wgpu_il.scene", "wgpu_il.settings", "wgpu_il.errors", "wgpu_il.core",
        "wgpu_il.gpu", "wgpu_il.frame", "wgpu_il.lights", "wgpu_il.passes", "wgpu_il.reference",
        "wgpu_il.output.files", "wgpu_il.output.views", "wgpu_il.output.writers")
#: the applications built on it
TOOLS = ("wgpu_il.cli", "wgpu_il.bench", "wgpu_il.viewer", "wgpu_il.output.animate", "wgpu_il.batch")
#: the modules at the package's top: its public API (the Python API's classes and their errors);
#: everything else lives in a folder by role (docs/ARCHITECTURE.md "Where the code lives")
TOP_LEVEL = {"__init__", "__main__", "renderer", "scene", "settings", "errors"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def in_group(name: str, group) -> bool:
    return any(name == g or name.startswith(g + ".") for g in group)


@functools.cache
def _import_nodes(path: Path) -> tuple[ast.Import | ast.ImportFrom, ...]:
    """Every import statement of the module, at any depth: five tests read every module's
    imports, and walking each module's whole tree again for each was nearly all of this file's
    time (~0.7 s a test); the source does not change during a run."""
    return tuple(node for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                 if isinstance(node, (ast.Import, ast.ImportFrom)))


def imports(name: str, path: Path, known) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) for every import of a wgpu_il module."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    out = []
    for node in _import_nodes(path):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names if a.name.split(".")[0] == "wgpu_il"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[:len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "wgpu_il":
                continue
            for a in node.names:
                target = f"{base}.{a.name}"
                if target in known:  # `from . import settings`: the submodule itself
                    out.append((target, None, node.lineno))
                else:
                    out.append((base, a.name, node.lineno))
    return out


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: {m for m, _, _ in imports(name, path, known) if m in known and m != name}
            for name, path in known.items()}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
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
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_the_graph_sees_the_imports():
    """The checks below can fail: the parser finds known edges, and the cycle finder finds a
    planted cycle."""
    edges = graph()
    assert "wgpu_il.settings" in edges["wgpu_il.cli.options"]
    assert "wgpu_il.scenes.builtins" in edges["wgpu_il.scenes.load"]
    assert "wgpu_il.renderer" in edges["wgpu_il.bench.measure"]  # a lazy import counts
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles():
    assert cycles(graph()) == []


def test_core_does_not_import_tools():
    bad = [f"{m} imports {t}" for m, targets in graph().items() if in_group(m, CORE)
           for t in targets if in_group(t, TOOLS)]
    assert bad == []


def test_no_private_names_imported_across_modules():
    known = modules()
    bad = [f"{path.relative_to(PACKAGE.parent)}:{line}: from {m} import {n}"
           for name, path in known.items() for m, n, line in imports(name, path, known)
           if n is not None and n.startswith("_") and not n.startswith("__") and m != name]
    assert bad == []


def test_modules_are_short():
    def cap(path):
        return RENDERER_MAX_LINES if path == RENDERER else MAX_LINES

    long = {str(p.relative_to(PACKAGE.parent)): (n, cap(p)) for p in modules().values()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > cap(p)}
    assert RENDERER in modules().values()
    assert long == {}, f"modules over their cap (lines, cap): {long}"


def test_subcommands_do_not_import_the_command_line_main():
    """Subcommand modules share cli/common.py and cli/options.py, never the module that builds
    the whole parser (cli/parser.py, re-exported by the package): that import made the cycle
    cli ↔ animate/viewer/compare/bench."""
    main_modules = {"wgpu_il.cli", "wgpu_il.cli.parser"}
    bad = [f"{m} imports {t}" for m, targets in graph().items()
           if m not in main_modules and m != "wgpu_il.__main__" for t in targets if t in main_modules]
    assert bad == []


def test_modules_live_in_folders_by_role():
    """A new module goes into the folder of its role, not beside the public API; and the
    architecture doc's folder table names every folder there is (and no folder that is gone)."""
    top = {p.stem for p in PACKAGE.glob("*.py")}
    assert top == TOP_LEVEL, f"top-level modules beyond the public API: {sorted(top - TOP_LEVEL)}"
    folders = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    doc = (PACKAGE.parent / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    table = doc.split("## Where the code lives", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"^\| `(\w+)/` \|", table, re.M))
    assert listed == folders
