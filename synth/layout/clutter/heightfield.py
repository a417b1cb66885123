"""What a support offers from above: its meshes cut by vertical lines on a 2 cm grid.

Every triangle a vertical line through a cell centre crosses is a hit (its height, and
whether it faces up). A closed solid over a cell gives a hit at its top and at its bottom, so
the hits tell both where something can stand (an up-facing hit) and what is in the way above
it (any hit), for any mesh, generated or from a file (no per-asset surface table).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

CELL = 0.02  # metres between the vertical lines
UP = 0.7  # a triangle whose normal's z is above this faces up (can hold something)
LEVEL_AREA = 0.03  # m^2 of up-facing hits at one height that make a surface to stand things on
REST_TOL = 0.01  # a thing rests when its bottom is within this of the surface below it
CLEAR_GAP = 0.004  # what may stand proud of a level under a thing (a seam, a grain) before it sinks


@dataclass(frozen=True)
class Heightfield:
    """Vertical-line hits of a set of meshes in one frame (a support's local frame)."""

    lo: np.ndarray  # (2,) xy of cell (0, 0)'s corner
    shape: tuple[int, int]
    cell: np.ndarray  # (H,) flat cell index of each hit
    z: np.ndarray  # (H,) height of each hit
    up: np.ndarray  # (H,) bool: the hit triangle faces up

    @functools.cached_property
    def _by_cell(self) -> tuple[np.ndarray, np.ndarray]:
        """The hits sorted by cell and where each cell's run starts (a cell's hits at once)."""
        order = np.argsort(self.cell, kind="stable")
        starts = np.searchsorted(self.cell[order], np.arange(self.shape[0] * self.shape[1] + 1))
        return order, starts

    def hits_in(self, cells: np.ndarray) -> np.ndarray:
        """Indices of the hits in `cells` (distinct flat cell indices)."""
        order, starts = self._by_cell
        first, count = starts[cells], starts[cells + 1] - starts[cells]
        offsets = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        return order[np.repeat(first, count) + offsets]

    @functools.cached_property
    def _centres(self) -> np.ndarray:
        i, j = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        return self.lo + (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * CELL

    def centres(self) -> np.ndarray:
        """(nx * ny, 2) xy of every cell centre, in flat-index order."""
        return self._centres

    def levels(self) -> list[float]:
        """Heights (rounded to 5 mm) with at least LEVEL_AREA of up-facing hits, low to high."""
        zs = np.round(self.z[self.up] / 0.005) * 0.005
        heights, counts = np.unique(zs, return_counts=True)
        return [float(h) for h, n in zip(heights, counts, strict=True) if n * CELL * CELL >= LEVEL_AREA]

    def column(self, cells: np.ndarray, z0: float, z1: float) -> np.ndarray:
        """Hits in `cells` with height in the open interval (z0, z1)."""
        z = self.z[self.hits_in(cells)]
        return z[(z > z0) & (z < z1)]

    def level_cells(self, level: float) -> np.ndarray:
        """Flat indices of the cells with an up-facing hit at `level` (within the tolerances)."""
        near = self.up & (self.z >= level - REST_TOL) & (self.z <= level + CLEAR_GAP)
        return np.unique(self.cell[near])

    def rest_height(self, cells: np.ndarray, level: float) -> float:
        """The highest up-facing hit near `level` under `cells`: where a thing's bottom rests."""
        hits = self.hits_in(cells)
        z = self.z[hits]
        near = self.up[hits] & (z >= level - REST_TOL) & (z <= level + CLEAR_GAP)
        return float(z[near].max()) if near.any() else level

    def enclosed(self, cells: np.ndarray, level: float) -> bool:
        """Whether a point just above `level` lies inside a closed solid over any of `cells`
        (an odd number of hits above it): a seam between two stacked boxes is no surface."""
        hits = self.hits_in(cells)
        above = hits[self.z[hits] > level + 1e-4]
        counts = np.bincount(self.cell[above], minlength=self.shape[0] * self.shape[1])[cells]
        return bool((counts % 2).any())

    def supported(self, cells: np.ndarray, level: float) -> np.ndarray:
        """Which of `cells` have an up-facing hit within REST_TOL below `level` (or at it)."""
        hits = self.hits_in(cells)
        z = self.z[hits]
        near = self.up[hits] & (z >= level - REST_TOL) & (z <= level + CLEAR_GAP)
        return np.isin(cells, self.cell[hits[near]])


def heightfield(
    vertices: list[np.ndarray], faces: list[np.ndarray], lower: np.ndarray, upper: np.ndarray
) -> Heightfield:
    """The hits of the triangles (each mesh's vertices and faces, one frame) over the xy box
    [lower, upper]; vertical triangles give none (a line grazes them)."""
    lo = np.asarray(lower, float)[:2] - CELL
    shape = tuple(int(v) for v in np.ceil((np.asarray(upper, float)[:2] + CELL - lo) / CELL))
    tri = (
        np.concatenate([v[f] for v, f in zip(vertices, faces, strict=True)])
        if vertices
        else np.zeros((0, 3, 3))
    )
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = normal[:, 2]  # twice the signed xy area
    length = np.linalg.norm(normal, axis=1)
    keep = np.abs(area2) > 1e-12
    tri, area2, up = tri[keep], area2[keep], (normal[keep, 2] / np.maximum(length[keep], 1e-15)) > UP
    i0 = np.clip(np.ceil((tri[:, :, 0].min(1) - lo[0]) / CELL - 0.5), 0, shape[0]).astype(int)
    i1 = np.clip(np.floor((tri[:, :, 0].max(1) - lo[0]) / CELL - 0.5), -1, shape[0] - 1).astype(int)
    j0 = np.clip(np.ceil((tri[:, :, 1].min(1) - lo[1]) / CELL - 0.5), 0, shape[1]).astype(int)
    j1 = np.clip(np.floor((tri[:, :, 1].max(1) - lo[1]) / CELL - 0.5), -1, shape[1] - 1).astype(int)
    ni, nj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = ni * nj
    owner = np.repeat(np.arange(len(tri)), count)
    offset = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    ci = i0[owner] + offset // np.maximum(nj[owner], 1)
    cj = j0[owner] + offset % np.maximum(nj[owner], 1)
    px = lo[0] + (ci + 0.5) * CELL
    py = lo[1] + (cj + 0.5) * CELL
    t = tri[owner]
    # Barycentric coordinates of the cell centre in the triangle's xy projection.
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    w0 = ((b[:, 0] - px) * (c[:, 1] - py) - (c[:, 0] - px) * (b[:, 1] - py)) / area2[owner]
    w1 = ((c[:, 0] - px) * (a[:, 1] - py) - (a[:, 0] - px) * (c[:, 1] - py)) / area2[owner]
    w2 = 1.0 - w0 - w1
    inside = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
    z = w0 * a[:, 2] + w1 * b[:, 2] + w2 * c[:, 2]
    flat = ci * shape[1] + cj
    return Heightfield(lo, shape, flat[inside], z[inside], up[owner][inside])


def cells_under(field: Heightfield, centre: np.ndarray, half: np.ndarray, yaw: float) -> np.ndarray:
    """Flat indices of the cells whose centres lie in a rectangle (centre, half sizes, yaw)."""
    lo = np.floor((np.asarray(centre) - np.linalg.norm(half) - field.lo) / CELL).astype(int)
    hi = np.ceil((np.asarray(centre) + np.linalg.norm(half) - field.lo) / CELL).astype(int)
    lo = np.clip(lo, 0, np.array(field.shape) - 1)
    hi = np.clip(hi, 0, np.array(field.shape) - 1)
    i, j = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    xy = field.lo + (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * CELL - centre
    c, s = np.cos(yaw), np.sin(yaw)
    u = xy[:, 0] * c + xy[:, 1] * s
    v = -xy[:, 0] * s + xy[:, 1] * c
    inside = (np.abs(u) <= half[0]) & (np.abs(v) <= half[1])
    return (i.ravel() * field.shape[1] + j.ravel())[inside]
