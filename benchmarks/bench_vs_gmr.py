"""``motionref retarget`` against GMR's whole command (``scripts/bvh_to_robot.py``), side by side.

    python benchmarks/bench_vs_gmr.py --gmr-python VENV/bin/python --gmr-dir GMR [--repeat 3] CLIP.bvh ...

``GMR`` is a checkout of GMR (General Motion Retargeting, YanjieZe/GMR, measured at 4f9e8b7) and
``VENV`` a virtual environment of its own with GMR's requirements (how to build both is printed
when they are missing, and the run then exits 0). GMR's code is only the yardstick: nothing of it
is imported here; it runs in its own interpreter.

Each repetition runs, for every clip, GMR's whole command and then ``motionref retarget CLIP OUT``
(the order swapped every other repetition), each in a fresh process timed from the outside:
interpreter start-up, imports, reading, IK and writing included. Prints input BVH frames per
second of each side (median of the repetitions), the ratio motionref / GMR, whether the clip is
10 s or longer (issue 25's target there: >= 3x) and motionref's quality figures from the
``info.txt`` of its run.

How GMR runs (a small driver written to the benchmark's scratch folder):

- its script as it is (``runpy``), with ``--save_path`` (it writes its pickle) and its viewer
  replaced by a no-op: the viewer opens a window, needs a display, and only shows the result, so
  GMR without it is faster than its real command and the ratio printed is a lower bound;
- LAFAN1 clips with GMR's own ``bvh_to_g1.json``;
- other skeletons (Bandai Namco: ``Hips, Spine, Chest, ..., UpperLeg_L, Toes_L``) with their
  joints renamed onto the LAFAN1 names GMR's loader and config use (Chest -> Spine2, UpperLeg_L
  -> LeftUpLeg, ...) and the config's rotation offsets re-derived by GMR's recipe: the offset of
  a link is the rotation from the human bone's world frame to the robot link's when the human
  stands as the robot's zero pose (the first frame of the first clip of that skeleton, turned to
  the human's heading). The derived config is written to the scratch folder, never to the
  project; the scales, weights and everything else are GMR's.
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CLIPS = sorted((ROOT.parent / "shared" / "fixtures" / "real" / "bvh").glob("*.bvh"))
TARGET = 3.0
LONG_CLIP_S = 10.0

SETUP_HELP = """\
GMR is not available ({why}). To compare against it:

  git clone https://github.com/YanjieZe/GMR gmr && git -C gmr checkout 4f9e8b7
  python3.11 -m venv venv-gmr
  venv-gmr/bin/pip install mink mujoco numpy scipy qpsolvers daqp rich tqdm loop_rate_limiters \\
      imageio natsort psutil torch
  venv-gmr/bin/pip install --no-deps -e gmr        # (its smplx requirement is for SMPL-X input only)
  python benchmarks/bench_vs_gmr.py --gmr-python venv-gmr/bin/python --gmr-dir gmr CLIP.bvh ...

