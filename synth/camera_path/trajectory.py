"""The robot's egocentric camera path: room to room through open doors, watching the people.

Where the robot goes and where it looks are planned apart:

1. **Route**: a viewpoint in every room with people (in door order), joined by walkable paths
   (A* on a 5 cm grid, pulled taut) that keep `CLEARANCE` from furniture and people and
   `WALL_CLEARANCE` from walls and open door leaves. At each viewpoint the robot stops for a
   few phases: watching the room's people, turning to each remote target (the TV, the other
   talker) so that it shows in frames without its subject, and back. Travel runs at `SPEED`.
2. **Timeline**: the route's time is spread evenly over the requested frames (on a redraw,
   fewer of them while walking: see `_timeline`).
3. **Gaze**: the yaw of every frame is chosen jointly by dynamic programming over yaw bins
   (Viterbi), each step turning at most `TURN_RATE`; a frame's score rewards people and
   activity targets in view (an estimate from their boxes, past no wall), the phase's remote
   target without its subject, and furniture over bare walls, and penalises views whose
   columns meet a surface nearer than `NEAR_M` (rays cast on the grid).

A draw where someone is seen in too few frames is redrawn (validate, then resample), the
redraws' gaze drawn to whoever was seen too rarely. The
planner reads the scene record: it is part of the generator, not of the pipeline.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from s3dsg.camera import CameraIntrinsics, CameraPose, Trajectory
from s3dsg.floor import NOT_BLOCKING, disk
from s3dsg.scene import SceneRecord
from synth.assets.procedural.structure import open_leaf_outlines
from synth.layout import InvalidDraw

CELL = 0.05
CLEARANCE = 0.28  # metres between the robot's centre and furniture or people (as synth.layout.validate)
WALL_CLEARANCE = 0.22  # and walls and door leaves: a 0.9 m door must still let it through
SPEED = 0.4  # m/s
TURN_RATE = math.radians(40)  # rad/s
PITCH = math.radians(-12)  # looking slightly down, at seated and standing people alike
MIN_FRAMES_SEEN = 3
STRUCTURE = {"door", "window", "floor", "ceiling", "wall"}

# Gaze planning.
YAW_BIN = math.radians(2.5)
NEAR_M = 0.5  # a column whose surface is nearer counts as near (the limit checked is 0.4 m)
NEAR_CAST_M = 0.8  # how far the near rays are cast
NEAR_COLUMNS = 32  # columns sampled across the image for the near estimate
NEAR_LIMIT = 0.3  # share of near columns above which a view is refused (unless all are worse)
PERSON_PX = 2500.0  # estimated pixels at which a person counts as well in view
ABSENT_MARGIN = 0.05  # a subject is out of view when its box misses the image grown by this share
CLUTTER_SHARE = 0.3  # estimated share of the image in furniture and people for a full clutter score
W_ANY_PERSON, W_PERSON, W_ACTIVITY, W_CLUTTER, W_REMOTE = 3.0, 1.0, 0.5, 1.5, 6.0
W_NEAR, W_TURN = 8.0, 0.3  # near columns; turning (per radian), so the view does not dither
# Watching a room: its own people outweigh anyone seen through a door, or the robot can stand
# in a kitchen looking back at the living room it came from (seen on a benchmark home).
W_WATCH = 10.0
W_FOCUS = 10.0  # a person a draw showed too rarely, on the draws after it

# Stops at each viewpoint (seconds).
WATCH_S = 7.0  # watching the room's people on arrival
WATCH_END_S = 4.0  # and again before leaving
WATCH_GROUP_S = 3.0  # watching each group in turn where one view cannot hold a room's people
REMOTE_HOLD_S = 2.0  # holding a remote target in view without its subject
MAX_REMOTE = 3  # remote targets turned to per room
TRAVEL_SHRINK = 0.5  # each redraw gives the walks this share of the frames the last one did


def plan_trajectory(record: SceneRecord, config, rng: np.random.Generator) -> Trajectory:
    """`config.camera.frames` camera-to-world poses (OpenCV axes) through the home."""
    cam = config.camera
    intrinsics = CameraIntrinsics.from_fov(cam.width, cam.height, cam.hfov_deg)
    grid = Grid.of(record)
    view = ViewModel(record, grid, intrinsics, cam.robot_height_m)
    needed = frames_needed(cam.frames, len(record.humans))
    best, failure, focus, travel_share = None, InvalidDraw("no route"), (), 1.0
    for _ in range(20):
        try:
            route = _route(record, grid, view, rng)
        except InvalidDraw as exc:
            failure = exc
            continue
        times, positions, phases = _timeline(route, cam.frames, travel_share)
        yaws = _gaze(view, positions, phases, times, focus)
        poses = [
            camera_pose(np.array([x, y, cam.robot_height_m]), yaw, PITCH)
            for (x, y), yaw in zip(positions, yaws, strict=True)
        ]
        counts = frames_seen(record, grid, poses, intrinsics)
        seen = min(counts.values(), default=len(poses))
        if best is None or seen > best[0]:
            best = (seen, times, poses)
        if seen >= needed:
            break
        # Resample with the gaze drawn to whoever this draw showed too rarely, and fewer of
        # the frames spent walking (a short sequence then spends them at the stops).
        focus = tuple(sorted({*focus, *(pid for pid, n in counts.items() if n < needed)}))
        travel_share *= TRAVEL_SHRINK
    if best is None:
        raise failure
    seen, times, poses = best
    # A short sequence may not fit every stop: keep the best draw as long as everyone shows.
    if seen < 1:
        raise InvalidDraw(f"no camera path of {cam.frames} frames sees every person")
    return Trajectory(
        intrinsics=intrinsics,
        poses=[
            CameraPose.from_matrix(i, m, timestamp=round(float(t), 4))
            for i, (m, t) in enumerate(zip(poses, times, strict=True))
        ],
    )


# --- the floor grid ------------------------------------------------------------------------


class Grid:
    """The walkable floor as a boolean grid, plus the walls (and open door leaves) for line of
    sight and the solid footprints of everything for the near-surface rays."""

    def __init__(self, walkable: np.ndarray, walls: np.ndarray, lo: np.ndarray) -> None:
        self.walkable, self.walls, self.lo = walkable, walls, lo
        self.solid = walls  # set by `of`: walls, leaves and every footprint
        self.clearance = np.zeros(walls.shape)  # metres from each cell to the nearest solid one
        self.reachable = walkable  # set by `of`: walkable and connected to the doors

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
        for obj in record.objects:
            fp = _footprint(obj)
            if obj.semantic_class == "wall":
                walls[g.box_cells(*fp)] = True
            elif obj.category != "structure" and obj.semantic_class not in NOT_BLOCKING:
                solid[g.box_cells(*fp)] = True
                if obj.parent is None:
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

    def clear_lines(self, a, targets: np.ndarray, stop_short: float = 0.15) -> np.ndarray:
        """For (N, 2) targets, whether the segment from `a` to each passes no wall, its last
        `stop_short` metres left out (a window or a wall TV sits in or on its wall)."""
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
        inside = (i >= 0) & (i < self.walls.shape[0]) & (j >= 0) & (j < self.walls.shape[1])
        hit = np.zeros(i.shape, bool)
        hit[inside] = self.walls[i[inside], j[inside]]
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


# --- what a view shows ---------------------------------------------------------------------


@dataclass
class ViewModel:
    """Estimates, per camera position and yaw bin, of what the image shows: pixels of each
    person and object (from their boxes, past no wall) and the share of near columns."""

    record: SceneRecord
    grid: Grid
    intrinsics: CameraIntrinsics
    height: float
    ids: list[str] = field(init=False)
    corners: np.ndarray = field(init=False)  # (N, 8, 3)
    probes: np.ndarray = field(init=False)  # (N, 2, 2) points whose sight line decides visibility
    is_person: np.ndarray = field(init=False)
    bins: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        entities = [
            *self.record.humans,
            *(o for o in self.record.objects if o.semantic_class not in STRUCTURE),
        ]
        self.ids = [e.id for e in entities]
        self.index = {eid: i for i, eid in enumerate(self.ids)}
        self.corners = np.array([e.box.corners() for e in entities]).reshape(-1, 8, 3)
        probes = []
        for e in entities:
            centre = np.asarray(e.box.center, float)[:2]
            head = getattr(getattr(e, "state", None), "head_position", None)
            probes.append([centre, np.asarray(head, float)[:2] if head is not None else centre])
        self.probes = np.array(probes).reshape(-1, 2, 2)
        self.is_person = np.array([i < len(self.record.humans) for i in range(len(entities))], bool)
        # rows of the entities some activity is directed at (scored in every frame)
        self.activity_rows = sorted(
            {self.index[r.object] for r in self.record.relationships if r.object in self.index}
        )
        self.bins = np.arange(0.0, 2 * math.pi, YAW_BIN)
        k = self.intrinsics
        self.half_h = math.atan(k.cx / k.fx)
        self.half_v = math.atan(k.cy / k.fy)
        self.columns = np.arctan((np.linspace(0.5, k.width - 0.5, NEAR_COLUMNS) - k.cx) / k.fx)
        self._last = None

    def _boxes(self, position: np.ndarray):
        """Image bounds (u0, u1, v0, v1), each (N, bins), of every entity's projected box corners
        from `position` at every yaw bin, and whether it can show at all (in front, past no wall).
        The last position's are kept: the frames of a stop share theirs."""
        key = (float(position[0]), float(position[1]))
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        rel = self.corners - np.array([position[0], position[1], self.height])  # (N, 8, 3)
        c, s = np.cos(self.bins), np.sin(self.bins)
        ahead = rel[..., 0, None] * c + rel[..., 1, None] * s  # (N, 8, B) level, along the yaw
        z = ahead * math.cos(PITCH) + rel[..., 2, None] * math.sin(PITCH)
        x = rel[..., 0, None] * s - rel[..., 1, None] * c
        y = ahead * math.sin(PITCH) - rel[..., 2, None] * math.cos(PITCH)
        k = self.intrinsics
        depth = np.maximum(z, 0.05)  # corners behind the camera land far off to their side
        u, v = k.fx * x / depth + k.cx, k.fy * y / depth + k.cy
        sight = self.grid.clear_lines(position, self.probes[:, 0]) | self.grid.clear_lines(
            position, self.probes[:, 1]
        )
        boxes = (u.min(1), u.max(1), v.min(1), v.max(1), (z > 0.05).any(1) & sight[:, None])
        self._last = (key, boxes)
        return boxes

    def pixels(self, position: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N, bins) estimated pixels of every entity seen from `position` at every yaw bin: its
        projected box clipped to the image (grown by `margin` of its size on every side)."""
        u0, u1, v0, v1, shows = self._boxes(position)
        k = self.intrinsics
        mu, mv = margin * k.width, margin * k.height
        width = np.clip(np.minimum(u1, k.width + mu) - np.maximum(u0, -mu), 0.0, None)
        height = np.clip(np.minimum(v1, k.height + mv) - np.maximum(v0, -mv), 0.0, None)
        return width * height * shows

    def near_share(self, position: np.ndarray) -> np.ndarray:
        """(bins,) share of image columns meeting a solid footprint nearer than NEAR_M."""
        if (
            self.grid.lookup(self.grid.clearance, position[None], 0.0)[0]
            >= NEAR_M / math.cos(self.half_h) + CELL
        ):
            return np.zeros(len(self.bins))
        angles = np.radians(np.arange(360.0))
        steps = np.arange(CELL / 2, NEAR_CAST_M, CELL / 2)
        rays = position + steps[:, None, None] * np.stack([np.cos(angles), np.sin(angles)], -1)[None]
        hit = self.grid.lookup(self.grid.solid, rays)  # (steps, 360)
        first = np.where(hit.any(0), steps[np.argmax(hit, axis=0)], np.inf)
        column = self.bins[:, None] + self.columns[None]  # (B, C)
        idx = np.round(np.degrees(column)).astype(int) % 360
        forward = first[idx] * np.cos(self.columns)[None]
        return (forward < NEAR_M).mean(axis=1)


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


# --- the route -----------------------------------------------------------------------------


@dataclass
class Phase:
    """What a stretch of the route is for: moving, watching a room's people, or showing a
    remote target without its subjects."""

    kind: str  # "move", "watch" or "remote"
    room: str
    target: str | None = None
    subjects: tuple[str, ...] = ()  # watch: the room's people; remote: the target's subjects


@dataclass
class Leg:
    duration: float
    points: list[np.ndarray]  # one point for a stop, the polyline for a move
    phase: Phase


def _people_in(record: SceneRecord, room) -> list:
    return [h for h in record.humans if room.contains_xy(*h.center[:2])]


def _viewpoint(
    record: SceneRecord, grid: Grid, view: ViewModel, room, rng, region: np.ndarray | None = None
) -> np.ndarray:
    """A walkable spot in `room` 1.3-4 m from its people, seeing them all past no wall and in one
    view where it can, with room around it; inside `region` (cells) where given."""
    people = _people_in(record, room)
    heads = np.array([np.asarray(h.state.head_position)[:2] for h in people]).reshape(-1, 2)
    box = grid.box_cells(*room.lower, *room.upper)
    allowed = grid.reachable if region is None else grid.reachable & region
    cells = np.argwhere(allowed[box])
    offset = np.array([box[0].start, box[1].start])
    if len(cells) == 0:
        raise InvalidDraw(f"{room.id} has no walkable floor for the robot")
    picks = cells[rng.choice(len(cells), size=min(len(cells), 80), replace=False)]
    best, score = None, -math.inf
    for c in picks:
        p = grid.point(tuple(c + offset))
        room_clear = float(grid.lookup(grid.clearance, p[None], 0.0)[0])
        if len(heads) == 0:
            s = -float(np.linalg.norm(p - (np.asarray(room.lower) + np.asarray(room.upper)) / 2))
        else:
            d = np.linalg.norm(heads - p, axis=1)
            sight = grid.clear_lines(p, heads, stop_short=0.0)
            bearings = np.arctan2(heads[:, 1] - p[1], heads[:, 0] - p[0])
            spread = float(np.ptp(np.unwrap(np.sort(bearings)))) if len(bearings) > 1 else 0.0
            s = (
                float(np.sum(sight & (d >= 1.3) & (d <= 4.0)))
                + (1.0 if spread <= 2 * view.half_h - math.radians(10) else 0.0)
                + 0.5 * min(room_clear, 0.8)
                - 0.2 * abs(float(d.mean()) - 2.5)
            )
        if s > score:
            best, score = p, s
    return best


def _rooms_in_door_order(record: SceneRecord, first) -> list:
    order, frontier = [first], [first]
    while frontier:
        here = frontier.pop(0)
        for o in record.openings:
            if o.kind == "door" and here.id in o.rooms:
                for rid in o.rooms:
                    room = next(r for r in record.rooms if r.id == rid)
                    if room not in order:
                        order.append(room)
                        frontier.append(room)
    return order


def _remote_groups(record: SceneRecord, rooms) -> dict[str, list[tuple[str, tuple[str, ...]]]]:
    """Per visited room, (target, its remote subjects) for remote targets to show without them:
    at the room holding the target, else at the subject's room."""
    groups: dict[str, dict[str, set[str]]] = {}
    visited = {r.id: r for r in rooms}
    for rel in record.relationships:
        if rel.kind != "remote":
            continue
        target = record.entity(rel.object)
        if getattr(target, "semantic_class", "") in ("floor", "wall", "ceiling"):
            continue
        x, y = target.box.center[0], target.box.center[1]
        home = next((r for r in rooms if r.contains_xy(x, y)), None)
        if home is None:
            subject = record.entity(rel.subject)
            home = next((r for r in rooms if r.contains_xy(*subject.center[:2])), None)
        if home is None or home.id not in visited:
            continue
        groups.setdefault(home.id, {}).setdefault(rel.object, set()).add(rel.subject)
    return {
        rid: [(t, tuple(sorted(s))) for t, s in sorted(targets.items())][:MAX_REMOTE]
        for rid, targets in groups.items()
    }


