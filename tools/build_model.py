"""Generate the bundled G1 MJCF (``assets/g1_29dof.xml``) from the numbers in this file.

Development tool, not used at run time::

    python tools/build_model.py          # rewrite the bundled file
    python tools/build_model.py --check  # exit 1 if the file is out of date

The kinematic and inertial numbers (body offsets and rest orientations, joint axes, inertials) are
those of the SONIC G1 29-DoF model; joint ranges, effort limits, armature and the default pose come
from `motionref.robot.g1`. Meshes are replaced by primitive geoms: visual geoms do not collide;
collision comes from the same foot contact spheres as the SONIC model (and its two shoulder
cylinders) plus a pelvis capsule. The scene has a floor plane and a light, and a ``stand``
keyframe (default pose, pelvis at `g1.STANDING_PELVIS_HEIGHT`).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

from motionref.robot import g1

ASSET_PATH = Path(__file__).resolve().parents[1] / "src" / "motionref" / "robot" / "assets" / "g1_29dof.xml"

Vec = tuple[float, ...]


@dataclass(frozen=True)
class Geom:
    """One geom, as MJCF attributes (``cls`` is the default class)."""

    cls: str
    attrs: dict[str, str]


@dataclass(frozen=True)
class Link:
    """One body of the tree: frame in the parent, hinge (None for the floating base), inertial."""

    name: str
    parent: str | None
    pos: Vec
    quat: Vec | None
    joint: str | None  # MJCF joint name without the suffix
    axis: Vec | None
    inertial_pos: Vec
    inertial_quat: Vec
    mass: float
    diaginertia: Vec
    geoms: list[Geom] = field(default_factory=list)


def _num(x: float) -> str:
    """Shortest round-trip text of a float (``0.064452``, ``-9.4445e-05``)."""
    text = repr(float(x))
    if text.endswith(".0"):
        text = text[:-2]
    return "0" if text == "-0" else text


def _vec(values: Vec) -> str:
    return " ".join(_num(v) for v in values)


def _capsule(start: Vec, end: Vec, radius: float, rgba: str = "light") -> Geom:
    return Geom("visual_" + rgba, {"type": "capsule", "fromto": _vec(start + end), "size": _num(radius)})


def _box(pos: Vec, half: Vec, rgba: str = "light") -> Geom:
    return Geom("visual_" + rgba, {"type": "box", "pos": _vec(pos), "size": _vec(half)})


def _sphere(pos: Vec, radius: float, rgba: str = "light") -> Geom:
    return Geom("visual_" + rgba, {"type": "sphere", "pos": _vec(pos), "size": _num(radius)})


def _foot(side: float) -> list[Geom]:
    geoms = [_box((0.035, 0.0, -0.02), (0.085, 0.035, 0.015), "dark")]
    for index, point in enumerate(g1.FOOT_CONTACT_POINTS):
        geoms.append(
            Geom(
                "foot_contact",
                {
                    "name": f"{'left' if side > 0 else 'right'}_foot_contact_{index}",
                    "pos": _vec(tuple(point)),
                    "size": _num(g1.FOOT_CONTACT_RADIUS),
                },
            )
        )
    return geoms


def _leg(side: str) -> list[Link]:
    s = 1.0 if side == "left" else -1.0
    hip_roll_quat = (0.996179, 0.0, -0.0873386, 0.0)
    knee_quat = (0.996179, 0.0, 0.0873386, 0.0)
    return [
        Link(f"{side}_hip_pitch_link", "pelvis", (0.0, s * 0.064452, -0.1027), None,
             f"{side}_hip_pitch", (0.0, 1.0, 0.0),
             (0.002741, s * 0.047791, -0.02606), (0.954862, s * 0.293964, 0.0302556, s * 0.030122),
             1.35, (0.00181517, 0.00153422, 0.00116212),
             [_capsule((0.0, 0.0, 0.0), (0.0, s * 0.052, -0.030465), 0.04, "dark")]),
        Link(f"{side}_hip_roll_link", f"{side}_hip_pitch_link", (0.0, s * 0.052, -0.030465),
             hip_roll_quat, f"{side}_hip_roll", (1.0, 0.0, 0.0),
             (0.029812, -s * 0.001045, -0.087934), (0.977808, -s * 1.97119e-05, 0.205576, -s * 0.0403793),
             1.52, (0.00254986, 0.00241169, 0.00148755),
             [_capsule((0.0, 0.0, 0.0), (0.025001, 0.0, -0.12412), 0.045)]),
        Link(f"{side}_hip_yaw_link", f"{side}_hip_roll_link", (0.025001, 0.0, -0.12412), None,
             f"{side}_hip_yaw", (0.0, 0.0, 1.0),
             (-0.057709, -s * 0.010981, -0.15078),
             (0.600598, 0.15832, 0.223482, 0.751181) if s > 0 else (0.751181, 0.223482, 0.15832, 0.600598),
             1.702, (0.00776166, 0.00717575, 0.00160139),
             [_capsule((0.0, 0.0, 0.0), (-0.078273, s * 0.0021489, -0.17734), 0.055)]),
        Link(f"{side}_knee_link", f"{side}_hip_yaw_link", (-0.078273, s * 0.0021489, -0.17734),
             knee_quat, f"{side}_knee", (0.0, 1.0, 0.0),
             (0.005457, s * 0.003964, -0.12074),
             (0.923418, -0.0327699, 0.0158246, 0.382067) if s > 0 else (0.923439, 0.0345276, 0.0116333, -0.382012),
             1.932,
             (0.0113804, 0.0112778, 0.00146458) if s > 0 else (0.011374, 0.0112843, 0.00146452),
             [_capsule((0.0, 0.0, 0.0), (0.0, -s * 9.4445e-05, -0.30001), 0.045)]),
        Link(f"{side}_ankle_pitch_link", f"{side}_knee_link", (0.0, -s * 9.4445e-05, -0.30001), None,
             f"{side}_ankle_pitch", (0.0, 1.0, 0.0),
             (-0.007269, 0.0, 0.011137), (0.603053, 0.369225, 0.369225, 0.603053),
             0.074, (1.89e-05, 1.40805e-05, 6.9195e-06),
             [_sphere((0.0, 0.0, 0.0), 0.022)]),
        Link(f"{side}_ankle_roll_link", f"{side}_ankle_pitch_link", (0.0, 0.0, -0.017558), None,
             f"{side}_ankle_roll", (1.0, 0.0, 0.0),
             (0.026505, 0.0, -0.016425), (-s * 0.000481092, 0.728482, -s * 0.000618967, 0.685065),
             0.608, (0.00167218, 0.0016161, 0.000217621),
             _foot(s)),
    ]  # fmt: skip


def _arm(side: str) -> list[Link]:
    s = 1.0 if side == "left" else -1.0
    return [
        Link(f"{side}_shoulder_pitch_link", "torso_link", (0.0039563, 0.10022 if s > 0 else -0.10021, 0.23778),
             (0.990264, s * 0.139201, 1.38722e-05, -s * 9.86868e-05),
             f"{side}_shoulder_pitch", (0.0, 1.0, 0.0),
             (0.0, s * 0.035892, -0.011628),
             (0.654152, 0.0130458, -0.326267, 0.68225) if s > 0 else (0.68225, -0.326267, 0.0130458, 0.654152),
             0.718, (0.000465864, 0.000432842, 0.000406394),
             [Geom("collision", {"type": "cylinder", "size": "0.03 0.025",
                                 "pos": _vec((0.0, s * 0.04, -0.01)), "quat": "0.707107 0 0.707107 0"}),
              _capsule((0.0, 0.0, 0.0), (0.0, s * 0.038, -0.013831), 0.035)]),
        Link(f"{side}_shoulder_roll_link", f"{side}_shoulder_pitch_link", (0.0, s * 0.038, -0.013831),
             (0.990268, -s * 0.139172, 0.0, 0.0), f"{side}_shoulder_roll", (1.0, 0.0, 0.0),
             (-0.000227, s * 0.00727, -0.063243),
             (0.701256, -0.0196223, -0.00710317, 0.712604) if s > 0 else (0.712604, -0.00710317, -0.0196223, 0.701256),
             0.643, (0.000691311, 0.000618011, 0.000388977),
             [Geom("collision", {"type": "cylinder", "size": "0.03 0.015",
                                 "pos": _vec((-0.004, s * 0.006, -0.053))}),
              _capsule((0.0, 0.0, -0.02), (0.0, s * 0.00624, -0.1032), 0.034)]),
        Link(f"{side}_shoulder_yaw_link", f"{side}_shoulder_roll_link", (0.0, s * 0.00624, -0.1032), None,
             f"{side}_shoulder_yaw", (0.0, 0.0, 1.0),
             (0.010773, -s * 0.002949, -0.072009),
             (0.716879, -0.0964829, -0.0679942, 0.687134) if s > 0 else (0.687134, -0.0679942, -0.0964829, 0.716879),
             0.734, (0.00106187, 0.00103217, 0.000400661),
             [_capsule((0.0, 0.0, 0.0), (0.015783, 0.0, -0.080518), 0.034)]),
        Link(f"{side}_elbow_link", f"{side}_shoulder_yaw_link", (0.015783, 0.0, -0.080518), None,
             f"{side}_elbow", (0.0, 1.0, 0.0),
             (0.064956, s * 0.004454, -0.010062),
             (0.541765, 0.636132, 0.388821, 0.388129) if s > 0 else (0.388129, 0.388821, 0.636132, 0.541765),
             0.6, (0.000443035, 0.000421612, 0.000259353),
             [_capsule((0.0, 0.0, 0.0), (0.1, s * 0.00188791, -0.01), 0.03)]),
        Link(f"{side}_wrist_roll_link", f"{side}_elbow_link", (0.1, s * 0.00188791, -0.01), None,
             f"{side}_wrist_roll", (1.0, 0.0, 0.0),
             (0.0171394, s * 0.000537591, 4.8864e-07),
             (0.575338, 0.411667, -0.574906, 0.411094) if s > 0 else (0.411667, 0.575338, -0.411094, 0.574906),
             0.085445, (5.48211e-05, 4.96646e-05, 3.57798e-05),
             [_capsule((0.0, 0.0, 0.0), (0.038, 0.0, 0.0), 0.028)]),
        Link(f"{side}_wrist_pitch_link", f"{side}_wrist_roll_link", (0.038, 0.0, 0.0), None,
             f"{side}_wrist_pitch", (0.0, 1.0, 0.0),
             (0.0229999, -s * 0.00111685, -0.00111658),
             (0.249998, 0.661363, 0.293036, 0.643608) if s > 0 else (0.643608, 0.293036, 0.661363, 0.249998),
             0.48405, (0.000430353, 0.000429873, 0.000164648),
             [_capsule((0.0, 0.0, 0.0), (0.046, 0.0, 0.0), 0.028)]),
        Link(f"{side}_wrist_yaw_link", f"{side}_wrist_pitch_link", (0.046, 0.0, 0.0), None,
             f"{side}_wrist_yaw", (0.0, 0.0, 1.0),
             (0.0708244, s * 0.000191745, 0.00161742),
             (0.510571, 0.526295, 0.468078, 0.493188) if s > 0 else (0.493188, 0.468078, 0.526295, 0.510571),
             0.254576, (0.000646113, 0.000559993, 0.000147566),
             [_box((0.085, s * 0.003, 0.0), (0.05, 0.018, 0.035), "dark")]),
    ]  # fmt: skip


def links() -> list[Link]:
    """The 30 bodies in MuJoCo (depth-first) order."""
    pelvis = Link(
        "pelvis", None, (0.0, 0.0, 0.793), None, None, None,
        (0.0, 0.0, -0.07605), (1.0, 0.0, -0.000399148, 0.0), 3.813, (0.010549, 0.0093089, 0.0079184),
        [Geom("collision_visible", {"type": "capsule", "fromto": "0 -0.075 -0.07 0 0.075 -0.07",
                                    "size": "0.06"})],
    )  # fmt: skip
    waist = [
        Link("waist_yaw_link", "pelvis", (0.0, 0.0, 0.0), None, "waist_yaw", (0.0, 0.0, 1.0),
             (0.003964, 0.0, 0.018769), (-0.0178291, 0.628464, 0.0282471, 0.777121),
             0.244, (0.000158561, 0.000124229, 9.67669e-05),
             [Geom("visual_dark", {"type": "cylinder", "pos": "0 0 0.018", "size": "0.045 0.018"})]),
        Link("waist_roll_link", "waist_yaw_link", (-0.0039635, 0.0, 0.035), None, "waist_roll", (1.0, 0.0, 0.0),
             (0.0, -0.000236, 0.010111), (0.99979, 0.020492, 0.0, 0.0),
             0.047, (7.515e-06, 6.40206e-06, 3.98394e-06),
             [_sphere((0.0, 0.0, 0.01), 0.03, "dark")]),
        Link("torso_link", "waist_roll_link", (0.0, 0.0, 0.019), None, "waist_pitch", (0.0, 1.0, 0.0),
             (0.00331658, 0.000261533, 0.179856), (0.999831, 0.000376204, 0.0179895, -0.00377704),
             9.598, (0.12407, 0.111951, 0.0325382),
             [_box((0.0, 0.0, 0.15), (0.07, 0.1, 0.12)),
              _capsule((0.0, 0.0, 0.27), (0.0, 0.0, 0.33), 0.04, "dark"),
              _sphere((0.01, 0.0, 0.4), 0.075, "dark")]),
    ]  # fmt: skip
    return [pelvis, *_leg("left"), *_leg("right"), *waist, *_arm("left"), *_arm("right")]


_DEFAULTS = """\
  <default>
    <default class="visual_light">
      <geom contype="0" conaffinity="0" group="1" density="0" rgba="0.72 0.74 0.78 1"/>
    </default>
    <default class="visual_dark">
      <geom contype="0" conaffinity="0" group="1" density="0" rgba="0.22 0.23 0.26 1"/>
    </default>
    <default class="collision">
      <geom group="3" density="0" rgba="0.9 0.4 0.3 0.5"/>
    </default>
    <default class="collision_visible">
      <geom group="0" density="0" rgba="0.22 0.23 0.26 1"/>
    </default>
    <default class="foot_contact">
      <geom type="sphere" group="0" density="0" rgba="0.9 0.4 0.3 1"/>
    </default>
  </default>
