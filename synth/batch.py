"""A batch of scenes: one plan per scene (its seed and its config), each composable alone.

`plan_batch` derives every scene's seed from the batch seed with numpy's SeedSequence, so
scene i never depends on composing scenes 0..i-1 and the scenes can run in parallel.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from synth.config import SynthConfig


class ScenePlan(BaseModel):
    """One scene of a batch: its position, its own seed, and the config it is composed with."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    index: int = Field(ge=0)
    seed: int = Field(ge=0)
    config: SynthConfig


def scene_seed(seed: int, index: int) -> int:
    """Scene `index`'s seed: a 32-bit integer drawn from SeedSequence([seed, index])."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1, dtype=np.uint32)[0])


def plan_batch(config: SynthConfig, scenes: int, seed: int) -> list[ScenePlan]:
    """`scenes` plans; the same config, scene count and seed always give the same plans."""
    if scenes < 1:
        raise ValueError(f"a batch needs at least one scene, not {scenes}")
    return [ScenePlan(index=i, seed=scene_seed(seed, i), config=config) for i in range(scenes)]


__all__ = ["ScenePlan", "plan_batch", "scene_seed"]
