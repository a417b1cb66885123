"""The 2D occupancy grid the planner works in: from a map's point clouds or a generated scene.

Cells are `resolution` metres wide; cell (i, j) covers x in [x0 + i r, x0 + (i + 1) r) and
y in [y0 + j r, y0 + (j + 1) r) (world frame, metres, Z up). `blocked` holds obstacles and
unknown space (never observed floor, or outside every room): a robot never plans through
what it has not seen. `inflated` grows `blocked` by the robot's radius, so a robot centre in
a free cell of `inflated` keeps its whole body clear.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from s3dsg.errors import InputError
from s3dsg.floor import NOT_BLOCKING, disk, floor_ids, stands_on_floor
from s3dsg.geometry import Box3D
from s3dsg.graph import SocialSceneGraph
from s3dsg.scene import SceneRecord


class OccupancyConfig(BaseModel):
    """How the grid is built (metres)."""

    model_config = ConfigDict(extra="forbid")

    resolution: float = Field(default=0.05, ge=0.01, le=0.5, description="cell size")
    robot_radius: float = Field(default=0.25, ge=0.0, le=2.0, description="obstacles grow by this much")
    robot_height: float = Field(
        default=1.2, gt=0.1, le=3.0, description="points above floor + this are ignored"
    )
    floor_band: float = Field(
        default=0.08, gt=0.0, le=0.5, description="points within this of the floor height are floor"
    )
    floor_z: float | None = Field(
        default=None, description="floor height; None: the clouds' 1st percentile of z"
    )
    fill_gaps: float = Field(
        default=0.1, ge=0.0, le=1.0, description="close holes in the observed floor up to this wide"
    )
    margin: float = Field(default=0.2, ge=0.0, le=5.0, description="grid border around the map")
    wall_height: float = Field(
        default=1.8, gt=0.0, le=5.0, description="map points this far above the floor clip social zones"
    )


@dataclass
class OccupancyGrid:
    """Boolean grids indexed [i, j] = [x cell, y cell]; True is not allowed."""

    origin: tuple[float, float]
    resolution: float
    blocked: np.ndarray
    inflated: np.ndarray
    robot_radius: float
    source: str
    # What blocks a social zone's reach (walls, and from a map's clouds anything taller than
    # `wall_height`); None: nothing does.
    walls: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid (m)."""
        x0, y0 = self.origin
        return (x0, x0 + self.shape[0] * self.resolution, y0, y0 + self.shape[1] * self.resolution)

    def cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(i, j, inside) for (N, 2) points; i, j are clipped where not inside."""
        points = np.asarray(points, float).reshape(-1, 2)
        ij = np.floor((points - np.asarray(self.origin)) / self.resolution).astype(np.int64)
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < self.shape[0]) & (ij[:, 1] >= 0) & (ij[:, 1] < self.shape[1])
        return np.clip(ij[:, 0], 0, self.shape[0] - 1), np.clip(ij[:, 1], 0, self.shape[1] - 1), inside

    def free(self, points: np.ndarray) -> np.ndarray:
        """Whether a robot centred at each (N, 2) point is clear (outside the grid: not)."""
        i, j, inside = self.cells(points)
        return inside & ~self.inflated[i, j]

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates: xs (shape[0],), ys (shape[1],)."""
        x0, y0 = self.origin
        r = self.resolution
        return x0 + (np.arange(self.shape[0]) + 0.5) * r, y0 + (np.arange(self.shape[1]) + 0.5) * r

    def connected(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether free cells link a's cell to b's (8-connected): a cheap test before planning."""
        from scipy import ndimage

        # Labelled once per grid: a benchmark asks this for every pair.
        held = self.__dict__.get("_labels")
        if held is None or held[0] is not self.inflated:
            held = (self.inflated, ndimage.label(~self.inflated, structure=np.ones((3, 3), bool))[0])
            self.__dict__["_labels"] = held
        labels = held[1]
        i, j, _ = self.cells(np.asarray([a, b], float))
        return bool(labels[i[0], j[0]] != 0 and labels[i[0], j[0]] == labels[i[1], j[1]])

    def why_not_free(self, point: tuple[float, float]) -> str | None:
        """None if the robot fits at `point`, else why not, in words."""
        i, j, inside = self.cells(np.asarray([point]))
        if not inside[0]:
            x_min, x_max, y_min, y_max = self.extent
            return f"is outside the map (x {x_min:.2f}..{x_max:.2f}, y {y_min:.2f}..{y_max:.2f})"
        if self.blocked[i[0], j[0]]:
            return "is in an obstacle or unknown space"
        if self.inflated[i[0], j[0]]:
            return f"is closer than the robot radius ({self.robot_radius:g} m) to an obstacle"
        return None


def _grid(
    lo: np.ndarray, hi: np.ndarray, config: OccupancyConfig
) -> tuple[tuple[float, float], tuple[int, int]]:
    lo = lo - config.margin
    hi = hi + config.margin
    shape = np.maximum(np.ceil((hi - lo) / config.resolution).astype(int), 1)
    return (float(lo[0]), float(lo[1])), (int(shape[0]), int(shape[1]))


def inflate(blocked: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    from scipy import ndimage

    if radius <= 0:
        return blocked.copy()
    # Cells beyond the grid border count as blocked too.
    return ndimage.binary_dilation(blocked, structure=disk(radius / resolution), border_value=1)


def from_points(
    points: np.ndarray, config: OccupancyConfig | None = None, source: str = "points"
) -> OccupancyGrid:
    """A grid from (N, 3) world points: floor points mark free space, points up to the robot's
    height above the floor mark obstacles, and cells with no floor point are unknown (blocked).
    """
    from scipy import ndimage

    config = config or OccupancyConfig()
    points = np.asarray(points, float).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) == 0:
        raise InputError(f"{source}: no points to build an occupancy grid from")
    floor_z = config.floor_z if config.floor_z is not None else float(np.percentile(points[:, 2], 1))
    origin, shape = _grid(points[:, :2].min(0), points[:, :2].max(0), config)
    grid = OccupancyGrid(origin, config.resolution, np.zeros(shape, bool), np.zeros(shape, bool), 0.0, source)
    height = points[:, 2] - floor_z
    floor = np.abs(height) <= config.floor_band
    obstacle = (height > config.floor_band) & (height <= config.robot_height)
    known = np.zeros(shape, bool)
    i, j, _ = grid.cells(points[floor, :2])
    known[i, j] = True
    if config.fill_gaps > 0:
        known = ndimage.binary_closing(known, structure=disk(config.fill_gaps / 2 / config.resolution))
    occupied = np.zeros(shape, bool)
    i, j, _ = grid.cells(points[obstacle, :2])
    occupied[i, j] = True
    grid.blocked = ~known | occupied
    tall = np.zeros(shape, bool)
    i, j, _ = grid.cells(points[height > config.wall_height, :2])
    tall[i, j] = True
    grid.walls = tall
    grid.inflated = inflate(grid.blocked, config.robot_radius, config.resolution)
    grid.robot_radius = config.robot_radius
    return grid


def graph_points(graph: SocialSceneGraph, root: Path) -> np.ndarray:
    """Every node's point cloud (x, y, z), read from PLY paths relative to `root`."""
    from s3dsg.ply import read_ply

    clouds = []
    for node in graph.nodes():
        if not node.point_cloud:
            continue
        path = root / node.point_cloud
        if not path.is_file():
            raise InputError(f"{path}: point cloud of node {node.id} not found")
        cloud = read_ply(path)
        missing = [n for n in ("x", "y", "z") if n not in (cloud.dtype.names or ())]
        if missing:
            raise InputError(f"{path}: point cloud has no {', '.join(missing)} property")
        clouds.append(np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1).astype(float))
    if not clouds:
        raise InputError(
            f"graph {graph.scene_id}: no node has a point cloud to build occupancy from "
            "(give a generated dataset's scene with --dataset DIR)"
        )
    return np.concatenate(clouds)


