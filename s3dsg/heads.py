"""The head-observation file format (docs/dataset-format.md, "Head observations"): written by
the generator's render step or any head-pose estimator, read by the pipeline's head sources.

One JSON file per frame. Each head: its centre in the camera frame (OpenCV axes, metres),
its rotation as a head-to-camera matrix, the 2D head box and the visible fraction. The head
frame is a camera at the eyes: +X to the person's right, +Y down, +Z forward (the face's
direction), so `rotation[:, 2]` is the gaze in camera axes and
`camera_to_world @ [[R, c], [0, 1]]` is the person's own viewpoint in the world.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from s3dsg.geometry import Matrix3, Vec3
from s3dsg.schema import Versioned


class HeadObservation(BaseModel):
    model_config = ConfigDict(extra="forbid")

    center: Vec3 = Field(description="head centre, camera frame (OpenCV axes), metres")
    rotation: Matrix3 = Field(description="head-to-camera rotation, row-major; column 2 = gaze")
    box: tuple[float, float, float, float] = Field(description="head box in pixels: x0, y0, x1, y1")
    visible_fraction: float = Field(ge=0.0, le=1.0, description="share of the head's pixels not occluded")
    confidence: float = Field(default=1.0, ge=0.0, le=1.0)

    def rotation_matrix(self) -> np.ndarray:
        return np.asarray(self.rotation, dtype=float)

    def gaze(self) -> np.ndarray:
        """Unit gaze direction in camera axes."""
        return self.rotation_matrix()[:, 2]


class HeadObservationsFile(Versioned):
    """`frames/heads/%06d.json`: the heads seen in one frame."""

    frame: int = Field(ge=0)
    source: str = Field(default="oracle", description="what produced it: oracle, 6drepnet360, ...")
    heads: list[HeadObservation] = Field(default_factory=list)
