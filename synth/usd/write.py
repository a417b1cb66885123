"""Write a `SceneRecord` and its meshes as a USD stage with PNG textures.

Prim layout (Z up, metres, default prim `/World`):

    /World                        Xform, kind assembly; scene-level `s3dsg:` attributes
    /World/Structure/<id>         Xform, kind component: walls, floors, ceilings
    /World/Objects/<id>           Xform, kind component: every other SceneObject
    /World/People/<id>            Xform, kind component: ScenePersons
    /World/<Group>/<id>/<mesh>    UsdGeom.Mesh in the entity's frame
    /World/Looks/<material>       UsdShade.Material with a UsdPreviewSurface

Every entity prim carries `UsdSemantics.LabelsAPI:class` (its semantic class) and `s3dsg:`
attributes. Whatever lives in space (box, centre, anchors, head, gaze, track) is stored in
the entity's own frame, so moving its Xform in any USD tool moves them with it; `read_stage`
maps them back through the prim's current world transform.
"""

from __future__ import annotations

import io
import json
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from s3dsg.io import atomic_write_bytes, atomic_write_text
from s3dsg.mesh import Material, MeshData
from s3dsg.scene import SceneObject, ScenePerson, SceneRecord

NS = "s3dsg:"
TAXONOMY = "class"
STRUCTURE, OBJECTS, PEOPLE, LOOKS = "Structure", "Objects", "People", "Looks"
TEXTURE_DIR = "textures"

# The record fields each writer stores; tests compare these with the models so that a new
# field cannot be dropped silently by the stage round trip.
OBJECT_FIELDS = frozenset(
    {"id", "instance_id", "class_name", "semantic_class", "box", "center", "point_cloud", "kind"}
    | {"room", "affordances", "asset_id", "category", "pose", "size", "anchors", "parent"}
)
HUMAN_FIELDS = frozenset(
    {"id", "instance_id", "class_name", "semantic_class", "box", "center", "point_cloud", "kind"}
    | {"state", "scenario", "support", "gaze_target", "speaking", "track"}
)


# --- frame changes (shared with the reader) ---------------------------------------------


def move_point(matrix: np.ndarray, point: Any) -> tuple[float, float, float]:
    """`matrix` (4x4, column vectors) applied to a point."""
    p = matrix[:3, :3] @ np.asarray(point, float) + matrix[:3, 3]
    return (float(p[0]), float(p[1]), float(p[2]))


def move_direction(matrix: np.ndarray, direction: Any) -> tuple[float, float, float]:
    """`matrix`'s linear part applied to a direction, renormalised."""
    d = matrix[:3, :3] @ np.asarray(direction, float)
    norm = np.linalg.norm(d)
    if abs(norm - 1.0) >= 1e-12:  # as UnitVec3: re-dividing a unit vector only changes its last bits
        d = d / norm
    return (float(d[0]), float(d[1]), float(d[2]))


def move_box(matrix: np.ndarray, center: Any, extent: Any, rotation: Any) -> dict[str, Any]:
    """An oriented box moved by `matrix`; a scale in it goes into the extent, not the rotation."""
    linear = matrix[:3, :3] @ np.asarray(rotation, float)
    scale = np.linalg.norm(linear, axis=0)
    if np.any(scale < 1e-12):
        raise ValueError("transform collapses the box")
    rot = linear / scale
    return {
        "center": move_point(matrix, center),
        "extent": tuple(float(v) for v in np.asarray(extent, float) * scale),
        "rotation": tuple(tuple(float(v) for v in row) for row in rot),
    }


