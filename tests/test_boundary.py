"""The library returns, the command line prints: outside ``motionref.cli`` no module prints, exits
or decides an exit code.

Walks the AST of every module outside ``motionref/cli/`` and flags: calls to the builtin
``print``, ``sys.exit``, ``.print(`` / ``.log(`` on objects named like consoles, writes to
``sys.stdout`` / ``sys.stderr``, ``typer`` (imported, or its ``Exit``), rich's ``Console``
(imported or created), and module-level ``EXIT_*`` constants or uses of them (the exit codes live
in `motionref.errors`; the command line maps results and errors to them).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import motionref

PACKAGE_ROOT = Path(motionref.__file__).parent

CONSOLE_NAME = re.compile(r"(console|^(out|err|plain|stdout|stderr)$)", re.IGNORECASE)
"""Names of objects taken for consoles: ``console``, ``self.err_console``, ``out``, ``err``..."""

EXIT_CODES_HOME = "motionref/errors.py"

ALLOWED: dict[str, str] = {}
"""Modules outside ``cli/`` that still break the rule, with why; every entry must still offend
(`test_the_allowlist_is_not_stale`), so that a fixed module leaves the list."""


def _name(node: ast.AST) -> str | None:
    """The last name of ``x``, ``a.b.x`` (None for other expressions)."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    return None


def _dotted(node: ast.AST) -> str:
    """``sys.stdout.write`` for that attribute chain ("" when it is not one)."""
    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return ""


def violations(source: str, *, exit_codes_allowed: bool = False) -> list[str]:
    """What in ``source`` breaks the rule, one ``line: what`` per finding."""
    tree = ast.parse(source)
    found: list[str] = []

    def flag(node: ast.AST, what: str) -> None:
        found.append(f"{node.lineno}: {what}")  # type: ignore[attr-defined]

    for node in tree.body:  # module-level EXIT_* constants
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        for target in targets:
            if isinstance(target, ast.Name) and target.id.startswith("EXIT_") and not exit_codes_allowed:
                flag(node, f"exit code constant {target.id}")
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "typer" or alias.name.startswith("typer."):
                    flag(node, f"import {alias.name}")
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            names = {alias.name for alias in node.names}
            if module == "typer" or module.startswith("typer."):
                flag(node, f"from {module} import ...")
            if module == "rich.console" and "Console" in names:
                flag(node, "from rich.console import Console")
            if module == "rich" and "print" in names:
                flag(node, "from rich import print")
            if not exit_codes_allowed and any(n.startswith("EXIT_") for n in names):
                flag(node, f"imports exit codes from {module}")
        elif isinstance(node, ast.Call):
            func = node.func
            dotted = _dotted(func)
            if isinstance(func, ast.Name) and func.id == "print":
                flag(node, "print(...)")
            elif dotted in ("sys.exit", "sys.stdout.write", "sys.stderr.write", "rich.print"):
                flag(node, f"{dotted}(...)")
            elif _name(func) == "Console":
                flag(node, "Console(...)")
            elif isinstance(func, ast.Attribute) and func.attr in ("print", "log"):
                receiver = _name(func.value)
                if receiver is not None and CONSOLE_NAME.search(receiver):
                    flag(node, f"{receiver}.{func.attr}(...)")
        elif isinstance(node, ast.Attribute) and _dotted(node) == "typer.Exit":
            flag(node, "typer.Exit")
        elif isinstance(node, ast.Name) and node.id.startswith("EXIT_") and not exit_codes_allowed \
                and isinstance(node.ctx, ast.Load):
            flag(node, f"uses exit code {node.id}")
    return sorted(set(found), key=lambda s: int(s.split(":")[0]))


def library_modules() -> list[Path]:
    """Every module of the package outside ``cli/``."""
    return sorted(p for p in PACKAGE_ROOT.rglob("*.py") if "cli" not in p.relative_to(PACKAGE_ROOT).parts)


def offenders() -> dict[str, list[str]]:
    """``motionref/x.py`` -> its violations, for every library module that has some."""
    found: dict[str, list[str]] = {}
    for path in library_modules():
        key = path.relative_to(PACKAGE_ROOT.parent).as_posix()
        problems = violations(path.read_text(encoding="utf-8"), exit_codes_allowed=key == EXIT_CODES_HOME)
        if problems:
            found[key] = problems
    return found


def _report(found: dict[str, list[str]]) -> str:
    return "\n".join(f"{module}:\n  " + "\n  ".join(problems) for module, problems in sorted(found.items()))


def test_no_library_module_prints_exits_or_picks_exit_codes():
    found = offenders()
    allowed = {m: p for m, p in found.items() if m in ALLOWED}
    print(f"allowlisted offenders (being fixed in parallel):\n{_report(allowed) or '  none'}")
    rest = {m: p for m, p in found.items() if m not in ALLOWED}
    assert not rest, "library modules that print, exit or pick exit codes:\n" + _report(rest)


def test_the_runtime_the_simulation_and_the_demo_are_clean():
    """The part of the package this rule was first applied to: never allowlisted."""
    found = offenders()
    ours = {m: p for m, p in found.items()
            if m.startswith(("motionref/runtime/", "motionref/sim/")) or m == "motionref/demo.py"}
    assert not ours, _report(ours)
    assert not [m for m in ALLOWED if m.startswith(("motionref/runtime/", "motionref/sim/", "motionref/demo"))]


def test_the_allowlist_is_not_stale():
    found = offenders()
    stale = [m for m in ALLOWED if m not in found]
    assert not stale, f"these modules are clean now: remove them from ALLOWED: {stale}"


def test_the_walk_sees_the_package():
    modules = library_modules()
    assert len(modules) > 50
    assert not [p for p in modules if "cli" in p.relative_to(PACKAGE_ROOT).parts]


def test_the_checker_flags_each_kind():
    source = '''
import sys
import typer
from rich.console import Console
from motionref.errors import EXIT_USAGE

EXIT_OK = 0
console = Console(stderr=True)


def f(out, self_):
    print("x")
    sys.exit(2)
    sys.stderr.write("x")
    out.print("x")
    self_.err_console.log("x")
    raise typer.Exit(1)


def g():
    return EXIT_USAGE
'''
    kinds = [v.split(": ", 1)[1] for v in violations(source)]
    for expected in ("import typer", "from rich.console import Console", "imports exit codes from motionref.errors",
                     "exit code constant EXIT_OK", "Console(...)", "print(...)", "sys.exit(...)",
                     "sys.stderr.write(...)", "out.print(...)", "err_console.log(...)", "typer.Exit",
                     "uses exit code EXIT_USAGE"):
        assert expected in kinds, (expected, kinds)
    clean = '''
import numpy as np
from rich.text import Text


def f(log, lines, reporter):
    log.append(np.log(2.0))
    lines.append(Text("x"))
    reporter.message("x")
    return 0
'''
    assert violations(clean) == []
    assert violations("EXIT_OK = 0\n", exit_codes_allowed=True) == []
