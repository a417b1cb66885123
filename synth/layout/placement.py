"""Placing assets in a room: poses, footprints, overlap and clearance checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from s3dsg.scene import Anchor, Room
from synth.layout import InvalidDraw

# Yaw that turns an asset's front (local +Y) toward each interior wall normal.
YAW_FACING = {"south": 0.0, "north": math.pi, "west": -math.pi / 2, "east": math.pi / 2}


def yaw_toward(direction) -> float:
    """Yaw that turns local +Y (an asset's front) toward a horizontal direction."""
    return math.atan2(-direction[0], direction[1])


def pose_matrix(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = (x, y, z)
    return np.round(m, 12) + 0.0


def footprint(x: float, y: float, size: np.ndarray, yaw: float) -> np.ndarray:
    """Axis-aligned footprint (xmin, ymin, xmax, ymax) of an asset turned by a multiple of 90 deg."""
    quarter = round(yaw / (math.pi / 2)) % 2
    w, d = (size[1], size[0]) if quarter else (size[0], size[1])
    return np.array([x - w / 2, y - d / 2, x + w / 2, y + d / 2])


def overlaps(a: np.ndarray, b: np.ndarray, gap: float = 0.0) -> bool:
    return not (a[2] + gap <= b[0] or b[2] + gap <= a[0] or a[3] + gap <= b[1] or b[3] + gap <= a[1])


@dataclass
class Item:
    """An asset instance placed in the home (geometry in the asset's local frame)."""

    entity_id: str
    kind: str  # the template's name for it: "sofa", "tv_wall", ...
    asset_id: str
    geometry: object  # synth.home.catalog.Built: the manifest entry and its geometry
    pose: np.ndarray
    room: str | None
    parent: str | None = None
    blocks: bool = True  # whether it blocks walking (rugs and small objects do not)

    @property
    def size(self) -> np.ndarray:
        return np.asarray(self.geometry.size, float)

    @property
    def yaw(self) -> float:
        return math.atan2(self.pose[1, 0], self.pose[0, 0])

    @property
    def footprint(self) -> np.ndarray:
        return footprint(self.pose[0, 3], self.pose[1, 3], self.size, self.yaw)

    def to_world(self, local: np.ndarray) -> np.ndarray:
        return self.pose[:3, :3] @ np.asarray(local, float) + self.pose[:3, 3]

    def world_anchors(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(kind, position, facing) of each of the asset's anchors, in world coordinates."""
        rotation = self.pose[:3, :3]
        return [
            (kind, self.to_world(position), rotation @ np.asarray(facing, float))
            for kind, position, facing in self.geometry.anchors
        ]

    def anchors(self) -> list[Anchor]:
        """The anchors as the scene record stores them (rounded to 0.1 mm)."""
        return [Anchor(kind=k, position=rounded(p), facing=rounded(f)) for k, p, f in self.world_anchors()]

    def support_top(self) -> float | None:
        h = self.geometry.support_height
        return None if h is None else float(self.pose[2, 3] + h)


@dataclass
class RoomBuilder:
    """The free space of one room while its furniture is placed."""

    room: Room
    wall_half: float
    keepouts: list[np.ndarray] = field(default_factory=list)
    items: list[Item] = field(default_factory=list)

    def interior(self) -> np.ndarray:
        (x0, y0), (x1, y1) = self.room.lower, self.room.upper
        h = self.wall_half
        return np.array([x0 + h, y0 + h, x1 - h, y1 - h])

    def fits(self, fp: np.ndarray, gap: float = 0.05) -> bool:
        inner = self.interior()
        if (
            fp[0] < inner[0] - 1e-6
            or fp[1] < inner[1] - 1e-6
            or fp[2] > inner[2] + 1e-6
            or fp[3] > inner[3] + 1e-6
        ):
            return False
        if any(overlaps(fp, k) for k in self.keepouts):
            return False
        return not any(overlaps(fp, it.footprint, gap) for it in self.items if it.blocks)

    def wall_spot(
        self, side: str, size: np.ndarray, s: float, gap: float = 0.02
    ) -> tuple[float, float, float]:
        """Centre (x, y) and yaw for an asset with its back against wall `side`, at `s` along it."""
        inner = self.interior()
        d = size[1] / 2 + gap
        if side == "south":
            return s, inner[1] + d, YAW_FACING[side]
        if side == "north":
            return s, inner[3] - d, YAW_FACING[side]
        if side == "west":
            return inner[0] + d, s, YAW_FACING[side]
        return inner[2] - d, s, YAW_FACING[side]

    def wall_range(self, side: str, size: np.ndarray) -> tuple[float, float]:
        """Where along wall `side` the centre of an asset of `size` can go."""
        inner = self.interior()
        half = size[0] / 2
        if side in ("south", "north"):
            return inner[0] + half, inner[2] - half
        return inner[1] + half, inner[3] - half


def sample_along(builder: RoomBuilder, side: str, size: np.ndarray, rng: np.random.Generator) -> float:
    lo, hi = builder.wall_range(side, size)
    if hi < lo:
        raise InvalidDraw(f"{builder.room.id}: a {size[0]:.2f} m wide asset does not fit along {side}")
    return float(rng.uniform(lo, hi))


def rounded(v) -> tuple[float, float, float]:
    """A 3-vector rounded to 0.1 mm, with -0.0 made 0.0: how records store positions and sizes."""
    return (round(float(v[0]), 4) + 0.0, round(float(v[1]), 4) + 0.0, round(float(v[2]), 4) + 0.0)
