"""What the query rules read: distances to boxes, the nouns of objects, the scene's people,
relations and rooms (`Facts`), and when a best answer is clear (`clear_best`)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable

import numpy as np

from s3dsg.geometry import Box3D
from s3dsg.relations import Relation
from s3dsg.scene import SceneObject, ScenePerson, SceneRecord

MARGIN_M = 0.5  # the runner-up is at least this much farther (or nearer, for "farthest")...
MARGIN_RATIO = 1.3  # ...and this many times as far
ROOM_MARGIN_M = 0.2  # a person this close to a room's edge is not clearly in one room
NOT_LANDMARKS = {"floor", "ceiling", "wall", "rug"}
NOUNS = {
    "tv": "TV", "tv_stand": "TV stand", "sofa": "sofa", "bed": "bed", "lamp": "lamp",
    "plant": "plant", "counter": "kitchen counter", "sink": "sink", "chair": "chair",
}  # fmt: skip


def box_distance(box: Box3D, point: np.ndarray) -> float:
    """Distance from a point to an oriented box (0 inside it)."""
    local = (np.asarray(point, float) - np.asarray(box.center)) @ np.asarray(box.rotation)
    half = np.asarray(box.extent) / 2
    return float(np.linalg.norm(local - np.clip(local, -half, half)))


def noun(obj: SceneObject) -> str:
    """What a question calls an object: 'TV' for both kinds of television, 'dining table'."""
    if obj.semantic_class in NOUNS:
        return NOUNS[obj.semantic_class]
    return obj.class_name.removeprefix("round ").removeprefix("square ")


class Facts:
    """The scene as the rules see it: people, relations by subject, rooms and nouns."""

    def __init__(self, record: SceneRecord) -> None:
        self.record = record
        self.humans: list[ScenePerson] = list(record.humans)
        self.objects = {o.id: o for o in record.objects}
        self.human_ids = {h.id for h in self.humans}
        self.rels: dict[str, list[Relation]] = defaultdict(list)
        for r in record.relationships:
            self.rels[r.subject].append(r)
        types = [r.type for r in record.rooms]
        # a room is named only when its type is unique: "the kitchen"
        self.room_names = {r.id: r.type.replace("_", " ") for r in record.rooms if types.count(r.type) == 1}
        doors = {o.id: o.rooms for o in record.openings}
        self.object_rooms = {o.id: doors.get(o.id, [o.room] if o.room else []) for o in record.objects}
        self.rooms_by_position = {h.id: self._room_at(h) for h in self.humans}

    def cls(self, entity_id: str) -> str:
        """Semantic class of a relation target; 'person' for people."""
        return "person" if entity_id in self.human_ids else self.objects[entity_id].semantic_class

    def targets(self, h: ScenePerson, frame: str, cls: str | None = None) -> list[str]:
        return [
            r.object
            for r in self.rels[h.id]
            if r.frame == frame and (cls is None or self.cls(r.object) == cls)
        ]

    def does(self, h: ScenePerson, frame: str, cls: str | None = None) -> bool:
        return bool(self.targets(h, frame, cls))

    def who(self, rule: Callable[[ScenePerson], bool]) -> tuple[str, ...]:
        return tuple(h.id for h in self.humans if rule(h))

    def support_room(self, h: ScenePerson) -> str | None:
        """The room of what the person sits, stands or lies on."""
        obj = self.objects.get(h.support or "")
        return obj.room if obj else None

    def position_rooms(self) -> dict[str, str] | None:
        """Each person's room by position; None when anyone is not clearly inside one room."""
        out = {}
        for h in self.humans:
            x, y = h.box.center[0], h.box.center[1]
            inside = [r.id for r in self.record.rooms if r.contains_xy(x, y)]
            if len(inside) != 1 or not self._room(inside[0]).contains_xy(x, y, ROOM_MARGIN_M):
                return None
            out[h.id] = inside[0]
        return out

    def _room_at(self, h: ScenePerson) -> str | None:
        x, y = h.box.center[0], h.box.center[1]
        return next((r.id for r in self.record.rooms if r.contains_xy(x, y)), None)

    def _room(self, room_id: str):
        return next(r for r in self.record.rooms if r.id == room_id)

    def landmarks(self) -> list[tuple[SceneObject, str]]:
        """Objects a spatial question may name, each with a name that picks it out alone."""
        pool = [
            o
            for o in self.record.objects
            if o.semantic_class not in NOT_LANDMARKS
            and (o.category in ("furniture", "appliance") or o.semantic_class in ("window", "door"))
        ]
        out = []
        for o in pool:
            same = [p for p in pool if noun(p) == noun(o)]
            if len(same) == 1:
                out.append((o, f"the {noun(o)}"))
                continue
            for room in self.object_rooms[o.id]:
                in_room = [p for p in same if room in self.object_rooms[p.id]]
                if room in self.room_names and in_room == [o]:
                    out.append((o, f"the {noun(o)} in the {self.room_names[room]}"))
                    break
        return out


def clear_best(scores: dict[str, float], largest: bool = False) -> str | None:
    """The key with the smallest (or largest) score if it clearly beats the runner-up."""
    if len(scores) < 2:
        return None
    ranked = sorted(scores, key=scores.get, reverse=largest)
    best, runner = scores[ranked[0]], scores[ranked[1]]
    near, far = (runner, best) if largest else (best, runner)
    return ranked[0] if far - near >= MARGIN_M and far >= MARGIN_RATIO * near else None
