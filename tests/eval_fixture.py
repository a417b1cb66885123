"""Hand-built run folders and ground-truth datasets for the evaluation tests.

Clouds are lines of voxel centres along x (voxel 0.05 m): a block `(start, n)` occupies voxels
start..start+n-1 on the row (y, z), so overlaps and IoUs are exact by construction.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from s3dsg.entities import HumanNode, HumanState, ObjectNode
from s3dsg.geometry import Box3D
from s3dsg.graph import SocialSceneGraph
from s3dsg.io import atomic_write_bytes, atomic_write_text, write_model
from s3dsg.ply import CLOUD_DTYPE, encode_ply
from s3dsg.queries import QueriesFile, Query
from s3dsg.relations import Relation, RelationshipsFile

VOXEL = 0.05


def block(start: int, n: int, row: int = 0) -> np.ndarray:
    """Points at the centres of voxels start..start+n-1 along x, on row `row` (y)."""
    xs = (np.arange(start, start + n) + 0.5) * VOXEL
    pts = np.zeros(n, dtype=CLOUD_DTYPE)
    pts["x"], pts["y"], pts["z"] = xs, (row + 0.5) * VOXEL, 0.5 * VOXEL
    return pts


def write_cloud(path: Path, pts: np.ndarray) -> None:
    atomic_write_bytes(path, encode_ply(pts))


def rel(s: str, frame: str, o: str, kind: str = "local", phrase: str | None = None) -> Relation:
    return Relation(subject=s, frame=frame, object=o, kind=kind, phrase=phrase)


def make_gt(root: Path, clouds: dict[str, np.ndarray], relations: list[Relation], queries=None) -> Path:
    """A dataset with only what the scorer reads: relationships.json, entity clouds, queries."""
    for entity, pts in clouds.items():
        write_cloud(root / "pointclouds" / "instances" / f"{entity}.ply", pts)
    write_model(root / "relationships.json", RelationshipsFile(scene_id=root.name, relationships=relations))
    if queries is not None:
        file = QueriesFile(scene_id=root.name, queries=[Query(**q) for q in queries])
        write_model(root / "queries.json", file)
    return root


def make_run(
    root: Path,
    clouds: dict[str, np.ndarray],
    relations: list[Relation],
    trace: list[dict] | None = None,
    classes: dict[str, str] | None = None,
    run_info: dict | None = None,
) -> Path:
    """A run folder: graph.json (ids starting 'person' are humans), clouds/, relationships.json, trace."""
    classes = classes or {}
    objects, humans = [], []
    for k, (node, pts) in enumerate(clouds.items(), 1):
        write_cloud(root / "clouds" / f"{node}.ply", pts)
        xyz = np.stack([pts["x"], pts["y"], pts["z"]], 1)
        centre = tuple(float(v) for v in xyz.mean(0))
        box = Box3D(center=centre, extent=(float(np.ptp(xyz[:, 0])) + VOXEL, VOXEL, VOXEL))
        common = dict(id=node, instance_id=k, box=box, point_cloud=f"clouds/{node}.ply")
        if node.startswith("person"):
            state = HumanState(posture="standing", head_position=centre, gaze_direction=(1, 0, 0))
            humans.append(HumanNode(**common, state=state))
        else:
            name = classes.get(node, node.rsplit("_", 1)[0])
            objects.append(ObjectNode(**common, class_name=name, semantic_class=name))
    graph = SocialSceneGraph(scene_id=root.name, objects=objects, humans=humans, activity_edges=relations)
    graph.save(root / "graph.json")
    write_model(root / "relationships.json", RelationshipsFile(scene_id=root.name, relationships=relations))
    if trace is not None:
        atomic_write_text(root / "trace.jsonl", "".join(json.dumps(r) + "\n" for r in trace))
    info = run_info or {
        "config": {"method": "reason", "detections": "oracle", "heads": "oracle",
                   "reasoner": {"name": "cues", "model": ""}},
    }  # fmt: skip
    atomic_write_text(root / "run.json", json.dumps(info))
    return root


def consolidate(*edges: dict) -> dict:
    return {"frame": None, "stage": "consolidate", "edges": list(edges)}


def edge(s: str, o: str, frame: str, kept: bool, count: int = 1, threshold: float = 2.0) -> dict:
    return {"subject": s, "object": o, "frame": frame, "kind": "local", "count": count,
            "phrases": {}, "kept": kept, "threshold": threshold}  # fmt: skip
