"""What the floor-plane grids of the jobs share: which classes block a robot, and the disk kernel.

The camera planner (`synth`) and the navigation planner (`pipeline`) each rasterise the floor
into their own grid, from a composed scene or from a map's clouds; both grow obstacles by a
radius with the same disk structuring element and leave out the same classes.
"""

from __future__ import annotations

import math

import numpy as np

# Classes that never block a robot on the floor: flat on it, above it, or an open door leaf.
NOT_BLOCKING = frozenset({"rug", "floor", "ceiling", "wall", "door", "window"})


def floor_ids(record) -> frozenset[str]:
    """The ids of a scene record's floor entities."""
    return frozenset(o.id for o in record.objects if o.semantic_class == "floor")


def stands_on_floor(obj, floors: frozenset[str]) -> bool:
    """Whether an object stands on the floor rather than on another object: no parent, or a
    floor entity (`floor_ids`) as its parent (a bin, a pair of shoes)."""
    return obj.parent is None or obj.parent in floors


def disk(radius_cells: float) -> np.ndarray:
    """A boolean disk structuring element of `radius_cells` (cells, not metres), odd-sized."""
    r = math.ceil(radius_cells - 1e-9)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return xx**2 + yy**2 <= radius_cells**2 + 1e-9