def _route(record: SceneRecord, grid: Grid, view: ViewModel, rng) -> list[Leg]:
    """Stops at a viewpoint in every room with people (door order), and the walks between."""
    occupied = [r for r in record.rooms if _people_in(record, r)]
    start_room = occupied[0] if occupied else record.rooms[0]
    rooms = [r for r in _rooms_in_door_order(record, start_room) if r in occupied] or [start_room]
    remote = _remote_groups(record, rooms)
    legs: list[Leg] = []
    here, region = None, None
    for room in rooms:
        spot = _viewpoint(record, grid, view, room, rng, region)
        if region is None:  # later stops must be walkable from the first one
            region = grid.region_of(spot)
        watched = tuple(h.id for h in _people_in(record, room))
        if here is not None:
            route = _smooth(grid, grid.path(here, spot))
            length = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(route)))
            legs.append(Leg(length / SPEED, route, Phase("move", room.id)))
        legs.extend(_stops(view, spot, Phase("watch", room.id, subjects=watched), remote.get(room.id, [])))
        here = spot
    return legs


def _stops(view: ViewModel, spot: np.ndarray, watch: Phase, remote) -> list[Leg]:
    """Watch the room's people (group by group where one view cannot hold them all), turn to
    each remote target that can be framed without its subjects, watch again; each stop long
    enough for the turn to it."""
    groups = _view_groups(view, spot, watch.subjects)
    watch_yaw = yaw = _best_yaw(view, _frame_scores(view, spot, watch))
    if len(groups) == 1:
        legs = [Leg(WATCH_S, [spot], watch)]
    else:  # the watch shared out over the groups, each at least WATCH_GROUP_S
        legs = []
        for i, members in enumerate(groups):
            phase = Phase("watch", watch.room, subjects=members)
            to = _best_yaw(view, _frame_scores(view, spot, phase))
            hold = max(WATCH_GROUP_S, WATCH_S * len(members) / len(watch.subjects))
            legs.append(Leg((_turn_s(yaw, to) if i else 0.0) + hold, [spot], phase))
            yaw = to
    for target, subjects in remote:
        phase = Phase("remote", watch.room, target, subjects)
        shown = _remote_score(view, spot, view.pixels(spot), phase)
        if shown.max() <= 0:
            continue  # from here it never shows without its subject
        to = _best_yaw(view, shown)
        legs.append(Leg(_turn_s(yaw, to) + REMOTE_HOLD_S, [spot], phase))
        yaw = to
    legs.append(Leg(_turn_s(yaw, watch_yaw) + WATCH_END_S, [spot], watch))
    return legs


