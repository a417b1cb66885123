"""Read a stage written by `write_stage` back into a `SceneRecord` and meshes.

Each entity is read through its prim's current world transform, so edits made in any USD
tool (moving a chair, rotating a person) show up in poses, boxes, anchors, heads and gazes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from s3dsg.errors import InputError
from s3dsg.io import describe_validation_error
from s3dsg.mesh import Material, MeshData
from s3dsg.scene import SceneRecord
from synth.usd.write import NS, TAXONOMY, move_box, move_direction, move_point

_REQUIRED = object()


class _StageError(Exception):
    """Something wrong inside the stage; `read_stage` adds the file name."""


def read_stage(path: Path) -> tuple[SceneRecord, dict[str, list[MeshData]]]:
    """The record and meshes of a stage: objects' meshes in their local frame, people's in world."""
    path = Path(path)
    stage = open_stage(path)
    try:
        data, geometry = _read_scene(stage)
        return SceneRecord.model_validate(data), geometry
    except _StageError as exc:
        raise InputError(f"{path}: {exc}") from None
    except ValidationError as exc:
        raise InputError(f"{path}: invalid scene: {describe_validation_error(exc)}") from None


def open_stage(path: Path):
    """Open a stage from disk (never a stale in-memory copy); InputError if it cannot be read."""
    from pxr import Sdf, Tf, Usd

    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if not path.is_file():
        raise InputError(f"{path}: not a file")
    try:
        # An open layer of the same file (say, from an earlier read) would be reused as is.
        layer = Sdf.Layer.Find(str(path.resolve()))
        if layer is not None and not layer.dirty:
            layer.Reload(force=True)
        return Usd.Stage.Open(str(path.resolve()))
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: not a readable USD stage: {_usd_message(exc)}") from None


def _usd_message(exc: Exception) -> str:
    """The first message of a Tf error, without the C++ function and source file."""
    for chunk in str(exc).split("\n\t"):
        _, sep, message = chunk.partition(" : '")
        if sep:
            return message.strip().rstrip("'").strip().replace("\n", " ")
    return str(exc).strip().splitlines()[0] if str(exc).strip() else "unknown error"


# --- attributes ---------------------------------------------------------------------------


def _get(prim, name: str, default: Any = _REQUIRED) -> Any:
    attr = prim.GetAttribute(NS + name)
    if not attr or not attr.HasAuthoredValue():
        if default is _REQUIRED:
            raise _StageError(f"{prim.GetPath()} has no {NS}{name} attribute")
        return default
    return attr.Get()


def _vec(value: Any) -> tuple[float, float, float]:
    return (float(value[0]), float(value[1]), float(value[2]))


def _vectors(prim, name: str, count: int) -> np.ndarray:
    values = np.asarray(_get(prim, name), dtype=float).reshape(-1, 3)
    if len(values) != count:
        raise _StageError(f"{prim.GetPath()}: {NS}{name} has {len(values)} entries, expected {count}")
    return values


def _strings(prim, name: str) -> list[str]:
    return [str(v) for v in _get(prim, name)]


def _named_values(prim, name: str) -> dict[str, float]:
    names, values = _strings(prim, f"{name}:names"), list(_get(prim, f"{name}:values"))
    if len(names) != len(values):
        raise _StageError(f"{prim.GetPath()}: {NS}{name} has {len(names)} names and {len(values)} values")
    return {n: float(v) for n, v in zip(names, values, strict=True)}


def _json(prim, name: str) -> Any:
    try:
        return json.loads(_get(prim, name))
    except json.JSONDecodeError as exc:
        raise _StageError(f"{prim.GetPath()}: {NS}{name} is not valid JSON ({exc.msg})") from None


# --- scene --------------------------------------------------------------------------------


def _read_scene(stage) -> tuple[dict[str, Any], dict[str, list[MeshData]]]:
    world = stage.GetDefaultPrim()
    if not world or not world.HasAttribute(NS + "schemaVersion"):
        raise _StageError(f"not a scene stage written by s3dsg (no default prim with {NS}schemaVersion)")
    objects, humans, geometry = [], [], {}
    for prim in _entity_prims(world):
        frame = _world_matrix(prim)
        kind = _get(prim, "entityKind")
        if kind == "object":
            objects.append(_read_object(prim, frame))
        elif kind == "human":
            humans.append(_read_person(prim, frame))
        else:
            raise _StageError(f"{prim.GetPath()}: unknown {NS}entityKind {kind!r}")
        # Objects' meshes stay in their frame (pose places them); people's go to the world.
        meshes = _read_meshes(prim)
        geometry[prim.GetName()] = meshes if kind == "object" else [m.transformed(frame) for m in meshes]
    data = {
        "schema_version": _get(world, "schemaVersion"),
        "scene_id": _get(world, "sceneId"),
        "seed": _get(world, "seed"),
        "config": _json(world, "config"),
        "rooms": _json(world, "rooms"),
        "openings": _json(world, "openings"),
        "objects": _in_order(objects, _strings(world, "objectIds")),
        "humans": _in_order(humans, _strings(world, "humanIds")),
        "relationships": _read_relationships(world),
        "spatial_relations": _read_spatial(world),
    }
    return data, {k: v for k, v in geometry.items() if v}


def _entity_prims(world) -> list:
    """Prims carrying s3dsg:entityKind, in stage order; meshes below them are not entities."""
    from pxr import Usd

    found = []
    it = iter(Usd.PrimRange(world))
    for prim in it:
        if prim.HasAttribute(NS + "entityKind"):
            found.append(prim)
            it.PruneChildren()
    return found


def _in_order(entities: list[dict], ids: list[str]) -> list[dict]:
    """The record's order; entities added in a USD tool go last, in stage order."""
    rank = {entity_id: i for i, entity_id in enumerate(ids)}
    return sorted(entities, key=lambda e: rank.get(e["id"], len(ids)))


