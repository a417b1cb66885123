"""Stages 3 to 5: room contents placed by room-type templates in functional groups.

Every template either places its whole group or raises `InvalidDraw`; the composer then
redraws the room. Assets turn only by multiples of 90 degrees, so footprints are
axis-aligned rectangles and the overlap test is exact.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from s3dsg.scene import Opening, Room
from synth.layout import InvalidDraw
from synth.layout.placement import (
    YAW_FACING,
    Item,
    RoomBuilder,
    footprint,
    overlaps,
    pose_matrix,
    sample_along,
    yaw_toward,
)

OPPOSITE = {"south": "north", "north": "south", "west": "east", "east": "west"}
TALL = 1.0  # assets taller than a window sill (0.9 m) plus a margin stay clear of windows


@dataclass
class HomeBuilder:
    """Places assets and hands out stable ids; the catalog builds asset geometry."""

    catalog: object  # synth.home.catalog.Catalog
    items: list[Item] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)

    def new_id(self, kind: str) -> str:
        n = self.counts.get(kind, 0)
        self.counts[kind] = n + 1
        return f"{kind}_{n}"

    def make(self, kind: str, rng: np.random.Generator, size=None):
        return self.catalog.build(kind, rng, size)

    def add(self, kind, geometry, x, y, z, yaw, room, parent=None, blocks=True) -> Item:
        pose = pose_matrix(x, y, z, yaw)
        item = Item(self.new_id(kind), kind, geometry.entry.id, geometry, pose, room, parent, blocks)
        self.items.append(item)
        return item


def keepouts_for(
    room: Room, openings: list[Opening], half: float
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Clear zones: 1 m in front of each door of the room; 0.6 m in front of each window."""
    doors, windows = [], []
    for o in openings:
        if room.id not in o.rooms:
            continue
        depth = 1.0 if o.kind == "door" else 0.6
        w = o.width / 2 + (0.15 if o.kind == "door" else 0.0)
        x, y = o.center[0], o.center[1]
        zone = (
            np.array([x - w, y - depth - half, x + w, y + depth + half])
            if abs(o.normal[1]) > 0.5
            else np.array([x - depth - half, y - w, x + depth + half, y + w])
        )
        (doors if o.kind == "door" else windows).append(zone)
    return doors, windows


class RoomContext:
    """One room being furnished: the builder's free space plus the home's id counter."""

    def __init__(self, home: HomeBuilder, room: Room, openings: list[Opening], half: float) -> None:
        self.home, self.room = home, room
        doors, self.window_zones = keepouts_for(room, openings, half)
        self.space = RoomBuilder(room, half, keepouts=doors)

    def fits(self, fp: np.ndarray, height: float, gap: float = 0.05) -> bool:
        if height > TALL and any(overlaps(fp, z) for z in self.window_zones):
            return False
        return self.space.fits(fp, gap)

    def place(
        self,
        kind: str,
        geometry,
        x: float,
        y: float,
        yaw: float,
        z: float = 0.0,
        parent=None,
        blocks: bool = True,
        check: bool = True,
        gap: float = 0.05,
    ) -> Item:
        fp = footprint(x, y, np.asarray(geometry.size), yaw)
        if check and blocks and not self.fits(fp, float(geometry.size[2]), gap):
            raise InvalidDraw(f"{self.room.id}: no room for {kind}")
        item = self.home.add(kind, geometry, x, y, z, yaw, self.room.id, parent, blocks)
        if blocks:
            self.space.items.append(item)
        return item

    def against_wall(
        self, kind: str, side: str, rng, s: float | None = None, size=None, tries: int = 12
    ) -> Item:
        """Place `kind` with its back to wall `side`, at `s` or a free random spot along it."""
        geometry = self.home.make(kind, rng, size)
        gsize = np.asarray(geometry.size)
        for _ in range(tries if s is None else 1):
            along = s if s is not None else sample_along(self.space, side, gsize, rng)
            x, y, yaw = self.space.wall_spot(side, gsize, along)
            if self.fits(footprint(x, y, gsize, yaw), float(gsize[2])):
                return self.place(kind, geometry, x, y, yaw)
        raise InvalidDraw(f"{self.room.id}: no free wall spot for {kind} on {side}")

    def on_top(
        self, kind: str, parent: Item, rng, offset=(0.0, 0.0), yaw: float | None = None, size=None
    ) -> Item:
        """Place a small object on `parent`'s support surface, `offset` in the parent's frame."""
        top = parent.support_top()
        if top is None:
            raise InvalidDraw(f"{parent.entity_id} has no support surface")
        geometry = self.home.make(kind, rng, size)
        x, y, _ = parent.to_world((offset[0], offset[1], 0.0))
        return self.place(
            kind,
            geometry,
            x,
            y,
            parent.yaw if yaw is None else yaw,
            z=top,
            parent=parent.entity_id,
            blocks=False,
        )

    def sides(self) -> list[str]:
        return ["south", "north", "west", "east"]

    def side_length(self, side: str) -> float:
        inner = self.space.interior()
        return float(inner[2] - inner[0] if side in ("south", "north") else inner[3] - inner[1])


