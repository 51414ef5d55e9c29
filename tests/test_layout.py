"""The package's shape: no import cycle between its modules, no module over
400 lines, no function over 60, the compiled IK kernel excepted. Read from the source with ``ast``, nothing imported."""

import ast
from graphlib import CycleError, TopologicalSorter

from conftest import ROOT

PACKAGE = ROOT / "dualarm_cli"
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
# function -> why it may be longer
LONG_FUNCTIONS = {"dualarm_cli/robot/_ik_kernel.py:solve_batch":
                  "the numba kernel: one loop nest compiled as a whole, split it and the calls cost in the inner loop"}


def modules() -> dict[str, ast.Module]:
    """Dotted module name -> its parsed source, for every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = (path, ast.parse(path.read_text()))
    return out


def imported(name: str, is_package: bool, tree: ast.Module, known) -> set[str]:
    """The package's modules ``name`` imports anywhere in its source (TYPE_CHECKING and function bodies too)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                here = name.split(".") if is_package else name.split(".")[:-1]
                base = ".".join(here[:len(here) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            targets = [base] + [f"{base}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            continue
        found.update(t for t in targets if t in known and t != name)
    return found


def test_no_import_cycle():
    mods = modules()
    graph = {name: imported(name, path.name == "__init__.py", tree, mods) for name, (path, tree) in mods.items()}
    assert len(graph) > 50 and sum(map(len, graph.values())) > 100      # the reader sees the package
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as exc:
        raise AssertionError(f"import cycle: {' -> '.join(exc.args[1])}") from None


def test_a_cycle_is_found():
    """The check above on a made-up pair of modules that import each other."""
    a = ast.parse("from . import b\n")
    b = ast.parse("from .a import x\n")
    known = {"p", "p.a", "p.b"}
    graph = {"p.a": imported("p.a", False, a, known), "p.b": imported("p.b", False, b, known)}
    assert graph == {"p.a": {"p", "p.b"}, "p.b": {"p.a"}}
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError:
        return
    raise AssertionError("the cycle p.a <-> p.b was not found")


def test_modules_and_functions_are_small():
    too_long = []
    for name, (path, tree) in modules().items():
        where = path.relative_to(ROOT).as_posix()
        lines = len(path.read_text().splitlines())
        if lines > MAX_MODULE_LINES:
            too_long.append(f"{where}: {lines} lines")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES and f"{where}:{node.name}" not in LONG_FUNCTIONS:
                    too_long.append(f"{where}:{node.lineno} {node.name}: {length} lines")
    assert not too_long, "split these by concept (or say why not in LONG_FUNCTIONS): " + "; ".join(too_long)


def test_one_class_a_name():
    """A concept has one class: no two classes of the planner's side share a name (``check/``, the independent
    validator, keeps its own records by design and is counted on its own)."""
    seen: dict[tuple[bool, str], list[str]] = {}
    for name, (path, tree) in modules().items():
        validator = name.startswith("dualarm_cli.check")
        for node in tree.body:
            if isinstance(node, ast.ClassDef):
                seen.setdefault((validator, node.name), []).append(name)
    twice = {cls: where for (_, cls), where in seen.items() if len(where) > 1}
    assert not twice, f"classes of one name in several modules: {twice}"
