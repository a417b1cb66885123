"""The dataset viewer: a hand-made two-frame dataset served headless on a free local port."""

from __future__ import annotations

import socket
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image
from serve_fixture import free_port

import synth.viewers.dataset_viewer as view_module
from s3dsg.camera import CameraIntrinsics, CameraPose, Trajectory
from s3dsg.entities import HumanState
from s3dsg.errors import InputError
from s3dsg.geometry import Box3D
from s3dsg.relations import Relation
from s3dsg.scene import Room, SceneObject, ScenePerson, SceneRecord
from synth.viewers.dataset_viewer import NO_BOX, colour_depth, instance_colours, read_dataset, serve_dataset

W, H = 32, 24
PLY_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"),
                      ("blue", "u1"), ("instance", "<u2")])  # fmt: skip


def make_record() -> SceneRecord:
    def obj(eid: str, iid: int, cls: str, centre, extent, category="furniture") -> SceneObject:
        return SceneObject(
            id=eid, instance_id=iid, class_name=cls, semantic_class=cls, room="living_room_0",
            box=Box3D(center=centre, extent=extent), asset_id=f"a_{cls}", category=category, size=extent,
        )  # fmt: skip

    def person(eid: str, iid: int, head, posture="standing") -> ScenePerson:
        state = HumanState(posture=posture, head_position=head, gaze_direction=(1.0, 0.0, 0.0))
        box = Box3D(center=(head[0], head[1], head[2] / 2), extent=(0.5, 0.4, head[2]))
        return ScenePerson(id=eid, instance_id=iid, box=box, state=state, scenario="test")

    return SceneRecord(
        scene_id="view_test", seed=0, config={},
        rooms=[Room(id="living_room_0", type="living_room", lower=(0, 0), upper=(5, 4), ceiling_height=2.6)],
        objects=[
            obj("floor_0", 1, "floor", (2.5, 2.0, -0.01), (5.0, 4.0, 0.02), "structure"),
            obj("ceiling_0", 4, "ceiling", (2.5, 2.0, 2.61), (5.0, 4.0, 0.02), "structure"),
            obj("sofa_0", 2, "sofa", (1.0, 2.0, 0.4), (2.0, 0.9, 0.8)),
            obj("tv_0", 3, "tv", (4.5, 2.0, 1.0), (0.1, 1.2, 0.7), "appliance"),
        ],
        humans=[person("person_0", 10, (1.0, 2.0, 1.2), "sitting"), person("person_1", 11, (3.0, 1.0, 1.6))],
        relationships=[
            Relation(subject="person_0", frame="SIT", object="sofa_0", kind="local"),
            Relation(subject="person_0", frame="SEE", object="tv_0", kind="remote"),
            Relation(subject="person_1", frame="SPEAK", object="person_0", kind="local"),
        ],
    )  # fmt: skip


def pose(frame: int, x: float) -> CameraPose:
    # looking along world +x: camera z -> world x, camera x -> world -y, camera y -> world -z
    m = np.array([[0, 0, 1, x], [-1, 0, 0, 2.0], [0, -1, 0, 1.2], [0, 0, 0, 1]], float)
    return CameraPose.from_matrix(frame, m, timestamp=frame * 0.5)


