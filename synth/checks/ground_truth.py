"""The ground truth refers to what exists: each relation's subject and object is in scene.json
and has a point cloud; each query's answer is a person in scene.json."""

from __future__ import annotations

from typing import Any

from s3dsg.dataset import INSTANCE_CLOUD, QUERIES, RELATIONSHIPS
from s3dsg.queries import QueriesFile
from s3dsg.relations import RelationshipsFile
from synth.checks.checked_dataset import CheckedDataset
from synth.checks.file_decoding import decode_file


def check_relations(ds: CheckedDataset) -> None:
    relations: RelationshipsFile | None = ds.models.get(RELATIONSHIPS)
    if relations is None:
        return
    entities = ds.entities()
    checked: dict[str, str | None] = {}
    for rel in relations.relationships:
        for role, entity_id in (("subject", rel.subject), ("object", rel.object)):
            if entities is not None and entity_id not in entities:
                ds.add(
                    RELATIONSHIPS,
                    f"relation {rel.subject} {rel.frame} {rel.object}: {role} {entity_id} "
                    "is not in scene.json",
                )
                continue
            if entity_id not in checked:
                checked[entity_id] = _point_cloud_problem(ds, entity_id, entities)
            if checked[entity_id]:
                ds.add(
                    RELATIONSHIPS,
                    f"relation {rel.subject} {rel.frame} {rel.object}: {role} {entity_id} "
                    f"has no point cloud ({checked[entity_id]})",
                )


def _point_cloud_problem(ds: CheckedDataset, entity_id: str, entities: dict[str, Any] | None) -> str | None:
    entity = entities.get(entity_id) if entities else None
    rel = (entity.point_cloud if entity is not None else None) or INSTANCE_CLOUD.format(entity_id=entity_id)
    path = ds.root / rel
    if not path.is_file():
        return f"{rel} is missing"
    try:
        points = decode_file(path)
    except (ValueError, OSError) as exc:
        return f"{rel} does not decode: {exc}"
    return f"{rel} has no points" if len(points) == 0 else None


def check_queries(ds: CheckedDataset) -> None:
    queries: QueriesFile | None = ds.models.get(QUERIES)
    entities = ds.entities()
    if queries is None or entities is None:
        return
    for query in queries.queries:
        for answer in query.answers:
            if answer not in entities:
                ds.add(QUERIES, f"query {query.id}: answer {answer} does not exist in scene.json")
            elif entities[answer].kind != "human":
                ds.add(QUERIES, f"query {query.id}: answer {answer} is not a human (it is an object)")
