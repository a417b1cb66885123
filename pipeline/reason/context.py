"""Interaction Context Estimator: what each person can see, and how much of it.

From a person's head pose we model a visual frustum (field of view, range), render every
map entity and every other person from the head as a depth image, densify each entity's
sparse projected points into a silhouette (each point covers the pixels its voxel would),
resolve occlusions per pixel, and score each entity by its silhouette occlusion index (SOI):
the visible fraction of its projected silhouette.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.config import ContextConfig

DEPTH_EPS = 0.05  # metres: an entity is in front at a pixel when within this of the nearest depth
HEAD_RADIUS = 0.09  # metres from the face surface the depth sees to the head's centre


@dataclass(frozen=True)
class HeadPose:
    """A person's head in the world: centre and head-to-world rotation (+Z = gaze, +Y down)."""

    position: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3)

    @property
    def gaze(self) -> np.ndarray:
        return self.rotation[:, 2]


@dataclass(frozen=True)
class SceneEntity:
    """An entity to render: id, class, and world points (already thinned to `voxel`)."""

    id: str
    class_name: str
    points: np.ndarray  # (N, 3)
    voxel: float
    is_person: bool = False

    @property
    def center(self) -> np.ndarray:
        return self.points.mean(axis=0)


@dataclass(frozen=True)
class Visible:
    entity: str
    class_name: str
    visibility: float  # SOI in [0, 1]
    distance: float  # metres, head to the entity's nearest point
    bearing_deg: float  # smallest angle between the gaze and the entity's points in view
    pixels: int  # silhouette pixels in the person's view
    is_person: bool = False


def estimate_head_pose(
    observation,
    depth: np.ndarray,
    intrinsics,
    camera_to_world: np.ndarray,
    person_mask: np.ndarray | None = None,
) -> HeadPose:
    """Head centre from the depth inside the head box (the paper's two-stage strategy), rotation
    from the observation; falls back to the observation's own centre where depth has nothing."""
    x0, y0, x1, y1 = (round(v) for v in observation.box)
    x1, y1 = x1 + 1, y1 + 1  # head boxes are inclusive (s3dsg.heads)
    h, w = depth.shape
    x0, x1, y0, y1 = max(0, x0), min(w, x1), max(0, y0), min(h, y1)
    patch = depth[y0:y1, x0:x1]
    valid = patch > 0
    if person_mask is not None:
        valid &= person_mask[y0:y1, x0:x1]
    if x1 > x0 and y1 > y0 and valid.any():
        z = float(np.median(patch[valid])) + HEAD_RADIUS
        u, v = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        centre_cam = np.array(
            [(u - intrinsics.cx) * z / intrinsics.fx, (v - intrinsics.cy) * z / intrinsics.fy, z]
        )
    else:
        centre_cam = np.asarray(observation.center, dtype=float)
    r_cw = camera_to_world[:3, :3]
    return HeadPose(r_cw @ centre_cam + camera_to_world[:3, 3], r_cw @ observation.rotation_matrix())


def view_size(config: ContextConfig) -> tuple[int, int, float, float]:
    """(width, height, fx, fy) of the person's pinhole view."""
    w = config.width
    tx, ty = math.tan(math.radians(config.hfov_deg) / 2), math.tan(math.radians(config.vfov_deg) / 2)
    h = max(8, round(w * ty / tx))
    return w, h, (w / 2) / tx, (h / 2) / ty


def visible_entities(head: HeadPose, entities: list[SceneEntity], config: ContextConfig) -> list[Visible]:
    """Every entity with a silhouette in the person's frustum, nearest-first visibility resolved."""
    import cv2

    w, h, fx, fy = view_size(config)
    cx, cy = w / 2.0, h / 2.0
    world_to_head = head.rotation.T
    layers: list[tuple[SceneEntity, np.ndarray, tuple[int, int, int, int], float, float]] = []
    front = np.full((h, w), np.inf, dtype=np.float32)
    for entity in entities:
        local = (entity.points - head.position) @ world_to_head.T
        z = local[:, 2]
        near = (z > 0.05) & (z < config.range_m)
        if not near.any():
            continue
        local, z = local[near], z[near]
        u = fx * local[:, 0] / z + cx
        v = fy * local[:, 1] / z + cy
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        if not inside.any():
            continue
        u, v, z = u[inside].astype(np.int32), v[inside].astype(np.int32), z[inside].astype(np.float32)
        # A voxel of size s at depth z covers about s * f / z pixels: splat each point that wide.
        k = int(np.clip(np.ceil(np.median(entity.voxel * fx / z)), 1, 31)) | 1
        pad = k // 2
        u0, u1 = max(0, u.min() - pad), min(w, u.max() + pad + 1)
        v0, v1 = max(0, v.min() - pad), min(h, v.max() + pad + 1)
        sparse = np.full((v1 - v0, u1 - u0), np.inf, dtype=np.float32)
        order = np.argsort(-z, kind="stable")  # nearest last, so its depth is the one kept
        sparse[v[order] - v0, u[order] - u0] = z[order]
        kernel = np.ones((k, k), np.uint8)
        dense = cv2.erode(sparse, kernel)  # min filter: each pixel takes its nearest point's depth
        # close the gaps between neighbouring points' footprints so surfaces read as solid
        closed = cv2.morphologyEx(np.isfinite(dense).astype(np.uint8), cv2.MORPH_CLOSE, kernel)
        if (closed > 0).any() and not np.isfinite(dense[closed > 0]).all():
            fill = cv2.erode(dense, np.ones((2 * k + 1, 2 * k + 1), np.uint8))
            dense = np.where(np.isfinite(dense), dense, np.where(closed > 0, fill, np.inf))
        box = (v0, v1, u0, u1)
        np.minimum(front[v0:v1, u0:u1], dense, out=front[v0:v1, u0:u1])
        nearest = float(np.min(np.linalg.norm(entity.points - head.position, axis=1)))
        # Bearing to the entity's nearest-to-the-gaze point in view, not to its centre: a person's
        # gaze meets a face or a screen, which sit far from the centre of a body or a cabinet.
        in_view = local[inside]
        cos = in_view[:, 2] / np.maximum(np.linalg.norm(in_view, axis=1), 1e-9)
        bearing = math.degrees(math.acos(float(np.clip(cos.max(), -1.0, 1.0))))
        layers.append((entity, dense, box, nearest, bearing))
    out = []
    for entity, dense, (v0, v1, u0, u1), nearest, bearing in layers:
        silhouette = np.isfinite(dense)
        pixels = int(silhouette.sum())
        if pixels == 0:
            continue
        shown = silhouette & (dense <= front[v0:v1, u0:u1] + DEPTH_EPS)
        out.append(
            Visible(
                entity.id,
                entity.class_name,
                float(shown.sum()) / pixels,
                nearest,
                bearing,
                pixels,
                entity.is_person,
            )
        )
    out.sort(key=lambda e: (-e.visibility, e.distance, e.entity))
    return out
