"""A batch of scenes: one plan per scene (its seed and its config), each composable alone.

`plan_batch` derives every scene's seed from the batch seed with numpy's SeedSequence, and
shares the batch's coverage out before anything is composed: each scene's config carries
the frames it should hold (`people.required_frames`) so that every frame the config's rooms
allow is asked of `per_frame + 1` scenes (one spare: a home may lack what a scenario needs),
spread evenly; and, where a home has two rooms or more, a talk through a door between them
(`people.required_scenarios`), which gives remote relations a single view rarely confirms.
Scene i never depends on composing scenes 0..i-1, so the scenes can run in parallel, and the
same config, scene count and seed give the same plans.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from synth.config import SynthConfig

PLAN_STREAM = 0xBA7C  # SeedSequence([seed, PLAN_STREAM]): the plan's own draws, apart from scene seeds
SPARE = 1  # scenes asked for a frame beyond per_frame
ACROSS_ROOMS = "talking_across_rooms"


class ScenePlan(BaseModel):
    """One scene of a batch: its position, its own seed, and the config it is composed with."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    index: int = Field(ge=0)
    seed: int = Field(ge=0)
    config: SynthConfig


def scene_seed(seed: int, index: int) -> int:
    """Scene `index`'s seed: a 32-bit integer drawn from SeedSequence([seed, index])."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1, dtype=np.uint32)[0])


def frame_quotas(config: SynthConfig, scenes: int, seed: int, per_frame: int = 3) -> list[list[str]]:
    """For each scene, the frames it is asked for: every frame the rooms allow, in
    `per_frame + SPARE` scenes (all of them in a smaller batch), the rarest shared out first.

    A frame goes to the scenes asked for fewest frames so far, ties broken by the plan's
    own random order, so the asks spread evenly and no scene gets a frame twice."""
    from s3dsg.frames.inventory import BENCHMARK_FRAMES
    from synth.scenarios.templates import SCENARIOS

    rooms = set(config.home.rooms)
    suits = [s for s in SCENARIOS.values() if rooms & set(s.rooms) and s.people <= config.people.max]
    givers = {f: sum(f in s.frames for s in suits) for f in BENCHMARK_FRAMES}
    frames = sorted((f for f, n in givers.items() if n), key=lambda f: (givers[f], f))
    rng = np.random.default_rng(np.random.SeedSequence([seed, PLAN_STREAM]))
    tie = rng.permutation(scenes)
    asked: list[list[tuple[int, int, str]]] = [[] for _ in range(scenes)]  # (turn, rarity, frame)
    for rarity, frame in enumerate(frames):
        order = sorted(range(scenes), key=lambda i: (len(asked[i]), tie[i]))
        for turn, i in enumerate(order[: min(scenes, per_frame + SPARE)]):
            asked[i].append((turn, rarity, frame))
        tie = rng.permutation(scenes)
    # A scene asks first for the frames it is the first holder of, rarest first, then for its
    # seconds: where homes fill up before they have every frame asked, each frame still has
    # a home that put it first.
    return [[frame for _, _, frame in sorted(mine)] for mine in asked]


def plan_batch(config: SynthConfig, scenes: int, seed: int, per_frame: int = 3) -> list[ScenePlan]:
    """`scenes` plans; the same config, scene count and seed always give the same plans.

    What the config already requires comes first in each scene's lists."""
    if scenes < 1:
        raise ValueError(f"a batch needs at least one scene, not {scenes}")
    from synth.scenarios.templates import SCENARIOS

    people = config.people
    across = len(config.home.rooms) > 1 and ACROSS_ROOMS in SCENARIOS and people.max >= 2
    plans = []
    for index, frames in enumerate(frame_quotas(config, scenes, seed, per_frame)):
        scenarios = [*people.required_scenarios, *([ACROSS_ROOMS] if across else [])]
        update = {
            "required_scenarios": list(dict.fromkeys(scenarios)),
            "required_frames": list(dict.fromkeys([*people.required_frames, *frames])),
        }
        data = config.model_dump()
        scene_config = SynthConfig.model_validate({**data, "people": {**data["people"], **update}})
        plans.append(ScenePlan(index=index, seed=scene_seed(seed, index), config=scene_config))
    return plans


__all__ = ["ScenePlan", "frame_quotas", "plan_batch", "scene_seed"]
