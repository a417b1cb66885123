"""Social scene understanding queries of a composed scene, answered from its ground truth.

Three types, as in the paper's SocialGraph3D benchmark: spatial (people and objects by
position), activity (the ground-truth relations, with spatial context) and functional (what
the activities imply, by commonsense). Every answer is one or two human ids, and a question
is only asked when its answer is exactly determined:

- spatial: a person's position is the centre of their body box, an object's the nearest
  point of its box; the best answer must beat the runner-up by `MARGIN_M` metres *and* by the
  factor `MARGIN_RATIO`; an object is named only when its noun is unique in the scene or in
  its room ("the lamp in the bedroom");
- activity and functional: the answer is everyone satisfying the rule; kinds with no or
  more than two such people are skipped.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from s3dsg.geometry import Box3D
from s3dsg.queries import QueriesFile, Query, QueryType
from s3dsg.relations import Relation
from s3dsg.scene import SceneObject, ScenePerson, SceneRecord

MARGIN_M = 0.5  # the runner-up is at least this much farther (or nearer, for "farthest")...
MARGIN_RATIO = 1.3  # ...and this many times as far
NEXT_TO_M = 1.0  # "next to": within this distance of the object's box
ROOM_MARGIN_M = 0.2  # a person this close to a room's edge is not clearly in one room
NOT_LANDMARKS = {"floor", "ceiling", "wall", "rug"}
NOUNS = {
    "tv": "TV", "tv_stand": "TV stand", "sofa": "sofa", "bed": "bed", "lamp": "lamp",
    "plant": "plant", "counter": "kitchen counter", "sink": "sink", "chair": "chair",
}  # fmt: skip
SOCIAL_FRAMES = {"SPEAK", "LISTEN", "INTERACT", "SEE"}  # between two people
TYPES: tuple[QueryType, ...] = ("spatial", "activity", "functional")


@dataclass(frozen=True)
class Candidate:
    """A question that could be asked, with the kind of rule and what it is about."""

    type: QueryType
    kind: str
    text: str
    answers: tuple[str, ...]
    about: tuple[str, ...] = ()  # ids or names the rule refers to: object, posture, room, person


def make_queries(record: SceneRecord, rng: np.random.Generator, max_per_type: int = 4) -> QueriesFile:
    """Up to `max_per_type` spatial, activity and functional queries, varied in kind and wording."""
    candidates = candidate_queries(record, rng)
    chosen = [c for t in TYPES for c in _select([c for c in candidates if c.type == t], rng, max_per_type)]
    queries = [
        Query(id=f"q{i:03d}", type=c.type, text=c.text, answers=list(c.answers)) for i, c in enumerate(chosen)
    ]
    return QueriesFile(scene_id=record.scene_id, queries=queries)


def candidate_queries(record: SceneRecord, rng: np.random.Generator) -> list[Candidate]:
    """Every question the scene supports, one wording each (drawn with `rng`), texts distinct."""
    facts = Facts(record)
    out: list[Candidate] = []
    for make in (_spatial, _activity, _functional):
        out += make(facts, rng)
    seen: set[str] = set()
    unique = []
    for c in out:
        if c.text.lower() not in seen and 1 <= len(c.answers) <= 2:
            seen.add(c.text.lower())
            unique.append(c)
    return unique


def _select(cands: list[Candidate], rng: np.random.Generator, k: int) -> list[Candidate]:
    """A random choice of `k`, one per kind before any kind repeats."""
    order = [cands[i] for i in rng.permutation(len(cands))]
    picked: list[Candidate] = []
    for repeat in (False, True):
        for c in order:
            if len(picked) == k:
                return picked
            if c not in picked and (repeat or c.kind not in {p.kind for p in picked}):
                picked.append(c)
    return picked


def _pick(rng: np.random.Generator, options: tuple[str, ...] | list[str]) -> str:
    return options[int(rng.integers(len(options)))]


def _ask(
    qtype: QueryType, kind: str, rng, templates, answers: tuple[str, ...], about=(), **names: str
) -> Candidate:
    """A candidate worded by one of `templates` (drawn with `rng`), filled in with `names`."""
    return Candidate(qtype, kind, _pick(rng, templates).format(**names), answers, tuple(about))


# --- what the rules read ---------------------------------------------------------------------


def box_distance(box: Box3D, point: np.ndarray) -> float:
    """Distance from a point to an oriented box (0 inside it)."""
    local = (np.asarray(point, float) - np.asarray(box.center)) @ np.asarray(box.rotation)
    half = np.asarray(box.extent) / 2
    return float(np.linalg.norm(local - np.clip(local, -half, half)))


def noun(obj: SceneObject) -> str:
    """What a question calls an object: 'TV' for both kinds of television, 'dining table'."""
    if obj.semantic_class in NOUNS:
        return NOUNS[obj.semantic_class]
    return obj.class_name.removeprefix("round ").removeprefix("square ")


class Facts:
    """The scene as the rules see it: people, relations by subject, rooms and nouns."""

    def __init__(self, record: SceneRecord) -> None:
        self.record = record
        self.humans: list[ScenePerson] = list(record.humans)
        self.objects = {o.id: o for o in record.objects}
        self.human_ids = {h.id for h in self.humans}
        self.rels: dict[str, list[Relation]] = defaultdict(list)
        for r in record.relationships:
            self.rels[r.subject].append(r)
        types = [r.type for r in record.rooms]
        # a room is named only when its type is unique: "the kitchen"
        self.room_names = {r.id: r.type.replace("_", " ") for r in record.rooms if types.count(r.type) == 1}
        doors = {o.id: o.rooms for o in record.openings}
        self.object_rooms = {o.id: doors.get(o.id, [o.room] if o.room else []) for o in record.objects}
        self.rooms_by_position = {h.id: self._room_at(h) for h in self.humans}

    def cls(self, entity_id: str) -> str:
        """Semantic class of a relation target; 'person' for people."""
        return "person" if entity_id in self.human_ids else self.objects[entity_id].semantic_class

    def targets(self, h: ScenePerson, frame: str, cls: str | None = None) -> list[str]:
        return [
            r.object
            for r in self.rels[h.id]
            if r.frame == frame and (cls is None or self.cls(r.object) == cls)
        ]

    def does(self, h: ScenePerson, frame: str, cls: str | None = None) -> bool:
        return bool(self.targets(h, frame, cls))

    def who(self, rule: Callable[[ScenePerson], bool]) -> tuple[str, ...]:
        return tuple(h.id for h in self.humans if rule(h))

    def support_room(self, h: ScenePerson) -> str | None:
        """The room of what the person sits, stands or lies on."""
        obj = self.objects.get(h.support or "")
        return obj.room if obj else None

    def position_rooms(self) -> dict[str, str] | None:
        """Each person's room by position; None when anyone is not clearly inside one room."""
        out = {}
        for h in self.humans:
            x, y = h.box.center[0], h.box.center[1]
            inside = [r.id for r in self.record.rooms if r.contains_xy(x, y)]
            if len(inside) != 1 or not self._room(inside[0]).contains_xy(x, y, ROOM_MARGIN_M):
                return None
            out[h.id] = inside[0]
        return out

    def _room_at(self, h: ScenePerson) -> str | None:
        x, y = h.box.center[0], h.box.center[1]
        return next((r.id for r in self.record.rooms if r.contains_xy(x, y)), None)

    def _room(self, room_id: str):
        return next(r for r in self.record.rooms if r.id == room_id)

    def landmarks(self) -> list[tuple[SceneObject, str]]:
        """Objects a spatial question may name, each with a name that picks it out alone."""
        pool = [
            o
            for o in self.record.objects
            if o.semantic_class not in NOT_LANDMARKS
            and (o.category in ("furniture", "appliance") or o.semantic_class in ("window", "door"))
        ]
        out = []
        for o in pool:
            same = [p for p in pool if noun(p) == noun(o)]
            if len(same) == 1:
                out.append((o, f"the {noun(o)}"))
                continue
            for room in self.object_rooms[o.id]:
                in_room = [p for p in same if room in self.object_rooms[p.id]]
                if room in self.room_names and in_room == [o]:
                    out.append((o, f"the {noun(o)} in the {self.room_names[room]}"))
                    break
        return out


