"""A pyrender scene built from a composed (or read-back) scene: meshes, materials, lights, camera.

Every entity's meshes sit under mesh nodes named `<instance id>_<part>`, posed so that a node's
origin lies on its entity (objects: their pose; structure and people: the centre of their
bounds). pyrender keeps nodes in sets, whose order follows memory addresses; `_OrderedScene`
hands them out sorted by name instead, so draw order and light order (and with them the
rounding of every pixel) are the same in every process and for every frame.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from s3dsg.camera import CameraIntrinsics
from s3dsg.mesh import Material, MeshData, vertex_normals
from s3dsg.scene import Room, SceneRecord

Z_NEAR = 0.05  # m; the robot's camera never comes closer to a surface
Z_FAR = 100.0
AMBIENT = (0.12, 0.12, 0.12)
LIGHT_BELOW_CEILING = 0.5  # m; closer, the ceiling above a light burns out
LIGHT_INTENSITY_PER_M2 = 0.8  # candela per square metre of floor, shared by the room's lights
LIGHT_COLOR = (1.0, 0.96, 0.9)  # warm white
REACH_MARGIN_M = 0.1  # a mesh may move this far and still be lit by the beams it met (faces ~2 cm)
LIGHT_PASSING_MATERIALS = frozenset({"glass"})  # casts no shadow: the sun shines in through window panes


@dataclass
class RenderScene:
    """A pyrender scene with the handles a frame renderer needs."""

    scene: Any  # pyrender.Scene
    camera_node: Any
    instance_ids: dict[str, int]
    node_poses: dict[str, np.ndarray]  # entity id -> pose of its mesh nodes (node frame -> world)
    nodes: dict[str, list[Any]] = field(default_factory=dict)  # entity id -> mesh nodes, part order
    parts: dict[str, list[MeshData]] = field(default_factory=dict)  # the meshes shown, node frame
    seg_colors: dict[Any, tuple[int, int, int]] = field(default_factory=dict)
    materials: dict[str, Any] = field(default_factory=dict)  # material name -> pyrender material
    textures: Mapping[str, np.ndarray] = field(default_factory=dict)
    sun_shadows: bool = False  # the colour pass draws the spot lights' (the sun's) shadows
    # entity id -> (the parts they were taken from, lower, upper): node-frame bounds, kept while
    # the same part objects are shown (a face swap puts new ones in `parts`)
    bounds: dict[str, tuple[list[MeshData], np.ndarray, np.ndarray]] = field(default_factory=dict)

    def part_bounds(self, entity_id: str) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper node-frame corners of the entity's shown meshes."""
        parts = self.parts[entity_id]
        kept = self.bounds.get(entity_id)
        if (
            kept is None
            or len(kept[0]) != len(parts)
            or any(a is not b for a, b in zip(kept[0], parts, strict=True))
        ):
            lower = np.min([p.vertices.min(0) for p in parts], axis=0)
            upper = np.max([p.vertices.max(0) for p in parts], axis=0)
            kept = self.bounds[entity_id] = (list(parts), lower, upper)
        return kept[1], kept[2]


def _ordered_scene_class():
    import pyrender

    class _OrderedScene(pyrender.Scene):
        """A pyrender scene that lists its mesh and light nodes sorted by name."""

        @property
        def mesh_nodes(self):
            return sorted(self._mesh_nodes, key=_node_key)

        @property
        def light_nodes(self):
            lights = self._point_light_nodes | self.spot_light_nodes | self._directional_light_nodes
            return sorted(lights, key=_node_key)

        @property
        def spot_light_nodes(self):
            # While the renderer binds a mesh node's lights (`lit_node`, see the renderer's
            # `_hook_sun`), only the beams that can reach it: each costs a shadow lookup per pixel.
            reach = self.beams_reaching.get(self.lit_node)
            return self._spot_light_nodes if reach is None else self._spot_light_nodes & reach

        @property
        def bounds(self):
            # Fixed when the scene is built: pyrender's own (numpy 2 breaks it: `np.infty`) would
            # follow the faces as they move, and it sizes the shadow maps' depth range.
            return self.fixed_bounds

        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.casts_no_shadow: set = set()  # mesh nodes left out of shadow maps (window glass)
            self.shadow_maps_drawn: set = set()  # light nodes whose shadow map is up to date
            self.beams_reaching: dict = {}  # mesh node -> the spot light nodes whose cone it meets
            self.lit_node = None
            self.fixed_bounds = np.zeros((2, 3))  # (lower, upper) corners of every mesh, world

    return _OrderedScene


