"""A SONIC-style tracking policy (ONNX decoder, optional encoder) fed as the deployment stack feeds it.

`TrackingPolicy` reads the observation config (`motionref.runtime.policy_config`), checks the term
totals against the ONNX models' input sizes, and per control tick:

1. records the robot state entry (`motionref.runtime.robot_state.StateHistory`; the previous
   raw action becomes ``last_actions``);
2. builds the encoder input — zeros, then only the current encoder mode's
   ``required_observations`` filled (if a term fails, e.g. the motion lacks ``body_quat``, the
   other modes are tried in turn and the first that succeeds becomes the motion's mode; every
   motion starts in mode 0) — and runs the encoder (the ``token_state`` term);
3. builds the decoder input term by term (robot-state terms, histories, motion terms via
   `motionref.runtime.observations.ObservationComputer`, ``encoder_mode*``, ``token_state``);
4. runs the decoder: ``action`` (29, IsaacLab order) -> ``q_target`` (MuJoCo order, rad)::

       q_target[i] = default_angle[i] + action[ISAACLAB_TO_MUJOCO[i]] * action_scale[i]

   with no clipping or filtering (`actions_to_targets`); ``dq_target = 0``.

Models run with onnxruntime on the CPU, one thread each. Inputs are float32 (float16 when a model
declares it); the model input is ``[1, n]``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from motionref.errors import InputError, UsageError
from motionref.motion import Motion
from motionref.robot import g1
from motionref.runtime.observations import (
    DEFAULT_COMPLIANCE,
    ObservationComputer,
    ObservationDataError,
)
from motionref.runtime.player import TickState
from motionref.runtime.policy_config import (
    EncoderConfig,
    EncoderMode,
    ObservationConfig,
    TermSpec,
    describe_terms,
    load_observation_config,
)
from motionref.runtime.robot_state import RobotState, StateHistory

_DEFAULT_MJ = np.array(g1.DEFAULT_JOINT_POS_MUJOCO)
_SCALE_MJ = np.array(g1.ACTION_SCALE_MUJOCO)
_IL2MJ = np.array(g1.ISAACLAB_TO_MUJOCO)


class PolicyModelError(InputError):
    """An ONNX model that cannot be loaded or does not fit the observation config."""


class PolicyInputError(InputError):
    """An observation that cannot be computed for a motion in any encoder mode."""


def actions_to_targets(action: np.ndarray) -> np.ndarray:
    """(29,) raw action (IsaacLab order) -> (29,) joint position targets (rad, MuJoCo order)."""
    action = np.asarray(action, dtype=np.float64).reshape(-1)
    if action.size != g1.NUM_JOINTS:
        raise ValueError(f"an action has {g1.NUM_JOINTS} values, got {action.size}")
    return _DEFAULT_MJ + action[_IL2MJ] * _SCALE_MJ


ENCODER_MODE_NAMES = ("stack", "auto", "g1", "teleop", "smpl")
"""``--encoder-mode`` choices besides a mode id: ``stack`` (every motion starts in mode 0),
``auto`` (a motion with complete SMPL data starts in mode 2, others in 0), or a mode's name."""

_NAMED_MODES = {"g1": 0, "teleop": 1, "smpl": 2}


def has_smpl_data(motion: Motion) -> bool:
    """Whether the motion has the SMPL rows the stack's terms read (24 joints, 21 poses)."""
    j, p = motion.smpl_joint, motion.smpl_pose
    return j is not None and p is not None and j.shape[1:] == (24, 3) and p.shape[1:] == (21, 3)


def start_mode(cfg: EncoderConfig, motion: Motion, choice: str = "stack") -> int:
    """The encoder mode id a motion starts in for ``--encoder-mode choice``.

    ``stack``: 0; ``auto``: 2 for a motion with complete SMPL data, else 0; a name: the
    configured mode of that name (``g1`` / ``teleop`` / ``smpl`` fall back to ids 0 / 1 / 2);
    a number: that id. Raises `UsageError` for anything else.
    """
    if choice == "stack":
        return 0
    if choice == "auto":
        return 2 if has_smpl_data(motion) else 0
    for mode in cfg.modes:
        if mode.name == choice:
            return mode.mode_id
    if choice in _NAMED_MODES:
        return _NAMED_MODES[choice]
    try:
        return int(choice)
    except ValueError:
        names = ", ".join(dict.fromkeys([*ENCODER_MODE_NAMES, *(m.name for m in cfg.modes)]))
        raise UsageError(f"--encoder-mode must be one of {names} or a mode id, got {choice!r}") from None


