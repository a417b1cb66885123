"""Spatial queries: people and objects by position ("Who is the closest to the TV?")."""

from __future__ import annotations

import numpy as np

from synth.home.ground_truth_queries.candidates import Candidate, ask, pick
from synth.home.ground_truth_queries.facts import Facts, box_distance, clear_best

NEXT_TO_M = 1.0  # "next to": within this distance of the object's box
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


def spatial_candidates(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    out = []
    centres = {h.id: np.asarray(h.box.center) for h in f.humans}
    postures = {h.id: h.state.posture for h in f.humans}
    for obj, name in f.landmarks():
        d = {hid: box_distance(obj.box, c) for hid, c in centres.items()}
        # "closest" only when the winner shares the object's room: not through a wall
        if (best := clear_best(d)) and f.rooms_by_position[best] in f.object_rooms[obj.id]:
            out.append(ask("spatial", "closest", rng, CLOSEST, (best,), (obj.id,), obj=name))
            if d[best] <= NEXT_TO_M:
                out.append(ask("spatial", "next_to", rng, NEXT_TO, (best,), (obj.id,), obj=name))
        if far := clear_best(d, largest=True):
            out.append(ask("spatial", "farthest", rng, FARTHEST, (far,), (obj.id,), obj=name))
        for posture in ("sitting", "standing", "lying"):
            some = {hid: v for hid, v in d.items() if postures[hid] == posture}
            if (best := clear_best(some)) and f.rooms_by_position[best] in f.object_rooms[obj.id]:
                about = (obj.id, posture)
                out.append(
                    ask(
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
            out.append(ask("spatial", "in_room", rng, IN_ROOM, inside, (room_id,), room=room_name))
    return out


def _closest_pair(f: Facts, centres: dict[str, np.ndarray], rng: np.random.Generator) -> list[Candidate]:
    ids = [h.id for h in f.humans]
    pairs = {
        f"{a}|{b}": float(np.linalg.norm(centres[a] - centres[b]))
        for i, a in enumerate(ids)
        for b in ids[i + 1 :]
    }
    best = clear_best(pairs)
    return [Candidate("spatial", "closest_pair", pick(rng, PAIR), tuple(best.split("|")))] if best else []
