"""Back-projection and the 3D helpers the map and the people tracker share.

Conventions: depth is metres along the camera's +z (OpenCV axes: x right, y down, z forward),
0 where there is no surface; poses are camera-to-world 4x4; points are world (N, 3) float64.

Libraries: DBSCAN is open3d's `PointCloud.cluster_dbscan` (open3d is the project's point-cloud
library and what ConceptGraphs denoises with, so our clusters are its clusters); nearest
neighbours are scipy's `cKDTree` (ConceptGraphs uses faiss for the same exact L2 search; scipy
is already a dependency and exact). Voxel downsampling is a few numpy lines rather than
open3d's `voxel_down_sample`: the same per-voxel mean on the same global grid, but the output
comes sorted by voxel, so equal inputs give equal bytes and colours ride along with positions.
"""

from __future__ import annotations

import numpy as np

from s3dsg.camera import CameraIntrinsics
from s3dsg.geometry import Box3D

# ConceptGraphs' defaults (its base mapping config): 2.5 cm voxels, DBSCAN eps 0.1 m, 10 points.
VOXEL = 0.025
DBSCAN_EPS = 0.1
DBSCAN_MIN_POINTS = 10
# A neighbour whose depth differs by more than this share of the pixel's own depth marks a
# depth discontinuity: the silhouette edge where a mask bleeds onto what lies behind.
EDGE_REL = 0.05


def auto_stride(width: int) -> int:
    """Pixel stride that samples a frame about as densely as a 320-pixel-wide image.

    At 320 pixels and a 70-degree lens a pixel covers 1.3 cm at 3 m, finer than the 2.5 cm
    voxels the clouds are reduced to, so wider images gain almost nothing from every pixel.
    """
    return max(1, int(width) // 320)


def depth_edges(depth: np.ndarray, stride: int = 1, rel: float = EDGE_REL) -> np.ndarray:
    """Boolean mask (of the strided grid) of pixels beside a depth discontinuity or a hole."""
    z = np.asarray(depth, dtype=np.float32)[::stride, ::stride]
    edge = z <= 0
    for axis in (0, 1):
        jump = np.abs(np.diff(z, axis=axis))
        near = np.minimum(
            z[(slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))],
            z[(slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))],
        )
        cut = jump > rel * np.maximum(near, 1e-6)
        if axis == 0:
            edge[:-1] |= cut
            edge[1:] |= cut
        else:
            edge[:, :-1] |= cut
            edge[:, 1:] |= cut
    return edge