# -- templates ----------------------------------------------------------------------------------------


def furnish_living_room(ctx: RoomContext, rng: np.random.Generator) -> None:
    """TV on a stand facing a sofa with a coffee table and rug; armchair, lamp, bookshelf, plant."""
    sides = [s for s in ctx.sides() if ctx.side_length(s) >= 3.0]
    tv_side = str(rng.choice(sides))
    sofa_side = OPPOSITE[tv_side]
    stand = ctx.against_wall("tv_stand", tv_side, rng)
    ctx.on_top("tv", stand, rng)
    axis = 0 if tv_side in ("south", "north") else 1
    s = stand.pose[axis, 3]
    sofa_geom = ctx.home.make("sofa", rng)
    x, y, yaw = ctx.space.wall_spot(sofa_side, np.asarray(sofa_geom.size), s)
    # Float the sofa 2.6-3.4 m from the screen when the room is deep enough.
    toward = np.array([-math.sin(yaw), math.cos(yaw)])
    gap = float(np.linalg.norm(np.array([x, y]) - stand.pose[:2, 3]))
    want = rng.uniform(2.6, 3.4)
    if gap > want:
        x, y = np.array([x, y]) + toward * (gap - want)
    sofa = ctx.place("sofa", sofa_geom, float(x), float(y), yaw)
    table_geom = ctx.home.make("coffee_table", rng)
    front = sofa.size[1] / 2 + 0.4 + table_geom.size[1] / 2
    tx, ty = sofa.pose[:2, 3] + toward * front
    table = ctx.place("coffee_table", table_geom, float(tx), float(ty), yaw)
    rug = ctx.home.make("rug", rng)
    ctx.place("rug", rug, float(tx), float(ty), yaw, blocks=False)
    if rng.uniform() < 0.7:
        ctx.on_top("book", table, rng, offset=(rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1)))
    _armchair_beside(ctx, table, toward, rng)
    _optional(ctx, lambda: _lamp_beside(ctx, sofa, rng))
    _optional(ctx, lambda: ctx.against_wall("bookshelf", str(rng.choice([tv_side, *_cross(tv_side)])), rng))
    _optional(ctx, lambda: _corner(ctx, "plant", rng))


def _armchair_beside(ctx: RoomContext, table: Item, toward: np.ndarray, rng) -> None:
    """An armchair at one end of the coffee table, turned to face it."""
    side = np.array([toward[1], -toward[0]])
    for sign in rng.permutation([-1.0, 1.0]):
        geometry = ctx.home.make("armchair", rng)
        dist = table.size[0] / 2 + 0.35 + geometry.size[1] / 2
        x, y = table.pose[:2, 3] + side * sign * dist
        yaw = yaw_toward(-side * sign)
        if ctx.fits(footprint(x, y, np.asarray(geometry.size), yaw), float(geometry.size[2])):
            ctx.place("armchair", geometry, float(x), float(y), yaw)
            return
    raise InvalidDraw(f"{ctx.room.id}: no room for an armchair")


def _lamp_beside(ctx: RoomContext, seat: Item, rng) -> Item:
    geometry = ctx.home.make("lamp", rng)
    for sign in rng.permutation([-1.0, 1.0]):
        x, y, _ = seat.to_world(
            (sign * (seat.size[0] / 2 + 0.1 + geometry.size[0] / 2), -seat.size[1] / 4, 0)
        )
        if ctx.fits(footprint(x, y, np.asarray(geometry.size), seat.yaw), float(geometry.size[2]), gap=0.02):
            return ctx.place("lamp", geometry, float(x), float(y), seat.yaw)
    raise InvalidDraw("no room for a lamp")


def _corner(ctx: RoomContext, kind: str, rng) -> Item:
    geometry = ctx.home.make(kind, rng)
    inner = ctx.space.interior()
    half = np.asarray(geometry.size[:2]) / 2 + 0.05
    corners = [
        (inner[0] + half[0], inner[1] + half[1]),
        (inner[2] - half[0], inner[1] + half[1]),
        (inner[0] + half[0], inner[3] - half[1]),
        (inner[2] - half[0], inner[3] - half[1]),
    ]
    for i in rng.permutation(4):
        x, y = corners[i]
        if ctx.fits(footprint(x, y, np.asarray(geometry.size), 0.0), float(geometry.size[2])):
            return ctx.place(kind, geometry, x, y, 0.0)
    raise InvalidDraw(f"no free corner for {kind}")


