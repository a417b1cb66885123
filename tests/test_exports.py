"""Each export, read back with its own tool's reader (or one written from its documented format)."""

from __future__ import annotations

import gzip
import json
import pickle
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from dataset_fixture import make_dataset

from s3dsg.codecs import read_depth, read_image
from synth.exports import EXPORTERS, export, export_dir
from synth.exports.common import load_dataset
from synth.exports.solo import instance_color, unity_pose

FRAMES, WIDTH, HEIGHT = 4, 64, 48


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = make_dataset(tmp_path_factory.mktemp("dataset"), frames=FRAMES, width=WIDTH, height=HEIGHT)
    for name in EXPORTERS:
        export(root, name)
    return root


def _natsorted(paths: list[Path]) -> list[Path]:
    """Natural sort by the digits in the name, as ConceptGraphs' natsorted globs."""
    return sorted(paths, key=lambda p: [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.name)])


def _native(root: Path, kind: str, frame: int) -> np.ndarray:
    ds = load_dataset(root)
    return read_depth(ds.path("depth", frame)) if kind == "depth" else read_image(ds.path(kind, frame))


def test_registry_names_every_format() -> None:
    assert set(EXPORTERS) == {"replica", "scannet", "solo", "coco"}
    for name in EXPORTERS:
        assert (Path("exports") / name) == export_dir(Path(), name)


def test_every_export_states_its_convention(dataset: Path) -> None:
    for name, exporter in EXPORTERS.items():
        readme = (export_dir(dataset, name) / "README.md").read_text()
        module = sys.modules[exporter.__module__].__doc__ or ""
        for text in (readme, module):
            assert "pixels" in text or "camera axes" in text, name


# -- COCO ------------------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pycocotools' own use of NumPy 2
def test_coco_reads_back_with_pycocotools(dataset: Path) -> None:
    from pycocotools.coco import COCO

    out = export_dir(dataset, "coco")
    coco = COCO(str(out / "annotations.json"))
    ds = load_dataset(dataset)
    assert len(coco.getImgIds()) == FRAMES
    assert sorted(coco.getCatIds()) == ds.class_indices() and min(coco.getCatIds()) == 1
    for image_id in coco.getImgIds():
        image = coco.loadImgs(image_id)[0]
        frame = image["frame"]
        assert (out / "images" / image["file_name"]).read_bytes() == ds.path("rgb", frame).read_bytes()
        instance = _native(dataset, "instance", frame)
        anns = coco.loadAnns(coco.getAnnIds(imgIds=image_id))
        assert sorted(a["instance_id"] for a in anns) == sorted(set(np.unique(instance).tolist()) - {0})
        for ann in anns:
            mask = coco.annToMask(ann).astype(bool)
            np.testing.assert_array_equal(mask, instance == ann["instance_id"])
            assert ann["iscrowd"] == 0 and ann["area"] == mask.sum()
            assert ann["category_id"] == ds.by_instance[ann["instance_id"]].semantic_index
            ys, xs = np.nonzero(mask)
            assert ann["bbox"] == [xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]


# -- SOLO ------------------------------------------------------------------------------------


