"""The browser viewer (``motionref serve``): a dataset on the G1 in a web page, on viser.

`WebViewer` serves one dataset: the G1 (the bundled primitive model or the user's MJCF, meshes
included) on a floor grid, following the current motion at 50 Hz real time. The page's panel holds
the motion list (search; name, frames, duration, check status; invalid motions with their
validation error), the playback controls (play/pause, frame slider, step, speed 0.25x-2x, loop,
camera follow) and the overlays (root path on the floor, foot contact markers, links of joints
beyond their limits in red; with ``--check`` the findings as a coloured timeline under the slider,
a click jumps to the first frame of a finding). ``--compare`` shows the motion of the same name of
a second dataset on a second, orange robot.

Keys (those of the desktop viewer, `motionref.viz.viewer`): Space play/pause, R restart, ``,`` /
``.`` step one frame back / forward, ``-`` / ``=`` previous / next motion (of the list as
searched); and ``[`` / ``]`` slower / faster. Keys are ignored while typing in a text field.

Serving only reads: motions are listed without parsing them (`MotionCatalog`), validated when
opened or by a low-priority background thread, and nothing under a dataset is ever written. The
server binds to loopback unless told otherwise.
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

try:
    import viser
except ImportError as _error:  # pragma: no cover - exercised only without the [web] extra
    raise ImportError(
        "the browser viewer needs viser: pip install viser"
    ) from _error

from motionref.findings import Finding, format_frames
from motionref.motion import FPS
from motionref.robot.model import KinematicTree, load_model
from motionref.viz.catalog import Checker, MotionCatalog, MotionEntry, MotionUnplayable
from motionref.viz.checks import physical_checker, timeline_spans
from motionref.viz.geometry import LinkMesh, robot_meshes
from motionref.viz.overlays import PreparedMotion, prepare_motion
from motionref.viz.page import (
    current_row_html,
    finding_button_label,
    motion_table_html,
    timeline_html,
)
from motionref.viz.playback import MAX_SPEED, MIN_SPEED, PlaybackState
from motionref.viz.web_scene import RobotScene

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080

MAX_LISTED = 1000
"""Motions the table and the dropdown show at a time (the first matches of the search, the
current one always among them); a larger library is paged by the search field, so the page and
the server hold a page of it, not the library."""
MAX_FINDING_BUTTONS = 30
"""Findings listed as buttons (the rest are summarized)."""
LIST_REFRESH_SECONDS = 1.0
"""Shortest interval between two redraws of the motion list while statuses change."""
PLAYHEAD_SECONDS = 0.2
"""Shortest interval between two timeline playhead redraws while playing."""
WIDGET_SECONDS = 0.1
"""Shortest interval between two frame counter / slider updates while playing (the robot itself
moves at 50 Hz; redrawing panel widgets 50 times a second only loads the browser)."""
FOLLOW_SECONDS = 0.04
"""Shortest interval between two camera moves when following."""
BACKGROUND_PAUSE_SECONDS = 0.002
"""Pause of the background validator between motions (keeps playback and switches responsive)."""

_NO_MATCH = "— no motion matches —"

KEY_HELP = ("**Space** play/pause · **R** restart · **,** **.** step frame · **-** **=** previous/next "
            "motion · **[** **]** slower/faster")
"""The page's key help (Markdown)."""


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and the addresses of 127.0.0.0/8 and ::1."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_bindable(host: str) -> None:
    """Raise `OSError` (with the reason) unless a TCP server can bind to ``host`` on this machine."""
    try:
        with socket.create_server((host.strip("[]"), 0), family=socket.AF_INET6 if ":" in host else socket.AF_INET):
            pass
    except OSError as error:
        raise OSError(f"cannot serve on {host}: {error.strerror or error}") from error


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Swallow viser's own banner and status prints (the viewer prints its own)."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


