"""The pipeline's inputs: oracle head files (as the render step writes them) and the head
sources, the restricted unpickler, ConceptGraphs detections and a ConceptGraphs map import."""

from __future__ import annotations

import gzip
import json
import os
import pickle
import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from dataset_fixture import BOXES, make_dataset

from pipeline.inputs.detections import make_detector
from pipeline.inputs.detections.conceptgraphs import ConceptGraphsDetector
from pipeline.inputs.heads import make_head_source
from pipeline.inputs.heads.oracle import perturb
from pipeline.inputs.robot_dataset import RobotDataset
from pipeline.inputs.safe_pickle import StandIn, config_value, load_pickle_gz, loads
from pipeline.mapping.conceptgraphs_import import import_conceptgraphs_map
from s3dsg.camera import CameraIntrinsics
from s3dsg.errors import InputError
from s3dsg.heads import HeadObservation, HeadObservationsFile
from s3dsg.io import read_model, write_model
from s3dsg.objectmap import ObjectMap, node_cloud
from s3dsg.scene import SceneRecord
from synth.render.head_observations import (
    HEAD_RADIUS_M,
    HeadObserver,
    head_frame_world,
    sphere_box,
    sphere_visibility,
)

FRAMES, WIDTH, HEIGHT = 4, 64, 48


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from synth.exports import export

    out = make_dataset(tmp_path_factory.mktemp("dataset"), frames=FRAMES, width=WIDTH, height=HEIGHT)
    export(out, "replica")
    return out


# -- oracle head files -------------------------------------------------------------------------


def test_head_files_of_the_fixture(root: Path) -> None:
    ds = RobotDataset(root)
    person = read_model(root / "scene.json", SceneRecord).humans[0]
    eyes, gaze = np.array(person.state.head_position), np.array(person.state.gaze_direction)
    k = ds.intrinsics
    for frame in ds.frames:
        observed = read_model(ds.heads_path(frame), HeadObservationsFile)
        assert observed.frame == frame and observed.source == "oracle" and len(observed.heads) == 1
        head = observed.heads[0]
        pose = ds.poses[frame]
        r = head.rotation_matrix()
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-5)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-5)  # right-handed
        np.testing.assert_allclose(head.center, pose[:3, :3].T @ (eyes - pose[:3, 3]), atol=1e-5)
        np.testing.assert_allclose(head.gaze(), pose[:3, :3].T @ gaze, atol=1e-5)
        # +Y of the head frame is down in the world, +X the person's right (gaze -y: right is -x)
        assert (pose[:3, :3] @ r[:, 1])[2] < -0.99
        np.testing.assert_allclose(pose[:3, :3] @ r[:, 0], [-1.0, 0.0, 0.0], atol=1e-5)
        # the box holds the projected eyes; the person faces the camera, nothing hides the head
        u = k.fx * head.center[0] / head.center[2] + k.cx
        v = k.fy * head.center[1] / head.center[2] + k.cy
        x0, y0, x1, y1 = head.box
        assert x0 <= u <= x1 and y0 <= v <= y1
        assert 0 <= x0 < x1 <= WIDTH - 1 and 0 <= y0 < y1 <= HEIGHT - 1
        assert head.visible_fraction == 1.0


def test_head_frame_axes() -> None:
    r = head_frame_world(np.array([1.0, 0.0, 0.0]))  # facing world +x, Z up: right is -y
    np.testing.assert_allclose(r, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-12)
    up = head_frame_world(np.array([0.0, 0.0, 1.0]))  # degenerate gaze still gives a rotation
    np.testing.assert_allclose(up.T @ up, np.eye(3), atol=1e-12)
    assert np.linalg.det(up) == pytest.approx(1.0)


def _camera() -> tuple[CameraIntrinsics, int, int]:
    k = CameraIntrinsics(width=200, height=100, fx=200.0, fy=200.0, cx=100.0, cy=50.0)
    return k, k.width, k.height


