"""The pose library: named body poses by activity, each with small random variation.

A pose is a function `(rng) -> {bone: 3x3 rotation}` in anny's 'local-ref' parameterisation:
each rotation is expressed in the model's world-aligned axes (Z up, facing -Y, left +X), and
a bone's rotation in the model frame is the product of its ancestors' rotations and its own.
Arms and legs are set by aiming each bone along a direction in the model frame, which needs
the bones' rest directions: they are tabled here (default phenotype) so that this module
needs neither torch nor the model. Lying is a standing-like pose that `place.py` turns flat
with the placement root transform.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

Posture = Literal["standing", "sitting", "lying"]
Contact = Literal["feet", "seat", "back"]
Rotations = dict[str, np.ndarray]

# Parent of each bone a pose touches (anny's rig), up to the root.
PARENT: dict[str, str] = {
    "spine05": "root",
    "spine04": "spine05",
    "spine03": "spine04",
    "spine02": "spine03",
    "spine01": "spine02",
    "neck01": "spine01",
    "neck02": "neck01",
    "neck03": "neck02",
    "head": "neck03",
    "eye.L": "head",
    "eye.R": "head",
}
for _s in "LR":
    PARENT |= {
        f"pelvis.{_s}": "root",
        f"upperleg01.{_s}": f"pelvis.{_s}",
        f"upperleg02.{_s}": f"upperleg01.{_s}",
        f"lowerleg01.{_s}": f"upperleg02.{_s}",
        f"lowerleg02.{_s}": f"lowerleg01.{_s}",
        f"foot.{_s}": f"lowerleg02.{_s}",
        f"clavicle.{_s}": "spine01",
        f"shoulder01.{_s}": f"clavicle.{_s}",
        f"upperarm01.{_s}": f"shoulder01.{_s}",
        f"upperarm02.{_s}": f"upperarm01.{_s}",
        f"lowerarm01.{_s}": f"upperarm02.{_s}",
        f"lowerarm02.{_s}": f"lowerarm01.{_s}",
        f"wrist.{_s}": f"lowerarm02.{_s}",
    }

# Rest directions (model frame, default phenotype) of the bones that are aimed: from the
# bone's head to the head of the joint it drives. Left side; the right mirrors x.
_REST_LEFT = {
    "upperarm01": (0.6687, -0.0203, -0.7433),  # shoulder -> elbow
    "lowerarm01": (0.5106, -0.6842, -0.5207),  # elbow -> wrist
    "wrist": (0.4220, -0.7539, -0.5035),  # wrist -> middle finger base
    "upperleg01": (0.0790, -0.0802, -0.9936),  # hip -> knee
    "lowerleg01": (0.0925, 0.0696, -0.9933),  # knee -> ankle
}
# The hands' bones (anny names a finger's first bone after the metacarpal before it).
for _s in "LR":
    PARENT |= {f"metacarpal{k}.{_s}": f"wrist.{_s}" for k in range(1, 5)}
    PARENT[f"finger1-1.{_s}"] = f"wrist.{_s}"
    PARENT |= {f"finger{k}-1.{_s}": f"metacarpal{k - 1}.{_s}" for k in range(2, 6)}
    PARENT |= {f"finger{k}-{j}.{_s}": f"finger{k}-{j - 1}.{_s}" for k in range(1, 6) for j in (2, 3)}

AIM_CHILD = {"upperarm01": "lowerarm01", "lowerarm01": "wrist", "wrist": "finger3-1"}
AIM_CHILD |= {"upperleg01": "lowerleg01", "lowerleg01": "foot"}


def rest_direction(bone: str) -> np.ndarray:
    """The tabled rest direction of an aimed bone such as 'upperarm01.R'."""
    base, side = bone.split(".")
    d = np.array(_REST_LEFT[base], dtype=np.float64)
    if side == "R":
        d[0] = -d[0]
    return d / np.linalg.norm(d)


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about a unit axis (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def from_rotvec(v) -> np.ndarray:
    """Rotation matrix of an axis-angle vector (radians; zero: the identity)."""
    v = np.asarray(v, dtype=np.float64)
    angle = float(np.linalg.norm(v))
    return np.eye(3) if angle < 1e-15 else axis_angle(v / angle, angle)


def rot_x(deg: float) -> np.ndarray:
    return axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(deg))


def rot_y(deg: float) -> np.ndarray:
    return axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(deg))


def rot_z(deg: float) -> np.ndarray:
    return axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(deg))


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction a to direction b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Opposite directions: any perpendicular axis does.
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return axis_angle(perp, np.pi)
    return axis_angle(axis / s, float(np.arctan2(s, c)))


def world_rotation(rotations: Mapping[str, np.ndarray], bone: str) -> np.ndarray:
    """A bone's rotation in the model frame: the product of the deltas from the root down."""
    chain = []
    while bone != "root":
        chain.append(bone)
        bone = PARENT[bone]
    out = np.asarray(rotations.get("root", np.eye(3)))[:3, :3]
    for b in reversed(chain):
        out = out @ np.asarray(rotations.get(b, np.eye(3)))[:3, :3]
    return out


