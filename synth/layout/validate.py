"""Layout rules checked after each draw: no overlaps, walkways kept, every room reachable."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from s3dsg.scene import Opening, Room
from synth.layout import InvalidDraw
from synth.layout.placement import Item, overlaps

CELL = 0.05  # metres per occupancy cell
ROBOT_RADIUS = 0.28  # a walkway must let a robot this wide through (synth.camera_path.grid.CLEARANCE)


def check_no_overlaps(items: list[Item]) -> None:
    """No two walking-blocking items share floor (objects resting on others are exempt)."""
    blocking = [it for it in items if it.blocks and it.parent is None]
    for i, a in enumerate(blocking):
        for b in blocking[i + 1 :]:
            if overlaps(a.footprint, b.footprint, gap=-0.01) and not _pair_allowed(a, b):
                raise InvalidDraw(f"{a.entity_id} overlaps {b.entity_id}")


def _pair_allowed(a: Item, b: Item) -> bool:
    # Chairs tuck under their table.
    kinds = {a.kind, b.kind}
    return "chair" in kinds and bool({"dining_table", "desk"} & kinds)


def free_space(
    rooms: list[Room], openings: list[Opening], items: list[Item], wall_half: float, extra: tuple = ()
):
    """Boolean grid of cells where the robot's centre may be, and the grid's origin."""
    lo = np.array([min(r.lower[0] for r in rooms), min(r.lower[1] for r in rooms)])
    hi = np.array([max(r.upper[0] for r in rooms), max(r.upper[1] for r in rooms)])
    shape = np.ceil((hi - lo) / CELL).astype(int) + 1
    free = np.zeros(shape, dtype=bool)

    def cells(x0, y0, x1, y1):
        i0, j0 = np.floor((np.array([x0, y0]) - lo) / CELL).astype(int)
        i1, j1 = np.ceil((np.array([x1, y1]) - lo) / CELL).astype(int)
        return slice(max(i0, 0), max(i1, 0)), slice(max(j0, 0), max(j1, 0))

    for r in rooms:
        free[
            cells(
                r.lower[0] + wall_half, r.lower[1] + wall_half, r.upper[0] - wall_half, r.upper[1] - wall_half
            )
        ] = True
    for o in openings:
        if o.kind != "door":
            continue
        w = o.width / 2
        x, y = o.center[0], o.center[1]
        if abs(o.normal[1]) > 0.5:
            free[cells(x - w, y - wall_half - CELL, x + w, y + wall_half + CELL)] = True
        else:
            free[cells(x - wall_half - CELL, y - w, x + wall_half + CELL, y + w)] = True
    for it in items:
        if it.blocks and it.pose[2, 3] < 1.2:  # wall-hung things above head height do not block
            free[cells(*it.footprint)] = False
        elif it.kind == "door":
            for leaf in door_leaf_boxes(it.pose, it.size[0]):  # its leaf stands open in the room
                free[cells(*leaf)] = False
    for fp in extra:  # e.g. people's footprints
        free[cells(*fp)] = False
    radius = int(np.ceil(ROBOT_RADIUS / CELL))
    yy, xx = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    disk = xx**2 + yy**2 <= radius**2
    walkable = ~ndimage.binary_dilation(~free, structure=disk)
    return walkable, lo


def door_leaf_boxes(pose: np.ndarray, width: float) -> list[tuple[float, float, float, float]]:
    """World (x0, y0, x1, y1) bounds of a door's open leaf and levers, for a door of `width`
    posed at `pose` (synth.assets.procedural.structure.open_leaf_outlines)."""
    from synth.assets.procedural.structure import open_leaf_outlines

    pose = np.asarray(pose, float)
    boxes = []
    for outline in open_leaf_outlines(float(width)):
        world = outline @ pose[:2, :2].T + pose[:2, 3]
        boxes.append((*world.min(0), *world.max(0)))
    return boxes


def check_reachable(
    rooms: list[Room], openings: list[Opening], items: list[Item], wall_half: float, extra: tuple = ()
) -> None:
    """Every door and some free floor in every room lie in one walkable region."""
    walkable, lo = free_space(rooms, openings, items, wall_half, extra)
    labels, _ = ndimage.label(walkable)

    def label_at(x: float, y: float) -> int:
        i, j = np.floor((np.array([x, y]) - lo) / CELL).astype(int)
        return int(labels[i, j]) if 0 <= i < labels.shape[0] and 0 <= j < labels.shape[1] else 0

    wanted: set[int] = set()
    for o in openings:
        if o.kind == "door":
            found = label_at(o.center[0], o.center[1])
            if not found:
                raise InvalidDraw(f"{o.id} is blocked")
            wanted.add(found)
    if len(wanted) > 1:
        raise InvalidDraw("the home's walkable floor is split in parts")
    for r in rooms:
        i0, j0 = np.floor((np.array(r.lower) - lo) / CELL).astype(int)
        i1, j1 = np.ceil((np.array(r.upper) - lo) / CELL).astype(int)
        present = set(np.unique(labels[i0:i1, j0:j1])) - {0}
        if not present:
            raise InvalidDraw(f"{r.id} has no walkable floor")
        if wanted and not (present & wanted):
            raise InvalidDraw(f"{r.id} cannot be reached from its doors")
