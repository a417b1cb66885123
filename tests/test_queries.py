"""Social scene understanding queries: answers are people, unique, recomputed independently here."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from s3dsg.queries import QueriesFile
from s3dsg.scene import SceneRecord
from synth.config import load_config
from synth.home.compose import compose
from synth.home.ground_truth_queries import candidate_queries, make_queries
from synth.home.ground_truth_queries.candidates import Candidate
from synth.home.ground_truth_queries.facts import MARGIN_M, MARGIN_RATIO, clear_best
from synth.home.ground_truth_queries.spatial import NEXT_TO_M

# Reading, talking + cooking, TV + calling: the scenarios asked for by name (people.required_scenarios)
# so that the scenes keep them whatever else scenario drawing changes.
SCENES = (
    ("tiny", 1, ["reading_in_armchair"]),
    ("small", 3, ["conversation", "cooking_and_waiting"]),
    ("small", 5, ["tv_on_sofa", "calling_across"]),
)


@pytest.fixture(scope="module")
def records() -> list[SceneRecord]:
    from synth.config import SynthConfig

    out = []
    for preset, seed, scenarios in SCENES:
        data = load_config(preset).model_dump()
        data["people"]["required_scenarios"] = scenarios
        out.append(compose(SynthConfig.model_validate(data), seed).record)
    return out


# --- an independent reading of the rules ------------------------------------------------------


def box_distance(box, point) -> float:
    """Point to oriented box, through the inverse rotation and the per-axis overshoot."""
    local = np.linalg.inv(np.asarray(box.rotation)) @ (np.asarray(point) - np.asarray(box.center))
    over = np.maximum(np.abs(local) - np.asarray(box.extent) / 2, 0.0)
    return float(np.sqrt((over**2).sum()))


def clearly(best: float, runner: float) -> bool:
    near, far = sorted((best, runner))
    return far - near >= MARGIN_M and far >= MARGIN_RATIO * near


def room_at(record: SceneRecord, point) -> str | None:
    return next((r.id for r in record.rooms if r.contains_xy(point[0], point[1])), None)


def object_rooms(record: SceneRecord, obj) -> set[str]:
    for o in record.openings:
        if o.id == obj.id:
            return set(o.rooms)
    return {obj.room}


def check_spatial(record: SceneRecord, c: Candidate) -> None:
    centre = {h.id: np.asarray(h.box.center) for h in record.humans}
    if c.kind == "closest_pair":
        ids = list(centre)
        pairs = sorted(
            (float(np.linalg.norm(centre[a] - centre[b])), (a, b))
            for i, a in enumerate(ids)
            for b in ids[i + 1 :]
        )
        assert pairs[0][1] == c.answers and clearly(pairs[0][0], pairs[1][0])
        return
    if c.kind == "in_room":
        rooms = {hid: [r.id for r in record.rooms if r.contains_xy(p[0], p[1])] for hid, p in centre.items()}
        assert all(len(v) == 1 for v in rooms.values())
        assert c.answers == tuple(hid for hid, v in rooms.items() if v == [c.about[0]])
        return
    obj = record.entity(c.about[0])
    people = [h for h in record.humans if c.kind != "posture_nearest" or h.state.posture == c.about[1]]
    ranked = sorted(people, key=lambda h: box_distance(obj.box, centre[h.id]), reverse=c.kind == "farthest")
    d = [box_distance(obj.box, centre[h.id]) for h in ranked]
    assert len(ranked) >= 2 and c.answers == (ranked[0].id,), c.text
    assert clearly(d[0], d[1]), (c.text, d[:2])
    if c.kind != "farthest":  # a winner behind a wall is no answer to "closest"
        assert room_at(record, centre[ranked[0].id]) in object_rooms(record, obj)
    if c.kind == "next_to":
        assert d[0] <= NEXT_TO_M
    check_object_named_uniquely(record, obj, c.text)


def check_object_named_uniquely(record: SceneRecord, obj, text: str) -> None:
    """No other object of the same kind shares the scene (or, when the text names one, the room)."""
    same = [
        o
        for o in record.objects
        if o.semantic_class == obj.semantic_class
        and o.category != "small_object"
        and (obj.semantic_class != "table" or o.class_name == obj.class_name)
    ]
    if " in the " in text:
        room = next(r for r in record.rooms if f"in the {r.type.replace('_', ' ')}" in text)
        same = [o for o in same if room.id in object_rooms(record, o)]
        assert room.id in object_rooms(record, obj)
    assert same == [obj], text


def targets(record: SceneRecord, hid: str, frame: str, cls: str | None = None) -> list[str]:
    humans = {h.id for h in record.humans}

    def cls_of(eid: str) -> str:
        return "person" if eid in humans else record.entity(eid).semantic_class

    return [
        r.object
        for r in record.relationships
        if r.subject == hid and r.frame == frame and (cls is None or cls_of(r.object) == cls)
    ]


def expected(record: SceneRecord, c: Candidate) -> tuple[str, ...]:
    """The answer of activity and functional kinds, from the relations alone."""

    def who(rule) -> tuple[str, ...]:
        return tuple(h.id for h in record.humans if rule(h.id))

    def does(frame: str, cls: str | None = None):
        return lambda h: bool(targets(record, h, frame, cls))

    cooks = who(does("COOK"))
    simple = {
        "watch_tv": does("SEE", "tv"),
        "watch_tv_bed": lambda h: does("SEE", "tv")(h) and does("LIE", "bed")(h),
        "watch_tv_sofa": lambda h: does("SEE", "tv")(h) and does("SIT", "sofa")(h),
        "cook": does("COOK"),
        "read": does("READ"),
        "laptop": does("USE", "laptop"),
        "phone": does("USE", "phone"),
        "lie_bed": does("LIE", "bed"),
        "sit_sofa": does("SIT", "sofa"),
        "rest": does("REST"),
        "window": does("SEE", "window"),
        "speak": does("SPEAK", "person"),
        "wave": does("INTERACT", "person"),
        "hungry": lambda h: does("SIT")(h) and any(t in cooks for t in targets(record, h, "SEE")),
        "reading_light": does("READ"),
        "tv_view": does("SEE", "tv"),
        "charger": lambda h: does("USE", "phone")(h) or does("USE", "laptop")(h),
        "drink_in_bed": does("LIE", "bed"),
        "kitchen_help": does("COOK"),
        "weather": does("SEE", "window"),
    }
    if c.kind in simple:
        return who(simple[c.kind])
    if c.kind.startswith("toward_"):
        return who(lambda h: c.about[0] in targets(record, h, c.kind.removeprefix("toward_").upper()))
    if c.kind == "spoken_to":
        return tuple(targets(record, c.about[0], "SPEAK", "person"))
    if c.kind == "posture_room":
        frame, room = c.about
        return who(lambda h: does(frame)(h) and record.entity(record.entity(h).support).room == room)
    if c.kind in ("far_talk", "closer_talk"):
        far = [r for r in record.relationships if r.frame == "SPEAK" and r.kind == "remote"]
        assert len(far) == 1
        return tuple(sorted((far[0].subject, far[0].object)))
    if c.kind in ("pair_talk", "not_disturb", "not_between"):
        return pair_in_contact(record, c)
    raise AssertionError(f"no check for kind {c.kind}")


def pair_in_contact(record: SceneRecord, c: Candidate) -> tuple[str, ...]:
    """The two answers are the only people linked to anyone by talking (or, for not_between, by
    talking, listening, waving or looking)."""
    humans = {h.id for h in record.humans}
    frames = {"SPEAK", "LISTEN"} if c.kind != "not_between" else {"SPEAK", "LISTEN", "INTERACT", "SEE"}
    linked = {
        x
        for r in record.relationships
        if r.frame in frames and r.object in humans and r.subject in humans
        for x in (r.subject, r.object)
    }
    assert linked == set(c.answers)
    if c.kind == "not_disturb":
        for h in humans - linked:
            assert not any(targets(record, h, f) for f in ("READ", "USE", "COOK")), h
            assert not targets(record, h, "SEE", "tv"), h
    return c.answers


# --- tests --------------------------------------------------------------------------------------


def test_answers_are_people_and_ids_are_stable(records) -> None:
    for record in records:
        queries = make_queries(record, np.random.default_rng(0))
        humans = {h.id for h in record.humans}
        assert queries.scene_id == record.scene_id
        assert [q.id for q in queries.queries] == [f"q{i:03d}" for i in range(len(queries.queries))]
        for q in queries.queries:
            assert 1 <= len(q.answers) <= 2 and set(q.answers) <= humans, q
        QueriesFile.model_validate_json(queries.model_dump_json())  # round-trips through the schema


def test_every_answer_is_the_unique_correct_one(records) -> None:
    kinds = Counter()
    for record in records:
        for c in candidate_queries(record, np.random.default_rng(1)):
            kinds[c.kind] += 1
            if c.type == "spatial":
                check_spatial(record, c)
            else:
                assert c.answers == expected(record, c), c
    assert {"closest", "closest_pair", "toward_listen", "hungry", "tv_view", "reading_light"} <= set(kinds)


def test_no_duplicate_texts_and_per_type_limit(records) -> None:
    for record in records:
        for limit in (1, 4):
            queries = make_queries(record, np.random.default_rng(2), max_per_type=limit).queries
            texts = [q.text.lower() for q in queries]
            assert len(texts) == len(set(texts))
            assert max(Counter(q.type for q in queries).values()) <= limit


def test_all_three_types_appear(records) -> None:
    types = {q.type for record in records for q in make_queries(record, np.random.default_rng(3)).queries}
    assert types == {"spatial", "activity", "functional"}


def test_same_rng_seed_same_queries(records) -> None:
    for record in records:
        a = make_queries(record, np.random.default_rng(7))
        b = make_queries(record, np.random.default_rng(7))
        assert a.model_dump() == b.model_dump()


def test_wording_and_choice_vary_with_the_seed(records) -> None:
    record = records[1]
    runs = [tuple(q.text for q in make_queries(record, np.random.default_rng(s)).queries) for s in range(6)]
    assert len(set(runs)) > 1
    # the same rule worded differently: one kind, several texts
    by_kind: dict[str, set[str]] = {}
    for s in range(6):
        for c in candidate_queries(record, np.random.default_rng(s)):
            by_kind.setdefault(c.kind, set()).add(c.text)
    assert any(len(texts) > 1 for texts in by_kind.values())


def test_clear_margin_rule() -> None:
    assert clear_best({"a": 1.0, "b": 1.6, "c": 3.0}) == "a"
    assert clear_best({"a": 1.0, "b": 1.4}) is None  # 0.4 m apart
    assert clear_best({"a": 0.1, "b": 0.2}) is None  # twice as far, but only 10 cm
    assert clear_best({"a": 4.0, "b": 4.6}) is None  # 0.6 m, but only 15 % farther
    assert clear_best({"a": 1.0, "b": 3.0}, largest=True) == "b"
    assert clear_best({"a": 1.0}) is None  # no runner-up to beat


def test_equidistant_people_get_no_closest_question(records) -> None:
    record = records[0]
    # move everyone onto one spot: every person-object distance ties
    spot = record.humans[0].box
    humans = [h.model_copy(update={"box": spot}) for h in record.humans]
    tied = record.model_copy(update={"humans": humans})
    kinds = {c.kind for c in candidate_queries(tied, np.random.default_rng(0))}
    assert not kinds & {"closest", "next_to", "farthest", "closest_pair"}
