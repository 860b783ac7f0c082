"""Load the G1 MuJoCo model and extract the kinematic tree the FK runs on.

`load_model()` returns the bundled model (``assets/g1_29dof.xml``: the SONIC G1 kinematics with
primitive geoms, a floor and a light) or a user MJCF. `KinematicTree.from_model()` turns any
compiled model holding the 29 G1 joints into plain arrays, indexed by IsaacLab body index, so
`motionref.robot.kinematics` works for the bundled and for user models alike.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from motionref import quat
from motionref.errors import InputError
from motionref.robot import g1

if TYPE_CHECKING:  # mujoco takes ~0.3 s to import: imported where a model is built, not by every command
    import mujoco

BUNDLED_MODEL_PATH = Path(__file__).resolve().parent / "assets" / "g1_29dof.xml"
"""The MJCF shipped with motionref (no external files)."""


class ModelError(InputError):
    """A model cannot be loaded or lacks what motionref needs (the 29 G1 hinge joints)."""


# ---- rest rotations as the MJCF writes them ------------------------------------------------------
# MuJoCo normalises every body quaternion when it compiles a model; the deployment stack's FK reads
# the ``quat`` attributes of the MJCF as written (6 digits: off unit length by up to ~1e-6) and uses
# them unnormalised. `load_model` keeps the written values of each model it compiles here, so that
# `KinematicTree.from_model` can give the stack's numbers for any model loaded through it.
_WRITTEN_QUATS: weakref.WeakKeyDictionary[mujoco.MjModel, np.ndarray] = weakref.WeakKeyDictionary()


def _remember_written_quats(model: mujoco.MjModel, spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Record ``model``'s body quaternions as ``spec`` (the parsed MJCF) writes them.

    Only bodies oriented by a plain ``quat`` attribute (not euler / axisangle / xyaxes / zaxis,
    not inside a ``frame``) take the written value; the others keep MuJoCo's compiled one.
    """
    import mujoco  # lazy: see the TYPE_CHECKING import
    written = np.array(model.body_quat, dtype=np.float64)
    for body in spec.bodies:
        if not body.name or body.frame is not None:
            continue
        if body.alt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT:
            continue
        body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body.name)
        if body_id > 0:
            written[body_id] = np.asarray(body.quat, dtype=np.float64)
    written.setflags(write=False)
    _WRITTEN_QUATS[model] = written
    return model


def written_body_quats(model: mujoco.MjModel) -> np.ndarray | None:
    """(nbody, 4) body quaternions of ``model`` as its MJCF writes them (not normalised), or None
    for a model not compiled by `load_model`."""
    return _WRITTEN_QUATS.get(model)


# ---- loading -----------------------------------------------------------------------------------
def _mesh_keys(mesh: mujoco.MjsMesh) -> set[str]:
    """Names a geom may use for this mesh: its name, else (MuJoCo's default) the file's stem."""
    keys = {mesh.name} if mesh.name else set()
    if mesh.file:
        keys.add(Path(mesh.file).stem)
    return keys


def _missing_mesh_files(spec: mujoco.MjSpec) -> list[mujoco.MjsMesh]:
    """The meshes whose files do not exist (relative to the model file and its meshdir)."""
    base = Path(spec.modelfiledir or ".")
    mesh_dir = Path(spec.meshdir or "")
    if not mesh_dir.is_absolute():
        mesh_dir = base / mesh_dir
    missing = []
    for mesh in spec.meshes:
        if not mesh.file:
            continue
        path = Path(mesh.file)
        if not path.is_absolute():
            path = mesh_dir / path
        if not path.exists():
            missing.append(mesh)
    return missing


def _strip_meshes(spec: mujoco.MjSpec, meshes: list[mujoco.MjsMesh]) -> None:
    """Delete these meshes and every geom that uses one of them."""
    import mujoco  # lazy: see the TYPE_CHECKING import
    keys = set().union(*(_mesh_keys(m) for m in meshes))
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH and geom.meshname in keys:
            spec.delete(geom)
    for mesh in meshes:
        spec.delete(mesh)


def check_joints(model: mujoco.MjModel) -> None:
    """Raise `ModelError` unless the model has the 29 G1 joints, as hinges, by MJCF name."""
    import mujoco  # lazy: see the TYPE_CHECKING import
    missing = []
    not_hinge = []
    for name in g1.MJCF_JOINT_NAMES_MUJOCO:
        joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint_id < 0:
            missing.append(name)
        elif model.jnt_type[joint_id] != mujoco.mjtJoint.mjJNT_HINGE:
            not_hinge.append(name)
    if missing:
        raise ModelError(
            f"the model lacks {len(missing)} of the 29 G1 joints: {', '.join(missing)} "
            "(expected MJCF joint names like 'left_hip_pitch_joint')"
        )
    if not_hinge:
        raise ModelError(f"these G1 joints are not hinge joints: {', '.join(not_hinge)}")


