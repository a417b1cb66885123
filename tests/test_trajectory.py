"""The robot's camera path: height, clearance, smoothness, everyone seen, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from s3dsg.scene import SceneRecord
from synth.camera_path.gaze import TURN_RATE
from synth.camera_path.grid import Grid
from synth.camera_path.route import SPEED
from synth.camera_path.trajectory import (
    MIN_FRAMES_SEEN,
    camera_pose,
    frames_needed,
    frames_seen,
    plan_trajectory,
    sees,
)
from synth.camera_path.view_model import ViewModel
from synth.config import load_config
from synth.home.compose import compose


@pytest.fixture(scope="module")
def scene() -> tuple[SceneRecord, object]:
    config = load_config("small")
    # Enough frames for the route: speed and turn rate then bound each frame's step.
    config = config.model_copy(update={"camera": config.camera.model_copy(update={"frames": 200})})
    return compose(config, 1).record, config


def test_camera_pose_axes() -> None:
    pose = camera_pose(np.array([1.0, 2.0, 1.2]), yaw=0.0, pitch=0.0)
    assert np.allclose(pose[:3, 2], (1, 0, 0))  # OpenCV z: forward (+X here)
    assert np.allclose(pose[:3, 0], (0, -1, 0))  # x: right of +X is -Y
    assert np.allclose(pose[:3, 1], (0, 0, -1))  # y: down
    assert np.isclose(np.linalg.det(pose[:3, :3]), 1.0)


def test_path_is_at_robot_height_clear_and_smooth(scene) -> None:
    record, config = scene
    traj = plan_trajectory(record, config, np.random.default_rng(1))
    assert len(traj.poses) == config.camera.frames and traj.camera_axes == "opencv"
    poses = traj.matrices()
    assert np.allclose(poses[:, 2, 3], config.camera.robot_height_m)
    grid = Grid.of(record)
    for pose in poses:
        i, j = grid.cell(pose[:3, 3])
        assert grid.walkable[i, j], pose[:3, 3]
    # Furniture and people stay at least the clearance away (check against boxes directly).
    for pose in poses:
        p = pose[:2, 3]
        for obj in [*record.objects, *record.humans]:
            blocking = getattr(obj, "category", "human") in ("furniture", "appliance", "human")
            if not blocking or getattr(obj, "parent", None) or obj.semantic_class == "rug":
                continue
            corners = obj.box.corners()[:, :2]
            d = np.maximum(0.0, np.maximum(corners.min(0) - p, p - corners.max(0)))
            assert np.linalg.norm(d) > 0.2, (obj.id, p)
    dt = np.diff([p.timestamp for p in traj.poses])  # even here; a redraw may space them unevenly
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    assert (steps <= SPEED * dt * 1.01 + 1e-6).all() and steps.max() < 0.4
    yaws = np.unwrap(np.arctan2(poses[:, 1, 2], poses[:, 0, 2]))
    assert (np.abs(np.diff(yaws)) <= TURN_RATE * dt * 1.01 + 1e-6).all()


def test_everyone_is_seen_in_several_frames(scene) -> None:
    record, config = scene
    traj = plan_trajectory(record, config, np.random.default_rng(1))
    grid = Grid.of(record)
    for person in record.humans:
        seen = sum(sees(grid, p.matrix(), traj.intrinsics, np.asarray(person.center)) for p in traj.poses)
        assert seen >= MIN_FRAMES_SEEN, person.id


def test_same_rng_same_path(scene) -> None:
    record, config = scene
    a = plan_trajectory(record, config, np.random.default_rng(4))
    b = plan_trajectory(record, config, np.random.default_rng(4))
    assert a.model_dump_json() == b.model_dump_json()


@pytest.fixture(scope="module")
def split_room() -> tuple[SceneRecord, object]:
    """Scene 4 of the small preset's batch seed 0: the bedroom holds one person at one end and
    two at the other, which no single view holds (scene 6 did before issue 27's people drew
    their gestures and held things). The planner used to watch the pair only and fail at 10
    and at 60 frames."""
    from synth.batch.scene_plans import plan_batch

    plan = plan_batch(load_config("small"), 8, 0)[4]
    return compose(plan.config, plan.seed).record, plan.config


def test_a_room_one_view_cannot_hold_is_watched_group_by_group(split_room) -> None:
    from synth.camera_path.route import plan_route

    record, config = split_room
    grid = Grid.of(record)
    k = plan_trajectory(record, config, np.random.default_rng(0)).intrinsics
    view = ViewModel(record, grid, k, config.camera.robot_height_m)
    legs = plan_route(record, grid, view, np.random.default_rng(0))
    bedroom = [
        leg.phase.subjects for leg in legs if leg.phase.room == "bedroom_0" and leg.phase.kind == "watch"
    ]
    everyone = {h.id for h in record.humans if record.rooms[2].contains_xy(*h.center[:2])}
    assert record.rooms[2].id == "bedroom_0" and len(everyone) == 3
    groups = [set(g) for g in bedroom if set(g) != everyone]
    assert len(groups) == 2 and set().union(*groups) == everyone and sorted(map(len, groups)) == [1, 2]


@pytest.mark.parametrize("frames", [10, 60])
def test_short_sequences_still_see_everyone(split_room, frames: int) -> None:
    from synth.batch.runner import with_frames

    record, config = split_room
    config = with_frames(config, frames)
    traj = plan_trajectory(record, config, np.random.default_rng(2))
    counts = frames_seen(record, Grid.of(record), traj.matrices(), traj.intrinsics)
    assert min(counts.values()) >= frames_needed(frames, len(record.humans)), counts
    times = [p.timestamp for p in traj.poses]
    assert times == sorted(times)  # spaced unevenly at most, never out of order
