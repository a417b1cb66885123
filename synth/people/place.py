"""Placing a posed body in the world: on its support, facing its anchor, looking at a target.

The body model works in its own frame (Z up, facing -Y, root at the pelvis). `place_person`
poses it, turns it about Z to face the anchor (for lying: lays it on its back with the head
toward the anchor's facing), moves it so that its contact rests on the support, turns the
neck and head toward the gaze target and returns the world-space mesh with what the
composer needs: head, gaze, hands and the point a held object goes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from s3dsg.entities import BodyParameters, HumanState
from s3dsg.mesh import MeshData
from synth.people import body as bm
from synth.people import poses as pz
from synth.people.appearance import Appearance, body_meshes, sample_appearance
from synth.people.skeleton import (
    BACK,
    FOOT,
    SEAT,
    eyes_centre,
    palm,
    side_mask,
    transform_points,
    unit,
    vertex_group,
)

HEAD_YAW_LIMIT = 70.0  # degrees either way, relative to the torso
HEAD_PITCH_LIMIT = 40.0
EYE_LIMIT = 25.0  # what the eyes add beyond the head's limits
# Cumulative share of the head turn reached at each bone of the neck chain.
_NECK_CHAIN = (("neck01", 0.2), ("neck02", 0.4), ("neck03", 0.6), ("head", 1.0))
_HELD_OFFSET = {"book": 0.05, "phone": 0.03, "tablet": 0.03, "laptop": -0.03}  # towards the head (m)
# Degrees each finger joint of a holding hand curls by, per held thing (a grasp).
GRASP_DEG = {"book": 12.0, "phone": 28.0, "tablet": 15.0, "remote": 35.0, "cup": 40.0, "spatula": 45.0}

_MAX_SHIN_SWING = 70.0  # degrees forward of vertical


def _yaw_pitch(v: np.ndarray) -> tuple[float, float]:
    """Yaw (to the body's left, about +Z) and pitch (up) in degrees of a model-frame direction."""
    v = unit(v)
    return float(np.degrees(np.arctan2(v[0], -v[1]))), float(np.degrees(np.arcsin(np.clip(v[2], -1, 1))))


def _rotvec(matrix: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(matrix)[:3, :3]).as_rotvec()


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
    hand_directions: dict[str, np.ndarray]  # "left"/"right" -> unit, wrist toward the middle finger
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
        """The record of the body model's inputs (phenotype, axis-angle pose, placement)."""
        placement = tuple(tuple(float(x) for x in row) for row in np.asarray(self.root_transform))
        return BodyParameters(
            model="anny", phenotype=dict(self.phenotype), pose=dict(self.pose), model_to_world=placement
        )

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
    f = unit(f)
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
    return vertex_group(SEAT) & (forward <= 0.5 * abs(hip[1] - knee[1]) + 0.02)


def _contact(posture_contact: str, out: bm.BodyOutput, rotated: np.ndarray) -> np.ndarray:
    """Index of the contact vertex: the lowest one of the contact region after rotation."""
    if posture_contact == "feet":
        mask = vertex_group(FOOT)
    elif posture_contact == "seat":
        mask = _seat_mask(out)
    else:
        mask = vertex_group(BACK)
    idx = np.flatnonzero(mask)
    return int(idx[np.argmin(rotated[idx, 2])])


def _translation(spec: pz.PoseSpec, out: bm.BodyOutput, rot: np.ndarray, anchor, height: float) -> np.ndarray:
    """World translation putting the contact on the support and the body on the anchor."""
    m = np.eye(4)
    m[:3, :3] = rot
    v = transform_points(m, out.vertices)
    z = v[_contact(spec.contact, out, v), 2]
    if spec.contact == "feet":
        xy = v[vertex_group(FOOT), :2].mean(axis=0)  # between the feet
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
    sole_z = v[vertex_group(FOOT), 2].min()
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
        foot = out.vertices[vertex_group((f"foot.{side}", "toe")) & side_mask(side)] - ankle
        for deg in np.arange(0.0, max_deg + 0.25, 0.5):
            r = pz.rot_x(float(deg))
            lowest = (foot[:, 1] * r[2, 1] + foot[:, 2] * r[2, 2]).min() + ankle[2]
            if lowest <= floor_z:
                break
        pz.set_world(rot, f"foot.{side}", pz.rot_x(float(deg)) @ pz.world_rotation(rot, f"foot.{side}"))
    return rot, bm.forward(phenotype, rot, facial)


def _fit_heels(rot, out, phenotype, facial):
    """Lying: raise straight legs at the hips until the heels no longer sink below the back.
    The back is +Y in the model frame, so 'below' is the largest y."""
    sink = out.vertices[vertex_group(FOOT), 1].max() - out.vertices[vertex_group(BACK), 1].max()
    if sink <= 0.003:
        return rot, out
    hip = out.bone_position("upperleg01.L")
    heel = out.vertices[vertex_group(FOOT), :].mean(axis=0)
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
        pz.set_world(rot, bone, torso @ pz.from_rotvec(share * turn_vec) @ partial)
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


def _look_at(rot, out, phenotype, facial, world_to_model: np.ndarray, target: np.ndarray):
    """Turn head and eyes toward a world target: solve, pose, solve again from the new head."""
    base = rot
    for _ in range(2):
        want = unit(transform_points(world_to_model, target) - eyes_centre(out))
        rot, face = _solve_head(base, want)
        _aim_eyes(rot, face, want)
        out = bm.forward(phenotype, rot, facial)
    return rot, out


def grasp(rot: pz.Rotations, out: bm.BodyOutput, spec: pz.PoseSpec) -> pz.Rotations:
    """A copy of `rot` with the holding hand's fingers curled about the hand's width (index to
    little finger) by `GRASP_DEG` per joint, so the hand closes on what it holds."""
    rot = dict(rot)
    degrees = GRASP_DEG.get(spec.holds or "", 0.0)
    sides = {"both": "LR", "left": "L", "right": "R"}[spec.held_hand]
    for s in sides:
        across = unit(out.bone_position(f"finger2-1.{s}") - out.bone_position(f"finger5-1.{s}"))
        curl = pz.axis_angle(across, np.radians(degrees if s == "R" else -degrees))
        for k in range(2, 6):
            for j in (1, 2, 3):
                bone = f"finger{k}-{j}.{s}"
                pz.set_world(rot, bone, curl @ pz.world_rotation(rot, bone))
    return rot


def _held_point(spec: pz.PoseSpec, palms: dict[str, np.ndarray], head: np.ndarray) -> np.ndarray:
    """Where a held object goes: between or in the hands, nudged toward the face."""
    p = 0.5 * (palms["left"] + palms["right"]) if spec.held_hand == "both" else palms[spec.held_hand]
    offset = _HELD_OFFSET.get(spec.holds or "", 0.0)
    if spec.holds == "laptop":
        return p + np.array([0.0, 0.0, offset])
    return p + offset * unit(head - p)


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
    if spec.holds in GRASP_DEG:
        rot = grasp(rot, out, spec)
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
            palms = {side: palm(out, s) for side, s in (("left", "L"), ("right", "R"))}
            target = transform_points(transform, _held_point(spec, palms, eyes_centre(out)))
        else:
            target = np.asarray(gaze_target, dtype=np.float64).reshape(3)
        rot, out = _look_at(rot, out, pheno, facial, inverse, target)
    return _assemble(spec, pheno, rot, out, transform, facial, sample_appearance(pheno, rng), name)


def _assemble(spec, pheno, rot, out, transform, facial, looks: Appearance, name: str) -> PlacedBody:
    r = transform[:3, :3]
    vertices = transform_points(transform, out.vertices)
    whole, parts = body_meshes(vertices, looks, name)
    head = transform_points(transform, eyes_centre(out))
    palms = {side: transform_points(transform, palm(out, s)) for side, s in (("left", "L"), ("right", "R"))}
    gaze = unit(r @ (out.bone_rotation("head") @ bm.BODY_FORWARD))
    pointing = {
        side: unit(r @ (out.bone_position(f"finger3-1.{s}") - out.bone_position(f"wrist.{s}")))
        for side, s in (("left", "L"), ("right", "R"))
    }
    contact = vertices[
        _contact(spec.contact, out, transform_points(np.pad(r, ((0, 1), (0, 1))), out.vertices))
    ]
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
        hand_directions=pointing,
        held_object_point=_held_point(spec, palms, head),
        holds=spec.holds,
        contact_point=contact,
        facial_actions=dict(facial),
        appearance=looks,
        rotations={b: np.asarray(m, dtype=np.float64)[:3, :3].copy() for b, m in rot.items()},
    )


def reposed_meshes(placed: PlacedBody, facial: Mapping[str, float]) -> tuple[MeshData, list[MeshData]]:
    """The body's whole mesh and parts with other facial actions: same pose, shape, placement
    (from the body's face basis: one model pass per action, not per call)."""
    from synth.people.face_basis import posed_vertices

    vertices = posed_vertices(placed.phenotype, placed.rotations, placed.root_transform, facial)
    return body_meshes(vertices, placed.appearance, placed.mesh.name.removesuffix("_body"))