def load_model(path: str | Path | None = None) -> mujoco.MjModel:
    """Compile an MJCF: the bundled G1 model by default, else the user file at ``path``.

    A user file is compiled as it is; only when that fails and some of its mesh files are
    missing are the geoms using those meshes (and the meshes) removed and the file compiled again
    (kinematics do not depend on meshes). Raises `ModelError` when the file does not exist, does
    not compile, or lacks one of the 29 G1 joints.
    """
    import mujoco  # lazy: see the TYPE_CHECKING import
    if path is None:
        spec = mujoco.MjSpec.from_file(str(BUNDLED_MODEL_PATH))
        model = spec.compile()
        check_joints(model)
        return _remember_written_quats(model, spec)
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as error:  # mujoco raises ValueError with the parser's message
        raise ModelError(f"cannot load model {path}: {error}") from error
    try:
        model = spec.compile()
    except Exception as error:
        missing = _missing_mesh_files(spec)
        if not missing:
            raise ModelError(f"cannot load model {path}: {error}") from error
        spec = mujoco.MjSpec.from_file(str(path))
        _strip_meshes(spec, _missing_mesh_files(spec))
        try:
            model = spec.compile()
        except Exception as second:
            raise ModelError(f"cannot load model {path} (mesh geoms removed): {second}") from second
    check_joints(model)
    return _remember_written_quats(model, spec)


# ---- kinematic tree ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class KinematicTree:
    """The G1 kinematic tree as plain arrays, indexed by IsaacLab body index (0 = root, 30 bodies).

    Body b > 0 turns about its hinge by the angle in IsaacLab joint column
    ``joint_index_isaaclab[b]`` (= b - 1). Its world pose, as the deployment stack's ``RobotFK``
    computes it::

        pos[b]  = pos[parent] + rotate(quat[parent], offset_pos[b])
        quat[b] = quat[parent] * axis_angle(normalize(rotate(rest_quat[b], joint_axis[b])), angle)
                  * rest_quat[b]

    with the stack's ``quat_rotate`` (``v (2w^2 - 1) + 2w (u x v) + 2u (u . v)``). For unit rest
    quaternions this is MuJoCo's ``quat[parent] * rest_quat[b] * axis_angle(joint_axis[b], angle)``.
    ``rest_quat`` holds the MJCF's ``quat`` attributes as written, unnormalised, like the stack
    (for a model compiled by `load_model`; for another compiled model, MuJoCo's normalised ones:
    ``stack_rest`` tells which), so world quaternions drift off unit length as the stack's do.

    Attributes:
        body_names: link names (the model's).
        parent: (30,) parent body index, -1 for the root.
        offset_pos: (30, 3) body origin in the parent body frame (m); root: zeros.
        rest_quat: (30, 4) body orientation in the parent frame at zero angle (w, x, y, z), as
            the MJCF writes it (see above).
        joint_axis: (30, 3) unit hinge axis in the body frame; root: zeros.
        joint_index_isaaclab: (30,) IsaacLab joint column moving each body, -1 for the root.
        model_body_ids: (30,) body ids in the MuJoCo model the tree came from.
        stack_rest: True when ``rest_quat`` is as written in the MJCF (the stack's numbers),
            False when it is MuJoCo's normalised one (a model not compiled by `load_model`).
    """

    body_names: tuple[str, ...]
    parent: np.ndarray
    offset_pos: np.ndarray
    rest_quat: np.ndarray
    joint_axis: np.ndarray
    joint_index_isaaclab: np.ndarray
    model_body_ids: np.ndarray
    stack_rest: bool = False

    @property
    def num_bodies(self) -> int:
        return len(self.body_names)

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> KinematicTree:
        """Extract the tree from a compiled model holding the 29 G1 hinge joints.

        Rest rotations are the MJCF's as written when ``model`` came from `load_model` (see
        `written_body_quats`), else MuJoCo's normalised ones. Bodies without joints between two G1
        bodies are folded into the child's offset and rest rotation. Raises `ModelError` for a missing joint, a hinge with a non-zero anchor (the
        stack's FK ignores anchors), several joints on one G1 body, or a moving body between the
        root and a G1 body.
        """
        import mujoco  # lazy: see the TYPE_CHECKING import
        check_joints(model)
        joint_ids = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.MJCF_JOINT_NAMES_ISAACLAB
        ]
        body_ids_joint = [int(model.jnt_bodyid[j]) for j in joint_ids]
        for name, joint_id in zip(g1.MJCF_JOINT_NAMES_ISAACLAB, joint_ids, strict=True):
            body = int(model.jnt_bodyid[joint_id])
            if model.body_jntnum[body] != 1:
                raise ModelError(
                    f"body {model.body(body).name!r} of joint {name!r} has "
                    f"{model.body_jntnum[body]} joints; motionref's FK needs exactly one"
                )
            if np.any(np.abs(model.jnt_pos[joint_id]) > 1e-12):
                raise ModelError(
                    f"joint {name!r} has a non-zero anchor {model.jnt_pos[joint_id].tolist()}; "
                    "the deployment stack's FK assumes hinges at the body origin"
                )

        written = written_body_quats(model)
        body_quat = model.body_quat if written is None else written
        root_id = _root_body(model, body_ids_joint)
        body_ids = [root_id, *body_ids_joint]
        index_of = {b: i for i, b in enumerate(body_ids)}
        n = len(body_ids)
        parent = np.full(n, -1, dtype=np.intp)
        offset_pos = np.zeros((n, 3))
        rest_quat = np.tile(quat.IDENTITY, (n, 1))
        joint_axis = np.zeros((n, 3))
        for i in range(1, n):
            body = body_ids[i]
            pos = model.body_pos[body].copy()
            rot = body_quat[body].copy()
            ancestor = int(model.body_parentid[body])
            # Fold bodies without joints (fixed frames) into the offset.
            while ancestor not in index_of:
                if ancestor == 0:
                    raise ModelError(
                        f"body {model.body(body).name!r} is not below the root body "
                        f"{model.body(root_id).name!r}"
                    )
                if model.body_jntnum[ancestor] != 0:
                    raise ModelError(
                        f"body {model.body(ancestor).name!r} between {model.body(body).name!r} and "
                        "its G1 parent has its own joint; not a G1 29-DoF tree"
                    )
                a_pos = model.body_pos[ancestor]
                a_rot = body_quat[ancestor]
                pos = a_pos + quat.rotate(a_rot, pos)
                rot = quat.mul(a_rot, rot)
                ancestor = int(model.body_parentid[ancestor])
            parent[i] = index_of[ancestor]
            offset_pos[i] = pos
            rest_quat[i] = rot
            axis = model.jnt_axis[joint_ids[i - 1]]
            joint_axis[i] = axis / np.linalg.norm(axis)

        joint_index = np.arange(-1, n - 1, dtype=np.intp)
        arrays = [parent, offset_pos, rest_quat, joint_axis, joint_index]
        ids = np.array(body_ids, dtype=np.intp)
        for array in (*arrays, ids):
            array.setflags(write=False)
        names = tuple(model.body(b).name for b in body_ids)
        return cls(names, parent, offset_pos, rest_quat, joint_axis, joint_index, ids, written is not None)

    def topological_order(self) -> list[int]:
        """Body indexes with every parent before its children (root first)."""
        order: list[int] = []
        placed = np.zeros(self.num_bodies, dtype=bool)
        while len(order) < self.num_bodies:
            progressed = False
            for b in range(self.num_bodies):
                if not placed[b] and (self.parent[b] < 0 or placed[self.parent[b]]):
                    order.append(b)
                    placed[b] = True
                    progressed = True
            if not progressed:
                raise ModelError("the kinematic tree has a cycle")
        return order


