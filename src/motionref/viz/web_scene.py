"""The 3D scene of the browser viewer: the robots, the overlays and the cameras, on a viser server.

`RobotScene` owns every scene node `motionref.viz.web.WebViewer` draws: the floor grid, one or two
robots (a frame per IsaacLab body with the `LinkMesh` es under it), the root paths, the foot
contact discs, and the red colouring of links whose joint is beyond its limit. It also keeps each
page's camera on the robot when following. It draws what it is given (a `PreparedMotion` and a
frame) and holds no playback state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from motionref.viz.geometry import LinkMesh, cylinder
from motionref.viz.overlays import PreparedMotion, path_segments

ROBOT_PATH_RGB = (30, 110, 220)
COMPARE_RGB = (240, 140, 40)
"""The compare robot and its path."""
COMPARE_OPACITY = 0.55
LIMIT_RGB = (230, 30, 30)
"""Links whose joint is beyond its limit."""
CONTACT_RGB = (40, 190, 70)
CONTACT_RADIUS = 0.11
"""m: the disc drawn under a foot on the floor (a G1 foot is about 0.2 m long)."""
PATH_THICKNESS = 0.015
"""m: width of the root path line."""
CAMERA_OFFSET = np.array([2.0, -2.2, 0.45])
"""Initial camera position relative to the point it looks at (m)."""
LOOK_HEIGHT = 0.75
"""Height of the camera's target above the root's floor point (m)."""


def follow_offset(position: np.ndarray, look_at: np.ndarray, remembered: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """The camera offset (position - look-at point) to keep when following.

    ``position`` / ``look_at`` are the page's last camera report, ``remembered`` the (offset,
    target) set last. A report showing the last target is the page's own orbit, so its offset
    wins; an older report (it still looks where the camera was) keeps the remembered offset.
    """
    if remembered is None or np.linalg.norm(look_at - remembered[1]) < 1e-3:
        return position - look_at
    return remembered[0]


@dataclass
class RobotNodes:
    """The scene nodes of one robot: a frame per IsaacLab body and the meshes under them."""

    frames: list[Any]
    meshes: list[tuple[int, Any, tuple[int, int, int]]]
    """(IsaacLab body, mesh handle, base colour)."""

    def set_visible(self, visible: bool) -> None:
        for frame in self.frames:
            frame.visible = visible

    def pose(self, body_pos: np.ndarray, body_quat: np.ndarray) -> None:
        """Place every body frame: (B, 3) positions and (B, 4) orientations (w, x, y, z)."""
        for b, frame in enumerate(self.frames):
            frame.position = body_pos[b]
            frame.wxyz = body_quat[b]


class RobotScene:
    """The scene of one viewer (see the module docstring). Call from one thread at a time."""

    def __init__(self, server: viser.ViserServer, meshes: list[LinkMesh], bodies: int, compare: bool) -> None:
        """Add the floor, the robot (and, with ``compare``, the hidden compare robot) and the
        contact discs to ``server``'s scene."""
        self.server = server
        scene = server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/floor", width=20.0, height=20.0, plane="xy", cell_size=0.5, section_size=1.0,
                       cell_color=(210, 214, 220), section_color=(150, 156, 166), infinite_grid=True)
        self.aim_initial_camera(np.zeros(3))
        self.robot = self._add_robot("/robot", meshes, bodies, None, None)
        self.compare_robot = RobotNodes([], [])
        if compare:
            self.compare_robot = self._add_robot("/compare", meshes, bodies, COMPARE_RGB, COMPARE_OPACITY)
            self.compare_robot.set_visible(False)
        vertices, faces = cylinder(CONTACT_RADIUS, 0.002)
        self.contact_markers = [
            scene.add_mesh_simple(f"/overlays/contact_{side}", vertices.astype(np.float32), faces.astype(np.uint32),
                                  color=CONTACT_RGB, opacity=0.9, cast_shadow=False, visible=False)
            for side in ("left", "right")
        ]
        self.paths: dict[str, Any] = {}
        self.violating: frozenset[int] = frozenset()
        self.camera_offsets: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        """Per client: (camera position - look-at point, last target set)."""

    def _add_robot(self, root: str, meshes: list[LinkMesh], bodies: int, rgb: tuple[int, int, int] | None,
                   opacity: float | None) -> RobotNodes:
        scene = self.server.scene
        frames = [scene.add_frame(f"{root}/b{b:02d}", show_axes=False) for b in range(bodies)]
        handles = []
        for k, mesh in enumerate(meshes):
            colour = rgb or mesh.rgb
            alpha = opacity if opacity is not None else (None if mesh.opacity >= 1.0 else mesh.opacity)
            handle = scene.add_mesh_simple(f"{root}/b{mesh.body:02d}/m{k}", mesh.vertices, mesh.faces,
                                           color=colour, opacity=alpha, cast_shadow=opacity is None)
            handles.append((mesh.body, handle, colour))
        return RobotNodes(frames, handles)

    # ---- a new motion ---------------------------------------------------------------------------
    def show_motion(self, prepared: PreparedMotion | None, compare: PreparedMotion | None,
                    show_path: bool, show_compare: bool) -> None:
        """Switch to a motion (None: nothing playable, the robot is hidden): paths, visibility,
        link colours reset; the initial camera moves to its start."""
        for _body, handle, colour in self.robot.meshes:
            handle.color = colour
        self.violating = frozenset()
        self.robot.set_visible(prepared is not None)
        self.compare_robot.set_visible(compare is not None and show_compare)
        self._set_path("robot", prepared, ROBOT_PATH_RGB, show_path)
        self._set_path("compare", compare, COMPARE_RGB, show_path and show_compare)
        if prepared is None:
            for marker in self.contact_markers:
                marker.visible = False
        else:
            self.aim_initial_camera(prepared.body_pos[0, 0])

    def _set_path(self, key: str, prepared: PreparedMotion | None, rgb: tuple[int, int, int], visible: bool) -> None:
        old = self.paths.pop(key, None)
        if old is not None:
            old.remove()
        segments = path_segments(prepared.path) if prepared is not None else np.zeros((0, 2, 3))
        if len(segments):
            self.paths[key] = self.server.scene.add_line_segments(
                f"/overlays/path_{key}", segments.astype(np.float32), rgb, thickness=PATH_THICKNESS, visible=visible)

    def set_path_visibility(self, show_path: bool, show_compare: bool) -> None:
        if "robot" in self.paths:
            self.paths["robot"].visible = show_path
        if "compare" in self.paths:
            self.paths["compare"].visible = show_path and show_compare

    # ---- one frame ------------------------------------------------------------------------------
    def draw(self, prepared: PreparedMotion, frame: int, compare: PreparedMotion | None, *,
             contacts: bool, limits: bool, show_compare: bool) -> None:
        """Pose the robot(s) at ``frame`` (the compare motion holds its last frame past its end)
        and update the contact discs and the limit colours."""
        f = min(frame, prepared.frames - 1)
        self.robot.pose(prepared.body_pos[f], prepared.body_quat[f])
        self._draw_contacts(prepared, f, contacts)
        self._draw_limits(prepared.violating_bodies(f) if limits else frozenset())
        if compare is not None:
            self.compare_robot.set_visible(show_compare)
            c = min(frame, compare.frames - 1)
            self.compare_robot.pose(compare.body_pos[c], compare.body_quat[c])

    def _draw_contacts(self, prepared: PreparedMotion, frame: int, show: bool) -> None:
        feet = prepared.foot_positions(frame)
        for side, marker in enumerate(self.contact_markers):
            on = show and bool(prepared.contacts[frame, side])
            if on:
                marker.position = (float(feet[side, 0]), float(feet[side, 1]), 0.002)
            if marker.visible != on:
                marker.visible = on

    def _draw_limits(self, violating: frozenset[int]) -> None:
        if violating == self.violating:
            return
        changed = violating ^ self.violating
        for body, handle, colour in self.robot.meshes:
            if body in changed:
                handle.color = LIMIT_RGB if body in violating else colour
        self.violating = violating

    # ---- cameras --------------------------------------------------------------------------------
    def aim_initial_camera(self, root: np.ndarray) -> None:
        """Where a new page's camera starts, and where "reset view" returns: at ``root``."""
        target = np.array([root[0], root[1], LOOK_HEIGHT])
        self.server.initial_camera.position = tuple(target + CAMERA_OFFSET)
        self.server.initial_camera.look_at = tuple(target)

    def follow(self, root: np.ndarray, clients: list[Any] | None = None) -> None:
        """Aim each page's camera (or those of ``clients``) at ``root``, at the orbit offset its
        user chose (`follow_offset`: camera reports arrive late)."""
        target = np.array([root[0], root[1], LOOK_HEIGHT])
        for client in clients if clients is not None else self.server.get_clients().values():
            camera = client.camera
            look_at, position = np.asarray(camera.look_at), np.asarray(camera.position)
            offset = follow_offset(position, look_at, self.camera_offsets.get(client.client_id))
            self.camera_offsets[client.client_id] = (offset, target)
            if np.linalg.norm(look_at - target) < 1e-3:
                continue
            with client.atomic():  # position first: the page pans its target along with it
                camera.position = target + offset
                camera.look_at = target

    def client_connected(self, client: Any, root: np.ndarray | None) -> None:
        """A new page: start from the initial offset (its first camera report can predate the
        initial camera) and aim at ``root``."""
        self.camera_offsets[client.client_id] = (CAMERA_OFFSET.copy(), np.full(3, np.nan))
        if root is not None:
            self.follow(root, [client])

    def client_disconnected(self, client: Any) -> None:
        self.camera_offsets.pop(client.client_id, None)