def inverse(matrix: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 transform; for a rigid one R^T, which rounds less than a general solve."""
    rotation = matrix[:3, :3]
    orthonormal = np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    if not (orthonormal and np.array_equal(matrix[3], (0.0, 0.0, 0.0, 1.0))):
        return np.linalg.inv(matrix)
    result = np.eye(4)
    result[:3, :3] = rotation.T
    result[:3, 3] = -(rotation.T @ matrix[:3, 3])
    return result


def footprint_transform(person: ScenePerson) -> np.ndarray:
    """A person's frame: the centre of the body box's footprint, axes as the world's."""
    corners = person.box.corners()
    matrix = np.eye(4)
    matrix[:3, 3] = (person.box.center[0], person.box.center[1], corners[:, 2].min())
    return matrix


# --- public API ---------------------------------------------------------------------------


def write_stage(
    root: Path,
    record: SceneRecord,
    geometry: dict[str, list[MeshData]],
    textures: dict[str, np.ndarray],
    filename: str = "scene.usda",
) -> Path:
    """Write `root/filename` (USD text) and `root/textures/<name>.png`; return the stage path.

    `geometry[id]` holds an object's meshes in its local frame (`pose` maps them to the
    world) and a person's in world coordinates. `textures[name]` is an (H, W[, 3|4]) image,
    uint8 or float in [0, 1], that a material names as `texture="textures/<name>.png"`.
    """
    root = Path(root)
    _check_filename(filename)
    materials = _collect_materials(record, geometry)
    for name in sorted(textures):
        atomic_write_bytes(root / TEXTURE_DIR / f"{_texture_name(name)}.png", png_bytes(textures[name]))
    _check_texture_files(root, materials)
    stage = _build_stage(record, geometry, materials)
    return atomic_write_text(root / filename, stage.GetRootLayer().ExportToString())


def png_bytes(image: np.ndarray) -> bytes:
    """PNG bytes of an image: fixed settings and no metadata, so equal images give equal bytes."""
    from PIL import Image

    array = np.asarray(image)
    if array.dtype.kind == "f":
        array = np.clip(np.rint(array * 255.0), 0, 255).astype(np.uint8)
    if array.dtype != np.uint8:
        raise ValueError(f"texture must be uint8 or float in [0, 1], not {array.dtype}")
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[..., 0]
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (3, 4))):
        raise ValueError(f"texture must be (H, W), (H, W, 3) or (H, W, 4), not {array.shape}")
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(array)).save(buffer, format="PNG", compress_level=6)
    return buffer.getvalue()


# --- checks -------------------------------------------------------------------------------


def _check_filename(filename: str) -> None:
    # Texture paths are written relative to the stage, which must therefore sit in root.
    if PurePosixPath(filename).name != filename or not filename.endswith((".usda", ".usd")):
        raise ValueError(f"stage filename must be a plain .usda/.usd name in root, not {filename!r}")


def _texture_name(name: str) -> str:
    Material(name=name)  # the same identifier rule as material names: no path separators
    return name


def _collect_materials(record: SceneRecord, geometry: dict[str, list[MeshData]]) -> dict[str, Material]:
    """Every material by name; one name must mean one material."""
    ids = {e.id for e in (*record.objects, *record.humans)}
    unknown = sorted(set(geometry) - ids)
    if unknown:
        raise ValueError(f"geometry for entities not in the record: {', '.join(unknown)}")
    materials: dict[str, Material] = {}
    for entity_id in sorted(geometry):
        for mesh in geometry[entity_id]:
            known = materials.setdefault(mesh.material.name, mesh.material)
            if known != mesh.material:
                raise ValueError(f"two different materials are both named {mesh.material.name!r}")
    return dict(sorted(materials.items()))


def _check_texture_files(root: Path, materials: dict[str, Material]) -> None:
    for material in materials.values():
        if material.texture is None:
            continue
        texture = PurePosixPath(material.texture)
        if texture.is_absolute() or ".." in texture.parts:
            raise ValueError(f"material {material.name}: texture must be relative to the scene root")
        if not (root / texture).is_file():
            raise ValueError(
                f"material {material.name}: texture {material.texture} is neither given nor on disk"
            )


# --- stage --------------------------------------------------------------------------------


