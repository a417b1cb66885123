"""Point-cloud IoU between a run's nodes and the ground truth's entities.

Both clouds are voxelised at one stated size (default 5 cm); a cloud's occupancy is the set
of voxels holding at least one of its points, and IoU = |A & B| / |A | B| over those sets.
Voxel indices are packed into one int64 key (21 bits per axis), so a set is a sorted array
and every pair's intersection comes from one sort and `searchsorted` over all clouds at once,
not from a loop over pairs. A cloud whose bounding box spans few voxels (any one object) is
deduplicated by marking an occupancy grid, a linear scatter, rather than by `numpy.unique`;
that halves the evaluation of a scene (measured in docs/pipeline.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from s3dsg.errors import InputError
from s3dsg.ply import read_ply

DEFAULT_VOXEL = 0.05  # metres
IOU_THRESHOLD = 0.1  # the paper's (and ConceptGraphs') matching threshold
_BITS = 21
_OFFSET = 1 << (_BITS - 1)  # voxel index 0 sits mid-range: +-2^20 voxels (+-52 km at 5 cm)


def voxel_keys(xyz: np.ndarray, voxel: float = DEFAULT_VOXEL) -> np.ndarray:
    """The sorted, unique int64 keys of the voxels that points (N, 3) occupy."""
    xyz = np.asarray(xyz).reshape(-1, 3)
    return _keys(xyz[:, 0], xyz[:, 1], xyz[:, 2], voxel)


def _keys(x: np.ndarray, y: np.ndarray, z: np.ndarray, voxel: float) -> np.ndarray:
    if voxel <= 0:
        raise InputError(f"voxel size must be positive, got {voxel}")
    if len(x) == 0:
        return np.empty(0, dtype=np.int64)
    idx = [_floor_div(np.asarray(c), voxel) for c in (x, y, z)]
    lo = np.array([int(i.min()) for i in idx])
    hi = np.array([int(i.max()) for i in idx])
    span = hi - lo + 1
    cells = int(np.prod(span))
    grid_ok = cells <= max(8 * len(x), 1 << 20) and cells < (1 << 28)
    if grid_ok:
        # one cloud's box is small: mark an occupancy grid (a linear scatter, no sort)
        grid = np.zeros(cells, dtype=bool)
        s1, s2 = np.int32(span[1]), np.int32(span[2])  # cells < 2^28: int32 arithmetic cannot overflow
        grid[
            ((idx[0] - np.int32(lo[0])) * s1 + (idx[1] - np.int32(lo[1]))) * s2 + (idx[2] - np.int32(lo[2]))
        ] = True
        lin = np.flatnonzero(grid)
        yz, iz = np.divmod(lin, span[2])
        ix, iy = np.divmod(yz, span[1])
        ix, iy, iz = ix + lo[0], iy + lo[1], iz + lo[2]
    else:
        ix, iy, iz = (i.astype(np.int64) for i in idx)
    # packed in (x, y, z) order, so the grid's row-major order is already sorted
    keys = ((ix + _OFFSET) << (2 * _BITS)) | ((iy + _OFFSET) << _BITS) | (iz + _OFFSET)
    return keys if grid_ok else np.unique(keys)


def _floor_div(c: np.ndarray, voxel: float) -> np.ndarray:
    """floor(c / voxel) as int32, in float32 for float32 clouds (4x faster than float64 here;
    a point changes voxel only within micrometres of a face, alike for both clouds)."""
    dtype = np.float32 if c.dtype == np.float32 else np.float64
    f = np.floor(c / dtype(voxel))
    if not (f.min() >= -_OFFSET and f.max() < _OFFSET):  # also false for NaN
        raise InputError(f"points are not finite or lie beyond +-{_OFFSET * voxel:.0f} m of the origin")
    return f.astype(np.int32)


def cloud_keys(path: str | Path, voxel: float = DEFAULT_VOXEL) -> np.ndarray:
    """`voxel_keys` of a binary PLY cloud; InputError names a bad file."""
    vertices = read_ply(path)
    if not {"x", "y", "z"} <= set(vertices.dtype.names or ()):
        raise InputError(f"{path}: PLY vertices have no x, y, z")
    return _keys(vertices["x"], vertices["y"], vertices["z"], voxel)


def cloud_xyz(path: str | Path) -> np.ndarray:
    """The (N, 3) positions of a binary PLY cloud; InputError names a bad file."""
    vertices = read_ply(path)
    if not {"x", "y", "z"} <= set(vertices.dtype.names or ()):
        raise InputError(f"{path}: PLY vertices have no x, y, z")
    return np.stack([vertices["x"], vertices["y"], vertices["z"]], axis=1)


def iou_matrix(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> np.ndarray:
    """IoU of every pair of voxel sets (len(a), len(b)); sets are `voxel_keys` results."""
    na, nb = len(a), len(b)
    if na == 0 or nb == 0:
        return np.zeros((na, nb))
    size_a = np.array([len(s) for s in a], dtype=np.int64)
    size_b = np.array([len(s) for s in b], dtype=np.int64)
    keys_a = np.concatenate(a)
    owner_a = np.repeat(np.arange(na), size_a)
    keys_b = np.concatenate(b)
    owner_b = np.repeat(np.arange(nb), size_b)
    order = np.argsort(keys_b, kind="stable")
    keys_b, owner_b = keys_b[order], owner_b[order]
    lo = np.searchsorted(keys_b, keys_a, side="left")
    run = np.searchsorted(keys_b, keys_a, side="right") - lo  # b-sets sharing each a-voxel
    hit = run > 0
    run, lo, owner_a = run[hit], lo[hit], owner_a[hit]
    # expand each a-voxel into one row per b-set holding it (a voxel is in few sets at once)
    first = np.cumsum(run) - run
    pos = np.repeat(lo - first, run) + np.arange(int(run.sum()))
    pairs = np.repeat(owner_a, run) * nb + owner_b[pos]
    inter = np.bincount(pairs, minlength=na * nb).reshape(na, nb)
    union = size_a[:, None] + size_b[None, :] - inter
    return np.divide(inter, union, out=np.zeros((na, nb)), where=union > 0)


@dataclass
class NodeMatches:
    """IoU between every predicted node and every ground-truth entity, with the threshold."""

    pred_ids: list[str]
    gt_ids: list[str]
    iou: np.ndarray  # (len(pred_ids), len(gt_ids))
    threshold: float = IOU_THRESHOLD
    voxel: float = DEFAULT_VOXEL

    def __post_init__(self) -> None:
        self._p = {n: i for i, n in enumerate(self.pred_ids)}
        self._g = {n: j for j, n in enumerate(self.gt_ids)}

    def pair(self, pred_id: str, gt_id: str) -> float:
        """IoU of one pair; 0 when either side is unknown (no cloud)."""
        i, j = self._p.get(pred_id), self._g.get(gt_id)
        return 0.0 if i is None or j is None else float(self.iou[i, j])

    def matched(self, pred_id: str, gt_id: str) -> bool:
        return self.pair(pred_id, gt_id) >= self.threshold

    def gt_for(self, pred_id: str) -> list[tuple[str, float]]:
        """Ground-truth entities a predicted node matches (IoU >= threshold), best first."""
        i = self._p.get(pred_id)
        if i is None:
            return []
        row = self.iou[i]
        js = [j for j in np.argsort(-row, kind="stable") if row[j] >= self.threshold]
        return [(self.gt_ids[j], float(row[j])) for j in js]

    def pred_for(self, gt_id: str) -> list[tuple[str, float]]:
        """Predicted nodes matching a ground-truth entity, best first."""
        j = self._g.get(gt_id)
        if j is None:
            return []
        col = self.iou[:, j]
        idx = [i for i in np.argsort(-col, kind="stable") if col[i] >= self.threshold]
        return [(self.pred_ids[i], float(col[i])) for i in idx]


def match_nodes(
    pred: Mapping[str, np.ndarray],
    gt: Mapping[str, np.ndarray],
    threshold: float = IOU_THRESHOLD,
    voxel: float = DEFAULT_VOXEL,
) -> NodeMatches:
    """`NodeMatches` of voxel sets keyed by node id (run) and entity id (ground truth)."""
    pred_ids, gt_ids = list(pred), list(gt)
    iou = iou_matrix([pred[k] for k in pred_ids], [gt[k] for k in gt_ids])
    return NodeMatches(pred_ids, gt_ids, iou, threshold, voxel)
