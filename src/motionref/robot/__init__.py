"""The Unitree G1 (29 DoF) model and kinematics.

- `motionref.robot.g1`: joint orders and index arrays, limits, bodies and body sets, gains,
  default pose (no MuJoCo import).
- `motionref.robot.model`: `load_model` (bundled MJCF or a user file), `KinematicTree`.
- `motionref.robot.kinematics`: forward kinematics, the stack's velocities, resampling,
  `recompute_bodies`, `motion_from_root_and_joints`.
- ``assets/g1_29dof.xml`` is written by the development tool ``tools/build_model.py`` (not installed).
"""
