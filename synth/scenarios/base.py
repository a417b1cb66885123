"""What a scenario template returns: people to place, and the relations that follow."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from s3dsg.scene import Opening, Room
from synth.layout.placement import Item

# Template kinds a scenario may ask for by one name: "tv" finds a TV on a stand or on the wall.
KIND_GROUPS = {"tv": {"tv", "tv_wall"}}


@dataclass
class PersonPlan:
    """One person a scenario wants: where, in which pose, looking at what, doing what."""

    pose: str
    position: np.ndarray  # anchor: feet (standing), hips (sitting) or body centre (lying)
    facing: np.ndarray
    support: str | None  # entity id the body rests on (a floor for standing)
    support_height: float
    activity: str
    relations: list[tuple[str, str, str]]  # (frame, target, phrase); target an entity id or "@k"/"@held"
    gaze: str | None = None  # entity id, "@k" (that person's head) or "@held"
    held: str | None = None  # kind of small object held in the hands ("book", "phone")
    speaking: bool = False


@dataclass
class Home:
    """What scenarios may use: rooms, placed items, and which anchors are taken."""

    rooms: list[Room]
    items: list[Item]
    floors: dict[str, str]  # room id -> floor entity id
    taken: set[tuple[str, int]] = field(default_factory=set)  # (entity id, anchor index)
    openings: list[Opening] = field(default_factory=list)  # doors (joining two rooms) and windows

    def in_room(self, room: Room, kind: str) -> list[Item]:
        kinds = KIND_GROUPS.get(kind, {kind})
        return [it for it in self.items if it.room == room.id and it.kind in kinds]

    def free_anchors(self, item: Item, kind: str) -> list[tuple[int, np.ndarray, np.ndarray]]:
        return [
            (i, position, facing)
            for i, (k, position, facing) in enumerate(item.world_anchors())
            if k == kind and (item.entity_id, i) not in self.taken
        ]


Template = Callable[[Home, Room, np.random.Generator], list[PersonPlan]]


@dataclass(frozen=True)
class Scenario:
    """A named template, the room types it suits and the frames it produces."""

    name: str
    rooms: tuple[str, ...]
    frames: tuple[str, ...]
    people: int
    template: Template