def _turn_s(from_yaw: float, to_yaw: float) -> float:
    """Seconds the camera takes to turn between two yaws, the short way round."""
    return abs(float(_wrap(to_yaw - from_yaw))) / TURN_RATE


def _best_yaw(view: ViewModel, scores: np.ndarray) -> float:
    """The yaw bin (radians) of the highest score."""
    return float(view.bins[int(np.argmax(scores))])


def _view_groups(view: ViewModel, spot: np.ndarray, people: tuple[str, ...]) -> list[tuple[str, ...]]:
    """`people` split by bearing from `spot` into groups that each fit one view (with a margin),
    largest first: one group where a single view holds them all."""
    if len(people) < 2:
        return [people]
    heads = view.probes[[view.index[p] for p in people], 1]
    bearings = np.arctan2(heads[:, 1] - spot[1], heads[:, 0] - spot[0])
    order = np.argsort(bearings)
    ranked, angles = [people[i] for i in order], bearings[order]
    # Start the sweep after the widest gap, so no group straddles it.
    gaps = np.diff(np.append(angles, angles[0] + 2 * math.pi))
    first = (int(np.argmax(gaps)) + 1) % len(angles)
    ranked, angles = ranked[first:] + ranked[:first], np.unwrap(np.roll(angles, -first))
    width = 2 * view.half_h - math.radians(10)
    groups, start = [[ranked[0]]], angles[0]
    for pid, angle in zip(ranked[1:], angles[1:], strict=True):
        if angle - start <= width:
            groups[-1].append(pid)
        else:
            groups.append([pid])
            start = angle
    return sorted((tuple(g) for g in groups), key=lambda g: -len(g))


