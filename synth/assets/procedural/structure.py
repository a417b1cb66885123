"""Openings set into a wall: window and door. Their depth spans the wall; +Y is the room side."""

from __future__ import annotations

import itertools

import numpy as np

from synth.assets.procedural.base import AssetGeometry, GenParams, anchor, register
from synth.assets.procedural.shapes import Parts, box, cylinder, rod, rotation_about, transformed
from synth.assets.textures import CHROME, GLASS, plain, wood

VIEW_DISTANCE = 0.6  # m in front of a window where someone stands to look out
STAND_DISTANCE = 0.5  # m either side of a door
DOOR_OPEN_DEG = 90.0  # doors stand open, the leaf square to the wall, so the robot and the view pass


@register("window", frame_width=(0.045, 0.07), mullions=-1.0)
def window(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A frame with mullions around a light blue glass pane, and a sill on the room side."""
    w, d, h = size
    pal = p.palette
    frame = plain("frame", pal.frame)
    fw = p.num("frame_width")
    sill = min(0.04, 0.35 * d)
    y0, y1 = -d / 2, d / 2 - sill
    parts = Parts()
    parts.add(frame, box((-w / 2, y0, 0.0), (-w / 2 + fw, y1, h)), box((w / 2 - fw, y0, 0.0), (w / 2, y1, h)))
    parts.add(
        frame,
        box((-w / 2 + fw, y0, h - fw), (w / 2 - fw, y1, h)),
        box((-w / 2 + fw, y0, 0.0), (w / 2 - fw, y1, fw)),
    )
    parts.add(frame, box((-w / 2, y1, 0.0), (w / 2, d / 2, 0.025)))
    count = p.count("mullions") if p.num("mullions") >= 0 else int(w // 0.7)
    ym = (y0 + y1) / 2
    for x in np.linspace(-w / 2, w / 2, count + 2)[1:-1]:
        parts.add(frame, box((x - fw / 3, ym - 0.025, fw), (x + fw / 3, ym + 0.025, h - fw)))
    if h > 1.3:
        zt = h - 0.3 * h
        parts.add(frame, box((-w / 2 + fw, ym - 0.025, zt - fw / 3), (w / 2 - fw, ym + 0.025, zt + fw / 3)))
    parts.add(plain("glass", GLASS), box((-w / 2 + fw, ym - 0.004, fw), (w / 2 - fw, ym + 0.004, h - fw)))
    view = anchor("view", (0.0, d / 2 + VIEW_DISTANCE, h / 2), (0, -1, 0))
    return parts.geometry(size, [view])


@register("door", frame_width=(0.05, 0.08), leaf_thickness=(0.035, 0.045), panels=2.0)
def door(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """An open door: jambs and head, and a leaf with raised panels and a lever handle on each side,
    swung `DOOR_OPEN_DEG` on its hinge at the -X jamb into the +Y side (see `open_leaf_outlines`)."""
    w, d, h = size
    pal = p.palette
    frame = plain("door_frame", pal.frame)
    leaf_surface = wood("leaf", pal.door, pal) if pal.door_is_wood else plain("leaf", pal.door)
    fw, lt = p.num("frame_width"), p.num("leaf_thickness")
    parts = Parts()
    parts.add(
        frame,
        box((-w / 2, -d / 2, 0.0), (-w / 2 + fw, d / 2, h)),
        box((w / 2 - fw, -d / 2, 0.0), (w / 2, d / 2, h)),
    )
    parts.add(frame, box((-w / 2 + fw, -d / 2, h - fw), (w / 2 - fw, d / 2, h)))
    # The leaf is built shut in the frame, then swung about its hinge as one piece.
    lx0, lx1, lz0, lz1 = -w / 2 + fw + 0.003, w / 2 - fw - 0.003, 0.008, h - fw - 0.003
    swing = rotation_about((0.0, 0.0, 1.0), np.radians(DOOR_OPEN_DEG), (lx0, lt / 2, 0.0))
    leaf = [box((lx0, -lt / 2, lz0), (lx1, lt / 2, lz1))]
    rows = max(1, p.count("panels"))
    zs = np.linspace(lz0 + 0.12, lz1 - 0.12, rows + 1)
    for sy in (-1, 1):
        y0, y1 = sorted((sy * lt / 2, sy * (lt / 2 + 0.006)))
        for z0, z1 in itertools.pairwise(zs):
            leaf.append(box((lx0 + 0.1, y0, z0 + 0.05), (lx1 - 0.1, y1, z1 - 0.05)))
    parts.add(leaf_surface, *(transformed(m, swing) for m in leaf))
    handle = plain("handle", CHROME)
    hx, hz = lx1 - 0.07, 1.0
    reach = min(0.06, d / 2 - lt / 2 - 0.012)  # the lever is 10 mm thick beyond it
    for sy in (-1, 1):
        levers = [
            rod((hx, sy * lt / 2, hz), (hx, sy * (lt / 2 + reach), hz), 0.009, 10),
            transformed(cylinder((0, 0), -0.004, 0.004, 0.028, 16), _face(sy, hx, lt, hz)),
            box(
                (hx - 0.12, sy * (lt / 2 + reach) - 0.01, hz - 0.009),
                (hx, sy * (lt / 2 + reach) + 0.01, hz + 0.009),
            ),
        ]
        parts.add(handle, *(transformed(m, swing) for m in levers))
    grip = swing @ np.array([hx, lt / 2 + reach, hz, 1.0])
    anchors = [
        anchor("stand", (0.0, STAND_DISTANCE + d / 2, 0.0), (0, -1, 0)),
        anchor("stand", (0.0, -STAND_DISTANCE - d / 2, 0.0), (0, 1, 0)),
        anchor("use", tuple(float(v) for v in grip[:3]), (1, 0, 0)),
    ]
    geometry = parts.geometry(size, anchors)
    geometry.outside = frozenset({"leaf", "handle"})  # the frame fills the size box; the leaf swings out
    return geometry


def open_leaf_outlines(width: float) -> list[np.ndarray]:
    """(4, 2) corners, in the door's frame, of rectangles holding its open leaf: the leaf with
    its panels, and the levers near its free end.

    For a door `width` wide with middling frame and leaf (jamb and leaf sizes vary by a few
    centimetres, which a planner's clearance covers): the robot's planner blocks them, so the
    walked path keeps clear of the leaf the renders and the USD stage show."""
    fw, lt = 0.065, 0.04
    lx0, lx1 = -width / 2 + fw + 0.003, width / 2 - fw - 0.003
    hx = lx1 - 0.07
    a = np.radians(DOOR_OPEN_DEG)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    hinge = np.array([lx0, lt / 2])
    shut = [
        (lx0, lx1, lt / 2 + 0.008),  # the leaf and its raised panels
        (hx - 0.13, hx + 0.03, lt / 2 + 0.075),  # the levers: 6 cm out, 1 cm thick, with their roses
    ]
    return [
        (np.array([[x0, -half], [x1, -half], [x1, half], [x0, half]]) - hinge) @ rot.T + hinge
        for x0, x1, half in shut
    ]


def _face(sy: int, x: float, lt: float, z: float) -> np.ndarray:
    """Turn an upright disc to lie on the leaf's face (a handle's rose)."""
    m = np.eye(4)
    m[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    m[:3, 3] = [x, sy * (lt / 2 + 0.004), z]
    return m