def masked_pixels(
    mask: np.ndarray, depth: np.ndarray, stride: int = 1, edges: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Full-image (rows, cols) of the mask's pixels with depth on the strided grid, minus `edges`.

    `edges` is a strided-grid mask from `depth_edges(depth, stride)`; only the mask's bounding
    box is scanned, so small masks on large frames cost little.
    """
    mask = np.asarray(mask, dtype=bool)
    rows_any, cols_any = np.any(mask, axis=1), np.any(mask, axis=0)
    if not rows_any.any():
        empty = np.zeros(0, np.int64)
        return empty, empty
    r0, r1 = np.flatnonzero(rows_any)[[0, -1]]
    c0, c1 = np.flatnonzero(cols_any)[[0, -1]]
    r0, c0 = -(-r0 // stride) * stride, -(-c0 // stride) * stride  # first grid line inside
    sub = mask[r0 : r1 + 1 : stride, c0 : c1 + 1 : stride] & (
        depth[r0 : r1 + 1 : stride, c0 : c1 + 1 : stride] > 0
    )
    if edges is not None:
        sub &= ~edges[r0 // stride : r0 // stride + sub.shape[0], c0 // stride : c0 // stride + sub.shape[1]]
    rr, cc = np.nonzero(sub)
    return rr.astype(np.int64) * stride + r0, cc.astype(np.int64) * stride + c0


def pixels_to_world(
    rows: np.ndarray, cols: np.ndarray, depth: np.ndarray, K: CameraIntrinsics, camera_to_world: np.ndarray
) -> np.ndarray:
    """World points (N, 3) of pixels with depth (pixel centres at integer coordinates, OpenCV)."""
    z = np.asarray(depth, dtype=np.float64)[rows, cols]
    cam = np.stack([(cols - K.cx) * z / K.fx, (rows - K.cy) * z / K.fy, z], axis=1)
    pose = np.asarray(camera_to_world, dtype=np.float64)
    return cam @ pose[:3, :3].T + pose[:3, 3]


def backproject(
    mask: np.ndarray, depth: np.ndarray, K: CameraIntrinsics, camera_to_world: np.ndarray, stride: int = 1
) -> np.ndarray:
    """World points (N, 3) of a boolean mask's pixels that have depth, every `stride`-th pixel."""
    rows, cols = masked_pixels(mask, depth, stride)
    return pixels_to_world(rows, cols, depth, K, camera_to_world)


def voxel_down(
    points: np.ndarray, voxel: float = VOXEL, colors: np.ndarray | None = None, weights: bool = False
):
    """One point per occupied voxel of a global grid: the mean of its points (and colours).

    Returns points, or (points, colors) when colours are given; with `weights`, also how many
    input points each voxel holds (last). Output is sorted by voxel, so it does not depend on
    how inputs are ordered beyond float rounding.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cells = np.floor(points / voxel).astype(np.int64)
    if len(points):
        lo = cells.min(0)
        cells -= lo
        span = cells.max(0) + 1
        key = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    else:
        inverse, counts = np.zeros(0, np.int64), np.zeros(0, np.int64)
    n = len(counts)
    out = (
        np.stack([np.bincount(inverse, points[:, i], minlength=n) for i in range(3)], 1)
        / np.maximum(counts, 1)[:, None]
    )
    result = [out]
    if colors is not None:
        colors = np.asarray(colors, dtype=np.float64).reshape(-1, 3)
        mean = np.stack([np.bincount(inverse, colors[:, i], minlength=n) for i in range(3)], 1)
        result.append(mean / np.maximum(counts, 1)[:, None])
    if weights:
        result.append(counts)
    return result[0] if len(result) == 1 else tuple(result)


def cluster_labels(
    points: np.ndarray, eps: float = DBSCAN_EPS, min_points: int = DBSCAN_MIN_POINTS
) -> np.ndarray:
    """open3d DBSCAN labels (-1 = noise) of (N, 3) points."""
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    return np.asarray(cloud.cluster_dbscan(eps=eps, min_points=min_points, print_progress=False))


def largest_cluster(
    points: np.ndarray,
    eps: float = DBSCAN_EPS,
    min_points: int = DBSCAN_MIN_POINTS,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """Boolean mask of the points in the largest DBSCAN cluster (ConceptGraphs' denoising).

    Size is the number of points, or the sum of `weights` (e.g. pixels per voxel, so a person
    outweighs a patch of far wall that covers fewer pixels but more voxels). Ties go to the
    cluster found first. As ConceptGraphs' `pcd_denoise_dbscan`, a cloud with no cluster, or
    whose largest cluster has under 5 points, is kept whole (too sparse to judge, not noise).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(0, bool)
    labels = cluster_labels(points, eps, min_points)
    if labels.max(initial=-1) < 0:
        return np.ones(len(points), bool)
    kept = labels >= 0
    w = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=np.float64)
    sizes = np.bincount(labels[kept], w[kept])
    keep = labels == int(np.argmax(sizes))
    return keep if np.count_nonzero(keep) >= 5 else np.ones(len(points), bool)


def overlap_ratio(a: np.ndarray, b, radius: float = VOXEL) -> float:
    """Share of `a`'s points within `radius` of some point of `b` (points or a cKDTree).

    ConceptGraphs' spatial similarity ("overlap"): nearest-neighbour distances of one cloud's
    points into the other's, counted under the voxel size.
    """
    from scipy.spatial import cKDTree

    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    tree = b if isinstance(b, cKDTree) else cKDTree(np.asarray(b, dtype=np.float64).reshape(-1, 3))
    if len(a) == 0 or tree.n == 0:
        return 0.0
    dist, _ = tree.query(a, k=1, distance_upper_bound=radius)
    return float(np.count_nonzero(np.isfinite(dist)) / len(a))


def cloud_spacing(tree) -> float:
    """Median distance from a point of a cloud (its cKDTree) to its nearest other point.

    A cloud sampled more coarsely than the voxel grid (a small or far view) needs a wider
    overlap radius: two samplings of one surface then lie up to about this far apart.
    """
    if tree.n < 2:
        return 0.0
    dist, _ = tree.query(tree.data, k=2)
    return float(np.median(dist[:, 1]))


def bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return points.min(0), points.max(0)


def bounds_touch(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], margin: float) -> bool:
    """Whether two (lower, upper) boxes come within `margin` of each other."""
    return bool(np.all(a[0] <= b[1] + margin) and np.all(b[0] <= a[1] + margin))


def aabb(points: np.ndarray) -> Box3D:
    """Axis-aligned world box of (N, 3) points (rounded to 0.1 mm so files stay short and stable)."""
    lo, hi = bounds(points)
    return Box3D.from_bounds(tuple(np.round(lo, 4).tolist()), tuple(np.round(hi, 4).tolist()))


def mask_cloud(
    mask: np.ndarray,
    depth: np.ndarray,
    rgb: np.ndarray | None,
    K: CameraIntrinsics,
    camera_to_world: np.ndarray,
    *,
    voxel: float = VOXEL,
    stride: int = 1,
    edges: np.ndarray | None = None,
    eps: float = DBSCAN_EPS,
    min_points: int = DBSCAN_MIN_POINTS,
    pixel_weighted: bool = False,
    denoise: bool = True,
) -> tuple[np.ndarray, np.ndarray, int]:
    """One detection's denoised cloud: back-project, voxel-downsample, keep the largest cluster.

    Returns (points (N, 3), colours (N, 3) float 0-255, pixels behind the kept points). Colours
    are zeros without `rgb`. `pixel_weighted` sizes clusters by pixels rather than voxels;
    without `denoise` every voxel is kept (no DBSCAN).
    """
    rows, cols = masked_pixels(mask, depth, stride, edges)
    if len(rows) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), 0
    world = pixels_to_world(rows, cols, depth, K, camera_to_world)
    colors = np.zeros_like(world) if rgb is None else np.asarray(rgb)[rows, cols].astype(np.float64)
    points, colors, counts = voxel_down(world, voxel, colors, weights=True)
    if not denoise:
        return points, colors, int(counts.sum())
    keep = largest_cluster(points, eps, min_points, counts if pixel_weighted else None)
    return points[keep], colors[keep], int(counts[keep].sum())


class CachedCloud:
    """For a node or track holding `points` (and `_tree`, `_radius` fields set to None when the
    points change): its KD-tree and its overlap radius, each built once."""

    points: np.ndarray
    _tree: object
    _radius: float | None

    def tree(self):
        from scipy.spatial import cKDTree

        if self._tree is None:
            self._tree = cKDTree(self.points)
        return self._tree

    def radius(self, voxel: float) -> float:
        """Overlap radius into this cloud: the voxel size, or its point spacing when coarser."""
        if self._radius is None:
            self._radius = max(voxel, cloud_spacing(self.tree()))
        return self._radius
