"""Per scene: the robot camera's horizontal field of view and height, and its exposure.

Field of view and height change what the frames show, masks included (not photometric):
they go into the camera settings the path is planned with and so into
`camera/intrinsics.json` and `camera/trajectory.json` as usual. The exposure (in stops,
drawn once per scene) scales every frame's light before any sensor noise.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from synth.randomizers.base import FloatRange, FrameContext, Randomizer, uniform, within
from synth.randomizers.photometry import to_linear, to_srgb


class CameraRandomizer(Randomizer):
    """Horizontal FOV, robot camera height and exposure, per scene."""

    kind: Literal["camera"] = "camera"
    hfov_deg: Annotated[FloatRange, within("hfov_deg", 10.0, 150.0, "degrees", open_ends=True)] = Field(
        default=(60.0, 90.0), description="horizontal field of view"
    )
    robot_height_m: Annotated[FloatRange, within("robot_height_m", 0.3, 2.0, "m")] = Field(
        default=(0.9, 1.5), description="camera height above the floor"
    )
    exposure_ev: Annotated[FloatRange, within("exposure_ev", -4.0, 4.0, "stops")] = Field(
        default=(-0.7, 0.7), description="exposure in stops (0: as rendered)"
    )

    frame_order = 0
    photometric = False

    def camera(self, camera, rng: np.random.Generator):
        drawn: dict[str, Any] = {
            "hfov_deg": round(uniform(rng, self.hfov_deg), 3),
            "robot_height_m": round(uniform(rng, self.robot_height_m), 3),
            "exposure_ev": round(uniform(rng, self.exposure_ev), 3),
        }
        changed = camera.model_copy(update={k: drawn[k] for k in ("hfov_deg", "robot_height_m")})
        return changed, drawn

    def frame(self, images, context: FrameContext, rng: np.random.Generator):
        ev = float(context.scene_draws.get(self.kind, {}).get("exposure_ev", 0.0))
        if ev == 0.0:
            return images
        return replace(images, rgb=to_srgb(to_linear(images.rgb) * np.float32(2.0**ev)))