def _smooth(grid: Grid, points: list[np.ndarray]) -> list[np.ndarray]:
    """Pull the grid path taut: keep only the points needed for straight, walkable segments."""
    if len(points) <= 2:
        return points
    kept, i = [points[0]], 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not grid.walkable_line(points[i], points[j]):
            j -= 1
        kept.append(points[j])
        i = j
    return kept


def _timeline(
    legs: list[Leg], frames: int, travel_share: float = 1.0
) -> tuple[np.ndarray, list[np.ndarray], list[Phase]]:
    """Frame times (seconds) spread evenly over the legs, with each frame's position and phase.

    `travel_share` below 1 gives the walks that share of the frames their time would get, so
    a sequence too short for every stop spends its frames at the stops (the frame rate then
    drops while walking; the timestamps stay true)."""
    weights = [1.0 if leg.phase.kind != "move" else travel_share for leg in legs]
    spans = np.array([leg.duration * w for leg, w in zip(legs, weights, strict=True)])
    ends = np.cumsum(spans)
    starts = np.cumsum([0.0, *(leg.duration for leg in legs)])  # true start time of each leg
    total = float(ends[-1]) if len(ends) and ends[-1] > 0 else 1.0
    samples = np.linspace(0.0, total, frames) if frames > 1 else np.zeros(1)
    times, positions, phases = [], [], []
    for t in samples:
        k = min(int(np.searchsorted(ends, t, side="right")), len(legs) - 1)
        leg = legs[k]
        share = float(t - (ends[k] - spans[k])) / spans[k] if spans[k] > 0 else 0.0
        into = min(max(share, 0.0), 1.0) * leg.duration
        times.append(float(starts[k]) + into)
        positions.append(_along(leg.points, into * SPEED) if leg.phase.kind == "move" else leg.points[0])
        phases.append(leg.phase)
    return np.array(times), positions, phases