def test_sphere_box_is_exact() -> None:
    k, _, _ = _camera()
    centre = np.array([0.3, -0.2, 2.0])
    x0, y0, x1, y1 = sphere_box(centre, HEAD_RADIUS_M, k)
    # Dense points on the sphere project inside the box and reach its edges.
    rng = np.random.default_rng(0)
    p = rng.normal(size=(200_000, 3))
    p = centre + HEAD_RADIUS_M * p / np.linalg.norm(p, axis=1, keepdims=True)
    u, v = k.fx * p[:, 0] / p[:, 2] + k.cx, k.fy * p[:, 1] / p[:, 2] + k.cy
    assert u.min() >= x0 - 1e-9 and u.max() <= x1 + 1e-9 and v.min() >= y0 - 1e-9 and v.max() <= y1 + 1e-9
    assert max(u.min() - x0, x1 - u.max(), v.min() - y0, y1 - v.max()) < 0.05


def test_visible_fraction_half_hidden_or_half_outside() -> None:
    k, w, h = _camera()
    centre = np.array([0.0, 0.0, 2.0])  # projects onto pixel (100, 50), about 11 px radius
    box = sphere_box(centre, HEAD_RADIUS_M, k)
    person = np.zeros((h, w), bool)
    nothing = np.zeros((h, w), np.float32)
    assert sphere_visibility(centre, HEAD_RADIUS_M, k, box, person, nothing) == 1.0
    wall_behind = np.full((h, w), 5.0, np.float32)
    assert sphere_visibility(centre, HEAD_RADIUS_M, k, box, person, wall_behind) == 1.0
    half = wall_behind.copy()
    half[:, :100] = 1.0  # something at 1 m covers the left half of the image
    assert sphere_visibility(centre, HEAD_RADIUS_M, k, box, person, half) == pytest.approx(0.5, abs=0.06)
    person[:, :100] = True  # ... unless the mask says it is the person (a hand, the hair)
    assert sphere_visibility(centre, HEAD_RADIUS_M, k, box, person, half) == 1.0
    edge = np.array([-1.0, 0.0, 2.0])  # projects onto u = 0: half of it is outside the image
    edge_box = sphere_box(edge, HEAD_RADIUS_M, k)
    fraction = sphere_visibility(edge, HEAD_RADIUS_M, k, edge_box, np.zeros((h, w), bool), nothing)
    assert fraction == pytest.approx(0.5, abs=0.08)


def test_observer_keeps_only_heads_in_view() -> None:
    from s3dsg.entities import HumanState
    from s3dsg.geometry import Box3D
    from s3dsg.scene import ScenePerson

    k, w, h = _camera()
    person = ScenePerson(
        id="person_1", instance_id=9, box=Box3D.from_bounds((-0.3, 1.7, -1.0), (0.3, 2.3, 0.2)),
        point_cloud="pointclouds/instances/person_1.ply",
        state=HumanState(posture="standing", head_position=(0.0, 2.0, 0.0), gaze_direction=(0.0, -1.0, 0.0)),
        scenario="stand",
    )  # fmt: skip
    record = SceneRecord(scene_id="s", seed=0, config={}, rooms=[], humans=[person])
    observer = HeadObserver(record, k)
    # A camera at the origin looking along world +y (OpenCV axes: x = world x, y = -z, z = +y).
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    empty = np.zeros((h, w), np.uint16), np.zeros((h, w), np.float32)
    seen = observer.observe(3, pose, *empty)
    assert len(seen.heads) == 1
    np.testing.assert_allclose(seen.heads[0].center, [0.0, 0.0, 2.0], atol=1e-9)
    np.testing.assert_allclose(seen.heads[0].gaze(), [0.0, 0.0, -1.0], atol=1e-9)  # faces the camera
    hidden = np.full((h, w), 0.5, np.float32)  # a wall at 0.5 m
    assert observer.observe(3, pose, np.zeros((h, w), np.uint16), hidden).heads == []
    turned = pose.copy()
    turned[:3, :3] = -pose[:3, :3] @ np.diag([1.0, -1.0, 1.0])  # looking along world -y: head behind
    assert observer.observe(3, turned, *empty).heads == []


