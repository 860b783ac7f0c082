"""Human skeletons by joint naming family: which BVH joint plays which key role on the G1.

The retargeter needs the world positions of 17 key points of the human (`ROLES`): the pelvis,
both hips, knees, ankles and toes, both shoulders (the upper-arm joint), elbows and wrists, the
chest and the head (the toes may be missing: `OPTIONAL_ROLES`). `resolve_skeleton` finds them by
name:

- ``auto``: the first naming family of `FAMILIES` whose names are all in the file;
- a family name (``lafan1``, ``bandai``, ``xsens``, ``mixamo``, ``cmu``): that family;
- a path to a YAML or JSON file mapping roles to the file's joint names (`read_mapping_file`).

Names match case-insensitively and ignore a namespace prefix such as ``mixamorig:`` or
``mixamorig1:``. An unknown skeleton raises `SkeletonError` listing the joint names found and
how to write the mapping file.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from motionref.errors import SourceError

SIDES = ("left", "right")

LIMB_ROLES = ("hip", "knee", "ankle", "toe", "shoulder", "elbow", "wrist")
"""Per-side roles: the hip joint (top of the thigh), knee, ankle, toe (ball of the foot),
shoulder (top of the upper arm, not the clavicle), elbow and wrist."""

ROLES: tuple[str, ...] = ("pelvis", "chest", "head") + tuple(
    f"{side}_{role}" for side in SIDES for role in LIMB_ROLES
)
"""Every key role, in a fixed order (the columns of the key point arrays)."""

ROLE_INDEX: dict[str, int] = {role: i for i, role in enumerate(ROLES)}

OPTIONAL_ROLES: tuple[str, ...] = ("left_toe", "right_toe")
"""Roles a skeleton may lack: a foot without a toe joint uses its ankle's End Site (or first
child joint) as the toe (`motionref.retarget.human.human_from_bvh`)."""

ROLE_HELP: dict[str, str] = {
    "pelvis": "the root / hips joint",
    "chest": "the top of the spine (below the neck)",
    "head": "the head (or the neck)",
    "hip": "top of the thigh (upper leg)",
    "knee": "knee (lower leg)",
    "ankle": "ankle (foot)",
    "toe": "ball of the foot (toe)",
    "shoulder": "top of the upper arm (not the clavicle / collar)",
    "elbow": "elbow (forearm)",
    "wrist": "wrist (hand)",
}


class SkeletonError(SourceError):
    """The BVH skeleton cannot be mapped to the G1 key roles (the message says how to fix it)."""


@dataclass(frozen=True)
class Family:
    """A naming family: candidate joint names for each role (the first one present is used).

    ``{side}`` in a name is replaced by the family's side words (``Left`` / ``Right``,
    ``L`` / ``R``); ``prefix`` is a namespace the family's files carry (``mixamorig``).
    """

    name: str
    description: str
    names: Mapping[str, tuple[str, ...]]
    side_words: tuple[str, str] = ("Left", "Right")
    prefix: str | None = None


FAMILIES: tuple[Family, ...] = (
    Family(
        "mixamo",
        "Adobe Mixamo: mixamorig:Hips, mixamorig:LeftUpLeg ... (namespace prefix)",
        {
            "pelvis": ("Hips",), "chest": ("Spine2", "Spine1", "Spine"), "head": ("Head", "Neck"),
            "hip": ("{side}UpLeg",), "knee": ("{side}Leg",), "ankle": ("{side}Foot",),
            "toe": ("{side}ToeBase", "{side}Toe"), "shoulder": ("{side}Arm",),
            "elbow": ("{side}ForeArm",), "wrist": ("{side}Hand",),
        },
        prefix="mixamorig",
    ),
    Family(
        "bandai",
        "Bandai Namco research dataset: UpperLeg_L, LowerLeg_L, Foot_L, Toes_L, UpperArm_L ...",
        {
            "pelvis": ("Hips",), "chest": ("Chest", "Spine"), "head": ("Head", "Neck"),
            "hip": ("UpperLeg_{side}",), "knee": ("LowerLeg_{side}",), "ankle": ("Foot_{side}",),
            "toe": ("Toes_{side}", "Toe_{side}"), "shoulder": ("UpperArm_{side}",),
            "elbow": ("LowerArm_{side}",), "wrist": ("Hand_{side}",),
        },
        side_words=("L", "R"),
    ),
    Family(
        "xsens",
        "Xsens / 3ds Max: LeftHip, LeftKnee, LeftAnkle, LeftToe, LeftShoulder (upper arm), "
        "LeftElbow, LeftWrist under Hips/Chest..Chest4",
        {
            "pelvis": ("Hips", "Pelvis"), "chest": ("Chest4", "Chest3", "Chest2", "Chest"),
            "head": ("Head", "Neck"),
            "hip": ("{side}Hip",), "knee": ("{side}Knee",), "ankle": ("{side}Ankle",),
            "toe": ("{side}Toe", "{side}Ball"), "shoulder": ("{side}Shoulder",),
            "elbow": ("{side}Elbow",), "wrist": ("{side}Wrist",),
        },
    ),
    Family(
        "lafan1",
        "Ubisoft LAFAN1: LeftUpLeg, LeftLeg, LeftFoot, LeftToe, LeftArm, LeftForeArm, LeftHand",
        {
            "pelvis": ("Hips",), "chest": ("Spine2", "Spine1", "Spine"), "head": ("Head", "Neck"),
            "hip": ("{side}UpLeg",), "knee": ("{side}Leg",), "ankle": ("{side}Foot",),
            "toe": ("{side}Toe",), "shoulder": ("{side}Arm",),
            "elbow": ("{side}ForeArm",), "wrist": ("{side}Hand",),
        },
    ),
    Family(
        "cmu",
        "CMU / PyMO style: LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, LeftArm, LeftForeArm, LeftHand",
        {
            "pelvis": ("Hips",), "chest": ("Spine1", "Spine", "Chest"), "head": ("Head", "Neck"),
            "hip": ("{side}UpLeg",), "knee": ("{side}Leg",), "ankle": ("{side}Foot",),
            "toe": ("{side}ToeBase", "{side}Toe_End", "{side}Toe"), "shoulder": ("{side}Arm",),
            "elbow": ("{side}ForeArm",), "wrist": ("{side}Hand",),
        },
    ),
)
"""Known naming families, in the order ``auto`` tries them."""

FAMILY_NAMES: tuple[str, ...] = tuple(f.name for f in FAMILIES)


@dataclass(frozen=True)
class SkeletonMap:
    """The BVH joint of each role. ``source``: the family name or the mapping file's path. The
    `OPTIONAL_ROLES` (toes) may be absent."""

    source: str
    joints: Mapping[str, str]

    def joint(self, role: str) -> str:
        return self.joints[role]

    def has(self, role: str) -> bool:
        return role in self.joints


def plain_name(name: str) -> str:
    """A joint name without a namespace prefix (``mixamorig:LeftArm`` -> ``leftarm``), lower case."""
    return re.split(r"[:|]", name)[-1].strip().lower()


def _lookup(names: Sequence[str]) -> dict[str, str]:
    """Plain lower-case name -> the file's name (the first of duplicates)."""
    table: dict[str, str] = {}
    for name in names:
        table.setdefault(plain_name(name), name)
    return table


