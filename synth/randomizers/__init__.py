"""Randomizers: per-scene and per-frame draws of what Unity Perception randomizes (lighting,
materials, people's looks, camera, sensor noise), declared in the run's config as a list.

The table `RANDOMIZERS` maps each `kind` to its parameter model (one module each); the
config's `randomizers` entries are validated as a union discriminated by `kind`. Adding one
is one module and one entry here. The generator calls one function per stage:
`randomize_scene` (scene description), `randomize_camera` (camera settings), and the
`FrameSensor` in the frame loop (sensor output).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, Union

import numpy as np
from pydantic import Field

from synth.randomizers.base import (
    FRAME_KEY,
    SCENE_KEY,
    SHAPE_KEY,
    CameraConfig,
    ComposedScene,
    FrameContext,
    Randomizer,
    stream,
)
from synth.randomizers.camera import CameraRandomizer
from synth.randomizers.clutter import ClutterRandomizer
from synth.randomizers.depth_noise import DepthNoise
from synth.randomizers.lighting import LightingRandomizer, SceneLighting
from synth.randomizers.materials import MaterialsRandomizer
from synth.randomizers.people import PeopleRandomizer
from synth.randomizers.rgb_noise import RgbNoise

if TYPE_CHECKING:
    from s3dsg.camera import Trajectory
    from synth.render.renderer import FrameImages

RANDOMIZERS: dict[str, type[Randomizer]] = {
    "lighting": LightingRandomizer,
    "materials": MaterialsRandomizer,
    "people": PeopleRandomizer,
    "camera": CameraRandomizer,
    "clutter": ClutterRandomizer,
    "depth_noise": DepthNoise,
    "rgb_noise": RgbNoise,
}

# A config entry: the model whose `kind` matches (pydantic names the known kinds otherwise).
RandomizerConfig = Annotated[Union[tuple(RANDOMIZERS.values())], Field(discriminator="kind")]  # noqa: UP007

Draws = dict[str, dict[str, Any]]  # kind -> what its per-scene hooks drew


def body_shapes(randomizers: list[Randomizer], seed: int) -> Callable[[dict], dict] | None:
    """The people stage's reshaping of each drawn phenotype, from the people randomizer's own
    stream (`[seed, 5, crc32("people"), 2]`); None when no body shape is asked (today's bodies)."""
    people = next((r for r in randomizers if isinstance(r, PeopleRandomizer) and r.shapes()), None)
    if people is None:
        return None
    rng = stream(seed, people.kind, SHAPE_KEY)
    return lambda phenotype: people.shape(phenotype, rng)


def clutter_density(randomizers: list[Randomizer], seed: int, default: float) -> float:
    """The clutter stage's density: the clutter randomizer's draw from its own stream
    (`[seed, 5, crc32("clutter"), 2]`), or `default` (the config's `home.clutter`) without one."""
    clutter = next((r for r in randomizers if isinstance(r, ClutterRandomizer)), None)
    if clutter is None:
        return default
    return clutter.draw_density(stream(seed, clutter.kind, SHAPE_KEY))


def randomize_scene(
    randomizers: list[Randomizer], scene: ComposedScene, seed: int
) -> tuple[ComposedScene, Draws]:
    """The scene with every randomizer's per-scene change, in config order, and the draws."""
    draws: Draws = {}
    for r in randomizers:
        scene, drawn = r.scene(scene, stream(seed, r.kind, SCENE_KEY))
        if drawn:
            draws[r.kind] = drawn
    return scene, draws


def randomize_camera(
    randomizers: list[Randomizer], camera: CameraConfig, seed: int
) -> tuple[CameraConfig, Draws]:
    """The camera settings after every randomizer's per-scene draw, and the draws."""
    draws: Draws = {}
    for r in randomizers:
        camera, drawn = r.camera(camera, stream(seed, r.kind, SCENE_KEY, 1))
        if drawn:
            draws[r.kind] = drawn
    return camera, draws


@dataclass
class FrameSensor:
    """The per-frame stage: each frame randomizer, in `frame_order`, on the rendered images.

    Every frame draws from `SeedSequence([seed, 5, kind, 1, frame])`, so a frame's bytes do
    not depend on which process renders it, in what order, or whether a run resumed."""

    randomizers: list[Randomizer]
    seed: int
    trajectory: Trajectory
    scene_draws: Draws = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.randomizers = sorted(
            (r for r in self.randomizers if r.changes_frames()), key=lambda r: r.frame_order
        )
        poses = self.trajectory.poses
        matrices = self.trajectory.matrices("opencv")
        self._index = {p.frame: i for i, p in enumerate(poses)}
        self._matrices = matrices
        self._times = [p.timestamp for p in poses]

    def context(self, frame: int, camera_to_world: np.ndarray) -> FrameContext:
        i = self._index.get(frame)
        previous, dt = None, None
        if i is not None and i > 0:
            previous = self._matrices[i - 1]
            if self._times[i] is not None and self._times[i - 1] is not None:
                dt = float(self._times[i]) - float(self._times[i - 1])
        k = self.trajectory.intrinsics
        return FrameContext(frame, camera_to_world, previous, dt, k.fx, k.fy, k.cx, k.cy, self.scene_draws)

    def apply(self, frame: int, images: FrameImages, camera_to_world: np.ndarray) -> FrameImages:
        context = self.context(frame, camera_to_world)
        for r in self.randomizers:
            images = r.frame(images, context, stream(self.seed, r.kind, FRAME_KEY, frame))
        return images


def frame_sensor(
    randomizers: list[Randomizer], seed: int, trajectory: Trajectory, draws: Draws
) -> FrameSensor | None:
    """The frame stage, or None when no randomizer acts per frame (today's frame loop)."""
    sensor = FrameSensor(list(randomizers), seed, trajectory, draws)
    return sensor if sensor.randomizers else None


def active_randomizers(randomizers: list[Randomizer], draws: Draws) -> list[dict[str, Any]]:
    """What the manifest records of each: its kind, parameters and per-scene draws."""
    return [
        {
            "kind": r.kind,
            "parameters": r.model_dump(mode="json", exclude={"kind"}),
            "drawn": draws.get(r.kind, {}),
        }
        for r in randomizers
    ]


def sensor_kinds(randomizers: list[Randomizer]) -> set[str]:
    """Which of the frame files hold a sensor's output: 'depth' and/or 'rgb'."""
    kinds = set()
    for r in randomizers:
        if isinstance(r, DepthNoise):
            kinds.add("depth")
        if isinstance(r, RgbNoise):
            kinds.add("rgb")
    return kinds


__all__ = [
    "RANDOMIZERS",
    "FrameSensor",
    "Randomizer",
    "RandomizerConfig",
    "SceneLighting",
    "active_randomizers",
    "body_shapes",
    "clutter_density",
    "frame_sensor",
    "randomize_camera",
    "randomize_scene",
    "sensor_kinds",
]
