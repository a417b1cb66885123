"""What a detector returns for one frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

# Class names a detector may give people (open-vocabulary detectors vary in wording).
PERSON_CLASSES = frozenset({"person", "human", "man", "woman", "child", "people", "boy", "girl"})


def is_person(class_name: str) -> bool:
    return class_name.strip().lower() in PERSON_CLASSES


@dataclass(frozen=True)
class Detection:
    """One detected entity in one frame: class, full-image boolean mask, box, confidence."""

    class_name: str
    mask: np.ndarray  # HxW bool
    xyxy: tuple[float, float, float, float]  # pixels, x0 y0 x1 y1
    confidence: float = 1.0

    @property
    def is_person(self) -> bool:
        return is_person(self.class_name)

    @property
    def area(self) -> int:
        return int(self.mask.sum())


class Detector(Protocol):
    """A source of per-frame detections over one dataset."""

    name: str

    def detect(self, frame: int) -> list[Detection]:
        """The frame's detections (people included), in a stable order."""
        ...