def family_candidates(family: Family, role: str) -> tuple[str, ...]:
    """The names a family gives one of `ROLES` (``left_knee`` -> ``("LeftLeg",)``)."""
    if role in family.names:
        return family.names[role]
    side, limb = role.split("_", 1)
    word = family.side_words[SIDES.index(side)]
    return tuple(n.replace("{side}", word) for n in family.names[limb])


def match_family(family: Family, names: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    """(role -> file joint name for the roles found, the roles missing) of a family on a file."""
    table = _lookup(names)
    found: dict[str, str] = {}
    missing: list[str] = []
    for role in ROLES:
        hit = next((table[c.lower()] for c in family_candidates(family, role) if c.lower() in table), None)
        if hit is None:
            missing.append(role)
        else:
            found[role] = hit
    if family.prefix is not None and not any(n.lower().startswith(family.prefix) for n in names):
        missing.append(f"(the {family.prefix}: prefix)")
    return found, missing


def mapping_template(names: Sequence[str] = ()) -> str:
    """A YAML mapping file to fill in: one line per role with what it means."""
    lines = ["# motionref skeleton mapping: G1 key role -> joint name in your BVH file"]
    for role in ROLES:
        limb = role.split("_", 1)[1] if "_" in role else role
        optional = " (optional: else the ankle's End Site)" if role in OPTIONAL_ROLES else ""
        lines.append(f"{role}: <joint>    # {ROLE_HELP[limb]}{optional}")
    return "\n".join(lines)


def unknown_skeleton_message(what: str, names: Sequence[str]) -> str:
    """The error text for a skeleton no family matches: names found, nearest family, the fix."""
    best = min(FAMILIES, key=lambda f: len(match_family(f, names)[1]))
    _, missing = match_family(best, names)
    return (
        f"{what}: unknown skeleton: no known naming family ({', '.join(FAMILY_NAMES)}) names all "
        f"its key joints (nearest: {best.name}, which lacks {', '.join(missing)}).\n"
        f"Joints found ({len(names)}): {', '.join(names)}\n"
        "Write a mapping file (YAML or JSON) naming your joint for each G1 key role and pass it "
        "with --skeleton FILE, e.g.:\n" + mapping_template(names)
    )


def read_mapping_file(path: str | os.PathLike[str]) -> dict[str, str]:
    """A role -> joint name mapping from a YAML or JSON file (a flat mapping of `ROLES`).

    Raises `SkeletonError` for an unreadable file, unknown roles or missing ones.
    """
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SkeletonError(f"--skeleton {path}: cannot read ({exc.strerror or exc})") from exc
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise SkeletonError(f"--skeleton {path}: not valid {'JSON' if path.suffix.lower() == '.json' else 'YAML'} ({exc})") from exc
    if isinstance(data, dict) and isinstance(data.get("joints"), dict):
        data = data["joints"]
    if not isinstance(data, dict):
        raise SkeletonError(f"--skeleton {path}: expected a mapping of role: joint name, e.g.\n{mapping_template()}")
    mapping: dict[str, str] = {}
    unknown = []
    for key, value in data.items():
        role = str(key).strip().lower()
        if role not in ROLE_INDEX:
            unknown.append(str(key))
            continue
        if not isinstance(value, str) or not value.strip():
            raise SkeletonError(f"--skeleton {path}: role {key!r} must name a joint (a string), got {value!r}")
        mapping[role] = value.strip()
    if unknown:
        raise SkeletonError(f"--skeleton {path}: unknown role(s) {', '.join(unknown)}; roles are {', '.join(ROLES)}")
    missing = [r for r in ROLES if r not in mapping and r not in OPTIONAL_ROLES]
    if missing:
        raise SkeletonError(f"--skeleton {path}: missing role(s) {', '.join(missing)}; every role but the toes "
                            "needs a joint:\n" + mapping_template())
    return mapping


def resolve_skeleton(names: Sequence[str], skeleton: str = "auto", what: str = "the BVH file") -> SkeletonMap:
    """The role -> joint mapping of a file with these joint ``names``.

    ``skeleton``: ``auto``, a family of `FAMILY_NAMES`, or a mapping file path (YAML / JSON).
    Raises `SkeletonError` when nothing matches (listing the names found and how to map them).
    """
    choice = skeleton.strip()
    if choice.lower() == "auto":
        matches = [(family, *match_family(family, names)) for family in FAMILIES]
        for family, found, missing in matches:  # every role named, toes included
            if not missing:
                return SkeletonMap(family.name, found)
        for family, found, missing in matches:  # no toe joints: the feet's End Sites stand in
            if missing and set(missing) <= set(OPTIONAL_ROLES):
                return SkeletonMap(family.name, found)
        raise SkeletonError(unknown_skeleton_message(what, names))
    by_name = {f.name: f for f in FAMILIES}
    if choice.lower() in by_name:
        family = by_name[choice.lower()]
        found, missing = match_family(family, names)
        missing = [m for m in missing if m not in OPTIONAL_ROLES]
        if missing:
            raise SkeletonError(
                f"{what}: --skeleton {family.name}: the file lacks the {family.name} joints for "
                f"{', '.join(missing)}; joints found: {', '.join(names)}. Use --skeleton auto or a "
                "mapping file (--skeleton FILE)"
            )
        return SkeletonMap(family.name, found)
    path = Path(choice)
    if not path.is_file():
        raise SkeletonError(
            f"--skeleton {choice!r}: neither auto, a known family ({', '.join(FAMILY_NAMES)}) nor a "
            "mapping file that exists"
        )
    mapping = read_mapping_file(path)
    table = _lookup(names)
    resolved: dict[str, str] = {}
    absent = []
    for role, joint in mapping.items():
        hit = joint if joint in names else table.get(plain_name(joint))
        if hit is None:
            absent.append(f"{role}: {joint}")
        else:
            resolved[role] = hit
    if absent:
        raise SkeletonError(
            f"--skeleton {path}: these joints are not in {what}: {'; '.join(absent)}. "
            f"Joints found: {', '.join(names)}"
        )
    return SkeletonMap(str(path), resolved)
