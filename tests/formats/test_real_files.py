"""Real files from other projects (issue 15): read them right or refuse them, never misread.

Every file of ``../shared/fixtures/real/`` (but ``bvh/``) is converted with no flags and compared,
at the 50 Hz frames, with a reading of the raw file written here from its source's convention
(``../shared/fixtures/real/README.md``) — joint names from the sources' tables, quaternion orders,
the exponential map, the torch zip layout — without motionref's importers. Expected values at
t = k / 50 are linear interpolations of the source frames (quaternions: normalized lerp).

Variants no file shows are made from the real ones (other headings, a 60 fps CSV named
``_60hz``, a 32-body npz, a holosoma file with an object, 37 joints, path keys with brackets,
a flipped Kimodo clip, a clip that falls mid-way). The fixtures are read-only: variants are
written under ``tmp_path``.
"""

from __future__ import annotations

import csv
import io
import math
import pickle
import zipfile
from collections.abc import Callable
from pathlib import Path

import joblib
import numpy as np
import pytest
from typer.testing import CliRunner

import motionref
from motionref.cli import app
from motionref.io import load_dataset
from motionref.validate.physical import check_path
from tests.conftest import shared_path

runner = CliRunner()

# ---- the sources' joint names (CONVENTIONS.md tables; HumanoidVerse / GMT yaml and xml) -----------
MJ = ("left_hip_pitch left_hip_roll left_hip_yaw left_knee left_ankle_pitch left_ankle_roll "
      "right_hip_pitch right_hip_roll right_hip_yaw right_knee right_ankle_pitch right_ankle_roll "
      "waist_yaw waist_roll waist_pitch left_shoulder_pitch left_shoulder_roll left_shoulder_yaw left_elbow "
      "left_wrist_roll left_wrist_pitch left_wrist_yaw right_shoulder_pitch right_shoulder_roll "
      "right_shoulder_yaw right_elbow right_wrist_roll right_wrist_pitch right_wrist_yaw").split()
IL = ("left_hip_pitch right_hip_pitch waist_yaw left_hip_roll right_hip_roll waist_roll left_hip_yaw "
      "right_hip_yaw waist_pitch left_knee right_knee left_shoulder_pitch right_shoulder_pitch "
      "left_ankle_pitch right_ankle_pitch left_shoulder_roll right_shoulder_roll left_ankle_roll "
      "right_ankle_roll left_shoulder_yaw right_shoulder_yaw left_elbow right_elbow left_wrist_roll "
      "right_wrist_roll left_wrist_pitch right_wrist_pitch left_wrist_yaw right_wrist_yaw").split()
HV23 = MJ[:15] + ["left_shoulder_pitch", "left_shoulder_roll", "left_shoulder_yaw", "left_elbow",
                  "right_shoulder_pitch", "right_shoulder_roll", "right_shoulder_yaw", "right_elbow"]

JOINT_TOL = 1e-4
ROOT_TOL = 1e-3
QUAT_DOT = 0.9999
MEASURED: dict[str, tuple[float, float, float, int]] = {}
"""Per file: (max joint error rad, max root position error m, min |q . q_expected|, frames delta)."""


@pytest.fixture(scope="module", autouse=True)
def _report_measured():
    """Print the measured errors of every comparison (``pytest -s`` shows them)."""
    yield
    for label, (joints, root, dot, frames) in sorted(MEASURED.items()):
        print(f"{label}: joints {joints:.1e} rad, root {root * 1000:.4f} mm, "
              f"1 - |q.q| {1 - dot:.1e}, frames off by {frames}")


