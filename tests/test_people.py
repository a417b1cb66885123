"""synth.people: phenotypes, poses, placement on supports, head turns, penetration, faces."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from s3dsg.mesh import Material, MeshData
from s3dsg.scene import HumanFrame
from synth.people import (
    FACIAL_ACTIONS,
    bodies_overlap,
    face_mesh,
    facial_track,
    head_track,
    penetrates,
    penetration_depth,
    place_person,
    pose_names,
    prepare_obstacle,
    sample_phenotype,
)
from synth.people import body as bm
from synth.people import place as pl
from synth.people import poses as pz
from synth.people import skeleton as sk

SEAT = 0.45
MATTRESS = 0.55


def _box(lower, upper) -> MeshData:
    """A closed axis-aligned box mesh."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    faces = [
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
        [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],
    ]  # fmt: skip
    return MeshData("box", corners, np.array(faces), Material(name="box"))


def _angle(u, v) -> float:
    u, v = np.asarray(u, float), np.asarray(v, float)
    return float(np.degrees(np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))))


def _person(pose: str, anchor, facing, height: float, seed: int = 0, **kw):
    rng = np.random.default_rng(seed)
    return place_person(pose, sample_phenotype(rng), anchor, facing, height, rng=rng, **kw)


@pytest.fixture(scope="module")
def seated():
    return _person("sitting", (1.0, 2.0, SEAT), (0.0, -1.0, 0.0), SEAT, seed=3)


def test_import_does_not_import_torch():
    code = "import sys, synth.people; print(any(m.split('.')[0] in ('torch', 'anny') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_sampled_phenotypes_are_varied_adults():
    rng = np.random.default_rng(0)
    samples = [sample_phenotype(rng) for _ in range(200)]
    for p in samples:
        assert set(p) == set(bm.PHENOTYPE_KEYS)
        assert all(0.0 <= v <= 1.0 for v in p.values())
        assert bm.anny_to_age(p["age"]) >= 25.0
        assert 1.45 <= bm.stature(p) <= 2.0
    genders = np.array([p["gender"] for p in samples])
    assert (genders < 0.5).mean() > 0.3 and (genders > 0.5).mean() > 0.3
    assert np.ptp([p["weight"] for p in samples]) > 0.4


def test_stature_formula_matches_the_model():
    rng = np.random.default_rng(1)
    for _ in range(3):
        p = sample_phenotype(rng)
        z = bm.forward(p).vertices[:, 2]
        assert abs((z.max() - z.min()) - bm.stature(p)) < 0.02


def test_tabled_rest_directions_match_the_model():
    out = bm.forward(sample_phenotype(np.random.default_rng(2)))
    for base, child in pz.AIM_CHILD.items():
        for side in "LR":
            d = out.bone_position(f"{child}.{side}") - out.bone_position(f"{base}.{side}")
            assert _angle(d, pz.rest_direction(f"{base}.{side}")) < 5.0


@pytest.mark.parametrize("pose", ["standing", "cooking", "talking", "standing_phone"])
def test_standing_soles_on_the_floor(pose):
    p = _person(pose, (0.5, -1.0, 0.0), (1.0, 0.0, 0.0), 0.0)
    foot = p.mesh.vertices[sk.vertex_group(sk.FOOT)]
    assert abs(foot[:, 2].min()) < 0.01
    assert p.mesh.vertices[:, 2].min() > -0.01
    assert p.posture == "standing"
    assert np.linalg.norm(foot[:, :2].mean(0) - [0.5, -1.0]) < 0.01


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_seated_contact_at_seat_height_and_feet_near_the_floor(seed):
    p = _person("sitting", (1.0, 2.0, SEAT), (0.0, -1.0, 0.0), SEAT, seed=seed)
    assert p.posture == "sitting"
    assert abs(p.contact_point[2] - SEAT) < 0.02
    assert p.mesh.vertices[sk.vertex_group(sk.SEAT), 2].min() > SEAT - 0.02  # buttocks and thighs
    foot = p.mesh.vertices[sk.vertex_group(sk.FOOT)]
    assert -0.02 < foot[:, 2].min() < 0.05
    hips = p.root_transform[:3, 3]  # the root (pelvis) is the model origin
    assert np.linalg.norm(hips[:2] - [1.0, 2.0]) < 1e-9


def test_lying_back_on_the_mattress_and_spine_horizontal():
    facing = np.array([0.0, 1.0, 0.0])
    p = _person("lying", (2.0, 1.0, MATTRESS), facing, MATTRESS)
    assert p.posture == "lying"
    back = p.mesh.vertices[sk.vertex_group(sk.BACK)]
    assert abs(back[:, 2].min() - MATTRESS) < 0.02
    assert p.mesh.vertices[:, 2].min() > MATTRESS - 0.03
    spine = _apply(p, bm.forward(p.phenotype, p.rotations).bone_position("neck01"))
    pelvis = p.root_transform[:3, 3]
    assert _angle(spine - pelvis, facing) < 12.0  # horizontal, head toward the facing
    assert p.gaze_direction[2] > 0.9  # face up
    centre = 0.5 * (p.bounds[0] + p.bounds[1])
    assert np.linalg.norm(centre[:2] - [2.0, 1.0]) < 1e-9


