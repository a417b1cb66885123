"""Per scene: how cluttered the home is, a density drawn from a range that scales every count
of the clutter stage (synth/home/clutter_stage.py) in place of the config's `home.clutter`.

Drawn inside composition (like body shapes), from the randomizer's own stream
(`[seed, 5, crc32("clutter"), 2]`), since what is placed changes masks, clouds and queries;
the manifest's randomizer entry reports the drawn density.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from synth.randomizers.base import FloatRange, Randomizer, uniform, within


class ClutterRandomizer(Randomizer):
    """The clutter stage's density, per scene."""

    kind: Literal["clutter"] = "clutter"
    density: Annotated[FloatRange, within("density", 0.0, 4.0)] = Field(
        default=(0.6, 1.4), description="multiplies every count of small objects (1: the tables' own)"
    )

    def draw_density(self, rng: np.random.Generator) -> float:
        return round(uniform(rng, self.density), 4)

    def scene(self, scene, rng: np.random.Generator):
        """Draws nothing here (composition drew it); reports the density for the manifest."""
        density = getattr(scene, "clutter_density", None)
        return scene, ({} if density is None else {"density": density})
