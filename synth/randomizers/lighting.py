"""Per scene: the home's lights. Intensity as a multiple of the default, one colour
temperature for the home's lamps, how many lights hang under each room's ceiling, and a sun
shining in through the windows on some scenes, casting shadows (`sun_shadows`).

It changes the scene description (`SceneLighting` on the composed scene), which the
pyrender view reads (`synth.render.pyrender_scene.add_lights`); no geometry changes, so masks,
depth and clouds are the same with and without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator

from s3dsg.scene import Opening
from synth.randomizers.base import RGB, FloatRange, IntRange, Randomizer, uniform, within

SUN_INSIDE_M = 0.1  # the unshadowed sun's spot light hangs this far inside the glass
SUN_CONE_DEG = 35.0  # half-angle of the unshadowed beam
SUN_OUTSIDE_M = 2.0  # the shadowed sun's spot light stands this far outside, along its beam
SUN_CONE_MARGIN_DEG = 5.0  # the shadowed beam's full-strength cone clears the window's corners by this
SUN_SOFT_EDGE_DEG = 5.0  # and fades to nothing over this much more


@dataclass(frozen=True)
class SunBeam:
    """Daylight entering one window: a spot light aimed in and down through it (just inside the
    glass without shadows, outside with them; see `LightingRandomizer.sun_shadows`)."""

    position: tuple[float, float, float]
    direction: tuple[float, float, float]  # unit, where the beam points
    intensity: float
    color: RGB
    cone_deg: float = SUN_CONE_DEG  # half-angle where the beam ends
    inner_cone_deg: float = 0.0  # half-angle within which it is at full strength


@dataclass(frozen=True)
class SceneLighting:
    """How a scene is lit, renderer-agnostic; None on a scene means the default lights."""

    intensity_scale: float = 1.0
    color: RGB = (1.0, 0.96, 0.9)
    lights_per_room: dict[str, int] = field(default_factory=dict)  # room id -> count (absent: default)
    sun: tuple[SunBeam, ...] = ()
    # The sun's beams cast shadows: a surface is lit by a beam only where nothing opaque lies
    # between it and the beam's light (window glass lets it through). The lamps cast none.
    sun_shadows: bool = False


def kelvin_to_rgb(kelvin: float) -> RGB:
    """An approximate black-body colour (Tanner Helland's fit), scaled so its largest channel is 1."""
    t = kelvin / 100.0
    r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    g = 99.4708025861 * np.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * np.log(t - 10) - 305.0447927307)
    rgb = np.clip(np.array([r, g, b], dtype=np.float64), 0.0, 255.0)
    rgb = rgb / rgb.max()
    return (round(float(rgb[0]), 4), round(float(rgb[1]), 4), round(float(rgb[2]), 4))


class LightingRandomizer(Randomizer):
    """Lamp intensity and colour, lights per room, and a sun through the windows."""

    kind: Literal["lighting"] = "lighting"
    intensity: FloatRange = Field(default=(0.6, 1.4), description="times the default intensity")
    temperature_k: Annotated[FloatRange, within("temperature_k", 1000.0, 40000.0, "K")] = Field(
        default=(2700.0, 6500.0), description="the lamps' colour temperature"
    )
    lights_per_room: Annotated[IntRange, within("lights_per_room", 1, 4)] = Field(
        default=(2, 4), description="lights under each ceiling"
    )
    sun_probability: float = Field(default=0.5, ge=0.0, le=1.0, description="share of scenes with a sun")
    sun_intensity: FloatRange = Field(default=(20.0, 60.0), description="candela per window's beam")
    sun_elevation_deg: Annotated[FloatRange, within("sun_elevation_deg", 0.0, 89.0, "degrees")] = Field(
        default=(15.0, 50.0), description="the sun above the horizon"
    )
    sun_shadows: bool = Field(
        default=True,
        description="the sun casts shadows: it shines from outside through the window, so walls block "
        "it and the window frame, furniture and people shade the floor; off: a beam just inside the glass",
    )

    @field_validator("intensity", "sun_intensity")
    @classmethod
    def _positive(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[0] < 0:
            raise ValueError("intensities must not be negative")
        return v

    def scene(self, scene, rng: np.random.Generator):
        scale = uniform(rng, self.intensity)
        kelvin = uniform(rng, self.temperature_k)
        lo, hi = self.lights_per_room
        counts = {room.id: int(rng.integers(lo, hi + 1)) for room in scene.record.rooms}
        sunny = bool(rng.uniform() < self.sun_probability)
        sun_power = uniform(rng, self.sun_intensity)
        elevation = np.radians(uniform(rng, self.sun_elevation_deg))
        beams = []
        if sunny:
            daylight = kelvin_to_rgb(5800.0)
            for window in (o for o in scene.record.openings if o.kind == "window"):
                beams.append(self._beam(window, elevation, sun_power, daylight))
        shadows = self.sun_shadows and bool(beams)
        lighting = SceneLighting(scale, kelvin_to_rgb(kelvin), counts, tuple(beams), shadows)
        drawn: dict[str, Any] = {
            "intensity_scale": round(scale, 4),
            "temperature_k": round(kelvin, 1),
            "lights_per_room": counts,
            "sun_windows": len(beams),
            "sun_intensity": round(sun_power, 3) if beams else 0.0,
        }
        return replace(scene, lighting=lighting), drawn

    def _beam(self, window: Opening, elevation: float, candela: float, color: RGB) -> SunBeam:
        """The sun's beam through one window, `elevation` (radians) above the horizon."""
        inward = np.asarray(window.normal, dtype=np.float64)
        direction = inward * np.cos(elevation) - np.array([0.0, 0.0, np.sin(elevation)])
        centre = np.asarray(window.center, dtype=np.float64)
        if not self.sun_shadows:
            # Inside the glass, not outside: without shadows a light outside would shine through
            # the whole wall (and through the opaque pane, were it drawn as blocking).
            position = centre + inward * SUN_INSIDE_M
            return SunBeam(_tuple(position), _tuple(direction), candela, color)
        # Outside, on the line through the window's centre: with shadows the wall around the
        # window blocks the beam, so what comes in has the window's shape, frame and mullions
        # included. The cone is opened to cover the whole window at full strength.
        position = centre - direction * SUN_OUTSIDE_M
        corner = np.hypot(window.width / 2, window.height / 2)
        inner = np.degrees(np.arctan2(corner, SUN_OUTSIDE_M)) + SUN_CONE_MARGIN_DEG
        # The floor where the beam's axis lands is lit as brightly as by the unshadowed beam:
        # the light stands farther off, so it is brighter by the square of the distances' ratio
        # (the floor at z = 0: homes have one storey).
        to_floor = centre[2] / max(np.sin(elevation), 1e-3)
        gain = ((SUN_OUTSIDE_M + to_floor) / to_floor) ** 2
        return SunBeam(
            _tuple(position),
            _tuple(direction),
            round(float(candela * gain), 6),
            color,
            cone_deg=round(float(inner + SUN_SOFT_EDGE_DEG), 4),
            inner_cone_deg=round(float(inner), 4),
        )


def _tuple(v: np.ndarray) -> tuple[float, float, float]:
    return (round(float(v[0]), 6), round(float(v[1]), 6), round(float(v[2]), 6))
