"""`validate_dataset`: the fixture is clean, and each corruption is named."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from dataset_fixture import make_dataset

from s3dsg.codecs import encode_exr, encode_png, read_depth, read_image
from s3dsg.dataset import frame_path
from synth.checks.dataset_contract import validate_dataset
from synth.checks.reprojection import reprojection_error
from synth.exports import export


@pytest.fixture
def root(tmp_path: Path) -> Path:
    return make_dataset(tmp_path / "dataset")


def _one(problems: list[str], *words: str) -> str:
    """The problem line that contains every word; fails showing all problems otherwise."""
    hits = [p for p in problems if all(w in p for w in words)]
    assert hits, f"no problem with {words} in {problems}"
    return hits[0]


def _edit_json(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


def test_fixture_is_valid_and_fast(root: Path) -> None:
    start = time.perf_counter()
    assert validate_dataset(root) == []
    assert time.perf_counter() - start < 1.0


def test_missing_frame_file(root: Path) -> None:
    frame_path(root, "instance", 2).unlink()
    problems = validate_dataset(root)
    assert _one(problems, "frames/instance/000002.png", "missing").startswith("frames/instance/000002.png:")


def test_truncated_png(root: Path) -> None:
    path = frame_path(root, "depth_mm", 1)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    _one(validate_dataset(root), "frames/depth_mm/000001.png", "does not decode")


def test_corrupt_exr_and_jpeg(root: Path) -> None:
    frame_path(root, "depth", 3).write_bytes(b"not an exr")
    rgb = frame_path(root, "rgb", 0)
    rgb.write_bytes(rgb.read_bytes()[:-100])
    problems = validate_dataset(root)
    _one(problems, "frames/depth/000003.exr", "does not decode")
    _one(problems, "frames/rgb/000000.jpg", "does not decode")


def test_depth_that_disagrees_with_the_poses(root: Path) -> None:
    # Scale one frame's depth in both files: each is self-consistent, only the poses disagree.
    depth = read_depth(frame_path(root, "depth", 2)) * np.float32(1.3)
    frame_path(root, "depth", 2).write_bytes(encode_exr({"Z": depth}))
    frame_path(root, "depth_mm", 2).write_bytes(encode_png(np.rint(depth * 1000).astype(np.uint16)))
    problems = validate_dataset(root)
    line = _one(problems, "frames/depth/000002.exr", "disagrees with the camera poses")
    assert "median" in line
    assert not [p for p in problems if "more than 1 mm" in p]


def test_clean_neighbours_reproject_within_millimetres(root: Path) -> None:
    from synth.exports.common import load_dataset

    ds = load_dataset(root)
    depths = [read_depth(ds.path("depth", f)) for f in ds.frames]
    for a in range(len(depths) - 1):
        b = a + 1
        error, shared, sampled = reprojection_error(
            depths[a], depths[b], ds.poses[a], ds.poses[b], ds.intrinsics
        )
        assert error < 0.005 and shared > 0.5 * sampled


def _wall_views(width: int = 96, height: int = 72):
    """Two cameras 0.5 m apart looking at a wall 3 m ahead (OpenCV axes), and their depths."""
    from s3dsg.camera import CameraIntrinsics

    k = CameraIntrinsics.from_fov(width, height, 70.0)
    pose_a, pose_b = np.eye(4), np.eye(4)
    pose_b[0, 3] = 0.5
    return k, pose_a, pose_b, np.full((height, width), 3.0, np.float32)


def _depth_with_panel(k, camera_x: float) -> np.ndarray:
    """Depth from a camera at (camera_x, 0, 0) looking along +z: a wall at z = 4 and a panel at
    z = 1 over world x in [0.3, 1.3] (all rows)."""
    x_n = (np.arange(k.width) + 0.5 - k.cx) / k.fx
    behind_panel = (camera_x + x_n >= 0.3) & (camera_x + x_n <= 1.3)  # the ray at z = 1
    column = np.where(behind_panel, 1.0, 4.0).astype(np.float32)
    return np.repeat(column[None], k.height, axis=0)


def test_occlusion_between_far_apart_frames_is_not_a_pose_error() -> None:
    # The robot steps 1 m sideways past a panel: the panel then hides most of the wall the
    # first frame saw, as between far-apart frames of a short sequence. Both depths are
    # right, so the check must pass (the nearest-pixel median of one direction read 3 m).
    k, pose_a, _, _ = _wall_views()
    pose_b = np.eye(4)
    pose_b[0, 3] = 1.0
    depth_a, depth_b = _depth_with_panel(k, 0.0), _depth_with_panel(k, 1.0)
    error, shared, sampled = reprojection_error(depth_a, depth_b, pose_a, pose_b, k)
    assert error < 0.005 and shared >= 0.05 * sampled


def test_a_wrong_pose_shows_in_either_direction() -> None:
    k, pose_a, pose_b, wall = _wall_views()
    for dz in (0.15, -0.15):  # b recorded 15 cm off along its view, toward or away from the wall
        wrong = pose_b.copy()
        wrong[2, 3] = dz
        error, _, _ = reprojection_error(wall, wall, pose_a, wrong, k)
        assert error > 0.1


def test_exr_and_millimetres_disagree(root: Path) -> None:
    mm = read_image(frame_path(root, "depth_mm", 1))
    mm[10:20, 10:20] += 5
    frame_path(root, "depth_mm", 1).write_bytes(encode_png(mm))
    _one(validate_dataset(root), "frames/depth_mm/000001.png", "more than 1 mm", "100 pixels")


def test_depth_not_finite_or_out_of_range(root: Path) -> None:
    depth = read_depth(frame_path(root, "depth", 0))
    depth[0, 0] = np.nan
    frame_path(root, "depth", 0).write_bytes(encode_exr({"Z": depth}))
    depth = read_depth(frame_path(root, "depth", 1))
    depth[0, 0] = 25.0
    frame_path(root, "depth", 1).write_bytes(encode_exr({"Z": depth}))
    problems = validate_dataset(root)
    _one(problems, "frames/depth/000000.exr", "not finite")
    _one(problems, "frames/depth/000001.exr", "outside [0, 20] m")


def test_instance_id_not_in_the_table(root: Path) -> None:
    mask = read_image(frame_path(root, "instance", 0))
    mask[:4, :4] = 99
    frame_path(root, "instance", 0).write_bytes(encode_png(mask))
    problems = validate_dataset(root)
    _one(problems, "frames/instance/000000.png", "instance id 99", "not in ids/instances.json")
    _one(problems, "frames/instance/000000.png", "instance id 99", "scene.json")


def test_semantic_mask_that_disagrees_with_the_instances(root: Path) -> None:
    semantic = read_image(frame_path(root, "semantic", 1))
    semantic[semantic == 3] = 4  # the sofa labelled as a table
    semantic[0, 0] = 77  # and a class that does not exist
    frame_path(root, "semantic", 1).write_bytes(encode_png(semantic))
    problems = validate_dataset(root)
    _one(problems, "frames/semantic/000001.png", "semantic class of their instance", "3")
    _one(problems, "frames/semantic/000001.png", "[77]", "not in ids/semantic_classes.json")


def test_image_size_that_disagrees_with_the_intrinsics(root: Path) -> None:
    frame_path(root, "instance", 3).write_bytes(encode_png(np.zeros((10, 12), np.uint16)))
    _one(validate_dataset(root), "frames/instance/000003.png", "12x10", "intrinsics")


def test_query_answer_that_does_not_exist_or_is_not_human(root: Path) -> None:
    def edit(data: dict) -> None:
        data["queries"][0]["answers"] = ["ghost_9"]
        data["queries"].append({"id": "q2", "type": "spatial", "text": "Who?", "answers": ["sofa_1"]})

    _edit_json(root / "queries.json", edit)
    problems = validate_dataset(root)
    _one(problems, "queries.json", "q1", "ghost_9", "does not exist")
    _one(problems, "queries.json", "q2", "sofa_1", "not a human")


def test_relation_whose_object_has_no_point_cloud(root: Path) -> None:
    (root / "pointclouds" / "instances" / "table_1.ply").unlink()
    problems = validate_dataset(root)
    _one(problems, "relationships.json", "person_1 SEE table_1", "object table_1 has no point cloud")
    _one(problems, "pointclouds/instances/table_1.ply", "missing")


def test_truncated_point_cloud(root: Path) -> None:
    path = root / "pointclouds" / "instances" / "sofa_1.ply"
    path.write_bytes(path.read_bytes()[:-10])
    problems = validate_dataset(root)
    _one(problems, "relationships.json", "object sofa_1 has no point cloud", "truncated")


def test_frame_counts_that_disagree(root: Path) -> None:
    _edit_json(root / "camera" / "trajectory.json", lambda data: data["poses"].pop())
    problems = validate_dataset(root)
    _one(problems, "frames/rgb", "frame count disagrees", "4 rgb files", "3 poses", "without a pose: 000003")
    _one(problems, "manifest.json", "frame count 4", "3 poses")


def test_missing_manifest_and_malformed_json(root: Path) -> None:
    (root / "manifest.json").unlink()
    (root / "ids" / "instances.json").write_text("{not json")
    problems = validate_dataset(root)
    _one(problems, "manifest.json", "missing")
    _one(problems, "ids/instances.json", "malformed JSON")


def test_manifest_file_that_is_missing(root: Path) -> None:
    (root / "config.json").unlink()
    _one(validate_dataset(root), "config.json", "missing", "listed in manifest.json")


def test_manifest_series_folders_and_itself(root: Path) -> None:
    # The generator also lists textures/{name}.png, exports/<format>/ and manifest.json itself.
    def edit(data: dict) -> None:
        data["files"] += [
            {"path": "manifest.json", "kind": "manifest", "meaning": "this file"},
            {"path": "textures/{name}.png", "kind": "texture", "meaning": "textures", "count": 2},
            {"path": "exports/coco/", "kind": "export", "meaning": "COCO"},
        ]

    _edit_json(root / "manifest.json", edit)
    (root / "textures").mkdir()
    (root / "textures" / "wood.png").write_bytes(encode_png(np.zeros((4, 4, 3), np.uint8)))
    problems = validate_dataset(root)
    _one(problems, "manifest.json", "textures/{name}.png lists 2 files", "has 1")
    _one(problems, "exports/coco/", "missing folder")
    (root / "textures" / "tiles.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    export(root, "coco")
    assert validate_dataset(root) == [
        "textures/tiles.png: does not decode: truncated or corrupt PNG (no IEND chunk at the end)"
    ]
