"""The method variants (`METHODS`, the one table of them), one function per frame each, as
configurations of the same parts.

- `reason`: call 1 (behaviour), call 2 (local + remote), context estimator, call 3 per remote.
- `reason-wobd`: one call describes and proposes; then context estimator and solver as above.
- `cgh`: ConceptGraphs with humans: one call per frame over the node pairs co-occurring in it;
  no context estimator, no solver, and (in `orchestrate._write`) no cross-frame consolidation.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from pipeline.config import RunConfig
from pipeline.reason.calls import CallOutcome, Reasoner, ReasonerCall
from pipeline.reason.consolidate import Observation
from pipeline.reason.context import visible_entities
from pipeline.reason.descriptor import (
    cooccurring_pairs,
    describe_call,
    describe_propose_call,
    ground,
    propose_call,
    relate_call,
)
from pipeline.reason.perception import FramePerception
from pipeline.reason.solver import accept, solve_call
from pipeline.run.frame import FrameOutcome, Later, frame_context, person_cues, solve_context


class _Frame:
    """One frame's bookkeeping: calls made, time spent in the reasoner and outside it."""

    def __init__(self, fp: FramePerception) -> None:
        self.fp = fp
        self.out = FrameOutcome(fp.frame)
        self.start = time.perf_counter()
        self.waited = 0.0

    def wait(self, event) -> None:
        """Wait for the fused people (pass 1's end); the wait counts as no one's time."""
        t = time.perf_counter()
        event.wait()
        self.waited += time.perf_counter() - t

    def call(self, reasoner: Reasoner, call: ReasonerCall) -> CallOutcome:
        t = time.perf_counter()
        outcome = reasoner.call(call)
        self.out.reasoner_s += time.perf_counter() - t
        o = self.out
        o.calls += 1
        o.failed += not outcome.ok
        o.cached += outcome.cached
        o.prompt_tokens += outcome.prompt_tokens
        o.completion_tokens += outcome.completion_tokens
        o.trace.append(
            {
                "frame": self.fp.frame,
                "stage": call.task,
                "ok": outcome.ok,
                "error": outcome.error,
                "latency_s": round(outcome.latency_s, 4),
                "cached": outcome.cached,
                "attempts": outcome.attempts,
                "prompt_tokens": outcome.prompt_tokens,
                "completion_tokens": outcome.completion_tokens,
                "variables": {k: v for k, v in call.variables.items() if k not in ("glossary",)},
                "answer": outcome.value.model_dump() if outcome.value is not None else None,
            }
        )
        return outcome

    def record(self, stage: str, **fields) -> None:
        self.out.trace.append({"frame": self.fp.frame, "stage": stage, **fields})

    def pause(self) -> None:
        """Stop the clock while the frame's rest waits in the pool's queue."""
        self.paused_at = time.perf_counter()

    def resume(self) -> None:
        self.waited += time.perf_counter() - self.paused_at

    def done(self, observations: list[Observation]):
        self.out.observations = observations
        elapsed = time.perf_counter() - self.start - self.waited
        self.out.pipeline_s = elapsed - self.out.reasoner_s + sum(self.fp.seconds.values())
        return self.out


def _descriptions(answer) -> dict[int, object]:
    return {d.person: d for d in getattr(answer, "people", [])} if answer is not None else {}


def _states(fp: FramePerception, descriptions: dict) -> dict[str, str]:
    return {p.node: descriptions[p.mark].physical_state for p in fp.people if p.mark in descriptions}


def _speaking(fp: FramePerception, descriptions: dict) -> dict[str, bool]:
    return {
        p.node: "speaking" in descriptions[p.mark].social_attributes
        for p in fp.people
        if p.mark in descriptions
    }


