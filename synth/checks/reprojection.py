"""Depth against the camera poses: a few neighbouring frame pairs, each frame's depth reprojected
into the other's camera on a pixel grid."""

from __future__ import annotations

import numpy as np

from s3dsg.camera import CameraIntrinsics, Trajectory
from s3dsg.dataset import FRAME_FILES
from synth.checks.checked_dataset import CheckedDataset
from synth.checks.frame_checks import FrameResult

REPROJECTION_LIMIT_M = 0.02  # median |depth difference| between neighbours, over shared pixels
DEPTH_PAIRS = 6  # neighbouring frame pairs reprojected
REPROJECTION_SAMPLES = 20000  # pixels sampled per pair (a regular grid)
MIN_SHARED = 0.05  # a pair sharing fewer sampled pixels than this fraction sees nothing in common
OCCLUDED_M = 0.05  # a point this far behind the surface the other frame sees there is hidden


def depth_pairs(frames: list[int], trajectory: Trajectory | None) -> list[tuple[int, int]]:
    """A few neighbouring pairs spread over the sequence (far-apart frames may share nothing)."""
    if len(frames) < 2 or trajectory is None:
        return []
    starts = np.unique(np.linspace(0, len(frames) - 2, min(DEPTH_PAIRS, len(frames) - 1)).round().astype(int))
    return [(frames[i], frames[i + 1]) for i in starts]


def check_depth_vs_poses(ds: CheckedDataset, frames: list[int], results: dict[int, FrameResult]) -> None:
    if ds.trajectory is None:
        return
    poses = dict(zip(frames, ds.trajectory.matrices("opencv"), strict=True))
    k = ds.trajectory.intrinsics
    for a, b in depth_pairs(frames, ds.trajectory):
        da, db = results[a].depth, results[b].depth
        if da is None or db is None or da.shape != (k.height, k.width) or db.shape != da.shape:
            continue
        error, shared, sampled = reprojection_error(da, db, poses[a], poses[b], k)
        if shared >= max(10, MIN_SHARED * sampled) and error > REPROJECTION_LIMIT_M:
            names = " and ".join(FRAME_FILES["depth"].format(frame=f) for f in (a, b))
            ds.add(
                names,
                f"depth disagrees with the camera poses: reprojecting frame {a} into {b} gives a median "
                f"|difference| of {error:.3f} m over {shared} pixels (limit {REPROJECTION_LIMIT_M} m)",
            )


def reprojection_error(
    depth_a: np.ndarray, depth_b: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray, k: CameraIntrinsics
) -> tuple[float, int, int]:
    """(median depth disagreement in m, pixels compared, pixels sampled), the worse of the two
    directions a->b and b->a (`one_way_error`)."""
    forward = one_way_error(depth_a, depth_b, pose_a, pose_b, k)
    backward = one_way_error(depth_b, depth_a, pose_b, pose_a, k)
    return max(forward, backward)


def one_way_error(
    depth_a: np.ndarray, depth_b: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray, k: CameraIntrinsics
) -> tuple[float, int, int]:
    """(median disagreement in m, pixels compared, pixels sampled) of frame a's depth moved into b.

    A regular grid of frame a's pixels is lifted with its depth, moved into frame b's camera
    and compared with the range of frame b's depth around the pixel it lands on (3x3, so that
    a coarse image's steep surfaces and edges are not read as errors). A point that lands
    behind what b sees is occluded there and not compared: frames far apart (a short sequence
    crossing a home) hide much of each other. A wrong pose or depth still shows, in this
    direction or the other, as surfaces one frame sees through."""
    h, w = depth_a.shape
    step = max(1, int(np.sqrt(h * w / REPROJECTION_SAMPLES)))
    v, u = np.mgrid[0:h:step, 0:w:step]
    z = depth_a[v, u].astype(np.float64)
    valid = z > 0
    u, v, z = u[valid], v[valid], z[valid]
    points = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z, np.ones_like(z)])
    in_b = np.linalg.inv(pose_b) @ pose_a @ points
    zb = in_b[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ub = np.rint(k.fx * in_b[0] / zb + k.cx)
        vb = np.rint(k.fy * in_b[1] / zb + k.cy)
    inside = (zb > 1e-6) & (ub >= 0) & (ub < w) & (vb >= 0) & (vb < h)
    rows, cols, predicted = vb[inside].astype(int), ub[inside].astype(int), zb[inside]
    window = _depth_windows(depth_b.astype(np.float64), rows, cols)  # (n, 9), 0 where unseen
    seen = window > 0
    lowest = np.where(seen, window, np.inf).min(1)
    highest = np.where(seen, window, -np.inf).max(1)
    compared = seen.any(1) & (predicted <= highest + OCCLUDED_M)
    if not compared.any():
        return 0.0, 0, int(valid.sum())
    gap = np.maximum(lowest - predicted, 0.0) + np.maximum(predicted - highest, 0.0)
    return float(np.median(gap[compared])), int(compared.sum()), int(valid.sum())


def _depth_windows(depth: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(n, 9) depths of the 3x3 neighbourhood of each (row, col), clipped at the image edge."""
    h, w = depth.shape
    offsets = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    r = np.clip(rows[:, None] + offsets[:, 0], 0, h - 1)
    c = np.clip(cols[:, None] + offsets[:, 1], 0, w - 1)
    return depth[r, c]
