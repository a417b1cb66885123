"""The run's Social 3D Scene Graph: map objects, reconstructed people, kept activity edges."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from s3dsg.entities import HumanNode, HumanState, ObjectNode
from s3dsg.graph import SocialSceneGraph
from s3dsg.relations import Relation, relation_kind

CLOUDS = "clouds/{node}.ply"
_POSTURES = {"standing", "sitting", "lying", "kneeling", "crouching"}


def _posture(states: Counter | None) -> str:
    if not states:
        return "other"
    word = min(states.items(), key=lambda kv: (-kv[1], kv[0]))[0].strip().lower()
    return word if word in _POSTURES else "other"


def build_graph(scene_id: str, model, edges, states: dict[str, Counter]) -> SocialSceneGraph:
    objects = [
        ObjectNode(
            id=n.id,
            instance_id=i + 1,
            class_name=n.class_name,
            semantic_class=n.class_name,
            box=n.box,
            point_cloud=CLOUDS.format(node=n.id),
        )
        for i, n in enumerate(model.object_map.nodes)
    ]
    humans = []
    for j, person in enumerate(model.people):
        head = model.head_position(person.id)
        state = HumanState(
            posture=_posture(states.get(person.id)),
            head_position=tuple(float(v) for v in head),
            gaze_direction=tuple(float(v) for v in model.gaze(person.id)),
        )
        humans.append(
            HumanNode(
                id=person.id,
                instance_id=len(objects) + j + 1,
                box=person.box,
                point_cloud=CLOUDS.format(node=person.id),
                state=state,
            )
        )
    anchors = {n.id: np.asarray(n.box.center, float) for n in objects}
    anchors |= {h.id: np.asarray(h.state.head_position, float) for h in humans}
    activity = []
    for e in edges:
        if not e.kept or e.subject not in anchors or e.object not in anchors:
            continue
        distance = float(np.linalg.norm(anchors[e.subject] - anchors[e.object]))
        activity.append(
            Relation(
                subject=e.subject,
                frame=e.frame,
                object=e.object,
                kind=relation_kind(e.frame, distance),
                phrase=e.phrase[:200],
                count=e.count,
            )
        )
    return SocialSceneGraph(scene_id=scene_id, objects=objects, humans=humans, activity_edges=activity)


def write_clouds(out: Path, model) -> None:
    """Every node's cloud under RUN/clouds/ (binary PLY, s3dsg.ply.CLOUD_DTYPE)."""
    from s3dsg.io import atomic_write_bytes
    from s3dsg.objectmap import node_cloud
    from s3dsg.ply import CLOUD_DTYPE, encode_ply

    def cloud(points: np.ndarray, colors: np.ndarray | None, instance: int) -> bytes:
        arr = np.zeros(len(points), CLOUD_DTYPE)
        arr["x"], arr["y"], arr["z"] = points[:, 0], points[:, 1], points[:, 2]
        if colors is not None and len(colors) == len(points):
            c = np.clip(np.asarray(colors), 0, 255).astype(np.uint8)
            arr["red"], arr["green"], arr["blue"] = c[:, 0], c[:, 1], c[:, 2]
        arr["instance"] = instance
        return encode_ply(arr)

    for i, node in enumerate(model.object_map.nodes):
        atomic_write_bytes(
            out / CLOUDS.format(node=node.id), cloud(node_cloud(model.map_path, node), None, i + 1)
        )
    base = len(model.object_map.nodes)
    for j, person in enumerate(model.people):
        pts = np.asarray(person.points, float)
        atomic_write_bytes(
            out / CLOUDS.format(node=person.id), cloud(pts, getattr(person, "colors", None), base + j + 1)
        )
