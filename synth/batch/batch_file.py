"""`batch.json`: what a benchmark batch is made of (its seed, config and scenes); a rerun must
match it to resume. The runner writes it and the summary reads it."""

from __future__ import annotations

from pydantic import Field

from s3dsg.schema import Versioned
from synth.config import SynthConfig

BATCH_FILE = "batch.json"


def scene_folder(index: int) -> str:
    return f"scene_{index:03d}"


class BatchScene(Versioned):
    index: int = Field(ge=0)
    name: str
    seed: int = Field(ge=0)
    config: SynthConfig


class BatchFile(Versioned):
    """`batch.json`: what the batch is made of; a rerun must match it to resume."""

    seed: int = Field(ge=0)
    preset: str
    formats: list[str]
    config: SynthConfig = Field(description="the batch's config before plan_batch varies it per scene")
    scenes: list[BatchScene]