# -- head sources ------------------------------------------------------------------------------


def test_oracle_heads_and_noise(root: Path) -> None:
    ds = RobotDataset(root)
    clean = make_head_source("oracle", ds)
    for frame in ds.frames:
        assert clean.heads(frame) == read_model(ds.heads_path(frame), HeadObservationsFile).heads
    noisy = make_head_source("oracle", ds, noise_deg=10.0, seed=3)
    again = make_head_source("oracle", ds, noise_deg=10.0, seed=3)
    other = make_head_source("oracle", ds, noise_deg=10.0, seed=4)
    backwards = {f: again.heads(f) for f in reversed(ds.frames)}  # any order, same draws
    for frame in ds.frames:
        a, b = noisy.heads(frame)[0], backwards[frame][0]
        assert a == b and a != other.heads(frame)[0]
        c = clean.heads(frame)[0]
        assert (a.center, a.box, a.visible_fraction) == (c.center, c.box, c.visible_fraction)
        r = a.rotation_matrix()
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-5)  # the file keeps 6 decimals
    with pytest.raises(InputError, match="non-negative"):
        make_head_source("oracle", ds, noise_deg=-1.0)


def test_noise_angle_is_half_normal() -> None:
    head = HeadObservation(
        center=(0.0, 0.0, 2.0), rotation=((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)), box=(0, 0, 1, 1),
        visible_fraction=1.0,
    )  # fmt: skip
    rng = np.random.default_rng(0)
    angles = []
    for _ in range(4000):
        r = perturb(head, rng, 5.0).rotation_matrix()
        angles.append(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))
    # |N(0, 5 deg)| has mean 5 * sqrt(2 / pi) = 3.99 deg and standard deviation 3.01 deg.
    assert np.mean(angles) == pytest.approx(5.0 * np.sqrt(2 / np.pi), rel=0.04)
    assert np.std(angles) == pytest.approx(5.0 * np.sqrt(1 - 2 / np.pi), rel=0.06)


def test_file_heads(root: Path, tmp_path: Path) -> None:
    ds = RobotDataset(root)
    folder = tmp_path / "estimates"
    folder.mkdir()
    head = HeadObservation(
        center=(0.1, 0.0, 1.5), rotation=((-1.0, 0, 0), (0, 1.0, 0), (0, 0, -1.0)), box=(3, 4, 9, 12),
        visible_fraction=0.8, confidence=0.6,
    )  # fmt: skip
    write_model(folder / "000001.json", HeadObservationsFile(frame=1, source="6drepnet360", heads=[head]))
    source = make_head_source("file", ds, heads_dir=folder)
    assert source.heads(1) == [head]
    assert source.heads(0) == []  # a missing file: no heads in that frame
    (folder / "000002.json").write_text('{"frame": 2, "heads": [{"center": [0, 0]}]}')
    with pytest.raises(InputError, match=r"000002\.json"):
        source.heads(2)
    (folder / "000003.json").write_text("{not json")
    with pytest.raises(InputError, match=r"000003\.json.*malformed JSON"):
        source.heads(3)
    write_model(folder / "000000.json", HeadObservationsFile(frame=5, heads=[]))
    with pytest.raises(InputError, match="holds frame 5"):
        source.heads(0)
    with pytest.raises(InputError, match="no such folder"):
        make_head_source("file", ds, heads_dir=tmp_path / "nowhere")


