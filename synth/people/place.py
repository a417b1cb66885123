"""Placing a posed body in the world: on its support, facing its anchor, looking at a target.

The body model works in its own frame (Z up, facing -Y, root at the pelvis). `place_person`
poses it, turns it about Z to face the anchor (for lying: lays it on its back with the head
toward the anchor's facing), moves it so that its contact rests on the support, turns the
neck and head toward the gaze target and returns the world-space mesh with what the
composer needs: head, gaze, hands and the point a held object goes.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from s3dsg.entities import BodyParameters, HumanState
from s3dsg.mesh import Material, MeshData
from synth.people import body as bm
from synth.people import poses as pz

HEAD_YAW_LIMIT = 70.0  # degrees either way, relative to the torso
HEAD_PITCH_LIMIT = 40.0
EYE_LIMIT = 25.0  # what the eyes add beyond the head's limits
# Cumulative share of the head turn reached at each bone of the neck chain.
_NECK_CHAIN = (("neck01", 0.2), ("neck02", 0.4), ("neck03", 0.6), ("head", 1.0))
_HELD_OFFSET = {"book": 0.05, "phone": 0.03, "laptop": -0.03}  # towards the head (m)

_MAX_SHIN_SWING = 70.0  # degrees forward of vertical
_SOLID_POINTS = 600  # body points tested against one non-convex obstacle part

_FOOT = ("foot.", "toe")
_SEAT = ("spine05", "pelvis.", "upperleg01.", "upperleg02.")
_BACK = ("spine0", "pelvis.", "clavicle.", "shoulder01.")


# --- small geometry helpers ----------------------------------------------------------------


def _apply(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points moved by a 4x4 rigid transform, as elementwise sums: BLAS products may round
    differently with the thread count, and outputs must be bit-identical."""
    r, t = matrix[:3, :3], matrix[:3, 3]
    p = np.asarray(points, dtype=np.float64)
    return p[..., 0:1] * r[:, 0] + p[..., 1:2] * r[:, 1] + p[..., 2:3] * r[:, 2] + t


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError("direction must be non-zero")
    return np.asarray(v, dtype=np.float64) / n


def _yaw_pitch(v: np.ndarray) -> tuple[float, float]:
    """Yaw (to the body's left, about +Z) and pitch (up) in degrees of a model-frame direction."""
    v = _unit(v)
    return float(np.degrees(np.arctan2(v[0], -v[1]))), float(np.degrees(np.arcsin(np.clip(v[2], -1, 1))))


def _rotvec(matrix: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(matrix)[:3, :3]).as_rotvec()


def _from_rotvec(v: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(v))
    return np.eye(3) if angle < 1e-15 else pz.axis_angle(v / angle, angle)


@functools.cache
def _group(prefixes: tuple[str, ...]) -> np.ndarray:
    """Vertex mask: vertices whose dominant bone's name starts with one of the prefixes."""
    names = bm.bone_names()
    bones = np.array([any(n.startswith(p) for p in prefixes) for n in names])
    mask = bones[bm.dominant_bone()]
    mask.flags.writeable = False
    return mask


# --- the result ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Appearance:
    """Colours (part name -> linear RGB) and clothing cut of one person."""

    colours: dict[str, tuple[float, float, float]]
    long_sleeves: bool
    hair: bool


@dataclass
class PlacedBody:
    """A posed person in world coordinates (metres, Z up).

    Render either `mesh` (the whole body, skin material) or `parts` (the same surface split
    into skin, hair, eyes, top, bottom and shoes, each with its colour), not both.
    """

    mesh: MeshData
    parts: list[MeshData]
    head_position: np.ndarray  # (3,) between the eyes
    gaze_direction: np.ndarray  # (3,) unit: the posed head bone's face-forward axis
    pose: dict[str, tuple[float, float, float]]  # bone -> local rotation as axis-angle (rad)
    phenotype: dict[str, float]
    posture: str
    pose_name: str
    root_transform: np.ndarray  # (4, 4) model frame -> world
    hand_positions: dict[str, np.ndarray]  # "left"/"right" -> palm centre
    held_object_point: np.ndarray  # (3,) where a held book or phone goes
    holds: str | None  # what the pose holds: "book", "phone", "laptop" or None
    contact_point: np.ndarray  # (3,) the body point resting on the support
    facial_actions: dict[str, float]
    appearance: Appearance
    rotations: dict[str, np.ndarray] = field(repr=False)  # bone -> 3x3, exactly as posed

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corners of the body."""
        return self.mesh.bounds()

    def body_parameters(self) -> BodyParameters:
        """The record of the body model's inputs (phenotype and axis-angle pose)."""
        return BodyParameters(model="anny", phenotype=dict(self.phenotype), pose=dict(self.pose))

    def human_state(self, activity: str | None = None) -> HumanState:
        """The person's state for the scene record (still face: the placed facial actions)."""
        return HumanState(
            body=self.body_parameters(),
            posture=self.posture,  # type: ignore[arg-type]
            head_position=_tuple(self.head_position),
            gaze_direction=_tuple(self.gaze_direction),
            activity=activity,
            facial_actions=dict(self.facial_actions),
        )