def test_solo_reads_back_with_pysolotools(dataset: Path) -> None:
    from pysolotools.consumers import Solo
    from pysolotools.core.models import (
        BoundingBox2DAnnotation,
        DepthAnnotation,
        InstanceSegmentationAnnotation,
        RGBCameraCapture,
    )

    out = export_dir(dataset, "solo")
    solo = Solo(data_path=str(out))
    ds = load_dataset(dataset)
    assert solo.categories() == dict(zip(ds.class_indices(), ds.class_names(), strict=True))
    frames = list(solo.frames())
    assert [f.frame for f in frames] == ds.frames
    for step, frame in enumerate(frames):
        (capture,) = frame.captures
        assert isinstance(capture, RGBCameraCapture)
        assert capture.dimension == [WIDTH, HEIGHT]
        rgb = read_image(out / frame.get_file_path(RGBCameraCapture))
        assert rgb.shape == (HEIGHT, WIDTH, 3)
        position, rotation = unity_pose(ds.poses[step])
        assert capture.position == position and capture.rotation == rotation
        by_type = {type(a): a for a in capture.annotations}
        instance = _native(dataset, "instance", frame.frame)
        visible = sorted(set(np.unique(instance).tolist()) - {0})
        boxes = by_type[BoundingBox2DAnnotation].values
        assert sorted(b.instanceId for b in boxes) == visible
        seg = by_type[InstanceSegmentationAnnotation]
        painted = read_image(out / f"sequence.{frame.sequence}" / seg.filename)
        for label in seg.instances:
            assert label.color == list(instance_color(label.instanceId))
            np.testing.assert_array_equal((painted == label.color).all(-1), instance == label.instanceId)
        depth = read_depth_channel(out / f"sequence.{frame.sequence}" / by_type[DepthAnnotation].filename)
        np.testing.assert_array_equal(depth, _native(dataset, "depth", frame.frame))


def read_depth_channel(path: Path) -> np.ndarray:
    from s3dsg.codecs import decode_exr

    return decode_exr(path.read_bytes(), "R")


def test_solo_pose_is_unity_left_handed_y_up() -> None:
    # A camera at (1, 2, 3) looking along our +y (north), level: OpenCV x east, y down, z north.
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    pose[:3, 3] = (1, 2, 3)
    position, rotation = unity_pose(pose)
    assert position == [1.0, 3.0, 2.0]  # Unity y is our z (up), Unity z our y
    np.testing.assert_allclose(rotation, [0, 0, 0, 1], atol=1e-12)  # Unity's identity looks along +z, y up


# -- Replica (ConceptGraphs) --------------------------------------------------------------


def test_replica_reads_back_as_conceptgraphs_does(dataset: Path) -> None:
    ds = load_dataset(dataset)
    basedir = export_dir(dataset, "replica")
    seq = basedir / ds.scene_id  # get_dataset(basedir=basedir, sequence=scene_id)
    colors = _natsorted(list((seq / "results").glob("frame*.jpg")))
    depths = _natsorted(list((seq / "results").glob("depth*.png")))
    assert len(colors) == len(depths) == FRAMES
    config = yaml.safe_load((seq / "replica.yaml").read_text())
    params = config["camera_params"]
    assert config["dataset_name"] == "replica"
    k = ds.intrinsics
    assert (params["image_width"], params["image_height"]) == (k.width, k.height)
    assert (params["fx"], params["fy"], params["cx"], params["cy"]) == (k.fx, k.fy, k.cx, k.cy)
    assert params["png_depth_scale"] == 6553.5 and params["crop_edge"] == 0
    for frame, color, depth_png in zip(ds.frames, colors, depths, strict=True):
        assert color.read_bytes() == ds.path("rgb", frame).read_bytes()
        # ConceptGraphs reads the PNG as int64 and divides by png_depth_scale.
        depth = read_image(depth_png).astype(np.int64) / params["png_depth_scale"]
        np.testing.assert_allclose(depth, _native(dataset, "depth", frame), atol=1 / 6553.5, rtol=0)
    rows = np.loadtxt(seq / "traj.txt")
    assert rows.shape == (FRAMES, 16)
    np.testing.assert_array_equal(rows.reshape(-1, 4, 4), ds.poses)