def to_il(values: np.ndarray, names: list[str]) -> np.ndarray:
    """(T, N) columns named ``names`` as (T, 29) IsaacLab-ordered angles, absent joints 0."""
    out = np.zeros((values.shape[0], 29))
    for column, name in enumerate(names):
        out[:, IL.index(name)] = values[:, column]
    return out


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def exp_map_to_wxyz(v: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.divide(v, angle, out=np.zeros_like(v), where=angle > 1e-12)
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def at_50hz(values: np.ndarray, fps: float) -> np.ndarray:
    """Linear interpolation of (T, ...) frames at ``fps`` at t = k / 50 up to the last frame."""
    frames = values.shape[0]
    count = int(math.floor((frames - 1) / fps * 50.0 + 1e-9)) + 1
    src = np.arange(frames) / fps
    t = np.arange(count) / 50.0
    flat = values.reshape(frames, -1)
    out = np.stack([np.interp(t, src, flat[:, c]) for c in range(flat.shape[1])], axis=1)
    return out.reshape((count,) + values.shape[1:])


def quat_at_50hz(q: np.ndarray, fps: float) -> np.ndarray:
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = q.copy()
    for i in range(1, len(q)):
        if np.dot(q[i], q[i - 1]) < 0:
            q[i] = -q[i]
    out = at_50hz(q, fps)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


Reading = tuple[float, np.ndarray, np.ndarray, np.ndarray]
"""(fps, root position (T, 3), root quaternion w x y z (T, 4), joints IsaacLab order (T, 29))."""


# ---- readings of each source by its convention ---------------------------------------------------
def read_headerless(path: Path, order: str, fps: float = 30.0) -> Reading:
    v = np.loadtxt(path, delimiter=",", ndmin=2)
    q = xyzw_to_wxyz(v[:, 3:7]) if order == "xyzw" else v[:, 3:7]
    return fps, v[:, :3], q, to_il(v[:, 7:], MJ)


def read_beyondmimic(path: Path) -> Reading:
    d = np.load(path)
    return float(np.ravel(d["fps"])[0]), d["body_pos_w"][:, 0].astype(float), d["body_quat_w"][:, 0].astype(float), \
        d["joint_pos"].astype(float)


def read_gmr23(path: Path) -> Reading:
    d = pickle.loads(path.read_bytes())
    return float(d["fps"]), d["root_pos"], xyzw_to_wxyz(d["root_rot"]), to_il(d["dof_pos"], HV23)


def read_phc23(path: Path, key: str | None = None) -> Reading:
    d = joblib.load(path)
    e = d[key] if key is not None else next(iter(d.values()))
    return float(e["fps"]), e["root_trans_offset"], xyzw_to_wxyz(e["root_rot"]), to_il(e["dof"], HV23)


def read_mimickit(path: Path) -> Reading:
    d = pickle.loads(path.read_bytes())
    f = np.asarray(d["frames"], dtype=float)
    return float(d["fps"]), f[:, :3], exp_map_to_wxyz(f[:, 3:6]), to_il(f[:, 6:], MJ)


def read_holosoma(path: Path) -> Reading:
    d = np.load(path)
    names = [str(n).removesuffix("_joint") for n in d["joint_names"]]
    q = d["joint_pos"]
    return float(np.ravel(d["fps"])[0]), q[:, :3], q[:, 3:7], to_il(q[:, 7:], names)


class _TorchArchive(pickle.Unpickler):
    """Just enough of the torch.save zip layout: storages by key, tensors by offset/size/stride."""

    DTYPES = {"FloatStorage": "<f4", "DoubleStorage": "<f8", "LongStorage": "<i8", "BoolStorage": "?"}

    def __init__(self, archive: zipfile.ZipFile, prefix: str) -> None:
        super().__init__(io.BytesIO(archive.read(prefix + "data.pkl")))
        self.archive, self.prefix = archive, prefix

    def find_class(self, module: str, name: str):  # noqa: ANN201
        if name == "_rebuild_tensor_v2":
            def rebuild(storage, offset, size, stride, *_):  # noqa: ANN001, ANN202
                return np.array([storage[offset + sum(i * s for i, s in zip(idx, stride, strict=True))]
                                 for idx in np.ndindex(*size)]).reshape(size)
            return rebuild
        if name in self.DTYPES:
            return self.DTYPES[name]
        if name == "OrderedDict":
            return dict
        raise pickle.UnpicklingError(f"{module}.{name}")

    def persistent_load(self, pid):  # noqa: ANN001, ANN201
        _, dtype, key, _, _ = pid
        return np.frombuffer(self.archive.read(f"{self.prefix}data/{key}"), dtype=dtype)


def read_protomotions(path: Path) -> Reading:
    with zipfile.ZipFile(path) as archive:
        prefix = next(n for n in archive.namelist() if n.endswith("data.pkl"))[: -len("data.pkl")]
        d = _TorchArchive(archive, prefix).load()
    rot = d["rigid_body_rot"][:, 0].astype(float)
    return float(d["fps"]), d["rigid_body_pos"][:, 0].astype(float), xyzw_to_wxyz(rot), \
        to_il(d["dof_pos"].astype(float), MJ)


READERS: dict[str, Callable[[Path], Reading]] = {
    "lafan-csv/walk1_subject1_shortened.csv": lambda p: read_headerless(p, "xyzw"),
    "kimodo-csv/output_wave.csv": lambda p: read_headerless(p, "wxyz"),
    "beyondmimic-npz/G1_gangnam_style_V01.bvh_60hz.npz": read_beyondmimic,
    "gmr-pkl-23dof/squat.pkl": read_gmr23,
    "phc-pkl-23dof/Side_kick.pkl": read_phc23,
    "phc-pkl-23dof/walk_level1.pkl": read_phc23,
    "mimickit-pkl/hkf_mimic.pkl": read_mimickit,
    "holosoma-npz/sub3_largebox_003_mj.npz": read_holosoma,
    "protomotions-motion/g1_crouch_to_run.motion": read_protomotions,
}


# ---- converting and comparing --------------------------------------------------------------------
def convert(src: Path, out: Path, *flags: str, code: int | None = 0) -> str:
    res = runner.invoke(app, ["convert", str(src), str(out), *flags])
    text = res.output
    assert "Traceback" not in text, text
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    if code is not None:
        assert res.exit_code == code, text
    return text


def compare(label: str, out: Path, reading: Reading, key: str | None = None) -> None:
    fps, root_pos, root_quat, joints = reading
    motions = load_dataset(out)
    motion = motions[0] if key is None else next(m for m in motions if m.name == key)
    want_j, want_p, want_q = at_50hz(joints, fps), at_50hz(root_pos, fps), quat_at_50hz(root_quat, fps)
    n = min(len(want_j), motion.frames)
    delta = abs(len(want_j) - motion.frames)
    joint_err = float(np.max(np.abs(motion.joint_pos[:n] - want_j[:n])))
    pos_err = float(np.max(np.linalg.norm(motion.body_pos[:n, 0] - want_p[:n], axis=-1)))
    got_q = motion.body_quat[:n, 0] / np.linalg.norm(motion.body_quat[:n, 0], axis=-1, keepdims=True)
    dot = float(np.min(np.abs(np.sum(got_q * want_q[:n], axis=-1))))
    MEASURED[label] = (joint_err, pos_err, dot, delta)
    assert delta <= 1, (label, len(want_j), motion.frames)
    assert joint_err <= JOINT_TOL, (label, joint_err)
    assert pos_err <= ROOT_TOL, (label, pos_err)
    assert dot >= QUAT_DOT, (label, dot)
    assert all(r.ok for r in motionref.validate(out)), [r.errors for r in motionref.validate(out)]


# ---- every real file, no flags ---------------------------------------------------------------------
@pytest.mark.parametrize("relative", sorted(READERS))
def test_real_file_converts_to_the_sources_reading(relative, tmp_path):
    src = shared_path("fixtures", "real", relative)
    text = convert(src, tmp_path / "out")
    compare(relative, tmp_path / "out", READERS[relative](src))
    assert "sonic-pkl (detected)" not in text


def test_decisions_are_printed_with_their_evidence(tmp_path):
    real = shared_path("fixtures", "real")
    text = " ".join(convert(real / "kimodo-csv/output_wave.csv", tmp_path / "k").split())
    assert "kimodo-csv" in text and "root quaternion w x y z: pelvis upright at frame 0" in text
    assert "read as x y z w" in text and "fps 30 (assumed" in text
    text = " ".join(convert(real / "lafan-csv/walk1_subject1_shortened.csv", tmp_path / "l").split())
    assert "lafan-csv" in text and "root quaternion x y z w: the supporting foot stays put" in text
    assert "read as w x y z" in text
    text = " ".join(convert(real / "phc-pkl-23dof/Side_kick.pkl", tmp_path / "p").split())
    assert "humanoidverse-23" in text and "pose_aa match 23/23" in text
    assert "-> 'side_double_kick_poses_inter0.5_S0-30_E119-30' (a path: its last component)" in text
    manifest = list(csv.DictReader((tmp_path / "p" / "manifest.csv").open()))
    assert manifest[0]["key"].startswith("/home/jrhan/projects/ASAP/SharedMotions/")
    assert manifest[0]["name"] == "side_double_kick_poses_inter0.5_S0-30_E119-30"
    text = " ".join(convert(real / "gmr-pkl-23dof/squat.pkl", tmp_path / "g").split())
    assert "humanoidverse-23" in text and "links in local_body_pos lie within" in text and "unitree-g1-23dof" in text
    text = " ".join(convert(real / "beyondmimic-npz/G1_gangnam_style_V01.bvh_60hz.npz", tmp_path / "b").split())
    assert "10.9 mm" in text and "model differs" in text and "1084 mm" in text
    assert "--input-fps" in text  # the name says 60 Hz, the file 50: a warning naming the option


# ---- variants made from the real files --------------------------------------------------------------
def _yaw(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _rot_z(p: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]], axis=1)