def _root_body(model: mujoco.MjModel, joint_bodies: list[int]) -> int:
    """The root (pelvis) body: the one holding the free joint, else the one named pelvis."""
    import mujoco  # lazy: see the TYPE_CHECKING import
    free = [
        int(model.jnt_bodyid[j])
        for j in range(model.njnt)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
    ]
    candidates = [b for b in free if _is_ancestor(model, b, joint_bodies)]
    if candidates:
        return candidates[0]
    pelvis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, g1.ROOT_BODY_NAME)
    if pelvis >= 0 and _is_ancestor(model, pelvis, joint_bodies):
        return pelvis
    raise ModelError(
        "cannot find the root body: no body with a free joint (or named 'pelvis') above all 29 joints"
    )


def _is_ancestor(model: mujoco.MjModel, ancestor: int, bodies: list[int]) -> bool:
    for body in bodies:
        b = body
        while b != ancestor and b != 0:
            b = int(model.body_parentid[b])
        if b != ancestor:
            return False
    return True


def tree_distance(model: mujoco.MjModel, a: int, b: int) -> int:
    """Number of parent links between bodies ``a`` and ``b`` of ``model``'s kinematic tree.

    The path goes through their lowest common ancestor: 0 for the same body, 1 for a parent and
    its child, 2 for siblings or a grandparent and its grandchild.
    """

    def chain(x: int) -> list[int]:
        out = [x]
        while x != 0:
            x = int(model.body_parentid[x])
            out.append(x)
        return out

    ca, cb = chain(a), chain(b)
    common = set(ca) & set(cb)
    da = next(i for i, x in enumerate(ca) if x in common)
    db = next(i for i, x in enumerate(cb) if x in common)
    return da + db


@lru_cache(maxsize=1)
def bundled_model() -> mujoco.MjModel:
    """The bundled model, compiled once (do not modify it; call `load_model()` for a copy)."""
    return load_model()


@lru_cache(maxsize=1)
def default_tree() -> KinematicTree:
    """The kinematic tree of the bundled model (the SONIC G1 numbers)."""
    return KinematicTree.from_model(bundled_model())
