"""Triangle meshes of a G1 MuJoCo model, attached to the IsaacLab bodies the kinematics poses.

`robot_meshes` turns the drawable geoms of a compiled `mujoco.MjModel` (primitives of the bundled
model, or the meshes of a user model) into `LinkMesh` es: vertices in the frame of one IsaacLab body
(0 = pelvis .. 29), so a viewer only has to place 30 frames per tick with
`motionref.robot.kinematics.forward_kinematics`. Geoms of fixed bodies (head, logo, hands) are
folded into their moving ancestor. World geoms (the floor) are left out.

Which geoms are drawn: those in MuJoCo's default visible groups 0-2 with a non-zero alpha; on a
body that has visual-only geoms (``contype = conaffinity = 0``), only those, so collision copies
of visual meshes are not drawn twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from motionref import quat
from motionref.robot.model import KinematicTree

VISIBLE_GROUPS = (0, 1, 2)
"""Geom groups a MuJoCo viewer shows by default."""

_SEGMENTS = 24
"""Segments around a round primitive."""


@dataclass(frozen=True, eq=False)
class LinkMesh:
    """Triangles rigidly attached to one IsaacLab body.

    Attributes:
        body: IsaacLab body index (0 = pelvis).
        vertices: (N, 3) float32 positions in the body frame (m).
        faces: (M, 3) uint32 vertex indexes, counter-clockwise seen from outside.
        rgb: colour, 0-255 per channel.
        opacity: 0 (invisible) .. 1 (opaque).
    """

    body: int
    vertices: np.ndarray
    faces: np.ndarray
    rgb: tuple[int, int, int]
    opacity: float = 1.0


# ---- primitives (geom frame) --------------------------------------------------------------------
def lathe(profile: np.ndarray, segments: int = _SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Revolve a (K, 2) profile of (radius, z) rows, top to bottom, about the z axis.

    Returns (K * segments, 3) vertices and the faces between consecutive rings, oriented outward.
    Repeat a profile row to get a sharp edge (the rings do not share vertices then).
    """
    profile = np.asarray(profile, dtype=np.float64)
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    rho, z = profile[:, 0:1], profile[:, 1:2]
    vertices = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.broadcast_to(z, rho.shape[:1] + phi.shape)], axis=-1)
    k = np.arange(len(profile) - 1)[:, None]
    j = np.arange(segments)[None, :]
    a = k * segments + j
    b = (k + 1) * segments + j
    c = (k + 1) * segments + (j + 1) % segments
    d = k * segments + (j + 1) % segments
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return vertices.reshape(-1, 3), faces


