"""The id tables agree: the instance table with the semantic classes and scene.json, and the
instance ids the masks show with both."""

from __future__ import annotations

from s3dsg.dataset import FRAME_FILES, INSTANCES, SEMANTIC_CLASSES, InstanceTable, SemanticClasses
from synth.checks.checked_dataset import CheckedDataset
from synth.checks.frame_checks import FrameResult


def check_ids(ds: CheckedDataset) -> None:
    table: InstanceTable | None = ds.models.get(INSTANCES)
    classes: SemanticClasses | None = ds.models.get(SEMANTIC_CLASSES)
    entities = ds.entities()
    if table and classes:
        names = {c.index: c.name for c in classes.classes}
        for e in table.instances:
            name = names.get(e.semantic_index, f"not in {SEMANTIC_CLASSES}")
            if name != e.semantic_class:
                ds.add(
                    INSTANCES,
                    f"instance {e.instance_id}: semantic index {e.semantic_index} is {name!r}, "
                    f"not {e.semantic_class!r}",
                )
    if table and entities is not None:
        for e in table.instances:
            entity = entities.get(e.entity_id)
            if entity is None:
                ds.add(INSTANCES, f"instance {e.instance_id}: entity {e.entity_id} is not in scene.json")
            elif entity.instance_id != e.instance_id or entity.kind != e.kind:
                ds.add(
                    INSTANCES,
                    f"instance {e.instance_id}: scene.json gives {e.entity_id} instance id "
                    f"{entity.instance_id} ({entity.kind})",
                )


def check_mask_ids(ds: CheckedDataset, frames: list[int], results: dict[int, FrameResult]) -> None:
    """Each instance id the masks show, once (at the first frame showing it), is listed in both."""
    table: InstanceTable | None = ds.models.get(INSTANCES)
    entities = ds.entities()
    first_seen: dict[int, int] = {}
    for f in frames:
        for iid in results[f].instance_ids:
            first_seen.setdefault(iid, f)
    listed = {e.instance_id for e in table.instances} if table else None
    in_scene = {e.instance_id for e in entities.values()} if entities is not None else None
    for iid, f in sorted(first_seen.items()):
        where = FRAME_FILES["instance"].format(frame=f)
        if listed is not None and iid not in listed:
            ds.add(where, f"instance id {iid} is not in {INSTANCES}")
        if in_scene is not None and iid not in in_scene:
            ds.add(where, f"instance id {iid} belongs to no entity in scene.json")
