"""Issue 23: a dying worker costs nothing (its motion and its chunk are retried, the result equals a
clean run); workers die with their parent; one writer per output folder; --force never replaces a
folder that is not a motion folder; outputs honour the umask; --resume ends byte-identical.

The faults are deterministic: the command runs in a fresh process (so ``--jobs 2`` forks its
workers with the patched writer below) whose writer, for one motion, leaves a half-written
temporary and SIGKILLs its own worker, or blocks until a file appears; the tests wait for files
and processes, never for time."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from motionref import edit
from motionref.datasets import LOCK_FILE, OutputLocked, output_lock
from motionref.demo import demo_dataset
from motionref.io import load_motion, save_motion

DRIVER = r'''
import os, signal, sys, time
from pathlib import Path
import motionref.conversion as conversion
import motionref.io.folder as folder

mark, victim, mode = Path(os.environ["FAULT_MARK"]), os.environ["FAULT_VICTIM"], os.environ["FAULT_MODE"]
real = folder.write_files_atomically


def faulty(target, files, **kw):
    target = Path(target)
    if target.name == victim and not mark.exists():
        mark.write_text(str(os.getpid()))
        if mode == "die":  # half a motion in a temporary, then the worker is killed
            partial = target.parent / f".{victim}.tmp-dead"
            partial.mkdir()
            (partial / "joint_pos.csv").write_bytes(b"half")
            os.kill(os.getpid(), signal.SIGKILL)
        release = Path(str(mark) + ".release")
        while not release.exists():  # block until the test releases (or this worker is killed)
            time.sleep(0.01)
    return real(target, files, **kw)


folder.write_files_atomically = faulty
conversion.write_files_atomically = faulty
from motionref.cli import app
app(prog_name="motionref")
'''

MOTIONS = [f"m{i:02d}" for i in range(12)]


@pytest.fixture(scope="module")
def many(tmp_path_factory) -> Path:
    """12 short motions (20 frames): with --jobs 2 the chunks hold 2 motions each."""
    root = tmp_path_factory.mktemp("faults")
    dataset = root / "many"
    for i, name in enumerate(MOTIONS):
        motion = edit.trim(load_motion(demo_dataset() / ("demo_squat", "demo_wave")[i % 2]), i, i + 19)
        motion.name = name
        save_motion(motion, dataset / name)
    return dataset


@pytest.fixture(scope="module")
def qpos_inputs(many, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("qpos") / "inputs"
    assert run(["export", many, out, "--to", "qpos"]).returncode == 0
    return out


def run(args, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "motionref", *map(str, args)], capture_output=True, text=True,
                          env=env, **kw)


def fault_env(tmp_path: Path, victim: str, mode: str) -> dict[str, str]:
    return {**os.environ, "FAULT_MARK": str(tmp_path / "mark"), "FAULT_VICTIM": victim, "FAULT_MODE": mode}


def tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


COMMANDS = {
    "fk": lambda src, out: ["fk", src, out],
    "edit": lambda src, out: ["edit", "mirror", src, out, "--dataset"],
    "convert": lambda src, out: ["convert", src, out],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_killed_worker_loses_nothing(many, qpos_inputs, tmp_path, command):
    source = qpos_inputs if command == "convert" else many
    clean = tmp_path / "clean"
    assert run(COMMANDS[command](source, clean)).returncode == 0
    out = tmp_path / "out"
    # the 4th chunk is (m06, m07): m06 is written, then its worker dies mid-write of m07 (after its claim)
    result = subprocess.run([sys.executable, "-c", DRIVER, *map(str, COMMANDS[command](source, out)), "--jobs", "2"],
                            capture_output=True, text=True, env=fault_env(tmp_path, "m07", "die"))
    assert (tmp_path / "mark").exists()  # the worker did die
    assert result.returncode == 0, result.stdout + result.stderr
    assert tree(out) == tree(clean)  # every motion, the manifest and summary as a clean run; no temporary
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == MOTIONS


def _children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid:
                found.add(int(entry.name))
    return found


def _gone(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("command", ["fk", "convert"])
def test_workers_die_with_their_parent(many, qpos_inputs, tmp_path, command):
    source = qpos_inputs if command == "convert" else many
    out = tmp_path / "out"
    parent = subprocess.Popen([sys.executable, "-c", DRIVER, *map(str, COMMANDS[command](source, out)), "--jobs", "2"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env=fault_env(tmp_path, "m06", "block"))
    mark = tmp_path / "mark"
    while not mark.exists() or not mark.read_text():  # a worker is inside m06 now
        assert parent.poll() is None
    workers = _children(parent.pid)
    assert int(mark.read_text()) in workers
    parent.kill()
    parent.wait()
    while not all(_gone(w) for w in workers):  # the kernel kills them with their parent
        pass
    (tmp_path / "mark.release").touch()  # a worker still alive would write m06 now
    assert not (out / "m06").exists()


# ---- one writer per output -------------------------------------------------------------------------
def test_a_second_run_on_the_same_output_is_refused(many, tmp_path):
    out = tmp_path / "out"
    with output_lock(out):
        assert (out / LOCK_FILE).read_text().strip() == str(os.getpid())
        with pytest.raises(OutputLocked, match=f"PID {os.getpid()}"):
            with output_lock(out):
                pass
        result = run(["fk", many, out])
        assert result.returncode == 2
        assert f"PID {os.getpid()}" in result.stderr
    assert not out.exists()  # left empty: removed


def test_a_lock_whose_holder_is_dead_is_taken_over(many, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / LOCK_FILE).write_text(f"{dead.pid}\n")
    assert run(["fk", many, out]).returncode == 0
    assert not (out / LOCK_FILE).exists()
    assert len([p for p in out.iterdir() if p.is_dir()]) == len(MOTIONS)


# ---- nothing lost ---------------------------------------------------------------------------------
def test_force_never_replaces_a_folder_that_is_not_a_motion(tmp_path):
    victim = tmp_path / "victim"
    assert run(["generate", "squat", victim / "a", "--seconds", "3"]).returncode == 0
    (victim / "notes.txt").write_text("mine")
    before = tree(victim)
    result = run(["generate", "squat", victim, "--force", "--seconds", "3"])
    assert result.returncode == 2 and "not a motion folder" in result.stderr
    assert tree(victim) == before
    # a motion folder itself is replaced
    assert run(["generate", "squat", victim / "a", "--force", "--seconds", "4"]).returncode == 0


def test_outputs_honour_the_umask(many, tmp_path):
    out = tmp_path / "out"
    result = subprocess.run(["sh", "-c", f'umask 022 && exec "{sys.executable}" -m motionref fk "{many}" "{out}"'],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert oct(out.stat().st_mode & 0o777) == oct(0o755)
    assert oct((out / "m00").stat().st_mode & 0o777) == oct(0o755)
    assert oct((out / "m00" / "joint_pos.csv").stat().st_mode & 0o777) == oct(0o644)
    assert oct((out / "motion_summary.txt").stat().st_mode & 0o777) == oct(0o644)


def test_a_convert_where_every_input_fails_leaves_nothing(tmp_path):
    inputs = tmp_path / "in"
    inputs.mkdir()
    for name in ("a.npz", "b.npz"):
        (inputs / name).write_bytes(b"not an npz")
    out = tmp_path / "out"
    result = run(["convert", inputs, out])
    assert result.returncode in (1, 2), result.stderr
    assert not out.exists()


def _kill_after(args: list[str], victim: str, tmp_path: Path) -> None:
    """Run ``args`` until its writer reaches ``victim``, then SIGKILL the whole run."""
    mark = tmp_path / "mark"
    mark.unlink(missing_ok=True)
    parent = subprocess.Popen([sys.executable, "-c", DRIVER, *args], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env=fault_env(tmp_path, victim, "block"))
    while not mark.exists() or not mark.read_text():
        assert parent.poll() is None
    parent.kill()
    parent.wait()


@pytest.mark.parametrize("command", ["convert", "edit"])
def test_resume_after_kills_is_byte_identical(many, qpos_inputs, tmp_path, command):
    source = qpos_inputs if command == "convert" else many
    clean = tmp_path / "clean"
    assert run(COMMANDS[command](source, clean)).returncode == 0
    out = tmp_path / "out"
    args = [str(a) for a in COMMANDS[command](source, out)]
    # five kills at random motions (seeded), each while that motion is being written; in order,
    # since a resumed run skips what is complete
    victims = sorted(random.Random(f"kills-{command}").sample(MOTIONS[1:], 5))
    _kill_after(args, victims[0], tmp_path)
    for victim in victims[1:]:
        _kill_after([*args, "--resume"], victim, tmp_path)
    assert (out / "m00").is_dir() and not (out / victims[-1]).exists()
    result = run([*args, "--resume"])
    assert result.returncode == 0, result.stderr
    assert tree(out) == tree(clean)  # manifest included, no temporaries, no lock


def test_an_interrupted_render_leaves_nothing_at_out(many, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from motionref.viz.render import RenderOptions, render_motions

    motion = load_motion(many / "m00")
    out = tmp_path / "x.mp4"

    def interrupt(_: int) -> None:
        raise KeyboardInterrupt

    try:
        render_motions([motion], out, RenderOptions(width=32, height=32), progress=interrupt)
    except KeyboardInterrupt:
        pass
    except Exception as exc:  # no OpenGL here
        pytest.skip(f"cannot render: {exc}")
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []
