"""Scenario coverage: batch plans, the new scenarios, and the coverage figures of records and datasets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from dataset_fixture import make_dataset

from s3dsg.frames.inventory import BENCHMARK_FRAMES
from s3dsg.relations import Relation
from synth.batch.scene_plans import plan_batch, scene_seed
from synth.checks.coverage import CoverageTargets, coverage_stats, covisible, read_dataset
from synth.config import SynthConfig, load_config


def _config(rooms: list[str], people: tuple[int, int], **people_extra) -> SynthConfig:
    base = load_config("tiny").model_dump()
    base["home"]["rooms"] = rooms
    base["people"] = {"min": people[0], "max": people[1], **people_extra}
    base["camera"]["frames"] = 8
    return SynthConfig.model_validate(base)


# -- plans ---------------------------------------------------------------------------------


def test_plan_batch_shares_the_frames_out_and_is_deterministic() -> None:
    config = load_config("benchmark")
    assert config.people.required_frames == [] and config.people.required_scenarios == []
    plans = plan_batch(config, 8, 0)
    assert plans == plan_batch(config, 8, 0)
    assert [p.index for p in plans] == list(range(8))
    assert [p.seed for p in plans] == [scene_seed(0, i) for i in range(8)]
    assert len({p.seed for p in plans}) == 8
    assert {p.seed for p in plan_batch(config, 8, 1)}.isdisjoint({p.seed for p in plans})
    asked = [f for p in plans for f in p.config.people.required_frames]
    assert all(asked.count(f) >= 4 for f in BENCHMARK_FRAMES)  # 3 and a spare of each frame
    counts = [len(p.config.people.required_frames) for p in plans]
    assert max(counts) - min(counts) <= 1  # spread evenly
    assert all(p.config.people.required_scenarios == ["talking_across_rooms"] for p in plans)
    # Everything else is the preset's; each plan's config stands alone as a valid config.
    for p in plans:
        assert p.config.home == config.home and p.config.camera == config.camera
        assert SynthConfig.model_validate(p.config.model_dump()) == p.config


def test_plan_batch_keeps_what_the_config_requires_and_asks_only_for_frames_its_rooms_give() -> None:
    config = _config(["living_room", "kitchen"], (2, 4), required_scenarios=["greeting"])
    for p in plan_batch(config, 3, 5):
        assert p.config.people.required_scenarios == ["greeting", "talking_across_rooms"]
        assert "LIE" not in p.config.people.required_frames  # no bed without a bedroom
    one_room = _config(["kitchen"], (1, 3))
    assert all(p.config.people.required_scenarios == [] for p in plan_batch(one_room, 2, 0))
    with pytest.raises(ValueError):
        plan_batch(config, 0, 0)


def test_bad_requirements_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="unknown scenario 'dancing'"):
        _config(["kitchen"], (1, 3), required_scenarios=["dancing"])
    with pytest.raises(ValueError, match="no scenario gives the frame 'FLY'"):
        _config(["kitchen"], (1, 3), required_frames=["FLY"])


# -- the figures ---------------------------------------------------------------------------


def test_coverage_stats_counts_frames_shares_and_never_covisible(tmp_path: Path) -> None:
    root = make_dataset(tmp_path / "d")
    record, visible = read_dataset(root)
    assert visible is not None and len(visible) == 4
    ids = {e.id: e.instance_id for e in (*record.objects, *record.humans)}
    person, table = ids["person_1"], ids["table_1"]
    stats = coverage_stats(root)
    assert stats.scenes == 1 and stats.people == 1 and stats.relations == 2
    assert stats.frames["SIT"] == 1 and stats.frames["SEE"] == 1 and stats.frames["LIE"] == 0
    assert list(stats.frames)[: len(BENCHMARK_FRAMES)] == list(BENCHMARK_FRAMES)
    assert stats.relations_per_person == 2.0 and stats.remote == 1 and stats.remote_share == 0.5
    both = covisible(visible, person, table)
    assert stats.never_covisible == (0 if both else 1) and stats.rendered_scenes == 1
    # The same record with frames that never show the two together: the remote one counts.
    apart = [frozenset({person}), frozenset({table}), frozenset()]
    two = coverage_stats([(record, apart), (record, None), record])
    assert two.scenes == 3 and two.relations == 6 and two.remote == 3
    assert two.rendered_scenes == 1 and two.never_covisible == 1 and two.never_covisible_share == 1.0
    together = coverage_stats([(record, [frozenset({person, table})])])
    assert together.never_covisible == 0 and together.never_covisible_share == 0.0
    missed = two.shortfalls()
    assert "LIE: 0 < 3" in missed and any("relations per person" in m for m in missed)
    assert not any("never co-visible" in m for m in missed)
    assert coverage_stats([record]).never_covisible is None
    assert two.shortfalls(CoverageTargets(min_per_frame=0, min_relations_per_person=2.0)) == []


def test_validate_prints_the_coverage(tmp_path: Path) -> None:
    from synth.checks.dataset_contract import figure_lines

    lines = figure_lines(make_dataset(tmp_path / "d"))
    coverage = [line for line in lines if line.startswith("coverage:")]
    assert any("1 people, 2 relations (2.00 per person)" in line for line in coverage)
    assert any("remote 1 (50% of relations)" in line for line in coverage)
    assert any("never co-visible" in line for line in coverage)


# -- composed homes ------------------------------------------------------------------------


def _check_relations(record) -> None:
    """Every person has one support relation and something else; kinds follow the shared rule."""
    from s3dsg.relations import SUPPORT_FRAMES, relation_kind

    heads = {h.id: np.asarray(h.state.head_position) for h in record.humans}
    for h in record.humans:
        mine = [r for r in record.relationships if r.subject == h.id]
        assert sum(r.frame in SUPPORT_FRAMES for r in mine) == 1, h.id
        assert len(mine) >= 2, h.id
    for r in record.relationships:
        record.entity(r.object)  # the target exists
        if r.object in heads:
            distance = float(np.linalg.norm(heads[r.object] - heads[r.subject]))
            assert r.kind == relation_kind(r.frame, distance), r


def _relation(record, subject: str, frame: str) -> Relation:
    return next(r for r in record.relationships if r.subject == subject and r.frame == frame)


@pytest.fixture(scope="module")
def new_scenarios():
    """Homes asked for the new scenarios: (record, {scenario: its people})."""
    from synth.home.compose import compose

    rooms = ["living_room", "kitchen", "bedroom"]
    asks = [
        (["talking_across_rooms", "visiting_in_bed", "handing_over"], (1, 6), 4),
        (["napping_in_bed"], (1, 1), 1),
    ]
    out = []
    for names, people, seed in asks:
        record = compose(_config(rooms, people, required_scenarios=names), seed).record
        out.append((record, {n: [h for h in record.humans if h.scenario == n] for n in names}))
    return out


def test_new_scenarios_place_valid_people(new_scenarios) -> None:
    (home, groups), (bedroom, napping) = new_scenarios
    for record in (home, bedroom):
        _check_relations(record)
    assert all(groups.values()) and napping["napping_in_bed"], (groups, napping)

    caller, other = groups["talking_across_rooms"]
    assert _relation(home, caller.id, "SPEAK").kind == "remote"
    assert _relation(home, other.id, "LISTEN").kind == "remote"
    rooms = [next(r.id for r in home.rooms if r.contains_xy(*h.center[:2])) for h in (caller, other)]
    assert rooms[0] != rooms[1]
    door = next(o for o in home.openings if o.kind == "door" and set(o.rooms) == set(rooms))
    # The line between their heads passes through the doorway.
    a, b = (np.asarray(h.state.head_position) for h in (caller, other))
    n = np.asarray(door.normal)
    t = float(np.dot(np.asarray(door.center) - a, n) / np.dot(b - a, n))
    crossing = a + t * (b - a)
    side = np.cross(n, (0.0, 0.0, 1.0))
    assert 0 < t < 1 and abs(float(np.dot(crossing - np.asarray(door.center), side))) < door.width / 2
    assert crossing[2] < door.center[2] + door.height / 2

    lying, visitor = groups["visiting_in_bed"]
    assert lying.state.posture == "lying" and visitor.state.posture == "sitting"
    assert lying.support == visitor.support and home.entity(lying.support).semantic_class == "bed"
    assert _relation(home, visitor.id, "SPEAK").object == lying.id
    assert _relation(home, lying.id, "LISTEN").object == visitor.id

    giver, taker = groups["handing_over"]
    assert _relation(home, giver.id, "INTERACT").object == taker.id
    assert _relation(home, taker.id, "INTERACT").object == giver.id
    book = next(o for o in home.objects if o.parent == giver.id)
    assert book.semantic_class == "book"
    assert np.linalg.norm(np.asarray(book.center) - np.asarray(taker.state.head_position)) < 1.0  # held out

    (person,) = napping["napping_in_bed"]
    assert person.state.posture == "lying" and bedroom.entity(person.support).semantic_class == "bed"
    assert {r.frame for r in bedroom.relationships if r.subject == person.id} == {"LIE", "REST"}


def test_a_planned_batch_of_composed_homes_covers_its_frames() -> None:
    from synth.home.compose import compose

    config = _config(["living_room", "kitchen", "bedroom"], (3, 5))
    plans = plan_batch(config, 3, 0)
    records = [compose(p.config, p.seed).record for p in plans]
    for record in records:
        _check_relations(record)
    stats = coverage_stats(records)
    allowed = {f for p in plans for f in p.config.people.required_frames}
    assert allowed == set(BENCHMARK_FRAMES)
    # Three small homes of at most five people, two of them talking through a door: every
    # frame, nearly all of them twice (the same homes unplanned lack INTERACT and have five
    # frames once; the 8-home benchmark batch's figures are bench/coverage_bench.py's).
    assert all(stats.frames[f] >= 1 for f in BENCHMARK_FRAMES), stats.frames
    assert sum(stats.frames[f] >= 2 for f in BENCHMARK_FRAMES) >= 10, stats.frames
    assert stats.relations_per_person >= 2.5 and stats.remote_share >= 0.2, stats
    for record in records:
        assert [h.scenario for h in record.humans].count("talking_across_rooms") == 2
    # Scenes stand alone: composing one again, by itself, gives the same record.
    assert compose(plans[2].config, plans[2].seed).record == records[2]