def clear_best(scores: dict[str, float], largest: bool = False) -> str | None:
    """The key with the smallest (or largest) score if it clearly beats the runner-up."""
    if len(scores) < 2:
        return None
    ranked = sorted(scores, key=scores.get, reverse=largest)
    best, runner = scores[ranked[0]], scores[ranked[1]]
    near, far = (runner, best) if largest else (best, runner)
    return ranked[0] if far - near >= MARGIN_M and far >= MARGIN_RATIO * near else None


# --- spatial ---------------------------------------------------------------------------------

CLOSEST = ("Who is the closest to {obj}?", "Who is nearest to {obj}?", "Which person is closest to {obj}?")
NEXT_TO = (
    "Who is next to {obj}?",
    "Who is right beside {obj}?",
    "Who is beside {obj}?",
)
FARTHEST = (
    "Who is the farthest from {obj}?",
    "Who is furthest away from {obj}?",
    "Which person is farthest from {obj}?",
)
POSTURE_NEAREST = (
    "Who is {posture} nearest {obj}?",
    "Of the people {posture}, who is closest to {obj}?",
    "Which {posture} person is nearest to {obj}?",
)
PAIR = (
    "Which two people are closest to each other?",
    "Which pair of people is closest together?",
    "Which two people are nearest to one another?",
)
IN_ROOM = ("Who is in the {room}?", "Which people are in the {room}?", "Who can be found in the {room}?")


