"""The clutter stage: things rest on their supports, overlap nothing, are recorded as spatial
edges in scene.json and the USD stage, scale with the density knob and its randomizer, and
the same seed gives the same things."""

from __future__ import annotations

import math

import numpy as np
import pytest

from s3dsg.scene import SceneRecord
from synth.config import load_config
from synth.home.compose import compose
from synth.layout.clutter.boxes import UprightBox, overlap, points_inside
from synth.layout.clutter.tables import ACTIVITY_PROPS

STRUCTURE = {"wall", "floor", "ceiling", "door", "window"}
SEEDS = (1,)


def _config(preset: str = "tiny", **home):
    config = load_config(preset)
    return config.model_copy(update={"home": config.home.model_copy(update=home)}) if home else config


@pytest.fixture(scope="module")
def scenes():
    return {seed: compose(_config(), seed) for seed in SEEDS}


@pytest.fixture(scope="module")
def bare():
    """The same homes without the clutter stage (density 0)."""
    return {seed: compose(_config(clutter=0.0), seed) for seed in SEEDS}


def _world(scene, eid: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(world vertices, faces) of an entity's meshes."""
    obj = next(o for o in scene.record.objects if o.id == eid)
    pose = np.asarray(obj.pose)
    return [(m.vertices @ pose[:3, :3].T + pose[:3, 3], m.faces) for m in scene.geometry[eid]]


def _hits_below(meshes, xy: np.ndarray) -> np.ndarray:
    """Heights where a vertical line through `xy` crosses the meshes (an independent cast)."""
    out = []
    for v, f in meshes:
        t = v[f]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
        ok = np.abs(area) > 1e-12
        w1 = ((xy[0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (xy[1] - a[:, 1])) / np.where(
            ok, area, 1
        )
        w2 = ((b[:, 0] - a[:, 0]) * (xy[1] - a[:, 1]) - (xy[0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / np.where(
            ok, area, 1
        )
        inside = ok & (w1 >= 0) & (w2 >= 0) & (w1 + w2 <= 1)
        out.extend((a[:, 2] + w1 * (b[:, 2] - a[:, 2]) + w2 * (c[:, 2] - a[:, 2]))[inside])
    return np.asarray(out)


def _clutter(record: SceneRecord, bare: SceneRecord, on: str = "furniture"):
    """(thing, its support) of what the clutter stage placed (what the bare home lacks), on a
    piece of furniture, or with `on` "any" wherever it is (a wall, the floor)."""
    kinds = {o.id: o for o in record.objects}
    before = {o.id for o in bare.objects}
    for o in record.objects:
        parent = kinds.get(o.parent) if o.parent else None
        if o.id in before or parent is None or (on == "furniture" and parent.semantic_class in STRUCTURE):
            continue
        yield o, parent


def _box(o) -> UprightBox:
    pose = np.asarray(o.pose)
    size = np.asarray(o.size)
    return UprightBox(
        pose[:3, :3] @ [0, 0, size[2] / 2] + pose[:3, 3], size / 2, math.atan2(pose[1, 0], pose[0, 0])
    )


def test_things_rest_on_their_supports_within_a_centimetre(scenes, bare) -> None:
    checked = 0
    for seed, scene in scenes.items():
        for obj, support in _clutter(scene.record, bare[seed].record):
            pose = np.asarray(obj.pose)
            bottom = pose[2, 3]
            meshes = _world(scene, support.id)
            hits = _hits_below(meshes, pose[:2, 3])
            under = hits[hits <= bottom + 0.01]
            assert len(under), f"{obj.id} has nothing of {support.id} under its centre"
            assert bottom - under.max() <= 0.01, (
                f"{obj.id} floats {bottom - under.max():.3f} m over {support.id}"
            )
            # Nothing of the support inside the thing's box (it does not sink in).
            verts = np.concatenate([v for v, _ in meshes])
            assert not points_inside(_box(obj).grown(-0.01), verts), f"{obj.id} sinks into {support.id}"
            checked += 1
    assert checked >= 20


def test_no_two_things_overlap_and_none_touches_a_person(scenes, bare) -> None:
    for seed, scene in scenes.items():
        record = scene.record
        placed = [o for o, _ in _clutter(record, bare[seed].record, on="any")]
        others = [o for o in record.objects if o.semantic_class not in STRUCTURE | {"rug"}]
        for o in placed:
            for other in others:
                if other.id in (o.id, o.parent) or o.id == other.parent:
                    continue
                assert not overlap(_box(o), _box(other)), f"{o.id} overlaps {other.id}"
            for person in record.humans:
                body = np.concatenate([m.vertices for m in scene.geometry[person.id]])
                assert not points_inside(_box(o), body), f"{o.id} is inside {person.id}"


def test_every_placed_thing_is_a_spatial_edge_in_scene_json_and_usd(scenes, tmp_path) -> None:
    from synth.home.output import write_composed

    scene = scenes[SEEDS[0]]
    record = scene.record
    edges = {(e.subject, e.predicate, e.object) for e in record.spatial_relations}
    for o in record.objects:
        if o.parent is not None:
            assert any(s == o.id and t == o.parent for s, _, t in edges), o.id
    predicates = {p for _, p, _ in edges}
    assert {"on", "hanging on"} <= predicates
    assert record.to_graph().spatial_edges == record.spatial_relations
    write_composed(tmp_path, scene, _config(), SEEDS[0])
    again = SceneRecord.model_validate_json((tmp_path / "scene.json").read_text())
    assert again.spatial_relations == record.spatial_relations
    from pxr import Usd

    from synth.usd.read import read_stage

    read, _ = read_stage(tmp_path / "scene.usda")
    assert read.spatial_relations == record.spatial_relations
    stage = Usd.Stage.Open(str(tmp_path / "scene.usda"))
    subject, _, target = next(e for e in sorted(edges) if e[1] == "on")
    prim = next(p for p in stage.Traverse() if p.GetName() == subject)
    targets = prim.GetRelationship("s3dsg:spatial:on").GetTargets()
    assert [t.name for t in targets] == [target]


def test_the_same_seed_gives_the_same_things(scenes) -> None:
    again = compose(_config(), SEEDS[0])
    assert again.record.model_dump_json() == scenes[SEEDS[0]].record.model_dump_json()


def test_density_scales_the_clutter_and_zero_leaves_the_home_as_it_was(scenes, bare) -> None:
    def count(scene) -> int:
        return sum(1 for o in scene.record.objects if o.parent is not None)

    none = bare[SEEDS[0]]
    more = compose(_config(clutter=2.0), SEEDS[0])
    assert count(none) < count(scenes[SEEDS[0]]) < count(more)
    # Stage 6 draws from its own stream: the rest of the home is what it was without it.
    ids = {o.id for o in none.record.objects}
    kept = [o for o in scenes[SEEDS[0]].record.objects if o.id in ids]
    assert [o.model_dump() for o in kept] == [o.model_dump() for o in none.record.objects]

    # People come after every object, so only their instance ids move up.
    def people(scene) -> list[dict]:
        return [h.model_dump(exclude={"instance_id"}) for h in scene.record.humans]

    assert people(none) == people(scenes[SEEDS[0]])


def test_the_clutter_randomizer_draws_a_density_per_scene() -> None:
    from synth.randomizers import ClutterRandomizer, clutter_density

    r = ClutterRandomizer(density=(0.2, 1.8))
    drawn = {clutter_density([r], seed, 1.0) for seed in range(8)}
    assert len(drawn) > 4 and all(0.2 <= d <= 1.8 for d in drawn)
    assert clutter_density([], 3, 0.7) == 0.7
    assert clutter_density([r], 3, 1.0) == clutter_density([r], 3, 1.0)
    with pytest.raises(ValueError, match="density must lie within"):
        ClutterRandomizer(density=(0.5, 9.0))
    # Composition draws it; the manifest's randomizer entry reports it.
    from synth.randomizers import randomize_scene

    config = _config().model_copy(update={"randomizers": [r]})
    scene = compose(config, SEEDS[0])
    _, draws = randomize_scene(config.randomizers, scene, SEEDS[0])
    assert draws["clutter"] == {"density": clutter_density([r], SEEDS[0], 1.0)}


def test_activity_props_stand_within_reach(scenes) -> None:
    from synth.home.clutter_stage import NEAR, REACH

    found = wanted = 0
    for scene in scenes.values():
        record = scene.record
        classes = {o.id: o.semantic_class for o in record.objects}
        for person in record.humans:
            body = scene.bodies[person.id]
            hands = np.asarray(body.held_object_point)
            rels = [r for r in record.relationships if r.subject == person.id]
            props = {
                k
                for r in rels
                for key in ((r.frame, classes.get(r.object, "")), (r.frame, "*"))
                for k in ACTIVITY_PROPS.get(key, ())
            }
            for kind in props:
                wanted += 1
                near = [
                    o
                    for o in record.objects
                    if o.asset_id == kind
                    and np.linalg.norm(np.asarray(o.pose)[:2, 3] - hands[:2]) <= REACH + NEAR
                ]
                found += bool(near)
    assert wanted >= 3
    assert found / wanted >= 0.5, f"{found} of {wanted} props at hand"


def test_clutter_is_in_the_masks_clouds_and_exports(generated_all_formats) -> None:
    """The small things of a generated dataset are entities like any other: instance ids,
    masks, clouds, COCO annotations."""
    import json

    from s3dsg.codecs import read_image
    from synth.exports import export_dir
    from synth.exports.common import load_dataset

    root = generated_all_formats
    record = SceneRecord.model_validate_json((root / "scene.json").read_text())
    small = {
        o.instance_id: o for o in record.objects if o.category == "small_object" and o.parent is not None
    }
    assert len(small) >= 10
    ds = load_dataset(root)
    seen = set()
    for frame in range(len(list((root / "frames" / "rgb").iterdir()))):
        seen |= set(np.unique(read_image(ds.path("instance", frame))).tolist()) & set(small)
    assert seen, "no small thing in any frame"
    for iid in small:
        assert (root / "pointclouds" / "instances" / f"{small[iid].id}.ply").is_file()
    coco = json.loads((export_dir(root, "coco") / "annotations.json").read_text())
    annotated = {a["instance_id"] for a in coco["annotations"]}
    assert seen <= annotated
    names = {c["name"] for c in coco["categories"]}
    assert {small[i].semantic_class for i in seen} <= names
