"""CMU-style BVH files start with the skeleton's rest T-pose frame: it is detected, dropped and
said so, so the retarget does not start in the T-pose and snap, and its step bound is the clip's."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from motionref.retarget import read_human, retarget_clip
from motionref.retarget.bvh import ROTATION_CHANNELS, read_bvh, rest_first_frame, write_bvh
from motionref.validate.physical import check_motion
from tests.conftest import shared_path

BANDAI = ("fixtures", "real", "bvh", "bandai_dataset-1_walk_normal_001.bvh")
LAFAN = ("fixtures", "real", "bvh", "lafan1_dance1_subject2_10frames.bvh")


def _with_rest_frame(tmp_path: Path, frames: int = 60) -> tuple[Path, Path]:
    """The first ``frames`` of the Bandai walk, and the same with a CMU-style T-pose frame 0."""
    clip = read_bvh(shared_path(*BANDAI))
    clip = replace(clip, values=clip.values[:frames])
    rest = clip.values[0].copy()
    for index, joint in enumerate(clip.joints):
        start = int(clip.channel_start[index])
        for k, channel in enumerate(joint.channels):
            if channel in ROTATION_CHANNELS:
                rest[start + k] = 0.0
    plain, tpose = tmp_path / "walk.bvh", tmp_path / "walk_tpose.bvh"
    write_bvh(clip, plain)
    write_bvh(replace(clip, values=np.vstack([rest, clip.values])), tpose)
    return plain, tpose


def test_a_rest_first_frame_is_dropped_and_said(tmp_path):
    plain, tpose = _with_rest_frame(tmp_path)
    a, b = read_human(plain), read_human(tpose)
    assert "rest_frame" not in a.info
    assert b.info["rest_frame"].startswith("frame 0 dropped: the skeleton's rest pose")
    assert b.frames == a.frames
    assert np.allclose(b.points, a.points, atol=1e-6)


@pytest.mark.parametrize("parts", [BANDAI, LAFAN])
def test_real_clips_have_no_rest_frame(parts):
    assert rest_first_frame(read_bvh(shared_path(*parts))) is None


def test_the_retarget_does_not_snap_from_the_t_pose(tmp_path):
    plain, tpose = _with_rest_frame(tmp_path, frames=45)
    a, b = retarget_clip(plain), retarget_clip(tpose)
    assert b.motion.frames == a.motion.frames
    assert b.quality.joint_step_bound_rad == pytest.approx(a.quality.joint_step_bound_rad)
    assert not [f for f in check_motion(b.motion) if f.code == "joint_jump"]
    assert b.quality.max_joint_step_rad == pytest.approx(a.quality.max_joint_step_rad, abs=1e-6)


def test_cmu_units_read_as_the_cmu_unit_not_decimetres():
    from motionref.retarget.bvh import length_unit

    name, scale = length_unit(14.8)  # a cgspeed CMU leg, hip to ankle, in file units
    assert name.startswith("CMU unit") and 0.8 < 14.8 * scale < 0.9
    assert length_unit(8.5)[0] == "dm" and length_unit(85)[0] == "cm" and length_unit(33.5)[0] == "inch"
