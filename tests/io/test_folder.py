"""Every output is written as a temporary in its own folder and renamed once complete (issue 23):
the atomic writers of `motionref.io.folder`, and a scan of the package for any other way of
writing a file."""

from __future__ import annotations

import ast
import errno
import os
from pathlib import Path

import numpy as np
import pytest

import motionref
from motionref.errors import MotionIOError
from motionref.io.folder import (
    atomic_path,
    naming_the_output,
    save_npz_atomically,
    write_file_atomically,
)

SRC = Path(motionref.__file__).parent

# the atomic writers themselves, and the run's own claim markers (inside a run-private folder)
WRITERS = {"io/folder.py", "datasets.py"}


def _write_mode(call: ast.Call) -> bool:
    mode = call.args[1] if len(call.args) > 1 else next((k.value for k in call.keywords if k.arg == "mode"), None)
    return isinstance(mode, ast.Constant) and isinstance(mode.value, str) and any(c in mode.value for c in "wax")


def _temporaries(node: ast.With) -> set[str]:
    """Names bound by ``with atomic_path(...) as NAME`` or ``with atomic_folder(...) as NAME``."""
    return {item.optional_vars.id for item in node.items
            if isinstance(item.context_expr, ast.Call)
            and getattr(item.context_expr.func, "id", "") in ("atomic_path", "atomic_folder")
            and isinstance(item.optional_vars, ast.Name)}


def _raw_writes(tree: ast.AST) -> list[int]:
    """Lines that write a file other than through a temporary of ``atomic_path``."""
    found: list[int] = []

    def visit(node: ast.AST, temporaries: frozenset[str]) -> None:
        if isinstance(node, ast.With):
            temporaries = temporaries | _temporaries(node)
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            target = node.args[0] if node.args else None
            into_temporary = isinstance(target, ast.Name) and target.id in temporaries
            receiver = func.value if isinstance(func, ast.Attribute) else None
            in_temporary = receiver is not None and any(
                isinstance(n, ast.Name) and n.id in temporaries for n in ast.walk(receiver))
            if name in ("write_text", "write_bytes") and not in_temporary:
                found.append(node.lineno)
            elif name in ("open", "fdopen") and _write_mode(node) and not into_temporary:
                found.append(node.lineno)
            elif name in ("savez", "savez_compressed", "save") and isinstance(func, ast.Attribute) \
                    and getattr(func.value, "id", "") == "np" and not (isinstance(target, ast.Name) and target.id == "fh"):
                found.append(node.lineno)
        for child in ast.iter_child_nodes(node):
            visit(child, temporaries)

    visit(tree, frozenset())
    return found


def test_every_writer_writes_a_temporary_and_renames():
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel in WRITERS:
            continue
        offenders += [f"{rel}:{line}" for line in _raw_writes(ast.parse(path.read_text(encoding="utf-8")))]
    assert offenders == [], "write through motionref.io.folder (atomic_path, write_file_atomically, ...)"


def test_the_scan_finds_a_raw_write():
    code = "from pathlib import Path\nPath('x').write_text('a')\nopen('y', 'w')\nnp.savez('z', a=1)\n" \
           "with atomic_path(p) as tmp, open(tmp, 'w') as fh:\n    pass\n" \
           "with atomic_folder(p) as staging:\n    (staging / 'a').write_bytes(b'')\n"
    assert _raw_writes(ast.parse(code)) == [2, 3, 4]


def test_npz_gets_its_suffix_and_honours_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        written = save_npz_atomically(tmp_path / "log", {"a": np.arange(3)})
    finally:
        os.umask(old)
    assert written == tmp_path / "log.npz" and [p.name for p in tmp_path.iterdir()] == ["log.npz"]
    assert oct(written.stat().st_mode & 0o777) == oct(0o644)
    assert np.load(written)["a"].tolist() == [0, 1, 2]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "report.html"
    write_file_atomically(target, b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("interrupted")
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["report.html"]


def test_a_write_error_names_the_output_not_the_temporary(tmp_path):
    tmp, final = tmp_path / ".out.tmp-1", tmp_path / "out"
    with pytest.raises(MotionIOError) as info, naming_the_output(tmp, final):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp / "joint_pos.csv"))
    assert str(info.value) == f"{final / 'joint_pos.csv'}: cannot write ({os.strerror(errno.ENOSPC)})"
