"""Scene entities: objects and humans, each a graph node with a stable id."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from s3dsg.geometry import Box3D, Matrix4, UnitVec3, Vec3, check_rigid

EntityId = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z_][A-Za-z0-9_]*$",
        max_length=64,
        description="stable id; also a valid USD prim name",
    ),
]

Posture = Literal["standing", "sitting", "lying", "kneeling", "crouching", "other"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Entity(_Model):
    """What objects and humans share: identity, class, box and centre."""

    id: EntityId
    instance_id: int = Field(ge=1, le=65535, description="value in 16-bit instance masks; 0 is none")
    class_name: str = Field(min_length=1, description="open-vocabulary name, e.g. 'armchair'")
    semantic_class: str = Field(min_length=1, description="taxonomy label in semantic masks")
    box: Box3D
    center: Vec3 | None = Field(default=None, description="defaults to the box centre")
    point_cloud: str | None = Field(default=None, description="PLY path relative to the dataset root")

    @model_validator(mode="after")
    def _default_center(self) -> Entity:
        if self.center is None:
            self.center = self.box.center
        return self


class ObjectNode(Entity):
    """A non-human entity: furniture, appliances, small objects, structure."""

    kind: Literal["object"] = "object"
    room: str | None = None
    affordances: list[str] = Field(default_factory=list)


class BodyParameters(_Model):
    """Parameters of the body model that produced the mesh (e.g. anny's phenotype)."""

    model: str = Field(default="anny", description="body model name")
    phenotype: dict[str, float] = Field(
        default_factory=dict, description="e.g. gender, age, muscle, weight, height, proportions"
    )
    pose: dict[str, Vec3] = Field(
        default_factory=dict,
        description="bone name -> local rotation as an axis-angle vector (rad)",
    )
    model_to_world: Matrix4 | None = Field(
        default=None,
        description="the body model's frame to the world, 4x4 row-major (column vectors): with the "
        "phenotype and pose it gives the posed body (keypoints of an edited stage); None where unknown",
    )

    @field_validator("model_to_world")
    @classmethod
    def _rigid(cls, value: Matrix4 | None) -> Matrix4 | None:
        if value is not None:
            check_rigid(np.asarray(value, dtype=np.float64))
        return value


class HumanState(_Model):
    """A person's state, in world coordinates (metres, Z up)."""

    body: BodyParameters = Field(default_factory=BodyParameters)
    posture: Posture
    head_position: Vec3
    gaze_direction: UnitVec3
    activity: str | None = Field(default=None, description="free-text description, e.g. 'watching TV'")
    facial_actions: dict[str, float] = Field(
        default_factory=dict,
        description="blendshape weights of a still face, e.g. {'jawOpen': 0.0}",
    )


class HumanNode(Entity):
    """A person in the scene."""

    kind: Literal["human"] = "human"
    class_name: str = "person"
    semantic_class: str = "person"
    state: HumanState
