"""The stack's observation config (YAML) of a tracking policy, and the dimension of each term.

Layout (``POLICY_BEHAVIOR.md``)::

    observations:                 # decoder input, concatenated in file order
      - {name: token_state, enabled: true}
      - {name: his_base_angular_velocity_10frame_step1, enabled: true}
    encoder:                      # only used when token_state is enabled
      dimension: 64
      use_fp16: false
      encoder_observations:       # encoder input, concatenated in file order
        - {name: encoder_mode_4, enabled: true}
        - {name: motion_joint_positions_10frame_step5, enabled: true}
      encoder_modes:
        - name: g1
          mode_id: 0
          required_observations: [encoder_mode_4, motion_joint_positions_10frame_step5]

Only ``enabled: true`` entries count. Term names and their dimensions:

- robot-state terms (per frame): ``base_angular_velocity`` 3, ``body_joint_positions`` 29,
  ``body_joint_velocities`` 29, ``last_actions`` 29, ``gravity_dir`` 3;
  ``his_<term>_{N}frame_step1`` (N = 4 or 10) is N times that;
- ``encoder_mode_4`` 4, ``encoder_mode`` 3; ``token_state`` = ``encoder.dimension``;
- every motion term the stack registers (`motionref.runtime.observations.registered_observations`).

`load_observation_config` refuses unknown names (listing the known ones), a ``token_state``
without an encoder section, and encoder modes requiring a term the encoder input lacks.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from motionref.errors import InputError
from motionref.runtime.observations import (
    UnknownObservationError,
    parse_observation,
    registered_observations,
)

ROBOT_TERMS: dict[str, int] = {
    "base_angular_velocity": 3,
    "body_joint_positions": 29,
    "body_joint_velocities": 29,
    "last_actions": 29,
    "gravity_dir": 3,
}
"""Robot-state terms and their values per frame."""

HISTORY_FRAMES = (4, 10)
"""N of the ``his_<term>_{N}frame_step1`` names the stack registers."""

ENCODER_MODE_TERMS: dict[str, int] = {"encoder_mode_4": 4, "encoder_mode": 3}
"""Encoder mode terms: ``[mode_id, 0, ...]``."""

TOKEN_STATE = "token_state"

_HISTORY_RE = re.compile(r"^his_(?P<term>[a-z_]+?)_(?P<frames>\d+)frame_step(?P<step>\d+)$")


class PolicyConfigError(InputError):
    """An observation config the stack would refuse (the message says why)."""


@dataclass(frozen=True)
class TermSpec:
    """One configured observation term.

    Attributes:
        name: the config name.
        kind: ``robot`` (this tick's robot state), ``history`` (the last N robot states),
            ``motion`` (a reference-motion term), ``encoder_mode`` or ``token``.
        base: the robot-state term of ``robot`` / ``history`` terms, else None.
        frames: N of a history (1 otherwise).
        dimension: number of values.
    """

    name: str
    kind: str
    base: str | None
    frames: int
    dimension: int


@dataclass(frozen=True)
class EncoderMode:
    """One encoder mode: its id (the value of ``encoder_mode_4``) and the terms it fills."""

    name: str
    mode_id: int
    required: tuple[str, ...]


@dataclass(frozen=True)
class EncoderConfig:
    """The ``encoder`` section (used only when ``token_state`` is enabled)."""

    dimension: int
    use_fp16: bool
    observations: tuple[TermSpec, ...]
    modes: tuple[EncoderMode, ...]

    @property
    def input_dimension(self) -> int:
        return sum(t.dimension for t in self.observations)

    def initial_mode(self) -> int:
        """Index (into ``modes``) of mode 0: the mode whose id is 0, else the first."""
        for i, mode in enumerate(self.modes):
            if mode.mode_id == 0:
                return i
        return 0


@dataclass(frozen=True)
class ObservationConfig:
    """A parsed observation config.

    Attributes:
        observations: the enabled decoder terms, in order.
        encoder: the encoder section, or None (absent, or ``token_state`` not enabled).
        source: where it came from (for messages).
    """

    observations: tuple[TermSpec, ...]
    encoder: EncoderConfig | None
    source: str = "<config>"

    @property
    def input_dimension(self) -> int:
        """Decoder input size: the sum of the enabled decoder terms."""
        return sum(t.dimension for t in self.observations)

    @property
    def history_frames(self) -> int:
        """The longest robot-state history any term reads (1 without histories)."""
        terms = list(self.observations) + (list(self.encoder.observations) if self.encoder else [])
        return max([t.frames for t in terms if t.kind == "history"] + [1])


@lru_cache(maxsize=1)
def known_terms() -> tuple[str, ...]:
    """Every term name the config may use, except that ``token_state`` needs an encoder."""
    names = [TOKEN_STATE, *ENCODER_MODE_TERMS, *ROBOT_TERMS]
    names += [f"his_{t}_{n}frame_step1" for t in ROBOT_TERMS for n in HISTORY_FRAMES]
    return tuple(names) + registered_observations()


def _unknown(name: object, source: str) -> PolicyConfigError:
    listing = "\n  ".join(known_terms())
    return PolicyConfigError(f"{source}: unknown observation {name!r}; the known names are:\n  {listing}")


def parse_term(name: str, encoder_dimension: int | None, source: str = "<config>") -> TermSpec:
    """The `TermSpec` of one name; raises `PolicyConfigError` for an unknown name."""
    if not isinstance(name, str):
        raise _unknown(name, source)
    if name == TOKEN_STATE:
        if encoder_dimension is None:
            raise PolicyConfigError(f"{source}: token_state is enabled but the config has no encoder section")
        return TermSpec(name, "token", None, 1, encoder_dimension)
    if name in ENCODER_MODE_TERMS:
        return TermSpec(name, "encoder_mode", None, 1, ENCODER_MODE_TERMS[name])
    if name in ROBOT_TERMS:
        return TermSpec(name, "robot", name, 1, ROBOT_TERMS[name])
    match = _HISTORY_RE.match(name)
    if match:
        base, frames, step = match["term"], int(match["frames"]), int(match["step"])
        if base in ROBOT_TERMS and frames in HISTORY_FRAMES and step == 1:
            return TermSpec(name, "history", base, frames, frames * ROBOT_TERMS[base])
        raise _unknown(name, source)
    try:
        spec = parse_observation(name)
    except UnknownObservationError:
        raise _unknown(name, source) from None
    return TermSpec(name, "motion", None, 1, spec.dimension)


def _enabled_names(entries: Any, where: str, source: str) -> list[str]:
    if entries is None:
        return []
    if not isinstance(entries, list):
        raise PolicyConfigError(f"{source}: {where} must be a list of {{name, enabled}} entries")
    names: list[str] = []
    for i, entry in enumerate(entries):
        if isinstance(entry, str):
            names.append(entry)
            continue
        if not isinstance(entry, dict) or "name" not in entry:
            raise PolicyConfigError(f"{source}: {where}[{i}] must have a name")
        enabled = entry.get("enabled", True)
        if not isinstance(enabled, bool):
            raise PolicyConfigError(f"{source}: {where}[{i}] ({entry['name']}): enabled must be true or false")
        if enabled:
            names.append(entry["name"])
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise PolicyConfigError(f"{source}: {where} enables {', '.join(duplicates)} more than once")
    return names


def parse_observation_config(data: Any, source: str = "<config>") -> ObservationConfig:
    """Validate the loaded YAML document of an observation config."""
    if not isinstance(data, dict) or "observations" not in data:
        raise PolicyConfigError(f"{source}: not an observation config (no 'observations' list)")
    names = _enabled_names(data["observations"], "observations", source)
    if not names:
        raise PolicyConfigError(f"{source}: no enabled observation")
    encoder: EncoderConfig | None = None
    section = data.get("encoder")
    if TOKEN_STATE in names:
        if not isinstance(section, dict):
            raise PolicyConfigError(f"{source}: token_state is enabled but the config has no encoder section")
        encoder = _parse_encoder(section, source)
    terms = tuple(parse_term(n, None if encoder is None else encoder.dimension, source) for n in names)
    return ObservationConfig(terms, encoder, source)


def _parse_encoder(section: dict, source: str) -> EncoderConfig:
    dimension = section.get("dimension")
    if not isinstance(dimension, int) or isinstance(dimension, bool) or dimension <= 0:
        raise PolicyConfigError(f"{source}: encoder.dimension must be a positive integer, got {dimension!r}")
    names = _enabled_names(section.get("encoder_observations"), "encoder.encoder_observations", source)
    if not names:
        raise PolicyConfigError(f"{source}: the encoder has no enabled encoder_observations")
    if TOKEN_STATE in names:
        raise PolicyConfigError(f"{source}: token_state cannot be an encoder input")
    terms = tuple(parse_term(n, dimension, source) for n in names)
    modes_data = section.get("encoder_modes")
    if not isinstance(modes_data, list) or not modes_data:
        raise PolicyConfigError(f"{source}: the encoder needs at least one entry in encoder_modes")
    modes: list[EncoderMode] = []
    for i, entry in enumerate(modes_data):
        if not isinstance(entry, dict):
            raise PolicyConfigError(f"{source}: encoder_modes[{i}] must be a mapping")
        mode_id = entry.get("mode_id")
        if not isinstance(mode_id, int) or isinstance(mode_id, bool):
            raise PolicyConfigError(f"{source}: encoder_modes[{i}] needs an integer mode_id")
        required = entry.get("required_observations") or []
        if not isinstance(required, list) or not all(isinstance(r, str) for r in required):
            raise PolicyConfigError(f"{source}: encoder_modes[{i}].required_observations must be a list of names")
        missing = [r for r in required if r not in names]
        if missing:
            raise PolicyConfigError(
                f"{source}: encoder mode {entry.get('name', i)!r} requires {', '.join(missing)}, "
                "which the enabled encoder_observations do not include"
            )
        modes.append(EncoderMode(str(entry.get("name", f"mode_{mode_id}")), mode_id, tuple(required)))
    return EncoderConfig(dimension, bool(section.get("use_fp16", False)), terms, tuple(modes))


def load_observation_config(path: str | os.PathLike[str]) -> ObservationConfig:
    """Read and validate an observation config YAML file (`PolicyConfigError`, OSError)."""
    import yaml  # loaded when a config is read, not with the runtime package

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise PolicyConfigError(f"{path}: not valid YAML: {exc}") from None
    return parse_observation_config(data, str(path))


def describe_terms(terms: tuple[TermSpec, ...] | list[TermSpec]) -> str:
    """One line per term, ``name: dimension``, and the total."""
    lines = [f"  {t.name}: {t.dimension}" for t in terms]
    lines.append(f"  total: {sum(t.dimension for t in terms)}")
    return "\n".join(lines)