def _cross(side: str) -> list[str]:
    return ["west", "east"] if side in ("south", "north") else ["south", "north"]


def _optional(ctx: RoomContext, place: Callable[[], object]) -> None:
    """Place an optional piece; skip it (and keep the room) when it does not fit."""
    with contextlib.suppress(InvalidDraw):
        place()


def furnish_kitchen(ctx: RoomContext, rng: np.random.Generator) -> None:
    """Fridge, counters, stove with a pan and sink along one wall; a dining table with chairs."""
    run = ["fridge", "kitchen_counter", "stove", "kitchen_counter", "sink"]
    geoms = [ctx.home.make(k, rng) for k in run]
    total = sum(g.size[0] for g in geoms)
    for attempt in range(24):
        run_side = str(ctx.sides()[int(rng.integers(4))])
        if attempt % 2:
            run, geoms = run[::-1], geoms[::-1]
        lo, hi = ctx.space.wall_range(run_side, np.array([total, 0.6, 0.9]))
        if hi < lo:
            continue
        start = rng.uniform(lo, hi) - total / 2
        spots, s = [], start
        for geometry in geoms:
            spots.append(ctx.space.wall_spot(run_side, np.asarray(geometry.size), s + geometry.size[0] / 2))
            s += geometry.size[0]
        if all(
            ctx.fits(footprint(x, y, np.asarray(g.size), yaw), float(g.size[2]), gap=-0.001)
            for g, (x, y, yaw) in zip(geoms, spots, strict=True)
        ):
            break
    else:
        raise InvalidDraw(f"{ctx.room.id}: no free wall stretch for the kitchen run")
    counter_front = None
    for kind, geometry, (x, y, yaw) in zip(run, geoms, spots, strict=True):
        item = ctx.place(kind, geometry, x, y, yaw, gap=-0.001)  # the run's pieces touch
        if kind == "stove":
            ctx.on_top("pan", item, rng, offset=(rng.uniform(-0.12, 0.12), 0.0))
        if kind == "kitchen_counter" and rng.uniform() < 0.5:
            ctx.on_top("cup", item, rng, offset=(rng.uniform(-0.2, 0.2), 0.05))
        counter_front = max(counter_front or 0.0, float(geometry.size[1]))
    _dining_group(ctx, run_side, counter_front or 0.6, rng)


def _dining_group(ctx: RoomContext, run_side: str, counter_depth: float, rng) -> None:
    """A dining table in the open floor, chairs on its long sides facing it."""
    inner = ctx.space.interior()
    table = ctx.home.make("dining_table", rng)
    tsize = np.asarray(table.size)
    normal = {"south": (0, 1), "north": (0, -1), "west": (1, 0), "east": (-1, 0)}[run_side]
    reach = float(tsize[:2].max()) / 2 + 0.5  # table half plus a pulled-out chair
    for _ in range(30):
        cx = rng.uniform(inner[0] + reach, inner[2] - reach)
        cy = rng.uniform(inner[1] + reach, inner[3] - reach)
        dist_to_run = (
            (cy - inner[1])
            if normal == (0, 1)
            else (inner[3] - cy)
            if normal == (0, -1)
            else (cx - inner[0])
            if normal == (1, 0)
            else (inner[2] - cx)
        )
        # A 0.9 m walkway between the counter fronts and the chairs behind the table.
        if dist_to_run < counter_depth + 0.9 + reach:
            continue
        yaw = YAW_FACING[run_side] if rng.uniform() < 0.5 else YAW_FACING[run_side] + math.pi / 2
        grown = footprint(cx, cy, tsize + np.array([0.8, 0.8, 0.0]), yaw)
        if ctx.fits(grown, float(tsize[2])):
            item = ctx.place("dining_table", table, float(cx), float(cy), yaw)
            _chairs_around(ctx, item, rng)
            if rng.uniform() < 0.8:
                ctx.on_top("plate", item, rng, offset=(rng.uniform(-0.3, 0.3), 0.15))
            return
    raise InvalidDraw(f"{ctx.room.id}: no room for the dining table")


