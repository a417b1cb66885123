"""One annotator's own 3D marks (`client.scene`): chosen person and target, their relations, the camera."""

from __future__ import annotations

from typing import Any

import numpy as np
import viser
import viser.transforms as vtf

from annotate.annotation_scene import AnnotationScene, SceneEntity
from annotate.app.video import Video

PERSON_HIGHLIGHT = (255, 215, 0)
TARGET_HIGHLIGHT = (0, 200, 255)
RELATION_COLOUR = (0, 150, 255)
FRUSTUM_COLOUR = (255, 215, 0)
GROW_M = 0.1  # highlight boxes are this much larger than the entity's box


def wxyz(rotation) -> np.ndarray:
    return vtf.SO3.from_matrix(np.asarray(rotation, float)).wxyz


class Overlay:
    """Client-scoped nodes: nobody else sees them, and none is clickable, so clicks reach the boxes."""

    def __init__(self, scene_api: viser.SceneApi, scene: AnnotationScene, video: Video | None) -> None:
        self.api, self.scene = scene_api, scene
        self.handles: dict[str, Any] = {}  # role -> the scene handle showing it now
        self._boxes: dict[str, Any] = {}  # "role/entity id" -> that entity's highlight box
        self._shown: dict[str, Any] = {}  # role -> what it shows, to skip unchanged updates
        self.frustum = None
        if video is not None:
            rotation, position = video.pose(0)
            self.frustum = scene_api.add_camera_frustum(
                "/annotate/camera", fov=video.fov, aspect=video.aspect, scale=0.3, thickness=0.015,
                color=FRUSTUM_COLOUR, wxyz=rotation, position=position, visible=False,
            )  # fmt: skip

    def show_camera(self, rotation: np.ndarray, position: np.ndarray) -> None:
        if self.frustum is not None:
            self.frustum.wxyz, self.frustum.position = rotation, position

    def update(self, person: str | None, target: str | None, related: tuple[str, ...]) -> None:
        """Highlight `person` and `target`; draw lines from the person's head to what they relate to.

        Every node is made once and then shown, hidden or (the lines) reshaped: making a viser
        node costs far more than updating one (its creation message, then type hints on its
        first update), and moving one costs viser's pose checks, while this runs on every
        choice and every add of every annotator.
        """
        if self.frustum is not None and not self.frustum.visible:
            self.frustum.visible = True  # viser sends a visibility message on every set, changed or not
        self._place("person", person)
        self._place("target", target)
        self._relations(person, related)

    def prepare(self) -> None:
        """Make every highlight box now, hidden (at login): a choice then only shows one."""
        for role, entities in (("person", self.scene.humans), ("target", self.scene.targets)):
            for entity in entities:
                key = f"{role}/{entity.id}"
                if key not in self._boxes:
                    self._boxes[key] = self._box(role, entity, visible=False)

    def clear(self) -> None:
        for role in list(self._shown):
            self._shown[role] = None
            self._hide(role)
        if self.frustum is not None:
            self.frustum.visible = False

    @property
    def shown(self) -> dict[str, Any]:
        """What each role's node shows now (None: hidden)."""
        return {role: key for role, key in self._shown.items() if key is not None}

    def _hide(self, role: str) -> None:
        handle = self.handles.get(role)
        if handle is not None and handle.visible:
            handle.visible = False

    def _place(self, role: str, entity_id: str | None) -> None:
        """Show `role`'s box on `entity_id`: one box per entity (made by `prepare`, or here on its
        first choice), shown or hidden by a visibility message: a choice sets no pose or size."""
        if self._shown.get(role) == entity_id:
            return  # unchanged: send nothing
        self._hide(role)
        self._shown[role] = entity_id
        if entity_id is None:
            return
        key = f"{role}/{entity_id}"
        handle = self._boxes.get(key)
        if handle is None:
            handle = self._boxes[key] = self._box(role, self.scene.entity(entity_id))
        elif not handle.visible:
            handle.visible = True
        self.handles[role] = handle

    def _relations(self, person: str | None, related: tuple[str, ...]) -> None:
        """One segment per target, fixed in number and order: a target not related is a
        zero-length segment inside the person's head sphere, so an add updates one array of
        one node (same shape, so the colours stay valid) instead of remaking the node."""
        key = (person, related) if person is not None and related else None
        if self._shown.get("relations") == key:
            return
        self._shown["relations"] = key
        if key is None:
            self._hide("relations")
            return
        start = np.asarray(self.scene.entity(person).point, np.float32)
        wanted = set(related)
        ends = [e.point if e.id in wanted else start for e in self.scene.targets]
        segments = np.stack([np.broadcast_to(start, (len(ends), 3)), np.asarray(ends, np.float32)], axis=1)
        handle = self.handles.get("relations")
        if handle is None:
            self.handles["relations"] = self.api.add_line_segments(
                "/annotate/relations", segments, RELATION_COLOUR, thickness=0.02
            )
            return
        handle.points = segments
        if not handle.visible:
            handle.visible = True

    def _box(self, role: str, entity: SceneEntity, visible: bool = True):
        colour = PERSON_HIGHLIGHT if role == "person" else TARGET_HIGHLIGHT
        return self.api.add_box(
            f"/annotate/{role}/{entity.id}", color=colour, dimensions=_grown(entity),
            opacity=0.35, wxyz=wxyz(entity.box.rotation), position=entity.box.center, cast_shadow=False,
            receive_shadow=False, visible=visible,
        )  # fmt: skip


def _grown(entity: SceneEntity) -> tuple[float, float, float]:
    """A highlight's size: the entity's box grown by `GROW_M`, so it shows around the wireframe."""
    x, y, z = (float(v) + GROW_M for v in entity.box.extent)
    return (x, y, z)
