"""The package's layers: imports run one way, and only the command line talks to a terminal.

Read from the source (the AST of every module), not by importing it: an import inside a function
counts as much as one at the top, since it runs sooner or later.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fixturekit"

#: the command line's own modules (the only ones that may parse arguments, draw bars or print)
CLI_ROOMS = ("fixturekit.cli", "fixturekit.__main__")

#: imports that belong to the command line alone
CLI_ONLY = ("argparse", "tqdm", "fixturekit.cli")


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports, anywhere in its body (absolute dotted names)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # ``from . import status`` imports the module status
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in MODULES else target)
    return found


def _in(name: str, rooms: tuple[str, ...]) -> bool:
    return any(name == r or name.startswith(r + ".") for r in rooms)


GRAPH = {name: {m for m in _imports(name, path) if m in MODULES and m != name} for name, path in MODULES.items()}


def _cycle() -> list[str] | None:
    """One import cycle among fixturekit's modules, or None."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(GRAPH[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(GRAPH):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_module_list_is_complete():
    assert {"fixturekit", "fixturekit.cli", "fixturekit.study", "fixturekit.report"} <= set(MODULES)


def test_no_import_cycle_among_fixturekit_modules():
    cycle = _cycle()
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("name", sorted(n for n in MODULES if not _in(n, CLI_ROOMS)))
def test_only_the_command_line_imports_argparse_tqdm_or_the_cli(name):
    bad = sorted(m for m in _imports(name, MODULES[name]) if _in(m, CLI_ONLY))
    assert not bad, f"{name} imports {', '.join(bad)}: that belongs in fixturekit/cli/"


def _flatten_try(body):
    """The statements of a loop body, looking into ``try`` blocks (not their handlers)."""
    out = []
    for stmt in body:
        out.extend(_flatten_try(stmt.body) if isinstance(stmt, ast.Try) else [stmt])
    return out


@pytest.mark.parametrize("name", sorted(n for n in MODULES if not _in(n, CLI_ROOMS)))
def test_only_the_command_line_prints(name):
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    bad = []
    # a native library's output is captured by redirecting the file descriptors; Python's own
    # buffers must be flushed first (``for stream in (sys.stdout, sys.stderr): stream.flush()``)
    flushes = {node.iter.lineno for node in ast.walk(tree)
               if isinstance(node, ast.For) and isinstance(node.iter, ast.Tuple)
               and all(isinstance(b, ast.Expr) and isinstance(b.value, ast.Call)
                       and isinstance(b.value.func, ast.Attribute) and b.value.func.attr == "flush"
                       for b in _flatten_try(node.body))}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
            bad.append(f"print() on line {node.lineno}")
        if (isinstance(node, ast.Attribute) and node.attr in ("stdout", "stderr")
                and isinstance(node.value, ast.Name) and node.value.id == "sys"
                and node.lineno not in flushes):
            bad.append(f"sys.{node.attr} on line {node.lineno}")
    assert not bad, f"{name} writes to the terminal ({'; '.join(bad)}); the library logs, the CLI prints"


def test_runs_and_report_do_not_reach_up_into_the_command_line():
    """The library's packages point one way: cli -> runs -> study -> stages; report below runs."""
    for name, deps in GRAPH.items():
        if _in(name, ("fixturekit.report",)):
            assert not {d for d in deps if _in(d, ("fixturekit.runs", "fixturekit.cli", "fixturekit.study"))}, name
        if _in(name, ("fixturekit.runs",)):
            assert not {d for d in deps if _in(d, ("fixturekit.cli",))}, name


def test_the_old_module_paths_still_work_with_a_deprecation_warning():
    import importlib
    import sys

    from fixturekit.runs import batch as runs_batch
    from fixturekit.runs import sweep as runs_sweep

    for old, new in (("fixturekit.batch", runs_batch), ("fixturekit.sweep", runs_sweep)):
        sys.modules.pop(old, None)
        with pytest.warns(DeprecationWarning, match=old.replace(".", r"\.")):
            module = importlib.import_module(old)
        for name in new.__all__:
            assert getattr(module, name) is getattr(new, name)
    import fixturekit

    assert fixturekit.run_batch is runs_batch.run_batch and fixturekit.run_sweep is runs_sweep.run_sweep


#: the native libraries and the adapter modules that alone may import them (clamping.py is the
#: second cvxpy adapter: the clamp-force LP; closure.py is the force-closure LP)
ADAPTERS = {"cvxpy": ("fixturekit.closure", "fixturekit.clamping"), "fcl": ("fixturekit.collision",),
            "manifold3d": ("fixturekit.solids",)}


@pytest.mark.parametrize("library", sorted(ADAPTERS))
def test_one_adapter_module_per_native_library(library):
    users = sorted(n for n, p in MODULES.items() if any(m == library or m.startswith(library + ".")
                                                        for m in _imports(n, p)))
    assert set(users) <= set(ADAPTERS[library]), f"{library} is imported by {', '.join(users)}"
