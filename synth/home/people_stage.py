"""Stage 5, people: scenarios chosen to cover the frames, bodies posed and checked, relations.

A scenario whose bodies pass into furniture or each other, or whose targets fall outside a
person's view, is dropped and another drawn (validate, then resample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from s3dsg.geometry import Box3D
from s3dsg.mesh import MeshData
from s3dsg.relations import SUPPORT_FRAMES, Relation, relation_kind
from s3dsg.scene import ScenePerson
from synth.layout import InvalidDraw
from synth.layout.placement import Item, pose_matrix, yaw_toward
from synth.layout.validate import check_reachable
from synth.people.poses import get_pose
from synth.scenarios.base import Home, PersonPlan
from synth.scenarios.templates import SCENARIOS

VIEW_HALF_ANGLE = 60.0  # degrees: a target the person looks at must lie in this cone
MAX_TRIES = 60
PENETRATION_TOLERANCE = 0.02  # metres a body may reach into furniture (meshes are approximate)
# How far a body may sink into what it rests on: a seat cushion gives a little, a mattress
# with its pillows, sheet and blanket more (a body lying in bed is under the turned sheet).
SUPPORT_ALLOWANCE = {"standing": 0.03, "sitting": 0.03, "lying": 0.08}

HEAD_HEIGHT = {"standing": 1.6, "sitting": 0.75, "lying": 0.15}


@dataclass
class PlacedPerson:
    record: ScenePerson
    body: object  # synth.people.place.PlacedBody
    relations: list[Relation]

    @property
    def parts(self) -> list[MeshData]:
        return list(self.body.parts)


def choose_count(config, rng: np.random.Generator) -> int:
    return int(rng.integers(config.people.min, config.people.max + 1))


def populate(
    config, rooms, openings, home_builder, structure, rng, face_rng, shape=None
) -> tuple[list[PlacedPerson], list[Item]]:
    """Place people until the sampled count is reached; returns them and the objects they hold.

    First what the config requires (`people.required_scenarios`, then scenarios giving each
    of `people.required_frames` the home lacks; a batch plan sets these, see synth/batch/scene_plans.py),
    each tried `REQUIRED_TRIES` times and given up if it never fits this home, within
    `people.max`; then scenarios drawn at random, weighted toward frames the home lacks,
    until the sampled count (or the required people, if more) is reached. `shape` (the people
    randomizer's, with its own stream) reshapes each drawn phenotype before the body is placed
    and checked."""
    home = Home(rooms, home_builder.items, structure.floors, openings=list(openings))
    wanted = choose_count(config, rng)
    people_cfg = config.people
    state = _Populating([], [], set())
    obstacles = _obstacles(home_builder.items, structure)
    _, reach = robot_floor(rooms, openings, home_builder.items, config.home.wall_thickness_m / 2)

    def attempt(options: list, limit: int, goal: set[str] | None = None) -> bool:
        """Place one draw from `options`, up to `limit` people in all; False (nothing changed)
        when it does not fit. Draws favour scenarios adding frames of `goal` (default: any)
        that the home lacks."""
        left = limit - len(state.placed)
        options = [(s, r) for s, r in options if s.people <= left] or options
        weights = np.array(
            [1.0 + 3.0 * len((set(s.frames) - state.covered) & (goal or set(s.frames))) for s, _ in options]
        )
        scenario, room = options[int(rng.choice(len(options), p=weights / weights.sum()))]
        taken = set(home.taken)
        try:
            plans = scenario.template(home, room, rng)
            if len(plans) > left:
                raise InvalidDraw(f"{scenario.name}: {len(plans)} people, room for {left}")
            people, held = _place_group(
                scenario.name, plans, home_builder, state.placed, obstacles, config, rng, face_rng, shape
            )
            # People must not cut the robot's way from room to room, nor shut off floor it could reach.
            footprints = tuple(_footprint(p.record) for p in [*state.placed, *people])
            check_reachable(rooms, openings, home_builder.items, config.home.wall_thickness_m / 2, footprints)
            check_no_pocket(
                reach, rooms, openings, home_builder.items, config.home.wall_thickness_m / 2, footprints
            )
        except InvalidDraw:
            home.taken = taken
            return False
        state.placed.extend(people)
        state.held.extend(held)
        state.covered |= {rel.frame for p in people for rel in p.relations}
        return True

    for name in people_cfg.required_scenarios:
        options = _options(rooms, lambda s, name=name: s.name == name)
        for _ in range(REQUIRED_TRIES if options else 0):
            if len(state.placed) >= people_cfg.max or attempt(options, people_cfg.max):
                break
    goal = set(people_cfg.required_frames)
    for frame in people_cfg.required_frames:
        options = _options(rooms, lambda s, frame=frame: frame in s.frames)
        for _ in range(REQUIRED_TRIES if options else 0):
            if frame in state.covered or len(state.placed) >= people_cfg.max:
                break  # some scenarios give a frame only sometimes: draw until it is there
            attempt(options, people_cfg.max, goal)
    every = _options(rooms, lambda s: True)
    for _ in range(MAX_TRIES):
        if wanted - len(state.placed) <= 0:
            break
        attempt(every, wanted)
    if len(state.placed) < people_cfg.min:
        raise InvalidDraw(f"placed {len(state.placed)} people, fewer than people.min = {people_cfg.min}")
    return state.placed, state.held


POCKET_M2 = 0.05  # floor (m^2) people may shut off from the robot's way: a few cells at a corner


WALL_CLEARANCE_M = 0.22  # the camera path keeps this from walls (synth.camera_path.grid.WALL_CLEARANCE)


def robot_floor(rooms, openings, items, wall_half: float, extra: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
    """(walkable, reachable) grid cells for the robot's centre: furniture and the footprints in
    `extra` kept `ROBOT_RADIUS` away and walls `WALL_CLEARANCE_M`, as the camera path keeps
    them (it is finer about walls than `synth.layout.validate.free_space`); reachable: the
    walkable cells connected to the doors (one room without doors: its largest region)."""
    from scipy import ndimage

    from synth.layout.validate import CELL, ROBOT_RADIUS

    lo = np.array([min(r.lower[0] for r in rooms), min(r.lower[1] for r in rooms)])
    hi = np.array([max(r.upper[0] for r in rooms), max(r.upper[1] for r in rooms)])
    floor = np.zeros(tuple(np.ceil((hi - lo) / CELL).astype(int) + 1), bool)
    blocked = np.zeros(floor.shape, bool)

    def cells(x0, y0, x1, y1) -> tuple[slice, slice]:
        i0, j0 = np.floor((np.array([x0, y0]) - lo) / CELL).astype(int)
        i1, j1 = np.ceil((np.array([x1, y1]) - lo) / CELL).astype(int)
        return slice(max(i0, 0), max(i1, 0)), slice(max(j0, 0), max(j1, 0))

    def disk(radius: float) -> np.ndarray:
        r = int(np.ceil(radius / CELL))
        yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
        return xx**2 + yy**2 <= r**2

    for r in rooms:
        floor[
            cells(
                r.lower[0] + wall_half, r.lower[1] + wall_half, r.upper[0] - wall_half, r.upper[1] - wall_half
            )
        ] = True
    doors = [o for o in openings if o.kind == "door"]
    for o in doors:
        w, (x, y) = o.width / 2, o.center[:2]
        across = (x - w, y - wall_half - CELL, x + w, y + wall_half + CELL)
        floor[
            cells(*across)
            if abs(o.normal[1]) > 0.5
            else cells(x - wall_half - CELL, y - w, x + wall_half + CELL, y + w)
        ] = True
    for fp in [it.footprint for it in items if it.blocks and it.pose[2, 3] < 1.2] + list(extra):
        blocked[cells(*fp)] = True
    for leaf in (_leaf_outline(it) for it in items if it.kind == "door"):
        if leaf is not None:  # an open leaf stands out of the wall: kept away from like a wall
            floor[cells(*leaf)] = False
    # One cell more than the camera path keeps: its grid is laid out differently, and a gap
    # it cannot pass must not look passable here.
    walkable = ~ndimage.binary_dilation(~floor, structure=disk(WALL_CLEARANCE_M + CELL))
    walkable &= ~ndimage.binary_dilation(blocked, structure=disk(ROBOT_RADIUS + CELL))
    labels, _ = ndimage.label(walkable)
    keep = set()
    for o in doors:
        i, j = np.floor((np.asarray(o.center[:2]) - lo) / CELL).astype(int)
        keep.add(int(labels[min(i, labels.shape[0] - 1), min(j, labels.shape[1] - 1)]))
    if not doors and labels.max() > 0:
        keep = {int(np.argmax(np.bincount(labels.ravel())[1:]) + 1)}
    return walkable, np.isin(labels, sorted(keep - {0}))


def _leaf_outline(door: Item) -> tuple[float, float, float, float] | None:
    """World (x0, y0, x1, y1) bounds of what of a door stands out of its wall (its open leaf)."""
    pts = np.concatenate([m.vertices for m in door.geometry.parts])
    out = pts[np.abs(pts[:, 1]) > door.size[1] / 2 + 0.01]
    if not len(out):
        return None
    world = out[:, :2] @ door.pose[:2, :2].T + door.pose[:2, 3]
    return (*world.min(0), *world.max(0))


def check_no_pocket(reach: np.ndarray, rooms, openings, items, wall_half: float, footprints: tuple) -> None:
    """Raise `InvalidDraw` when people shut off floor the robot reaches in the empty home: a
    camera path may stop anywhere on it (a talker in the middle of a narrow bedroom can leave
    the floor behind them reachable only past them). `reach`: `robot_floor`'s without people."""
    from synth.layout.validate import CELL

    walkable, now = robot_floor(rooms, openings, items, wall_half, footprints)
    shut = float((reach & walkable & ~now).sum()) * CELL * CELL
    if shut > POCKET_M2:
        raise InvalidDraw(f"people shut off {shut:.2f} m^2 of floor from the robot")


REQUIRED_TRIES = 12  # draws of one required scenario or frame before the home goes without it


@dataclass
class _Populating:
    placed: list[PlacedPerson]
    held: list[Item]
    covered: set[str]  # frames the placed people have


def _options(rooms, keep) -> list[tuple[object, object]]:
    """(scenario, room) pairs: scenarios `keep` accepts, in rooms of a type they suit."""
    return [(s, r) for s in SCENARIOS.values() if keep(s) for r in rooms if r.type in s.rooms]


def _footprint(person: ScenePerson) -> np.ndarray:
    corners = person.box.corners()
    return np.array([*corners[:, :2].min(0), *corners[:, :2].max(0)])


def _obstacles(items: list[Item], structure) -> list[tuple[str, object]]:
    """(entity id, prepared obstacle) for furniture, things on it, and walls; prepared once."""
    from synth.people.collision import prepare_obstacle

    out = []
    for it in items:
        if it.kind in ("rug", "door", "window"):
            continue
        out.extend((it.entity_id, prepare_obstacle(m.transformed(it.pose))) for m in it.geometry.parts)
    for eid, semantic, _, meshes in structure.objects:
        if semantic == "wall":
            out.extend((eid, prepare_obstacle(m)) for m in meshes)
    return out


def _head_guess(plan: PersonPlan) -> np.ndarray:
    """Where the head will be before the body is posed (the pose library names the posture)."""
    return plan.position + np.array([0.0, 0.0, HEAD_HEIGHT[get_pose(plan.pose).posture]])


def _place_group(name, plans, builder, already, obstacles, config, rng, face_rng, shape=None):
    from synth.people.body import sample_phenotype
    from synth.people.collision import bodies_overlap, penetration_depth
    from synth.people.face import facial_track, head_track
    from synth.people.place import place_person

    ids = [f"person_{len(already) + k}" for k in range(len(plans))]
    heads = [_head_guess(p) for p in plans]
    bodies, held_items = [], []
    for k, plan in enumerate(plans):
        phenotype = sample_phenotype(rng)  # drawn either way: the people stream stays aligned
        if shape is not None:
            phenotype = shape(phenotype)
        target = "held" if plan.gaze == "@held" else _gaze_point(plan.gaze, heads, builder.items)
        body = place_person(
            plan.pose,
            phenotype,
            plan.position,
            plan.facing,
            plan.support_height,
            rng=rng,
            gaze_target=target,
            name=ids[k],
        )
        held = _held_object(builder, plan.held, body, plan, ids[k], rng) if plan.held else None
        near = [(eid, ob) for eid, ob in obstacles if _near(ob, plan.position)]
        support = [ob for eid, ob in near if eid == plan.support]
        # The seat or bed may take a cushion's give; anything else is a collision.
        depths = [(penetration_depth(body, [ob]), eid) for eid, ob in near if eid != plan.support]
        give = SUPPORT_ALLOWANCE[body.posture]
        depths += [
            (penetration_depth(body, [s], support=s, support_allowance=give), plan.support) for s in support
        ]
        deepest, what = max(depths, default=(0.0, None))
        if deepest > PENETRATION_TOLERANCE:
            raise InvalidDraw(f"{name}: {ids[k]} passes {deepest:.2f} m into {what}")
        others_bodies = [p.body for p in already] + [b for b, _ in bodies]
        if any(bodies_overlap(body, other) for other in others_bodies):
            raise InvalidDraw(f"{name}: two bodies overlap")
        heads[k] = np.asarray(body.head_position)
        bodies.append((body, held))
        if held is not None:
            held_items.append(held)
    people = []
    for k, (plan, (body, held)) in enumerate(zip(plans, bodies, strict=True)):
        relations = []
        for frame, target, phrase in plan.relations:
            tid = _entity_id(target, ids, held)
            if frame in SUPPORT_FRAMES:
                relations.append(
                    Relation(subject=ids[k], frame=frame, object=tid, kind="local", phrase=phrase)
                )
                continue
            is_person = target.startswith("@") and target != "@held"
            point = heads[int(target[1:])] if is_person else _item_point(tid, builder.items, held)
            distance = float(np.linalg.norm(point - np.asarray(body.head_position)))
            seen = point if is_person else _item_point(tid, builder.items, held, look=True)
            if frame in ("SEE", "READ", "USE", "COOK") and not _in_view(body, seen):
                raise InvalidDraw(f"{name}: {ids[k]} cannot see {tid}")
            kind = relation_kind(frame, distance)
            relations.append(Relation(subject=ids[k], frame=frame, object=tid, kind=kind, phrase=phrase))
        faces = facial_track(plan.speaking, config.camera.frames, face_rng)
        track = head_track(body, faces)
        lower, upper = body.bounds
        record = ScenePerson(
            id=ids[k],
            instance_id=1,
            box=Box3D.from_bounds(tuple(lower), tuple(upper)),
            state=body.human_state(plan.activity),
            scenario=name,
            support=plan.support,
            gaze_target=_entity_id(plan.gaze, ids, held),
            speaking=plan.speaking,
            track=track,
        )
        people.append(PlacedPerson(record, body, relations))
    return people, held_items


def _entity_id(ref: str | None, ids: list[str], held) -> str | None:
    """The entity a plan's reference names: "@k" the group's k-th person, "@held" the held object."""
    if ref is None:
        return None
    if ref == "@held":
        return held.entity_id if held else None
    return ids[int(ref[1:])] if ref.startswith("@") else ref


def _gaze_point(gaze: str | None, heads, items: list[Item]) -> np.ndarray | None:
    if gaze is None or gaze == "@held":
        return None
    if gaze.startswith("@"):
        return heads[int(gaze[1:])]
    return _item_point(gaze, items, None, look=True)


def _item_point(eid: str, items: list[Item], extra, look: bool = False) -> np.ndarray:
    """An item's point for the local/remote rule: a screen or view anchor if it has one, else
    its centre. With `look`, where the eyes go: a window's view anchor is the spot one stands
    on to look out, so the eyes go to the glass (its centre) instead."""
    kinds = ("screen",) if look else ("screen", "view")
    for it in [*items, *([extra] if extra else [])]:
        if it.entity_id == eid:
            for kind, position, _ in it.geometry.anchors:
                if kind in kinds:
                    return it.to_world(position)
            return it.to_world((0.0, 0.0, it.size[2] / 2))
    raise InvalidDraw(f"unknown target {eid}")


def _in_view(body, point: np.ndarray) -> bool:
    to = point - np.asarray(body.head_position)
    norm = np.linalg.norm(to)
    if norm < 1e-6:
        return True
    cosine = float(np.dot(to / norm, np.asarray(body.gaze_direction)))
    return cosine >= math.cos(math.radians(VIEW_HALF_ANGLE))


def _near(obstacle, position: np.ndarray, radius: float = 2.0) -> bool:
    lo, hi = obstacle.lower, obstacle.upper
    d = np.maximum(0.0, np.maximum(lo[:2] - position[:2], position[:2] - hi[:2]))
    return float(np.linalg.norm(d)) < radius


# Held along the hand (a remote's length, a tool's handle in the palm) rather than facing
# the face (a book, phone or tablet); a cup stands upright in the hand. The tool's metres from
# the palm to its centre: the handle in the fist, the blade beyond.
ALONG_THE_HAND = {"remote": 0.03, "spatula": 0.1}


def _held_object(builder, kind: str, body, plan: PersonPlan, holder: str, rng) -> Item | None:
    """The held thing at the body's held-object point: a book, phone or tablet facing the
    person, a remote or tool along the hand, a cup upright in it. A prop the manifest lacks
    that no relation names (a tool, a cup) is left out."""
    if kind in ("cup", "remote", "spatula") and not builder.catalog.has(kind):
        return None
    built = builder.make(kind, rng)
    point = np.asarray(body.held_object_point)
    yaw = yaw_toward(plan.facing) + math.pi  # its front (+Y) toward the face
    if kind in ALONG_THE_HAND:
        side = "left" if get_pose(plan.pose).held_hand == "left" else "right"
        along = np.asarray(body.hand_directions[side], float)
        flat = along[:2] / max(float(np.linalg.norm(along[:2])), 1e-9)
        # Its long axis along the hand: +Y for a remote, +X for a tool (synth/assets/procedural).
        yaw = yaw_toward(flat) - (math.pi / 2 if kind == "spatula" else 0.0)
        point = point + np.array([*flat, 0.0]) * ALONG_THE_HAND[kind]
    z = point[2] - built.size[2] / 2
    pose = pose_matrix(point[0], point[1], z, yaw)
    if kind not in ALONG_THE_HAND and kind != "cup":
        pose = _tilted_to_face(pose, built.size, np.asarray(body.head_position, float))
    item = Item(
        builder.new_id(kind),
        kind,
        built.entry.id,
        built,
        pose,
        None,
        parent=holder,
        blocks=False,
    )
    return item


def _tilted_to_face(pose: np.ndarray, size: np.ndarray, eyes: np.ndarray) -> np.ndarray:
    """A flat held thing (book, phone, tablet; its top +Z, its front +Y toward the face)
    turned about its centre's X axis so its top faces the eyes, as one reads or looks at one."""
    centre = pose[:3, :3] @ np.array([0.0, 0.0, size[2] / 2]) + pose[:3, 3]
    to_eyes = pose[:3, :3].T @ (eyes - centre)
    angle = -math.atan2(to_eyes[1], to_eyes[2])  # +Z -> (0, -sin a, cos a) points at the eyes
    c, s = math.cos(angle), math.sin(angle)
    tilt = np.eye(4)
    tilt[1:3, 1:3] = [[c, -s], [s, c]]
    about = np.eye(4)
    about[2, 3] = size[2] / 2
    out = pose @ about @ tilt @ np.linalg.inv(about)
    return np.round(out, 12) + 0.0
