"""Hostile inputs and a failing disk at the command line: a clear one-line error, never a traceback."""

from __future__ import annotations

import builtins
import errno
import io
import json
import os
from pathlib import Path

import joblib
import numpy as np
import pytest
from typer.testing import CliRunner

from motionref.cli import app, main

runner = CliRunner()


def _entry(frames=4, bodies=1):
    return {
        "joint_pos": np.zeros((frames, 29), np.float32), "joint_vel": np.zeros((frames, 29), np.float32),
        "body_pos_w": np.zeros((frames, bodies, 3), np.float32),
        "body_quat_w": np.tile(np.array([1, 0, 0, 0], np.float32), (frames, bodies, 1)),
        "body_lin_vel_w": np.zeros((frames, bodies, 3), np.float32),
        "body_ang_vel_w": np.zeros((frames, bodies, 3), np.float32),
        "_body_indexes": np.arange(bodies), "time_step_total": np.int64(frames),
    }


@pytest.fixture(scope="module")
def motion_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("src") / "stand"
    assert runner.invoke(app, ["generate", "stand", str(folder), "--seconds", "1"]).exit_code == 0
    return folder


class _Refusing(io.RawIOBase):
    """A writable file whose every write fails with ``code`` (disk full, read-only)."""

    def __init__(self, inner, code):
        super().__init__()
        self.inner, self.code = inner, code

    def writable(self):
        return True

    def write(self, data):
        raise OSError(self.code, os.strerror(self.code), getattr(self.inner, "name", None))

    def close(self):
        self.inner.close()
        super().close()


def _failing_disk(monkeypatch, under: Path, code: int):
    """Writes to files under ``under`` fail with ``code``; everything else is untouched."""
    real_open, real_fdopen = builtins.open, os.fdopen
    under = str(under)

    def fake_open(file, mode="r", *args, **kwargs):
        handle = real_open(file, mode, *args, **kwargs)
        if isinstance(file, (str, os.PathLike)) and any(c in mode for c in "wax") and \
                str(Path(file).absolute()).startswith(under):
            return _Refusing(handle, code)
        return handle

    def fake_fdopen(fd, mode="r", *args, **kwargs):
        handle = real_fdopen(fd, mode, *args, **kwargs)
        path = os.readlink(f"/proc/self/fd/{fd}") if os.path.exists(f"/proc/self/fd/{fd}") else ""
        if any(c in mode for c in "wax") and path.startswith(under):
            return _Refusing(handle, code)
        return handle

    monkeypatch.setattr(builtins, "open", fake_open)
    monkeypatch.setattr(os, "fdopen", fake_fdopen)


def _main(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in argv])
    return info.value.code, capsys.readouterr().err


@pytest.mark.skipif(not os.path.exists("/proc/self/fd"), reason="needs /proc to name a descriptor's file")
@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS])
@pytest.mark.parametrize("command", ["convert", "generate", "export"])
def test_a_full_or_read_only_disk_is_one_line(tmp_path, monkeypatch, capsys, motion_folder, command, code):
    pkl = tmp_path / "in.pkl"
    joblib.dump({"a": _entry(), "b": _entry()}, pkl)
    out = tmp_path / "out"
    out.mkdir()
    argv = {"convert": ["convert", pkl, out / "c"], "generate": ["generate", "squat", out / "g"],
            "export": ["export", motion_folder, out / "x.pkl", "--to", "sonic-pkl"]}[command]
    _failing_disk(monkeypatch, out, code)
    exit_code, err = _main(argv, capsys)
    assert exit_code in (1, 2)
    assert "Traceback" not in err and os.strerror(code) in err, err
    assert str(out) in err  # the message names the path
    assert ".tmp-" not in err  # the one the user asked for, not the temporary that was removed
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1


@pytest.mark.skipif(not os.path.exists("/proc/self/fd"), reason="needs /proc to name a descriptor's file")
def test_a_full_disk_in_a_batch_names_the_motion_file(tmp_path, monkeypatch, capsys, motion_folder):
    out = tmp_path / "out"
    out.mkdir()
    _failing_disk(monkeypatch, out, errno.ENOSPC)
    exit_code, err = _main(["fk", motion_folder.parent, out / "f"], capsys)
    assert exit_code == 1, err  # the motion is skipped, the run ends
    assert f"{out / 'f' / motion_folder.name / 'joint_pos.csv'}: cannot write ({os.strerror(errno.ENOSPC)})" in err, err
    assert ".tmp-" not in err and "Traceback" not in err and "Errno" not in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_a_read_only_output_folder(tmp_path, capsys):
    pkl = tmp_path / "in.pkl"
    joblib.dump({"a": _entry()}, pkl)
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        exit_code, err = _main(["convert", pkl, out / "c"], capsys)
    finally:
        out.chmod(0o755)
    assert exit_code == 2 and "Traceback" not in err and "Permission denied" in err


