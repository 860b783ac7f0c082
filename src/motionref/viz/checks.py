"""The viewer's ``--check``: physical findings of a motion, and their place on a timeline.

`physical_checker` wraps `motionref.validate.physical.check_motion` (the ``motionref check``
findings) into the `motionref.viz.catalog.Checker` a `MotionCatalog` runs on every valid motion.
`timeline_spans` turns the findings that carry a frame range into spans of a bar of the motion's
length; findings without frames stay in the list only.
"""

from __future__ import annotations

from dataclasses import dataclass

from motionref.findings import Finding
from motionref.motion import Motion
from motionref.robot.model import KinematicTree
from motionref.validate.physical import CheckLimits, check_motion
from motionref.validate.self_collision import SelfCollisionChecker
from motionref.viz.catalog import Checker

SEVERITY_COLOURS = {"error": "#e03131", "warning": "#f08c00"}
"""CSS colour of a finding by severity."""


def physical_checker(tree: KinematicTree | None = None, self_collision: bool = True) -> Checker:
    """A checker running the physical checks with ``tree`` (the viewer's model) for FK.

    One self-collision checker is built lazily and reused for every motion.
    """
    limits = CheckLimits()
    collisions: list[SelfCollisionChecker] = []

    def check(motion: Motion) -> list[Finding]:
        if self_collision and not collisions:
            collisions.append(SelfCollisionChecker(limits.self_collision_depth))
        checker = collisions[0] if collisions else False
        return check_motion(motion, tree=tree, limits=limits, collisions=checker)

    return check


@dataclass(frozen=True)
class TimelineSpan:
    """One finding on the timeline: ``left`` / ``width`` in percent of the bar."""

    index: int
    """Position of the finding in the motion's list of findings."""
    finding: Finding
    left: float
    width: float
    lane: int = 0
    """Row of the bar: one per finding code, in order of first appearance."""

    @property
    def first_frame(self) -> int:
        assert self.finding.frames is not None
        return int(self.finding.frames[0])

    @property
    def colour(self) -> str:
        return SEVERITY_COLOURS.get(self.finding.severity, "#868e96")


def timeline_spans(findings: list[Finding], frames: int, min_width: float = 0.6) -> list[TimelineSpan]:
    """Spans of the findings with a frame range on a bar of ``frames`` frames (frame f covers
    ``[f, f + 1)``), at least ``min_width`` percent wide so one-frame findings stay clickable.
    Each finding code gets its own lane."""
    if frames <= 0:
        return []
    lanes: dict[str, int] = {}
    spans = []
    for index, finding in enumerate(findings):
        if finding.frames is None:
            continue
        start = min(max(int(finding.frames[0]), 0), frames - 1)
        end = min(max(int(finding.frames[1]), start), frames - 1)
        left = 100.0 * start / frames
        width = max(100.0 * (end - start + 1) / frames, min_width)
        width = min(width, 100.0)
        lane = lanes.setdefault(finding.code, len(lanes))
        spans.append(TimelineSpan(index, finding, min(left, 100.0 - width), width, lane))
    return spans
