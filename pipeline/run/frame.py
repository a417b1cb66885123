"""One frame's reasoning as the methods and the orchestration share it: what a method returns
(`FrameOutcome`, or `Later` while its solver step waits for the whole sequence) and the contexts
its calls get, built from the scene model."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from pipeline.reason.consolidate import Observation
from pipeline.reason.observations import FrameContext, PersonCue, SolveContext
from pipeline.reason.perception import FramePerception
from pipeline.run.scene_model import SceneModel


@dataclass
class FrameOutcome:
    frame: int
    observations: list[Observation] = field(default_factory=list)
    trace: list[dict] = field(default_factory=list)
    reasoner_s: float = 0.0
    pipeline_s: float = 0.0
    calls: int = 0
    failed: int = 0
    cached: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    descriptions: dict[str, str] = field(default_factory=dict)  # person -> physical state
    speaking: dict[str, bool] = field(default_factory=dict)  # person -> described as speaking
    context_s: float = 0.0  # the interaction context estimator's share of pipeline_s


@dataclass(frozen=True)
class Later:
    """A frame's solver step, run once every frame's behaviour descriptions are in.

    `outcome` is the frame's so far (its descriptions among it); `run(speakers)` finishes it,
    given the people the whole sequence's descriptions call speaking.
    """

    outcome: FrameOutcome
    run: Callable[[frozenset[str]], FrameOutcome]


def person_cues(model: SceneModel, fp: FramePerception) -> tuple[PersonCue, ...]:
    return tuple(PersonCue(p.mark, p.node, model.geometry[p.node], p.head, p.mouth_motion) for p in fp.people)


def frame_context(model: SceneModel, fp: FramePerception, pairs=()) -> FrameContext:
    return FrameContext(person_cues(model, fp), tuple(fp.marks), tuple(pairs))


def solve_context(model: SceneModel, cue: PersonCue, phrase: str, visible, speaking) -> SolveContext:
    return SolveContext(cue, phrase, tuple(visible), model.centres, frozenset(speaking))
