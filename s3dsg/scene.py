"""The composed scene's record: rooms, openings, placed objects, posed people, ground truth.

Renderer-agnostic (geometry lives in the USD stage); `to_graph()` gives the ground-truth
Social 3D Scene Graph.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from s3dsg.entities import EntityId, HumanNode, ObjectNode
from s3dsg.geometry import Matrix4, UnitVec3, Vec3
from s3dsg.graph import SocialSceneGraph
from s3dsg.relations import Relation, RelationshipsFile, SpatialRelation
from s3dsg.schema import Versioned

AssetCategory = Literal["structure", "furniture", "appliance", "small_object"]
AnchorKind = Literal["seat", "lie", "stand", "screen", "use", "support", "view"]
IDENTITY4: Matrix4 = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0))


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Room(_Model):
    """An axis-aligned rectangular room; floor at z = 0."""

    id: EntityId
    type: str
    lower: tuple[float, float]
    upper: tuple[float, float]
    ceiling_height: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> Room:
        if not (self.lower[0] < self.upper[0] and self.lower[1] < self.upper[1]):
            raise ValueError(f"room {self.id}: lower corner must be below and left of the upper one")
        return self

    @property
    def area(self) -> float:
        return (self.upper[0] - self.lower[0]) * (self.upper[1] - self.lower[1])

    def contains_xy(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (
            self.lower[0] + margin <= x <= self.upper[0] - margin
            and self.lower[1] + margin <= y <= self.upper[1] - margin
        )


class Opening(_Model):
    """A door or window set into a wall."""

    id: EntityId
    kind: Literal["door", "window"]
    rooms: list[EntityId] = Field(min_length=1, max_length=2, description="rooms it joins or belongs to")
    center: Vec3 = Field(description="centre of the opening (m, world)")
    width: float = Field(gt=0)
    height: float = Field(gt=0)
    normal: UnitVec3 = Field(description="horizontal wall normal")


class Anchor(_Model):
    """A place where a person interacts with an object, in world coordinates."""

    kind: AnchorKind
    position: Vec3
    facing: UnitVec3 = Field(description="the direction a person there faces (or a screen's normal)")


class SceneObject(ObjectNode):
    """An object placed from an asset."""

    asset_id: str
    category: AssetCategory
    pose: Matrix4 = Field(default=IDENTITY4, description="asset-local to world, 4x4 row-major")
    size: Vec3 = Field(description="the asset's drawn size (m): width x depth x height")
    anchors: list[Anchor] = Field(default_factory=list)
    parent: EntityId | None = Field(default=None, description="the object it rests on")


class HumanFrame(_Model):
    """A person's head and face in one frame: bodies are still, faces move."""

    frame: int = Field(ge=0)
    head_position: Vec3
    gaze_direction: UnitVec3
    facial_actions: dict[str, float] = Field(default_factory=dict)


class ScenePerson(HumanNode):
    """A posed person with the scenario that placed them."""

    scenario: str = Field(description="the scenario template that placed this person")
    support: EntityId | None = Field(default=None, description="what the body rests on")
    gaze_target: EntityId | None = None
    speaking: bool = False
    track: list[HumanFrame] = Field(default_factory=list)


class SceneRecord(Versioned):
    """Everything the composer decided, with the seed and config that decided it."""

    scene_id: str
    seed: int
    config: dict[str, Any]
    rooms: list[Room]
    openings: list[Opening] = Field(default_factory=list)
    objects: list[SceneObject] = Field(default_factory=list)
    humans: list[ScenePerson] = Field(default_factory=list)
    relationships: list[Relation] = Field(default_factory=list)
    spatial_relations: list[SpatialRelation] = Field(
        default_factory=list,
        description="what rests on, hangs on or is held by what (3DSSG's support edges): "
        "predicates `on`, `hanging on`, `held by`",
    )

    @model_validator(mode="after")
    def _check(self) -> SceneRecord:
        self.to_graph()  # ids unique, edges resolve, subjects human
        return self

    def entity(self, entity_id: str) -> SceneObject | ScenePerson:
        for e in (*self.objects, *self.humans):
            if e.id == entity_id:
                return e
        raise KeyError(entity_id)

    def to_graph(self) -> SocialSceneGraph:
        """The ground-truth graph: objects, people and their activity edges."""
        return SocialSceneGraph(
            scene_id=self.scene_id,
            objects=[ObjectNode(**o.model_dump(include=set(ObjectNode.model_fields))) for o in self.objects],
            humans=[HumanNode(**h.model_dump(include=set(HumanNode.model_fields))) for h in self.humans],
            spatial_edges=self.spatial_relations,
            activity_edges=self.relationships,
        )

    def relationships_file(self) -> RelationshipsFile:
        return RelationshipsFile(scene_id=self.scene_id, relationships=self.relationships)
