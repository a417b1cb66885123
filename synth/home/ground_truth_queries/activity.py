"""Activity queries: the ground-truth relations, with spatial context ("Who is watching TV on the
sofa?"); and the descriptions and social groups the other rules read."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable

import numpy as np

from s3dsg.scene import ScenePerson
from synth.home.ground_truth_queries.candidates import Candidate, pick
from synth.home.ground_truth_queries.facts import Facts

SOCIAL_FRAMES = {"SPEAK", "LISTEN", "INTERACT", "SEE"}  # between two people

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


def activity_candidates(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    out = []
    for kind, (rule, texts) in ACTIVITY.items():
        if answers := f.who(lambda h, rule=rule: rule(f, h)):
            out.append(Candidate("activity", kind, pick(rng, texts), answers))
    out += _toward(f, rng)
    for frame, texts in POSTURE_ROOM.items():
        for room_id, room_name in f.room_names.items():
            answers = f.who(lambda h, frame=frame, r=room_id: f.does(h, frame) and f.support_room(h) == r)
            if answers:
                text = pick(rng, texts).format(room=room_name)
                out.append(Candidate("activity", "posture_room", text, answers, (frame, room_id)))
    if len(far := far_talkers(f)) == 1:
        out.append(Candidate("activity", "far_talk", pick(rng, FAR_TALK), far[0]))
    groups = social_groups(f)
    talking = [g for g in groups if any(f.does(f.record.entity(h), "SPEAK", "person") for h in g)]
    if len(talking) == 1 and len(talking[0]) == 2:
        out.append(Candidate("activity", "pair_talk", pick(rng, PAIR_TALK), talking[0]))
    return out


def _toward(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    """Questions about what people do to a person, who is named by what they alone do."""
    out = []
    for target in f.humans:
        for frame, texts in TOWARD.items():
            answers = f.who(lambda h, fr=frame, t=target.id: t in f.targets(h, fr))
            names = person_descriptions(f, target, exclude=frame)
            if answers and names:
                text = pick(rng, texts).format(person=pick(rng, names))
                out.append(Candidate("activity", f"toward_{frame.lower()}", text, answers, (target.id,)))
        spoken = tuple(t for t in f.targets(target, "SPEAK", "person"))
        names = person_descriptions(f, target, exclude="SPEAK")
        if spoken and names:
            text = pick(rng, SPOKEN_TO).format(person=pick(rng, names))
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


def far_talkers(f: Facts) -> list[tuple[str, ...]]:
    """(speaker, listener) of each remote SPEAK edge between two people."""
    order = [h.id for h in f.humans]
    pairs = {
        tuple(sorted((r.subject, r.object), key=order.index))
        for h in f.humans
        for r in f.rels[h.id]
        if r.frame == "SPEAK" and r.kind == "remote" and r.object in f.human_ids
    }
    return sorted(pairs)