"""

_SCENE = """\
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.2 0.2 0.2" specular="0 0 0"/>
    <global azimuth="150" elevation="-20"/>
  </visual>

  <asset>
    <texture name="floor_checker" type="2d" builtin="checker" mark="edge" width="256" height="256"
             rgb1="0.30 0.34 0.38" rgb2="0.22 0.25 0.28" markrgb="0.7 0.7 0.7"/>
    <material name="floor" texture="floor_checker" texuniform="true" texrepeat="4 4" reflectance="0.1"/>
  </asset>
"""


def _body_xml(link: Link, children: dict[str, list[Link]], depth: int) -> list[str]:
    pad = "  " * depth
    attrs = f'name="{link.name}" pos="{_vec(link.pos)}"'
    if link.quat is not None:
        attrs += f' quat="{_vec(link.quat)}"'
    lines = [f"{pad}<body {attrs}>"]
    lines.append(
        f'{pad}  <inertial pos="{_vec(link.inertial_pos)}" quat="{_vec(link.inertial_quat)}" '
        f'mass="{_num(link.mass)}" diaginertia="{_vec(link.diaginertia)}"/>'
    )
    if link.joint is None:
        lines.append(f'{pad}  <freejoint name="floating_base_joint"/>')
    else:
        k = g1.JOINT_NAMES_MUJOCO.index(link.joint)
        low, high = g1.JOINT_LIMITS_MUJOCO[k]
        effort = g1.EFFORT_LIMIT_MUJOCO[k]
        assert link.axis is not None
        lines.append(
            f'{pad}  <joint name="{link.joint}{g1.MJCF_JOINT_SUFFIX}" axis="{_vec(link.axis)}" '
            f'range="{_num(low)} {_num(high)}" actuatorfrcrange="{_num(-effort)} {_num(effort)}" '
            f'armature="{_num(g1.ARMATURE_MUJOCO[k])}"/>'
        )
    for geom in link.geoms:
        geom_attrs = " ".join(f'{key}="{value}"' for key, value in geom.attrs.items())
        lines.append(f'{pad}  <geom class="{geom.cls}" {geom_attrs}/>')
    if link.name == "torso_link":
        lines.append(f'{pad}  <site name="imu" size="0.01" pos="-0.03959 -0.00224 0.13792"/>')
    for child in children.get(link.name, []):
        lines.extend(_body_xml(child, children, depth + 1))
    lines.append(f"{pad}</body>")
    return lines


def build_xml() -> str:
    """The bundled MJCF text."""
    all_links = links()
    children: dict[str, list[Link]] = {}
    for link in all_links:
        if link.parent is not None:
            children.setdefault(link.parent, []).append(link)
    joint_order = [link.joint for link in all_links if link.joint is not None]
    assert tuple(joint_order) == g1.JOINT_NAMES_MUJOCO, "tree order must be the MuJoCo order"

    stand_qpos = [0.0, 0.0, g1.STANDING_PELVIS_HEIGHT, 1.0, 0.0, 0.0, 0.0]
    stand_qpos += [float(v) for v in g1.DEFAULT_JOINT_POS_MUJOCO]

    out = [
        "<!-- Unitree G1 29-DoF for motionref, generated by tools/build_model.py.",
        "     Kinematics and inertials: the SONIC G1 model; primitive geoms instead of meshes. -->",
        '<mujoco model="g1_29dof">',
        '  <compiler angle="radian" autolimits="true"/>',
        '  <option timestep="0.005"/>',
        "",
        _DEFAULTS,
        _SCENE,
        "  <worldbody>",
        '    <light name="sun" pos="1 0 3.5" dir="0 0 -1" directional="true"/>',
        '    <geom name="floor" type="plane" size="0 0 0.05" material="floor"/>',
    ]
    out.extend(_body_xml(all_links[0], children, 2))
    out.append("  </worldbody>")
    out.append("")
    out.append("  <actuator>")
    for name in g1.MJCF_JOINT_NAMES_MUJOCO:
        out.append(f'    <motor name="{name}" joint="{name}"/>')
    out.append("  </actuator>")
    out.append("")
    out.append("  <sensor>")
    out.append('    <gyro name="imu-angular-velocity" site="imu"/>')
    out.append('    <accelerometer name="imu-linear-acceleration" site="imu"/>')
    out.append("  </sensor>")
    out.append("")
    out.append("  <keyframe>")
    out.append(f'    <key name="stand" qpos="{_vec(tuple(stand_qpos))}"/>')
    out.append("  </keyframe>")
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check that the file is current")
    args = parser.parse_args(argv)
    text = build_xml()
    if args.check:
        current = ASSET_PATH.read_text() if ASSET_PATH.exists() else ""
        if current != text:
            print(f"{ASSET_PATH} is out of date; run python tools/build_model.py")
            return 1
        return 0
    ASSET_PATH.parent.mkdir(parents=True, exist_ok=True)
    ASSET_PATH.write_text(text)
    print(f"wrote {ASSET_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
