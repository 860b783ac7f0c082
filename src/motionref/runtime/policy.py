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

from motionref.errors import InputError
from motionref.motion import Motion
from motionref.robot import g1
from motionref.runtime.observations import ObservationComputer, ObservationDataError
from motionref.runtime.player import TickState
from motionref.runtime.policy_config import (
    EncoderConfig,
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
    ) -> None:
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
        self._decoder_motion = ObservationComputer(self.motions, motion_terms)
        self._decoder_motion.check()
        self._mode_computers: list[ObservationComputer] = []
        self._motion_mode: list[int] = []
        self._slots: dict[str, slice] = {}
        if enc_cfg is not None:
            self._setup_encoder(enc_cfg)

    def _setup_encoder(self, cfg: EncoderConfig) -> None:
        offset = 0
        for term in cfg.observations:
            self._slots[term.name] = slice(offset, offset + term.dimension)
            offset += term.dimension
        kinds = {t.name: t.kind for t in cfg.observations}
        for mode in cfg.modes:
            names = [n for n in mode.required if kinds[n] == "motion"]
            self._mode_computers.append(ObservationComputer(self.motions, names))
        self._motion_mode = [cfg.initial_mode()] * len(self.motions)
        self._enc_specs = {t.name: t for t in cfg.observations}

    # ---- per tick ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the history, the last action and the motions' encoder modes."""
        self.history = StateHistory(self.config.history_frames)
        self.last_action = np.zeros(g1.NUM_JOINTS)
        if self.config.encoder is not None:
            self._motion_mode = [self.config.encoder.initial_mode()] * len(self.motions)

    def encoder_mode_of(self, motion_index: int) -> int:
        """The encoder mode id the motion currently uses (-1 without an encoder)."""
        if self.config.encoder is None:
            return -1
        return self.config.encoder.modes[self._motion_mode[motion_index]].mode_id

    def _robot_term(self, term: TermSpec) -> np.ndarray:
        if term.kind == "history":
            return self.history.history(term.base, term.frames)  # type: ignore[arg-type]
        return self.history.current(term.base)  # type: ignore[arg-type]

    def _mode_values(self, mode_index: int, state: TickState) -> dict[str, np.ndarray]:
        """The encoder terms one mode fills; raises ObservationDataError when one fails."""
        cfg = self.config.encoder
        assert cfg is not None
        mode = cfg.modes[mode_index]
        values = self._mode_computers[mode_index].compute(state)
        for name in mode.required:
            spec = self._enc_specs[name]
            if spec.kind == "encoder_mode":
                v = np.zeros(spec.dimension)
                v[0] = mode.mode_id
                values[name] = v
            elif spec.kind in ("robot", "history"):
                values[name] = self._robot_term(spec)
        return values

    def _encoder_input(self, state: TickState) -> tuple[np.ndarray, int]:
        cfg = self.config.encoder
        assert cfg is not None
        index = state.motion_index
        current = self._motion_mode[index]
        order = [current] + [i for i in range(len(cfg.modes)) if i != current]
        failures: list[str] = []
        for mode_index in order:
            try:
                values = self._mode_values(mode_index, state)
            except ObservationDataError as exc:
                failures.append(f"mode {cfg.modes[mode_index].name!r}: {exc}")
                continue
            self._motion_mode[index] = mode_index
            vector = np.zeros(cfg.input_dimension)
            for name, value in values.items():
                vector[self._slots[name]] = value
            return vector, cfg.modes[mode_index].mode_id
        raise PolicyInputError(
            f"no encoder mode works for motion {state.motion_name!r}:\n  " + "\n  ".join(failures)
        )

    def step(self, state: TickState, robot: RobotState) -> PolicyStep:
        """One control tick: record ``robot``, build the inputs for ``state``, run the models.

        ``state`` is the player's tick state (after the heading update); ``robot`` the state read
        at the start of this tick. The action is remembered as the next tick's ``last_actions``.
        """
        self.history.push(robot, self.last_action)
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
                v[0] = max(mode_id, 0)
                parts.append(v)
            else:
                parts.append(self._robot_term(term))
        policy_in = np.concatenate(parts).astype(np.float32)
        action = self.decoder.run(policy_in)
        self.last_action = action
        return PolicyStep(enc_in, policy_in, action, actions_to_targets(action), mode_id)
