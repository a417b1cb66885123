"""Compose a home with people: the named stages, each with its own random stream.

structure -> openings -> furniture (room templates, with small objects) -> people
(scenarios). A stage that draws an invalid result is drawn again from its own stream, so a
redraw in one stage never shifts another stage's random numbers. A home that fails as a whole
(or whose camera path does) is drawn again as a whole (`attempt`, `synth.home.redraws`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from s3dsg.geometry import Box3D
from s3dsg.mesh import Material, MeshData
from s3dsg.relations import SpatialRelation
from s3dsg.scene import IDENTITY4, Opening, Room, SceneObject, SceneRecord
from synth.config import SynthConfig
from synth.home.catalog import Catalog
from synth.layout import InvalidDraw
from synth.layout.floorplan import sample_rooms, walls_of
from synth.layout.furniture import FURNISHERS, HomeBuilder, RoomContext
from synth.layout.openings import sample_doors, sample_windows
from synth.layout.placement import Item, rounded, yaw_toward
from synth.layout.structure import box_mesh, ceiling_mesh, floor_mesh, merge, wall_pieces
from synth.layout.validate import check_no_overlaps, check_reachable

STAGES = ("structure", "openings", "furniture", "materials", "people", "faces", "clutter")
MAX_REDRAWS = 40
HOME_REDRAW_STREAM = 6  # attempt k >= 1 of a seed's home: SeedSequence([seed, 6, k])


@dataclass
class ComposedScene:
    """The record plus geometry: entity id -> meshes (objects local, people world) and textures.

    `bodies` (person id -> synth.people.place.PlacedBody) is there when the scene was just
    composed, so a renderer can re-pose a speaker's face per frame; a scene read back from
    USD has none and keeps every face still. `lighting` (a
    `synth.randomizers.lighting.SceneLighting`) is set by the lighting randomizer; None
    means the default lights.
    """

    record: SceneRecord
    geometry: dict[str, list[MeshData]]
    textures: dict[str, np.ndarray]
    bodies: dict[str, object] = field(default_factory=dict)
    lighting: object | None = None
    clutter_density: float | None = None  # the clutter stage's density, when just composed


def stage_generators(seed: int, attempt: int = 0) -> dict[str, np.random.Generator]:
    """One independent generator per stage, all derived from the run's seed; attempt k >= 1
    (a whole home drawn again) from its own sequence, so attempt 0 is the seed's first home."""
    root = np.random.SeedSequence(seed if attempt == 0 else [seed, HOME_REDRAW_STREAM, attempt])
    children = root.spawn(len(STAGES))
    return {name: np.random.default_rng(child) for name, child in zip(STAGES, children, strict=True)}


@dataclass
class Layout:
    """The furnished, empty home: stages 1 to 4."""

    rooms: list[Room]
    openings: list[Opening]
    home: HomeBuilder


def compose(config: SynthConfig, seed: int, manifest=None, *, attempt: int = 0) -> ComposedScene:
    """Compose one home from `config` and `seed` (`attempt` k >= 1: the seed's k-th redraw);
    the same inputs give the same scene."""
    from synth.assets.textures import sample_palette
    from synth.home.clutter_stage import place_clutter
    from synth.home.people_stage import populate
    from synth.randomizers import body_shapes, clutter_density

    rngs = stage_generators(seed, attempt)
    palette = sample_palette(rngs["materials"])
    layout = compose_layout(config, rngs, palette, manifest)
    structure = structure_objects(layout.rooms, layout.openings, config, palette, rngs["materials"])
    people, held = populate(
        config,
        layout.rooms,
        layout.openings,
        layout.home,
        structure,
        rngs["people"],
        rngs["faces"],
        body_shapes(config.randomizers, seed),
    )
    density = clutter_density(config.randomizers, seed, config.home.clutter)
    clutter = place_clutter(
        layout.home,
        layout.rooms,
        layout.openings,
        structure,
        people,
        held,
        density,
        rngs["clutter"],
        config.home.ceiling_height_m,
        config.home.wall_thickness_m / 2,
    )
    items = [*layout.home.items, *held, *clutter]
    scene = assemble(config, seed, layout.rooms, layout.openings, structure, items, people)
    scene.clutter_density = density
    return scene