def from_graph(
    graph: SocialSceneGraph, root: str | Path, config: OccupancyConfig | None = None
) -> OccupancyGrid:
    """A grid from the graph's node point clouds (paths relative to `root`)."""
    return from_points(graph_points(graph, Path(root)), config, source=f"point clouds of {graph.scene_id}")


def _fill_box(grid: OccupancyGrid, mask: np.ndarray, box: Box3D, grow: float = 0.0) -> None:
    """Set the cells whose centres lie in the box's floor footprint (grown by `grow`)."""
    corners = box.corners()[:, :2]
    lo, hi = corners.min(0) - grow, corners.max(0) + grow
    i0, j0, _ = grid.cells(lo[None])
    i1, j1, _ = grid.cells(hi[None])
    xs, ys = grid.centres()
    gx, gy = np.meshgrid(xs[i0[0] : i1[0] + 1], ys[j0[0] : j1[0] + 1], indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, box.center[2])], axis=1)
    grown = Box3D(
        center=box.center,
        extent=tuple(np.asarray(box.extent) + np.array([2 * grow, 2 * grow, 0.0])),
        rotation=box.rotation,
    )
    inside = grown.contains(pts).reshape(gx.shape)
    mask[i0[0] : i1[0] + 1, j0[0] : j1[0] + 1] |= inside


