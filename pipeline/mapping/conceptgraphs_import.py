"""Import a ConceptGraphs map (`pcd_saves/full_pcd_*.pkl.gz`) as our `map.json`.

The file is a gzip'd pickle of `{objects, bg_objects, cfg, class_names, class_colors}`
(`../shared/reference/pipeline.md`), read with the restricted unpickler. Each object is a
dict with `pcd_np` (N,3), `pcd_color_np` (N,3, 0-1), `bbox_np` (8 corners), `class_name` (one
entry per merged detection: the most frequent is the class, ties to the first seen),
`num_detections`, `image_idx`, `conf`, ... Each becomes a `MapNode` with id `<class>_<k>`
(the class made a valid entity id, k counting from 1 per class in file order), its points in
`map_clouds/<id>.ply` (`s3dsg.ply.CLOUD_DTYPE`; `instance` = the node's position in the map,
from 1) and the axis-aligned box of its points (of `bbox_np` when it has none). The background
objects (`bg_objects`: walls, floors, ...) are kept unless asked otherwise, as the fused map keeps
them; people and the classes the oracle detector leaves out (`BACKGROUND_CLASSES`: ceilings) are
left out: the map is the 3DSG without humans. `image_idx` entries are ConceptGraphs' frame indexes and
are kept as the node's `frames`.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.inputs.detections.base import is_person
from pipeline.inputs.detections.oracle import BACKGROUND_CLASSES
from pipeline.inputs.safe_pickle import config_value, load_pickle_gz
from s3dsg.errors import InputError
from s3dsg.geometry import Box3D
from s3dsg.io import atomic_write_bytes
from s3dsg.objectmap import MAP_CLOUDS, MapNode, ObjectMap
from s3dsg.ply import CLOUD_DTYPE, encode_ply

DEFAULT_VOXEL_M = 0.025  # ConceptGraphs' downsample_voxel_size default, when cfg does not say


def entity_name(class_name: str) -> str:
    """A class name as the stem of a valid entity id: `power outlet` -> `power_outlet`."""
    stem = re.sub(r"[^a-z0-9]+", "_", class_name.strip().lower()).strip("_")
    if not stem:
        return "object"
    return stem if not stem[0].isdigit() else f"c_{stem}"


def majority_class(names: Any, where: str) -> str:
    """The most frequent entry of an object's `class_name` list (ties: the first seen)."""
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list | tuple) or not names:
        raise InputError(f"{where}: no class_name")
    counts = Counter(str(n) for n in names)
    best = max(counts.values())
    return next(str(n) for n in names if counts[str(n)] == best)


def _points(obj: dict, key: str, where: str) -> np.ndarray:
    value = obj.get(key)
    if value is None:
        return np.zeros((0, 3))
    array = np.asarray(value, dtype=np.float64)
    if array.size == 0:
        return np.zeros((0, 3))
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{where}: {key} has shape {array.shape}, expected (N, 3)")
    return array


def node_cloud(points: np.ndarray, colors: np.ndarray, instance: int) -> np.ndarray:
    """A node's points in our PLY layout; colours 0-1 (open3d) or 0-255 are both taken."""
    cloud = np.zeros(len(points), CLOUD_DTYPE)
    cloud["x"], cloud["y"], cloud["z"] = points.T
    if len(colors) == len(points) and len(points):
        scale = 255.0 if float(np.nanmax(colors)) <= 1.0 else 1.0
        rgb = np.clip(np.rint(np.nan_to_num(colors) * scale), 0, 255).astype(np.uint8)
        cloud["red"], cloud["green"], cloud["blue"] = rgb.T
    cloud["instance"] = min(instance, 65535)
    return cloud


def _confidence(obj: dict) -> float:
    conf = obj.get("conf")
    try:
        values = np.asarray(conf if conf is not None else [], dtype=np.float64).ravel()
    except (TypeError, ValueError):
        return 1.0
    values = values[np.isfinite(values)]
    return float(np.clip(values.mean(), 0.0, 1.0)) if values.size else 1.0


def _frames(obj: dict) -> list[int]:
    idx = obj.get("image_idx")
    try:
        values = np.asarray(idx if idx is not None else [], dtype=np.int64).ravel()
    except (TypeError, ValueError):
        return []
    return sorted({int(v) for v in values if v >= 0})


def _detections(obj: dict) -> int:
    n = obj.get("num_detections")
    if isinstance(n, int | np.integer) and n >= 0:
        return int(n)
    names = obj.get("class_name")
    return len(names) if isinstance(names, list | tuple) else 1


def _voxel_size(cfg: Any) -> float:
    value = config_value(cfg)
    size = value.get("downsample_voxel_size") if isinstance(value, dict) else None
    return float(size) if isinstance(size, int | float) and size > 0 else DEFAULT_VOXEL_M


def import_conceptgraphs_map(
    pkl_gz_path: str | Path, out_map_json: str | Path, scene_id: str, include_background: bool = True
) -> ObjectMap:
    """Read a ConceptGraphs saved map and write it as `out_map_json` with its node clouds."""
    path = Path(pkl_gz_path)
    data = load_pickle_gz(path)
    if not isinstance(data, dict) or "objects" not in data:
        raise InputError(f"{path}: not a ConceptGraphs map (expected a dict with 'objects')")
    groups = [("objects", data["objects"])]
    if include_background:
        groups.append(("bg_objects", data.get("bg_objects")))
    out = Path(out_map_json)
    counters: Counter[str] = Counter()
    nodes: list[MapNode] = []
    for key, objects in groups:
        if objects is None:
            continue
        if not isinstance(objects, list | tuple):
            raise InputError(f"{path}: '{key}' is a {type(objects).__name__}, expected a list of objects")
        for i, obj in enumerate(objects):
            where = f"{path}: {key}[{i}]"
            if not isinstance(obj, dict):
                raise InputError(f"{where}: expected a dict, found {type(obj).__name__}")
            class_name = majority_class(obj.get("class_name"), where)
            if is_person(class_name) or class_name.strip().lower() in BACKGROUND_CLASSES:
                continue
            points = _points(obj, "pcd_np", where)
            corners = _points(obj, "bbox_np", where)
            if not len(points) and not len(corners):
                continue  # nothing to place
            stem = entity_name(class_name)
            counters[stem] += 1
            node_id = f"{stem}_{counters[stem]}"
            rel = MAP_CLOUDS.format(node_id=node_id)
            cloud = node_cloud(points, _points(obj, "pcd_color_np", where), len(nodes) + 1)
            atomic_write_bytes(out.parent / rel, encode_ply(cloud, comment=node_id))
            extent_from = points if len(points) else corners
            nodes.append(
                MapNode(
                    id=node_id,
                    class_name=class_name,
                    box=Box3D.from_bounds(tuple(extent_from.min(0)), tuple(extent_from.max(0))),
                    point_cloud=rel,
                    n_points=len(points),
                    n_detections=_detections(obj),
                    frames=_frames(obj),
                    confidence=_confidence(obj),
                )
            )
    result = ObjectMap(
        scene_id=scene_id,
        source="conceptgraphs",
        detections=str(path),
        voxel_size=_voxel_size(data.get("cfg")),
        nodes=nodes,
    )
    result.save(out)
    return result