def compose_layout(
    config: SynthConfig, rngs: dict[str, np.random.Generator], palette, manifest=None
) -> Layout:
    """Rooms, doors and windows, furniture and small objects, redrawn until valid."""
    from synth.assets.manifest import load_manifest

    catalog = Catalog(manifest or load_manifest(), palette)
    half = config.home.wall_thickness_m / 2
    for _ in range(MAX_REDRAWS):
        rooms = sample_rooms(list(config.home.rooms), config.home.ceiling_height_m, rngs["structure"])
        try:
            doors = sample_doors(rooms, rngs["openings"])
        except InvalidDraw:
            continue
        windows = sample_windows(rooms, rngs["openings"])
        home = HomeBuilder(catalog)
        try:
            for room in rooms:
                furnish_room(home, room, [*doors, *windows], half, rngs["furniture"])
            fit_openings(home, [*doors, *windows], config.home.wall_thickness_m, rngs["furniture"])
            check_no_overlaps(home.items)
            check_reachable_turning_doors(rooms, doors, home, half)
        except InvalidDraw:
            continue
        break
    else:
        raise InvalidDraw(f"no valid home after {MAX_REDRAWS} draws")
    return Layout(rooms, [*doors, *windows], home)


def furnish_room(home: HomeBuilder, room: Room, openings, half: float, rng: np.random.Generator) -> None:
    """Run the room's template until it succeeds, discarding failed attempts whole."""
    for _ in range(MAX_REDRAWS):
        mark, counts = len(home.items), dict(home.counts)
        try:
            FURNISHERS[room.type](RoomContext(home, room, openings, half), rng)
            return
        except InvalidDraw:
            del home.items[mark:]
            home.counts = counts
    raise InvalidDraw(f"{room.id}: no valid furniture after {MAX_REDRAWS} draws")


def fit_openings(home: HomeBuilder, openings, thickness: float, rng) -> None:
    """A door or window asset set into each opening, as thick as the wall."""
    for o in openings:
        built = home.make(o.kind, rng, size=(o.width, thickness, o.height))
        x, y, z = o.center[0], o.center[1], o.center[2] - o.height / 2
        item = home.add(o.kind, built, x, y, z, yaw_toward(o.normal), o.rooms[0], blocks=False)
        item.entity_id = o.id  # the opening's own id


def check_reachable_turning_doors(rooms, doors, home: HomeBuilder, half: float) -> None:
    """`check_reachable` with the doors' open leaves, each door turned the way that leaves the
    robot more floor: its frame is symmetric, so turned about, its leaf swings from the other
    jamb into the other room (one leaf may otherwise shut a room's far side off)."""
    from scipy import ndimage

    from synth.layout.validate import CELL, free_space

    def floor_reached() -> int:
        walkable, lo = free_space(rooms, doors, home.items, half)
        labels, _ = ndimage.label(walkable)
        at = [np.floor((np.asarray(o.center[:2]) - lo) / CELL).astype(int) for o in doors]
        wanted = {int(labels[i, j]) for i, j in at if 0 <= i < labels.shape[0] and 0 <= j < labels.shape[1]}
        return int(np.isin(labels, sorted(wanted - {0})).sum())

    turn = np.diag([-1.0, -1.0, 1.0, 1.0])
    for item in (it for it in home.items if it.kind == "door"):
        before = floor_reached()
        item.pose = item.pose @ turn
        if floor_reached() <= before:
            item.pose = item.pose @ turn  # back: turning it gained nothing
    check_reachable(rooms, doors, home.items, half)


@dataclass
class Structure:
    """Floors, walls and ceilings as entities with world-space meshes."""

    objects: list[tuple[str, str, str | None, list[MeshData]]]  # (id, semantic class, room, meshes)
    floors: dict[str, str]
    textures: dict[str, np.ndarray]


def structure_objects(rooms, openings, config: SynthConfig, palette, rng) -> Structure:
    from synth.layout.materials import structure_surfaces

    wall, floor_surfaces, ceiling = structure_surfaces([r.type for r in rooms], palette, rng)
    wall_mat, ceiling_mat = wall.material, ceiling.material
    textures = {s.texture_name: s.texture for s in floor_surfaces if s.texture is not None}
    objects, floors = [], {}
    for room, surface in zip(rooms, floor_surfaces, strict=True):
        fid = f"floor_{room.id}"
        floors[room.id] = fid
        objects.append((fid, "floor", room.id, [floor_mesh(room, surface.material, uv_scale=surface.tile_m)]))
        objects.append((f"ceiling_{room.id}", "ceiling", room.id, [ceiling_mesh(room, ceiling_mat)]))
    for n, wall in enumerate(walls_of(rooms)):
        boxes = wall_pieces(wall, openings, config.home.ceiling_height_m, config.home.wall_thickness_m)
        parts = [box_mesh(f"wall_{n}_{i}", lo, hi, wall_mat) for i, (lo, hi) in enumerate(boxes)]
        if parts:
            objects.append((f"wall_{n}", "wall", None, [merge(f"wall_{n}", parts)]))
    return Structure(objects, floors, textures)