def _along(points: list[np.ndarray], distance: float) -> np.ndarray:
    for a, b in itertools.pairwise(points):
        step = float(np.linalg.norm(b - a))
        if distance <= step:
            return a + (b - a) * (distance / max(step, 1e-12))
        distance -= step
    return points[-1]


# --- where it looks ------------------------------------------------------------------------


def _remote_score(view: ViewModel, position: np.ndarray, pixels: np.ndarray, phase: Phase) -> np.ndarray:
    """(bins,) 1 where the phase's target is well in view and none of its subjects at all."""
    shown = pixels[view.index[phase.target]] >= 0.6 * PERSON_PX
    beyond = view.pixels(position, margin=ABSENT_MARGIN)
    for s in phase.subjects:
        shown &= beyond[view.index[s]] <= 0.0
    return shown.astype(float)


def whole_of(px: np.ndarray) -> np.ndarray:
    """(N, bins) how much of each entity is in view at each yaw, against its best yaw."""
    return px / np.maximum(px.max(1, keepdims=True), 1.0)


def _frame_scores(
    view: ViewModel, position: np.ndarray, phase: Phase, focus: tuple[str, ...] = ()
) -> np.ndarray:
    """(bins,) how good each yaw is for this frame; the people in `focus` count extra."""
    px = view.pixels(position)
    shown = np.minimum(1.0, px / PERSON_PX)  # (N, bins) each entity big enough in view
    framed = shown * whole_of(px)  # and whole in view
    k = view.intrinsics
    clutter = np.minimum(1.0, px.sum(0) / (CLUTTER_SHARE * k.width * k.height))
    people = view.is_person
    score = (
        W_ANY_PERSON * shown[people].max(0, initial=0.0)
        + W_PERSON * framed[people].sum(0)
        + W_CLUTTER * clutter
    )
    if view.activity_rows:
        score += W_ACTIVITY * shown[view.activity_rows].max(0)
    if phase.kind == "watch" and phase.subjects:
        score += W_WATCH * framed[[view.index[s] for s in phase.subjects]].mean(0)
    if focus:
        score += W_FOCUS * shown[[view.index[s] for s in focus]].sum(0)
    if phase.kind == "remote":
        score += W_REMOTE * _remote_score(view, position, px, phase)
    near = view.near_share(position)
    score -= W_NEAR * np.maximum(0.0, near - 0.1)
    score[near > NEAR_LIMIT] -= 100.0  # refused, unless every yaw is
    return score