(a separate environment: GMR never goes into motionref's.)"""

BANDAI_TO_LAFAN = {
    "Chest": "Spine2", "Shoulder_L": "LeftShoulder", "UpperArm_L": "LeftArm", "LowerArm_L": "LeftForeArm",
    "Hand_L": "LeftHand", "Shoulder_R": "RightShoulder", "UpperArm_R": "RightArm", "LowerArm_R": "RightForeArm",
    "Hand_R": "RightHand", "UpperLeg_L": "LeftUpLeg", "LowerLeg_L": "LeftLeg", "Foot_L": "LeftFoot",
    "Toes_L": "LeftToe", "UpperLeg_R": "RightUpLeg", "LowerLeg_R": "RightLeg", "Foot_R": "RightFoot",
    "Toes_R": "RightToe",
}
"""Bandai Namco joint names onto the LAFAN1 names GMR's BVH loader and ``bvh_to_g1.json`` use."""

# Runs in GMR's interpreter: GMR's script as it is, the viewer a no-op, optionally another
# config and renamed joints.
DRIVER = '''\
import json, runpy, sys
config, rename, script = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
import general_motion_retargeting as gmr
import general_motion_retargeting.utils.lafan1 as lafan1
from general_motion_retargeting import params


class NoViewer:
    def __init__(self, *args, **kwargs):
        pass

    def step(self, *args, **kwargs):
        pass

    def close(self):
        pass


gmr.RobotMotionViewer = NoViewer
if config != "-":
    params.IK_CONFIG_DICT["bvh"]["unitree_g1"] = config
if rename:
    read = lafan1.read_bvh

    def renamed(path, *args, **kwargs):
        anim = read(path, *args, **kwargs)
        anim.bones = [rename.get(b, b) for b in anim.bones]
        return anim

    lafan1.read_bvh = renamed
sys.argv = [script, *sys.argv[4:]]
runpy.run_path(script, run_name="__main__")
'''

# Runs in GMR's interpreter once per skeleton: GMR's bvh_to_g1.json with the rotation offsets
# re-derived for a skeleton from a clip's first frame (the human standing as the robot's zero pose).
DERIVE = '''\
import json, sys
import mujoco as mj
import numpy as np
from scipy.spatial.transform import Rotation as R
import general_motion_retargeting.utils.lafan_vendor.utils as utils
from general_motion_retargeting.params import IK_CONFIG_DICT, ROBOT_XML_DICT
from general_motion_retargeting.utils.lafan_vendor.extract import read_bvh

bvh, rename, out = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
data = read_bvh(bvh)
names = [rename.get(b, b) for b in data.bones]
quats, positions = utils.quat_fk(data.quats[:1], data.pos[:1], data.parents)
up = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # GMR's loader: Y up onto Z up
up_quat = R.from_matrix(up).as_quat(scalar_first=True)
human = {n: R.from_quat(utils.quat_mul(up_quat, quats[0, i]), scalar_first=True) for i, n in enumerate(names)}
human["LeftFootMod"], human["RightFootMod"] = human["LeftToe"], human["RightToe"]
pos = {n: positions[0, i] @ up.T for i, n in enumerate(names)}
side = pos["LeftUpLeg"] - pos["RightUpLeg"]
heading = R.from_euler("z", np.arctan2(side[1], side[0]) - np.pi / 2)
model = mj.MjModel.from_xml_path(str(ROBOT_XML_DICT["unitree_g1"]))
data_mj = mj.MjData(model)
mj.mj_kinematics(model, data_mj)
config = json.load(open(IK_CONFIG_DICT["bvh"]["unitree_g1"]))
for table in ("ik_match_table1", "ik_match_table2"):
    for link, entry in config[table].items():
        robot = heading * R.from_quat(data_mj.xquat[model.body(link).id], scalar_first=True)
        entry[4] = [float(x) for x in (human[entry[0]].inv() * robot).as_quat(scalar_first=True)]
json.dump(config, open(out, "w"), indent=1)
'''

QUALITY = ("quality_limb_angle_error", "quality_deepest_penetration", "quality_median_lower_foot_height",
           "quality_stance_foot_speed", "quality_max_joint_step", "quality_self_collision")


def bvh_header(path: Path) -> tuple[list[str], int, float]:
    """Joint names, frame count and frame time (s) of a BVH file."""
    names, frames, frame_time = [], 0, 0.0
    with path.open(encoding="utf-8", errors="replace") as f:
        for line in f:
            words = line.split()
            if words[:1] in (["ROOT"], ["JOINT"]):
                names.append(words[1])
            elif words[:1] == ["Frames:"]:
                frames = int(words[1])
            elif line.strip().startswith("Frame Time:"):
                frame_time = float(words[2])
                break
    return names, frames, frame_time


def gmr_available(python: str | None, gmr_dir: Path | None) -> str | None:
    """Why GMR cannot run (None when it can)."""
    if python is None or gmr_dir is None:
        return "pass --gmr-python and --gmr-dir"
    if not (gmr_dir / "scripts" / "bvh_to_robot.py").is_file():
        return f"{gmr_dir}: no scripts/bvh_to_robot.py"
    if shutil.which(python) is None:
        return f"{python}: no such program"
    probe = subprocess.run([python, "-c", "import general_motion_retargeting, mink, torch"],
                           capture_output=True, text=True, cwd=gmr_dir)
    if probe.returncode != 0:
        return f"{python} cannot import GMR: {probe.stderr.strip().splitlines()[-1:] or probe.returncode}"
    return None


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(command: list[str], cwd: Path) -> tuple[float, float]:
    """Wall-clock and CPU seconds (user + system, all threads) of a command."""
    start, cpu = time.perf_counter(), _children_cpu()
    proc = subprocess.run(command, capture_output=True, text=True, cwd=cwd)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return elapsed, _children_cpu() - cpu


def quality_figures(info: Path) -> dict[str, str]:
    text = info.read_text(encoding="utf-8")
    out = {}
    for key in QUALITY:
        match = re.search(rf"^{key}:\n  Value: (.*)$", text, re.MULTILINE)
        out[key.removeprefix("quality_")] = match.group(1) if match else "?"
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("clips", nargs="*", type=Path, help="BVH files (default: ../shared/fixtures/real/bvh)")
    parser.add_argument("--gmr-python", help="the python of GMR's virtual environment")
    parser.add_argument("--gmr-dir", type=Path, help="GMR's checkout (scripts/bvh_to_robot.py, assets/)")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    clips = [c.resolve() for c in (args.clips or DEFAULT_CLIPS)]
    missing = [str(c) for c in clips if not c.is_file()]
    if missing:
        raise SystemExit(f"not found: {', '.join(missing)}")
    why = gmr_available(args.gmr_python, args.gmr_dir)
    if why is not None:
        print(SETUP_HELP.format(why=why))
        return
    gmr_dir = args.gmr_dir.resolve()
    script = str(gmr_dir / "scripts" / "bvh_to_robot.py")
    headers = {c: bvh_header(c) for c in clips}
    times: dict[Path, dict[str, list[tuple[float, float]]]] = {c: {"GMR": [], "motionref": []} for c in clips}
    with tempfile.TemporaryDirectory(prefix="bench_vs_gmr_") as tmp:
        scratch = Path(tmp)
        driver = scratch / "gmr_driver.py"
        driver.write_text(DRIVER, encoding="utf-8")
        configs: dict[str, tuple[str, str]] = {}  # skeleton family -> (config path, rename json)
        for clip in clips:
            names = headers[clip][0]
            family = "bandai" if "UpperLeg_L" in names else "lafan1" if "LeftUpLeg" in names else None
            if family is None:
                raise SystemExit(f"{clip}: neither a LAFAN1 nor a Bandai Namco skeleton (GMR has no config for it)")
            if family not in configs:
                if family == "lafan1":
                    configs[family] = ("-", "{}")
                else:
                    rename = json.dumps(BANDAI_TO_LAFAN)
                    config = scratch / f"bvh_{family}_to_g1.json"
                    timed([args.gmr_python, "-c", DERIVE, str(clip), rename, str(config)], gmr_dir)
                    configs[family] = (str(config), rename)
                    print(f"GMR config for {family} clips: rotation offsets re-derived from {clip.name}, frame 0")
            headers[clip] = (family, *headers[clip][1:])

        def run(side: str, clip: Path, rep: int) -> None:
            out = scratch / f"{side}-{rep}-{clip.stem}"
            if side == "GMR":
                config, rename = configs[headers[clip][0]]
                command = [args.gmr_python, str(driver), config, rename, script,
                           "--bvh_file", str(clip), "--save_path", str(out / "motion.pkl")]
            else:
                command = [sys.executable, "-m", "motionref", "retarget", str(clip), str(out)]
            times[clip][side].append(timed(command, scratch))
            if side == "motionref":
                (scratch / f"{clip.stem}-info.txt").write_bytes((out / "info.txt").read_bytes())
            shutil.rmtree(out, ignore_errors=True)

        for rep in range(args.repeat):
            for clip in clips:
                for side in (("GMR", "motionref") if rep % 2 == 0 else ("motionref", "GMR")):
                    run(side, clip, rep)
            print(f"repetition {rep + 1}/{args.repeat} done", file=sys.stderr)

        print(f"\nwhole command, input BVH frames/s by the wall clock (median of {args.repeat}; start-up included);"
              " last column: the ratio per CPU second (user + system, all threads)")
        print(f"{'clip':44s} {'s':>6s} {'frames':>6s} {'GMR':>7s} {'motionref':>9s} {'ratio':>6s}  {'target':18s} CPU ratio")
        worst = None
        for clip in clips:
            family, frames, frame_time = headers[clip]
            seconds = frames * frame_time
            gmr = frames / statistics.median(w for w, _ in times[clip]["GMR"])
            ours = frames / statistics.median(w for w, _ in times[clip]["motionref"])
            ratio = ours / gmr
            cpu_ratio = statistics.median(c for _, c in times[clip]["GMR"]) / statistics.median(
                c for _, c in times[clip]["motionref"])
            long = seconds >= LONG_CLIP_S
            verdict = (("ok" if ratio >= TARGET else "BELOW") + f" (>= {TARGET:g}x)") if long else "(< 10 s)"
            if long:
                worst = ratio if worst is None else min(worst, ratio)
            print(f"{clip.name[:44]:44s} {seconds:6.1f} {frames:6d} {gmr:7.0f} {ours:9.0f} {ratio:5.2f}x  {verdict:18s} "
                  f"{cpu_ratio:5.2f}x")
        if worst is not None:
            print(f"smallest ratio on clips of {LONG_CLIP_S:g} s or more: {worst:.2f}x (target {TARGET:g}x)")
        print("\nmotionref's quality figures (info.txt)")
        for clip in clips:
            figures = quality_figures(scratch / f"{clip.stem}-info.txt")
            print(f"{clip.name}:")
            for key, value in figures.items():
                print(f"  {key}: {value}")


if __name__ == "__main__":
    main()
