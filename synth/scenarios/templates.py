"""The scenario templates. Each picks free anchors in a room and returns people plans.

A template raises `InvalidDraw` when the room lacks what it needs; the composer then tries
another scenario or room.
"""

from __future__ import annotations

import math

import numpy as np

from s3dsg.scene import Room
from synth.layout import InvalidDraw
from synth.layout.placement import Item
from synth.people.poses import gesture
from synth.scenarios.base import Home, PersonPlan, Scenario

FLOOR = 0.0


def _pick(home: Home, room: Room, what: str, kind: str, rng) -> tuple[Item, np.ndarray, np.ndarray]:
    """A random free anchor of `kind` on an item of kind `what` in the room, marked taken."""
    options = [(it, a) for it in home.in_room(room, what) for a in home.free_anchors(it, kind)]
    if not options:
        raise InvalidDraw(f"{room.id}: no free {kind} anchor on a {what}")
    item, (index, position, facing) = options[int(rng.integers(len(options)))]
    home.taken.add((item.entity_id, index))
    return item, position, facing


def _target(home: Home, room: Room, what: str) -> Item:
    found = home.in_room(room, what)
    if not found:
        raise InvalidDraw(f"{room.id}: no {what}")
    return found[0]


DOOR_KEEPOUT = 1.3  # metres: people do not stand where the robot must pass through a door


def _free_spot(home: Home, room: Room, rng, clearance: float) -> np.ndarray:
    """A floor point with `clearance` metres free of blocking furniture around it, away from doors."""
    doors = [it.pose[:2, 3] for it in home.items if it.kind == "door"]
    for _ in range(60):
        x = rng.uniform(room.lower[0] + clearance + 0.1, room.upper[0] - clearance - 0.1)
        y = rng.uniform(room.lower[1] + clearance + 0.1, room.upper[1] - clearance - 0.1)
        if any(np.hypot(x - d[0], y - d[1]) < DOOR_KEEPOUT + clearance for d in doors):
            continue
        if all(_clear(it, x, y, clearance) for it in home.items if it.blocks and it.room == room.id):
            return np.array([x, y, FLOOR])
    raise InvalidDraw(f"{room.id}: no free floor for a group")


def _clear(item: Item, x: float, y: float, r: float) -> bool:
    fp = item.footprint
    dx = max(fp[0] - x, 0.0, x - fp[2])
    dy = max(fp[1] - y, 0.0, y - fp[3])
    return math.hypot(dx, dy) >= r


def _resting_on(
    frame: str, phrase: str, item: Item, position, facing, pose: str, activity: str, relations, **kw
) -> PersonPlan:
    """A person whose body rests on `item` at the anchor's height, with the support relation first."""
    return PersonPlan(
        pose=pose,
        position=position,
        facing=facing,
        support=item.entity_id,
        support_height=float(position[2]),
        activity=activity,
        relations=[(frame, item.entity_id, phrase), *relations],
        **kw,
    )


def _sitting(item: Item, *args, **kw) -> PersonPlan:
    return _resting_on("SIT", "sitting on", item, *args, **kw)


def _lying(item: Item, *args, **kw) -> PersonPlan:
    return _resting_on("LIE", "lying in", item, *args, **kw)


def _standing(
    home: Home, room: Room, position, facing, pose: str, activity: str, relations, **kw
) -> PersonPlan:
    floor = home.floors[room.id]
    return PersonPlan(
        pose=pose,
        position=np.array([position[0], position[1], FLOOR]),
        facing=facing,
        support=floor,
        support_height=FLOOR,
        activity=activity,
        relations=[("STAND", floor, "standing on"), *relations],
        **kw,
    )


