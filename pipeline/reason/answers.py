"""The answers' schemas (pydantic), sent to servers as strict JSON schemas.

Marks are the integers drawn on the image (set-of-marks): people and objects share one
numbering per frame. Every field is required and extra fields are refused, as OpenAI's strict
structured outputs demand; "none" is an explicit null.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class _Answer(BaseModel):
    model_config = ConfigDict(extra="forbid")


class BehaviourDescription(_Answer):
    person: int = Field(description="the person's mark")
    posture: str = Field(description="e.g. upright, leaning, reclined")
    gaze: str = Field(description="where and how the person looks, e.g. 'toward the screen ahead'")
    physical_state: str = Field(description="e.g. standing, sitting, lying")
    social_attributes: list[str] = Field(description="e.g. 'speaking', 'attentive', 'relaxed'")
    summary: str = Field(description="one sentence on what the person seems to be doing")


class Descriptions(_Answer):
    people: list[BehaviourDescription]


class LocalActivity(_Answer):
    person: int = Field(description="the person's mark")
    target: int = Field(description="the mark of the entity the activity involves, seen in this image")
    phrase: str = Field(description="a short verb phrase, e.g. 'sitting on', 'talking to'")


class RemoteActivity(_Answer):
    person: int = Field(description="the person's mark")
    phrase: str = Field(description="an activity whose target is not confirmable in this image")


class Proposals(_Answer):
    local: list[LocalActivity]
    remote: list[RemoteActivity]


class DescribedProposals(_Answer):
    """ReaSoN without a separate behaviour description: one call does both."""

    people: list[BehaviourDescription]
    local: list[LocalActivity]
    remote: list[RemoteActivity]


class SolverChoice(_Answer):
    target: str | None = Field(description="id of the chosen entity from the partial graph, or null")
    phrase: str | None = Field(description="the activity phrase refined for that target, or null")
    reason: str = Field(description="one short sentence")


class PairRelations(_Answer):
    """CGH: relations between node pairs co-occurring in one frame."""

    relations: list[LocalActivity]


class QueryAnswer(_Answer):
    """Social scene understanding: at most two node ids."""

    answers: list[str] = Field(max_length=2)
    reason: str