def _spatial(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    out = []
    centres = {h.id: np.asarray(h.box.center) for h in f.humans}
    postures = {h.id: h.state.posture for h in f.humans}
    for obj, name in f.landmarks():
        d = {hid: box_distance(obj.box, c) for hid, c in centres.items()}
        # "closest" only when the winner shares the object's room: not through a wall
        if (best := clear_best(d)) and f.rooms_by_position[best] in f.object_rooms[obj.id]:
            out.append(_ask("spatial", "closest", rng, CLOSEST, (best,), (obj.id,), obj=name))
            if d[best] <= NEXT_TO_M:
                out.append(_ask("spatial", "next_to", rng, NEXT_TO, (best,), (obj.id,), obj=name))
        if far := clear_best(d, largest=True):
            out.append(_ask("spatial", "farthest", rng, FARTHEST, (far,), (obj.id,), obj=name))
        for posture in ("sitting", "standing", "lying"):
            some = {hid: v for hid, v in d.items() if postures[hid] == posture}
            if (best := clear_best(some)) and f.rooms_by_position[best] in f.object_rooms[obj.id]:
                about = (obj.id, posture)
                out.append(
                    _ask(
                        "spatial",
                        "posture_nearest",
                        rng,
                        POSTURE_NEAREST,
                        (best,),
                        about,
                        obj=name,
                        posture=posture,
                    )
                )
    out += _closest_pair(f, centres, rng)
    out += _in_room(f, rng)
    return out


def _in_room(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    rooms = f.position_rooms()
    if rooms is None:
        return []
    out = []
    for room_id, room_name in f.room_names.items():
        inside = tuple(h.id for h in f.humans if rooms[h.id] == room_id)
        if 1 <= len(inside) <= 2:
            out.append(_ask("spatial", "in_room", rng, IN_ROOM, inside, (room_id,), room=room_name))
    return out


def _closest_pair(f: Facts, centres: dict[str, np.ndarray], rng: np.random.Generator) -> list[Candidate]:
    ids = [h.id for h in f.humans]
    pairs = {
        f"{a}|{b}": float(np.linalg.norm(centres[a] - centres[b]))
        for i, a in enumerate(ids)
        for b in ids[i + 1 :]
    }
    best = clear_best(pairs)
    return [Candidate("spatial", "closest_pair", _pick(rng, PAIR), tuple(best.split("|")))] if best else []


# --- activity --------------------------------------------------------------------------------

ACTIVITY: dict[str, tuple[Callable[[Facts, ScenePerson], bool], tuple[str, ...]]] = {
    "watch_tv": (
        lambda f, h: f.does(h, "SEE", "tv"),
        ("Who is watching TV?", "Who is watching the television?", "Which person is looking at a TV screen?"),
    ),
    "watch_tv_bed": (
        lambda f, h: f.does(h, "SEE", "tv") and f.does(h, "LIE", "bed"),
        (
            "Who is watching TV on the bed?",
            "Who is lying in bed watching TV?",
            "Who is watching television from bed?",
        ),
    ),
    "watch_tv_sofa": (
        lambda f, h: f.does(h, "SEE", "tv") and f.does(h, "SIT", "sofa"),
        (
            "Who is watching TV on the sofa?",
            "Who is sitting on the sofa watching TV?",
            "Who is watching TV from the couch?",
        ),
    ),
    "cook": (
        lambda f, h: f.does(h, "COOK"),
        ("Who is cooking?", "Who is preparing food?", "Who is at the stove cooking?"),
    ),
    "read": (
        lambda f, h: f.does(h, "READ"),
        ("Who is reading?", "Who is reading a book?", "Which person is reading?"),
    ),
    "laptop": (
        lambda f, h: f.does(h, "USE", "laptop"),
        ("Who is using a laptop?", "Who is working on the laptop?", "Who is typing on a laptop?"),
    ),
    "phone": (
        lambda f, h: f.does(h, "USE", "phone"),
        ("Who is using a phone?", "Who is looking at their phone?", "Who is busy with their smartphone?"),
    ),
    "lie_bed": (
        lambda f, h: f.does(h, "LIE", "bed"),
        ("Who is lying in bed?", "Who is lying on the bed?", "Who is in bed?"),
    ),
    "sit_sofa": (
        lambda f, h: f.does(h, "SIT", "sofa"),
        (
            "Who is sitting on the sofa?",
            "Who is seated on the couch?",
            "Which person is sitting on the sofa?",
        ),
    ),
    "rest": (
        lambda f, h: f.does(h, "REST"),
        ("Who is resting?", "Who is relaxing?", "Who is taking it easy?"),
    ),
    "window": (
        lambda f, h: f.does(h, "SEE", "window"),
        (
            "Who is looking out of the window?",
            "Who is gazing out of a window?",
            "Who is staring through the window?",
        ),
    ),
    "speak": (
        lambda f, h: f.does(h, "SPEAK", "person"),
        (
            "Who is talking to someone?",
            "Who is speaking to another person?",
            "Which person is talking to somebody?",
        ),
    ),
    "wave": (
        lambda f, h: f.does(h, "INTERACT", "person"),
        ("Who is waving at someone?", "Who is greeting another person?", "Who is waving to somebody?"),
    ),
}
TOWARD: dict[str, tuple[str, ...]] = {  # "Who does FRAME to {person}?"
    "LISTEN": (
        "Who is listening to {person}?",
        "Who is paying attention to {person}?",
        "Whose attention is on {person}?",
    ),
    "SPEAK": ("Who is talking to {person}?", "Who is speaking to {person}?", "Who is addressing {person}?"),
    "SEE": ("Who is watching {person}?", "Who is looking at {person}?", "Who has their eyes on {person}?"),
    "INTERACT": ("Who is waving at {person}?", "Who is greeting {person}?", "Who is waving to {person}?"),
}
SPOKEN_TO = ("Who is {person} talking to?", "Whom is {person} speaking to?", "Who is {person} addressing?")
POSTURE_ROOM = {
    "SIT": (
        "Who is sitting in the {room}?",
        "Who is seated in the {room}?",
        "Which person is sitting down in the {room}?",
    ),
    "STAND": (
        "Who is standing in the {room}?",
        "Who is on their feet in the {room}?",
        "Which person stands in the {room}?",
    ),
    "LIE": (
        "Who is lying down in the {room}?",
        "Who is lying in the {room}?",
        "Which person is lying down in the {room}?",
    ),
}
FAR_TALK = (
    "Which two people are talking across the room?",
    "Which two people are having a conversation from a distance?",
    "Which pair of people are talking to each other from far apart?",
)
PAIR_TALK = (
    "Which two people are talking with each other?",
    "Which two people are having a conversation?",
    "Which pair of people is chatting?",
)


def _activity(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    out = []
    for kind, (rule, texts) in ACTIVITY.items():
        if answers := f.who(lambda h, rule=rule: rule(f, h)):
            out.append(Candidate("activity", kind, _pick(rng, texts), answers))
    out += _toward(f, rng)
    for frame, texts in POSTURE_ROOM.items():
        for room_id, room_name in f.room_names.items():
            answers = f.who(lambda h, frame=frame, r=room_id: f.does(h, frame) and f.support_room(h) == r)
            if answers:
                text = _pick(rng, texts).format(room=room_name)
                out.append(Candidate("activity", "posture_room", text, answers, (frame, room_id)))
    if len(far := _far_talkers(f)) == 1:
        out.append(Candidate("activity", "far_talk", _pick(rng, FAR_TALK), far[0]))
    groups = social_groups(f)
    talking = [g for g in groups if any(f.does(f.record.entity(h), "SPEAK", "person") for h in g)]
    if len(talking) == 1 and len(talking[0]) == 2:
        out.append(Candidate("activity", "pair_talk", _pick(rng, PAIR_TALK), talking[0]))
    return out


def _toward(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    """Questions about what people do to a person, who is named by what they alone do."""
    out = []
    for target in f.humans:
        for frame, texts in TOWARD.items():
            answers = f.who(lambda h, fr=frame, t=target.id: t in f.targets(h, fr))
            names = person_descriptions(f, target, exclude=frame)
            if answers and names:
                text = _pick(rng, texts).format(person=_pick(rng, names))
                out.append(Candidate("activity", f"toward_{frame.lower()}", text, answers, (target.id,)))
        spoken = tuple(t for t in f.targets(target, "SPEAK", "person"))
        names = person_descriptions(f, target, exclude="SPEAK")
        if spoken and names:
            text = _pick(rng, SPOKEN_TO).format(person=_pick(rng, names))
            out.append(Candidate("activity", "spoken_to", text, spoken, (target.id,)))
    return out


DESCRIPTIONS: tuple[tuple[str, str, str | None], ...] = (  # (phrase, frame, target class)
    ("the person cooking", "COOK", None),
    ("the person reading", "READ", None),
    ("the person on the phone", "USE", "phone"),
    ("the person using the laptop", "USE", "laptop"),
    ("the person looking out of the window", "SEE", "window"),
    ("the person watching TV", "SEE", "tv"),
    ("the person lying in bed", "LIE", "bed"),
    ("the person on the sofa", "SIT", "sofa"),
    ("the person in the armchair", "SIT", "armchair"),
    ("the speaker", "SPEAK", "person"),
    ("the person waving", "INTERACT", "person"),
)
POSTURE_WORDS = {"SIT": "sitting", "STAND": "standing", "LIE": "lying"}


def person_descriptions(f: Facts, target: ScenePerson, exclude: str = "") -> list[str]:
    """Phrases that pick out `target` alone among the people, none using the frame `exclude`."""
    out = []
    for phrase, frame, cls in DESCRIPTIONS:
        if frame != exclude and f.who(lambda h, fr=frame, c=cls: f.does(h, fr, c)) == (target.id,):
            out.append(phrase)
    room = f.support_room(target)
    for frame, word in POSTURE_WORDS.items():
        alone = f.who(lambda h, fr=frame: f.does(h, fr) and f.support_room(h) == room) == (target.id,)
        if frame != exclude and room in f.room_names and alone:
            out.append(f"the person {word} in the {f.room_names[room]}")
    return out


def social_groups(f: Facts) -> list[tuple[str, ...]]:
    """People linked by talking, listening, waving or looking at each other (connected components)."""
    parent = {h.id: h.id for h in f.humans}

    def root(x: str) -> str:
        while parent[x] != x:
            x = parent[x]
        return x

    for h in f.humans:
        for r in f.rels[h.id]:
            if r.frame in SOCIAL_FRAMES and r.object in parent:
                parent[root(r.object)] = root(h.id)
    groups: dict[str, list[str]] = defaultdict(list)
    for h in f.humans:
        groups[root(h.id)].append(h.id)
    return [tuple(g) for g in groups.values() if len(g) > 1]


def _far_talkers(f: Facts) -> list[tuple[str, ...]]:
    """(speaker, listener) of each remote SPEAK edge between two people."""
    order = [h.id for h in f.humans]
    pairs = {
        tuple(sorted((r.subject, r.object), key=order.index))
        for h in f.humans
        for r in f.rels[h.id]
        if r.frame == "SPEAK" and r.kind == "remote" and r.object in f.human_ids
    }
    return sorted(pairs)


# --- functional ------------------------------------------------------------------------------

FUNCTIONAL: dict[str, tuple[str, ...]] = {
    "hungry": (
        "Who is likely to want to eat some food?",
        "Who is probably waiting for a meal?",
        "Who will most likely want to be served food soon?",
    ),
    "not_disturb": (
        "Who should the robot not disturb?",
        "Whom should the robot avoid interrupting right now?",
        "Who would not want the robot to interrupt them at the moment?",
    ),
    "not_between": (
        "Which two people should the robot not walk between?",
        "Between which two people should the robot avoid passing?",
        "Which pair of people would the robot interrupt by driving between them?",
    ),
    "reading_light": (
        "Who might need the lights on to keep reading?",
        "Who would want a lamp switched on to see their book?",
        "Whom would the robot help by turning on a reading light?",
    ),
    "tv_view": (
        "Whom should the robot avoid walking in front of while the TV is on?",
        "Whose view of the TV would the robot block by crossing in front of the screen?",
        "Who would be annoyed if the robot stopped in front of the television?",
    ),
    "charger": (
        "Who would want a charger for their device?",
        "Whose device might need charging soon?",
        "Who could use a power bank right now?",
    ),
    "drink_in_bed": (
        "Who may want a drink brought to bed?",
        "Who might like a glass of water brought to their bed?",
        "Who would appreciate breakfast in bed?",
    ),
    "kitchen_help": (
        "Who might need help in the kitchen?",
        "Who would appreciate the robot fetching ingredients?",
        "Who might want an extra pair of hands at the stove?",
    ),
    "weather": (
        "Who could tell the robot what the weather is like outside?",
        "Who would notice first if it started raining?",
        "Who is best placed to see someone coming up to the house?",
    ),
    "closer_talk": (
        "Which two people would find it easier to talk if they were closer together?",
        "Which two people are probably raising their voices to hear each other?",
        "Which pair might want the robot to carry messages between them?",
    ),
}


def _functional(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    out = []
    for kind, answers in functional_answers(f).items():
        if answers:
            out.append(Candidate("functional", kind, _pick(rng, FUNCTIONAL[kind]), answers))
    return out


def functional_answers(f: Facts) -> dict[str, tuple[str, ...]]:
    """Each functional kind's answer in this scene; empty where its rule does not settle one."""
    cooks = f.who(lambda h: f.does(h, "COOK"))
    # busy with something of their own that one should not interrupt either
    absorbed = f.who(
        lambda h: f.does(h, "READ") or f.does(h, "USE") or f.does(h, "COOK") or f.does(h, "SEE", "tv")
    )
    groups = social_groups(f)
    single_pair = groups[0] if len(groups) == 1 and len(groups[0]) == 2 else ()
    talking = bool(single_pair) and any(f.does(f.record.entity(h), "SPEAK", "person") for h in single_pair)
    far = _far_talkers(f)
    return {
        # sitting and watching someone cook: waiting to eat
        "hungry": f.who(
            lambda h: f.does(h, "SIT") and any(t in cooks for t in f.targets(h, "SEE", "person"))
        ),
        # the only conversation, with nobody else absorbed in something
        "not_disturb": single_pair if talking and not absorbed else (),
        "not_between": single_pair,
        "reading_light": f.who(lambda h: f.does(h, "READ")),
        "tv_view": f.who(lambda h: f.does(h, "SEE", "tv")),
        "charger": f.who(lambda h: f.does(h, "USE", "phone") or f.does(h, "USE", "laptop")),
        "drink_in_bed": f.who(lambda h: f.does(h, "LIE", "bed")),
        "kitchen_help": cooks,
        "weather": f.who(lambda h: f.does(h, "SEE", "window")),
        "closer_talk": far[0] if len(far) == 1 else (),
    }