def _write_headerless(path: Path, pos: np.ndarray, quat_cols: np.ndarray, joints_mj: np.ndarray) -> Path:
    np.savetxt(path, np.concatenate([pos, quat_cols, joints_mj], axis=1), delimiter=",", fmt="%.10g")
    return path


@pytest.mark.parametrize("heading", [0.6, 2.2, -1.9])
def test_other_clips_headings_and_a_60hz_name(tmp_path, heading):
    real = shared_path("fixtures", "real")
    for name, order in (("lafan-csv/walk1_subject1_shortened.csv", "xyzw"), ("kimodo-csv/output_wave.csv", "wxyz")):
        v = np.loadtxt(real / name, delimiter=",")[10:]
        q = xyzw_to_wxyz(v[:, 3:7]) if order == "xyzw" else v[:, 3:7]
        q = _qmul(_yaw(heading), q)
        cols = np.concatenate([q[:, 1:], q[:, :1]], axis=1) if order == "xyzw" else q
        src = _write_headerless(tmp_path / f"{order}_clip.csv", _rot_z(v[:, :3], heading), cols, v[:, 7:])
        out = tmp_path / f"out_{order}"
        text = " ".join(convert(src, out).split())
        assert ("lafan-csv" if order == "xyzw" else "kimodo-csv") in text
        compare(f"{name} heading {heading}", out, read_headerless(src, order))
    # a 60 fps LAFAN-layout CSV (unitree_rl_lab) says so only in its name
    v = np.loadtxt(real / "lafan-csv/walk1_subject1_shortened.csv", delimiter=",")
    t60 = np.arange(int((len(v) - 1) / 30 * 60) + 1) / 60
    v60 = np.stack([np.interp(t60, np.arange(len(v)) / 30, v[:, c]) for c in range(v.shape[1])], axis=1)
    v60[:, 3:7] /= np.linalg.norm(v60[:, 3:7], axis=1, keepdims=True)
    src = tmp_path / "walk1_subject1_60hz.csv"
    np.savetxt(src, v60, delimiter=",", fmt="%.10g")
    text = " ".join(convert(src, tmp_path / "o60").split())
    assert "fps 60 (from the file name" in text
    compare("lafan 60hz", tmp_path / "o60", read_headerless(src, "xyzw", fps=60.0))