def _node_key(node) -> str:
    return node.name or ""


def instance_color(instance_id: int) -> tuple[int, int, int]:
    """The flat colour that encodes an instance id in the segmentation pass (R low, G high byte)."""
    return (instance_id & 0xFF, (instance_id >> 8) & 0xFF, 0)


def decode_instance(seg_rgb: np.ndarray) -> np.ndarray:
    """uint16 instance ids from a segmentation image drawn with `instance_color`."""
    return seg_rgb[..., 0].astype(np.uint16) | (seg_rgb[..., 1].astype(np.uint16) << 8)


# --- geometry in world and node frames -----------------------------------------------------


def entity_pose(record: SceneRecord, entity_id: str) -> np.ndarray:
    """Local -> world transform of an entity's meshes: objects' poses; people are in world already."""
    entity = record.entity(entity_id)
    pose = getattr(entity, "pose", None)
    return np.eye(4) if pose is None else np.asarray(pose, dtype=np.float64)


def node_pose(record: SceneRecord, entity_id: str, parts: list[MeshData]) -> np.ndarray:
    """Where an entity's mesh nodes sit: its pose, or for meshes given in world coordinates a
    translation to the centre of their bounds (pyrender picks a node's lights by its origin)."""
    pose = entity_pose(record, entity_id)
    if not np.allclose(pose, np.eye(4)) or not parts:
        return pose
    lower = np.min([p.vertices.min(0) for p in parts if len(p.vertices)], axis=0)
    upper = np.max([p.vertices.max(0) for p in parts if len(p.vertices)], axis=0)
    centre = np.eye(4)
    centre[:3, 3] = np.round((lower + upper) / 2, 3)
    return centre


def apply_transform(matrix: np.ndarray, points: np.ndarray, translate: bool = True) -> np.ndarray:
    """Points (or, without translation, directions) moved by a 4x4 transform, as elementwise sums:
    BLAS products may round differently with the thread count, and outputs must be bit-identical."""
    r = matrix[:3, :3]
    out = points[:, 0:1] * r[:, 0] + points[:, 1:2] * r[:, 1] + points[:, 2:3] * r[:, 2]
    return out + matrix[:3, 3] if translate else out


def to_node_frame(parts: list[MeshData], local_to_node: np.ndarray) -> list[MeshData]:
    """Meshes re-expressed in their node's frame (identity: unchanged)."""
    if np.allclose(local_to_node, np.eye(4)):
        return list(parts)
    return [
        MeshData(
            p.name,
            apply_transform(local_to_node, p.vertices),
            p.faces,
            p.material,
            p.uvs,
            None if p.normals is None else apply_transform(local_to_node, p.normals, translate=False),
        )
        for p in parts
    ]


def part_normals(part: MeshData) -> np.ndarray:
    """A part's own vertex normals, or area-weighted ones where it has none."""
    return part.normals if part.normals is not None else vertex_normals(part.vertices, part.faces)


# --- materials and meshes ------------------------------------------------------------------


def texture_name(material: Material) -> str | None:
    """The key of a material's texture in a `textures` mapping (`textures/<name>.png` -> name)."""
    if material.texture is None:
        return None
    return os.path.splitext(os.path.basename(material.texture))[0]


