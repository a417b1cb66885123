"""Stage 6, clutter (ProcTHOR's small objects): what a lived-in home's surfaces, floors and walls
carry, after the people, so nothing lands in a lap and each activity finds its props at hand.

In order: the props each person's activity wants on the support nearest their hands
(`ACTIVITY_PROPS`), then things on every support (`SURFACES`), curtains at the windows,
things hung on the walls (`WALLS`) and things standing on the floor against them (`FLOORS`).
Each thing is drawn, checked (it rests on its support's surface within 1 cm and overlaps no
placed thing, person or door's clear zone) and drawn again where it failed, up to `TRIES`
times, then left out. Floor things block the robot like furniture; those that would cut its
way are taken out again. `density` scales every count (0: an empty home, as before).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from s3dsg.scene import Opening, Room
from synth.layout import InvalidDraw
from synth.layout.clutter.spots import Obstacles, Support, on_support, standing_free
from synth.layout.clutter.tables import ACTIVITY_PROPS, CURTAIN_SHARE, FLOORS, SURFACES, WALLS, Choices
from synth.layout.furniture import HomeBuilder, keepouts_for
from synth.layout.placement import Item, RoomBuilder, footprint, overlaps

TRIES = 12
WALL_HEIGHT = (1.25, 1.75)  # metres: where the centre of a picture or clock hangs
OPENING_MARGIN = 0.1  # metres kept between a hung thing and a door or window
REACH = 0.9  # metres from a person's hands to a support their props may go on
NEAR = 0.45  # metres from the hands (on the support) within which a prop goes
SIDES = ("south", "north", "west", "east")


def place_clutter(
    home: HomeBuilder,
    rooms: list[Room],
    openings: list[Opening],
    structure,
    people,
    held: list[Item],
    density: float,
    rng: np.random.Generator,
    ceiling: float,
    wall_half: float,
) -> list[Item]:
    """Stage 6 over the furnished, peopled home (`people` are `PlacedPerson`s): the placed
    things, each an item whose `parent` is what holds it."""
    state = _State(home, rng, Obstacles(), [])
    for item in [*home.items, *held]:
        if item.kind not in ("rug", "door", "window"):
            state.obstacles.add_item(item)
    for person in people:
        state.obstacles.add_person(np.concatenate([m.vertices for m in person.parts]))
    if density <= 0:
        return []
    supports = {it.entity_id: Support.of(it) for it in home.items if it.kind in SURFACES}
    for person in people:
        _activity_props(state, person, supports, home.items)
    for support in supports.values():
        capacity, choices = SURFACES[support.item.kind]
        for kind in _draw_kinds(state, capacity * density, choices):
            _on_some_level(state, support, kind)
    walls = _wall_boxes(structure)
    for room in rooms:
        space = RoomBuilder(room, wall_half)
        _curtains(state, room, space, openings, walls, ceiling)
        capacity, choices = WALLS.get(room.type, (0, ()))
        for kind in _draw_kinds(state, capacity * density, choices):
            _on_wall(state, room, space, openings, walls, kind)
    floor_start = len(state.placed)
    for room in rooms:
        space = RoomBuilder(room, wall_half)
        doors, _ = keepouts_for(room, openings, wall_half)
        capacity, choices = FLOORS.get(room.type, (0, ()))
        for kind in _draw_kinds(state, capacity * density, choices):
            _on_floor(state, room, space, doors, structure.floors[room.id], kind)
    _keep_the_way_open(state, floor_start, rooms, openings, home.items, people, wall_half)
    return state.placed


@dataclass
class _State:
    home: HomeBuilder
    rng: np.random.Generator
    obstacles: Obstacles
    placed: list[Item]

    def add(
        self, kind: str, built, pose: np.ndarray, room: str | None, parent: str, blocks: bool = False
    ) -> Item:
        item = Item(self.home.new_id(kind), kind, built.entry.id, built, pose, room, parent, blocks)
        self.placed.append(item)
        self.obstacles.add_item(item)
        return item


def _draw_kinds(state: _State, mean: float, choices: Choices) -> list[str]:
    """A Poisson count of kinds drawn by weight among those the manifest has."""
    known = [(k, w) for k, w in choices if state.home.catalog.has(k)]
    n = int(state.rng.poisson(mean)) if mean > 0 else 0
    if not known or n == 0:
        return []
    weights = np.array([w for _, w in known], float)
    picks = state.rng.choice(len(known), size=n, p=weights / weights.sum())
    return [known[int(i)][0] for i in picks]


def _local_yaw(rng: np.random.Generator) -> float:
    """Square to the support, a quarter turn or two, give or take a little."""
    return float(rng.integers(4)) * math.pi / 2 + float(rng.normal(0.0, math.radians(12.0)))


def _on_some_level(state: _State, support: Support, kind: str, near: np.ndarray | None = None) -> Item | None:
    """`kind` on one of the support's levels (anywhere, or within 0.45 m of local xy `near`)."""
    if not support.levels:
        return None
    built = state.home.make(kind, state.rng)
    for _ in range(TRIES):
        level = support.levels[int(state.rng.integers(len(support.levels)))]
        cells = support.cells(level)
        if near is not None:
            cells = cells[np.linalg.norm(support.field.centres()[cells] - near, axis=1) <= NEAR]
        if not len(cells):
            continue
        xy = support.field.centres()[cells[int(state.rng.integers(len(cells)))]]
        pose = on_support(support, built, level, xy, _local_yaw(state.rng), state.obstacles)
        if pose is not None:
            return state.add(kind, built, pose, support.item.room, support.item.entity_id)
    return None