def test_32_body_npz_drops_the_hand_links(tmp_path):
    d = dict(np.load(shared_path("fixtures", "real", "beyondmimic-npz/G1_gangnam_style_V01.bvh_60hz.npz")))
    extra_pos = d["body_pos_w"][:, [28, 29]] + np.array([0.043, 0.0, 0.0], dtype=np.float32)
    for key, extra in (("body_pos_w", extra_pos), ("body_quat_w", d["body_quat_w"][:, [28, 29]]),
                       ("body_lin_vel_w", d["body_lin_vel_w"][:, [28, 29]]),
                       ("body_ang_vel_w", d["body_ang_vel_w"][:, [28, 29]])):
        d[key] = np.concatenate([d[key], extra], axis=1)
    src = tmp_path / "dance_32.npz"
    np.savez(src, **d)
    text = " ".join(convert(src, tmp_path / "out").split())
    assert "dropped the extra column(s) 30" in text and "31" in text
    compare("beyondmimic 32 bodies", tmp_path / "out", read_beyondmimic(src))


def test_holosoma_with_an_object(tmp_path):
    d = dict(np.load(shared_path("fixtures", "real", "holosoma-npz/sub3_largebox_003_mj.npz")))
    frames = d["joint_pos"].shape[0]
    box = d["body_pos_w"][:, 1] + np.array([0.4, 0.0, 0.2])
    for key, extra in (("body_pos_w", box[:, None]), ("body_quat_w", np.tile([1.0, 0, 0, 0], (frames, 1, 1))),
                       ("body_lin_vel_w", np.zeros((frames, 1, 3))), ("body_ang_vel_w", np.zeros((frames, 1, 3)))):
        d[key] = np.concatenate([d[key], extra], axis=1)
    d["body_names"] = np.array([*map(str, d["body_names"]), "largebox"])
    d["object_pos_w"], d["object_quat_w"] = box, np.tile([1.0, 0, 0, 0], (frames, 1))
    src = tmp_path / "sub3_largebox_004_mj.npz"
    np.savez(src, **d)
    text = " ".join(convert(src, tmp_path / "out").split())
    assert "object arrays dropped" in text and "largebox" in text
    compare("holosoma with object", tmp_path / "out", read_holosoma(src))


