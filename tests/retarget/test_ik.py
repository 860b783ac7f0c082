"""The IK's own pieces against what they stand for: the bounds form of mink's box limits, the
closed-form floor limit against mink's collision limit, the bone task's Jacobian against finite
differences, the strided straight-joint search against trying every angle, the hips' range."""

from __future__ import annotations

import math

import mink
import mujoco
import numpy as np
import pytest
import qpsolvers

from motionref.retarget import ik
from motionref.retarget.targets import key_bodies


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return ik.ik_model()


def _configuration(model: mujoco.MjModel, seed: int) -> mink.Configuration:
    """A random pose inside the joint ranges, the pelvis at 0.8 m."""
    rng = np.random.default_rng(seed)
    q = model.qpos0.copy()
    q[2] = 0.8
    low, high = model.jnt_range[1:, 0], model.jnt_range[1:, 1]
    q[7:] = low + (high - low) * rng.uniform(0.3, 0.7, size=low.shape)
    configuration = mink.Configuration(model)
    configuration.update(q)
    return configuration


def test_box_bounds_give_the_qp_of_mink_inequalities(model):
    configuration = _configuration(model, 0)
    task = mink.PostureTask(model=model, cost=1.0)
    task.set_target(model.qpos0)
    dt = 0.01
    box = [mink.ConfigurationLimit(model=model), mink.VelocityLimit(model, {"left_knee_joint": 0.5})]
    bounds = ik.BoxBounds(box, model.nv, steady=(box[1],))
    as_rows = qpsolvers.solve_problem(mink.build_ik(configuration, [task], dt, 1e-3, limits=box), solver="daqp")
    problem = mink.build_ik(configuration, [task], dt, 1e-3, limits=[])
    problem.lb, problem.ub = bounds(configuration, dt)
    as_bounds = qpsolvers.solve_problem(problem, solver="daqp")
    assert as_rows.found and as_bounds.found
    np.testing.assert_allclose(as_bounds.x, as_rows.x, atol=1e-9)
    knee = model.jnt_dofadr[model.joint("left_knee_joint").id]
    assert abs(as_bounds.x[knee]) <= 0.5 * dt + 1e-12  # the velocity bound holds
    np.testing.assert_array_equal(bounds(configuration, dt)[1], problem.ub)  # kept per dt: the same


def test_floor_limit_rows_are_mink_collision_rows(model):
    feet, floor = ik._foot_geoms(model), ik._floor_geoms(model)
    mine = ik.FloorLimit(model, feet, floor, gain=0.85, minimum_distance=0.0, detection_distance=0.3)
    theirs = mink.CollisionAvoidanceLimit(model=model, geom_pairs=[(feet, floor)], gain=0.85,
                                          minimum_distance_from_collisions=0.0, collision_detection_distance=0.3)
    spheres = np.array(feet)
    for seed in range(5):
        # near the zero pose, the lowest foot sphere from 2 cm into the floor to 10 cm above it
        rng = np.random.default_rng(seed)
        q = model.qpos0.copy()
        q[7:] += rng.uniform(-0.2, 0.2, size=model.nq - 7)
        q[7:] = np.clip(q[7:], model.jnt_range[1:, 0], model.jnt_range[1:, 1])
        configuration = mink.Configuration(model)
        configuration.update(q)
        lowest = np.min(configuration.data.geom_xpos[spheres, 2] - model.geom_size[spheres, 0])
        q[2] += rng.uniform(-0.02, 0.1) - lowest
        configuration.update(q)
        a = mine.compute_qp_inequalities(configuration, 0.5)
        G, h = theirs.compute_qp_inequalities(configuration, 0.5)
        near = np.isfinite(h)
        assert a.G is not None and a.G.shape[0] == int(near.sum())
        # the same rows, in any order
        key = np.lexsort(a.G.T)
        other = np.lexsort(G[near].T)
        np.testing.assert_allclose(a.G[key], G[near][other], atol=1e-9)
        np.testing.assert_allclose(a.h[key], h[near][other], atol=1e-9)


def test_bone_task_jacobian_is_the_derivative_of_its_error(model):
    bodies = key_bodies(model)
    bones = [(bodies["left_hip"], bodies["left_knee"]), (bodies["right_shoulder"], bodies["right_elbow"]),
             (bodies["right_elbow"], bodies["right_wrist"])]
    task = ik.BoneTask(model, bones, [10.0, 10.0, 10.0])
    task.set_target(np.full((3, 3), 0.1))
    configuration = _configuration(model, 3)
    error, jacobian = task.compute_error(configuration), task.compute_jacobian(configuration)
    step = 1e-6
    for dof in range(model.nv):
        v = np.zeros(model.nv)
        v[dof] = step
        q = configuration.q.copy()
        mujoco.mj_integratePos(model, q, v, 1.0)
        moved = mink.Configuration(model)
        moved.update(q)
        np.testing.assert_allclose((task.compute_error(moved) - error) / step, jacobian[:, dof], atol=1e-5)
    weighted_jacobian, weighted_error, mu = task.compute_qp_residual(configuration)
    np.testing.assert_allclose(weighted_error, -10.0 * error)
    np.testing.assert_allclose(weighted_jacobian, 10.0 * jacobian)
    assert mu == pytest.approx(float(weighted_error @ weighted_error))


@pytest.mark.parametrize("joint", ["left_knee_joint", "right_elbow_joint"])
def test_straight_joint_search_is_the_full_scan(model, joint):
    data = mujoco.MjData(model)
    side, kind = joint.split("_")[:2]
    names = ("hip", "knee", "ankle") if kind == "knee" else ("shoulder", "elbow", "wrist")
    a, b, c = (key_bodies(model)[f"{side}_{n}"] for n in names)
    address = model.jnt_qposadr[model.joint(joint).id]
    best, best_angle = None, math.inf
    for q in np.linspace(*model.jnt_range[model.joint(joint).id], ik.STRAIGHT_GRID):
        data.qpos[:] = model.qpos0
        data.qpos[address] = q
        mujoco.mj_kinematics(model, data)
        upper, lower = data.xpos[b] - data.xpos[a], data.xpos[c] - data.xpos[b]
        angle = math.acos(float(np.clip(upper @ lower / np.linalg.norm(upper) / np.linalg.norm(lower), -1, 1)))
        if angle < best_angle:
            best, best_angle = float(q), angle
    assert ik.straight_joint_angle(model, joint) == best


def test_the_hips_turn_within_their_range(model):
    for side in ("left", "right"):
        for turn in ("yaw", "roll"):
            low, high = model.jnt_range[model.joint(f"{side}_hip_{turn}_joint").id]
            assert -ik.HIP_TURN_RANGE <= low < high <= ik.HIP_TURN_RANGE