def _activity_props(state: _State, person, supports: dict[str, Support], items: list[Item]) -> None:
    """The props of `person`'s relations (`ACTIVITY_PROPS`) on the support nearest their hands."""
    classes = {it.entity_id: it.geometry.entry.semantic_class for it in items}
    wanted: list[str] = []
    for rel in person.relations:
        for key in ((rel.frame, classes.get(rel.object, "")), (rel.frame, "*")):
            wanted.extend(k for k in ACTIVITY_PROPS.get(key, ()) if k not in wanted)
    if not wanted:
        return
    hands = np.asarray(person.body.held_object_point, float)
    near = sorted(
        (float(np.linalg.norm(_footprint_gap(s.item, hands[:2]))), eid) for eid, s in supports.items()
    )
    reachable = [supports[eid] for gap, eid in near if gap <= REACH]
    for kind in wanted:
        if not state.home.catalog.has(kind):
            continue
        for support in reachable:
            local = np.linalg.solve(support.item.pose, np.array([*hands, 1.0]))[:2]
            local = np.clip(local, -support.item.size[:2] / 2, support.item.size[:2] / 2)
            if _on_some_level(state, support, kind, near=local) is not None:
                break


def _footprint_gap(item: Item, xy: np.ndarray) -> np.ndarray:
    fp = item.footprint
    return np.maximum(0.0, np.maximum(fp[:2] - xy, xy - fp[2:]))


def _wall_boxes(structure) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(wall id, lower, upper) of each wall entity's meshes."""
    out = []
    for eid, semantic, _, meshes in structure.objects:
        if semantic == "wall":
            v = np.concatenate([m.vertices for m in meshes])
            out.append((eid, v.min(0), v.max(0)))
    return out


def _wall_behind(walls, point: np.ndarray) -> str | None:
    for eid, lo, hi in walls:
        if np.all(point >= lo - 1e-6) and np.all(point <= hi + 1e-6):
            return eid
    return None


def _opening_zones(room: Room, openings: list[Opening]) -> list[tuple[np.ndarray, float, float]]:
    """Floor rectangles 0.5 m deep across each of the room's doors and windows, and the heights
    they span, widened by OPENING_MARGIN: nothing hangs there."""
    zones = []
    for o in openings:
        if room.id not in o.rooms:
            continue
        w, (x, y) = o.width / 2 + OPENING_MARGIN, o.center[:2]
        dx, dy = (w, 0.5) if abs(o.normal[1]) > 0.5 else (0.5, w)
        low, high = o.center[2] - o.height / 2 - OPENING_MARGIN, o.center[2] + o.height / 2 + OPENING_MARGIN
        zones.append((np.array([x - dx, y - dy, x + dx, y + dy]), low, high))
    return zones


def _hang(
    state: _State,
    room: Room,
    space: RoomBuilder,
    openings,
    walls,
    kind: str,
    built,
    side: str,
    along: float,
    z: float,
) -> Item | None:
    """`built` hung with its back on wall `side` at `along`, its bottom at `z`, if that is clear
    of the room's openings and of everything placed; its parent the wall entity behind it."""
    size = np.asarray(built.size, float)
    x, y, yaw = space.wall_spot(side, size, along, gap=0.0)
    fp = footprint(x, y, size, yaw)
    for zone, low, high in _opening_zones(room, openings):
        if overlaps(fp, zone) and not (z + size[2] <= low or high <= z):
            return None
    if not _inside(space, fp):
        return None
    pose = standing_free(built, x, y, z, yaw, state.obstacles)
    if pose is None:
        return None
    wall = _wall_behind(walls, _behind(x, y, z + size[2] / 2, yaw, size[1] / 2 + space.wall_half / 2))
    return None if wall is None else state.add(kind, built, pose, room.id, wall)


def _behind(x: float, y: float, z: float, yaw: float, depth: float) -> np.ndarray:
    """The point `depth` behind (x, y, z) for something whose front faces `yaw`."""
    return np.array([x, y, z]) - np.array([-math.sin(yaw), math.cos(yaw), 0.0]) * depth


