"""What an offline reasoner gets beside the prompt: robot-observable measurements.

Built by the pipeline from detections, depth, poses and head observations only; passed as
`ReasonerCall.context` and never sent to a server.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.reason.context import HeadPose, Visible
from pipeline.reason.perception import Mark


@dataclass(frozen=True)
class Contact:
    """A map node touching a person's reconstructed body."""

    node: str
    class_name: str
    points: int  # the person's points within reach of the node
    height: float  # mean height (m above the floor) of those points


@dataclass(frozen=True)
class PersonGeometry:
    """A reconstructed person's shape, fused over all frames."""

    node: str
    head_height: float  # top of the body's points above the floor
    extent_xy: float  # largest horizontal extent
    extent_z: float
    contacts: tuple[Contact, ...] = ()
    mouth_motion: float | None = None  # median over the sequence's well-registered face readings
    beneath: tuple[Contact, ...] = ()  # map nodes with points under and around the body's lowest part


@dataclass(frozen=True)
class PersonCue:
    mark: int
    node: str
    geometry: PersonGeometry
    head: HeadPose | None
    mouth_motion: float | None


@dataclass(frozen=True)
class FrameContext:
    """describe / propose / describe_propose / relate: the frame's people and marked entities."""

    people: tuple[PersonCue, ...]
    marks: tuple[Mark, ...]
    pairs: tuple[tuple[int, int], ...] = ()
    descriptions: dict[int, object] = field(default_factory=dict)  # mark -> BehaviourDescription


@dataclass(frozen=True)
class SolveContext:
    person: PersonCue
    phrase: str
    visible: tuple[Visible, ...]
    centres: dict[str, np.ndarray] = field(default_factory=dict)
    speaking: frozenset[str] = frozenset()  # people the frame's behaviour descriptions call speaking