def _read_relationships(world) -> list[dict[str, Any]]:
    columns = {k: list(_get(world, f"relationships:{k}")) for k in ("subject", "frame", "object", "kind")}
    columns["phrase"] = list(_get(world, "relationships:phrase"))
    columns["count"] = list(_get(world, "relationships:count"))
    lengths = {len(c) for c in columns.values()}
    if len(lengths) != 1:
        raise _StageError(f"{world.GetPath()}: the {NS}relationships:* arrays differ in length")
    rows = [dict(zip(columns, values, strict=True)) for values in zip(*columns.values(), strict=True)]
    for row in rows:
        row["phrase"] = row["phrase"] or None
        row["count"] = int(row["count"])
        for key in ("subject", "frame", "object", "kind"):
            row[key] = str(row[key])
    return rows


def _read_spatial(world) -> list[dict[str, str]]:
    """The spatial edges; a stage written before they were recorded has none."""
    if not world.HasAttribute(NS + "spatial:subject"):
        return []
    columns = [[str(v) for v in _get(world, f"spatial:{k}")] for k in ("subject", "predicate", "object")]
    if len({len(c) for c in columns}) != 1:
        raise _StageError(f"{world.GetPath()}: the {NS}spatial:* arrays differ in length")
    return [{"subject": s, "predicate": p, "object": o} for s, p, o in zip(*columns, strict=True)]


def _world_matrix(prim) -> np.ndarray:
    """Local-to-world, 4x4, for column vectors (USD's row-vector matrix transposed)."""
    from pxr import Usd, UsdGeom

    if not prim.IsA(UsdGeom.Xformable):
        raise _StageError(f"{prim.GetPath()} is not an Xformable prim")
    matrix = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    return np.array(matrix, dtype=float).T


# --- entities -----------------------------------------------------------------------------


def _read_entity(prim, frame: np.ndarray) -> dict[str, Any]:
    """The fields objects and people share, mapped from the entity frame to the world."""
    rotation = np.array(_get(prim, "box:rotation"), dtype=float).T
    try:
        box = move_box(frame, _get(prim, "box:center"), _get(prim, "box:extent"), rotation)
    except ValueError as exc:
        raise _StageError(f"{prim.GetPath()}: {exc}") from None
    data = {
        "id": _get(prim, "id"),
        "instance_id": int(_get(prim, "instanceId")),
        "class_name": _get(prim, "className"),
        "semantic_class": _label(prim),
        "box": box,
        "center": move_point(frame, _get(prim, "center")),
        "kind": _get(prim, "entityKind"),
    }
    if prim.GetName() != data["id"]:
        raise _StageError(f"{prim.GetPath()}: prim name differs from {NS}id {data['id']!r}")
    point_cloud = _get(prim, "pointCloud", None)
    if point_cloud is not None:
        data["point_cloud"] = point_cloud
    return data


