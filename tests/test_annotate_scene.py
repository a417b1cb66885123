"""What an annotation session reads of a dataset: generated folders and scans without scene.json."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from dataset_fixture import make_dataset

from annotate.annotation_scene import kind_of, load_scene
from s3dsg.errors import InputError


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("ds") / "scene", frames=2, width=32, height=24)


def scan_copy(dataset: Path, tmp_path: Path) -> Path:
    """The dataset as a real scan would come: no scene.json, no composer's record."""
    scan = tmp_path / "my_scan"
    shutil.copytree(dataset, scan)
    (scan / "scene.json").unlink()
    return scan


def test_a_generated_dataset_gives_boxes_heads_and_ground_truth(dataset):
    scene = load_scene(dataset)
    assert scene.scene_id == "fixture_room" and [h.id for h in scene.humans] == ["person_1"]
    assert {e.id for e in scene.targets} == {"sofa_1", "table_1", "person_1"}  # no floor or walls
    assert scene.points is not None and len(scene.points) == len(scene.instances)
    assert scene.trajectory is not None and len(scene.ground_truth) == 2
    record = json.loads((dataset / "scene.json").read_text())
    assert scene.entity("person_1").point == tuple(record["humans"][0]["state"]["head_position"])


def test_a_scan_without_scene_json_gets_boxes_from_its_points(dataset, tmp_path):
    generated, scan = load_scene(dataset), load_scene(scan_copy(dataset, tmp_path))
    assert scan.scene_id == "my_scan"
    for entity in generated.entities:
        from_points = scan.entity(entity.id)
        assert from_points.human == entity.human
        # points lie on the surfaces, so their bounds are the box to within the sampling step
        lo, hi = np.asarray(entity.box.corners()).min(0), np.asarray(entity.box.corners()).max(0)
        got = np.asarray(from_points.box.corners())
        assert np.allclose(got.min(0), lo, atol=0.15) and np.allclose(got.max(0), hi, atol=0.15)
    head = np.asarray(scan.entity("person_1").point)
    assert head[2] == pytest.approx(scan.entity("person_1").box.corners()[:, 2].max() - 0.12)
    assert kind_of(scan.entity("person_1"), scan.entity("sofa_1"), "SIT") == "local"


def test_per_entity_clouds_serve_when_the_scene_cloud_has_no_instances(dataset, tmp_path):
    scan = scan_copy(dataset, tmp_path)
    (scan / "pointclouds/scene.ply").unlink()
    assert {e.id for e in load_scene(scan).entities} == {e.id for e in load_scene(dataset).entities}


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda root: shutil.rmtree(root), "no such dataset folder"),
        (lambda root: (root / "ids/instances.json").unlink(), "not a dataset folder"),
        (lambda root: (root / "pointclouds/instances/sofa_1.ply").unlink()
         or (root / "pointclouds/scene.ply").unlink(), "no points for sofa_1"),
        (lambda root: (root / "pointclouds/scene.ply").write_bytes(b"ply\nformat ascii 1.0\nend_header\n"),
         "binary only"),
    ],
)  # fmt: skip
def test_a_broken_scan_is_named(dataset, tmp_path, damage, message):
    scan = scan_copy(dataset, tmp_path)
    damage(scan)
    with pytest.raises(InputError, match=message):
        load_scene(scan)


def test_a_scene_without_people_is_refused(dataset, tmp_path):
    scan = scan_copy(dataset, tmp_path)
    table = json.loads((scan / "ids/instances.json").read_text())
    table["instances"] = [e for e in table["instances"] if e["kind"] != "human"]
    (scan / "ids/instances.json").write_text(json.dumps(table))
    with pytest.raises(InputError, match="no people"):
        load_scene(scan)
