"""People reconstructed as nodes: person masks back-projected, associated and fused over frames.

Each frame's person detection becomes a cloud (depth-discontinuity pixels removed, so a mask
that bleeds past the silhouette does not drag in the wall behind; voxel-downsampled; the
largest DBSCAN cluster by pixels kept). It joins the track whose fused cloud it overlaps most,
or, when no track shares points with it, the track whose floor footprint it lies over (a
person seen from a new side shares few surface points but stands in the same place). People
are static in this benchmark, so a track is a place where someone is; with no match a new
track starts. Ids `person_1`, `person_2`, ... follow the order tracks start: the pipeline's own
numbering, never the dataset's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.backprojection import (
    DBSCAN_EPS,
    DBSCAN_MIN_POINTS,
    CachedCloud,
    aabb,
    auto_stride,
    bounds,
    depth_edges,
    mask_cloud,
    overlap_ratio,
    voxel_down,
)
from pipeline.inputs.detections.base import Detection
from s3dsg.camera import CameraIntrinsics
from s3dsg.geometry import Box3D

MIN_OVERLAP = 0.2  # share of an observation's points on a track's cloud that makes it that track
MIN_FOOTPRINT = 0.5  # else: share of the smaller floor footprint the two boxes have in common
MIN_POINTS = 16  # observations with fewer points (after denoising) are not tracked


@dataclass
class Person:
    """A reconstructed person: fused world cloud, its box, and the frames it was seen in."""

    id: str
    points: np.ndarray  # (N, 3) world, metres
    colors: np.ndarray  # (N, 3) uint8 RGB
    box: Box3D
    frames: list[int]

    def head_height(self, floor_z: float = 0.0) -> float:
        """Height of the top of the cloud above the floor (world z = `floor_z`)."""
        return float(self.points[:, 2].max() - floor_z) if len(self.points) else 0.0


@dataclass
class _Track(CachedCloud):
    id: str
    points: np.ndarray
    colors: np.ndarray
    frames: list[int] = field(default_factory=list)
    _tree: object = None
    _radius: float | None = None


def footprint_share(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float:
    """Area of the two boxes' xy intersection over the smaller xy area."""
    lo, hi = np.maximum(a[0][:2], b[0][:2]), np.minimum(a[1][:2], b[1][:2])
    inter = float(np.prod(np.clip(hi - lo, 0, None)))
    area = min(float(np.prod(a[1][:2] - a[0][:2])), float(np.prod(b[1][:2] - b[0][:2])))
    return inter / area if area > 0 else 0.0


class PeopleTracker:
    """Associates person detections across frames by 3D overlap and fuses their clouds."""

    def __init__(
        self,
        voxel: float = 0.025,
        *,
        min_overlap: float = MIN_OVERLAP,
        min_footprint: float = MIN_FOOTPRINT,
        min_points: int = MIN_POINTS,
        eps: float = DBSCAN_EPS,
        dbscan_min_points: int = DBSCAN_MIN_POINTS,
    ) -> None:
        self.voxel = voxel
        self.min_overlap = min_overlap
        self.min_footprint = min_footprint
        self.min_points = min_points
        self.eps = eps
        self.dbscan_min_points = dbscan_min_points
        self._tracks: list[_Track] = []
        self.frame_clouds: dict[str, np.ndarray] = {}  # the last observe call's cloud per person id

    def observe(
        self,
        frame: int,
        detections: list[Detection],
        depth: np.ndarray,
        intrinsics: CameraIntrinsics,
        camera_to_world: np.ndarray,
        rgb: np.ndarray | None = None,
    ) -> list[str | None]:
        """A person id per detection (None for non-person detections and too-small clouds)."""
        ids: list[str | None] = [None] * len(detections)
        self.frame_clouds = {}
        people = [i for i, d in enumerate(detections) if d.is_person]
        if not people:
            return ids
        stride = auto_stride(intrinsics.width)
        edges = depth_edges(depth, stride)
        clouds: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for i in people:
            points, colors, _ = mask_cloud(
                detections[i].mask, depth, rgb, intrinsics, camera_to_world, voxel=self.voxel, stride=stride,
                edges=edges, eps=self.eps, min_points=self.dbscan_min_points, pixel_weighted=True,
            )  # fmt: skip
            if len(points) >= self.min_points:
                clouds[i] = (points, colors)
        # Greedy one-to-one assignment against the tracks as they stood before this frame.
        pairs = []
        for i, (points, _) in clouds.items():
            box = bounds(points)
            for t, track in enumerate(self._tracks):
                share = overlap_ratio(points, track.tree(), track.radius(self.voxel))
                if share >= self.min_overlap:
                    pairs.append((1.0 + share, i, t))  # point overlap outranks footprint
                else:
                    foot = footprint_share(box, bounds(track.points))
                    if foot >= self.min_footprint:
                        pairs.append((foot, i, t))
        taken_det: dict[int, int] = {}
        taken_track: set[int] = set()
        for _, i, t in sorted(pairs, key=lambda p: (-p[0], p[1], p[2])):
            if i in taken_det or t in taken_track:
                continue
            taken_det[i] = t
            taken_track.add(t)
        for i in sorted(clouds):
            points, colors = clouds[i]
            if i in taken_det:
                track = self._tracks[taken_det[i]]
                track.points, track.colors = voxel_down(
                    np.concatenate([track.points, points]), self.voxel, np.concatenate([track.colors, colors])
                )
                track._tree = track._radius = None
            else:
                track = _Track(f"person_{len(self._tracks) + 1}", points, colors)
                self._tracks.append(track)
            if frame not in track.frames:
                track.frames.append(frame)
            ids[i] = track.id
            self.frame_clouds[track.id] = points
        return ids

    def people(self) -> list[Person]:
        """Every person tracked so far, in the order they were first seen."""
        return [
            Person(
                id=t.id,
                points=t.points.copy(),
                colors=np.clip(np.rint(t.colors), 0, 255).astype(np.uint8),
                box=aabb(t.points),
                frames=sorted(t.frames),
            )
            for t in self._tracks
        ]