def test_mimickit_and_gmr_other_clips(tmp_path):
    real = shared_path("fixtures", "real")
    d = pickle.loads((real / "mimickit-pkl/hkf_mimic.pkl").read_bytes())
    f = np.asarray(d["frames"], dtype=float)[20:]
    q = _qmul(_yaw(1.3), exp_map_to_wxyz(f[:, 3:6]))
    q = np.where(q[:, :1] < 0, -q, q)
    angle = 2 * np.arctan2(np.linalg.norm(q[:, 1:], axis=1), q[:, 0])
    axis = q[:, 1:] / np.maximum(np.linalg.norm(q[:, 1:], axis=1, keepdims=True), 1e-12)
    f[:, 3:6] = axis * angle[:, None]
    f[:, :3] = _rot_z(f[:, :3], 1.3)
    src = tmp_path / "spin_mimic.pkl"
    src.write_bytes(pickle.dumps({"loop_mode": 0, "fps": 30, "frames": f.tolist()}))
    convert(src, tmp_path / "m")
    compare("mimickit other clip", tmp_path / "m", read_mimickit(src))
    g = pickle.loads((real / "gmr-pkl-23dof/squat.pkl").read_bytes())
    g = {**g, "fps": 29.89, "dof_pos": g["dof_pos"][::2], "root_pos": g["root_pos"][::2],
         "root_rot": g["root_rot"][::2], "local_body_pos": g["local_body_pos"][::2]}
    src = tmp_path / "squat_half.pkl"
    src.write_bytes(pickle.dumps(g))
    convert(src, tmp_path / "g")
    compare("gmr other clip", tmp_path / "g", read_gmr23(src))
    # without its link positions the limits and self-collision of each reading decide
    bare = {k: v for k, v in g.items() if k not in ("local_body_pos", "link_body_list")}
    src = tmp_path / "squat_bare.pkl"
    src.write_bytes(pickle.dumps(bare))
    text = " ".join(convert(src, tmp_path / "gb").split())
    assert "joint layout humanoidverse-23" in text and "self-collision" in text
    compare("gmr without link positions", tmp_path / "gb", read_gmr23(src))


def test_37_joints_are_refused_naming_the_columns_and_the_options(tmp_path):
    e = next(iter(joblib.load(shared_path("fixtures", "real", "phc-pkl-23dof/walk_level1.pkl")).values()))
    hands = np.zeros((e["dof"].shape[0], 37))
    src = tmp_path / "hands.pkl"
    joblib.dump({"clip": {**e, "dof": hands, "pose_aa": np.zeros((hands.shape[0], 39, 3))}}, src)
    text = " ".join(convert(src, tmp_path / "out", code=1).split())
    assert "37 joint columns" in text and "--layout g1-37dof-hands" in text and "--joint-names FILE" in text
    # asked for by name, the layout reads it (hand joints dropped)
    legs = e["dof"][:, :12]
    arms = e["dof"][:, 15:]
    dof37 = np.concatenate([legs, e["dof"][:, 12:13], arms[:, :4], np.zeros((len(legs), 1)), np.zeros((len(legs), 7)),
                            arms[:, 4:], np.zeros((len(legs), 1)), np.zeros((len(legs), 7))], axis=1)
    joblib.dump({"clip": {**e, "dof": dof37}}, src)
    text = convert(src, tmp_path / "out2", "--layout", "g1-37dof-hands")
    got = load_dataset(tmp_path / "out2")[0]
    want = at_50hz(to_il(e["dof"], HV23), 30.0)
    for name in ("left_knee", "waist_yaw", "left_elbow", "right_shoulder_roll"):
        assert np.max(np.abs(got.joint_pos[:, IL.index(name)] - want[: got.frames, IL.index(name)])) < 1e-4
    assert "g1-37dof-hands (--layout)" in text