def pyrender_material(rs: RenderScene, material: Material):
    """The pyrender material for a scene material, made once per name."""
    import pyrender

    if material.name in rs.materials:
        return rs.materials[material.name]
    texture = None
    name = texture_name(material)
    if name is not None and name in rs.textures:
        image = np.ascontiguousarray(np.asarray(rs.textures[name])[..., :3], dtype=np.uint8)
        texture = pyrender.Texture(source=image, source_channels="RGB", name=name)
    made = pyrender.MetallicRoughnessMaterial(
        name=material.name,
        baseColorFactor=(*material.base_color, 1.0),
        metallicFactor=material.metallic,
        roughnessFactor=material.roughness,
        baseColorTexture=texture,
        doubleSided=True,  # some asset parts are open sheets (rugs, screens, leaves)
    )
    rs.materials[material.name] = made
    return made


def pyrender_mesh(rs: RenderScene, part: MeshData, name: str):
    """A one-primitive pyrender mesh of a part, in its node's frame."""
    import pyrender

    normals = part_normals(part)
    material = pyrender_material(rs, part.material)
    uvs = part.uvs if part.uvs is not None and material.baseColorTexture is not None else None
    primitive = pyrender.Primitive(
        positions=part.vertices.astype(np.float32),
        normals=np.asarray(normals, dtype=np.float32),
        texcoord_0=None if uvs is None else uvs.astype(np.float32),
        indices=part.faces.astype(np.uint32),
        material=material,
    )
    return pyrender.Mesh(primitives=[primitive], name=name)


def part_node_name(instance_id: int, index: int) -> str:
    return f"{instance_id:05d}_{index:03d}"


def add_part(rs: RenderScene, entity_id: str, index: int, part: MeshData):
    """Add one part of an entity (in its node frame) as a mesh node; returns the node."""
    import pyrender

    name = part_node_name(rs.instance_ids[entity_id], index)
    node = pyrender.Node(name=name, mesh=pyrender_mesh(rs, part, name), matrix=rs.node_poses[entity_id])
    rs.scene.add_node(node)
    rs.seg_colors[node] = instance_color(rs.instance_ids[entity_id])
    if part.material.name in LIGHT_PASSING_MATERIALS:
        rs.scene.casts_no_shadow.add(node)
    return node


def node_frame_parts(rs: RenderScene, entity_id: str, world_parts: list[MeshData]) -> list[MeshData]:
    """World-space meshes of an entity re-expressed in its node frame."""
    return to_node_frame(world_parts, np.linalg.inv(rs.node_poses[entity_id]))


def swap_entity_parts(rs: RenderScene, entity_id: str, new_parts: list[MeshData]) -> int:
    """Show other node-frame meshes (same part order) for an entity; only parts whose vertices
    changed are touched. Returns how many were."""
    changed = 0
    for index, (old, new) in enumerate(zip(rs.parts[entity_id], new_parts, strict=True)):
        if np.array_equal(old.vertices, new.vertices) and np.array_equal(old.faces, new.faces):
            continue
        node = rs.nodes[entity_id][index]
        if not rewrite_vertices(node.mesh.primitives[0], new):
            rs.scene.remove_node(node)
            del rs.seg_colors[node]
            rs.scene.casts_no_shadow.discard(node)
            rs.nodes[entity_id][index] = add_part(rs, entity_id, index, new)
        rs.parts[entity_id][index] = new
        changed += 1
    return changed


def rewrite_vertices(primitive, part: MeshData) -> bool:
    """Overwrite an uploaded primitive's vertex buffer with a part of the same topology, in
    place: much cheaper than a new mesh node (llvmpipe re-creates buffers and vertex arrays).
    False where it cannot (not uploaded yet, other topology); the caller then swaps the node.

    Relies on pyrender's buffer layout: one interleaved float32 buffer of position, normal and
    texture coordinates, in that order (pyrender 0.1.45, `Primitive._add_to_context`)."""
    from OpenGL.GL import GL_ARRAY_BUFFER, glBindBuffer, glBufferSubData

    buffers = getattr(primitive, "_buffers", None)
    same = (
        getattr(primitive, "_vaid", None) is not None
        and buffers
        and primitive.normals is not None
        and primitive.tangents is None
        and primitive.texcoord_1 is None
        and primitive.color_0 is None
        and len(part.vertices) == len(primitive.positions)
        and np.array_equal(part.faces.astype(np.uint32).reshape(-1), primitive.indices.reshape(-1))
    )
    if not same:
        return False
    primitive.positions = part.vertices
    primitive.normals = part_normals(part)
    columns = [primitive.positions, primitive.normals]
    if primitive.texcoord_0 is not None:
        columns.append(primitive.texcoord_0)
    data = np.ascontiguousarray(np.hstack(columns), dtype=np.float32)
    glBindBuffer(GL_ARRAY_BUFFER, buffers[0])
    glBufferSubData(GL_ARRAY_BUFFER, 0, data.nbytes, data)
    glBindBuffer(GL_ARRAY_BUFFER, 0)
    return True