def _build_stage(record: SceneRecord, geometry: dict[str, list[MeshData]], materials: dict[str, Material]):
    from pxr import Kind, Sdf, Usd, UsdGeom, UsdPhysics

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    stage.SetDefaultPrim(world)
    Usd.ModelAPI(world).SetKind(Kind.Tokens.assembly)
    _write_scene(world, record)
    for group in (STRUCTURE, OBJECTS, PEOPLE):
        Usd.ModelAPI(UsdGeom.Xform.Define(stage, f"/World/{group}").GetPrim()).SetKind(Kind.Tokens.group)
    looks = _write_materials(stage, materials)
    for obj in record.objects:
        group = STRUCTURE if obj.category == "structure" else OBJECTS
        prim = _write_object(stage, Sdf.Path(f"/World/{group}/{obj.id}"), obj)
        _write_meshes(stage, prim, geometry.get(obj.id, []), None, looks)
    for person in record.humans:
        frame = footprint_transform(person)
        prim = _write_person(stage, Sdf.Path(f"/World/{PEOPLE}/{person.id}"), person, frame)
        _write_meshes(stage, prim, geometry.get(person.id, []), inverse(frame), looks)
    _write_spatial_targets(stage, record)
    return stage


def _write_spatial_targets(stage, record: SceneRecord) -> None:
    """Each spatial edge also as a USD relationship on its subject's prim
    (`s3dsg:spatial:on` -> the support's prim), so USD tools follow it to the prim."""
    from pxr import Sdf

    paths = {
        o.id: f"/World/{STRUCTURE if o.category == 'structure' else OBJECTS}/{o.id}" for o in record.objects
    }
    paths |= {h.id: f"/World/{PEOPLE}/{h.id}" for h in record.humans}
    for edge in record.spatial_relations:
        name = NS + "spatial:" + "_".join(edge.predicate.split())
        prim = stage.GetPrimAtPath(paths[edge.subject])
        prim.CreateRelationship(name, custom=True).AddTarget(Sdf.Path(paths[edge.object]))


def _attr(prim, name: str, type_name: str, value: Any) -> None:
    """Author a custom `s3dsg:<name>` attribute of USD type `type_name` (e.g. `point3d[]`)."""
    from pxr import Sdf

    prim.CreateAttribute(NS + name, Sdf.ValueTypeNames.Find(type_name), custom=True).Set(value)


def _optional(prim, name: str, value: str | None) -> None:
    if value is not None:
        _attr(prim, name, "string", value)


def _write_scene(world, record: SceneRecord) -> None:
    """Scene-level data on /World; rooms, openings and config as JSON (they never move)."""
    _attr(world, "schemaVersion", "string", record.schema_version)
    _attr(world, "sceneId", "string", record.scene_id)
    _attr(world, "seed", "int64", record.seed)
    _attr(world, "config", "string", json.dumps(record.config, sort_keys=True))
    _attr(world, "rooms", "string", _json_list(record.rooms))
    _attr(world, "openings", "string", _json_list(record.openings))
    # Objects live in two groups; the record's order is kept here.
    _attr(world, "objectIds", "token[]", [o.id for o in record.objects])
    _attr(world, "humanIds", "token[]", [h.id for h in record.humans])
    rels = record.relationships
    _attr(world, "relationships:subject", "token[]", [r.subject for r in rels])
    _attr(world, "relationships:frame", "token[]", [r.frame for r in rels])
    _attr(world, "relationships:object", "token[]", [r.object for r in rels])
    _attr(world, "relationships:kind", "token[]", [r.kind for r in rels])
    _attr(world, "relationships:phrase", "string[]", [r.phrase or "" for r in rels])  # "" is no phrase
    _attr(world, "relationships:count", "int[]", [r.count for r in rels])
    spatial = record.spatial_relations
    _attr(world, "spatial:subject", "token[]", [r.subject for r in spatial])
    _attr(world, "spatial:predicate", "string[]", [r.predicate for r in spatial])
    _attr(world, "spatial:object", "token[]", [r.object for r in spatial])


def _json_list(models: list) -> str:
    return json.dumps([m.model_dump(mode="json") for m in models], sort_keys=True)


