"""Where one small thing may go: on a support's level, on the floor against a wall, or hung on
a wall; each check says yes or no, and the caller draws again (validate, then resample)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from synth.layout.clutter.boxes import UprightBox, box_of_item, overlap, points_inside
from synth.layout.clutter.heightfield import Heightfield, cells_under, heightfield
from synth.layout.placement import Item, overlaps, pose_matrix

SUPPORTED_SHARE = 0.6  # of the cells under a thing that must hold it (and the one under its centre)
HEADROOM = 0.01  # metres kept free above a thing on a shelf or under a table top above it
PERSON_GAP = 0.02  # metres kept between a thing and a person's body


@dataclass
class Support:
    """A piece of furniture things stand on: its item, heightfield (local frame) and levels."""

    item: Item
    field: Heightfield
    levels: list[float]
    _cells: dict[float, np.ndarray] = field(default_factory=dict)

    @classmethod
    def of(cls, item: Item) -> Support:
        parts = item.geometry.parts
        size = item.size
        field_ = heightfield([p.vertices for p in parts], [p.faces for p in parts], -size / 2, size / 2)
        # Levels off the floor (a sofa's or bed's frame bottom is no surface); merged within
        # 1 cm (a rounded cushion top rounds to neighbouring 5 mm steps), the higher kept.
        levels: list[float] = []
        for z in field_.levels():
            if z < 0.05:
                continue
            if levels and z - levels[-1] < 0.01:
                levels[-1] = z
            else:
                levels.append(z)
        return cls(item, field_, levels)

    def cells(self, level: float) -> np.ndarray:
        """The cells a thing's centre may stand on at `level` (cached per level)."""
        if level not in self._cells:
            self._cells[level] = self.field.level_cells(level)
        return self._cells[level]


@dataclass
class Obstacles:
    """Everything a new thing must keep out of: placed items' boxes and people's vertices."""

    boxes: list[tuple[str, UprightBox]] = field(default_factory=list)  # (entity id, box)
    _index: np.ndarray = field(
        default_factory=lambda: np.zeros((0, 5))
    )  # boxes' centres, radii, half heights
    people: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)  # (lo, hi, points)

    def add_item(self, item: Item) -> None:
        self.boxes.append((item.entity_id, box_of_item(item)))

    def add_person(self, vertices: np.ndarray) -> None:
        self.people.append((vertices.min(0), vertices.max(0), vertices))

    def _near(self, box: UprightBox) -> list[int]:
        """Indices of the boxes whose bounding cylinders meet this box's (a cheap first cut)."""
        if len(self._index) != len(self.boxes):
            self._index = np.array(
                [[*b.centre, float(np.linalg.norm(b.half[:2])), b.half[2]] for _, b in self.boxes]
            ).reshape(-1, 5)
        a = self._index
        reach = np.hypot(a[:, 0] - box.centre[0], a[:, 1] - box.centre[1])
        meet = (reach < a[:, 3] + np.linalg.norm(box.half[:2])) & (
            np.abs(a[:, 2] - box.centre[2]) < a[:, 4] + box.half[2]
        )
        return np.nonzero(meet)[0].tolist()

    def free(self, box: UprightBox, ignore: frozenset[str] = frozenset()) -> bool:
        if any(self.boxes[i][0] not in ignore and overlap(box, self.boxes[i][1]) for i in self._near(box)):
            return False
        grown = box.grown(PERSON_GAP)
        reach = float(np.linalg.norm(grown.half[:2]))
        lo = grown.centre - np.array([reach, reach, grown.half[2]])
        hi = grown.centre + np.array([reach, reach, grown.half[2]])
        for plo, phi, points in self.people:
            if np.all(plo <= hi) and np.all(lo <= phi) and points_inside(grown, points):
                return False
        return True


def on_support(
    support: Support, built, level: float, xy, yaw: float, obstacles: Obstacles
) -> np.ndarray | None:
    """The world pose of `built` standing at local (xy, level) of `support`, turned by local
    `yaw`, or None when it would overhang, sink into, or touch something."""
    size = np.asarray(built.size, float)
    f = support.field
    cells = cells_under(f, np.asarray(xy, float), size[:2] / 2, yaw)
    if not len(cells):
        return None
    held = f.supported(cells, level)
    centre = cells_under(f, np.asarray(xy, float), np.full(2, 0.5 * 0.02), 0.0)
    if held.mean() < SUPPORTED_SHARE or (len(centre) and not f.supported(centre, level).all()):
        return None
    level = f.rest_height(cells, level)  # on the highest point under it: it never sinks in
    if len(f.column(cells, level + 1e-6, level + size[2] + HEADROOM)) or f.enclosed(cells, level):
        return None
    pose = support.item.pose @ pose_matrix(float(xy[0]), float(xy[1]), level, yaw)
    box = UprightBox(pose[:3, :3] @ np.array([0.0, 0.0, size[2] / 2]) + pose[:3, 3], size / 2, _yaw(pose))
    if not obstacles.free(box, ignore=frozenset({support.item.entity_id})):
        return None
    return pose


def standing_free(
    built, x: float, y: float, z: float, yaw: float, obstacles: Obstacles, keepouts=()
) -> np.ndarray | None:
    """The world pose of `built` at (x, y, z) turned by `yaw`, or None when it touches a placed
    thing, a person, or a keep-out rectangle (x0, y0, x1, y1)."""
    size = np.asarray(built.size, float)
    pose = pose_matrix(x, y, z, yaw)
    box = UprightBox(np.array([x, y, z + size[2] / 2]), size / 2, yaw)
    corners = box.corners_xy()
    lo, hi = corners.min(0), corners.max(0)
    if any(overlaps(np.array([*lo, *hi]), k) for k in keepouts):
        return None
    return pose if obstacles.free(box) else None


def _yaw(pose: np.ndarray) -> float:
    return float(np.arctan2(pose[1, 0], pose[0, 0]))