# --- lights and camera ---------------------------------------------------------------------


def room_light_positions(room: Room, count: int | None = None) -> list[tuple[float, float, float]]:
    """2 to 4 points under the ceiling: along the long side of a small room, a 2x2 grid in a
    large one; `count` (1 to 4) overrides the number the room's area gives."""
    (x0, y0), (x1, y1) = room.lower, room.upper
    z = room.ceiling_height - LIGHT_BELOW_CEILING
    if (count is None and room.area >= 20.0) or count == 4:
        return [(x0 + (x1 - x0) * fx, y0 + (y1 - y0) * fy, z) for fx in (0.25, 0.75) for fy in (0.25, 0.75)]
    if count is None:
        count = 2 if room.area < 12.0 else 3
    along_x = (x1 - x0) >= (y1 - y0)
    points = []
    for i in range(count):
        t = (i + 0.5) / count
        points.append(
            (x0 + (x1 - x0) * t, (y0 + y1) / 2, z) if along_x else ((x0 + x1) / 2, y0 + (y1 - y0) * t, z)
        )
    return points


def add_lights(rs: RenderScene, rooms: list[Room], lighting=None) -> int:
    """Point lights in every room, as the scene's lighting description says (None: the
    default lights; see `synth.randomizers.lighting.SceneLighting`); returns how many."""
    import pyrender

    n = 0
    scale = 1.0 if lighting is None else lighting.intensity_scale
    color = LIGHT_COLOR if lighting is None else lighting.color
    for room in rooms:
        count = None if lighting is None else lighting.lights_per_room.get(room.id)
        positions = room_light_positions(room, count)
        intensity = LIGHT_INTENSITY_PER_M2 * room.area / len(positions) * scale
        for position in positions:
            pose = np.eye(4)
            pose[:3, 3] = position
            light = pyrender.PointLight(color=color, intensity=intensity)
            rs.scene.add_node(pyrender.Node(name=f"light_{n:03d}", light=light, matrix=pose))
            n += 1
    for beam in () if lighting is None else lighting.sun:
        light = pyrender.SpotLight(
            color=beam.color,
            intensity=beam.intensity,
            innerConeAngle=np.radians(beam.inner_cone_deg),
            outerConeAngle=np.radians(beam.cone_deg),
        )
        rs.scene.add_node(pyrender.Node(name=f"light_{n:03d}", light=light, matrix=_aim(beam)))
        n += 1
    return n


def _aim(beam) -> np.ndarray:
    """A light node's pose: at the beam's position, its -z axis along the beam."""
    forward = -np.asarray(beam.direction, dtype=np.float64)  # the node's +z points back
    side = np.cross((0.0, 0.0, 1.0), forward)
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0.0, 0.0])
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = side, np.cross(forward, side), forward
    pose[:3, 3] = beam.position
    return pose


def pyrender_camera(intrinsics: CameraIntrinsics):
    """A pyrender camera for OpenCV intrinsics.

    OpenGL puts pixel i's centre at window coordinate i + 0.5, OpenCV at i: shifting the
    principal point by half a pixel makes pixel (u, v) see the ray of OpenCV's (u, v)."""
    import pyrender

    return pyrender.IntrinsicsCamera(
        fx=intrinsics.fx,
        fy=intrinsics.fy,
        cx=intrinsics.cx + 0.5,
        cy=intrinsics.cy + 0.5,
        znear=Z_NEAR,
        zfar=Z_FAR,
    )