def write_dataset(root: Path) -> Trajectory:
    import OpenEXR

    record = make_record()
    (root / "scene.json").write_text(record.model_dump_json())
    traj = Trajectory(intrinsics=CameraIntrinsics.from_fov(W, H, 90.0), poses=[pose(0, 0.5), pose(1, 1.5)])
    for sub in ("camera", "frames/rgb", "frames/depth", "frames/instance", "pointclouds"):
        (root / sub).mkdir(parents=True)
    (root / "camera/trajectory.json").write_text(traj.model_dump_json())
    for frame, colour in ((0, (255, 0, 0)), (1, (0, 0, 255))):
        Image.fromarray(np.full((H, W, 3), colour, np.uint8)).save(
            root / f"frames/rgb/{frame:06d}.jpg", quality=95
        )
        depth = np.linspace(1.0, 3.0 + frame, W * H, dtype=np.float32).reshape(H, W)
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        OpenEXR.File(header, {"Z": depth}).write(str(root / f"frames/depth/{frame:06d}.exr"))
        mask = np.zeros((H, W), np.uint16)
        mask[:, : W // 2 + frame * 4] = 2
        cv2.imwrite(str(root / f"frames/instance/{frame:06d}.png"), mask)
    write_ply(root / "pointclouds/scene.ply", 500)
    return traj


def write_ply(path: Path, n: int) -> None:
    cloud = np.zeros(n, PLY_DTYPE)
    rng = np.random.default_rng(0)
    for axis, size in zip("xyz", (5.0, 4.0, 2.6), strict=True):
        cloud[axis] = rng.uniform(0, size, n)
    cloud["red"], cloud["instance"] = 200, 2
    cloud["instance"][:100] = 4  # the ceiling's
    types = {"x": "float", "y": "float", "z": "float", "red": "uchar", "green": "uchar", "blue": "uchar"}
    props = "".join(f"property {types.get(name, 'ushort')} {name}\n" for name in PLY_DTYPE.names)
    header = f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\n{props}end_header\n"
    path.write_bytes(header.encode("ascii") + cloud.tobytes())


@pytest.fixture
def dataset(tmp_path: Path) -> tuple[Path, Trajectory]:
    return tmp_path, write_dataset(tmp_path)


@pytest.fixture
def served(dataset):
    root, traj = dataset
    server = serve_dataset(root, port=free_port(), block=False)
    yield server, traj
    server.stop()


def test_listens_on_localhost_only(served) -> None:
    server, _ = served
    assert server.get_host() == "127.0.0.1"
    with socket.create_connection(("127.0.0.1", server.get_port()), timeout=5):
        pass
    # The listening socket is bound to loopback, not to every interface (read from the kernel's
    # table; no traffic leaves loopback).
    port = f"{server.get_port():04X}"
    listening = [
        line.split()[1]
        for line in Path("/proc/net/tcp").read_text().splitlines()[1:]
        if line.split()[1].endswith(":" + port) and line.split()[3] == "0A"
    ]
    assert listening and all(addr.startswith("0100007F:") for addr in listening), listening


def test_scene_has_frustums_labels_edges_and_cloud(served) -> None:
    server, traj = served
    view, record = server.view, make_record()
    boxed = [o for o in record.objects if o.semantic_class not in NO_BOX]
    assert len(view.frustums) == len(traj.poses)
    assert len(view.boxes) == len(boxed)
    assert len(view.labels) == len(boxed) + len(record.humans)
    assert len(view.edges) == len(record.relationships)
    assert len(view.people) == len(record.humans)
    assert view.cloud is not None and view.cloud.points.shape == (400, 3)
    assert view.cloud.points.dtype == np.float32  # not viser's float16 default
    assert view.ceiling_cloud.points.shape == (100, 3) and not view.ceiling_cloud.visible
    # frustums take the OpenCV camera-to-world pose as it is
    frustum = view.frustums[1]
    np.testing.assert_allclose(frustum.position, traj.poses[1].matrix()[:3, 3])
    rot = view_module.vtf.SO3(np.asarray(frustum.wxyz)).as_matrix()
    np.testing.assert_allclose(rot, traj.poses[1].matrix()[:3, :3], atol=1e-6)


def test_slider_moves_images_and_highlight(served) -> None:
    server, traj = served
    view = server.view
    before = {k: h.image.copy() for k, h in view.images.items()}
    assert before["rgb"][..., 0].mean() > 200  # frame 0 is red
    view.slider.value = 1  # runs the update callback, as a client moving it would
    assert view.frame_index == 1
    assert view.images["rgb"].image[..., 2].mean() > 200  # frame 1 is blue
    for kind in ("rgb", "depth", "instance"):
        assert not np.array_equal(before[kind], view.images[kind].image), kind
    np.testing.assert_allclose(view.highlight.position, traj.poses[1].matrix()[:3, 3])
    assert "000001" in view.frame_text.content


def test_compose_only_folder_shows_boxes_and_a_message(tmp_path: Path) -> None:
    (tmp_path / "scene.json").write_text(make_record().model_dump_json())
    server = serve_dataset(tmp_path, port=free_port(), block=False)
    try:
        view = server.view
        assert "Compose-only" in view.message.content
        assert view.cloud is None and view.slider is None and not view.frustums
        assert len(view.edges) == 3 and view.boxes
    finally:
        server.stop()


def test_not_a_dataset_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"no scene\.json"):
        serve_dataset(tmp_path, port=free_port(), block=False)


def test_point_cloud_is_subsampled(dataset, monkeypatch) -> None:
    monkeypatch.setattr(view_module, "MAX_POINTS", 100)
    data = read_dataset(dataset[0])
    assert len(data.points) <= 100 and data.points.dtype == np.float32
    assert data.colours[0].tolist() == [200, 0, 0]


def test_colour_maps() -> None:
    ids = np.array([[0, 5, 5], [7, 0, 5]], np.uint16)
    colours = instance_colours(ids)
    assert (colours[ids == 0] == 0).all()
    assert (colours[0, 1] == colours[1, 2]).all() and not (colours[0, 1] == colours[1, 0]).all()
    np.testing.assert_array_equal(colours, instance_colours(ids))  # stable across calls
    depth = colour_depth(np.array([[0.0, 1.0], [2.0, 3.0]], np.float32), far=4.0)
    assert (depth[0, 0] == 0).all() and not (depth[1, 1] == depth[0, 1]).all()
