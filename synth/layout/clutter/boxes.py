"""Upright boxes turned about Z, and whether two overlap (separating axes in the plane, then
heights). A built asset fills exactly its size box, so boxes that do not overlap hold meshes
that do not either."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UprightBox:
    centre: np.ndarray  # (3,) world
    half: np.ndarray  # (3,) half width, depth, height
    yaw: float

    def axes(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, s], [-s, c]])

    def corners_xy(self) -> np.ndarray:
        a = self.axes()
        signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], float)
        return self.centre[:2] + (signs * self.half[:2]) @ a

    def grown(self, margin: float) -> UprightBox:
        return UprightBox(self.centre, self.half + margin, self.yaw)


def box_of_item(item) -> UprightBox:
    """The size box of a placed `synth.layout.placement.Item` (poses turn about Z only)."""
    size = item.size
    return UprightBox(item.to_world((0.0, 0.0, size[2] / 2)), size / 2, item.yaw)


def overlap(a: UprightBox, b: UprightBox) -> bool:
    """Whether two boxes share volume (touching faces do not count)."""
    if abs(a.centre[2] - b.centre[2]) >= a.half[2] + b.half[2] - 1e-9:
        return False
    ca, cb = a.corners_xy(), b.corners_xy()
    for axis in (*a.axes(), *b.axes()):
        pa, pb = ca @ axis, cb @ axis
        if pa.max() <= pb.min() + 1e-9 or pb.max() <= pa.min() + 1e-9:
            return False
    return True


def points_inside(box: UprightBox, points: np.ndarray) -> bool:
    """Whether any of `points` (N, 3) lies inside the box."""
    if not len(points):
        return False
    d = points - box.centre
    inside_z = np.abs(d[:, 2]) < box.half[2]
    local = d[:, :2] @ box.axes().T
    inside = inside_z & (np.abs(local[:, 0]) < box.half[0]) & (np.abs(local[:, 1]) < box.half[1])
    return bool(inside.any())
