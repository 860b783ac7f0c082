"""Playback runtime: the deployment stack's keyboard playback state machine, its motion
observation terms, the tracking policy, session files, the ``g1_debug`` ZMQ stream, the take
recorder and the interactive ``motionref play`` loop. The MuJoCo simulation (and sim2sim with a
policy) lives in `motionref.sim`, which builds on this package; nothing here imports it.

``stream`` (pyzmq, msgpack) and ``play`` (terminal, rich) are imported on use, not here.
"""

from motionref.runtime.observations import (
    ObservationComputer,
    ObservationDataError,
    ObservationSpec,
    UnknownObservationError,
    compute_observation,
    observation_dimension,
    parse_observation,
    registered_observations,
    window_frames,
)
from motionref.runtime.player import HEADING_STEP, KEYS, Player, TickState, UnknownKeyWarning
from motionref.runtime.recorder import Recorder
from motionref.runtime.session import (
    SESSION_HEADER,
    ObservationLog,
    SessionFormatError,
    SessionRow,
    read_session,
    run_session,
    write_session,
)

__all__ = [
    "HEADING_STEP",
    "KEYS",
    "SESSION_HEADER",
    "ObservationComputer",
    "ObservationDataError",
    "ObservationLog",
    "ObservationSpec",
    "Player",
    "Recorder",
    "SessionFormatError",
    "SessionRow",
    "TickState",
    "UnknownKeyWarning",
    "UnknownObservationError",
    "compute_observation",
    "observation_dimension",
    "parse_observation",
    "read_session",
    "registered_observations",
    "run_session",
    "window_frames",
    "write_session",
]
