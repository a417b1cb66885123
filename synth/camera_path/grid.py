"""The floor as the robot sees it: a 5 cm grid of walkable cells, walls and open door leaves for
line of sight, every solid footprint for the near-surface rays, and A* paths between cells."""

from __future__ import annotations

import functools
import heapq
import math

import numpy as np
from scipy import ndimage

from s3dsg.floor import NOT_BLOCKING, disk, floor_ids, stands_on_floor
from s3dsg.scene import SceneRecord
from synth.assets.procedural.structure import open_leaf_outlines
from synth.layout import InvalidDraw

CELL = 0.05
CLEARANCE = 0.28  # metres between the robot's centre and furniture or people (as synth.layout.validate)
WALL_CLEARANCE = 0.22  # and walls and door leaves: a 0.9 m door must still let it through


class Grid:
    """The walkable floor as a boolean grid, plus the walls (and open door leaves) for line of
    sight and the solid footprints of everything for the near-surface rays."""

    def __init__(self, walkable: np.ndarray, walls: np.ndarray, lo: np.ndarray) -> None:
        self.walkable, self.walls, self.lo = walkable, walls, lo
        self.solid = walls  # set by `of`: walls, leaves and every footprint
        self.clearance = np.zeros(walls.shape)  # metres from each cell to the nearest solid one
        self.reachable = walkable  # set by `of`: walkable and connected to the doors
        self.bare_walls = walls  # set by `of`: the walls without the open door leaves

    @classmethod
    def of(cls, record: SceneRecord) -> Grid:
        lo = np.array([min(r.lower[0] for r in record.rooms), min(r.lower[1] for r in record.rooms)]) - 0.2
        hi = np.array([max(r.upper[0] for r in record.rooms), max(r.upper[1] for r in record.rooms)]) + 0.2
        shape = tuple(np.ceil((hi - lo) / CELL).astype(int) + 1)
        floor = np.zeros(shape, bool)
        walls = np.zeros(shape, bool)
        blocked = np.zeros(shape, bool)
        solid = np.zeros(shape, bool)
        g = cls(floor, walls, lo)
        for room in record.rooms:
            floor[g.box_cells(*room.lower, *room.upper)] = True
        floors = floor_ids(record)
        for obj in record.objects:
            fp = _footprint(obj)
            if obj.semantic_class == "wall":
                walls[g.box_cells(*fp)] = True
            elif obj.category != "structure" and obj.semantic_class not in NOT_BLOCKING:
                solid[g.box_cells(*fp)] = True
                if stands_on_floor(obj, floors):  # furniture and floor things are in the way
                    blocked[g.box_cells(*fp)] = True
        for o in record.openings:
            if o.kind == "door":  # the doorway is floor, not wall
                w = o.width / 2 - 0.05
                x, y = o.center[0], o.center[1]
                box = (
                    (x - w, y - 0.2, x + w, y + 0.2)
                    if abs(o.normal[1]) > 0.5
                    else (x - 0.2, y - w, x + 0.2, y + w)
                )
                walls[g.box_cells(*box)] = False
        g.bare_walls = walls.copy()  # a thin leaf, fattened to cells, hides less than it blocks
        for door in (o for o in record.objects if o.semantic_class == "door"):
            for fp in door_leaf_footprints(door):  # the leaf stands open beside the doorway
                walls[g.box_cells(*fp)] = True
        for person in record.humans:
            blocked[g.box_cells(*_footprint(person))] = True
            solid[g.box_cells(*_footprint(person))] = True
        near_things = ndimage.binary_dilation(blocked, structure=disk(math.ceil(CLEARANCE / CELL)))
        near_walls = ndimage.binary_dilation(walls | ~floor, structure=disk(math.ceil(WALL_CLEARANCE / CELL)))
        g.walkable = floor & ~near_things & ~near_walls
        g.solid = solid | walls | ~floor
        g.clearance = ndimage.distance_transform_edt(~g.solid) * CELL
        g.reachable = g.connected_to_doors(record)
        return g

    def connected_to_doors(self, record: SceneRecord) -> np.ndarray:
        """The walkable cells connected to a doorway (a home without doors: its largest region),
        where viewpoints may lie: floor that furniture, people or a leaf shut off is left out."""
        labels, count = self.regions
        if count == 0:
            return self.walkable
        wanted = set()
        for o in record.openings:
            if o.kind != "door":
                continue
            window = self.box_cells(
                o.center[0] - 0.6, o.center[1] - 0.6, o.center[0] + 0.6, o.center[1] + 0.6
            )
            wanted |= set(np.unique(labels[window]).tolist()) - {0}
        if not wanted:
            wanted = {int(np.argmax(np.bincount(labels.reshape(-1))[1:])) + 1}
        return np.isin(labels, sorted(wanted))

    @functools.cached_property
    def regions(self) -> tuple[np.ndarray, int]:
        """The walkable floor's 8-connected regions: (labels, count), labelled once per grid."""
        return ndimage.label(self.walkable, structure=np.ones((3, 3), bool))

    def region_of(self, point) -> np.ndarray:
        """The walkable cells connected to `point` (8-connected), as a boolean grid."""
        labels, _ = self.regions
        return labels == labels[self.cell(point)]

    def box_cells(self, x0: float, y0: float, x1: float, y1: float) -> tuple[slice, slice]:
        i0, j0 = np.floor((np.array([x0, y0]) - self.lo) / CELL).astype(int)
        i1, j1 = np.ceil((np.array([x1, y1]) - self.lo) / CELL).astype(int)
        return slice(max(i0, 0), max(i1, 0)), slice(max(j0, 0), max(j1, 0))

    def cell(self, p) -> tuple[int, int]:
        i, j = np.floor((np.asarray(p[:2], float) - self.lo) / CELL).astype(int)
        return int(i), int(j)

    def point(self, c: tuple[int, int]) -> np.ndarray:
        return self.lo + (np.asarray(c, float) + 0.5) * CELL

    def lookup(self, grid: np.ndarray, points: np.ndarray, beyond=True) -> np.ndarray:
        """`grid` at (..., 2) points; `beyond` (solid, for a boolean grid) outside it."""
        ij = np.floor((points - self.lo) / CELL).astype(int)
        i, j = ij[..., 0], ij[..., 1]
        inside = (i >= 0) & (i < grid.shape[0]) & (j >= 0) & (j < grid.shape[1])
        out = np.full(i.shape, beyond, dtype=grid.dtype)
        out[inside] = grid[i[inside], j[inside]]
        return out

    def segment_cells(self, a, b) -> tuple[np.ndarray, np.ndarray]:
        """Cell indices (i, j) of every cell the segment a-b (2D) passes through: one point between
        each pair of successive grid-line crossings, so no cell it clips is missed."""
        a, b = np.asarray(a[:2], float), np.asarray(b[:2], float)
        crossings = [np.array([0.0, 1.0])]
        for axis in (0, 1):
            span = b[axis] - a[axis]
            if abs(span) < 1e-12:
                continue
            lines = self.lo[axis] + CELL * np.arange(
                math.ceil((min(a[axis], b[axis]) - self.lo[axis]) / CELL),
                math.floor((max(a[axis], b[axis]) - self.lo[axis]) / CELL) + 1,
            )
            crossings.append((lines - a[axis]) / span)
        t = np.unique(np.clip(np.concatenate(crossings), 0.0, 1.0))
        t = np.concatenate([[0.0], (t[:-1] + t[1:]) / 2, [1.0]])[:, None]
        cells = np.floor((a * (1 - t) + b * t - self.lo) / CELL).astype(int)
        return cells[:, 0], cells[:, 1]

    def clear_line(self, a, b) -> bool:
        """No wall cell on the segment a-b (2D)."""
        i, j = self.segment_cells(a, b)
        inside = (i >= 0) & (i < self.walls.shape[0]) & (j >= 0) & (j < self.walls.shape[1])
        return not self.walls[i[inside], j[inside]].any()

    def clear_lines(
        self, a, targets: np.ndarray, stop_short: float = 0.15, walls: np.ndarray | None = None
    ) -> np.ndarray:
        """For (N, 2) targets, whether the segment from `a` to each passes no wall (of `walls`,
        by default `self.walls` with the open leaves), its last `stop_short` metres left out (a
        window or a wall TV sits in or on its wall)."""
        walls = self.walls if walls is None else walls
        a = np.asarray(a[:2], float)
        d = np.asarray(targets, float)[:, :2] - a
        length = np.linalg.norm(d, axis=1)
        if len(d) == 0:
            return np.zeros(0, bool)
        n = int(length.max() / (CELL / 2)) + 2
        t = np.linspace(0.0, 1.0, n)[:, None] * np.clip(1.0 - stop_short / np.maximum(length, 1e-9), 0.0, 1.0)
        points = a + t[..., None] * d[None]  # (n, N, 2)
        ij = np.floor((points - self.lo) / CELL).astype(int)
        i, j = ij[..., 0], ij[..., 1]
        inside = (i >= 0) & (i < walls.shape[0]) & (j >= 0) & (j < walls.shape[1])
        hit = np.zeros(i.shape, bool)
        hit[inside] = walls[i[inside], j[inside]]
        return ~hit.any(axis=0)

    def walkable_line(self, a, b) -> bool:
        """Every cell on the segment a-b is walkable."""
        i, j = self.segment_cells(a, b)
        return bool(self.walkable[i, j].all())

    def path(self, start, goal) -> list[np.ndarray]:
        """Shortest walkable path (8-connected A*), as points."""
        s, t = self.cell(start), self.cell(goal)
        if not (self.walkable[s] and self.walkable[t]):
            raise InvalidDraw("path end off the walkable floor")
        steps = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
        best = {s: 0.0}
        came: dict[tuple[int, int], tuple[int, int]] = {}
        frontier = [(0.0, s)]
        while frontier:
            _, c = heapq.heappop(frontier)
            if c == t:
                break
            for di, dj, cost in steps:
                n = (c[0] + di, c[1] + dj)
                if not (0 <= n[0] < self.walkable.shape[0] and 0 <= n[1] < self.walkable.shape[1]):
                    continue
                if not self.walkable[n]:
                    continue
                g = best[c] + cost
                if g < best.get(n, math.inf):
                    best[n], came[n] = g, c
                    heapq.heappush(frontier, (g + math.hypot(n[0] - t[0], n[1] - t[1]), n))
        if t not in best:
            raise InvalidDraw("no walkable path between viewpoints")
        cells = [t]
        while cells[-1] != s:
            cells.append(came[cells[-1]])
        return [self.point(c) for c in reversed(cells)]


def door_leaf_footprints(door) -> list[tuple[float, float, float, float]]:
    """World (x0, y0, x1, y1) bounds of a door's open leaf (`open_leaf_outlines` in its pose)."""
    pose = np.asarray(door.pose, float)
    out = []
    for outline in open_leaf_outlines(float(door.size[0])):
        world = outline @ pose[:2, :2].T + pose[:2, 3]
        out.append((*world.min(0), *world.max(0)))
    return out


def _footprint(entity) -> tuple[float, float, float, float]:
    corners = entity.box.corners()
    return (*corners[:, :2].min(0), *corners[:, :2].max(0))