def test_npz_body_arrays_disagreeing_on_frames(tmp_path, motion_folder):
    assert runner.invoke(app, ["export", str(motion_folder), str(tmp_path / "npz"), "--to", "beyondmimic-npz"]).exit_code == 0
    arrays = dict(np.load(tmp_path / "npz" / "stand.npz"))
    arrays["body_pos_w"] = arrays["body_pos_w"][:20]  # this one indexed past the end: IndexError
    np.savez(tmp_path / "short.npz", **arrays)
    result = runner.invoke(app, ["convert", str(tmp_path / "short.npz"), str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert "disagree on the frame count" in result.output and "body_pos_w 20" in result.output


def test_manifest_csv_as_a_folder(tmp_path, motion_folder):
    assert runner.invoke(app, ["export", str(motion_folder), str(tmp_path / "npz"), "--to", "beyondmimic-npz"]).exit_code == 0
    src = tmp_path / "npz"
    (src / "stand.npz").rename(src / "one.npz")
    (src / "two.npz").write_bytes((src / "one.npz").read_bytes())
    out = tmp_path / "out"
    (out / "manifest.csv").mkdir(parents=True)
    result = runner.invoke(app, ["convert", str(src), str(out)])
    assert result.exit_code == 2 and result.exception is None or isinstance(result.exception, SystemExit)
    assert "manifest.csv: is a folder" in result.output
    assert (out / "one").is_dir() and (out / "two").is_dir()  # the motions are done


@pytest.mark.parametrize("argv", [
    ["generate", "squat", "{out}", "--seconds", "1e9"],
    ["edit", "speed", "{src}", "{out}", "--factor", "1e-9"],
    ["edit", "pad", "{src}", "{out}", "--before", "1e9"],
    ["edit", "speed", "{src}", "{out}", "--factor", "1e-300"],
])  # fmt: skip
def test_huge_numbers_end_in_the_frame_limit(tmp_path, motion_folder, argv):
    args = [a.format(out=tmp_path / "out", src=motion_folder) for a in argv]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "over the limit of 360000 frames" in result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv", [
    ["generate", "squat", "{out}", "--seed", "-1"],
    ["edit", "concat", "{src}", "{src}", "{out}", "--blend", "1e9"],
    ["convert", "{src}", "{out}", "--jobs", "100000"],
])  # fmt: skip
def test_numeric_options_are_bounded(tmp_path, motion_folder, argv):
    result = runner.invoke(app, [a.format(out=tmp_path / "out", src=motion_folder) for a in argv])
    assert result.exit_code == 2, result.output
    assert "Invalid value" in result.output or "error:" in result.output


def test_the_output_of_converting_a_30_body_pickle_validates(tmp_path):
    # numpy wraps the 30-index print onto two lines; the strict pattern never returned on it
    pkl = tmp_path / "thirty.pkl"
    joblib.dump({"m": _entry(frames=5, bodies=30)}, pkl)
    assert runner.invoke(app, ["convert", str(pkl), str(tmp_path / "ds")]).exit_code == 0
    metadata = (tmp_path / "ds" / "m" / "metadata.txt").read_text()
    assert str(np.arange(30)) in metadata and "\n 24 25" in metadata
    result = runner.invoke(app, ["validate", str(tmp_path / "ds"), "--json"])
    assert result.exit_code == 1
    motion = json.loads(result.stdout)["motions"][0]
    assert motion["compatible"]  # the C++ reader loads it, with the indexes of the first line only
    assert motion["body_part_indexes"] == list(range(24))
    assert any(e["code"] == "bad_body_indexes" and "continues past this line" in e["message"]
               for e in motion["errors"])


def test_an_unclosed_40_number_index_line_validates(tmp_path, motion_folder):
    import shutil

    folder = tmp_path / "ds" / "m"
    shutil.copytree(motion_folder, folder)
    meta = folder / "metadata.txt"
    lines = meta.read_text().split("\n")
    at = lines.index("Body part indexes:")
    lines[at + 1] = "[" + " ".join(str(i) for i in range(40))
    meta.write_text("\n".join(lines))
    result = runner.invoke(app, ["validate", str(tmp_path / "ds"), "--json"])
    assert result.exit_code == 1
    errors = json.loads(result.stdout)["motions"][0]["errors"]
    assert any(e["code"] == "bad_body_indexes" for e in errors)