def _blocks(obj, robot_height: float, floors: frozenset[str] = frozenset()) -> bool:
    """Furniture and things standing on the floor (not structure, not resting on another
    object; `floors`: the floor entities' ids) that reach down below the robot's height."""
    return (
        stands_on_floor(obj, floors)
        and obj.category != "structure"
        and obj.semantic_class not in NOT_BLOCKING
        and float(obj.box.corners()[:, 2].min()) <= robot_height
    )


def from_scene(record: SceneRecord, config: OccupancyConfig | None = None) -> OccupancyGrid:
    """A grid from a generated scene: rooms' floors free, walls blocked but for open doors,
    furniture footprints up to the robot's height and people blocked, outside every room unknown.
    """
    config = config or OccupancyConfig()
    if not record.rooms:
        raise InputError(f"scene {record.scene_id}: has no rooms")
    lo = np.array([min(r.lower[0] for r in record.rooms), min(r.lower[1] for r in record.rooms)])
    hi = np.array([max(r.upper[0] for r in record.rooms), max(r.upper[1] for r in record.rooms)])
    origin, shape = _grid(lo, hi, config)
    grid = OccupancyGrid(origin, config.resolution, np.zeros(shape, bool), np.zeros(shape, bool), 0.0, "")
    floor = np.zeros(shape, bool)
    walls = np.zeros(shape, bool)
    things = np.zeros(shape, bool)
    for room in record.rooms:
        _fill_box(grid, floor, Box3D.from_bounds((*room.lower, -0.1), (*room.upper, 0.0)))
    floors = floor_ids(record)
    for obj in record.objects:
        if obj.semantic_class == "wall":
            _fill_box(grid, walls, obj.box)
        elif _blocks(obj, config.robot_height, floors):
            _fill_box(grid, things, obj.box)
    for door in (o for o in record.openings if o.kind == "door"):
        # The leaf stands open: its gap through the wall is floor. Thicker than any wall.
        along = (1.0, 0.0) if abs(door.normal[1]) > 0.5 else (0.0, 1.0)
        extent = (door.width, 0.4) if along[0] else (0.4, door.width)
        gap = Box3D(center=door.center, extent=(*extent, door.height))
        hole = np.zeros(shape, bool)
        _fill_box(grid, hole, gap)
        walls &= ~hole
        floor |= hole
    for person in record.humans:
        _fill_box(grid, things, person.box)
    grid.blocked = ~floor | walls | things
    grid.walls = walls
    grid.inflated = inflate(grid.blocked, config.robot_radius, config.resolution)
    grid.robot_radius = config.robot_radius
    grid.source = f"scene {record.scene_id}"
    return grid