def _apply(p, point):
    return p.root_transform[:3, :3] @ point + p.root_transform[:3, 3]


@pytest.mark.parametrize("facing", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-1.0, -1.0, 0.0), (0.3, -1.0, 0.0)])
@pytest.mark.parametrize("pose", ["standing", "sitting"])
def test_facing_is_honoured(pose, facing):
    height = SEAT if pose == "sitting" else 0.0
    p = _person(pose, (0.0, 0.0, height), facing, height)
    ahead = p.head_position + 2.0 * np.array([facing[0], facing[1], 0.0]) / np.hypot(*facing[:2])
    p = _person(pose, (0.0, 0.0, height), facing, height, gaze_target=ahead)
    assert _angle(p.gaze_direction[:2], facing[:2]) < 20.0


@pytest.mark.parametrize("pose", ["standing", "sitting"])
def test_head_turns_to_a_target_60_degrees_left(pose):
    height = SEAT if pose == "sitting" else 0.0
    facing = np.array([0.0, -1.0, 0.0])
    base = _person(pose, (0.0, 0.0, height), facing, height)
    left = pz.rot_z(60.0) @ facing  # +60 deg about Z: the body's left
    target = base.head_position + 2.0 * left
    p = _person(pose, (0.0, 0.0, height), facing, height, gaze_target=target)
    assert _angle(p.gaze_direction, target - p.head_position) < 15.0
    assert _angle(p.gaze_direction, base.gaze_direction) > 40.0  # it really turned


def test_target_behind_is_clamped_to_the_neck_limits():
    facing = np.array([1.0, 0.0, 0.0])
    base = _person("standing", (0.0, 0.0, 0.0), facing, 0.0)
    p = _person("standing", (0.0, 0.0, 0.0), facing, 0.0, gaze_target=base.head_position - 3.0 * facing)
    assert np.isfinite(p.gaze_direction).all()
    assert abs(np.linalg.norm(p.gaze_direction) - 1.0) < 1e-9
    yaw = _angle(p.gaze_direction[:2], facing[:2])
    assert 50.0 < yaw < pl.HEAD_YAW_LIMIT + 8.0


def test_gaze_at_the_held_object():
    p = _person("sitting_reading", (0.0, 0.0, SEAT), (0.0, -1.0, 0.0), SEAT, gaze_target="held")
    assert p.holds == "book"
    assert _angle(p.gaze_direction, p.held_object_point - p.head_position) < 15.0
    hips = p.root_transform[:3, 3]
    assert -(p.held_object_point[1] - hips[1]) > 0.12  # in front of the body
    assert hips[2] < p.held_object_point[2] < p.head_position[2]


@pytest.mark.parametrize("pose", pose_names())
def test_every_pose_places(pose):
    spec = pz.get_pose(pose)
    height = {"standing": 0.0, "sitting": SEAT, "lying": MATTRESS}[spec.posture]
    p = _person(pose, (0.0, 0.0, height), (0.0, 1.0, 0.0), height, gaze_target=(0.0, 3.0, 1.2))
    assert p.posture == spec.posture
    assert np.isfinite(p.mesh.vertices).all()
    lower, upper = p.bounds
    for point in (p.held_object_point, *p.hand_positions.values(), p.head_position):
        assert np.all(point > lower - 0.1) and np.all(point < upper + 0.1)
    assert sum(len(m.faces) for m in p.parts) == len(p.mesh.faces)
    assert p.pose and all(len(v) == 3 and np.isfinite(v).all() for v in p.pose.values())


def test_state_for_the_scene_record(seated):
    state = seated.human_state("waiting")
    assert state.posture == "sitting" and state.activity == "waiting"
    assert state.body.phenotype == seated.phenotype and state.body.pose == seated.pose
    assert np.allclose(state.gaze_direction, seated.gaze_direction)


def test_low_seat_keeps_the_legs_sane():
    p = _person("sitting", (0.0, 0.0, 0.2), (0.0, -1.0, 0.0), 0.2)
    assert abs(p.contact_point[2] - 0.2) < 0.02
    assert np.isfinite(p.mesh.vertices).all() and p.bounds[1][2] < 1.3


def test_penetration_inside_and_beside_a_box():
    p = _person("standing", (0.0, 0.0, 0.0), (0.0, -1.0, 0.0), 0.0)
    inside = _box((-0.3, -0.3, 0.5), (0.3, 0.3, 1.0))
    beside = _box((0.6, -0.3, 0.0), (1.2, 0.3, 1.0))
    assert penetrates(p, [inside])
    assert penetration_depth(p.mesh, [inside]) > 0.1
    assert not penetrates(p, [beside])
    assert not penetrates(p, [prepare_obstacle(beside)])