def test_flipped_kimodo_is_a_start_pose_error_and_a_fall_is_a_warning(tmp_path):
    real = shared_path("fixtures", "real")
    text = " ".join(convert(real / "kimodo-csv/output_wave.csv", tmp_path / "flip", "--from", "lafan-csv").split())
    assert "says otherwise" in text  # converted as asked, with a warning
    checks = check_path(tmp_path / "flip", self_collision=False)
    assert "start_pose" in {f.code for f in checks[0].errors}
    res = runner.invoke(app, ["check", str(tmp_path / "flip")])
    assert "start_pose" in res.output and res.exit_code == 1
    res = runner.invoke(app, ["simulate", str(tmp_path / "flip")])
    assert "INFEASIBLE reference" in res.output and "infeasible_reference" in res.output, res.output
    assert res.exit_code == 1

    # fallAndGetUp-like: an upright start, the pelvis pitched to 117 deg mid-clip and back
    v = np.loadtxt(real / "lafan-csv/walk1_subject1_shortened.csv", delimiter=",")
    frames = len(v)
    pitch = np.radians(117.0) * np.sin(np.linspace(0, np.pi, frames)) ** 2
    tilt_q = np.stack([np.cos(pitch / 2), np.zeros(frames), np.sin(pitch / 2), np.zeros(frames)], axis=1)
    q = _qmul(tilt_q, xyzw_to_wxyz(v[:, 3:7]))
    v[:, 3:7] = np.concatenate([q[:, 1:], q[:, :1]], axis=1)
    src = tmp_path / "fallAndGetUp1_subject1.csv"
    np.savetxt(src, v, delimiter=",", fmt="%.10g")
    convert(src, tmp_path / "fall", "--from", "lafan-csv")
    found = check_path(tmp_path / "fall", self_collision=False)[0]
    assert "start_pose" not in found.codes()
    tilt = [f for f in found.findings if f.code == "tilt"]
    assert tilt and all(f.severity == "warning" for f in tilt)


def test_path_keys_with_brackets_and_collisions_print_as_they_are(tmp_path):
    e = next(iter(joblib.load(shared_path("fixtures", "real", "phc-pkl-23dof/Side_kick.pkl")).values()))
    keys = ["/home/u/[take 1]/kick[2]", "/data/other/kick[2]", "[/red]bold"]
    src = tmp_path / "lib.pkl"
    joblib.dump({k: e for k in keys}, src)
    text = convert(src, tmp_path / "out")
    flat = " ".join(text.split())
    assert "'/home/u/[take 1]/kick[2]' -> 'kick[2]'" in flat
    assert "'/data/other/kick[2]' -> 'kick[2]_2'" in flat and "taken" in flat
    assert "'[/red]bold' -> 'red]bold'" in flat  # printed verbatim, not read as a closing tag
    names = sorted(m.name for m in load_dataset(tmp_path / "out"))
    assert names == sorted(["kick[2]", "kick[2]_2", "red]bold"])
    rows = {r["name"]: r for r in csv.DictReader((tmp_path / "out" / "manifest.csv").open())}
    assert rows["kick[2]"]["key"] == keys[0] and rows["kick[2]_2"]["key"] == keys[1]
    for name, key in (("kick[2]", keys[0]), ("kick[2]_2", keys[1])):
        compare(f"phc key {name}", tmp_path / "out", read_phc23(src, key), key=name)

    # two files whose keys end in one name: the later is refused, never written over
    folder = tmp_path / "libs"
    folder.mkdir()
    joblib.dump({"/a/walk": e}, folder / "a.pkl")
    joblib.dump({"/b/walk": e}, folder / "b.pkl")
    text = " ".join(convert(folder, tmp_path / "both", code=1).split())
    assert "already written by a.pkl [/a/walk]" in text and "not overwritten" in text
    rows = list(csv.DictReader((tmp_path / "both" / "manifest.csv").open()))
    assert [(r["source"], r["status"]) for r in sorted(rows, key=lambda r: r["source"])] == \
        [("a.pkl", "converted"), ("b.pkl", "failed")]


