"""Activity Descriptor: set-of-marks images, then the behaviour call and the activity call.

Call 1 sees the people outlined and numbered and describes each one's behaviour (posture,
gaze, physical state, social attributes). Call 2 sees every entity marked, with those
descriptions, and proposes local activities (target marked in this image) and remote ones
(target not confirmable here). ReaSoN w/o BD makes one call for both; CGH one call over the
node pairs co-occurring in the frame.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from pipeline.reason.answers import DescribedProposals, Descriptions, PairRelations, Proposals
from pipeline.reason.calls import ReasonerCall
from pipeline.reason.consolidate import Observation
from pipeline.reason.observations import FrameContext
from pipeline.reason.perception import FramePerception


@dataclass(frozen=True)
class RemoteRequest:
    person: str
    phrase: str


def _entities(fp: FramePerception) -> str:
    return json.dumps([[m.mark, m.class_name] for m in fp.marks], separators=(",", ":"))


def _people(fp: FramePerception) -> str:
    return ", ".join(str(p.mark) for p in fp.people)


def describe_call(fp: FramePerception, ctx: FrameContext | None) -> ReasonerCall:
    return ReasonerCall("describe", Descriptions, {"people": _people(fp)}, (fp.image_people,), ctx)


def propose_call(
    fp: FramePerception, ctx: FrameContext | None, descriptions: Descriptions | None
) -> ReasonerCall:
    text = descriptions.model_dump_json() if descriptions is not None else '{"people":[]}'
    variables = {"entities": _entities(fp), "descriptions": text}
    return ReasonerCall("propose", Proposals, variables, (fp.image_all,), ctx)


def describe_propose_call(fp: FramePerception, ctx: FrameContext | None) -> ReasonerCall:
    variables = {"people": _people(fp), "entities": _entities(fp)}
    return ReasonerCall("describe_propose", DescribedProposals, variables, (fp.image_all,), ctx)


def cooccurring_pairs(fp: FramePerception) -> list[tuple[int, int]]:
    """(person mark, other mark) for every pair in the frame with a person first."""
    return [(p.mark, m.mark) for p in fp.people for m in fp.marks if m.mark != p.mark]


def relate_call(fp: FramePerception, ctx: FrameContext | None, pairs: list[tuple[int, int]]) -> ReasonerCall:
    variables = {"entities": _entities(fp), "pairs": json.dumps(pairs, separators=(",", ":"))}
    return ReasonerCall("relate", PairRelations, variables, (fp.image_all,), ctx)


def ground(fp: FramePerception, answer, source: str = "local"):
    """Marks in an answer back to node ids: (observations, remote requests, ungrounded items)."""
    people = {p.mark: p.node for p in fp.people}
    observations, remote, ungrounded = [], [], []
    for item in getattr(answer, "local", None) or getattr(answer, "relations", []):
        subject, target = people.get(item.person), fp.node_of(item.target)
        if subject is None or target is None or target.node == subject:
            ungrounded.append(item.model_dump())
            continue
        observations.append(Observation(fp.frame, subject, target.node, item.phrase, source))
    for item in getattr(answer, "remote", []):
        subject = people.get(item.person)
        if subject is None:
            ungrounded.append(item.model_dump())
            continue
        remote.append(RemoteRequest(subject, item.phrase))
    return observations, remote, ungrounded