def _label(prim) -> str:
    from pxr import UsdSemantics

    labels = UsdSemantics.LabelsAPI(prim, TAXONOMY).GetLabelsAttr()
    values = list(labels.Get() or []) if labels else []
    if not values:
        raise _StageError(f"{prim.GetPath()} has no semantics label in taxonomy {TAXONOMY!r}")
    return str(values[0])


def _optionals(prim, data: dict[str, Any], names: dict[str, str]) -> None:
    for field, attr in names.items():
        value = _get(prim, attr, None)
        if value is not None:
            data[field] = value


def _read_object(prim, frame: np.ndarray) -> dict[str, Any]:
    data = _read_entity(prim, frame)
    kinds = _strings(prim, "anchors:kinds")
    positions = _vectors(prim, "anchors:positions", len(kinds))
    facings = _vectors(prim, "anchors:facings", len(kinds))
    data.update(
        asset_id=_get(prim, "assetId"),
        category=str(_get(prim, "category")),
        pose=tuple(tuple(float(v) for v in row) for row in frame),
        size=_vec(_get(prim, "size")),
        affordances=_strings(prim, "affordances"),
        anchors=[
            {"kind": k, "position": move_point(frame, p), "facing": move_direction(frame, f)}
            for k, p, f in zip(kinds, positions, facings, strict=True)
        ],
    )
    _optionals(prim, data, {"room": "room", "parent": "parent"})
    return data


def _read_person(prim, frame: np.ndarray) -> dict[str, Any]:
    data = _read_entity(prim, frame)
    bones = _strings(prim, "body:pose:bones")
    rotations = _vectors(prim, "body:pose:axisAngles", len(bones))
    state = {
        "posture": str(_get(prim, "posture")),
        "head_position": move_point(frame, _get(prim, "headPosition")),
        "gaze_direction": move_direction(frame, _get(prim, "gazeDirection")),
        "facial_actions": _named_values(prim, "facialActions"),
        "body": {
            "model": _get(prim, "body:model"),
            "phenotype": _named_values(prim, "body:phenotype"),
            "pose": {b: _vec(r) for b, r in zip(bones, rotations, strict=True)},
        },
    }
    model = _get(prim, "body:modelTransform", None)
    if model is not None:  # USD's row-vector matrix, in the person's frame
        world = frame @ np.array(model, dtype=float).T
        state["body"]["model_to_world"] = tuple(tuple(float(x) for x in row) for row in world)
    _optionals(prim, state, {"activity": "activity"})
    data.update(
        state=state,
        scenario=_get(prim, "scenario"),
        speaking=bool(_get(prim, "speaking")),
        track=_read_track(prim, frame),
    )
    _optionals(prim, data, {"support": "support", "gaze_target": "gazeTarget"})
    return data


def _read_track(prim, frame: np.ndarray) -> list[dict[str, Any]]:
    frames = [int(f) for f in _get(prim, "track:frames")]
    heads = _vectors(prim, "track:headPositions", len(frames))
    gazes = _vectors(prim, "track:gazeDirections", len(frames))
    names = _strings(prim, "track:facialActionNames")
    values = np.asarray(_get(prim, "track:facialActionValues"), dtype=float)
    if values.size != len(frames) * len(names):
        raise _StageError(f"{prim.GetPath()}: {NS}track:facialActionValues is not frames x names")
    values = values.reshape(len(frames), len(names))
    return [
        {
            "frame": f,
            "head_position": move_point(frame, h),
            "gaze_direction": move_direction(frame, g),
            "facial_actions": {n: float(v) for n, v in zip(names, row, strict=True) if not np.isnan(v)},
        }
        for f, h, g, row in zip(frames, heads, gazes, values, strict=True)
    ]


# --- meshes and materials -----------------------------------------------------------------


def _read_meshes(entity) -> list[MeshData]:
    """The meshes below an entity prim, in the entity's frame."""
    from pxr import Usd, UsdGeom

    meshes = []
    for prim in Usd.PrimRange(entity):
        if prim != entity and prim.IsA(UsdGeom.Mesh):
            mesh = _read_mesh(prim)
            relative = _relative_matrix(prim, entity)
            meshes.append(mesh if relative is None else mesh.transformed(relative))
    return meshes