def test_unknown_pickle_says_unknown_layout_and_its_keys(tmp_path):
    src = tmp_path / "mystery.pkl"
    joblib.dump({"poses": np.zeros((3, 4)), "trans": np.zeros((3, 3)), "mocap_framerate": 120}, src)
    text = " ".join(convert(src, tmp_path / "out", code=2).split())
    assert "unknown layout" in text and "poses, trans, mocap_framerate" in text
    assert "sonic-pkl (detected)" not in text


def test_a_headerless_csv_the_data_cannot_decide_is_refused(tmp_path):
    # standing still, facing +x under one reading and 180 deg under the other: no evidence
    frames = 60
    pos = np.tile([0.0, 0.0, 0.78], (frames, 1))
    q = np.tile([0.0, 0.0, 0.0, 1.0], (frames, 1))  # x y z w = identity; w x y z = 180 deg about z
    joints = np.zeros((frames, 29))
    src = _write_headerless(tmp_path / "still.csv", pos, q, joints)
    text = " ".join(convert(src, tmp_path / "out", code=2).split())
    assert "cannot tell the root quaternion order" in text
    assert "--from lafan-csv" in text and "--from kimodo-csv" in text


def test_layouts_command_lists_every_layout_with_its_source():
    res = runner.invoke(app, ["layouts"])
    assert res.exit_code == 0
    flat = " ".join(res.output.split())
    for name in ("mujoco-29", "isaaclab-29", "unitree-g1-23dof", "humanoidverse-23", "g1-37dof-hands"):
        assert name in flat
    assert "ASAP" in flat and "PBHC" in flat and "unitree_ros" in flat


def _motion_with_pickle(src: Path, dst: Path, patch: Callable[[bytes], bytes]) -> Path:
    """A copy of a ``.motion`` zip whose ``data.pkl`` is ``patch(data.pkl)``."""
    with zipfile.ZipFile(src) as archive, zipfile.ZipFile(dst, "w") as out:
        for info in archive.infolist():
            data = archive.read(info.filename)
            out.writestr(info, patch(data) if info.filename.endswith("data.pkl") else data)
    return dst


def test_protomotions_labels_are_kept_and_globals_refused(tmp_path):
    src = shared_path("fixtures", "real", "protomotions-motion/g1_crouch_to_run.motion")
    key = b"state_conversion"
    label = (b"X" + len(key).to_bytes(4, "little") + key
             + b"cprotomotions.simulator.base_simulator.config\nStateConversion\nK\x02\x85R")
    with_label = _motion_with_pickle(src, tmp_path / "labelled.motion", lambda d: d[:-2] + label + d[-2:])
    text = " ".join(convert(with_label, tmp_path / "out").split())
    assert "state_conversion: StateConversion(2) (a ProtoMotions label, not imported)" in text
    compare("protomotions with a label", tmp_path / "out", read_protomotions(src))
    hostile = b"X" + (5).to_bytes(4, "little") + b"shell" + b"cos\nsystem\nX\x04\x00\x00\x00true\x85R"
    evil = _motion_with_pickle(src, tmp_path / "evil.motion", lambda d: d[:-2] + hostile + d[-2:])
    text = " ".join(convert(evil, tmp_path / "evil_out", code=2).split())
    assert "refuses to load os.system" in text


@pytest.mark.parametrize("relative,order", [("lafan-csv/walk1_subject1_shortened.csv", "xyzw"),
                                            ("kimodo-csv/output_wave.csv", "wxyz")])