def test_a_newline_in_a_file_name_does_not_split_a_line(tmp_path, motion_folder):
    import shutil

    shutil.copytree(motion_folder, tmp_path / "ds" / "two\nlines")
    result = runner.invoke(app, ["validate", str(tmp_path / "ds")])
    assert "two\\nlines" in result.output
    assert not any(line.startswith("lines") or "│ lines" in line for line in result.output.splitlines())


# ---- bounded memory: every hostile input of issue 23 in one process, its peak RSS measured ----------
MEMORY_DRIVER = r'''
import contextlib, io, json, sys
from motionref.cli import main
results = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()  # what the user sees, both streams
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(err):
        try:
            main(argv)
            code = 0
        except SystemExit as exc:
            code = exc.code
    results.append((argv[0], code, err.getvalue()))
# this process's peak RSS since exec (VmHWM; rusage's maxrss starts from the forking parent's)
status = open("/proc/self/status").read()
peak_kb = int(status.split("VmHWM:")[1].split()[0])
print(json.dumps({"results": results, "peak_kb": peak_kb}))
'''

BVH_ONE_BONE = ("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation "
                "Zrotation\n\tEnd Site\n\t{\n\t\tOFFSET 0 -7 0\n\t}\n}\nMOTION\nFrames: 10\nFrame Time: {t}\n"
                + "0 90 0 0 0 0\n" * 10)


def _hostile_inputs(root: Path, motion_folder: Path) -> list[list[str]]:
    import pickle
    import shutil
    import zipfile

    from joblib.numpy_pickle import NumpyArrayWrapper
    from numpy.lib import format as npy_format

    cases = []
    for name, make in (("zero", lambda p: p.symlink_to("/dev/zero")), ("fifo", os.mkfifo),
                       ("wide", lambda p: p.write_bytes(b",".join([b"c"] * 10_000_000) + b"\n1\n"))):
        folder = root / name / "m"
        shutil.copytree(motion_folder, folder)
        (folder / "joint_pos.csv").unlink()
        make(folder / "joint_pos.csv")
        cases.append(["validate", str(folder)])
    header = io.BytesIO()  # a qpos npz whose qpos declares 2.38 GB (numpy would allocate it first)
    npy_format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (8_270_000, 36)})
    fps = io.BytesIO()
    np.save(fps, np.array([50.0]))
    with zipfile.ZipFile(root / "bomb.npz", "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("qpos.npy", header.getvalue() + bytes(1 << 20))
        archive.writestr("fps.npy", fps.getvalue())
    wrapper = NumpyArrayWrapper(np.ndarray, (10_270_000, 29), "C", np.dtype("<f8"))  # joblib allocates it first
    (root / "bomb.pkl").write_bytes(pickle.dumps({"m": {"joint_pos": wrapper}}, protocol=4) + bytes(1 << 20))
    cases += [["convert", str(root / "bomb.npz"), str(root / "out-npz")],
              ["convert", str(root / "bomb.pkl"), str(root / "out-pkl")]]
    for t in ("1000", "1e6"):
        (root / f"slow{t}.bvh").write_text(BVH_ONE_BONE.replace("{t}", t))
        cases.append(["retarget", str(root / f"slow{t}.bvh"), str(root / f"out-{t}")])
    return cases


@pytest.mark.skipif(not (hasattr(os, "mkfifo") and Path("/dev/zero").exists() and Path("/proc/self/status").exists()),
                    reason="needs FIFOs, /dev/zero and /proc")
def test_hostile_inputs_end_in_clear_errors_within_500_mb(tmp_path, motion_folder):
    import subprocess
    import sys

    cases = _hostile_inputs(tmp_path, motion_folder)
    child = subprocess.run([sys.executable, "-c", MEMORY_DRIVER, json.dumps(cases)], capture_output=True, text=True)
    assert child.returncode == 0, child.stderr
    report = json.loads(child.stdout)
    results = report["results"]
    assert len(results) == len(cases)
    for (_, code, message), argv in zip(results, cases, strict=True):
        assert code in (1, 2), (argv, message)
        assert "Traceback" not in message and message.strip(), (argv, message)
    assert not any((tmp_path / f"out-{k}").exists() for k in ("npz", "pkl", "1000", "1e6"))
    peak_mb = report["peak_kb"] / 1024
    assert peak_mb < 500, f"peak RSS {peak_mb:.0f} MB"
