"""Write a composed scene: USD stage, scene record, ground truth, config and seed, plan."""

from __future__ import annotations

import json
from pathlib import Path

from s3dsg.io import atomic_write_text, write_model

COMPOSE_FILES = {
    "scene.usda": "the USD stage: Z-up, metres, default prim /World; one Xform per entity",
    "scene.json": "the scene record (SceneRecord): rooms, openings, objects, people and their states",
    "relationships.json": "ground-truth activity relations (RelationshipsFile)",
    "config.json": "the resolved config and the seed that produced this output",
    "plan.png": "top-down plan: rooms, furniture, people with gaze arrows, relations by frame",
}


def config_document(config, seed: int) -> dict:
    """What `config.json` holds: the seed and the resolved config."""
    return {"seed": seed, "config": config.model_dump(mode="json")}


def write_composed(out: Path, composed, config, seed: int) -> dict[str, Path]:
    """Write every compose output under `out`, each file atomically."""
    from synth.usd.write import write_stage
    from synth.viewers.plan_image import write_plan

    out.mkdir(parents=True, exist_ok=True)
    record = composed.record
    paths = {
        "config.json": atomic_write_text(
            out / "config.json", json.dumps(config_document(config, seed), indent=2, sort_keys=True) + "\n"
        ),
        "scene.json": write_model(out / "scene.json", record),
        "relationships.json": write_model(out / "relationships.json", record.relationships_file()),
        "scene.usda": write_stage(out, record, composed.geometry, composed.textures, filename="scene.usda"),
        "plan.png": write_plan(out / "plan.png", record),
    }
    return paths