class PolicyModel(Protocol):
    """What `TrackingPolicy` needs of a model (`OnnxModel`, or a stand-in in tests)."""

    role: str
    path: Path
    input_size: int | None
    output_size: int | None

    def run(self, values: np.ndarray) -> np.ndarray: ...


class OnnxModel:
    """One ONNX model with one input ``[1, n]`` and one output (onnxruntime, CPU, one thread).

    Args:
        path: the ``.onnx`` file.
        role: ``decoder`` or ``encoder`` (for messages).
        output: the output name to read (default: the first output).
    """

    def __init__(self, path: str | os.PathLike[str], role: str, output: str | None = None) -> None:
        import onnxruntime as ort  # slow to import (~0.6 s): loaded when a policy is

        self.path = Path(path)
        self.role = role
        if not self.path.is_file():
            raise PolicyModelError(f"{role} model not found: {self.path}")
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(self.path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise PolicyModelError(f"cannot load the {role} model {self.path}: {exc}") from exc
        inputs = self.session.get_inputs()
        if len(inputs) != 1:
            raise PolicyModelError(f"the {role} model {self.path} has {len(inputs)} inputs; one (obs_dict) is expected")
        self.input_name = inputs[0].name
        self.input_size = _flat_size(inputs[0].shape)
        self.input_dtype = np.float16 if "float16" in inputs[0].type else np.float32
        outputs = self.session.get_outputs()
        names = [o.name for o in outputs]
        if output is not None and output in names:
            chosen = outputs[names.index(output)]
        else:
            chosen = outputs[0]
        self.output_name = chosen.name
        self.output_size = _flat_size(chosen.shape)

    def run(self, values: np.ndarray) -> np.ndarray:
        """Run on a flat input; returns the flat output as float64."""
        x = np.asarray(values, dtype=self.input_dtype).reshape(1, -1)
        (y,) = self.session.run([self.output_name], {self.input_name: x})
        return np.asarray(y, dtype=np.float64).reshape(-1)


def _model(model: str | os.PathLike[str] | PolicyModel, role: str, output: str) -> PolicyModel:
    if isinstance(model, (str, os.PathLike)):
        return OnnxModel(model, role, output=output)
    return model


def _flat_size(shape: list) -> int | None:
    """Number of values per sample of a ``[1, n]`` (or ``[batch, n]``) shape; None if dynamic."""
    dims = list(shape)[1:] if len(shape) > 1 else list(shape)
    size = 1
    for d in dims:
        if not isinstance(d, int):
            return None
        size *= d
    return size


def _check_size(model: PolicyModel, terms: tuple[TermSpec, ...], what: str) -> None:
    total = sum(t.dimension for t in terms)
    if model.input_size is not None and model.input_size != total:
        raise PolicyModelError(
            f"the {what} terms add up to {total} values but the {model.role} model {model.path} takes "
            f"{model.input_size}:\n{describe_terms(terms)}"
        )


@dataclass
class PolicyStep:
    """One control tick of the policy.

    Attributes:
        encoder_input: (encoder input size,) float32 as fed (empty without an encoder).
        policy_input: (decoder input size,) float32 as fed.
        action: (29,) raw action, IsaacLab order.
        q_target: (29,) joint position targets (rad), MuJoCo order.
        encoder_mode: id of the encoder mode used (-1 without an encoder).
    """

    encoder_input: np.ndarray
    policy_input: np.ndarray
    action: np.ndarray
    q_target: np.ndarray
    encoder_mode: int


class TrackingPolicy:
    """The decoder (+ encoder) with the stack's observation pipeline.

    Args:
        motions: the dataset the player plays (motion terms read it).
        config: the observation config (or a path to its YAML).
        decoder: the decoder ``.onnx`` (input ``obs_dict``, output ``action``), or a loaded
            `PolicyModel`.
        encoder: the encoder ``.onnx`` (input ``obs_dict``, output ``encoded_tokens``) or model;
            needed when ``token_state`` is enabled.
        encoder_mode: the mode each motion starts in (`start_mode`): ``stack`` (default, mode 0),
            ``auto``, a mode name or id; a failing mode falls back as the stack does.
        compliance: ``vr_3point_compliance`` [left, right, head] (clamped to [0, 0.5]).

    Raises `PolicyModelError` when a model is missing or its input size differs from the config's
    total (the message lists each term and its dimension) and
    `motionref.runtime.policy_config.PolicyConfigError` for a bad config.
    """

    def __init__(
        self,
        motions: list[Motion],
        config: ObservationConfig | str | os.PathLike[str],
        decoder: str | os.PathLike[str] | PolicyModel,
        encoder: str | os.PathLike[str] | PolicyModel | None = None,
        encoder_mode: str = "stack",
        compliance: tuple[float, float, float] = DEFAULT_COMPLIANCE,
    ) -> None:
        self.encoder_mode = encoder_mode
        self.compliance = compliance
        self.config = config if isinstance(config, ObservationConfig) else load_observation_config(config)
        self.motions = list(motions)
        enc_cfg = self.config.encoder
        self.decoder = _model(decoder, "decoder", "action")
        _check_size(self.decoder, self.config.observations, "decoder observation")
        if self.decoder.output_size not in (None, g1.NUM_JOINTS):
            raise PolicyModelError(
                f"the decoder {self.decoder.path} outputs {self.decoder.output_size} values; the G1 needs {g1.NUM_JOINTS}"
            )
        self.encoder: PolicyModel | None = None
        if enc_cfg is not None:
            if encoder is None:
                raise PolicyModelError("the observation config enables token_state: pass the encoder model (--encoder)")
            self.encoder = _model(encoder, "encoder", "encoded_tokens")
            _check_size(self.encoder, enc_cfg.observations, "encoder observation")
            if self.encoder.output_size not in (None, enc_cfg.dimension):
                raise PolicyModelError(
                    f"the encoder {self.encoder.path} outputs {self.encoder.output_size} values but "
                    f"encoder.dimension is {enc_cfg.dimension}"
                )
        self.history = StateHistory(self.config.history_frames)
        self.last_action = np.zeros(g1.NUM_JOINTS)
        motion_terms = [t.name for t in self.config.observations if t.kind == "motion"]
        self._decoder_motion = ObservationComputer(self.motions, motion_terms, compliance)
        self._decoder_motion.check()
        self._motion_mode: list[int] = []
        self._span = 0
        self._vr: tuple[np.ndarray, np.ndarray] | None = None
        self._slots: dict[str, slice] = {}
        if enc_cfg is not None:
            self._setup_encoder(enc_cfg)

    def _setup_encoder(self, cfg: EncoderConfig) -> None:
        offset = 0
        for term in cfg.observations:
            self._slots[term.name] = slice(offset, offset + term.dimension)
            offset += term.dimension
        self._enc_specs = {t.name: t for t in cfg.observations}
        self._mode_ids = tuple(m.mode_id for m in cfg.modes)
        self._modes_by_id: dict[int, EncoderMode] = {}
        for mode in cfg.modes:
            self._modes_by_id.setdefault(mode.mode_id, mode)
        self._computers: dict[int, ObservationComputer] = {}
        self._start_modes = [start_mode(cfg, m, self.encoder_mode) for m in self.motions]
        self._motion_mode = list(self._start_modes)

    def _computer(self, mode_id: int) -> tuple[EncoderMode, ObservationComputer]:
        """The mode with this id (an unknown id fills every encoder term) and its computer."""
        cfg = self.config.encoder
        assert cfg is not None
        mode = self._modes_by_id.get(mode_id)
        if mode is None:
            mode = EncoderMode(f"mode_{mode_id}", mode_id, tuple(t.name for t in cfg.observations))
        computer = self._computers.get(mode_id)
        if computer is None:
            kinds = {t.name: t.kind for t in cfg.observations}
            names = [n for n in mode.required if kinds[n] == "motion"]
            computer = self._computers[mode_id] = ObservationComputer(self.motions, names, self.compliance)
            computer.vr_input = self._vr
        return mode, computer

    # ---- per tick ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the history, the last action and the motions' encoder modes."""
        self.history = StateHistory(self.config.history_frames)
        self.last_action = np.zeros(g1.NUM_JOINTS)
        if self.config.encoder is not None:
            self._motion_mode = list(self._start_modes)

    def encoder_mode_of(self, motion_index: int) -> int:
        """The encoder mode id the motion currently has (-1 without an encoder)."""
        if self.config.encoder is None:
            return -1
        return self._motion_mode[motion_index]

    def replace_motion(self, index: int, motion: Motion, mode: int | None = None) -> None:
        """Motion ``index`` is now ``motion`` (a streamed motion's new window), starting in encoder
        mode ``mode`` (None: keep the motion's mode)."""
        self.motions[index] = motion
        self._decoder_motion.replace_motion(index, motion)
        for computer in self._computers.values():
            computer.replace_motion(index, motion)
        if self.config.encoder is not None and mode is not None:
            if self.encoder_mode != "stack":  # an explicit --encoder-mode wins over the stream's
                mode = start_mode(self.config.encoder, motion, self.encoder_mode)
            self._motion_mode[index] = mode

    @property
    def window_span(self) -> int:
        """W of the last tick: the widest window (``(N-1)K+1`` frames) its joint, root-z and
        SMPL terms read (a streamed motion holds back W frames from its end)."""
        return self._span

    def set_vr_input(self, vr: tuple[np.ndarray, np.ndarray] | None) -> None:
        """The VR 3-point input (9 positions, 12 orientation values) the ``vr_3point_*`` terms
        read from now on (a stream's ``vr_position``); None: from the motion's bodies."""
        self._vr = vr
        for computer in (self._decoder_motion, *self._computers.values()):
            computer.vr_input = vr

    def adjust_compliance(self, side: int, delta: float) -> tuple[float, float, float]:
        """The stack's keys G / H (left, ``side`` 0) and B / V (right, 1): that arm's
        ``vr_3point_compliance`` ``+= delta``, clamped to [0, 0.5]; returns the new values."""
        values = [float(c) for c in self.compliance]
        values[side] = min(max(values[side] + delta, 0.0), 0.5)
        self.compliance = (values[0], values[1], values[2])
        for computer in (self._decoder_motion, *self._computers.values()):
            computer.compliance = self.compliance
        return self.compliance

    def toggle_mode(self, motion_index: int) -> None:
        """The stack's key Z: the motion's encoder mode 0 becomes 1, any other becomes 0."""
        if self.config.encoder is not None:
            self._motion_mode[motion_index] = 1 if self._motion_mode[motion_index] == 0 else 0

    def _robot_term(self, term: TermSpec) -> np.ndarray:
        if term.kind == "history":
            return self.history.history(term.base, term.frames)  # type: ignore[arg-type]
        return self.history.current(term.base)  # type: ignore[arg-type]

    def _mode_values(self, mode_id: int, state: TickState) -> dict[str, np.ndarray]:
        """The encoder terms one mode fills; raises ObservationDataError when one fails."""
        mode, computer = self._computer(mode_id)
        values = computer.compute(state)
        for name in mode.required:
            spec = self._enc_specs[name]
            if spec.kind == "encoder_mode":
                v = np.zeros(spec.dimension)
                v[0] = mode_id
                values[name] = v
            elif spec.kind in ("robot", "history"):
                values[name] = self._robot_term(spec)
        return values

    def _encoder_input(self, state: TickState) -> tuple[np.ndarray, int]:
        """The stack's tick: the motion's mode first (if >= 0), then the other configured ids in
        file order; each try stores its id on the motion; the first that works feeds the encoder."""
        cfg = self.config.encoder
        assert cfg is not None
        index = state.motion_index
        current = self._motion_mode[index]
        order = ([current] if current >= 0 else []) + [i for i in self._mode_ids if i != current]
        failures: list[str] = []
        for mode_id in dict.fromkeys(order):
            self._motion_mode[index] = mode_id
            try:
                values = self._mode_values(mode_id, state)
            except ObservationDataError as exc:
                failures.append(f"mode {self._computer(mode_id)[0].name!r} ({mode_id}): {exc}")
                continue
            vector = np.zeros(cfg.input_dimension)
            for name, value in values.items():
                vector[self._slots[name]] = value
            return vector, mode_id
        raise PolicyInputError(
            f"Failed to gather observations for motion {state.motion_name!r} in any encoder mode "
            "(the stack stops control):\n  " + "\n  ".join(failures)
        )

    def step(self, state: TickState, robot: RobotState) -> PolicyStep:
        """One control tick: record ``robot``, build the inputs for ``state``, run the models.

        ``state`` is the player's tick state (after the heading update); ``robot`` the state read
        at the start of this tick. The action is remembered as the next tick's ``last_actions``.
        """
        self.history.push(robot, self.last_action)
        for computer in (self._decoder_motion, *self._computers.values()):
            computer.span = 0
        mode_id = -1
        enc_in = np.zeros(0, dtype=np.float32)
        token: np.ndarray | None = None
        if self.encoder is not None:
            enc_vec, mode_id = self._encoder_input(state)
            enc_in = enc_vec.astype(np.float32)
            token = self.encoder.run(enc_in)
        motion_values = self._decoder_motion.compute(state) if self._decoder_motion.names else {}
        parts: list[np.ndarray] = []
        for term in self.config.observations:
            if term.kind == "token":
                assert token is not None
                parts.append(token)
            elif term.kind == "motion":
                parts.append(motion_values[term.name])
            elif term.kind == "encoder_mode":
                v = np.zeros(term.dimension)
                v[0] = max(mode_id, 0)  # no encoder: the motion's mode stays 0 for the decoder
                parts.append(v)
            else:
                parts.append(self._robot_term(term))
        self._span = max([self._decoder_motion.span, *(c.span for c in self._computers.values())])
        policy_in = np.concatenate(parts).astype(np.float32)
        action = self.decoder.run(policy_in)
        self.last_action = action
        return PolicyStep(enc_in, policy_in, action, actions_to_targets(action), mode_id)