def _relative_matrix(prim, ancestor) -> np.ndarray | None:
    """prim-to-ancestor transform, or None when no op between them moves anything."""
    from pxr import Usd, UsdGeom

    matrix, moved = np.eye(4), False
    while prim != ancestor:
        xformable = UsdGeom.Xformable(prim)
        if xformable and xformable.GetOrderedXformOps():
            local = np.array(xformable.GetLocalTransformation(Usd.TimeCode.Default()), dtype=float).T
            matrix, moved = local @ matrix, True
        prim = prim.GetParent()
    return matrix if moved else None


def _read_mesh(prim) -> MeshData:
    from pxr import UsdGeom

    usd_mesh = UsdGeom.Mesh(prim)
    points = np.asarray(usd_mesh.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(usd_mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    indices = np.asarray(usd_mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    if counts.sum() != len(indices) or (len(counts) and counts.min() < 3):
        raise _StageError(f"{prim.GetPath()}: faceVertexCounts do not match faceVertexIndices")
    name = _get(prim, "name", prim.GetName())
    try:
        return MeshData(
            name=name,
            vertices=points,
            faces=_triangulate(counts, indices),
            material=_bound_material(prim),
            uvs=_uvs(prim, len(points)),
            normals=_normals(usd_mesh, len(points)),
        )
    except ValueError as exc:
        raise _StageError(f"{prim.GetPath()}: {exc}") from None


def _triangulate(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Triangles as written; polygons an editor added are split into fans."""
    if np.all(counts == 3):
        return indices.reshape(-1, 3)
    faces, start = [], 0
    for count in counts:
        poly = indices[start : start + count]
        faces.extend((poly[0], poly[i], poly[i + 1]) for i in range(1, count - 1))
        start += count
    return np.asarray(faces, dtype=np.int64).reshape(-1, 3)


def _uvs(prim, count: int) -> np.ndarray | None:
    from pxr import UsdGeom

    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
    if not primvar or not primvar.HasAuthoredValue():
        return None
    if primvar.GetInterpolation() not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        raise _StageError(f"{prim.GetPath()}: st has {primvar.GetInterpolation()} interpolation; need vertex")
    uvs = np.asarray(primvar.ComputeFlattened(), dtype=np.float64).reshape(-1, 2)
    if len(uvs) != count:
        raise _StageError(f"{prim.GetPath()}: {len(uvs)} st values for {count} points")
    return uvs


def _normals(usd_mesh, count: int) -> np.ndarray | None:
    normals = usd_mesh.GetNormalsAttr().Get()
    if normals is None or len(normals) != count:
        return None  # normals are optional; other interpolations are recomputed by renderers
    return np.asarray(normals, dtype=np.float64).reshape(-1, 3)


def _float32(value: float) -> float:
    """A float32 value as the shortest decimal that reads back to it: 0.6f gives 0.6, not 0.60000002."""
    return float(str(np.float32(value)))


def _bound_material(prim) -> Material:
    from pxr import UsdShade

    material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
    if not material:
        return Material(name="default")
    return _read_material(material)


def _read_material(material) -> Material:
    from pxr import UsdShade

    name = material.GetPrim().GetName()
    shader = material.ComputeSurfaceSource()[0]
    if not shader:
        return Material(name=name)
    values: dict[str, Any] = {"name": name}
    for field, input_name in (("roughness", "roughness"), ("metallic", "metallic")):
        shader_input = shader.GetInput(input_name)
        if shader_input and shader_input.Get() is not None:
            values[field] = _float32(shader_input.Get())
    diffuse = shader.GetInput("diffuseColor")
    if diffuse and diffuse.Get() is not None:
        values["base_color"] = tuple(_float32(c) for c in diffuse.Get())
    if diffuse and diffuse.HasConnectedSource():
        source = UsdShade.Shader(diffuse.GetConnectedSources()[0][0].source.GetPrim())
        file_input = source.GetInput("file")
        if file_input and file_input.Get() is not None:
            values["texture"] = file_input.Get().path  # as authored: relative to the scene root
    return Material(**values)