def build_render_scene(
    record: SceneRecord,
    geometry: Mapping[str, list[MeshData]],
    textures: Mapping[str, np.ndarray],
    intrinsics: CameraIntrinsics,
    lighting=None,
) -> RenderScene:
    """The pyrender scene of a scene: every entity's meshes, the rooms' lights (as `lighting`
    describes them, None: the default) and a camera."""
    import pyrender

    scene = _ordered_scene_class()(bg_color=(0.0, 0.0, 0.0, 1.0), ambient_light=AMBIENT)
    camera_node = pyrender.Node(name="camera", camera=pyrender_camera(intrinsics), matrix=np.eye(4))
    scene.add_node(camera_node)
    ids = {e.id: e.instance_id for e in (*record.objects, *record.humans)}
    rs = RenderScene(scene, camera_node, ids, {}, textures=textures)
    for eid in sorted(geometry, key=lambda e: ids[e]):
        parts = [p for p in geometry[eid] if len(p.faces)]
        pose = node_pose(record, eid, parts)
        rs.node_poses[eid] = pose
        local_to_node = np.linalg.inv(pose) @ entity_pose(record, eid)
        rs.parts[eid] = to_node_frame(parts, local_to_node)
        rs.nodes[eid] = [add_part(rs, eid, i, p) for i, p in enumerate(rs.parts[eid])]
    add_lights(rs, record.rooms, lighting)
    scene.fixed_bounds = world_bounds(rs)
    rs.sun_shadows = lighting is not None and lighting.sun_shadows and bool(lighting.sun)
    if rs.sun_shadows:
        scene.beams_reaching = beams_reaching(rs)
    return rs


def beams_reaching(rs: RenderScene, margin: float = REACH_MARGIN_M) -> dict[Any, frozenset]:
    """Mesh node -> the spot lights whose cone meets its bounding sphere (grown by `margin`).

    A beam adds exactly nothing outside its cone, so leaving it out of a node's lights changes
    no pixel (the others keep their order); with shadows, each beam a pixel sees costs a 3x3
    shadow-map lookup, the colour pass's dearest part on llvmpipe. Only for shadowed suns:
    without shadows pyrender gives each node at most 4 beams (the nearest), and filtering
    would change which."""
    beams = []
    for node in sorted(rs.scene._spot_light_nodes, key=_node_key):
        pose = rs.scene.get_pose(node)
        beams.append((node, pose[:3, 3], -pose[:3, 2], node.light.outerConeAngle))
    reach = {}
    for eid, nodes in rs.nodes.items():
        for node, part in zip(nodes, rs.parts[eid], strict=True):
            world = apply_transform(rs.node_poses[eid], part.vertices)
            centre = (world.min(0) + world.max(0)) / 2
            radius = float(np.sqrt(((world - centre) ** 2).sum(1).max())) + margin
            reach[node] = frozenset(n for n, *cone in beams if _meets(centre, radius, *cone))
    return reach


def _meets(centre: np.ndarray, radius: float, apex: np.ndarray, axis: np.ndarray, half_angle: float) -> bool:
    """Whether a sphere meets an endless cone (apex, unit axis, half-angle in radians)."""
    v = centre - apex
    distance = float(np.sqrt((v**2).sum()))
    if distance <= radius:
        return True
    off_axis = np.arccos(np.clip(float((v * axis).sum()) / distance, -1.0, 1.0))
    return bool(off_axis - np.arcsin(radius / distance) <= half_angle)


def world_bounds(rs: RenderScene) -> np.ndarray:
    """(2, 3) lower and upper world corners of every mesh shown (zeros for an empty scene)."""
    points = [apply_transform(rs.node_poses[eid], p.vertices) for eid, ps in rs.parts.items() for p in ps]
    if not points:
        return np.zeros((2, 3))
    return np.array([np.min([q.min(0) for q in points], 0), np.max([q.max(0) for q in points], 0)])


def triangle_count(rs: RenderScene) -> int:
    return sum(len(p.faces) for parts in rs.parts.values() for p in parts)