def _chairs_around(ctx: RoomContext, table: Item, rng) -> None:
    count = int(rng.integers(2, 5))
    spots = [(-0.25, 1), (0.25, -1), (0.25, 1), (-0.25, -1)][:count]
    for along, sign in spots:
        geometry = ctx.home.make("chair", rng)
        dist = table.size[1] / 2 + geometry.size[1] / 2 - 0.05
        x, y, _ = table.to_world((along * table.size[0], sign * dist, 0.0))
        yaw = table.yaw + (math.pi if sign > 0 else 0.0)
        ctx.place("chair", geometry, float(x), float(y), yaw, check=False)


def furnish_bedroom(ctx: RoomContext, rng: np.random.Generator) -> None:
    """A bed against a wall with nightstands and a lamp; a wall TV facing it, sometimes."""
    sides = [s for s in ctx.sides() if ctx.side_length(s) >= 2.8]
    bed_side = str(rng.choice(sides))
    bed_geom = ctx.home.make("bed", rng)
    stand_geom = ctx.home.make("nightstand", rng)
    need = np.asarray(bed_geom.size) + np.array([2 * stand_geom.size[0] + 0.1, 0, 0])
    s = sample_along(ctx.space, bed_side, need, rng)
    x, y, yaw = ctx.space.wall_spot(bed_side, np.asarray(bed_geom.size), s)
    bed = ctx.place("bed", bed_geom, x, y, yaw)
    for i, sign in enumerate((-1.0, 1.0)):
        nx_, ny_, _ = bed.to_world((sign * (bed.size[0] / 2 + 0.05 + stand_geom.size[0] / 2), 0, 0))
        along = nx_ if bed_side in ("south", "north") else ny_
        geometry = stand_geom if i == 0 else ctx.home.make("nightstand", rng)
        sx, sy, syaw = ctx.space.wall_spot(bed_side, np.asarray(geometry.size), along)
        stand = ctx.place("nightstand", geometry, sx, sy, syaw)
        ctx.on_top("lamp_small" if ctx.home.catalog.has("lamp_small") else "book", stand, rng)
    if rng.uniform() < 0.7:
        _optional(ctx, lambda: _wall_tv(ctx, OPPOSITE[bed_side], bed, rng))
    ctx.place("rug", ctx.home.make("rug", rng), *bed.to_world((0, bed.size[1] / 2, 0))[:2], yaw, blocks=False)
    _optional(ctx, lambda: ctx.against_wall("bookshelf", str(rng.choice(_cross(bed_side))), rng))
    _optional(ctx, lambda: _corner(ctx, "plant", rng))


def _wall_tv(ctx: RoomContext, side: str, facing: Item, rng) -> Item:
    geometry = ctx.home.make("tv_wall", rng)
    axis = 0 if side in ("south", "north") else 1
    x, y, yaw = ctx.space.wall_spot(side, np.asarray(geometry.size), float(facing.pose[axis, 3]), gap=0.0)
    fp = footprint(x, y, np.asarray(geometry.size), yaw)
    # Hung above the floor it blocks no walking, but it must not hang over a door or a window.
    if any(overlaps(fp, zone) for zone in (*ctx.space.keepouts, *ctx.window_zones)):
        raise InvalidDraw(f"{ctx.room.id}: the wall for the TV has a door or window")
    return ctx.place("tv_wall", geometry, x, y, yaw, z=1.0, blocks=False)


def furnish_study(ctx: RoomContext, rng: np.random.Generator) -> None:
    """A desk with a chair and a laptop; a reading corner; a bookshelf."""
    side = str(rng.choice(ctx.sides()))
    desk = ctx.against_wall("desk", side, rng)
    chair_geom = ctx.home.make("chair", rng)
    x, y, _ = desk.to_world((0.0, desk.size[1] / 2 + chair_geom.size[1] / 2 - 0.1, 0.0))
    ctx.place("chair", chair_geom, float(x), float(y), desk.yaw + math.pi, check=False)
    ctx.on_top("laptop", desk, rng, offset=(rng.uniform(-0.15, 0.15), 0.05))
    _optional(ctx, lambda: ctx.against_wall("bookshelf", str(rng.choice(_cross(side))), rng))
    _optional(ctx, lambda: _reading_corner(ctx, rng))
    _optional(ctx, lambda: _corner(ctx, "plant", rng))


def _reading_corner(ctx: RoomContext, rng) -> None:
    chair = _corner(ctx, "armchair", rng)
    _lamp_beside(ctx, chair, rng)


FURNISHERS: dict[str, Callable[[RoomContext, np.random.Generator], None]] = {
    "living_room": furnish_living_room,
    "kitchen": furnish_kitchen,
    "bedroom": furnish_bedroom,
    "study": furnish_study,
}