def _gaze(
    view: ViewModel,
    positions: list[np.ndarray],
    phases: list[Phase],
    times: np.ndarray,
    focus: tuple[str, ...] = (),
) -> np.ndarray:
    """The yaw of every frame: the best-scoring sequence that turns at most TURN_RATE."""
    scores = np.array([_frame_scores(view, p, ph, focus) for p, ph in zip(positions, phases, strict=True)])
    bins = len(view.bins)
    # Bins each step may turn: frames need not be evenly spaced in time (`_timeline`).
    reaches = np.minimum(np.floor(TURN_RATE * np.diff(times) / YAW_BIN + 1e-9).astype(int), bins // 2)
    reach = int(reaches.max(initial=0))
    offsets = np.arange(-reach, reach + 1)
    turn_cost = W_TURN * np.abs(offsets) * YAW_BIN
    value = scores[0].copy()
    back = np.zeros(scores.shape, int)
    columns = np.arange(bins)
    for f in range(1, len(scores)):
        too_far = np.where(np.abs(offsets) > reaches[f - 1], np.inf, 0.0)
        candidates = np.stack([np.roll(value, -d) for d in offsets]) - (turn_cost + too_far)[:, None]
        pick = np.argmax(candidates, axis=0)
        back[f] = (columns + offsets[pick]) % bins
        value = candidates[pick, columns] + scores[f]
    path = [int(np.argmax(value))]
    for f in range(len(scores) - 1, 0, -1):
        path.append(int(back[f, path[-1]]))
    yaws = view.bins[np.array(path[::-1])]
    return np.unwrap(yaws)


# --- poses and checks ----------------------------------------------------------------------


def camera_pose(position: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    """Camera-to-world with OpenCV axes (x right, y down, z forward)."""
    forward = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), math.sin(pitch)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, down, forward, position
    return np.round(m, 12) + 0.0


def sees(
    grid: Grid, pose: np.ndarray, intrinsics: CameraIntrinsics, point: np.ndarray, far: float = 8.0
) -> bool:
    """Whether `point` projects into the image, in front, within `far`, past no wall."""
    p = np.linalg.inv(pose) @ np.append(point, 1.0)
    if p[2] <= 0.2 or p[2] > far:
        return False
    u = intrinsics.fx * p[0] / p[2] + intrinsics.cx
    v = intrinsics.fy * p[1] / p[2] + intrinsics.cy
    inside = 0 <= u < intrinsics.width and 0 <= v < intrinsics.height
    return bool(inside and grid.clear_line(pose[:3, 3], point))


def frames_needed(frames: int, people: int) -> int:
    """Frames each person must appear in: MIN_FRAMES_SEEN, fewer only for very short sequences."""
    return max(1, min(MIN_FRAMES_SEEN, frames // (people + 1)))


def frames_seen(record: SceneRecord, grid: Grid, poses, intrinsics: CameraIntrinsics) -> dict[str, int]:
    """The number of frames each person appears in, by id."""
    return {
        person.id: sum(sees(grid, pose, intrinsics, np.asarray(person.center)) for pose in poses)
        for person in record.humans
    }