def _wall_sides(state: _State, space: RoomBuilder, size: np.ndarray):
    """TRIES draws of a wall side, each given with the range along it where an asset of `size`
    fits; a side too short for it uses up its draw."""
    for _ in range(TRIES):
        side = SIDES[int(state.rng.integers(4))]
        lo, hi = space.wall_range(side, size)
        if hi >= lo:
            yield side, lo, hi


def _on_wall(state: _State, room: Room, space: RoomBuilder, openings, walls, kind: str) -> Item | None:
    built = state.home.make(kind, state.rng)
    size = np.asarray(built.size, float)
    for side, lo, hi in _wall_sides(state, space, size):
        z = float(state.rng.uniform(*WALL_HEIGHT)) - size[2] / 2
        item = _hang(
            state, room, space, openings, walls, kind, built, side, float(state.rng.uniform(lo, hi)), z
        )
        if item is not None:
            return item
    return None


def _curtains(state: _State, room: Room, space: RoomBuilder, openings, walls, ceiling: float) -> None:
    """A pair of curtains drawn back beside some windows, hanging from a rail above each."""
    if not state.home.catalog.has("curtain"):
        return
    for o in openings:
        if o.kind != "window" or room.id not in o.rooms or state.rng.uniform() >= CURTAIN_SHARE:
            continue
        rail = min(o.center[2] + o.height / 2 + 0.12, ceiling - 0.05)
        side = _side_of(room, o)
        along = o.center[0] if side in ("south", "north") else o.center[1]
        for sign in (-1.0, 1.0):
            entry = state.home.catalog.entries("curtain")[0]
            width = float(state.rng.uniform(entry.size_min[0], entry.size_max[0]))
            depth = float(state.rng.uniform(entry.size_min[1], entry.size_max[1]))
            height = float(np.clip(rail - 0.02, entry.size_min[2], entry.size_max[2]))
            built = state.home.make("curtain", state.rng, size=(width, depth, height))
            s = along + sign * (o.width / 2 + width / 2 + OPENING_MARGIN + 0.01)
            x, y, yaw = space.wall_spot(side, np.array([width, depth, height]), s, gap=0.02)
            if not _inside(space, footprint(x, y, np.array([width, depth, height]), yaw)):
                continue
            pose = standing_free(built, x, y, rail - height, yaw, state.obstacles)
            if pose is None:
                continue
            wall = _wall_behind(walls, _behind(x, y, 1.0, yaw, depth / 2 + 0.02 + space.wall_half / 2))
            if wall is not None:
                state.add("curtain", built, pose, room.id, wall)


def _inside(space: RoomBuilder, fp: np.ndarray) -> bool:
    inner = space.interior()
    return bool(
        fp[0] >= inner[0] - 1e-6
        and fp[1] >= inner[1] - 1e-6
        and fp[2] <= inner[2] + 1e-6
        and fp[3] <= inner[3] + 1e-6
    )


def _side_of(room: Room, o: Opening) -> str:
    (x0, y0), (x1, y1) = room.lower, room.upper
    x, y = o.center[0], o.center[1]
    gaps = {"south": abs(y - y0), "north": abs(y - y1), "west": abs(x - x0), "east": abs(x - x1)}
    return min(gaps, key=gaps.get)


def _on_floor(state: _State, room: Room, space: RoomBuilder, doors, floor_id: str, kind: str) -> Item | None:
    """`kind` standing on the floor with its back to a wall, turned a little."""
    built = state.home.make(kind, state.rng)
    size = np.asarray(built.size, float)
    for side, lo, hi in _wall_sides(state, space, size):
        x, y, yaw = space.wall_spot(
            side, size, float(state.rng.uniform(lo, hi)), gap=float(state.rng.uniform(0.02, 0.06))
        )
        if not _inside(space, footprint(x, y, size, yaw)):
            continue
        pose = standing_free(built, x, y, 0.0, yaw, state.obstacles, keepouts=doors)
        if pose is not None:
            return state.add(kind, built, pose, room.id, floor_id, blocks=True)
    return None


def _keep_the_way_open(state: _State, start: int, rooms, openings, items, people, wall_half: float) -> None:
    """Take floor things out again, last first, while they cut the robot's way or shut off floor."""
    from synth.home.people_stage import _footprint, check_no_pocket, robot_floor
    from synth.layout.validate import check_reachable

    footprints = tuple(_footprint(p.record) for p in people)
    _, reach = robot_floor(rooms, openings, items, wall_half)
    floor_items = state.placed[start:]
    while floor_items:
        try:
            check_reachable(rooms, openings, [*items, *floor_items], wall_half, footprints)
            check_no_pocket(reach, rooms, openings, [*items, *floor_items], wall_half, footprints)
            break
        except InvalidDraw:
            dropped = floor_items.pop()
            state.placed.remove(dropped)