def conversation(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Two or three people standing in a circle; one speaks, the others listen."""
    n = 2 if rng.uniform() < 0.6 else 3
    radius = rng.uniform(0.5, 0.7)
    centre = _free_spot(home, room, rng, radius + 0.35)
    start = rng.uniform(0, 2 * math.pi)
    plans = []
    for k in range(n):
        angle = start + 2 * math.pi * k / n
        pos = centre + radius * np.array([math.cos(angle), math.sin(angle), 0.0])
        facing = centre - pos
        if k == 0:
            rel = [("SPEAK", f"@{j}", "talking to") for j in range(1, n)]
            talk = gesture("talking", rng)
            plans.append(_standing(home, room, pos, facing, talk, "talking", rel, gaze="@1", speaking=True))
        else:
            rel = [("LISTEN", "@0", "listening to"), ("SEE", "@0", "looking at")]
            pose, held = _listener(rng)
            plans.append(_standing(home, room, pos, facing, pose, "listening", rel, gaze="@0", held=held))
    return plans


CUP_SHARE = 0.3  # listeners holding a cup
REMOTE_SHARE = 0.5  # upright TV viewers holding the remote
TABLET_SHARE = 0.3  # phone users holding a tablet instead


def _listener(rng) -> tuple[str, str | None]:
    """A listening posture from the gesture library, or a cup held in the hand."""
    if rng.uniform() < CUP_SHARE:
        return "standing_cup", "cup"
    return gesture("listening", rng), None


def tv_on_sofa(home: Home, room: Room, rng) -> list[PersonPlan]:
    """One or two people on the sofa watching the TV across the room."""
    tv = _target(home, room, "tv")
    plans = []
    for _ in range(1 if rng.uniform() < 0.5 else 2):
        try:
            sofa, pos, facing = _pick(home, room, "sofa", "seat", rng)
        except InvalidDraw:
            if plans:
                break
            raise
        relaxed = rng.uniform() < 0.5  # leaning back into the sofa
        relations = [("SEE", tv.entity_id, "watching")]
        relations += [("REST", sofa.entity_id, "relaxing on")] if relaxed else []
        remote = not relaxed and rng.uniform() < REMOTE_SHARE
        pose = "resting" if relaxed else "sitting_remote" if remote else "sitting"
        plans.append(
            _sitting(
                sofa,
                pos,
                facing,
                pose,
                "watching TV",
                relations,
                gaze=tv.entity_id,
                held="remote" if remote else None,
            )
        )
    return plans


def tv_in_bed(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Lying in bed watching the wall TV."""
    tv = _target(home, room, "tv")
    bed, pos, facing = _pick(home, room, "bed", "lie", rng)
    return [
        _lying(
            bed,
            pos,
            facing,
            "lying",
            "watching TV in bed",
            [("SEE", tv.entity_id, "watching"), ("REST", bed.entity_id, "resting in")],
            gaze=tv.entity_id,
        )
    ]


def reading_in_armchair(home: Home, room: Room, rng) -> list[PersonPlan]:
    chair, pos, facing = _pick(home, room, "armchair", "seat", rng)
    relations = [("READ", "@held", "reading")]
    relations += [("REST", chair.entity_id, "relaxing in")] if rng.uniform() < 0.5 else []
    return [
        _sitting(
            chair, pos, facing, "sitting_reading", "reading a book", relations, gaze="@held", held="book"
        )
    ]


def cooking(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Someone cooks at the stove, looking at the pan."""
    stove, spot, facing = _pick(home, room, "stove", "stand", rng)
    pans = [it for it in home.items if it.parent == stove.entity_id]
    target = pans[0] if pans else stove
    cooks = [("COOK", target.entity_id, "cooking with"), ("USE", stove.entity_id, "using")]
    return [
        _standing(
            home, room, spot, facing, "cooking", "cooking", cooks, gaze=target.entity_id, held="spatula"
        )
    ]


def cooking_and_waiting(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Someone cooks at the stove; someone waits at the dining table watching them."""
    (cook,) = cooking(home, room, rng)
    chair, pos, chair_facing = _pick(home, room, "chair", "seat", rng)
    if rng.uniform() < 0.5:  # just watching
        return [cook, _sitting(chair, pos, chair_facing, "sitting", "waiting for food", [WATCH], gaze="@0")]
    cook.relations.append(("LISTEN", "@1", "listening to"))
    chat = [WATCH, ("SPEAK", "@0", "chatting with")]
    return [cook, _sitting(chair, pos, chair_facing, "sitting", "chatting", chat, gaze="@0", speaking=True)]


WATCH = ("SEE", "@0", "watching")


def desk_work(home: Home, room: Room, rng) -> list[PersonPlan]:
    laptop = _target(home, room, "laptop")
    chair, pos, facing = _pick(home, room, "chair", "seat", rng)
    return [
        _sitting(
            chair,
            pos,
            facing,
            "sitting_laptop",
            "working on the laptop",
            [("USE", laptop.entity_id, "typing on"), ("SEE", laptop.entity_id, "looking at the screen of")],
            gaze=laptop.entity_id,
        )
    ]


def phone_in_bed(home: Home, room: Room, rng) -> list[PersonPlan]:
    bed, pos, facing = _pick(home, room, "bed", "lie", rng)
    relations = [("USE", "@held", "using"), ("REST", bed.entity_id, "resting in")]
    return [
        _lying(
            bed, pos, facing, "lying_phone", "using the phone in bed", relations, gaze="@held", held="phone"
        )
    ]


def looking_out_of_window(home: Home, room: Room, rng) -> list[PersonPlan]:
    window, spot, facing = _pick(home, room, "window", "view", rng)
    return [
        _standing(
            home,
            room,
            spot,
            facing,
            "standing",
            "looking out of the window",
            [("SEE", window.entity_id, "looking out of")],
            gaze=window.entity_id,
        )
    ]


def resting_on_sofa(home: Home, room: Room, rng) -> list[PersonPlan]:
    sofa, pos, facing = _pick(home, room, "sofa", "seat", rng)
    return [_sitting(sofa, pos, facing, "resting", "resting", [("REST", sofa.entity_id, "relaxing on")])]


def phone_standing(home: Home, room: Room, rng) -> list[PersonPlan]:
    spot = _free_spot(home, room, rng, 0.45)
    facing = np.array([math.cos(a := rng.uniform(0, 2 * math.pi)), math.sin(a), 0.0])
    return [
        _standing(
            home,
            room,
            spot,
            facing,
            "standing_phone",
            "using the phone",
            [("USE", "@held", "using")],
            gaze="@held",
            held="tablet" if rng.uniform() < TABLET_SHARE else "phone",
        )
    ]


def greeting(home: Home, room: Room, rng) -> list[PersonPlan]:
    """One person waves at another standing a little way off; the other looks at them."""
    gap = rng.uniform(1.2, 1.8)
    centre = _free_spot(home, room, rng, gap / 2 + 0.4)
    a = rng.uniform(0, 2 * math.pi)
    d = np.array([math.cos(a), math.sin(a), 0.0])
    p0, p1 = centre - d * gap / 2, centre + d * gap / 2
    return [
        _standing(home, room, p0, d, "talking", "greeting", [("INTERACT", "@1", "waving at")], gaze="@1"),
        _standing(home, room, p1, -d, *_greeted(rng), gaze="@0"),
    ]


def _greeted(rng) -> tuple[str, str, list]:
    """The greeted person looks at the one waving, and half the time waves back."""
    if rng.uniform() < 0.5:
        return "standing", "being greeted", [("SEE", "@0", "looking at")]
    return "talking", "waving back", [("SEE", "@0", "looking at"), ("INTERACT", "@0", "waving back at")]


def calling_across(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Someone on the sofa talks to a person standing across the room, who listens."""
    sofa, pos, facing = _pick(home, room, "sofa", "seat", rng)
    for _ in range(30):
        spot = _free_spot(home, room, rng, 0.45)
        if 2.5 <= np.linalg.norm(spot[:2] - pos[:2]) <= 4.5:
            break
    else:
        raise InvalidDraw(f"{room.id}: no spot across the room")
    toward = pos - spot
    speak = [("SPEAK", "@1", "talking to"), ("SEE", "@1", "looking at")]
    listen = [("LISTEN", "@0", "listening to"), ("SEE", "@0", "looking at")]
    return [
        _sitting(sofa, pos, facing, "sitting", "talking", speak, gaze="@1", speaking=True),
        _standing(home, room, spot, toward, gesture("listening", rng), "listening", listen, gaze="@0"),
    ]


def napping_in_bed(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Someone lying in bed, resting."""
    bed, pos, facing = _pick(home, room, "bed", "lie", rng)
    return [_lying(bed, pos, facing, "lying", "napping", [("REST", bed.entity_id, "resting in")])]


def visiting_in_bed(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Someone rests in bed listening to a visitor sitting on the edge of the bed."""
    bed, pos, facing = _pick(home, room, "bed", "lie", rng)
    _, seat, seat_facing = _pick(home, room, "bed", "seat", rng)
    lying = [("REST", bed.entity_id, "resting in"), ("LISTEN", "@1", "listening to")]
    talk = [("SPEAK", "@0", "talking to"), ("SEE", "@0", "looking at")]
    return [
        _lying(bed, pos, facing, "lying", "resting in bed", lying, gaze="@1"),
        _sitting(bed, seat, seat_facing, "sitting", "visiting", talk, gaze="@0", speaking=True),
    ]


def handing_over(home: Home, room: Room, rng) -> list[PersonPlan]:
    """One person hands a book to another, who reaches to take it; each looks at the other."""
    gap = rng.uniform(1.0, 1.15)  # feet to feet: the outstretched hands come within a hand's width
    centre = _free_spot(home, room, rng, gap / 2 + 0.4)
    a = rng.uniform(0, 2 * math.pi)
    d = np.array([math.cos(a), math.sin(a), 0.0])
    give = [("INTERACT", "@1", "handing a book to"), ("SEE", "@1", "looking at")]
    take = [("INTERACT", "@0", "taking a book from"), ("SEE", "@0", "looking at")]
    return [
        _standing(
            home,
            room,
            centre - d * gap / 2,
            d,
            "handing",
            "handing over a book",
            give,
            gaze="@1",
            held="book",
        ),
        _standing(home, room, centre + d * gap / 2, -d, "reaching", "taking a book", take, gaze="@0"),
    ]


ACROSS_M = (1.6, 2.8)  # how far each talker stands from the door they talk through
SIGHT_MARGIN_M = 0.12  # the line between their heads passes this far inside the door's jambs
TALL_M = 1.3  # furniture taller than this blocks the line between two heads


def talking_across_rooms(home: Home, room: Room, rng) -> list[PersonPlan]:
    """Someone in this room talks through an open door to someone in the next room.

    Both stand well back from the door (the robot passes through it), facing each other, the
    line between them through the doorway and clear of the open leaf and tall furniture. In a
    kitchen the listener may be at the stove, cooking while they listen."""
    doors = [o for o in home.openings if o.kind == "door" and len(o.rooms) == 2 and room.id in o.rooms]
    if not doors:
        raise InvalidDraw(f"{room.id}: no door to another room")
    door = doors[int(rng.integers(len(doors)))]
    other = next(r for r in home.rooms if r.id in door.rooms and r.id != room.id)
    centre = np.asarray(door.center[:2], dtype=float)
    n = np.asarray(door.normal[:2], dtype=float)
    if np.dot(_room_centre(other) - centre, n) < 0:
        n = -n  # n points from this room into the other
    side = np.array([-n[1], n[0]])
    blockers = _sight_blockers(home, door.id)
    stove = _cooking_spot(home, other) if other.type == "kitchen" and rng.uniform() < 0.6 else None
    half = door.width / 2 - SIGHT_MARGIN_M
    for attempt in range(240):
        if attempt == 80:
            stove = None  # no line from the stove through the door: someone standing instead
        # A line through the doorway, at most 40 degrees off square; the talkers on it.
        angle = math.radians(rng.uniform(-40.0, 40.0))
        along = math.cos(angle) * n + math.sin(angle) * side
        cross = centre + side * rng.uniform(-half, half)
        a = cross - along * rng.uniform(*ACROSS_M) / math.cos(angle)
        b = stove[1][:2] if stove else cross + along * rng.uniform(*ACROSS_M) / math.cos(angle)
        if not _through_door(a, b, centre, n, side, half):
            continue
        if not (_standable(home, room, a, door.id) and (stove or _standable(home, other, b, door.id))):
            continue
        if _blocked(a, b, blockers):
            continue
        break
    else:
        raise InvalidDraw(f"{room.id}: no two spots that see each other through {door.id}")
    a3, b3 = np.array([*a, FLOOR]), np.array([*b, FLOOR])
    speak = [("SPEAK", "@1", "calling to"), ("SEE", "@1", "looking at")]
    caller = _standing(
        home, room, a3, b3 - a3, "talking", "calling to the next room", speak, gaze="@1", speaking=True
    )
    if stove:
        item, spot, facing, key = stove
        home.taken.add(key)
        pans = [it for it in home.items if it.parent == item.entity_id]
        target = pans[0] if pans else item
        cook = [
            ("COOK", target.entity_id, "cooking with"),
            ("USE", item.entity_id, "using"),
            ("LISTEN", "@0", "listening to"),
        ]
        return [
            caller,
            _standing(home, other, spot, facing, "cooking", "cooking", cook, gaze=target.entity_id),
        ]
    listen = [("LISTEN", "@0", "listening to"), ("SEE", "@0", "looking at")]
    listener = gesture("listening", rng)
    return [caller, _standing(home, other, b3, a3 - b3, listener, "listening", listen, gaze="@0")]


def _room_centre(room: Room) -> np.ndarray:
    return (np.asarray(room.lower, dtype=float) + np.asarray(room.upper, dtype=float)) / 2


def _cooking_spot(home: Home, room: Room):
    """(stove, spot, facing, taken key) of a free stand anchor at a stove in the room, or None."""
    for item in home.in_room(room, "stove"):
        for index, spot, facing in home.free_anchors(item, "stand"):
            return item, spot, facing, (item.entity_id, index)
    return None


def _through_door(a, b, centre, n, side, half: float) -> bool:
    """Whether segment a-b crosses the door's wall plane within `half` of its centre."""
    da, db = float(np.dot(a - centre, n)), float(np.dot(b - centre, n))
    if da >= 0 or db <= 0:
        return False
    cross = a + (b - a) * (-da / (db - da))
    return abs(float(np.dot(cross - centre, side))) <= half


def _standable(home: Home, room: Room, p, door_id: str, clearance: float = 0.4) -> bool:
    """A floor point inside the room, clear of blocking furniture and of every door's way."""
    if not (room.lower[0] + clearance < p[0] < room.upper[0] - clearance):
        return False
    if not (room.lower[1] + clearance < p[1] < room.upper[1] - clearance):
        return False
    for it in home.items:
        if it.kind == "door":
            keep = DOOR_KEEPOUT + (0.25 if it.entity_id == door_id else clearance)
            if np.hypot(*(p[:2] - it.pose[:2, 3])) < keep:
                return False
        elif it.blocks and it.room == room.id and not _clear(it, p[0], p[1], clearance):
            return False
    return True


def _sight_blockers(home: Home, door_id: str) -> list[np.ndarray]:
    """2D points that block a line of sight: the open door leaf, and tall furniture's outlines."""
    out = []
    for it in home.items:
        if it.entity_id == door_id:
            # The leaf stands out of the wall (the frame is within it): its vertices beyond the wall.
            pts = np.concatenate([m.vertices for m in it.geometry.parts])
            beyond = pts[np.abs(pts[:, 1]) > it.size[1] / 2 + 0.02]
            out.append(beyond @ it.pose[:3, :3].T[:, :2] + it.pose[:2, 3])
        elif it.blocks and it.size[2] > TALL_M and it.kind not in ("door", "window"):
            x0, y0, x1, y1 = it.footprint
            out.append(np.array([[x, y] for x in np.linspace(x0, x1, 6) for y in np.linspace(y0, y1, 6)]))
    return [p for p in out if len(p)]


def _blocked(a, b, blockers: list[np.ndarray], margin: float = 0.1) -> bool:
    """Whether any blocker point lies within `margin` of segment a-b (2D)."""
    ab = b - a
    for pts in blockers:
        t = np.clip(((pts - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        if (np.linalg.norm(a + t[:, None] * ab - pts, axis=1) < margin).any():
            return True
    return False


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "conversation",
            ("living_room", "kitchen", "study"),
            ("SPEAK", "LISTEN", "SEE", "STAND"),
            3,
            conversation,
        ),
        Scenario("tv_on_sofa", ("living_room",), ("SIT", "SEE", "REST"), 2, tv_on_sofa),
        Scenario("tv_in_bed", ("bedroom",), ("LIE", "SEE", "REST"), 1, tv_in_bed),
        Scenario(
            "reading_in_armchair", ("living_room", "study"), ("SIT", "READ", "REST"), 1, reading_in_armchair
        ),
        Scenario(
            "cooking_and_waiting",
            ("kitchen",),
            ("COOK", "USE", "STAND", "SIT", "SEE", "SPEAK", "LISTEN"),
            2,
            cooking_and_waiting,
        ),
        Scenario("cooking", ("kitchen",), ("COOK", "USE", "STAND"), 1, cooking),
        Scenario("desk_work", ("study",), ("SIT", "USE", "SEE"), 1, desk_work),
        Scenario("phone_in_bed", ("bedroom",), ("LIE", "USE", "REST"), 1, phone_in_bed),
        Scenario(
            "looking_out_of_window",
            ("living_room", "bedroom", "study", "kitchen"),
            ("STAND", "SEE"),
            1,
            looking_out_of_window,
        ),
        Scenario("resting_on_sofa", ("living_room",), ("SIT", "REST"), 1, resting_on_sofa),
        Scenario("phone_standing", ("living_room", "kitchen", "study"), ("STAND", "USE"), 1, phone_standing),
        Scenario("greeting", ("living_room", "kitchen", "study"), ("INTERACT", "SEE", "STAND"), 2, greeting),
        Scenario(
            "calling_across", ("living_room",), ("SPEAK", "LISTEN", "SEE", "SIT", "STAND"), 2, calling_across
        ),
        Scenario("napping_in_bed", ("bedroom",), ("LIE", "REST"), 1, napping_in_bed),
        Scenario(
            "visiting_in_bed",
            ("bedroom",),
            ("LIE", "REST", "SIT", "SPEAK", "LISTEN", "SEE"),
            2,
            visiting_in_bed,
        ),
        Scenario(
            "handing_over",
            ("living_room", "kitchen", "bedroom", "study"),
            ("INTERACT", "SEE", "STAND"),
            2,
            handing_over,
        ),
        Scenario(
            "talking_across_rooms",
            ("living_room", "kitchen", "bedroom", "study"),
            ("SPEAK", "LISTEN", "SEE", "STAND"),
            2,
            talking_across_rooms,
        ),
    )
}
