"""A small but complete rendered dataset (docs/dataset-format.md) made without the renderer.

A box room (floor, walls and ceiling) holds a sofa, a table and a box-shaped person. Each
frame is ray-cast analytically against those axis-aligned boxes, so depth is exact and the
masks, point clouds and poses agree by construction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from s3dsg.camera import CameraIntrinsics, CameraPose, Trajectory
from s3dsg.codecs import encode_exr, encode_jpeg, encode_png
from s3dsg.dataset import (
    FRAME_FILES,
    HEADS,
    INSTANCE_CLOUD,
    INSTANCES,
    INTRINSICS,
    MANIFEST,
    QUERIES,
    RELATIONSHIPS,
    SCENE_CLOUD,
    SEMANTIC_CLASSES,
    TRAJECTORY,
    DatasetManifest,
    FileEntry,
    InstanceEntry,
    InstanceTable,
    SemanticClass,
    SemanticClasses,
    frame_path,
    heads_path,
)
from s3dsg.entities import HumanState
from s3dsg.geometry import Box3D
from s3dsg.io import atomic_write_bytes, atomic_write_text, write_model
from s3dsg.ply import CLOUD_DTYPE, encode_ply
from s3dsg.queries import QueriesFile, Query
from s3dsg.relations import Relation
from s3dsg.scene import Room, SceneObject, ScenePerson, SceneRecord
from synth.exports.common import json_text
from synth.render.head_observations import HeadObserver

SCENE_ID = "fixture_room"
SEED = 7
ROOM = ((0.0, 0.0, 0.0), (5.0, 4.0, 2.6))


@dataclass(frozen=True)
class _Box:
    entity_id: str
    instance_id: int
    name: str  # class name = semantic class
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    color: tuple[int, int, int]
    kind: str = "object"


BOXES = [
    _Box("floor_1", 1, "floor", (0.0, 0.0, -0.02), (5.0, 4.0, 0.0), (150, 120, 90)),
    _Box("wall_1", 2, "wall", ROOM[0], ROOM[1], (220, 215, 200)),
    _Box("sofa_1", 3, "sofa", (1.0, 2.8, 0.0), (3.0, 3.7, 0.8), (60, 90, 160)),
    _Box("table_1", 4, "table", (1.6, 1.5, 0.0), (2.6, 2.1, 0.45), (140, 80, 40)),
    _Box("person_1", 5, "person", (1.8, 2.9, 0.0), (2.3, 3.4, 1.25), (200, 150, 130), "human"),
]
CLASSES = ["none", "floor", "wall", "sofa", "table", "person"]
CLASS_COLORS = [(0, 0, 0), (150, 120, 90), (220, 215, 200), (60, 90, 160), (140, 80, 40), (255, 0, 0)]


def make_dataset(root: Path, frames: int = 4, width: int = 64, height: int = 48) -> Path:
    """Write the fixture dataset under `root` and return `root`."""
    root = Path(root)
    intrinsics = CameraIntrinsics.from_fov(width, height, 70.0)
    poses = [_camera_pose(k) for k in range(frames)]
    record = _scene_record()
    write_model(root / "scene.json", record)
    write_model(root / RELATIONSHIPS, record.relationships_file())
    write_model(root / QUERIES, _queries())
    atomic_write_text(root / "config.json", json_text({"seed": SEED, "config": record.config}))
    write_model(root / INTRINSICS, intrinsics)
    trajectory = Trajectory(
        intrinsics=intrinsics,
        poses=[CameraPose.from_matrix(k, p, timestamp=k / 10) for k, p in enumerate(poses)],
    )
    write_model(root / TRAJECTORY, trajectory)
    write_model(root / INSTANCES, _instance_table())
    write_model(root / SEMANTIC_CLASSES, _semantic_classes())
    heads = HeadObserver(record, intrinsics)  # the person's head is its still state (no track)
    for k, pose in enumerate(poses):
        image = _render(intrinsics, pose)
        _write_frame(root, k, image)
        write_model(heads_path(root, k), heads.observe(k, pose, image["instance"], image["depth"]))
    clouds = _write_point_clouds(root)
    write_model(root / MANIFEST, _manifest(frames, width, height, clouds))
    return root


# -- scene -------------------------------------------------------------------------------


def _box3d(box: _Box) -> Box3D:
    return Box3D.from_bounds(box.lower, box.upper)


def _scene_record() -> SceneRecord:
    objects = [
        SceneObject(
            id=b.entity_id, instance_id=b.instance_id, class_name=b.name, semantic_class=b.name,
            box=_box3d(b), point_cloud=INSTANCE_CLOUD.format(entity_id=b.entity_id), asset_id=f"box_{b.name}",
            category="structure" if b.name in ("floor", "wall") else "furniture",
            size=tuple(float(u - lo) for lo, u in zip(b.lower, b.upper, strict=True)),
        )
        for b in BOXES
        if b.kind == "object"
    ]  # fmt: skip
    person = BOXES[-1]
    human = ScenePerson(
        id=person.entity_id, instance_id=person.instance_id, box=_box3d(person),
        point_cloud=INSTANCE_CLOUD.format(entity_id=person.entity_id),
        state=HumanState(posture="sitting", head_position=(2.05, 3.15, 1.15), gaze_direction=(0.0, -1.0, 0.0),
                         activity="looking at the table"),
        scenario="sit_and_look", support="sofa_1", gaze_target="table_1",
    )  # fmt: skip
    relations = [
        Relation(subject="person_1", frame="SIT", object="sofa_1", kind="local", phrase="sitting on"),
        Relation(subject="person_1", frame="SEE", object="table_1", kind="remote", phrase="looking at"),
    ]
    return SceneRecord(
        scene_id=SCENE_ID,
        seed=SEED,
        config={"preset": "fixture"},
        rooms=[
            Room(
                id="living_room_1", type="living_room", lower=(0.0, 0.0), upper=(5.0, 4.0), ceiling_height=2.6
            )
        ],
        objects=objects,
        humans=[human],
        relationships=relations,
    )


def _queries() -> QueriesFile:
    return QueriesFile(
        scene_id=SCENE_ID,
        queries=[Query(id="q1", type="activity", text="Who is sitting on the sofa?", answers=["person_1"])],
    )


def _instance_table() -> InstanceTable:
    return InstanceTable(
        instances=[
            InstanceEntry(
                instance_id=b.instance_id,
                entity_id=b.entity_id,
                class_name=b.name,
                semantic_class=b.name,
                semantic_index=CLASSES.index(b.name),
                kind=b.kind,
            )
            for b in BOXES
        ]
    )


def _semantic_classes() -> SemanticClasses:
    return SemanticClasses(
        classes=[
            SemanticClass(index=i, name=n, color=c)
            for i, (n, c) in enumerate(zip(CLASSES, CLASS_COLORS, strict=True))
        ]
    )


# -- cameras and rendering ---------------------------------------------------------------


def _camera_pose(k: int) -> np.ndarray:
    """Camera-to-world (OpenCV axes): a camera swaying left and right, panning with it, in the room."""
    sway = np.sin(0.075 * k)  # about 6 cm a frame at first; bounded for any frame count
    eye = np.array([2.2 + 0.8 * sway, 0.35 + 0.1 * (1 - np.cos(0.05 * k)), 1.5])
    target = np.array([2.0 + 0.4 * sway, 3.0, 0.6])
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = eye
    return pose


def _render(intrinsics: CameraIntrinsics, pose: np.ndarray) -> dict[str, np.ndarray]:
    """Ray-cast every pixel centre against the boxes; depth is the z-distance (t with d_z = 1)."""
    v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width].astype(np.float64)
    d_cam = np.stack(
        [(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)], -1
    )
    dirs = d_cam @ pose[:3, :3].T
    origin = pose[:3, 3]
    best = np.full(u.shape, np.inf)
    instance = np.zeros(u.shape, np.uint16)
    shade = np.ones(u.shape)
    for box in BOXES[1:]:  # the floor is the room's bottom face, found with the walls
        t, axis, inside = _hit(
            origin, dirs, np.array(box.lower), np.array(box.upper), box.entity_id == "wall_1"
        )
        closer = t < best
        best[closer] = t[closer]
        iid = np.full(u.shape, box.instance_id, np.uint16)
        if inside:  # leaving the room through the bottom face means hitting the floor
            floor = (axis == 2) & (dirs[..., 2] < 0)
            iid[floor] = BOXES[0].instance_id
        instance[closer] = iid[closer]
        shade[closer] = (0.55 + 0.15 * axis)[closer]
    depth = np.where(np.isfinite(best), best, 0.0).astype(np.float32)
    colors = np.zeros((65536, 3), np.float64)
    sem_lut = np.zeros(65536, np.uint16)
    for box in BOXES:
        colors[box.instance_id] = box.color
        sem_lut[box.instance_id] = CLASSES.index(box.name)
    rgb = np.clip(colors[instance] * shade[..., None], 0, 255).astype(np.uint8)
    return {"rgb": rgb, "depth": depth, "instance": instance, "semantic": sem_lut[instance]}


def _hit(
    origin: np.ndarray, dirs: np.ndarray, lower: np.ndarray, upper: np.ndarray, inside: bool
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Ray parameter of the entry (or, from inside, the exit) face of a box and that face's axis."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lower - origin) / dirs, (upper - origin) / dirs
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    t_near, t_far = near.max(-1), far.min(-1)
    if inside:
        return t_far, far.argmin(-1), True
    hit = (t_near <= t_far) & (t_near > 1e-6)
    return np.where(hit, t_near, np.inf), near.argmax(-1), False


def _write_frame(root: Path, k: int, image: dict[str, np.ndarray]) -> None:
    depth = image["depth"]
    mm = np.rint(depth.astype(np.float64) * 1000.0)
    mm[mm > 65535] = 0
    atomic_write_bytes(frame_path(root, "rgb", k), encode_jpeg(image["rgb"]))
    atomic_write_bytes(frame_path(root, "depth", k), encode_exr({"Z": depth}))
    atomic_write_bytes(frame_path(root, "depth_mm", k), encode_png(mm.astype(np.uint16)))
    atomic_write_bytes(frame_path(root, "instance", k), encode_png(image["instance"]))
    atomic_write_bytes(frame_path(root, "semantic", k), encode_png(image["semantic"]))


# -- point clouds and the manifest -------------------------------------------------------


def _surface_points(box: _Box, step: float = 0.1) -> np.ndarray:
    """Points on a box's faces on a regular grid (the floor: its top face only)."""
    lo, hi = np.array(box.lower), np.array(box.upper)
    points = []
    for axis in range(3):
        if box.name == "floor" and axis != 2:
            continue
        others = [a for a in range(3) if a != axis]
        grids = [np.arange(lo[a] + step / 2, hi[a], step) for a in others]
        a, b = np.meshgrid(*grids, indexing="ij")
        for value in (hi[axis],) if box.name == "floor" else (lo[axis], hi[axis]):
            p = np.zeros((a.size, 3))
            p[:, axis], p[:, others[0]], p[:, others[1]] = value, a.ravel(), b.ravel()
            points.append(p)
    xyz = np.concatenate(points)
    cloud = np.zeros(len(xyz), CLOUD_DTYPE)
    cloud["x"], cloud["y"], cloud["z"] = xyz.T
    cloud["red"], cloud["green"], cloud["blue"] = box.color
    cloud["instance"] = box.instance_id
    return cloud


