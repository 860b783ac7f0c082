"""The format list is the one place formats are named: a toy format added as one file plus one
line shows up in detection, --from, --to, `motionref formats` and help; no other module names a
format."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from motionref import formats
from motionref.errors import SourceError

SRC = Path(__file__).resolve().parents[2] / "src" / "motionref"

TOY_MODULE = '''
"""A toy format: ``TOY`` on the first line, then the frame count; a standing G1."""
from pathlib import Path

import numpy as np

from motionref.formats.base import Evidence, Format, ReadOptions
from motionref.formats.common import ImportResult, Origin, motion_from_root_joints
from motionref.robot import g1


class Toy(Format):
    name = "toy"
    extensions = (".toy",)
    description = "toy text file: TOY, then a frame count"
    write_extension = ".toy"

    def sniff(self, probe):
        return Evidence(self.name, "first line TOY") if probe.first_line() == "TOY" else None

    def read(self, path, options: ReadOptions) -> ImportResult:
        frames = int(Path(path).read_text().split()[1])
        root_pos = np.tile([0.0, 0.0, 0.79], (frames, 1))
        root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
        joints = np.zeros((frames, g1.NUM_JOINTS))
        motion = motion_from_root_joints(options.name or Path(path).stem, 50.0, root_pos, root_quat, joints,
                                         options.importer, Origin(Path(path).name))
        return ImportResult(self.name, motions=[motion])

    def write(self, motions, path):
        Path(path).write_text(f"TOY\\n{motions[0].frames}\\n")
        return Path(path)


FORMAT = Toy()
'''

RUNNER = '''
import sys
sys.path.insert(0, {toy_dir!r})
import toy_format
from motionref import formats
formats.FORMATS.append(toy_format.FORMAT)   # the one line
from motionref.cli import main
sys.argv = ["motionref", *sys.argv[1:]]
main()
'''


@pytest.fixture()
def toy(tmp_path):
    toy_dir = tmp_path / "toy_pkg"
    toy_dir.mkdir()
    (toy_dir / "toy_format.py").write_text(textwrap.dedent(TOY_MODULE))
    runner = tmp_path / "run_motionref.py"
    runner.write_text(RUNNER.format(toy_dir=str(toy_dir)))

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        env = {**os.environ, "COLUMNS": "200", "NO_COLOR": "1"}
        return subprocess.run([sys.executable, str(runner), *args], capture_output=True, text=True, cwd=tmp_path,
                              env=env, timeout=600)

    return run, tmp_path


def test_a_toy_format_is_one_file_and_one_line(toy):
    run, tmp = toy
    (tmp / "clip.toy").write_text("TOY\n25\n")

    listed = run("formats", "--json")
    assert listed.returncode == 0, listed.stderr
    rows = {r["name"]: r for r in json.loads(listed.stdout)["formats"]}
    assert rows["toy"]["extensions"] == [".toy"] and rows["toy"]["write"] is True

    detected = run("convert", "clip.toy", "out")
    assert detected.returncode == 0, detected.stderr
    assert "format: toy (detected: first line TOY)" in detected.stderr
    assert (tmp / "out" / "clip" / "joint_pos.csv").read_text().count("\n") == 26  # header + 25 frames

    named = run("convert", "clip.toy", "out2", "--from", "toy")
    assert named.returncode == 0, named.stderr
    assert "format: toy (--from)" in named.stderr

    exported = run("export", "out", "exported", "--to", "toy")
    assert exported.returncode == 0, exported.stderr
    assert (tmp / "exported" / "clip.toy").read_text() == "TOY\n25\n"

    for command in ("convert", "export"):
        shown = run(command, "--help")
        assert shown.returncode == 0 and "toy" in shown.stdout, shown.stdout


def test_detection_follows_the_list_and_refuses_what_no_format_claims(tmp_path):
    csv = tmp_path / "x.csv"
    csv.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(SourceError, match="unknown CSV layout"):
        formats.detect(csv)
    header = ",".join(["Frame", "root_translateX", "root_translateY", "root_translateZ", "root_rotateX",
                       "root_rotateY", "root_rotateZ"] + [f"j{i}" for i in range(29)])
    csv.write_text(header + "\n" + ",".join(["0"] * 36) + "\n")
    assert formats.detect(csv).format == "bones-csv"  # 36 columns like qpos: the earlier entry wins
    assert formats.detect(csv, content=False).pending is None
    np.savez(tmp_path / "q.npz", qpos=np.zeros((3, 36)), fps=np.array(50.0))
    assert formats.detect(tmp_path / "q.npz").format == "qpos"
    (tmp_path / "n.csv").write_text("0," * 35 + "0\n")
    assert formats.detect(tmp_path / "n.csv", content=False).pending is not None


def test_every_listed_format_has_the_contract():
    seen = set()
    for fmt in formats.FORMATS:
        assert fmt.name not in seen
        seen.add(fmt.name)
        assert fmt.extensions and all(e.startswith(".") and e == e.lower() for e in fmt.extensions)
        assert fmt.description
        assert fmt.writes == (type(fmt).write_one is not None or type(fmt).write is not formats.Format.write)
    assert set(formats.writable()) <= seen


def _quoted_format_names(path: Path) -> list[tuple[int, str]]:
    names = set(formats.names())
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
            found.append((node.lineno, node.value))
    return found


def test_no_format_name_is_special_cased_outside_its_own_module():
    offenders = []
    for path in SRC.rglob("*.py"):
        relative = path.relative_to(SRC).as_posix()
        if relative.startswith("formats/"):
            continue
        offenders += [f"{relative}:{line} {name!r}" for line, name in _quoted_format_names(path)]
    assert not offenders, offenders