class WebViewer:
    """A viser server showing one dataset (see the module docstring).

    Create it, `start` it, open the printed URL; `stop` ends it. The methods named after controls
    (`select`, `toggle`, `seek`...) are what the page's widgets and keys call, and can be called
    from Python as well.
    """

    def __init__(
        self,
        dataset: str | Path,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        model: str | Path | None = None,
        check: bool | Checker = False,
        compare: str | Path | None = None,
    ) -> None:
        """Load the model and list the dataset(s); nothing is served before `start`.

        Args:
            dataset: the dataset folder (one motion per subfolder).
            host: address to bind (loopback by default).
            port: TCP port (0 = any free port; a busy port moves to the next free one).
            model: a G1 MJCF to draw and pose (default: the bundled primitive model).
            check: True to run the physical checks (``motionref check``) on every valid motion,
                or a checker function giving the findings of a `Motion`.
            compare: a second dataset; its motion of the same name is shown on a second robot.
        """
        self.host = host
        self.requested_port = port
        self.model = load_model(model)
        self.tree = KinematicTree.from_model(self.model)
        self.link_meshes: list[LinkMesh] = robot_meshes(self.model, self.tree)
        checker: Checker | None
        if check is True:
            checker = physical_checker(self.tree)
        else:
            checker = check or None
        self.checking = checker is not None
        started = time.perf_counter()
        self.catalog = MotionCatalog(dataset, checker)
        self.list_seconds = time.perf_counter() - started
        """Seconds taken to list the dataset."""
        self.compare_catalog = MotionCatalog(compare) if compare is not None else None
        self.state = PlaybackState()
        self.current: str | None = None
        self.prepared: PreparedMotion | None = None
        self.compare_prepared: PreparedMotion | None = None
        self.findings: list[Finding] = []
        self.last_switch_seconds: float | None = None
        """Seconds the last `select` took (validate, load, FK, scene update)."""
        self.server: viser.ViserServer | None = None
        self._lock = threading.RLock()
        self._select_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._query = ""
        self._label_to_name: dict[str, str] = {}
        self._list_version = -1
        self._list_drawn_at = 0.0
        self._playhead_drawn_at = 0.0
        self._widgets_drawn_at = 0.0
        self._followed_at = 0.0
        self._finding_buttons: list[Any] = []
        self._finding_labels: dict[int, str] = {}
        self._show_path = True
        self._show_contacts = True
        self._show_limits = True
        self._show_compare = True
        self._follow = True
        self._play_shows_pause = False

    # ---- lifecycle ------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port actually bound (after `start`)."""
        assert self.server is not None, "not started"
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        host = self.host if self.host not in ("0.0.0.0", "::", "") else "127.0.0.1"
        if ":" in host and not host.startswith("["):
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    def start(self) -> WebViewer:
        """Bind the server, build the scene and the panel, open the first playable motion, start
        the playback clock and the background validator."""
        check_bindable(self.host)
        with _quiet():
            self.server = viser.ViserServer(host=self.host, port=self.requested_port, verbose=False)
        self._build_panel()  # first: the page shows the list before the meshes arrive
        self.scene = RobotScene(self._server, self.link_meshes, self.tree.num_bodies, self.compare_catalog is not None)
        self._server.on_client_connect(self._client_connected)
        self._server.on_client_disconnect(self.scene.client_disconnected)
        self._open_first()
        for target, name in ((self._clock, "motionref-clock"), (self._validate_in_background, "motionref-validate")):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def stop(self) -> None:
        """Stop the threads and the server."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        if self.server is not None:
            with _quiet():
                self.server.stop()

    def wait(self) -> None:
        """Block until Ctrl-C (or `stop` from another thread)."""
        try:
            while not self._stop.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass

    # ---- panel ----------------------------------------------------------------------------------
    def _build_panel(self) -> None:
        gui = self._server.gui
        gui.configure_theme(control_width="large", show_share_button=False, dark_mode=False)
        name = self.catalog.dataset.name or str(self.catalog.dataset)
        compare = f" · compare: `{self.compare_catalog.dataset.name}` (orange)" if self.compare_catalog else ""
        gui.add_markdown(f"**motionref** · `{name}` · {len(self.catalog)} motions{compare}")
        with gui.add_folder("Motions"):
            self._search = gui.add_text("Search", initial_value="", hint="Filter by name or status (ok, invalid, error, warning, pending)")
            self._dropdown = gui.add_dropdown("Motion", options=(_NO_MATCH,), initial_value=_NO_MATCH, hint="The motions matching the search (type here to narrow down); keys - and = pick the previous / next one")
            self._open = gui.add_text("Open", initial_value="", hint="Type a motion's exact name, or click its row below")
            self._counts = gui.add_markdown("")
            self._highlight = gui.add_html("")
            self._table = gui.add_html("")
        with gui.add_folder("Playback"):
            self._counter = gui.add_markdown("no motion")
            self._slider = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0, disabled=True)
            self._timeline = gui.add_html("", visible=self.checking)
            self._play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, hint="Space")
            self._steps = gui.add_button_group("Step", ("Restart", "◀ Back", "Forward ▶"), hint="R , .")
            self._speed = gui.add_slider("Speed", min=MIN_SPEED, max=MAX_SPEED, step=0.25, initial_value=1.0, hint="[ ]")
            self._loop = gui.add_checkbox("Loop", initial_value=self.state.loop)
            self._follow_box = gui.add_checkbox("Follow camera", initial_value=self._follow)
        with gui.add_folder("Overlays"):
            self._path_box = gui.add_checkbox("Root path", initial_value=True)
            self._contact_box = gui.add_checkbox("Foot contacts", initial_value=True)
            self._limit_box = gui.add_checkbox("Joint limits (red links)", initial_value=True)
            self._compare_box = gui.add_checkbox("Compare robot", initial_value=True, visible=self.compare_catalog is not None)
        self._findings_folder = gui.add_folder("Findings", visible=self.checking)
        with self._findings_folder:
            self._findings_note = gui.add_markdown("")
        with gui.add_folder("Motion"):
            self._info = gui.add_markdown("")
        gui.add_markdown(f"Keys: {KEY_HELP}")
        self._connect_panel()
        self._connect_keys()
        self._refresh_list(force=True)

    def _connect_panel(self) -> None:
        def user(event: Any) -> bool:
            return event.client is not None  # programmatic updates come without a client

        self._search.on_update(lambda e: user(e) and self._set_query(self._search.value))
        self._dropdown.on_update(lambda e: user(e) and self._pick(self._dropdown.value))
        self._open.on_update(lambda e: user(e) and self._open_typed(self._open.value))
        self._slider.on_update(lambda e: user(e) and self.seek(int(self._slider.value)))
        self._play.on_click(lambda _: self.toggle())
        self._steps.on_click(lambda e: self._step_button(str(e.target.value)))
        self._speed.on_update(lambda e: user(e) and self.set_speed(float(self._speed.value)))
        self._loop.on_update(lambda e: user(e) and self.set_loop(bool(self._loop.value)))
        self._follow_box.on_update(lambda e: user(e) and self._set_flag("_follow", self._follow_box.value))
        self._path_box.on_update(lambda e: user(e) and self._set_flag("_show_path", self._path_box.value))
        self._contact_box.on_update(lambda e: user(e) and self._set_flag("_show_contacts", self._contact_box.value))
        self._limit_box.on_update(lambda e: user(e) and self._set_flag("_show_limits", self._limit_box.value))
        self._compare_box.on_update(lambda e: user(e) and self._set_flag("_show_compare", self._compare_box.value))

    def _connect_keys(self) -> None:
        bindings: tuple[tuple[str, str, Callable[[], None]], ...] = (
            ("space", "Play / pause", self.toggle),
            ("R", "Restart", self.restart),
            (",", "Step back", lambda: self.step(-1)),
            (".", "Step forward", lambda: self.step(1)),
            ("-", "Previous motion", lambda: self.select_adjacent(-1)),
            ("=", "Next motion", lambda: self.select_adjacent(1)),
            ("[", "Slower", self.slower),
            ("]", "Faster", self.faster),
        )
        for key, label, action in bindings:
            # viser's type lists letters, digits and named keys; the browser side matches any key
            command = self._server.gui.add_command(label, hotkey=cast(Any, key))
            command.on_trigger(lambda _event, action=action: action())

    @property
    def _server(self) -> viser.ViserServer:
        assert self.server is not None, "not started"
        return self.server

    # ---- controls -------------------------------------------------------------------------------
    def _control(self, change: Callable[[PlaybackState], object]) -> None:
        """Apply ``change`` to the playback state under the lock, then redraw everything."""
        with self._lock:
            change(self.state)
            self._render(full=True)

    def toggle(self) -> None:
        self._control(PlaybackState.toggle)

    def play(self) -> None:
        self._control(PlaybackState.play)

    def pause(self) -> None:
        self._control(PlaybackState.pause)

    def restart(self) -> None:
        self._control(PlaybackState.restart)

    def step(self, frames: int) -> None:
        self._control(lambda state: state.step(frames))

    def seek(self, frame: int) -> None:
        self._control(lambda state: state.seek(frame))

    def faster(self) -> None:
        self._control(PlaybackState.faster)

    def slower(self) -> None:
        self._control(PlaybackState.slower)

    def set_speed(self, speed: float) -> None:
        self._control(lambda state: state.set_speed(speed))

    def set_loop(self, loop: bool) -> None:
        self._control(lambda state: state.set_loop(loop))

    def jump_to_finding(self, index: int) -> None:
        """Pause at the first frame of finding ``index`` of the current motion."""
        with self._lock:
            if 0 <= index < len(self.findings) and self.findings[index].frames is not None:
                self.state.pause()
                self.state.seek(self.findings[index].frames[0])  # type: ignore[index]
                self._render(full=True)

    def select_adjacent(self, offset: int) -> None:
        """Switch to the playable motion ``offset`` places away in the list as searched (wrapping)."""
        with self._lock:
            names = [e.name for e in self.catalog.search(self._query) if e.playable]
        if not names:
            return
        if self.current in names:
            target = names[(names.index(self.current) + offset) % len(names)]
        else:
            target = names[0] if offset > 0 else names[-1]
        self.select(target)

    def _step_button(self, value: str) -> None:
        if value == "Restart":
            self.restart()
        elif value.startswith("◀"):
            self.step(-1)
        else:
            self.step(1)

    def _set_flag(self, attribute: str, value: bool) -> None:
        with self._lock:
            setattr(self, attribute, bool(value))
            self.scene.set_path_visibility(self._show_path, self._show_compare)
            self._render(full=True)

    # ---- motion list ----------------------------------------------------------------------------
    def _set_query(self, query: str) -> None:
        with self._lock:
            self._query = query
            self._refresh_list(force=True)

    def _pick(self, label: str) -> None:
        name = self._label_to_name.get(label) or label.rsplit(" · ", 3)[0]
        if name in self.catalog and name != self.current:
            self.select(name)

    def _open_typed(self, text: str) -> None:
        """The "Open" field (typed, or filled by a click on a table row): open an exact name."""
        name = text.strip()
        if name in self.catalog:
            if name != self.current:
                self.select(name)
            with self._lock:
                self._open.value = ""

    def _refresh_list(self, force: bool = False) -> None:
        """Redraw the dropdown, the counts and the table when statuses or the query changed."""
        with self._lock:
            version = self.catalog.version
            now = time.monotonic()
            if not force and (version == self._list_version or now - self._list_drawn_at < LIST_REFRESH_SECONDS):
                return
            self._list_version, self._list_drawn_at = version, now
            matching = self.catalog.search(self._query)
            shown = listed_page(matching, self.current)
            labels = [e.label() for e in shown]
            self._label_to_name = {label: e.name for label, e in zip(labels, shown, strict=True)}
            current = None
            if self.current is not None:
                current = next((label for label, e in zip(labels, shown, strict=True) if e.name == self.current), None)
            options = labels if current is not None else [_NO_MATCH if not labels else f"— {len(matching)} match(es) —", *labels]
            if tuple(options) != self._dropdown.options:
                self._dropdown.options = options
            self._dropdown.value = current or options[0]
            counts = self.catalog.counts()
            parts = [f"{len(self.catalog)} motions", f"{counts['ok']} ok", f"{counts['invalid']} invalid"]
            if counts["pending"]:
                parts.append(f"{counts['pending']} not validated yet")
            if len(shown) < len(matching):
                parts.insert(0, f"**{len(shown)} of {len(matching)} matches listed** (search to narrow down)")
            elif self._query.strip():
                parts.insert(0, f"**{len(shown)} shown**")
            self._counts.content = " · ".join(parts)
            table = motion_table_html(shown, self._open_uuid)
            if table != self._table.content:
                self._table.content = table
            self._highlight.content = current_row_html(self.current)

    @property
    def _open_uuid(self) -> str:
        return str(self._open._impl.uuid)  # the ``for`` of the Open field's label in the page

    @property
    def _dropdown_uuid(self) -> str:
        return str(self._dropdown._impl.uuid)  # the DOM id of viser's dropdown input

    # ---- switching motions ----------------------------------------------------------------------
    def _open_first(self) -> None:
        names = self.catalog.names
        for name in names[:10]:
            if self.select(name):
                return
        if names:
            self.select(names[0])

    def select(self, name: str) -> bool:
        """Make ``name`` the current motion; False (and its error shown) when it cannot be played.

        Validation, loading, FK and the scene update of the switch are timed in
        `last_switch_seconds`. A motion's physical check (``--check``) runs afterwards in the
        background, so switching does not wait for it.
        """
        with self._select_lock:
            started = time.perf_counter()
            entry = self.catalog.get(name)
            error: str | None = None
            prepared = None
            try:
                motion = self.catalog.open(name)
                prepared = prepare_motion(motion, self.tree)
            except MotionUnplayable as exc:
                error = str(exc)
            compare, compare_note = self._open_compare(name) if prepared is not None else (None, "")
            with self._lock:
                self.current = name
                self.prepared = prepared
                self.compare_prepared = compare
                if prepared is None:
                    self.state.unload()
                else:
                    self.state.load(prepared.frames, FPS)
                self.scene.show_motion(prepared, compare, self._show_path, self._show_compare)
                frames = prepared.frames if prepared is not None else 0
                self._slider.max = max(frames - 1, 1)
                self._slider.disabled = frames <= 1
                self._set_findings(entry.findings if prepared is not None else None)
                self._info.content = self._info_text(self.catalog.get(name), error, compare_note)
                self._render(full=True)
                self._list_version = -1  # the current motion changed: redraw (tables only if changed)
                self._refresh_list(force=True)
                self.last_switch_seconds = time.perf_counter() - started
            return prepared is not None

    def _open_compare(self, name: str) -> tuple[PreparedMotion | None, str]:
        """The compare dataset's motion of the same name, and a note for the info panel."""
        if self.compare_catalog is None:
            return None, ""
        if name not in self.compare_catalog:
            return None, f"Compare: no `{name}` in `{self.compare_catalog.dataset.name}`"
        try:
            prepared = prepare_motion(self.compare_catalog.open(name), self.tree)
        except MotionUnplayable as exc:
            return None, f"Compare: `{name}` in `{self.compare_catalog.dataset.name}` cannot be played: {exc}"
        return prepared, f"Compare: `{self.compare_catalog.dataset.name}/{name}`, {prepared.frames} frames (orange)"

    def _info_text(self, entry: MotionEntry, error: str | None, compare_note: str) -> str:
        if error is not None:
            return f"**{entry.name}** cannot be played:\n\n{error}"
        lines = [f"**{entry.name}**: {entry.frames} frames, {entry.duration or 0:.2f} s, "
                 f"{entry.warnings} validation warning(s)"]
        if self.prepared is not None:
            bad = self.prepared.violations.any(axis=0)
            if bad.any():
                frames = int(self.prepared.violations.any(axis=1).sum())
                lines.append(f"Joint limits: {int(bad.sum())} joint(s) beyond their range in {frames} frame(s) (links in red)")
        if compare_note:
            lines.append(compare_note)
        return "\n\n".join(lines)

    # ---- findings -------------------------------------------------------------------------------
    def _set_findings(self, findings: list[Finding] | None) -> None:
        """Show the findings of the current motion as buttons and timeline spans."""
        if not self.checking:
            return
        for button in self._finding_buttons:
            button.remove()
        self._finding_buttons = []
        self._finding_labels = {}
        self.findings = list(findings or [])
        gui = self._server.gui
        if findings is None:
            self._findings_note.content = "checking…" if self.prepared is not None else ""
        elif not findings:
            self._findings_note.content = "no physical findings"
        else:
            shown = self.findings[:MAX_FINDING_BUTTONS]
            more = len(self.findings) - len(shown)
            self._findings_note.content = f"{len(self.findings)} finding(s); click one to jump to its first frame" + (
                f" ({more} more not listed)" if more else "")
            with self._findings_folder:
                for index, finding in enumerate(shown):
                    label = finding_button_label(index, f"{format_frames(finding.frames) or 'no frames'} · {finding.code}")
                    button = gui.add_button(label, color="red" if finding.severity == "error" else "orange",
                                            hint=finding.message, disabled=finding.frames is None)
                    button.on_click(lambda _e, index=index: self.jump_to_finding(index))
                    self._finding_buttons.append(button)
                    self._finding_labels[index] = label
        self._draw_timeline()

    def _draw_timeline(self) -> None:
        if not self.checking:
            return
        frames = self.state.frames
        spans = timeline_spans(self.findings, frames)
        self._timeline.content = timeline_html(spans, self._finding_labels, frames, self.state.frame)
        self._playhead_drawn_at = time.monotonic()

    def _check_current(self) -> None:
        """Run the pending physical check of the current motion and show its findings."""
        name = self.current
        if name is None or not self.checking:
            return
        entry = self.catalog.get(name)
        if entry.status != "ok" or entry.findings is not None:
            return
        self.catalog.refresh(name)
        with self._lock:
            if self.current == name:
                self._set_findings(self.catalog.get(name).findings)

    # ---- drawing --------------------------------------------------------------------------------
    def _render(self, full: bool = False) -> None:
        """Pose the robots and overlays at the current frame and update the frame widgets.

        ``full`` (a control was used) redraws every widget now; while playing, the frame counter
        and slider follow at most every `WIDGET_SECONDS` and the timeline playhead every
        `PLAYHEAD_SECONDS`. Call with the lock held.
        """
        server = self._server
        state = self.state
        prepared = self.prepared
        with server.atomic():
            if prepared is not None:
                self.scene.draw(prepared, state.frame, self.compare_prepared, contacts=self._show_contacts,
                                limits=self._show_limits, show_compare=self._show_compare)
                if self._follow and (full or time.monotonic() - self._followed_at >= FOLLOW_SECONDS):
                    self._followed_at = time.monotonic()
                    self.scene.follow(prepared.body_pos[min(state.frame, prepared.frames - 1), 0])
            if full or time.monotonic() - self._widgets_drawn_at >= WIDGET_SECONDS:
                self._widgets_drawn_at = time.monotonic()
                self._slider.value = state.frame
                self._counter.content = self._counter_text()
            if full and self._play_shows_pause != state.playing:
                self._play_shows_pause = state.playing
                self._play.label = "Pause" if state.playing else "Play"
                self._play.icon = viser.Icon.PLAYER_PAUSE if state.playing else viser.Icon.PLAYER_PLAY
            if full:
                if self._speed.value != state.speed:
                    self._speed.value = state.speed
                if self._loop.value != state.loop:
                    self._loop.value = state.loop
            if full or time.monotonic() - self._playhead_drawn_at >= PLAYHEAD_SECONDS:
                self._draw_timeline()

    def _counter_text(self) -> str:
        state = self.state
        if self.current is None:
            return "no motion"
        if self.prepared is None:
            return f"**{self.current}** · invalid, cannot be played"
        mode = "playing" if state.playing else "paused"
        return (f"**{self.current}** · frame {state.frame} / {state.last_frame} · "
                f"{state.time:.2f} s / {state.duration:.2f} s · {state.speed:g}x · {mode}"
                + (" · loop" if state.loop else ""))

    def _client_connected(self, client: Any) -> None:
        """A new page: aim its camera at the robot."""
        with self._lock:
            prepared = self.prepared
            root = None if prepared is None else prepared.body_pos[min(self.state.frame, prepared.frames - 1), 0]
            self.scene.client_connected(client, root if self._follow else None)

    # ---- threads --------------------------------------------------------------------------------
    def _clock(self) -> None:
        """Advance playback at 50 Hz wall-clock time and keep the motion list fresh."""
        period = 1.0 / FPS
        last = time.monotonic()
        deadline = last
        while not self._stop.is_set():
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                deadline = time.monotonic()  # fell behind: do not try to catch up in a burst
            now = time.monotonic()
            dt, last = now - last, now
            try:
                with self._lock:
                    was_playing = self.state.playing
                    if self.state.advance(dt):
                        self._render(full=was_playing != self.state.playing)
                self._refresh_list()
            except Exception:  # noqa: BLE001 - a drawing error must not stop the clock
                if self._stop.is_set():
                    return
                traceback.print_exc()

    def _validate_in_background(self) -> None:
        """Validate (and check) the motions not done yet, the current one first, one at a time."""
        while not self._stop.is_set():
            self._check_current()
            pending = self.catalog.pending()
            if not pending:
                if self._stop.wait(0.5):
                    return
                continue
            self.catalog.refresh(pending[0])
            self._stop.wait(BACKGROUND_PAUSE_SECONDS)


