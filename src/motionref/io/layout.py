"""The files of a motion folder: names, headers and per-entry widths, in the reader's order."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CsvSpec:
    """One CSV file of the format.

    ``field`` is the `Motion` attribute; ``width`` the values per entry (3 per body position,
    4 per quaternion; None for joints, one value per joint).
    """

    field: str
    filename: str
    width: int | None
    suffixes: tuple[str, ...]
    prefix: str

    def header(self, entries: int) -> list[str]:
        """The upstream header for ``entries`` joints/bodies (``joint_3``, ``body_2_vel_x``...)."""
        if self.width is None:
            return [f"{self.prefix}{i}" for i in range(entries)]
        return [f"{self.prefix}{b}_{s}" for b in range(entries) for s in self.suffixes]


CSV_SPECS: tuple[CsvSpec, ...] = (
    CsvSpec("joint_pos", "joint_pos.csv", None, (), "joint_"),
    CsvSpec("joint_vel", "joint_vel.csv", None, (), "joint_vel_"),
    CsvSpec("body_pos", "body_pos.csv", 3, ("x", "y", "z"), "body_"),
    CsvSpec("body_quat", "body_quat.csv", 4, ("w", "x", "y", "z"), "body_"),
    CsvSpec("body_lin_vel", "body_lin_vel.csv", 3, ("vel_x", "vel_y", "vel_z"), "body_"),
    CsvSpec("body_ang_vel", "body_ang_vel.csv", 3, ("angvel_x", "angvel_y", "angvel_z"), "body_"),
    CsvSpec("smpl_joint", "smpl_joint.csv", 3, ("x", "y", "z"), "smpl_joint_"),
    CsvSpec("smpl_pose", "smpl_pose.csv", 3, ("x", "y", "z"), "smpl_pose_"),
)
SPEC_BY_FIELD = {s.field: s for s in CSV_SPECS}
SPEC_BY_FILE = {s.filename: s for s in CSV_SPECS}

METADATA_FILE = "metadata.txt"
INFO_FILE = "info.txt"
SUMMARY_FILE = "motion_summary.txt"
ROBOT_FILES = ("joint_pos.csv", "joint_vel.csv", "body_pos.csv", "body_quat.csv",
               "body_lin_vel.csv", "body_ang_vel.csv")
SMPL_FILES = ("smpl_joint.csv", "smpl_pose.csv")