def _entity_prim(stage, path, entity: SceneObject | ScenePerson, kind: str, frame: np.ndarray):
    """The entity's Xform with its label and the fields objects and people share."""
    from pxr import Gf, Kind, Usd, UsdGeom, UsdSemantics

    prim = UsdGeom.Xform.Define(stage, path).GetPrim()
    Usd.ModelAPI(prim).SetKind(Kind.Tokens.component)
    UsdSemantics.LabelsAPI.Apply(prim, TAXONOMY).CreateLabelsAttr([entity.semantic_class])
    to_local = inverse(frame)
    box = move_box(to_local, entity.box.center, entity.box.extent, entity.box.rotation)
    _attr(prim, "entityKind", "token", kind)
    _attr(prim, "id", "string", entity.id)
    _attr(prim, "instanceId", "int", entity.instance_id)
    _attr(prim, "className", "string", entity.class_name)
    _optional(prim, "pointCloud", entity.point_cloud)
    _attr(prim, "box:center", "point3d", box["center"])
    _attr(prim, "box:extent", "double3", box["extent"])
    # USD matrices act on row vectors: the transpose of the record's box-to-entity rotation.
    _attr(prim, "box:rotation", "matrix3d", Gf.Matrix3d(np.asarray(box["rotation"]).T.tolist()))
    _attr(prim, "center", "point3d", move_point(to_local, entity.center))
    return prim


def _write_object(stage, path, obj: SceneObject):
    from pxr import Gf, UsdGeom

    pose = np.asarray(obj.pose, float)
    prim = _entity_prim(stage, path, obj, "object", pose)
    UsdGeom.Xformable(prim).AddTransformOp().Set(Gf.Matrix4d(pose.T.tolist()))
    _attr(prim, "assetId", "string", obj.asset_id)
    _attr(prim, "category", "token", obj.category)
    _optional(prim, "room", obj.room)
    _optional(prim, "parent", obj.parent)
    _attr(prim, "affordances", "token[]", list(obj.affordances))
    _attr(prim, "size", "double3", obj.size)
    _attr(prim, "anchors:kinds", "token[]", [a.kind for a in obj.anchors])
    to_local = inverse(pose)
    _attr(prim, "anchors:positions", "point3d[]", [move_point(to_local, a.position) for a in obj.anchors])
    _attr(prim, "anchors:facings", "vector3d[]", [move_direction(to_local, a.facing) for a in obj.anchors])
    return prim


def _write_person(stage, path, person: ScenePerson, frame: np.ndarray):
    from pxr import Gf, UsdGeom

    prim = _entity_prim(stage, path, person, "human", frame)
    UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(*frame[:3, 3].tolist()))
    to_local = inverse(frame)
    state = person.state
    _attr(prim, "posture", "token", state.posture)
    _optional(prim, "activity", state.activity)
    _attr(prim, "headPosition", "point3d", move_point(to_local, state.head_position))
    _attr(prim, "gazeDirection", "vector3d", move_direction(to_local, state.gaze_direction))
    _named_values(prim, "facialActions", state.facial_actions)
    _attr(prim, "body:model", "string", state.body.model)
    _named_values(prim, "body:phenotype", state.body.phenotype)
    bones = sorted(state.body.pose)
    _attr(prim, "body:pose:bones", "token[]", bones)
    _attr(prim, "body:pose:axisAngles", "double3[]", [state.body.pose[b] for b in bones])
    if state.body.model_to_world is not None:  # in the person's frame, so moving the prim moves the body
        model = to_local @ np.asarray(state.body.model_to_world, dtype=np.float64)
        _attr(prim, "body:modelTransform", "matrix4d", Gf.Matrix4d(model.T.tolist()))
    _attr(prim, "scenario", "string", person.scenario)
    _optional(prim, "support", person.support)
    _optional(prim, "gazeTarget", person.gaze_target)
    _attr(prim, "speaking", "bool", person.speaking)
    _write_track(prim, person, to_local)
    return prim


def _named_values(prim, name: str, values: dict[str, float]) -> None:
    keys = sorted(values)
    _attr(prim, f"{name}:names", "token[]", keys)
    _attr(prim, f"{name}:values", "double[]", [values[k] for k in keys])