def _write_point_clouds(root: Path) -> list[str]:
    clouds = {b.entity_id: _surface_points(b, 0.2 if b.name in ("floor", "wall") else 0.1) for b in BOXES}
    paths = []
    for entity_id, cloud in clouds.items():
        rel = INSTANCE_CLOUD.format(entity_id=entity_id)
        atomic_write_bytes(root / rel, encode_ply(cloud))
        paths.append(rel)
    atomic_write_bytes(root / SCENE_CLOUD, encode_ply(np.concatenate(list(clouds.values()))))
    return paths


def _manifest(frames: int, width: int, height: int, clouds: list[str]) -> DatasetManifest:
    files = [
        FileEntry(path="scene.json", kind="json", meaning="scene record (SceneRecord)"),
        FileEntry(path=RELATIONSHIPS, kind="json", meaning="ground-truth relations (RelationshipsFile)"),
        FileEntry(path=QUERIES, kind="json", meaning="queries (QueriesFile)"),
        FileEntry(path="config.json", kind="json", meaning="resolved config and seed"),
        FileEntry(
            path=INTRINSICS, kind="json", meaning="CameraIntrinsics", units="pixels", convention="OpenCV"
        ),
        FileEntry(path=TRAJECTORY, kind="json", meaning="Trajectory", units="m", convention="OpenCV, Z-up"),
        FileEntry(path=INSTANCES, kind="json", meaning="InstanceTable"),
        FileEntry(path=SEMANTIC_CLASSES, kind="json", meaning="SemanticClasses"),
        FileEntry(path=SCENE_CLOUD, kind="ply", meaning="scene point cloud", units="m", convention="world"),
        FileEntry(
            path=INSTANCE_CLOUD, kind="ply", meaning="entity point clouds", units="m", count=len(clouds)
        ),
        *[FileEntry(path=p, kind=k, meaning=f"{k} per frame", count=frames) for k, p in FRAME_FILES.items()],
        FileEntry(path=HEADS, kind="heads", meaning="oracle head observations", count=frames),
    ]
    return DatasetManifest(
        scene_id=SCENE_ID, seed=SEED, frames=frames, width=width, height=height, files=files
    )
