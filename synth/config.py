"""The generator's configuration: a pydantic model, presets, and TOML/YAML loading.

A run's config is a preset with the user's file laid over it (nested tables merge key by
key), validated as one model. The resolved config is written beside every output.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_serializer, model_validator

from s3dsg.errors import InputError
from s3dsg.io import describe_validation_error, read_config_file
from synth.people.face_rates import FacesConfig
from synth.randomizers import RANDOMIZERS, RandomizerConfig

RoomType = Literal["living_room", "kitchen", "bedroom", "study"]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class HomeConfig(_Section):
    rooms: list[RoomType] = Field(min_length=1, max_length=8)
    ceiling_height_m: float = Field(default=2.6, ge=2.2, le=4.0)
    wall_thickness_m: float = Field(default=0.12, gt=0.0, le=0.5)
    clutter: float = Field(
        default=1.0,
        ge=0.0,
        le=4.0,
        description="small-object density: scales every count of the clutter stage (0: none)",
    )


class PeopleConfig(_Section):
    min: int = Field(default=3, ge=1, le=20)
    max: int = Field(default=9, ge=1, le=20)
    required_scenarios: list[str] = Field(
        default_factory=list,
        max_length=20,
        description="scenarios placed first, each if it fits the home (synth/scenarios/templates.py)",
    )
    required_frames: list[str] = Field(
        default_factory=list,
        max_length=40,
        description="frames the home should have: scenarios giving them come next (a batch plan sets it)",
    )

    @model_validator(mode="after")
    def _ordered(self) -> PeopleConfig:
        if self.min > self.max:
            raise ValueError(f"people.min ({self.min}) is larger than people.max ({self.max})")
        from synth.scenarios.templates import SCENARIOS

        for name in self.required_scenarios:
            if name not in SCENARIOS:
                raise ValueError(f"unknown scenario '{name}' (choose from {', '.join(SCENARIOS)})")
        frames = {f for s in SCENARIOS.values() for f in s.frames}
        for frame in self.required_frames:
            if frame not in frames:
                raise ValueError(
                    f"no scenario gives the frame '{frame}' (choose from {', '.join(sorted(frames))})"
                )
        return self


class CameraConfig(_Section):
    width: int = Field(default=640, ge=16, le=4096)
    height: int = Field(default=480, ge=16, le=4096)
    hfov_deg: float = Field(default=70.0, gt=10.0, lt=150.0)
    robot_height_m: float = Field(default=1.2, ge=0.3, le=2.0)
    frames: int = Field(default=120, ge=1, le=100_000)


class LabelersConfig(_Section):
    """Which ground-truth labelers run (synth/labelers/, `LABELERS`); all on by default."""

    keypoints: bool = True
    bounding_box_3d: bool = True
    occlusion: bool = True
    normals: bool = True
    occlusion_of: Literal["people", "all"] = Field(
        default="people",
        description="whose occlusion is measured: one extra pass per such instance in view and frame",
    )


class SynthConfig(_Section):
    """Everything a run depends on besides the seed."""

    preset: str
    home: HomeConfig
    people: PeopleConfig = Field(default_factory=PeopleConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    faces: FacesConfig = Field(default_factory=FacesConfig)
    labelers: LabelersConfig = Field(default_factory=LabelersConfig)
    randomizers: list[RandomizerConfig] = Field(
        default_factory=list,
        max_length=len(RANDOMIZERS),
        description="per-scene and per-frame draws (synth/randomizers/), each `kind` at most once",
    )

    @model_validator(mode="after")
    def _one_of_each(self) -> SynthConfig:
        kinds = [r.kind for r in self.randomizers]
        twice = sorted({k for k in kinds if kinds.count(k) > 1})
        if twice:
            raise ValueError(f"randomizer kind listed twice: {', '.join(twice)}")
        return self

    @model_serializer(mode="wrap")
    def _without_empty_randomizers(self, handler):
        # A config without randomizers dumps as it did before they existed, so its
        # config.json, scene.json and batch.json keep their bytes.
        data = handler(self)
        if not self.randomizers:
            data.pop("randomizers", None)
        return data


def preset_names() -> list[str]:
    folder = resources.files("synth").joinpath("presets")
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def _preset_data(name: str) -> dict[str, Any]:
    if name not in preset_names():
        raise InputError(f"unknown preset '{name}' (choose from {', '.join(preset_names())})")
    text = resources.files("synth").joinpath("presets", f"{name}.toml").read_text(encoding="utf-8")
    return {"preset": name, **tomllib.loads(text)}


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def load_config(preset: str = "tiny", path: str | Path | None = None) -> SynthConfig:
    """The preset with the file at `path` (if any) laid over it, validated."""
    data = _preset_data(preset)
    where = f"preset '{preset}'"
    if path is not None:
        data = _merge(data, read_config_file(path))
        data["preset"] = preset
        where = f"{path} (over preset '{preset}')"
    try:
        return SynthConfig.model_validate(data)
    except ValidationError as exc:
        raise InputError(f"{where}: invalid config: {describe_validation_error(exc)}") from None