def _box_of(item: Item) -> Box3D:
    size = item.size
    center = item.to_world((0.0, 0.0, size[2] / 2))
    return Box3D(center=rounded(center), extent=rounded(size), rotation=_rot(item.pose))


def _rot(pose: np.ndarray) -> tuple:
    return tuple(tuple(round(float(v), 12) + 0.0 for v in row) for row in pose[:3, :3])


def assemble(config, seed, rooms, openings, structure: Structure, items, people) -> ComposedScene:
    """Entity records with instance ids in a stable order, and their geometry."""
    geometry: dict[str, list[MeshData]] = {}
    textures: dict[str, np.ndarray] = dict(structure.textures)
    objects: list[SceneObject] = []
    next_instance = 1
    for eid, semantic, room, meshes in structure.objects:
        lower = np.min([m.vertices.min(0) for m in meshes], axis=0)
        upper = np.max([m.vertices.max(0) for m in meshes], axis=0)
        objects.append(
            SceneObject(
                id=eid,
                instance_id=next_instance,
                class_name=semantic,
                semantic_class=semantic,
                box=Box3D.from_bounds(rounded(lower), rounded(upper)),
                room=room,
                asset_id=f"structure_{semantic}",
                category="structure",
                pose=IDENTITY4,
                size=rounded(upper - lower),
            )
        )
        geometry[eid] = meshes
        next_instance += 1
    for item in items:
        entry = item.geometry.entry
        objects.append(
            SceneObject(
                id=item.entity_id,
                instance_id=next_instance,
                class_name=entry.class_name,
                semantic_class=entry.semantic_class,
                box=_box_of(item),
                room=item.room,
                affordances=list(entry.affordances),
                asset_id=entry.id,
                category=entry.category,
                pose=tuple(tuple(float(v) for v in row) for row in item.pose),
                size=rounded(item.size),
                anchors=item.anchors(),
                parent=item.parent,
            )
        )
        geometry[item.entity_id] = list(item.geometry.parts)
        textures.update(item.geometry.textures)
        next_instance += 1
    spatial = spatial_relations(items, {eid: semantic for eid, semantic, _, _ in structure.objects}, people)
    humans, relations = [], []
    for person in people:
        humans.append(person.record.model_copy(update={"instance_id": next_instance}))
        geometry[person.record.id] = person.parts
        relations.extend(person.relations)
        next_instance += 1
    geometry = unique_material_names(geometry)
    bodies = {person.record.id: person.body for person in people}
    record = SceneRecord(
        scene_id=f"{config.preset}_seed{seed}",
        seed=seed,
        config=config.model_dump(mode="json"),
        rooms=rooms,
        openings=openings,
        objects=objects,
        humans=humans,
        relationships=relations,
        spatial_relations=spatial,
    )
    return ComposedScene(record, geometry, textures, bodies)


def spatial_relations(items, structure_classes: dict[str, str], people) -> list[SpatialRelation]:
    """What each placed thing rests on (`on`), hangs on (`hanging on`, a wall) or is held by
    (`held by`, a person), from its parent, as 3DSSG records support."""
    people_ids = {p.record.id for p in people}
    out = []
    for item in items:
        if item.parent is None:
            continue
        if item.parent in people_ids:
            predicate = "held by"
        elif structure_classes.get(item.parent) == "wall":
            predicate = "hanging on"
        else:
            predicate = "on"
        out.append(SpatialRelation(subject=item.entity_id, predicate=predicate, object=item.parent))
    return out


def unique_material_names(geometry: dict[str, list[MeshData]]) -> dict[str, list[MeshData]]:
    """Rename materials so one name means one material across the scene (assets reuse names)."""
    seen: dict[str, Material] = {}
    renamed: dict[tuple, str] = {}
    out: dict[str, list[MeshData]] = {}
    for eid, parts in geometry.items():
        new_parts = []
        for part in parts:
            material = part.material
            key = tuple(sorted(material.model_dump().items()))
            if key not in renamed:
                name, n = material.name, 1
                while name in seen and seen[name] != material:
                    name, n = f"{material.name}_{n}", n + 1
                renamed[key] = name
                seen[name] = material.model_copy(update={"name": name})
            name = renamed[key]
            if name != material.name:
                part = MeshData(part.name, part.vertices, part.faces, seen[name], part.uvs, part.normals)
            new_parts.append(part)
        out[eid] = new_parts
    return out


__all__ = ["HOME_REDRAW_STREAM", "ComposedScene", "Layout", "compose", "compose_layout", "stage_generators"]
