"""The package layout: no import cycle inside motionref, the cli and sim packages as documented."""

from __future__ import annotations

import ast
from pathlib import Path

import motionref

PACKAGE_ROOT = Path(motionref.__file__).parent


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """Every motionref module ``path`` imports, at any depth (lazy imports inside functions too)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            # ``from pkg import submodule`` depends on the submodule; ``from pkg import name`` on pkg
            submodules = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in modules]
            targets = submodules if len(submodules) == len(node.names) else [base, *submodules]
        for target in targets:
            if target in modules and target != name:
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    files = sorted(PACKAGE_ROOT.rglob("*.py"))
    modules = {module_name(f) for f in files}
    return {module_name(f): imports_of(f, modules) for f in files}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules, or None (iterative DFS with colours)."""
    colour: dict[str, int] = {}
    for start in graph:
        if colour.get(start):
            continue
        stack: list[tuple[str, list[str]]] = [(start, sorted(graph[start]))]
        path = [start]
        colour[start] = 1
        while stack:
            node, pending = stack[-1]
            if not pending:
                colour[node] = 2
                stack.pop()
                path.pop()
                continue
            nxt = pending.pop()
            if colour.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if not colour.get(nxt):
                colour[nxt] = 1
                path.append(nxt)
                stack.append((nxt, sorted(graph.get(nxt, ()))))
    return None


def test_no_import_cycle_inside_motionref():
    graph = import_graph()
    assert len(graph) > 50  # the walk saw the package
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_cycle_finder_finds_a_planted_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a"}}) is None


def test_console_imports_no_command_module():
    graph = import_graph()
    assert not {m for m in graph["motionref.cli.console"] if m.startswith("motionref.cli.")} - {"motionref.cli"}
    commands = [m for m in graph if m.startswith("motionref.cli.") and m not in ("motionref.cli.console",)]
    assert commands
    for module in ("motionref.cli.format", "motionref.cli.create", "motionref.cli.verify", "motionref.cli.playback"):
        assert "motionref.cli.console" in graph[module]


def test_runtime_does_not_import_sim_and_sim_is_a_package():
    graph = import_graph()
    for module, imported in graph.items():
        if module.startswith("motionref.runtime"):
            assert not {m for m in imported if m.startswith("motionref.sim")}, module
    for part in ("simulator", "simulate", "sampler", "contacts", "report", "trace", "viewer", "play"):
        assert f"motionref.sim.{part}" in graph
    assert not [f for f in (PACKAGE_ROOT / "runtime").glob("sim*.py")]
    assert not list(PACKAGE_ROOT.glob("cli_*.py")) and not (PACKAGE_ROOT / "cli.py").exists()
    assert not (PACKAGE_ROOT / "fuzz.py").exists()


def test_every_batch_command_module_uses_the_one_executor():
    """No batch loop written twice: only the executor creates process pools or Ray tasks."""
    offenders = []
    for path in PACKAGE_ROOT.rglob("*.py"):
        if path.name == "executor.py":
            continue
        source = path.read_text(encoding="utf-8")
        if any(word in source for word in ("ProcessPoolExecutor", "ray.remote", "joblib.Parallel", "from joblib import Parallel", "multiprocessing.Pool")):
            offenders.append(module_name(path))
    assert offenders == []


def _parameter_count(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    args = node.args
    names = [a.arg for a in (*args.posonlyargs, *args.args)]
    count = len(names) + len(args.kwonlyargs) + bool(args.vararg) + bool(args.kwarg)
    return count - (1 if names and names[0] in ("self", "cls") else 0)


def _typer_commands() -> set[str]:
    """``module.function`` of every command the app registers (their parameters are its flags)."""
    from motionref.cli import app

    def walk(typer_app):  # noqa: ANN001, ANN202
        for command in typer_app.registered_commands:
            yield command.callback
        for group in typer_app.registered_groups:
            yield from walk(group.typer_instance)

    return {f"{cb.__module__}.{cb.__name__}" for cb in walk(app)}


def test_no_function_takes_more_than_eight_parameters():
    """Beyond eight, settings travel in an options dataclass; only the typer commands, whose
    parameters are their flags, take more (and each builds the options objects once)."""
    commands = _typer_commands()
    offenders = []
    for path in PACKAGE_ROOT.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _parameter_count(node) > 8:
                qualified = f"{module_name(path)}.{node.name}"
                if qualified not in commands:
                    offenders.append(f"{qualified} ({_parameter_count(node)})")
    assert offenders == []
    assert len(commands) >= 20  # the walk found the commands (a broken walk would exempt nothing)


def test_batch_jobs_run_through_datasets():
    """One way to run a per-motion job: only `motionref.datasets` calls the executor."""
    callers = []
    for path in PACKAGE_ROOT.rglob("*.py"):
        if path.name in ("executor.py", "datasets.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) == "run_batch":
                callers.append(module_name(path))
    assert callers == []