def _write_track(prim, person: ScenePerson, to_local: np.ndarray) -> None:
    """Per-frame head and face; facial actions as an N x K row-major array (NaN: not set)."""
    track = person.track
    names = sorted({k for f in track for k in f.facial_actions})
    values = [f.facial_actions.get(k, float("nan")) for f in track for k in names]
    _attr(prim, "track:frames", "int[]", [f.frame for f in track])
    _attr(prim, "track:headPositions", "point3d[]", [move_point(to_local, f.head_position) for f in track])
    _attr(
        prim,
        "track:gazeDirections",
        "vector3d[]",
        [move_direction(to_local, f.gaze_direction) for f in track],
    )
    _attr(prim, "track:facialActionNames", "token[]", names)
    _attr(prim, "track:facialActionValues", "double[]", values)


# --- meshes and materials -----------------------------------------------------------------


def _write_meshes(stage, prim, meshes: list[MeshData], to_local: np.ndarray | None, looks: dict) -> None:
    from pxr import Tf

    used: set[str] = set()
    for mesh in meshes:
        name = base = Tf.MakeValidIdentifier(mesh.name)
        suffix = 1
        while name in used:
            name, suffix = f"{base}_{suffix}", suffix + 1
        used.add(name)
        local = mesh if to_local is None else mesh.transformed(to_local)
        mesh_prim = _write_mesh(stage, prim.GetPath().AppendChild(name), local)
        if name != mesh.name:
            _attr(mesh_prim, "name", "string", mesh.name)
        _bind(mesh_prim, looks[mesh.material.name])


def _write_mesh(stage, path, mesh: MeshData):
    from pxr import Sdf, UsdGeom, Vt

    usd_mesh = UsdGeom.Mesh.Define(stage, path)
    points = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(mesh.vertices, dtype=np.float32))
    usd_mesh.CreatePointsAttr(points)
    usd_mesh.CreateExtentAttr(_extent(points))
    usd_mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.faces), 3, dtype=np.int32)))
    usd_mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.faces.astype(np.int32).ravel()))
    usd_mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    usd_mesh.CreateDoubleSidedAttr(False)
    if mesh.normals is not None:
        usd_mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(mesh.normals, np.float32)))
        usd_mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    if mesh.uvs is not None:
        st = UsdGeom.PrimvarsAPI(usd_mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
        )
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(mesh.uvs, dtype=np.float32)))
    return usd_mesh.GetPrim()


def _extent(points):
    from pxr import UsdGeom, Vt

    if len(points) == 0:
        return Vt.Vec3fArray([(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)])
    return UsdGeom.PointBased.ComputeExtent(points)


def _bind(prim, material) -> None:
    from pxr import UsdShade

    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def _write_materials(stage, materials: dict[str, Material]) -> dict:
    from pxr import UsdGeom

    UsdGeom.Scope.Define(stage, f"/World/{LOOKS}")
    return {name: _write_material(stage, f"/World/{LOOKS}/{name}", m) for name, m in materials.items()}


def _write_material(stage, path: str, material: Material):
    """UsdPreviewSurface; a texture goes UsdPrimvarReader_float2(st) -> UsdUVTexture -> diffuse."""
    from pxr import Gf, Sdf, UsdShade

    usd_material = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, f"{path}/Surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    diffuse = surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    diffuse.Set(Gf.Vec3f(*material.base_color))
    surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(material.roughness)
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(material.metallic)
    # Outputs are declared with their Sdr types; ConnectToSource would type them like the input.
    surface_out = surface.CreateOutput("surface", Sdf.ValueTypeNames.Token)
    usd_material.CreateSurfaceOutput().ConnectToSource(surface_out)
    if material.texture is not None:
        reader = UsdShade.Shader.Define(stage, f"{path}/StReader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        st_out = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
        texture = UsdShade.Shader.Define(stage, f"{path}/Texture")
        texture.CreateIdAttr("UsdUVTexture")
        texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(material.texture))
        texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st_out)
        texture.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
        texture.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
        texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        # The texture multiplies base_color (Material's contract); diffuseColor keeps it as fallback.
        texture.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*material.base_color, 1.0))
        diffuse.ConnectToSource(texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3))
    return usd_material
