"""The offline `cues` reasoner's phrases, from hand-built observations (no dataset, no render)."""

from __future__ import annotations

import numpy as np

from pipeline.models.cues import CuesReasoner
from pipeline.reason.answers import Proposals, SolverChoice
from pipeline.reason.calls import ReasonerCall
from pipeline.reason.context import HeadPose, Visible
from pipeline.reason.observations import FrameContext, PersonCue, PersonGeometry, SolveContext
from pipeline.reason.perception import Mark


def looking_along(position, direction) -> HeadPose:
    """A head at `position` whose gaze (+Z) points along `direction`, +Y roughly down."""
    z = np.asarray(direction, float) / np.linalg.norm(direction)
    x = np.cross([0.0, 0.0, -1.0], z)
    x /= np.linalg.norm(x)
    return HeadPose(np.asarray(position, float), np.column_stack([x, np.cross(z, x), z]))


def person(mark: int, node: str, gaze_to, talking: bool) -> PersonCue:
    head_at = np.array([2.0 * mark, 0.0, 1.6])
    geometry = PersonGeometry(node, 1.7, 0.5, 1.7, mouth_motion=2.0 if talking else 0.0)
    head = looking_along(head_at, np.asarray(gaze_to, float) - head_at)
    return PersonCue(mark, node, geometry, head, None)


def mark_of(cue: PersonCue) -> Mark:
    return Mark(cue.mark, cue.node, "person", True, (0, 0, 1, 1), cue.head.position)


def propose(ctx: FrameContext) -> Proposals:
    outcome = CuesReasoner().call(ReasonerCall("propose", Proposals, {}, (), ctx))
    assert outcome.ok
    return outcome.value


def solve(ctx: SolveContext) -> SolverChoice:
    outcome = CuesReasoner().call(ReasonerCall("solve", SolverChoice, {}, (), ctx))
    assert outcome.ok
    return outcome.value


def test_a_speaker_and_a_listener_looking_at_each_other_also_see_each_other() -> None:
    speaker = person(1, "person_a", gaze_to=[4.0, 0.0, 1.6], talking=True)
    listener = person(2, "person_b", gaze_to=[2.0, 0.0, 1.6], talking=False)
    ctx = FrameContext(people=(speaker, listener), marks=(mark_of(speaker), mark_of(listener)))
    got = {(a.person, a.target, a.phrase) for a in propose(ctx).local}
    assert got == {
        (1, 2, "talking to"),
        (1, 2, "looking at"),
        (2, 1, "listening to"),
        (2, 1, "looking at"),
    }


def test_two_silent_people_only_look() -> None:
    a = person(1, "person_a", gaze_to=[4.0, 0.0, 1.6], talking=False)
    b = person(2, "person_b", gaze_to=[2.0, 0.0, 1.6], talking=False)
    ctx = FrameContext(people=(a, b), marks=(mark_of(a), mark_of(b)))
    got = {(x.person, x.target, x.phrase) for x in propose(ctx).local}
    assert got == {(1, 2, "looking at"), (2, 1, "looking at")}


def test_whoever_looks_out_of_the_image_has_a_social_activity_and_a_look_to_solve() -> None:
    speaker = person(1, "person_a", gaze_to=[2.0, 5.0, 1.6], talking=True)
    quiet = person(2, "person_b", gaze_to=[4.0, 5.0, 1.6], talking=False)
    ctx = FrameContext(people=(speaker, quiet), marks=(mark_of(speaker), mark_of(quiet)))
    remote = [(r.person, r.phrase) for r in propose(ctx).remote]
    assert remote == [
        (1, "talking to someone"),
        (1, "looking at something"),
        (2, "listening to someone"),
        (2, "looking at something"),
    ]


def visible(entity: str, class_name: str, bearing: float, is_person: bool) -> Visible:
    return Visible(entity, class_name, 0.8, 3.0, bearing, 500, is_person=is_person)


def test_the_solver_gives_the_phrase_that_fits_the_activity_and_the_target() -> None:
    speaker = person(1, "person_a", gaze_to=[2.0, 5.0, 1.6], talking=True)
    quiet = person(2, "person_b", gaze_to=[2.0, 5.0, 1.6], talking=False)
    tv = visible("tv_1", "tv", 2.0, False)
    other = visible("person_c", "person", 8.0, True)

    def choice(who, phrase, seen, speaking):
        got = solve(SolveContext(who, phrase, seen, speaking=frozenset(speaking)))
        return got.target, got.phrase

    # Speech goes to the person nearest the gaze, never to the closer TV; a look to the TV.
    assert choice(speaker, "talking to someone", (tv, other), {"person_a"}) == ("person_c", "talking to")
    assert choice(speaker, "looking at something", (tv, other), {"person_a"}) == ("tv_1", "watching")
    assert choice(speaker, "talking to someone", (tv,), {"person_a"}) == (None, None)  # nobody to talk to
    # A look at a person stays a look; listening needs a speaker in view.
    assert choice(quiet, "looking at something", (other,), {"person_c"}) == ("person_c", "looking at")
    assert choice(quiet, "listening to someone", (tv, other), {"person_c"}) == ("person_c", "listening to")
    assert choice(quiet, "listening to someone", (tv, other), set()) == (None, None)


def test_speakers_are_who_most_frames_describe_speaking() -> None:
    from types import SimpleNamespace

    from pipeline.reason.consolidate import sequence_speakers

    frames = [
        {"person_a": True, "person_b": False},
        {"person_a": True, "person_b": True},  # one misread face
        {"person_a": False, "person_b": False, "person_c": True},
    ]
    assert sequence_speakers(SimpleNamespace(speaking=f) for f in frames) == {"person_a", "person_c"}