def sphere(radius: float, segments: int = _SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere about the origin."""
    theta = np.linspace(0.0, np.pi, segments // 2 + 1)
    return lathe(np.stack([radius * np.sin(theta), radius * np.cos(theta)], -1), segments)


def capsule(radius: float, half_length: float, segments: int = _SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along z: a cylinder of ``2 half_length`` between two hemispheres."""
    theta = np.linspace(0.0, np.pi / 2.0, segments // 4 + 1)
    top = np.stack([radius * np.sin(theta), half_length + radius * np.cos(theta)], -1)
    bottom = np.stack([radius * np.cos(theta), -half_length - radius * np.sin(theta)], -1)
    return lathe(np.concatenate([top, bottom]), segments)


def cylinder(radius: float, half_length: float, segments: int = _SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder along z with flat caps."""
    h, r = half_length, radius
    return lathe(np.array([[0.0, h], [r, h], [r, h], [r, -h], [r, -h], [0.0, -h]]), segments)


def box(half_sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box about the origin (4 vertices per face, for flat shading)."""
    hx, hy, hz = (float(v) for v in half_sizes)
    corners = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    # corner index = 4 * (x > 0) + 2 * (y > 0) + (z > 0); each quad counter-clockwise from outside
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    vertices = np.concatenate([corners[list(q)] for q in quads])
    base = np.arange(0, 24, 4)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return vertices, faces


def geom_triangles(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices (geom frame) and faces of one geom; None for a type that is not drawn (plane...)."""
    kind = int(model.geom_type[geom])
    size = model.geom_size[geom]
    types = mujoco.mjtGeom
    if kind == types.mjGEOM_SPHERE:
        return sphere(float(size[0]))
    if kind == types.mjGEOM_CAPSULE:
        return capsule(float(size[0]), float(size[1]))
    if kind == types.mjGEOM_CYLINDER:
        return cylinder(float(size[0]), float(size[1]))
    if kind == types.mjGEOM_BOX:
        return box(size)
    if kind == types.mjGEOM_ELLIPSOID:
        vertices, faces = sphere(1.0)
        return vertices * size[None, :3], faces
    if kind == types.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        if mesh < 0:
            return None
        v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        return np.array(model.mesh_vert[v0 : v0 + nv], dtype=np.float64), np.array(model.mesh_face[f0 : f0 + nf])
    return None


# ---- the robot ----------------------------------------------------------------------------------
def _geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    material = int(model.geom_matid[geom])
    return np.array(model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom], dtype=np.float64)


def _drawn_geoms(model: mujoco.MjModel) -> list[int]:
    """Geoms to draw (see the module docstring)."""
    candidates = [
        g for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) != 0 and int(model.geom_group[g]) in VISIBLE_GROUPS
        and _geom_rgba(model, g)[3] > 0.0 and geom_kind_drawn(int(model.geom_type[g]))
    ]
    visual_bodies = {int(model.geom_bodyid[g]) for g in candidates
                     if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0}
    return [g for g in candidates
            if int(model.geom_bodyid[g]) not in visual_bodies
            or (model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0)]


def geom_kind_drawn(kind: int) -> bool:
    """Whether geoms of this `mujoco.mjtGeom` type are turned into triangles."""
    t = mujoco.mjtGeom
    return kind in (t.mjGEOM_SPHERE, t.mjGEOM_CAPSULE, t.mjGEOM_CYLINDER, t.mjGEOM_BOX,
                    t.mjGEOM_ELLIPSOID, t.mjGEOM_MESH)


def _pose_in_tree_body(model: mujoco.MjModel, geom: int, index_of: dict[int, int]) -> tuple[int, np.ndarray, np.ndarray] | None:
    """(IsaacLab body, position, orientation) of a geom in its nearest moving ancestor's frame."""
    body = int(model.geom_bodyid[geom])
    pos = np.array(model.geom_pos[geom], dtype=np.float64)
    rot = np.array(model.geom_quat[geom], dtype=np.float64)
    while body not in index_of:
        if body == 0:
            return None
        pos = model.body_pos[body] + quat.rotate(model.body_quat[body], pos)
        rot = quat.mul(model.body_quat[body], rot)
        body = int(model.body_parentid[body])
    return index_of[body], pos, quat.normalize(rot)


def robot_meshes(model: mujoco.MjModel, tree: KinematicTree) -> list[LinkMesh]:
    """The drawable geoms of ``model`` as `LinkMesh` es in IsaacLab body frames.

    Geoms of one body with the same colour are merged into one mesh. ``tree`` must come from
    ``model`` (`KinematicTree.from_model`) so the body frames match.
    """
    index_of = {int(b): i for i, b in enumerate(tree.model_body_ids)}
    groups: dict[tuple[int, tuple[int, int, int], float], list[tuple[np.ndarray, np.ndarray]]] = {}
    for geom in _drawn_geoms(model):
        placed = _pose_in_tree_body(model, geom, index_of)
        triangles = geom_triangles(model, geom)
        if placed is None or triangles is None:
            continue
        body, pos, rot = placed
        vertices, faces = triangles
        vertices = pos + quat.rotate(np.broadcast_to(rot, vertices.shape[:1] + (4,)), vertices)
        rgba = _geom_rgba(model, geom)
        rgb = tuple(int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba[:3])
        key = (body, rgb, round(float(rgba[3]), 3))
        groups.setdefault(key, []).append((vertices, faces))  # type: ignore[arg-type]
    meshes = []
    for (body, rgb, opacity), parts in sorted(groups.items(), key=lambda item: item[0][0]):
        offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
        vertices = np.concatenate([v for v, _ in parts]).astype(np.float32)
        faces = np.concatenate([f + o for (_, f), o in zip(parts, offsets, strict=True)]).astype(np.uint32)
        meshes.append(LinkMesh(body, vertices, faces, rgb, opacity))
    return meshes