def test_rotation_from_an_estimator() -> None:
    from pipeline.inputs.heads.file import rotation_from_forward, sixdrepnet_forward

    frontal = sixdrepnet_forward(np.eye(3))  # 6DRepNet360's identity: a face looking at the camera
    assert frontal == (0.0, -0.0, -1.0)
    r = np.array(rotation_from_forward(frontal))
    # facing the camera: gaze -z, the person's right is the image's left, head-down is image-down
    np.testing.assert_allclose(r, [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-12)
    turned = np.array(rotation_from_forward((0.6, 0.0, -0.8)))
    np.testing.assert_allclose(turned[:, 2], [0.6, 0.0, -0.8])
    assert np.linalg.det(turned) == pytest.approx(1.0) and turned[1, 1] == pytest.approx(1.0)
    # the same convention as the render step's oracle: a level head's frame, seen by a level camera
    world = head_frame_world(np.array([0.0, -1.0, 0.0]))  # facing world -y
    camera = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # looking along world +y
    np.testing.assert_allclose(camera.T @ world, rotation_from_forward(camera.T @ world[:, 2]), atol=1e-12)


# -- the restricted unpickler ------------------------------------------------------------------


class _RunsCode:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_unpickler_refuses_code(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    evil = pickle.dumps({"xyxy": np.zeros((1, 4)), "mask": _RunsCode(marker)})
    path = tmp_path / "evil.pkl.gz"
    path.write_bytes(gzip.compress(evil))
    with pytest.raises(InputError, match=r"evil\.pkl\.gz: refused to load (posix|os)\.system"):
        load_pickle_gz(path)
    assert not marker.exists()
    pickle.loads(evil)  # the same bytes do run code through the plain unpickler (the test can fail)
    assert marker.exists()
    for name in (b"builtins\neval", b"builtins\ngetattr", b"subprocess\nPopen", b"numpy\nload"):
        with pytest.raises(InputError, match="refused"):
            loads(b"c" + name + b"\n.")


def test_unpickler_loads_numpy_and_containers() -> None:
    from collections import OrderedDict

    data = {
        "mask": np.arange(12).reshape(3, 4) % 2 == 0,
        "xyxy": np.array([[1.5, 2, 3, 4]], np.float32),
        "ids": np.arange(3, dtype=np.int64),
        "scalars": [np.float32(0.5), np.int64(7), np.bool_(True)],
        "dtype": np.dtype("<u2"),
        "ordered": OrderedDict(a=1),
        "misc": (frozenset({1}), {2}, b"x", 1 + 2j, None),
    }
    for protocol in (0, 2, 4, 5):
        back = loads(pickle.dumps(data, protocol=protocol))
        assert back.keys() == data.keys()
        for key in ("mask", "xyxy", "ids"):
            np.testing.assert_array_equal(back[key], data[key])
            assert back[key].dtype == data[key].dtype
        assert back["scalars"] == data["scalars"] and back["dtype"] == data["dtype"]
        assert back["ordered"] == data["ordered"] and back["misc"] == data["misc"]
    with pytest.raises(InputError, match="corrupt pickle"):
        loads(pickle.dumps(data)[:-20])


def _fake_omegaconf(monkeypatch: pytest.MonkeyPatch):
    """Classes pickled under omegaconf's names and state layout (omegaconf is not installed)."""
    top = types.ModuleType("omegaconf")
    dictconfig = types.ModuleType("omegaconf.dictconfig")
    nodes = types.ModuleType("omegaconf.nodes")

    class DictConfig:
        def __init__(self, content: dict) -> None:
            self._content = {k: AnyNode(v, self) for k, v in content.items()}
            self._parent = None

        def __getstate__(self):
            return {"_content": self._content, "_parent": self._parent, "_metadata": None}

    class AnyNode:
        def __init__(self, value, parent) -> None:
            self._val, self._parent = value, parent

        def __getstate__(self):
            return {"_val": self._val, "_parent": self._parent}

    for cls, module in ((DictConfig, dictconfig), (AnyNode, nodes)):
        cls.__module__, cls.__qualname__ = module.__name__, cls.__name__
        setattr(module, cls.__name__, cls)
    for module in (top, dictconfig, nodes):
        monkeypatch.setitem(sys.modules, module.__name__, module)
    return DictConfig


def test_config_stand_in(monkeypatch: pytest.MonkeyPatch) -> None:
    config = _fake_omegaconf(monkeypatch)({"downsample_voxel_size": 0.05, "dataset": "replica"})
    back = loads(pickle.dumps({"cfg": config}))
    assert isinstance(back["cfg"], StandIn) and back["cfg"].original == "omegaconf.dictconfig.DictConfig"
    assert config_value(back["cfg"]) == {"downsample_voxel_size": 0.05, "dataset": "replica"}


# -- ConceptGraphs detections ------------------------------------------------------------------


def _same(a, b) -> None:
    assert [d.class_name for d in a] == [d.class_name for d in b]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.mask, y.mask)


def test_replica_gt_detections_match_the_oracle(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import pipeline.inputs.detections.conceptgraphs as cg

    ds = RobotDataset(root)
    oracle = make_detector("oracle", ds)
    gsa = make_detector("conceptgraphs", ds)  # finds exports/replica/<scene>/gsa_detections_gt
    assert gsa.folder.parent == root / "exports" / "replica" / ds.scene_id
    classes = {b.name for b in BOXES if b.name not in cg.BACKGROUND_CLASSES}
    seen = set()
    for frame in ds.frames:
        found = gsa.detect(frame)
        _same(found, oracle.detect(frame))
        seen |= {d.class_name for d in found}
        for d in found:
            ys, xs = np.nonzero(d.mask)
            assert d.xyxy == (xs.min(), ys.min(), xs.max(), ys.max())  # ConceptGraphs' inclusive box
    assert seen == classes  # every object and the person, without the background
    monkeypatch.setattr(cg, "BACKGROUND_CLASSES", frozenset({"wall"}))
    assert "wall" not in {d.class_name for d in make_detector("conceptgraphs", ds).detect(0)}
    everything = make_detector("conceptgraphs", ds, include_background=True)
    assert "wall" in {d.class_name for d in everything.detect(0)}


def test_detections_paired_by_order_and_errors(root: Path, tmp_path: Path) -> None:
    ds = RobotDataset(root)
    source = root / "exports" / "replica" / ds.scene_id
    base = tmp_path / "scene"
    folder = base / "gsa_detections_ram"
    folder.mkdir(parents=True)
    # Names whose numbers are not frame numbers (a ScanNet-like stride): paired in natural order.
    for i, frame in enumerate(ds.frames):
        shutil.copy(
            source / "gsa_detections_gt" / f"frame{frame:06d}.pkl.gz", folder / f"rgb_{10 * i + 5}.pkl.gz"
        )
    shutil.copy(source / "gsa_classes_gt.json", base / "gsa_classes_ram.json")
    by_order = ConceptGraphsDetector(ds, detections_dir=base, variant="ram")
    oracle = make_detector("oracle", ds)
    for frame in ds.frames:
        _same(by_order.detect(frame), oracle.detect(frame))
    # Without `classes` in the file, the classes file names them.
    raw = load_pickle_gz(folder / "rgb_15.pkl.gz")
    raw["classes"] = None
    (folder / "rgb_15.pkl.gz").write_bytes(gzip.compress(pickle.dumps(raw)))
    _same(by_order.detect(ds.frames[1]), oracle.detect(ds.frames[1]))
    (folder / "rgb_25.pkl.gz").write_bytes(b"\x1f\x8b garbage")
    with pytest.raises(InputError, match=r"rgb_25\.pkl\.gz: corrupt gzip"):
        by_order.detect(ds.frames[2])
    raw["mask"] = raw["mask"][:, :10]
    (folder / "rgb_35.pkl.gz").write_bytes(gzip.compress(pickle.dumps(raw)))
    with pytest.raises(InputError, match=r"rgb_35\.pkl\.gz: .* expected masks"):
        by_order.detect(ds.frames[3])
    (folder / "rgb_45.pkl.gz").write_bytes(b"")
    with pytest.raises(InputError, match="5 detection files for 4 frames"):
        ConceptGraphsDetector(ds, detections_dir=base, variant="ram")
    with pytest.raises(InputError, match="no gsa_detections_yolo folder"):
        ConceptGraphsDetector(ds, detections_dir=base, variant="yolo")


# -- ConceptGraphs map import ------------------------------------------------------------------


def _cg_object(name_votes: list[str], centre, n: int, rng) -> dict:
    points = np.asarray(centre) + rng.uniform(-0.2, 0.2, size=(n, 3))
    corners = np.array([[x, y, z] for x in (-0.2, 0.2) for y in (-0.2, 0.2) for z in (-0.2, 0.2)]) + centre
    return {
        "pcd_np": points,
        "pcd_color_np": rng.uniform(0, 1, size=(n, 3)),
        "bbox_np": corners,
        "class_name": name_votes,
        "class_id": [np.int64(3)] * len(name_votes),
        "num_detections": len(name_votes),
        "image_idx": [np.int64(i) for i in range(len(name_votes))],
        "conf": [np.float32(0.8), np.float32(0.6)][: len(name_votes)],
        "clip_ft": np.zeros(8, np.float32),
        "text_ft": np.zeros(8, np.float32),
        "is_background": False,
    }


def test_import_conceptgraphs_map(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(1)
    config = _fake_omegaconf(monkeypatch)({"downsample_voxel_size": 0.05})
    objects = [
        _cg_object(["sofa", "couch", "sofa"], (1.0, 2.0, 0.4), 50, rng),
        _cg_object(["power outlet", "power outlet"], (0.0, 1.0, 0.3), 20, rng),
        _cg_object(["person"], (2.0, 2.0, 1.0), 30, rng),
        _cg_object(["sofa"], (3.0, 2.0, 0.4), 40, rng),
        _cg_object(["3d printer"], (4.0, 0.0, 0.8), 10, rng),
    ]
    wall = _cg_object(["wall"], (0.0, 0.0, 1.3), 60, rng)
    ceiling = _cg_object(["ceiling"], (0.0, 0.0, 2.6), 60, rng)
    saved = {"objects": objects, "bg_objects": [wall, ceiling], "cfg": config, "class_names": ["sofa"],
             "class_colors": {"0": [0.1, 0.2, 0.3]}}  # fmt: skip
    path = tmp_path / "pcd_saves" / "full_pcd_ram_withbg_allclasses_overlap_maskconf0.25.pkl.gz"
    path.parent.mkdir()
    path.write_bytes(gzip.compress(pickle.dumps(saved)))
    out = tmp_path / "map" / "map.json"
    result = import_conceptgraphs_map(path, out, "scene_x", include_background=False)
    assert [n.id for n in result.nodes] == ["sofa_1", "power_outlet_1", "sofa_2", "c_3d_printer_1"]
    assert [n.class_name for n in result.nodes] == ["sofa", "power outlet", "sofa", "3d printer"]
    assert result.voxel_size == 0.05 and result.source == "conceptgraphs" and result.scene_id == "scene_x"
    loaded = ObjectMap.load(out)
    assert loaded == result
    sofa = loaded.nodes[0]
    assert (sofa.n_points, sofa.n_detections, sofa.frames) == (50, 3, [0, 1, 2])
    assert sofa.confidence == pytest.approx(0.7)
    xyz = node_cloud(out, sofa)
    np.testing.assert_allclose(xyz, objects[0]["pcd_np"], atol=1e-6)  # float32 in the PLY
    np.testing.assert_allclose(sofa.box.center, (xyz.min(0) + xyz.max(0)) / 2, atol=1e-6)
    from s3dsg.ply import read_ply

    cloud = read_ply(out.parent / sofa.point_cloud)
    np.testing.assert_array_equal(
        cloud["red"], np.rint(objects[0]["pcd_color_np"][:, 0] * 255).astype(np.uint8)
    )
    assert set(cloud["instance"].tolist()) == {1}
    with_bg = import_conceptgraphs_map(path, tmp_path / "bg" / "map.json", "scene_x")  # no ceiling
    assert [n.id for n in with_bg.nodes][4:] == ["wall_1"]
    path.write_bytes(gzip.compress(pickle.dumps({"objects": "nope"})))
    with pytest.raises(InputError, match="'objects' is a str"):
        import_conceptgraphs_map(path, out, "scene_x")
    with pytest.raises(InputError, match="no such file"):
        import_conceptgraphs_map(tmp_path / "missing.pkl.gz", out, "scene_x")
    assert json.loads(out.read_text())["nodes"][0]["id"] == "sofa_1"  # a failed import left it alone