def listed_page(matching: list[MotionEntry], current: str | None, size: int | None = None) -> list[MotionEntry]:
    """The entries the list shows: the first ``size`` (default `MAX_LISTED`) of ``matching``,
    with the ``current`` motion in place of the last one when it matches but lies beyond them."""
    size = MAX_LISTED if size is None else size
    if len(matching) <= size:
        return matching
    page = matching[:size]
    if current is not None and all(e.name != current for e in page):
        chosen = next((e for e in matching[size:] if e.name == current), None)
        if chosen is not None:
            page[-1] = chosen
    return page


def serve(
    dataset: str | Path,
    *,
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    model: str | Path | None = None,
    check: bool = False,
    compare: str | Path | None = None,
    log: Callable[[str], None] = print,
) -> int:
    """Serve ``dataset`` until Ctrl-C (``motionref serve``); returns the exit code (0)."""
    if not is_loopback(host):
        log(f"warning: serving on {host}: every machine that can reach this one can see the page "
            "and the dataset's motions (there is no authentication); use the default 127.0.0.1 "
            "unless you mean it")
    viewer = WebViewer(dataset, host=host, port=port, model=model, check=check, compare=compare)
    viewer.start()
    try:
        if port and viewer.port != port:
            log(f"port {port} is busy; using {viewer.port}")
        log(f"serving {len(viewer.catalog)} motion(s) of {viewer.catalog.dataset} at {viewer.url} (Ctrl-C to stop)")
        viewer.wait()
    finally:
        viewer.stop()
    return 0