def set_world(rotations: Rotations, bone: str, world: np.ndarray) -> None:
    """Set a bone's delta so that its model-frame rotation is `world`."""
    parent = world_rotation(rotations, PARENT[bone])
    rotations[bone] = parent.T @ world


def aim(rotations: Rotations, bone: str, direction: np.ndarray, twist_deg: float = 0.0) -> None:
    """Turn a bone so that it points along `direction` (model frame), twisted about it."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    parent = world_rotation(rotations, PARENT[bone])
    world = rotation_between(parent @ rest_direction(bone), d) @ parent
    set_world(rotations, bone, axis_angle(d, np.radians(twist_deg)) @ world)


def _dir(out: float, forward: float, up: float, side: str) -> np.ndarray:
    """A model-frame direction from (away from the midline, forward, up) for a side 'L'/'R'."""
    sign = 1.0 if side == "L" else -1.0
    v = np.array([sign * out, -forward, up])
    return v / np.linalg.norm(v)


def _jitter(rng: np.random.Generator, v: np.ndarray, deg: float) -> np.ndarray:
    """A direction tilted by a small random angle (about `deg` degrees)."""
    noise = rng.normal(0.0, np.radians(deg), 3)
    out = v + np.cross(noise, v)
    return out / np.linalg.norm(out)


def _arm(rot: Rotations, rng: np.random.Generator, side: str, upper, fore, twist=0.0, hand=None) -> None:
    """Aim one arm: upper arm and forearm directions as (out, forward, up), forearm twist (deg).
    Replaces what an earlier call set for that arm."""
    for bone in ("upperarm02", "lowerarm02", "wrist"):
        rot.pop(f"{bone}.{side}", None)
    aim(rot, f"upperarm01.{side}", _jitter(rng, _dir(*upper, side), 4.0))
    sign = 1.0 if side == "L" else -1.0
    aim(rot, f"lowerarm01.{side}", _jitter(rng, _dir(*fore, side), 4.0))
    if twist:
        fore_dir = world_rotation(rot, f"lowerarm01.{side}") @ rest_direction(f"lowerarm01.{side}")
        world = world_rotation(rot, f"lowerarm02.{side}")
        set_world(rot, f"lowerarm02.{side}", axis_angle(fore_dir, np.radians(sign * twist)) @ world)
    if hand is not None:
        aim(rot, f"wrist.{side}", _jitter(rng, _dir(*hand, side), 4.0))


def _relaxed_arms(rot: Rotations, rng: np.random.Generator) -> None:
    for side in "LR":
        _arm(rot, rng, side, (0.16, 0.04, -1.0), (0.08, 0.22, -1.0))


def _seated_legs(rot: Rotations, rng: np.random.Generator, shin_deg: float = 90.0) -> None:
    """Thighs forward and level (hips at 90 deg), shins `shin_deg` below the horizontal, feet flat."""
    for side in "LR":
        thigh = _dir(0.1 + rng.uniform(-0.03, 0.06), 1.0, rng.uniform(-0.03, 0.03), side)
        aim(rot, f"upperleg01.{side}", thigh)
        bend = np.radians(shin_deg + rng.uniform(-4.0, 4.0))
        shin = _dir(0.04, float(np.cos(bend)), -float(np.sin(bend)), side)
        aim(rot, f"lowerleg01.{side}", shin)
        set_world(rot, f"foot.{side}", rot_z((1.0 if side == "L" else -1.0) * rng.uniform(0.0, 8.0)))


def extend_knees(rotations: Mapping[str, np.ndarray], degrees: float) -> Rotations:
    """A copy with both shins swung forward by `degrees` about the knee, feet kept as they were."""
    rot = dict(rotations)
    for side in "LR":
        foot = world_rotation(rot, f"foot.{side}")
        shin = world_rotation(rot, f"lowerleg01.{side}")
        set_world(rot, f"lowerleg01.{side}", rot_x(-degrees) @ shin)
        set_world(rot, f"foot.{side}", foot)
    return rot


def _lean(rot: Rotations, rng: np.random.Generator, pitch_deg: float, spread: float = 2.0) -> None:
    """Lean the torso forward (positive) or back (negative) from the lower spine, plus a little noise."""
    pitch = pitch_deg + rng.normal(0.0, spread)
    side = rng.normal(0.0, spread)
    rot["spine05"] = rot_x(pitch * 0.6) @ rot_y(side * 0.5)
    rot["spine03"] = rot_x(pitch * 0.4) @ rot_y(side * 0.5)


def _neck(rot: Rotations, rng: np.random.Generator, pitch_down_deg: float = 0.0) -> None:
    """Neutral head, pitched down by `pitch_down_deg` (the gaze solver turns it later)."""
    pitch = pitch_down_deg + rng.normal(0.0, 2.0)
    rot["neck01"] = rot_x(pitch * 0.5)
    rot["head"] = rot_x(pitch * 0.5)


# --- the poses -----------------------------------------------------------------------------


def standing(rng: np.random.Generator) -> Rotations:
    """Standing upright, arms relaxed by the sides."""
    rot: Rotations = {}
    _lean(rot, rng, 0.0)
    _relaxed_arms(rot, rng)
    _neck(rot, rng)
    return rot


def sitting(rng: np.random.Generator) -> Rotations:
    """Sitting upright, hips and knees at 90 degrees, hands on the thighs."""
    rot: Rotations = {}
    _seated_legs(rot, rng)
    _lean(rot, rng, 3.0)
    for side in "LR":
        _arm(rot, rng, side, (0.10, 0.05, -1.0), (-0.25, 0.93, -0.28), twist=70.0, hand=(-0.05, 1.0, -0.3))
    _neck(rot, rng)
    return rot


def sitting_reading(rng: np.random.Generator) -> Rotations:
    """Sitting, forearms raised holding a book in front of the chest."""
    rot: Rotations = {}
    _seated_legs(rot, rng)
    _lean(rot, rng, 4.0)
    for side in "LR":
        _arm(rot, rng, side, (0.10, 0.30, -1.0), (-0.45, 0.75, 0.65), twist=-20.0, hand=(-0.15, 1.0, 0.45))
    _neck(rot, rng, 20.0)
    return rot


def sitting_laptop(rng: np.random.Generator) -> Rotations:
    """Sitting, arms forward, hands at lap or table height as if typing."""
    rot: Rotations = {}
    _seated_legs(rot, rng)
    _lean(rot, rng, 6.0)
    for side in "LR":
        _arm(rot, rng, side, (0.10, 0.55, -1.0), (-0.22, 1.0, -0.05), twist=80.0, hand=(-0.1, 1.0, -0.15))
    _neck(rot, rng, 15.0)
    return rot


def _phone_arm(rot: Rotations, rng: np.random.Generator, side: str) -> None:
    _arm(rot, rng, side, (-0.06, 0.76, -0.64), (-0.36, 0.8, 0.45), twist=-30.0, hand=(-0.3, 0.7, 0.6))


def standing_phone(rng: np.random.Generator) -> Rotations:
    """Standing, right hand raised in front of the face holding a phone."""
    rot = standing(rng)
    _phone_arm(rot, rng, "R")
    _neck(rot, rng, 20.0)
    return rot


def sitting_phone(rng: np.random.Generator) -> Rotations:
    """Sitting, right hand raised in front of the face holding a phone."""
    rot = sitting(rng)
    _phone_arm(rot, rng, "R")
    _neck(rot, rng, 20.0)
    return rot


def lying(rng: np.random.Generator) -> Rotations:
    """Lying flat on the back (the placement turns the body flat), arms along the body."""
    rot: Rotations = {}
    for side in "LR":
        _arm(rot, rng, side, (0.14, 0.0, -1.0), (0.06, 0.06, -1.0))
        aim(rot, f"upperleg01.{side}", _jitter(rng, _dir(0.09, 0.02, -1.0, side), 1.5))
    _neck(rot, rng)
    return rot


def lying_phone(rng: np.random.Generator) -> Rotations:
    """Lying on the back holding a phone above the face with the right hand."""
    rot = lying(rng)
    _arm(rot, rng, "R", (-0.1, 0.9, 0.1), (-0.45, 0.8, 0.55), twist=-40.0, hand=(-0.3, 0.5, 0.8))
    return rot


def cooking(rng: np.random.Generator) -> Rotations:
    """Standing, both forearms forward at counter height."""
    rot: Rotations = {}
    _lean(rot, rng, 5.0)
    for side in "LR":
        _arm(rot, rng, side, (0.10, 0.30, -1.0), (-0.18, 1.0, -0.45), twist=60.0, hand=(-0.1, 1.0, -0.45))
    _neck(rot, rng, 25.0)
    return rot


def talking(rng: np.random.Generator) -> Rotations:
    """Standing, the right hand gesturing a little in front of the body."""
    rot = standing(rng)
    up = rng.uniform(0.15, 0.5)
    _arm(rot, rng, "R", (0.12, 0.25, -1.0), (0.0, 1.0, up), twist=-40.0, hand=(0.1, 1.0, up + 0.1))
    return rot


def resting(rng: np.random.Generator) -> Rotations:
    """Sitting reclined against a backrest, arms relaxed, hands in the lap."""
    rot: Rotations = {}
    _seated_legs(rot, rng, shin_deg=75.0)
    _lean(rot, rng, -18.0)
    for side in "LR":
        _arm(rot, rng, side, (0.16, 0.15, -1.0), (-0.25, 1.0, -0.3), twist=50.0)
    _neck(rot, rng, 12.0)
    return rot


def handing(rng: np.random.Generator) -> Rotations:
    """Standing, the right arm held out at chest height offering a book."""
    rot = standing(rng)
    _arm(rot, rng, "R", (0.08, 0.8, -0.55), (-0.05, 1.0, 0.1), twist=-60.0, hand=(-0.05, 1.0, 0.05))
    return rot


def reaching(rng: np.random.Generator) -> Rotations:
    """Standing, the right arm reaching forward, palm up, to take something."""
    rot = standing(rng)
    _arm(rot, rng, "R", (0.08, 0.75, -0.6), (-0.02, 1.0, 0.0), twist=-80.0, hand=(0.0, 1.0, -0.05))
    return rot


def talking_both_hands(rng: np.random.Generator) -> Rotations:
    """Standing, explaining with both forearms forward, palms turned up."""
    rot = standing(rng)
    for side in "LR":
        up = rng.uniform(0.0, 0.35)
        _arm(rot, rng, side, (0.15, 0.2, -1.0), (0.25, 1.0, up), twist=-70.0, hand=(0.3, 1.0, up))
    return rot


def talking_pointing(rng: np.random.Generator) -> Rotations:
    """Standing, the right arm raised, pointing ahead; the left relaxed."""
    rot = standing(rng)
    up = rng.uniform(0.1, 0.4)
    _arm(rot, rng, "R", (0.2, 1.0, up - 0.3), (0.1, 1.0, up), twist=-20.0, hand=(0.1, 1.0, up))
    return rot


def talking_hand_on_chest(rng: np.random.Generator) -> Rotations:
    """Standing, the right hand on the chest, the left gesturing low."""
    rot = standing(rng)
    _arm(rot, rng, "R", (0.05, 0.25, -1.0), (-0.75, 0.45, 0.6), twist=-10.0, hand=(-0.9, 0.2, 0.3))
    _arm(rot, rng, "L", (0.12, 0.2, -1.0), (0.1, 1.0, rng.uniform(-0.2, 0.2)), twist=-60.0)
    return rot


def listening_arms_crossed(rng: np.random.Generator) -> Rotations:
    """Standing, forearms folded across the waist, one over the other."""
    rot = standing(rng)
    _arm(rot, rng, "L", (0.08, 0.3, -1.0), (-1.0, 0.45, 0.12), twist=30.0)
    _arm(rot, rng, "R", (0.08, 0.36, -1.0), (-1.0, 0.55, 0.02), twist=30.0)
    return rot


def listening_hands_clasped(rng: np.random.Generator) -> Rotations:
    """Standing, the hands held together low in front of the body."""
    rot = standing(rng)
    for side in "LR":
        _arm(rot, rng, side, (0.1, 0.25, -1.0), (-0.55, 0.7, -0.45), twist=40.0, hand=(-0.6, 0.6, -0.5))
    return rot


def listening_hand_on_hip(rng: np.random.Generator) -> Rotations:
    """Standing, the left hand on the hip, the elbow out."""
    rot = standing(rng)
    _arm(rot, rng, "L", (0.75, -0.1, -0.65), (-0.3, 0.35, -0.9), twist=20.0, hand=(-0.4, 0.1, -0.9))
    return rot


def sitting_remote(rng: np.random.Generator) -> Rotations:
    """Sitting, the right forearm forward over the thigh, the hand holding a remote up."""
    rot = sitting(rng)
    _arm(rot, rng, "R", (0.1, 0.3, -1.0), (-0.1, 1.0, 0.15), twist=20.0, hand=(-0.1, 1.0, 0.2))
    return rot


def standing_cup(rng: np.random.Generator) -> Rotations:
    """Standing, the right hand holding a cup in front of the chest."""
    rot = standing(rng)
    _arm(rot, rng, "R", (0.1, 0.2, -1.0), (-0.25, 0.7, 0.65), twist=-10.0, hand=(-0.2, 0.8, 0.4))
    return rot


@dataclass(frozen=True)
class PoseSpec:
    """A named pose: how to build it, its posture and what rests on the support."""

    name: str
    build: Callable[[np.random.Generator], Rotations]
    posture: Posture
    contact: Contact  # feet on the floor, seat (buttocks, upper thighs) or back on the support
    holds: str | None = None  # what the hands are posed for: "book", "phone", "remote"... or None
    held_hand: Literal["both", "left", "right"] = "both"  # where the held object goes


_SPECS = (
    PoseSpec("standing", standing, "standing", "feet"),
    PoseSpec("sitting", sitting, "sitting", "seat"),
    PoseSpec("sitting_reading", sitting_reading, "sitting", "seat", "book", "both"),
    PoseSpec("sitting_laptop", sitting_laptop, "sitting", "seat", "laptop", "both"),
    PoseSpec("standing_phone", standing_phone, "standing", "feet", "phone", "right"),
    PoseSpec("sitting_phone", sitting_phone, "sitting", "seat", "phone", "right"),
    PoseSpec("lying", lying, "lying", "back"),
    PoseSpec("lying_phone", lying_phone, "lying", "back", "phone", "right"),
    PoseSpec("cooking", cooking, "standing", "feet", "spatula", "right"),
    PoseSpec("talking", talking, "standing", "feet", None, "right"),
    PoseSpec("talking_both_hands", talking_both_hands, "standing", "feet"),
    PoseSpec("talking_pointing", talking_pointing, "standing", "feet"),
    PoseSpec("talking_hand_on_chest", talking_hand_on_chest, "standing", "feet"),
    PoseSpec("listening_arms_crossed", listening_arms_crossed, "standing", "feet"),
    PoseSpec("listening_hands_clasped", listening_hands_clasped, "standing", "feet"),
    PoseSpec("listening_hand_on_hip", listening_hand_on_hip, "standing", "feet"),
    PoseSpec("sitting_remote", sitting_remote, "sitting", "seat", "remote", "right"),
    PoseSpec("standing_cup", standing_cup, "standing", "feet", "cup", "right"),
    PoseSpec("resting", resting, "sitting", "seat"),
    PoseSpec("handing", handing, "standing", "feet", "book", "right"),
    PoseSpec("reaching", reaching, "standing", "feet", None, "right"),
)
POSES: dict[str, PoseSpec] = {s.name: s for s in _SPECS}


# Talking and listening postures a scenario draws from, so conversations do not all look alike.
GESTURES: dict[str, tuple[str, ...]] = {
    "talking": ("talking", "talking_both_hands", "talking_pointing", "talking_hand_on_chest"),
    "listening": ("standing", "listening_arms_crossed", "listening_hands_clasped", "listening_hand_on_hip"),
}


def gesture(role: str, rng: np.random.Generator) -> str:
    """A pose name for a talker or listener ("talking" or "listening"), drawn alike."""
    options = GESTURES[role]
    return options[int(rng.integers(len(options)))]


def pose_names() -> tuple[str, ...]:
    """The registered pose names."""
    return tuple(POSES)


def get_pose(name: str) -> PoseSpec:
    """The pose registered under `name`; raises KeyError listing the known ones."""
    try:
        return POSES[name]
    except KeyError:
        raise KeyError(f"unknown pose {name!r}; known: {', '.join(POSES)}") from None


def sample_pose(name: str, rng: np.random.Generator) -> Rotations:
    """Bone -> 3x3 local rotation for the named pose, with its random variation."""
    return get_pose(name).build(rng)