def test_seated_body_does_not_penetrate_its_seat(seated):
    # A chair seat: top at 0.45, from 0.2 behind the hips to 0.25 in front of them.
    seat = _box((0.75, 1.75, 0.0), (1.25, 2.2, SEAT))
    assert not penetrates(seated, [seat])
    assert not penetrates(seated, [seat], support=seat)


def test_unwelded_and_non_convex_obstacles():
    p = _person("standing", (0.0, 0.0, 0.0), (0.0, -1.0, 0.0), 0.0)
    box = _box((-0.3, -0.3, 0.5), (0.3, 0.3, 1.0))
    soup = box.vertices[box.faces].reshape(-1, 3)  # flat-shaded: every face its own vertices
    unwelded = MeshData("soup", soup, np.arange(len(soup)).reshape(-1, 3), box.material)
    assert penetrates(p, [unwelded])
    # A closed ring around the body: its hull would contain the body, the ring does not.
    ring = _ring(inner=0.45, outer=0.6, height=2.0)
    assert [type(part).__name__ for part in prepare_obstacle(ring).parts] == ["_Solid"]
    assert not penetrates(p, [ring])


def _ring(inner: float, outer: float, height: float, n: int = 24) -> MeshData:
    """A closed annular prism around the origin (non-convex)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rings = [
        np.stack([r * np.cos(a), r * np.sin(a), np.full(n, z)], 1)
        for r in (inner, outer)
        for z in (0, height)
    ]
    v = np.concatenate(rings)  # inner bottom, inner top, outer bottom, outer top
    ib, it, ob, ot = (np.arange(n) + k * n for k in range(4))
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [[ob[i], ob[j], ot[j]], [ob[i], ot[j], ot[i]]]  # outer wall, facing out
        faces += [[ib[i], it[j], ib[j]], [ib[i], it[i], it[j]]]  # inner wall, facing in
        faces += [[it[i], ot[i], ot[j]], [it[i], ot[j], it[j]]]  # top
        faces += [[ib[i], ob[j], ob[i]], [ib[i], ib[j], ob[j]]]  # bottom
    return MeshData("ring", v, np.array(faces), Material(name="ring"))


def test_bodies_overlap():
    a = _person("standing", (0.0, 0.0, 0.0), (0.0, -1.0, 0.0), 0.0, seed=1)
    same = _person("standing", (0.1, 0.0, 0.0), (0.0, -1.0, 0.0), 0.0, seed=2)
    apart = _person("standing", (1.0, 0.0, 0.0), (0.0, -1.0, 0.0), 0.0, seed=2)
    assert bodies_overlap(a, same)
    assert not bodies_overlap(a, apart)


def test_same_seed_gives_identical_bytes_whatever_the_thread_count():
    import torch

    before = torch.get_num_threads()
    try:
        first = _person(
            "sitting_reading", (0.0, 0.0, SEAT), (1.0, 0.5, 0.0), SEAT, seed=9, gaze_target=(2, 2, 1)
        )
        torch.set_num_threads(2 if before == 1 else 1)
        again = _person(
            "sitting_reading", (0.0, 0.0, SEAT), (1.0, 0.5, 0.0), SEAT, seed=9, gaze_target=(2, 2, 1)
        )
    finally:
        torch.set_num_threads(before)
    assert first.mesh.vertices.tobytes() == again.mesh.vertices.tobytes()
    assert first.gaze_direction.tobytes() == again.gaze_direction.tobytes()
    assert first.pose == again.pose and first.phenotype == again.phenotype
    other = _person("sitting_reading", (0.0, 0.0, SEAT), (1.0, 0.5, 0.0), SEAT, seed=10)
    assert first.mesh.vertices.tobytes() != other.mesh.vertices.tobytes()


def test_speaker_track_moves_and_listener_track_is_still():
    speaker = facial_track(True, 40, np.random.default_rng(0))
    listener = facial_track(False, 40, np.random.default_rng(0))
    jaw = np.array([f["jawOpen"] for f in speaker])
    assert len(speaker) == 40 and all(set(f) == set(FACIAL_ACTIONS) for f in speaker)
    assert jaw.std() > 0.05 and jaw.min() >= 0.0 and jaw.max() <= 0.6
    assert len(set(np.round(jaw, 6))) > 20
    assert all(f == listener[0] for f in listener)
    assert facial_track(True, 40, np.random.default_rng(0)) == speaker


def test_head_track_and_face_mesh(seated):
    track = facial_track(True, 5, np.random.default_rng(1))
    frames = head_track(seated, track)
    assert [f.frame for f in frames] == list(range(5)) and isinstance(frames[0], HumanFrame)
    assert np.allclose(frames[0].head_position, seated.head_position)
    still = face_mesh(seated, {})
    assert still.vertices.tobytes() == seated.mesh.vertices.tobytes()
    assert still.name == seated.mesh.name and still.material == seated.mesh.material
    talking = face_mesh(seated, {"jawOpen": 0.5})
    moved = np.linalg.norm(talking.vertices - seated.mesh.vertices, axis=1) > 1e-6
    assert moved.any()
    assert np.all(np.linalg.norm(talking.vertices[moved] - seated.head_position, axis=1) < 0.2)
