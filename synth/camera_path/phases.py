"""The route's legs and what each is for: the link between where the robot goes and where it looks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Phase:
    """What a stretch of the route is for: moving, watching a room's people, or showing a
    remote target without its subjects."""

    kind: str  # "move", "watch" or "remote"
    room: str
    target: str | None = None
    subjects: tuple[str, ...] = ()  # watch: the room's people; remote: the target's subjects


@dataclass
class Leg:
    duration: float
    points: list[np.ndarray]  # one point for a stop, the polyline for a move
    phase: Phase