def reason_frame(
    model, reasoner: Reasoner, fp: FramePerception, config: RunConfig, people_ready, *, one_call=False
):
    f = _Frame(fp)
    if reasoner.uses_context:
        f.wait(people_ready)
    ctx = frame_context(model, fp) if reasoner.uses_context else None
    if one_call:
        answer = f.call(reasoner, describe_propose_call(fp, ctx)).value
        descriptions = _descriptions(answer)
    else:
        described = f.call(reasoner, describe_call(fp, ctx)).value
        descriptions = _descriptions(described)
        if ctx is not None:
            ctx.descriptions.update(descriptions)
        answer = f.call(reasoner, propose_call(fp, ctx, described)).value
    f.out.descriptions = _states(fp, descriptions)
    f.out.speaking = _speaking(fp, descriptions)
    if answer is None:
        return f.done([])
    observations, remote, ungrounded = ground(fp, answer)
    if ungrounded:
        f.record("ungrounded", items=ungrounded)
    if not remote:
        return f.done(observations)

    def solve(speakers: frozenset[str]):
        # Round two: the people are fused by then (the context estimator renders every other one).
        f.resume()
        found = _solve_remote(f, model, reasoner, fp, config, remote, descriptions, speakers)
        return f.done(observations + found)

    # The solver hears who speaks from every frame's descriptions (a speaker in another room is
    # never in the listener's frame), so it runs after them all: hand the rest back rather than
    # hold a pool thread waiting.
    f.pause()
    return Later(f.out, solve)


def _solve_remote(
    f: _Frame, model, reasoner, fp, config: RunConfig, remote, descriptions, speakers: frozenset[str]
) -> list[Observation]:
    if not remote:
        return []
    cues = {c.node: c for c in person_cues(model, fp)}
    # who speaks: as this frame's behaviour descriptions say (call 1, or w/o BD's single call),
    # and as the sequence's say of everyone else (`consolidate.sequence_speakers`)
    talking = speakers | {node for node, said in f.out.speaking.items() if said}
    glossary = model.glossary
    out = []
    seen_cache: dict[str, list] = {}
    for request in remote:
        cue = cues[request.person]
        if cue.head is None:
            f.record("context", person=cue.node, visible=None, reason="no head observation")
            continue
        if cue.node not in seen_cache:
            others = [e for e in model.entities if e.id != cue.node]
            t = time.perf_counter()
            seen_cache[cue.node] = visible_entities(cue.head, others, config.context)
            f.out.context_s += time.perf_counter() - t
            f.record(
                "context",
                person=cue.node,
                visible=[
                    {
                        "entity": v.entity,
                        "class": v.class_name,
                        "visibility": round(v.visibility, 3),
                        "distance": round(v.distance, 3),
                        "bearing_deg": round(v.bearing_deg, 1),
                    }
                    for v in seen_cache[cue.node]
                    if v.visibility >= config.context.min_visibility
                ],
            )
        visible = [v for v in seen_cache[cue.node] if v.visibility >= config.context.min_visibility]
        ctx = solve_context(model, cue, request.phrase, visible, talking)
        choice = f.call(
            reasoner, solve_call(ctx, descriptions.get(cue.mark), glossary, config.context.min_visibility)
        )
        target = accept(choice.value, ctx) if choice.value is not None else None
        f.record(
            "solve",
            person=cue.node,
            phrase=request.phrase,
            choice=target,
            reason=choice.value.reason if choice.value is not None else choice.error,
        )
        if target is not None:
            out.append(
                Observation(fp.frame, cue.node, target, choice.value.phrase or request.phrase, "solver")
            )
    return out


def reason_wobd_frame(model, reasoner, fp, config, people_ready):
    return reason_frame(model, reasoner, fp, config, people_ready, one_call=True)


def cgh_frame(model, reasoner: Reasoner, fp: FramePerception, config: RunConfig, people_ready):
    f = _Frame(fp)
    pairs = cooccurring_pairs(fp)
    if reasoner.uses_context:
        f.wait(people_ready)
    ctx = frame_context(model, fp, pairs) if reasoner.uses_context else None
    answer = f.call(reasoner, relate_call(fp, ctx, pairs)).value
    if answer is None:
        return f.done([])
    observations, _, ungrounded = ground(fp, answer, source="relate")
    if ungrounded:
        f.record("ungrounded", items=ungrounded)
    return f.done(observations)


METHODS: dict[str, Callable] = {"reason": reason_frame, "reason-wobd": reason_wobd_frame, "cgh": cgh_frame}