def test_quaternion_order_is_never_misread_at_any_heading(relative, order):
    """Every heading of a real clip (and the LAFAN walk played backwards): the right order or a
    refusal naming --from, never the wrong order."""
    from motionref.errors import SourceError
    from motionref.formats.evidence import decide_quat_order

    v = np.loadtxt(shared_path("fixtures", "real", relative), delimiter=",")
    clips = [v, v[::-1]] if order == "xyzw" else [v]
    outcomes = []
    for clip in clips:
        q = xyzw_to_wxyz(clip[:, 3:7]) if order == "xyzw" else clip[:, 3:7]
        joints = to_il(clip[:, 7:], MJ)
        for degrees in range(0, 360, 15):
            turned = _qmul(_yaw(math.radians(degrees)), q)
            raw = np.concatenate([turned[:, 1:], turned[:, :1]], axis=1) if order == "xyzw" else turned
            try:
                got, note = decide_quat_order(_rot_z(clip[:, :3], math.radians(degrees)), raw, "clip",
                                              options_hint="pass --from", joints_il=joints)
            except SourceError as exc:
                assert "--from" in str(exc)
                outcomes.append("refused")
                continue
            assert got == order, (relative, degrees, note)
            outcomes.append("right")
    assert outcomes.count("right") >= len(outcomes) * 2 // 3


UNITREE23 = MJ[:13] + ["left_shoulder_pitch", "left_shoulder_roll", "left_shoulder_yaw", "left_elbow",
                       "left_wrist_roll", "right_shoulder_pitch", "right_shoulder_roll", "right_shoulder_yaw",
                       "right_elbow", "right_wrist_roll"]


@pytest.mark.parametrize("relative", ["phc-pkl-23dof/Side_kick.pkl", "phc-pkl-23dof/walk_level1.pkl"])
def test_23_joint_layout_by_limits_and_self_collision_without_pose_aa(relative, tmp_path):
    e = next(iter(joblib.load(shared_path("fixtures", "real", relative)).values()))
    plain = {k: v for k, v in e.items() if k not in ("pose_aa", "contact_mask")}
    joblib.dump({"clip": plain}, tmp_path / "hv.pkl")
    text = " ".join(convert(tmp_path / "hv.pkl", tmp_path / "hv").split())
    assert "joint layout humanoidverse-23" in text and "self-collision" in text
    compare(f"{relative} without pose_aa", tmp_path / "hv", read_phc23(tmp_path / "hv.pkl"))
    # the same joints written in Unitree's g1_23dof layout (wrist roll 0): read as that one
    il = to_il(e["dof"], HV23)
    unitree = np.stack([il[:, IL.index(n)] for n in UNITREE23], axis=1)
    joblib.dump({"clip": {**plain, "dof": unitree}}, tmp_path / "u.pkl")
    text = " ".join(convert(tmp_path / "u.pkl", tmp_path / "u", code=None).split())
    assert "joint layout humanoidverse-23" not in text
    if "joint layout unitree-g1-23dof" in text:
        got = load_dataset(tmp_path / "u")[0]
        want = at_50hz(to_il(unitree, UNITREE23), 30.0)
        assert np.max(np.abs(got.joint_pos - want[: got.frames])) < 1e-4
    else:  # refused: the options are named
        assert "--layout unitree-g1-23dof" in text


def test_extra_bodies_anywhere_are_found_by_fk(tmp_path):
    """mjlab-like (joints and bodies MuJoCo order) with two hand links inserted among the 30:
    no body_names, so FK finds the G1 bodies; the extra columns are named and dropped."""
    src_real = shared_path("fixtures", "real", "beyondmimic-npz/G1_gangnam_style_V01.bvh_60hz.npz")
    d = dict(np.load(src_real))
    il_joints = d["joint_pos"].astype(float)
    mj_cols = [IL.index(n) for n in MJ]
    d["joint_pos"], d["joint_vel"] = d["joint_pos"][:, mj_cols], d["joint_vel"][:, mj_cols]
    body_order = [0] + [IL.index(n) + 1 for n in MJ]  # pelvis, then the child link of each MuJoCo joint
    for key in ("body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w"):
        a = d[key][:, body_order]
        extra = d[key][:, [28, 29]] + (np.float32([0.043, 0, 0]) if key == "body_pos_w" else 0)
        d[key] = np.concatenate([a[:, :20], extra[:, :1], a[:, 20:], extra[:, 1:]], axis=1)
    src = tmp_path / "mjlab_hands.npz"
    np.savez(src, **d)
    text = " ".join(convert(src, tmp_path / "out").split())
    assert "body columns by FK" in text and "dropped the extra column(s) 20" in text and "31 (" in text
    fps, root_pos, root_quat, _ = read_beyondmimic(src_real)
    compare("mjlab 32 bodies shuffled", tmp_path / "out", (fps, root_pos, root_quat, il_joints))
