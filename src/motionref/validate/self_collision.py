"""``self_collision``: links of the robot interpenetrating, found with MuJoCo's collision detection.

Runs on the bundled G1 model (primitive geoms: capsules, boxes, spheres, cylinders) with every
robot geom made collidable and the floor removed. Pairs of links at most ``EXCLUDED_TREE_HOPS``
joints apart (parent/child and grandparent, whose geoms overlap at the joints by construction)
and pairs that already touch in the default standing pose are ignored. A pair counts as
colliding in a frame when its geoms overlap by more than ``min_depth`` (m).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from motionref.findings import Finding, format_frames
from motionref.robot import g1
from motionref.robot.model import BUNDLED_MODEL_PATH, tree_distance
from motionref.validate.check_findings import by_frames, cap_findings, frame_segments

if TYPE_CHECKING:  # mujoco takes ~0.3 s to import: imported when a checker is built, not by every command
    import mujoco

SELF_COLLISION_DEPTH = 0.01
"""m of link overlap beyond which a pair of links is in self-collision: the one threshold of
``retarget``'s quality line, ``check``'s ``self_collision`` and ``simulate``'s (each names it)."""

EXCLUDED_TREE_HOPS = 2
"""Link pairs this close in the kinematic tree are never reported."""

FLOOR_GEOM = "floor"


@dataclass
class CollisionResult:
    """Per link pair (model body names, sorted), the (T,) penetration depth per frame (m, 0 = none)."""

    frames: int
    depth: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)


class SelfCollisionChecker:
    """Finds interpenetrating link pairs of the bundled primitive G1 model, frame by frame.

    Build once and reuse (compiling the model takes a few ms). Not thread-safe (one ``MjData``).
    """

    def __init__(self, min_depth: float = SELF_COLLISION_DEPTH) -> None:
        import mujoco  # lazy: see the TYPE_CHECKING import
        spec = mujoco.MjSpec.from_file(str(BUNDLED_MODEL_PATH))
        for geom in spec.geoms:
            collide = 0 if geom.name == FLOOR_GEOM else 1
            geom.contype = collide
            geom.conaffinity = collide
            geom.margin = 0.0
        self.min_depth = float(min_depth)
        self._bind(spec.compile())
        # ignore close relatives and pairs touching in the default standing pose (part of the
        # design), then let MuJoCo skip them altogether (<exclude> pairs)
        nb = self.model.nbody
        ignored = {(a, b) for a in range(1, nb) for b in range(a + 1, nb)
                   if tree_distance(self.model, a, b) <= EXCLUDED_TREE_HOPS}
        stand = self._contacts(np.array([[0.0, 0.0, g1.STANDING_PELVIS_HEIGHT]]),
                               np.array([[1.0, 0.0, 0.0, 0.0]]), g1.DEFAULT_JOINT_POS_ISAACLAB[None], 0)
        ignored |= {(a, b) for a, b, _ in stand}
        names = [self.model.body(b).name for b in range(nb)]
        for a, b in sorted(ignored):
            exclude = spec.add_exclude()
            exclude.bodyname1, exclude.bodyname2 = names[a], names[b]
        self._bind(spec.compile())
        self.ignored_pairs: frozenset[tuple[str, str]] = frozenset((names[a], names[b]) for a, b in ignored)
        """Link pairs never reported (model body names)."""

    def _bind(self, model: mujoco.MjModel) -> None:
        import mujoco  # lazy: see the TYPE_CHECKING import
        self.model = model
        self.data = mujoco.MjData(model)
        self._joint_qpos = np.array([
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
            for name in g1.MJCF_JOINT_NAMES_ISAACLAB
        ], dtype=np.intp)
        self._root_qpos = self._free_joint_qpos()
        self._names = [model.body(b).name for b in range(model.nbody)]

    def _free_joint_qpos(self) -> int | None:
        import mujoco  # lazy: see the TYPE_CHECKING import
        for j in range(self.model.njnt):
            if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                return int(self.model.jnt_qposadr[j])
        return None

    def _contacts(
        self, root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray, frame: int,
    ) -> list[tuple[int, int, float]]:
        import mujoco  # lazy: see the TYPE_CHECKING import
        m, d = self.model, self.data
        if self._root_qpos is not None:
            d.qpos[self._root_qpos : self._root_qpos + 3] = root_pos[frame]
            d.qpos[self._root_qpos + 3 : self._root_qpos + 7] = root_quat[frame]
        d.qpos[self._joint_qpos] = joint_pos[frame]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        out = []
        for i in range(d.ncon):
            contact = d.contact[i]
            a, b = int(m.geom_bodyid[contact.geom1]), int(m.geom_bodyid[contact.geom2])
            out.append((min(a, b), max(a, b), -float(contact.dist)))
        return out

    def run(
        self, joint_pos: np.ndarray, root_pos: np.ndarray | None = None, root_quat: np.ndarray | None = None,
    ) -> CollisionResult:
        """Penetration depths per link pair for (T, 29) IsaacLab-ordered joint angles (rad).

        The root pose ((T, 3) m, (T, 4) w, x, y, z) does not change self-collisions; it defaults to
        the standing pelvis pose.
        """
        frames = joint_pos.shape[0]
        if root_pos is None:
            root_pos = np.tile([0.0, 0.0, g1.STANDING_PELVIS_HEIGHT], (frames, 1))
        if root_quat is None:
            root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
        norms = np.linalg.norm(root_quat, axis=1, keepdims=True)
        root_quat = np.divide(root_quat, norms, out=np.tile([1.0, 0, 0, 0], (frames, 1)), where=norms > 0)
        result = CollisionResult(frames)
        names = self._names
        for frame in range(frames):
            for a, b, depth in self._contacts(root_pos, root_quat, joint_pos, frame):
                if depth <= self.min_depth:
                    continue
                key = (names[a], names[b])
                series = result.depth.get(key)
                if series is None:
                    series = result.depth[key] = np.zeros(frames)
                series[frame] = max(series[frame], depth)
        return result

    def findings(
        self, joint_pos: np.ndarray, root_pos: np.ndarray | None = None,
        root_quat: np.ndarray | None = None, max_findings: int = 10,
    ) -> list[Finding]:
        """``self_collision`` warnings: one per link pair and stretch of frames."""
        result = self.run(joint_pos, root_pos, root_quat)
        findings = []
        for (a, b), depth in sorted(result.depth.items()):
            for start, end in frame_segments(depth > 0, merge_gap=5):
                peak = float(depth[start : end + 1].max())
                findings.append(Finding(
                    code="self_collision", severity="warning", frames=(start, end),
                    message=f"{a} and {b} interpenetrate by up to {peak * 100:.1f} cm at "
                    f"{format_frames((start, end))} (bundled primitive model; limit "
                    f"{self.min_depth * 100:.0f} cm)",
                    value=peak, limit=self.min_depth,
                ))
        if len(findings) <= max_findings:
            return sorted(findings, key=by_frames)
        return cap_findings(findings, max_findings, "self_collision",
                            "colliding link pairs / stretches (smaller overlaps)")


__all__ = ["SELF_COLLISION_DEPTH", "CollisionResult", "SelfCollisionChecker"]