def _tuple(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


# --- placement -----------------------------------------------------------------------------


def root_rotation(posture: str, facing: np.ndarray) -> np.ndarray:
    """Model-frame -> world rotation: a yaw so the face looks along `facing` (its horizontal
    part); for lying, the body on its back, head toward `facing`, face up."""
    f = np.array([facing[0], facing[1], 0.0], dtype=np.float64)
    f = _unit(f)
    z = np.array([0.0, 0.0, 1.0])
    if posture == "lying":
        # Columns: where the model's left (+X), back (+Y) and up (+Z) go.
        return np.stack([np.cross(f, z), -z, f], axis=1)
    yaw = np.arctan2(f[0], -f[1])
    return pz.axis_angle(z, float(yaw))


def _seat_mask(out: bm.BodyOutput) -> np.ndarray:
    """Buttocks and the upper half of the thighs (model frame, seated)."""
    hip = 0.5 * (out.bone_position("upperleg01.L") + out.bone_position("upperleg01.R"))
    knee = 0.5 * (out.bone_position("lowerleg01.L") + out.bone_position("lowerleg01.R"))
    forward = -(out.vertices[:, 1] - hip[1])
    return _group(_SEAT) & (forward <= 0.5 * abs(hip[1] - knee[1]) + 0.02)


def _contact(posture_contact: str, out: bm.BodyOutput, rotated: np.ndarray) -> np.ndarray:
    """Index of the contact vertex: the lowest one of the contact region after rotation."""
    if posture_contact == "feet":
        mask = _group(_FOOT)
    elif posture_contact == "seat":
        mask = _seat_mask(out)
    else:
        mask = _group(_BACK)
    idx = np.flatnonzero(mask)
    return int(idx[np.argmin(rotated[idx, 2])])


def _translation(spec: pz.PoseSpec, out: bm.BodyOutput, rot: np.ndarray, anchor, height: float) -> np.ndarray:
    """World translation putting the contact on the support and the body on the anchor."""
    m = np.eye(4)
    m[:3, :3] = rot
    v = _apply(m, out.vertices)
    z = v[_contact(spec.contact, out, v), 2]
    if spec.contact == "feet":
        xy = v[_group(_FOOT), :2].mean(axis=0)  # between the feet
    elif spec.contact == "seat":
        xy = (rot @ out.bone_position("root"))[:2]  # the hips
    else:
        xy = 0.5 * (v[:, :2].min(axis=0) + v[:, :2].max(axis=0))  # the body's centre
    return np.array([anchor[0] - xy[0], anchor[1] - xy[1], height - z])


def _fit_feet(rot, out, phenotype, facial, seat_height: float):
    """Make the soles meet the floor when sitting: swing the shins forward when the seat is
    low for the legs, point the toes down when it is high. Upright sitting only turns about
    Z, so model-frame heights are world heights."""
    v = out.vertices
    contact_z = v[_seat_mask(out), 2].min()
    floor_z = contact_z - seat_height
    sole_z = v[_group(_FOOT), 2].min()
    if abs(sole_z - floor_z) <= 0.003:
        return rot, out
    if sole_z > floor_z:
        return _point_toes(rot, out, phenotype, facial, floor_z)
    knee = 0.5 * (out.bone_position("lowerleg01.L") + out.bone_position("lowerleg01.R"))
    ankle = 0.5 * (out.bone_position("foot.L") + out.bone_position("foot.R"))
    shin = float(np.hypot(knee[1] - ankle[1], knee[2] - ankle[2]))
    angle0 = float(np.arctan2(knee[1] - ankle[1], knee[2] - ankle[2]))  # forward of vertical
    # The feet stay flat, so the ankle-to-sole height is constant while the shin swings.
    reach = (knee[2] - floor_z) - (ankle[2] - sole_z)
    # At most legs stretched well forward: a seat near the floor cannot be fitted by the shins.
    angle = min(float(np.arccos(np.clip(reach / shin, -1.0, 1.0))), np.radians(_MAX_SHIN_SWING))
    rot = pz.extend_knees(rot, float(np.degrees(angle - angle0)))
    return rot, bm.forward(phenotype, rot, facial)


def _point_toes(rot, out, phenotype, facial, floor_z: float, max_deg: float = 35.0):
    """Feet that do not reach the floor point their toes down until they do (or max_deg)."""
    rot = dict(rot)
    for side in "LR":
        ankle = out.bone_position(f"foot.{side}")
        foot = out.vertices[_group((f"foot.{side}", "toe")) & _side_mask(side)] - ankle
        for deg in np.arange(0.0, max_deg + 0.25, 0.5):
            r = pz.rot_x(float(deg))
            lowest = (foot[:, 1] * r[2, 1] + foot[:, 2] * r[2, 2]).min() + ankle[2]
            if lowest <= floor_z:
                break
        pz.set_world(rot, f"foot.{side}", pz.rot_x(float(deg)) @ pz.world_rotation(rot, f"foot.{side}"))
    return rot, bm.forward(phenotype, rot, facial)


@functools.cache
def _side_mask(side: str) -> np.ndarray:
    """Vertices whose dominant bone is on one side ('.L' or '.R')."""
    bones = np.array([n.endswith("." + side) for n in bm.bone_names()])
    return bones[bm.dominant_bone()]


def _fit_heels(rot, out, phenotype, facial):
    """Lying: raise straight legs at the hips until the heels no longer sink below the back.
    The back is +Y in the model frame, so 'below' is the largest y."""
    sink = out.vertices[_group(_FOOT), 1].max() - out.vertices[_group(_BACK), 1].max()
    if sink <= 0.003:
        return rot, out
    hip = out.bone_position("upperleg01.L")
    heel = out.vertices[_group(_FOOT), :].mean(axis=0)
    angle = float(np.degrees(np.arcsin(min(sink / np.hypot(*(heel - hip)[1:]), 0.5))))
    rot = dict(rot)
    for side in "LR":
        bone = f"upperleg01.{side}"
        pz.set_world(rot, bone, pz.rot_x(-angle) @ pz.world_rotation(rot, bone))
    return rot, bm.forward(phenotype, rot, facial)


def _head_turn(base: Mapping[str, np.ndarray], yaw: float, pitch: float) -> dict[str, np.ndarray]:
    """The pose with the neck chain turned by yaw/pitch (degrees, torso frame), shared along it."""
    rot = dict(base)
    torso = pz.world_rotation(base, "spine01")
    turn = pz.rot_z(yaw) @ pz.rot_x(-pitch)
    turn_vec = _rotvec(turn)
    partial = np.eye(3)
    for bone, share in _NECK_CHAIN:
        partial = partial @ np.asarray(base.get(bone, np.eye(3)))[:3, :3]
        pz.set_world(rot, bone, torso @ _from_rotvec(share * turn_vec) @ partial)
    return rot


def _solve_head(base: Mapping[str, np.ndarray], want: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Neck/head rotations that point the face along `want` (model frame) within the limits,
    and the face direction they give. Pure rotation algebra, no forward pass."""
    torso = pz.world_rotation(base, "spine01")
    yaw_t, pitch_t = _yaw_pitch(torso.T @ want)
    yaw_t = float(np.clip(yaw_t, -HEAD_YAW_LIMIT, HEAD_YAW_LIMIT))
    pitch_t = float(np.clip(pitch_t, -HEAD_PITCH_LIMIT, HEAD_PITCH_LIMIT))
    yaw = pitch = 0.0
    for _ in range(6):  # the pose's own neck bend makes the angles not quite additive
        rot = _head_turn(base, yaw, pitch)
        face = pz.world_rotation(rot, "head") @ bm.BODY_FORWARD
        y, p = _yaw_pitch(torso.T @ face)
        yaw += yaw_t - y
        pitch += pitch_t - p
    rot = _head_turn(base, yaw, pitch)
    return rot, pz.world_rotation(rot, "head") @ bm.BODY_FORWARD


def _aim_eyes(rot: dict[str, np.ndarray], face: np.ndarray, want: np.ndarray) -> None:
    """Turn the eyes toward `want` by what the head could not, up to EYE_LIMIT."""
    axis = np.cross(face, want)
    s = float(np.linalg.norm(axis))
    if s < 1e-9:
        return
    angle = min(float(np.arctan2(s, np.dot(face, want))), np.radians(EYE_LIMIT))
    head = pz.world_rotation(rot, "head")
    for eye in ("eye.L", "eye.R"):
        pz.set_world(rot, eye, pz.axis_angle(axis / s, angle) @ head)


def _eyes_centre(out: bm.BodyOutput) -> np.ndarray:
    return 0.5 * (out.bone_position("eye.L") + out.bone_position("eye.R"))


def _look_at(rot, out, phenotype, facial, world_to_model: np.ndarray, target: np.ndarray):
    """Turn head and eyes toward a world target: solve, pose, solve again from the new head."""
    base = rot
    for _ in range(2):
        want = _unit(_apply(world_to_model, target) - _eyes_centre(out))
        rot, face = _solve_head(base, want)
        _aim_eyes(rot, face, want)
        out = bm.forward(phenotype, rot, facial)
    return rot, out


def _palm(out: bm.BodyOutput, side: str) -> np.ndarray:
    return 0.5 * (out.bone_position(f"wrist.{side}") + out.bone_position(f"finger3-1.{side}"))


def _held_point(spec: pz.PoseSpec, palms: dict[str, np.ndarray], head: np.ndarray) -> np.ndarray:
    """Where a held object goes: between or in the hands, nudged toward the face."""
    p = 0.5 * (palms["left"] + palms["right"]) if spec.held_hand == "both" else palms[spec.held_hand]
    offset = _HELD_OFFSET.get(spec.holds or "", 0.0)
    if spec.holds == "laptop":
        return p + np.array([0.0, 0.0, offset])
    return p + offset * _unit(head - p)


def place_person(
    pose_name: str,
    phenotype: Mapping[str, float],
    anchor_position: Sequence[float],
    anchor_facing: Sequence[float],
    support_height: float = 0.0,
    *,
    rng: np.random.Generator,
    gaze_target: Sequence[float] | str | None = None,
    facial: Mapping[str, float] | None = None,
    name: str = "person",
) -> PlacedBody:
    """Pose a body and place it in the world.

    anchor_position: the feet (standing; z ignored, soles at `support_height`), the hips
    (sitting; the buttocks at `support_height`) or the body centre (lying; the back at
    `support_height`). anchor_facing: where the face looks (lying: where the head points).
    The anchor's z is not used: `support_height` gives the height. gaze_target: a world
    point to turn the head and eyes toward, "held" for the pose's own held object point, or
    None to keep the pose's head. name: prefix of the mesh and material names (pass the
    person's entity id so that names are unique in a scene).
    """
    spec = pz.get_pose(pose_name)
    pheno = bm.check_phenotype(phenotype)
    facial = {k: float(v) for k, v in (facial or {}).items()}
    rot = spec.build(rng)
    out = bm.forward(pheno, rot, facial)
    if spec.contact == "seat":
        rot, out = _fit_feet(rot, out, pheno, facial, float(support_height))
    elif spec.contact == "back":
        rot, out = _fit_heels(rot, out, pheno, facial)
    transform = np.eye(4)
    transform[:3, :3] = root_rotation(spec.posture, np.asarray(anchor_facing, dtype=np.float64))
    transform[:3, 3] = _translation(spec, out, transform[:3, :3], anchor_position, float(support_height))
    if gaze_target is not None:
        inverse = np.linalg.inv(transform)
        if isinstance(gaze_target, str):
            if gaze_target != "held":
                raise ValueError(f"gaze_target must be a point, 'held' or None, got {gaze_target!r}")
            # The hands do not move with the head: the held point is known before the turn.
            palms = {side: _palm(out, s) for side, s in (("left", "L"), ("right", "R"))}
            target = _apply(transform, _held_point(spec, palms, _eyes_centre(out)))
        else:
            target = np.asarray(gaze_target, dtype=np.float64).reshape(3)
        rot, out = _look_at(rot, out, pheno, facial, inverse, target)
    return _assemble(spec, pheno, rot, out, transform, facial, sample_appearance(pheno, rng), name)


# --- assembling meshes ---------------------------------------------------------------------

_SKIN_TONES = (
    (0.93, 0.78, 0.67),
    (0.87, 0.68, 0.56),
    (0.78, 0.58, 0.45),
    (0.65, 0.46, 0.34),
    (0.50, 0.34, 0.24),
    (0.36, 0.24, 0.17),
)
_HAIR = ((0.05, 0.04, 0.04), (0.17, 0.1, 0.06), (0.33, 0.2, 0.1), (0.65, 0.5, 0.3), (0.45, 0.2, 0.08))
_GREY_HAIR = (0.62, 0.6, 0.58)
_CLOTH = (
    (0.15, 0.2, 0.35),
    (0.55, 0.1, 0.12),
    (0.2, 0.4, 0.25),
    (0.75, 0.72, 0.65),
    (0.3, 0.3, 0.32),
    (0.85, 0.55, 0.2),
    (0.45, 0.3, 0.5),
    (0.9, 0.9, 0.88),
    (0.1, 0.1, 0.12),
    (0.35, 0.55, 0.7),
)
PART_NAMES = ("skin", "hair", "eyes", "top", "bottom", "shoes")
_ROUGHNESS = {"skin": 0.55, "hair": 0.8, "eyes": 0.2, "top": 0.85, "bottom": 0.85, "shoes": 0.5}


def _rgb(c) -> tuple[float, float, float]:
    return (float(c[0]), float(c[1]), float(c[2]))


def sample_appearance(phenotype: Mapping[str, float], rng: np.random.Generator) -> Appearance:
    """Skin tone, hair, clothing colours and sleeves; hair greys and skin darkens a little with age."""
    pheno = bm.check_phenotype(phenotype)
    base = np.array(_SKIN_TONES[int(rng.integers(len(_SKIN_TONES)))])
    skin = np.clip(base * (1.0 - 0.04 * pheno["age"]) + rng.uniform(-0.03, 0.03, 3), 0.05, 1.0)
    hair = np.array(_HAIR[int(rng.integers(len(_HAIR)))])
    grey = float(np.clip((bm.anny_to_age(pheno["age"]) - 45.0) / 25.0, 0.0, 1.0)) * rng.uniform(0.5, 1.0)
    hair = (1.0 - grey) * hair + grey * np.array(_GREY_HAIR)
    top, bottom = rng.choice(len(_CLOTH), size=2, replace=False)
    shoes = np.clip(np.full(3, rng.uniform(0.05, 0.35)) + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0)
    colours = {
        "skin": _rgb(skin),
        "hair": _rgb(hair),
        "eyes": (0.28, 0.22, 0.19),
        "top": _CLOTH[int(top)],
        "bottom": _CLOTH[int(bottom)],
        "shoes": _rgb(shoes),
    }
    # Bald heads more often on older men.
    bald = rng.uniform() < 0.05 + 0.3 * (pheno["gender"] < 0.5) * (bm.anny_to_age(pheno["age"]) > 50)
    return Appearance(colours, long_sleeves=bool(rng.uniform() < 0.5), hair=not bald)


@functools.cache
def _rest() -> bm.BodyOutput:
    """The default body at rest (model frame), to draw part borders on once."""
    return bm.forward({})


def _hair_mask() -> np.ndarray:
    """The scalp: head vertices above the forehead and at the back of the head."""
    eyes = _eyes_centre(_rest())
    v = _rest().vertices
    head = _group(("head",))
    hairline = v[:, 2] > eyes[2] + 0.065
    temples = (v[:, 1] > eyes[1] + 0.035) & (v[:, 2] > eyes[2] + 0.035)
    back = (v[:, 1] > eyes[1] + 0.1) & (v[:, 2] > eyes[2] - 0.06)
    return head & (hairline | temples | back)


@functools.cache
def _part_split(long_sleeves: bool, hair: bool) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """For each of PART_NAMES: its vertex indices and re-indexed faces."""
    top = ["spine04", "spine03", "spine02", "spine01", "clavicle.", "shoulder01.", "upperarm"]
    if long_sleeves:
        top.append("lowerarm")
    labels = np.zeros(len(bm.dominant_bone()), dtype=np.int64)
    if hair:
        labels[_hair_mask()] = 1
    labels[_group(("eye.",))] = 2
    labels[_group(tuple(top))] = 3
    labels[_group(("spine05", "pelvis.", "upperleg", "lowerleg"))] = 4
    labels[_group(_FOOT)] = 5
    faces = bm.triangles()
    face_labels = labels[faces].max(axis=1)  # a face on a border goes to the later part
    out = []
    for part in range(len(PART_NAMES)):
        f = faces[face_labels == part]
        verts, inverse = np.unique(f, return_inverse=True)
        out.append((verts, inverse.reshape(-1, 3)))
    return tuple(out)


def _material_name(name: str, part: str) -> str:
    safe = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return f"{safe if safe and not safe[0].isdigit() else '_' + safe}_{part}"


def _meshes(vertices: np.ndarray, looks: Appearance, name: str) -> tuple[MeshData, list[MeshData]]:
    """The whole body (skin) and its coloured parts, from world vertices."""
    mats = {
        p: Material(name=_material_name(name, p), base_color=looks.colours[p], roughness=_ROUGHNESS[p])
        for p in PART_NAMES
    }
    whole = MeshData(f"{name}_body", vertices, bm.triangles(), mats["skin"])
    parts = [
        MeshData(f"{name}_{p}", vertices[verts], faces, mats[p])
        for p, (verts, faces) in zip(PART_NAMES, _part_split(looks.long_sleeves, looks.hair), strict=True)
        if len(faces)
    ]
    return whole, parts


def _assemble(spec, pheno, rot, out, transform, facial, looks: Appearance, name: str) -> PlacedBody:
    r = transform[:3, :3]
    vertices = _apply(transform, out.vertices)
    whole, parts = _meshes(vertices, looks, name)
    head = _apply(transform, _eyes_centre(out))
    palms = {side: _apply(transform, _palm(out, s)) for side, s in (("left", "L"), ("right", "R"))}
    gaze = _unit(r @ (out.bone_rotation("head") @ bm.BODY_FORWARD))
    contact = vertices[_contact(spec.contact, out, _apply(np.pad(r, ((0, 1), (0, 1))), out.vertices))]
    pose = {}
    for bone in sorted(rot):
        v = _rotvec(rot[bone])
        if float(np.linalg.norm(v)) > 1e-12:
            pose[bone] = (float(v[0]), float(v[1]), float(v[2]))
    return PlacedBody(
        mesh=whole,
        parts=parts,
        head_position=head,
        gaze_direction=gaze,
        pose=pose,
        phenotype=dict(pheno),
        posture=spec.posture,
        pose_name=spec.name,
        root_transform=transform.copy(),
        hand_positions=palms,
        held_object_point=_held_point(spec, palms, head),
        holds=spec.holds,
        contact_point=contact,
        facial_actions=dict(facial),
        appearance=looks,
        rotations={b: np.asarray(m, dtype=np.float64)[:3, :3].copy() for b, m in rot.items()},
    )


def reposed_meshes(placed: PlacedBody, facial: Mapping[str, float]) -> tuple[MeshData, list[MeshData]]:
    """The body's whole mesh and parts with other facial actions: same pose, shape, placement."""
    out = bm.forward(placed.phenotype, placed.rotations, {k: float(v) for k, v in facial.items()})
    vertices = _apply(placed.root_transform, out.vertices)
    return _meshes(vertices, placed.appearance, placed.mesh.name.removesuffix("_body"))


# --- penetration ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Convex:
    planes: np.ndarray  # (F, 4): n.x + d <= 0 inside, n outward unit
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class _Solid:
    """A closed but non-convex component: inside by winding number, depth by surface distance."""

    triangles: np.ndarray  # (F, 3, 3)
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class Obstacle:
    """An obstacle mesh prepared for penetration tests: its parts, convex or closed."""

    parts: tuple[Any, ...]
    lower: np.ndarray
    upper: np.ndarray


def _weld(vertices: np.ndarray, faces: np.ndarray, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident vertices, so unwelded (flat-shaded) primitives stay one component."""
    keys = np.round(vertices / tol).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return vertices[first], inverse.reshape(-1)[faces]


def _components(n_vertices: int, faces: np.ndarray) -> list[np.ndarray]:
    """Face index arrays of the mesh's connected components."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(graph, directed=False)
    face_labels = labels[faces[:, 0]]
    order = np.argsort(face_labels, kind="stable")
    splits = np.flatnonzero(np.diff(face_labels[order])) + 1
    return np.split(order, splits)


def _closed(faces: np.ndarray) -> bool:
    """Every edge shared by an even number of faces: one closed surface, or closed pieces
    welded where they touch (two boxes sharing an edge give it four faces)."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts % 2 == 0))


def _on_hull(vertices: np.ndarray, faces: np.ndarray, planes: np.ndarray, tol: float = 1e-4) -> bool:
    """Whether every face's centroid lies on the hull's surface: a closed mesh is then convex.

    (Comparing volumes instead miscounts pieces that overlap, and a union of boxes can have
    every vertex on its hull while not being convex.)"""
    centroids = vertices[faces].mean(axis=1)
    gap = np.abs(np.einsum("pi,fi->pf", centroids, planes[:, :3]) + planes[:, 3]).min(axis=1)
    return bool(gap.max() <= tol)


def _part(vertices: np.ndarray, faces: np.ndarray):
    """A convex part (its hull) or, for a closed non-convex component, the solid itself."""
    from scipy.spatial import ConvexHull, QhullError

    used = np.unique(faces)
    points = vertices[used]
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None  # flat or degenerate: nothing to be inside of
    lower, upper = points.min(axis=0), points.max(axis=0)
    if _closed(faces) and not _on_hull(vertices, faces, hull.equations):
        return _Solid(vertices[faces], lower, upper)
    # Not convex but open too: the hull is the conservative stand-in.
    return _Convex(hull.equations.copy(), lower, upper)


def prepare_obstacle(mesh: MeshData) -> Obstacle:
    """Split an obstacle mesh into parts once, to test many bodies against it."""
    vertices, faces = _weld(mesh.vertices, mesh.faces)
    parts = tuple(p for comp in _components(len(vertices), faces) if (p := _part(vertices, faces[comp])))
    if not parts:
        return Obstacle((), np.full(3, np.inf), np.full(3, -np.inf))
    return Obstacle(parts, np.min([p.lower for p in parts], 0), np.max([p.upper for p in parts], 0))


def _convex_depth(planes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Depth of each point inside a convex part (negative outside)."""
    signed = np.einsum("pi,fi->pf", points, planes[:, :3]) + planes[:, 3]  # einsum: no BLAS threads
    return -signed.max(axis=1)


# Vectors below are tuples of three same-shaped component arrays: for (points x triangles)
# blocks this is several times faster in numpy than (..., 3) arrays.


def _sub(u, v):
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _blocks(triangles: np.ndarray, points: np.ndarray, size: int = 64):
    """Per block of triangles: the points (P, 1) and the triangle corners (1, F), as components."""
    p = tuple(points[:, k, None] for k in range(3))
    for start in range(0, len(triangles), size):
        tri = triangles[start : start + size]
        yield p, [tuple(tri[None, :, corner, k] for k in range(3)) for corner in range(3)]


def _winding(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of each point w.r.t. a closed triangle soup (~1 inside),
    from the triangles' solid angles (Van Oosterom and Strackee)."""
    total = np.zeros(len(points))
    for p, (ta, tb, tc) in _blocks(triangles, points):
        a, b, c = _sub(ta, p), _sub(tb, p), _sub(tc, p)
        la, lb, lc = np.sqrt(_dot(a, a)), np.sqrt(_dot(b, b)), np.sqrt(_dot(c, c))
        det = _dot(a, _cross(b, c))
        dot = la * lb * lc + _dot(a, b) * lc + _dot(b, c) * la + _dot(c, a) * lb
        total += np.arctan2(det, dot).sum(axis=1)
    return np.abs(total) / (2.0 * np.pi)


def _segment_distance2(p, e0, e1):
    """Squared distance from points to segments e0-e1."""
    e = _sub(e1, e0)
    t = np.clip(_dot(_sub(p, e0), e) / np.maximum(_dot(e, e), 1e-30), 0.0, 1.0)
    d = _sub(p, (e0[0] + t * e[0], e0[1] + t * e[1], e0[2] + t * e[2]))
    return _dot(d, d)


def _surface_distance(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest triangle: to its plane where the point projects
    inside the triangle, else to its nearest edge."""
    best = np.full(len(points), np.inf)
    for p, (a, b, c) in _blocks(triangles, points):
        ab, ac, ap = _sub(b, a), _sub(c, a), _sub(p, a)
        n = _cross(ab, ac)
        nn = np.maximum(_dot(n, n), 1e-30)
        # Barycentric coordinates of the projection of p onto the plane.
        u = _dot(_cross(ap, ac), n) / nn
        v = _dot(_cross(ab, ap), n) / nn
        plane2 = _dot(ap, n) ** 2 / nn
        inside = (u >= 0) & (v >= 0) & (u + v <= 1)
        edges = np.minimum(_segment_distance2(p, a, b), _segment_distance2(p, b, c))
        edges = np.minimum(edges, _segment_distance2(p, c, a))
        best = np.minimum(best, np.where(inside, plane2, edges).min(axis=1))
    return np.sqrt(best)


def _part_depth(part, points: np.ndarray) -> float:
    near = np.all((points >= part.lower) & (points <= part.upper), axis=1)
    if not near.any():
        return 0.0
    pts = points[near]
    if isinstance(part, _Convex):
        return max(0.0, float(_convex_depth(part.planes, pts).max()))
    pts = _sample(pts, _SOLID_POINTS)  # the exact test is slower: fewer points
    inside = _winding(part.triangles, pts) > 0.5
    if not inside.any():
        return 0.0
    return float(_surface_distance(part.triangles, pts[inside]).max())


def _sample(points: np.ndarray, max_points: int) -> np.ndarray:
    step = max(1, int(np.ceil(len(points) / max_points)))
    return points[::step]


def penetration_depth(
    body: MeshData | PlacedBody,
    obstacles: Sequence[MeshData | Obstacle],
    support: MeshData | Obstacle | None = None,
    support_allowance: float = 0.03,
    max_points: int = 2000,
) -> float:
    """How deep (m) the body's vertices (a fixed subsample) reach inside the obstacles.

    The support (the seat, bed or sofa the body rests on, which may also be among the
    obstacles: pass the same object) is allowed `support_allowance` of sinking, as a cushion
    would give."""
    mesh = body.mesh if isinstance(body, PlacedBody) else body
    points = _sample(mesh.vertices, max_points)
    lower, upper = points.min(axis=0), points.max(axis=0)
    prepared_support = prepare_obstacle(support) if isinstance(support, MeshData) else support
    deepest = 0.0
    for item in obstacles:
        if item is support:
            continue
        ob = prepare_obstacle(item) if isinstance(item, MeshData) else item
        deepest = max(deepest, _obstacle_depth(ob, points, lower, upper))
    if prepared_support is not None:
        sunk = _obstacle_depth(prepared_support, points, lower, upper)
        deepest = max(deepest, sunk - support_allowance)
    return deepest


def _obstacle_depth(ob: Obstacle, points: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    if np.any(ob.lower > upper) or np.any(ob.upper < lower):
        return 0.0
    return max((_part_depth(p, points) for p in ob.parts), default=0.0)


def penetrates(
    body: MeshData | PlacedBody,
    obstacles: Sequence[MeshData | Obstacle],
    tolerance: float = 0.02,
    support: MeshData | Obstacle | None = None,
) -> bool:
    """Whether the body reaches more than `tolerance` into any obstacle."""
    return penetration_depth(body, obstacles, support=support) > tolerance


# Body segments for person-person tests, each close to convex: (bone prefixes, side or None).
_SEGMENTS: tuple[tuple[tuple[str, ...], str | None], ...] = (
    (("head", "neck", "eye."), None),
    (("spine01", "spine02", "spine03", "clavicle.", "shoulder01."), None),
    (("spine04", "spine05", "pelvis."), None),
    *(
        (prefixes, side)
        for side in "LR"
        for prefixes in (
            ("upperarm",),
            ("lowerarm",),
            ("wrist", "finger", "metacarpal"),
            ("upperleg",),
            ("lowerleg",),
            ("foot", "toe"),
        )
    ),
)


@functools.cache
def _segment_masks() -> tuple[np.ndarray, ...]:
    """Vertex masks of the body segments."""
    return tuple(
        _group(prefixes) if side is None else _group(prefixes) & _side_mask(side)
        for prefixes, side in _SEGMENTS
    )


def _segment_hulls(vertices: np.ndarray) -> list[_Convex]:
    from scipy.spatial import ConvexHull

    hulls = []
    for mask in _segment_masks():
        pts = vertices[mask]
        hulls.append(_Convex(ConvexHull(pts).equations.copy(), pts.min(axis=0), pts.max(axis=0)))
    return hulls


def _body_vertices(body: MeshData | PlacedBody) -> np.ndarray:
    vertices = body.mesh.vertices if isinstance(body, PlacedBody) else body.vertices
    if len(vertices) != len(bm.dominant_bone()):
        raise ValueError("bodies_overlap needs whole body meshes from place_person")
    return vertices


def bodies_overlap(a: MeshData | PlacedBody, b: MeshData | PlacedBody, tolerance: float = 0.02) -> bool:
    """Whether two people's bodies interpenetrate by more than `tolerance` (m): each body's
    vertices (a subsample) against the other's segment hulls (head, chest, limbs ...)."""
    va, vb = _body_vertices(a), _body_vertices(b)
    if np.any(va.min(0) > vb.max(0) + tolerance) or np.any(vb.min(0) > va.max(0) + tolerance):
        return False
    for points, other in ((va, vb), (vb, va)):
        pts = _sample(points, 2000)
        for hull in _segment_hulls(other):
            if _part_depth(hull, pts) > tolerance:
                return True
    return False