def test_replica_ground_truth_detections(dataset: Path) -> None:
    ds = load_dataset(dataset)
    seq = export_dir(dataset, "replica") / ds.scene_id
    classes = json.loads((seq / "gsa_classes_gt.json").read_text())
    assert classes == ds.class_names()
    color = seq / "results" / "frame000001.jpg"
    # The mapper's lookup: results/<name>.jpg -> gsa_detections_<variant>/<name>.pkl.gz
    path = (color.parent.parent / "gsa_detections_gt" / color.name).with_suffix(".pkl.gz")
    raw = gzip.decompress(path.read_bytes())
    assert b"_core" not in raw  # NumPy 1.x cannot import numpy._core
    gobs = pickle.loads(raw)
    keys = {"xyxy", "confidence", "class_id", "mask", "classes", "image_crops", "image_feats", "text_feats"}
    assert set(gobs) == keys
    instance = _native(dataset, "instance", 1)
    ids = sorted(set(np.unique(instance).tolist()) - {0})
    n = len(ids)
    assert gobs["xyxy"].shape == (n, 4) and gobs["xyxy"].dtype == np.float32
    assert gobs["confidence"].shape == (n,) and (gobs["confidence"] == 1).all()
    assert gobs["mask"].shape == (n, HEIGHT, WIDTH) and gobs["mask"].dtype == bool
    assert gobs["image_feats"].shape == (n, 0) and gobs["text_feats"].shape == (n, 0)
    assert gobs["classes"] == classes and gobs["image_crops"] == []
    for i, iid in enumerate(ids):
        np.testing.assert_array_equal(gobs["mask"][i], instance == iid)
        assert classes[gobs["class_id"][i]] == ds.by_instance[iid].semantic_class
        ys, xs = np.nonzero(instance == iid)
        assert gobs["xyxy"][i].tolist() == [xs.min(), ys.min(), xs.max(), ys.max()]
    gobs["mask"][0, 0, 0] ^= True  # arrays come back writeable


# -- ScanNet ---------------------------------------------------------------------------------


def test_scannet_reads_back(dataset: Path) -> None:
    ds = load_dataset(dataset)
    out = export_dir(dataset, "scannet")
    k = np.loadtxt(out / "intrinsic" / "intrinsic_color.txt")
    np.testing.assert_array_equal(k[:3, :3], ds.intrinsics.matrix())
    np.testing.assert_array_equal(np.loadtxt(out / "intrinsic" / "intrinsic_depth.txt"), k)
    assert len(list((out / "color").glob("*.jpg"))) == FRAMES
    for frame, pose in zip(ds.frames, ds.poses, strict=True):
        depth = read_image(out / "depth" / f"{frame}.png") / 1000.0
        np.testing.assert_allclose(depth, _native(dataset, "depth", frame), atol=1e-3, rtol=0)
        np.testing.assert_array_equal(np.loadtxt(out / "pose" / f"{frame}.txt"), pose)
        assert (out / "color" / f"{frame}.jpg").read_bytes() == ds.path("rgb", frame).read_bytes()
        instance = read_image(out / "instance-filt" / f"{frame}.png")
        np.testing.assert_array_equal(instance, _native(dataset, "instance", frame))


# -- determinism -----------------------------------------------------------------------------


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("name", sorted(EXPORTERS))
def test_exporting_twice_gives_identical_bytes(dataset: Path, tmp_path: Path, name: str) -> None:
    export(dataset, name, tmp_path / "again")
    again = _tree(tmp_path / "again")
    assert again == _tree(export_dir(dataset, name))
    export(dataset, name, tmp_path / "again")  # over an existing export: same files, nothing left over
    assert _tree(tmp_path / "again") == again


def test_stale_frames_of_a_longer_export_are_removed(tmp_path: Path) -> None:
    long = make_dataset(tmp_path / "long", frames=5)
    short = make_dataset(tmp_path / "short", frames=3)
    out = tmp_path / "out"
    for name in EXPORTERS:
        export(long, name, out / name)
        export(short, name, out / name)
        assert _tree(out / name) == _tree(export(short, name, tmp_path / "fresh" / name)), name


def test_unknown_format_is_an_input_error(dataset: Path) -> None:
    from s3dsg.errors import InputError

    with pytest.raises(InputError, match="unknown export format"):
        export(dataset, "nope")
