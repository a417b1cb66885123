"""What every randomizer shares: its parameter model's base, ranges, its named random stream,
and the hooks the generator calls (per scene on the scene description, per scene on the
camera settings, per frame on the sensor output).

A randomizer is a pydantic model with a `kind` literal (its name in the table) and its
parameters; it overrides the hooks of the stages it acts in. Each draws from its own stream,
`SeedSequence([seed, RANDOMIZER_STREAM, <kind's number>, ...])`, so adding, removing or
reordering randomizers never changes another's draws.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, ClassVar

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict

if TYPE_CHECKING:
    from synth.render.renderer import FrameImages

# The config and the composer import this package, so it names their types without importing
# them (tests/test_layout.py refuses import circles, TYPE_CHECKING ones included).
ComposedScene = Any  # synth.home.compose.ComposedScene
CameraConfig = Any  # synth.config.CameraConfig

RANDOMIZER_STREAM = 5  # after trajectory 1, queries 2, point clouds 3, contact sheet 4
FRAME_KEY = 1  # SeedSequence([seed, 5, kind, FRAME_KEY, frame]): a frame's draws
SCENE_KEY = 0  # SeedSequence([seed, 5, kind, SCENE_KEY]): the per-scene draws
SHAPE_KEY = 2  # SeedSequence([seed, 5, kind, SHAPE_KEY]): body shapes, inside the people stage


def _ordered(pair: tuple[float, float]) -> tuple[float, float]:
    if pair[0] > pair[1]:
        raise ValueError(f"range [{pair[0]:g}, {pair[1]:g}] has its low end above its high end")
    return pair


def _ordered_int(pair: tuple[int, int]) -> tuple[int, int]:
    if pair[0] > pair[1]:
        raise ValueError(f"range [{pair[0]}, {pair[1]}] has its low end above its high end")
    return pair


FloatRange = Annotated[tuple[float, float], AfterValidator(_ordered)]
IntRange = Annotated[tuple[int, int], AfterValidator(_ordered_int)]


def within(name: str, lo: float, hi: float, unit: str = "", open_ends: bool = False) -> AfterValidator:
    """A range parameter's bounds check: both ends in [lo, hi] (in (lo, hi) with `open_ends`);
    use as `Annotated[FloatRange, within(...)]`."""
    interval = f"({lo:g}, {hi:g})" if open_ends else f"[{lo:g}, {hi:g}]"
    message = f"{name} must lie within {interval}" + (f" {unit}" if unit else "")

    def check(pair: tuple[float, float]) -> tuple[float, float]:
        outside = (pair[0] <= lo or pair[1] >= hi) if open_ends else (pair[0] < lo or pair[1] > hi)
        if outside:
            raise ValueError(message)
        return pair

    return AfterValidator(check)


RGB = tuple[float, float, float]


def kind_number(kind: str) -> int:
    """A stable 32-bit number for a kind's name (its stream key); not Python's salted hash."""
    return zlib.crc32(kind.encode("utf-8"))


def stream(seed: int, kind: str, *keys: int) -> np.random.Generator:
    """The generator of randomizer `kind` for `seed` (and a frame, or a scene's sub-draw)."""
    return np.random.default_rng(np.random.SeedSequence([seed, RANDOMIZER_STREAM, kind_number(kind), *keys]))


def uniform(rng: np.random.Generator, span: tuple[float, float]) -> float:
    """A draw from [lo, hi]; exactly lo when the range is one value (no draw wasted on it)."""
    lo, hi = span
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class FrameContext:
    """What a per-frame hook may know about its frame besides the images."""

    frame: int
    camera_to_world: np.ndarray  # (4, 4), OpenCV camera axes
    previous_camera_to_world: np.ndarray | None  # the trajectory's frame before, if any
    seconds_since_previous: float | None
    fx: float
    fy: float
    cx: float
    cy: float
    scene_draws: dict[str, dict[str, Any]]  # kind -> what its per-scene hooks drew


class Randomizer(BaseModel):
    """Base of every randomizer's parameter model; override the hooks of your stages."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # Frame hooks run in this order (lower first) whatever the config's order: exposure
    # acts on the light before the sensor's noise, so the result must not depend on listing.
    frame_order: ClassVar[int] = 0
    photometric: ClassVar[bool] = True  # False: it changes what the ground truth shows too
    sensor: ClassVar[bool] = False  # True: frames/depth* or frames/rgb hold the sensor's output

    def scene(self, scene: ComposedScene, rng: np.random.Generator) -> tuple[ComposedScene, dict[str, Any]]:
        """Change the composed scene's description; returns it and what was drawn."""
        return scene, {}

    def camera(self, camera: CameraConfig, rng: np.random.Generator) -> tuple[CameraConfig, dict[str, Any]]:
        """Change the camera settings the path is planned with; returns them and the draws."""
        return camera, {}

    def changes_frames(self) -> bool:
        """Whether it has a per-frame hook (the frame loop then runs the sensor stage)."""
        return type(self).frame is not Randomizer.frame

    def frame(self, images: FrameImages, context: FrameContext, rng: np.random.Generator) -> FrameImages:
        """Change one frame's sensor output (never its masks)."""
        return images
