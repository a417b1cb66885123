"""Randomizers (synth/randomizers/): config, streams, each one's effect and nothing more,
same seed same bytes, and today's bytes without them."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from s3dsg.errors import InputError

SEED = 3
FRAMES = 4
PHOTOMETRIC = [
    {"kind": "lighting", "sun_probability": 1.0},
    {"kind": "materials"},
    {"kind": "people", "clothing_patterns": ["solid", "stripes", "checks", "plaid", "stripes"]},
    {"kind": "depth_noise", "holes": [0.01, 0.02]},
    {"kind": "rgb_noise"},
]


def _config(randomizers: list[dict]):
    from synth.config import SynthConfig, load_config

    data = load_config("tiny").model_dump(mode="json")
    data["camera"] |= {"width": 96, "height": 72, "frames": FRAMES}
    data["randomizers"] = randomizers
    return SynthConfig.model_validate(data)


def _hashes(root: Path, under: str = "") -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted((root / under).rglob("*"))
        if p.is_file()
    }


# --- config ---------------------------------------------------------------------------------


def test_every_table_entry_is_its_kind():
    from synth.randomizers import RANDOMIZERS

    for kind, model in RANDOMIZERS.items():
        assert model().kind == kind
        assert _config([{"kind": kind}]).randomizers[0].kind == kind


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"kind": "fog"}, "Input tag 'fog'.*expected tags: 'lighting'"),
        ({"kind": "lighting", "intensity": [1.4, 0.6]}, r"randomizers\.0\.lighting\.intensity: range"),
        ({"kind": "camera", "hfov_deg": [5.0, 80.0]}, "hfov_deg must lie within"),
        ({"kind": "depth_noise", "colour": 1}, r"depth_noise\.colour: Extra inputs"),
        ({"kind": "rgb_noise", "jpeg_quality": [95, 70]}, "low end above"),
        (
            {"kind": "people", "clothing_patterns": ["polka"]},
            r"clothing_patterns\.0: Input should be",
        ),
        (
            {"kind": "people", "clothing_patterns": []},
            r"clothing_patterns: List should have at least",
        ),
    ],
)
def test_bad_randomizer_is_one_clear_error(tmp_path, entry, message):
    from synth.config import load_config

    lines = ["[[randomizers]]", *(f"{k} = {json.dumps(v)}" for k, v in entry.items())]
    path = tmp_path / "c.toml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=message) as info:
        load_config("tiny", path)
    assert "\n" not in str(info.value)


def test_bad_randomizer_exits_2_with_one_line(tmp_path, capsys):
    from s3dsg.cli import run

    path = tmp_path / "c.toml"
    path.write_text('[[randomizers]]\nkind = "fog"\n')
    assert run(["synth", "config", "--preset", "tiny", "--config", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "fog" in err


def test_bad_clothing_pattern_exits_2_with_one_line(tmp_path, capsys):
    from s3dsg.cli import run

    path = tmp_path / "c.toml"
    path.write_text('[[randomizers]]\nkind = "people"\nclothing_patterns = ["stripes", "polka"]\n')
    assert run(["synth", "config", "--preset", "tiny", "--config", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "clothing_patterns" in err and "'plaid'" in err


def test_a_kind_listed_twice_is_refused():
    with pytest.raises(ValueError, match="listed twice: lighting"):
        _config([{"kind": "lighting"}, {"kind": "lighting"}])


def test_without_randomizers_the_config_dumps_as_before():
    from synth.config import load_config

    assert "randomizers" not in load_config("benchmark").model_dump(mode="json")
    randomized = load_config("benchmark-randomized")
    assert [r.kind for r in randomized.randomizers] == [
        "lighting", "materials", "clutter", "people", "camera", "depth_noise", "rgb_noise"
    ]  # fmt: skip
    assert randomized.home == load_config("benchmark").home


def test_streams_are_named_not_positional():
    from synth.randomizers.base import kind_number, stream

    # crc32 of the name: stable across processes and Python versions (hash() is salted).
    assert kind_number("lighting") == 0xCB081573
    a = stream(1, "lighting").uniform(size=3)
    assert np.array_equal(a, stream(1, "lighting").uniform(size=3))
    assert not np.array_equal(a, stream(1, "materials").uniform(size=3))
    assert not np.array_equal(a, stream(2, "lighting").uniform(size=3))


# --- the sensor models on synthetic images ----------------------------------------------------


def test_depth_noise_grows_with_range_and_keeps_no_surface():
    from synth.randomizers.depth_noise import DepthNoise

    sensor = DepthNoise(edge_dropout=(0.0, 0.0), holes=(0.0, 0.0))
    errors = {}
    for z in (1.0, 2.0, 4.0):
        depth = np.full((120, 160), z, dtype=np.float32)
        depth[:10] = 0.0  # no surface stays no surface
        noisy = sensor.apply(depth, np.random.default_rng(0))
        assert (noisy[:10] == 0).all() and (noisy[10:] > 0).all()
        errors[z] = float(np.std(noisy[10:] - z))
        steps = np.unique(noisy[10:])
        assert len(steps) > 1  # disparity steps, a few of them
    assert errors[1.0] < errors[2.0] < errors[4.0]
    # Nguyen et al.'s sigma at 4 m is 0.0258 m; quantisation adds a little.
    assert 0.02 < errors[4.0] < 0.04
    beyond = sensor.apply(np.full((8, 8), 9.0, dtype=np.float32), np.random.default_rng(0))
    assert (beyond == 0).all()


def test_depth_noise_drops_edges_and_is_deterministic():
    from synth.randomizers.depth_noise import DepthNoise

    depth = np.full((60, 80), 3.0, dtype=np.float32)
    depth[:, 40:] = 1.5
    sensor = DepthNoise(edge_dropout=(1.0, 1.0), holes=(0.0, 0.0))
    noisy = sensor.apply(depth, np.random.default_rng(5))
    assert (noisy[:, 39:41] == 0).all() and (noisy[:, :38] > 0).all()
    again = sensor.apply(depth, np.random.default_rng(5))
    assert np.array_equal(noisy, again)
    tof = DepthNoise(model="tof", axial_sigma=(0.005, 0.002), holes=(0.05, 0.05), edge_dropout=(0.0, 0.0))
    out = tof.apply(depth, np.random.default_rng(5))
    assert 0.03 < float((out == 0).mean()) < 0.09  # the holes' share


def _context(previous=None, dt=None, draws=None):
    from synth.randomizers.base import FrameContext

    return FrameContext(0, np.eye(4), previous, dt, 80.0, 80.0, 47.5, 35.5, draws or {})


def _images():
    from synth.render.renderer import FrameImages

    rng = np.random.default_rng(1)
    rgb = np.zeros((72, 96, 3), dtype=np.uint8)
    rgb[:, 48:] = 200
    rgb[10:20, 10:20] = rng.integers(0, 255, (10, 10, 3))
    mask = np.arange(72 * 96, dtype=np.uint16).reshape(72, 96)
    return FrameImages(rgb, np.full((72, 96), 2.0, dtype=np.float32), mask, mask // 2)


def test_rgb_noise_changes_only_the_colour():
    from synth.randomizers.rgb_noise import RgbNoise

    images = _images()
    out = RgbNoise().frame(images, _context(), np.random.default_rng(0))
    assert out.instance is images.instance and out.semantic is images.semantic and out.depth is images.depth
    assert 75 <= out.jpeg_quality <= 95
    diff = out.rgb.astype(int) - images.rgb.astype(int)
    assert diff.std() > 0.5 and abs(diff.mean()) < 2.0
    # Shot noise grows with the signal.
    assert diff[:, 60:].std() > diff[30:, :40].std()


def test_motion_blur_follows_the_camera():
    from synth.randomizers.rgb_noise import RgbNoise

    images = _images()
    turned = np.eye(4)
    angle = np.radians(3.0)
    turned[:3, :3] = [[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]]
    quiet = RgbNoise(read_noise_e=(0.0, 0.0), full_well_e=(1e9, 1e9), exposure_s=(0.1, 0.1))
    still = quiet.frame(images, _context(), np.random.default_rng(0)).rgb
    moving = quiet.frame(images, _context(turned, 0.1), np.random.default_rng(0)).rgb
    assert np.abs(still.astype(int) - images.rgb.astype(int)).max() <= 1  # no motion, no blur
    edge = np.abs(moving.astype(int) - images.rgb.astype(int))[:, 40:56]
    assert edge.max() > 50  # the vertical edge is smeared sideways
    assert np.abs(moving.astype(int) - images.rgb.astype(int))[30:, 25:35].max() <= 1  # flat stays flat


def test_kelvin_colours():
    from synth.randomizers.lighting import kelvin_to_rgb

    warm, daylight = kelvin_to_rgb(2700.0), kelvin_to_rgb(6500.0)
    assert warm[0] == 1.0 and warm[2] < 0.6
    assert min(daylight) > 0.93


# --- whole runs ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def composed():
    from synth.home.compose import compose

    return compose(_config([]), SEED)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, composed) -> dict[str, Path]:
    """The same scene generated without randomizers and with every photometric one."""
    import synth.generation.generate as gen

    original = gen.scene_for
    gen.scene_for = lambda *args: composed
    try:
        out = {}
        for name, randomizers in (("none", []), ("photometric", PHOTOMETRIC)):
            out[name] = tmp_path_factory.mktemp(name)
            result = gen.generate(_config(randomizers), SEED, out[name], formats=["solo"], progress=False)
            assert result.complete
    finally:
        gen.scene_for = original
    return out


def test_photometric_randomizers_leave_the_ground_truth(runs):
    from s3dsg.ply import read_ply

    none, rand = _hashes(runs["none"]), _hashes(runs["photometric"])
    for kind in ("instance", "semantic", "heads"):
        keys = [k for k in none if k.startswith(f"frames/{kind}/")]
        assert keys and all(none[k] == rand[k] for k in keys), kind
    clean = sorted(k for k in rand if k.startswith("frames/depth_clean/"))
    assert len(clean) == FRAMES
    assert all(rand[k] == none[k.replace("depth_clean", "depth")] for k in clean)  # exact depth, moved
    for kind in ("rgb", "depth", "depth_mm"):
        keys = [k for k in none if k.startswith(f"frames/{kind}/")]
        assert all(none[k] != rand[k] for k in keys), kind
    ca = read_ply(runs["none"] / "pointclouds/scene.ply")
    cb = read_ply(runs["photometric"] / "pointclouds/scene.ply")
    for field in ("x", "y", "z", "instance"):
        assert np.array_equal(ca[field], cb[field])
    assert not np.array_equal(ca["red"], cb["red"])  # the materials' colours
    scene_a = json.loads((runs["none"] / "scene.json").read_text())
    scene_b = json.loads((runs["photometric"] / "scene.json").read_text())
    assert [o["box"] for o in scene_a["objects"]] == [o["box"] for o in scene_b["objects"]]
    assert [h["box"] for h in scene_a["humans"]] == [h["box"] for h in scene_b["humans"]]


def test_randomizers_are_recorded(runs):
    from s3dsg.dataset import DEPTH_CLEAN

    manifest = json.loads((runs["photometric"] / "manifest.json").read_text())
    assert [r["kind"] for r in manifest["randomizers"]] == [r["kind"] for r in PHOTOMETRIC]
    lighting = manifest["randomizers"][0]
    people = manifest["randomizers"][2]["drawn"]
    patterns = [looks[g] for looks in people.values() for g in ("top", "bottom")]
    assert set(patterns) - {"solid"}  # the runs above cover patterned clothes
    assert 0.6 <= lighting["drawn"]["intensity_scale"] <= 1.4
    assert lighting["parameters"]["sun_probability"] == 1
    assert DEPTH_CLEAN in [f["path"] for f in manifest["files"]]
    config = json.loads((runs["photometric"] / "config.json").read_text())
    assert [r["kind"] for r in config["config"]["randomizers"]] == [r["kind"] for r in PHOTOMETRIC]
    solo = json.loads((runs["photometric"] / "exports/solo/metadata.json").read_text())
    assert solo["scenarioActiveRandomizers"] == [r["kind"] for r in PHOTOMETRIC]
    plain = json.loads((runs["none"] / "manifest.json").read_text())
    assert "randomizers" not in plain and DEPTH_CLEAN not in [f["path"] for f in plain["files"]]
    plain_solo = json.loads((runs["none"] / "exports/solo/metadata.json").read_text())
    assert plain_solo["scenarioActiveRandomizers"] == []


def test_a_randomized_dataset_validates(runs):
    from synth.checks.dataset_contract import validate_dataset

    assert validate_dataset(runs["photometric"]) == []


def test_same_seed_same_bytes_and_resume(runs, composed, tmp_path):
    import synth.generation.generate as gen

    original = gen.scene_for
    gen.scene_for = lambda *args: composed
    try:
        config = _config(PHOTOMETRIC)
        partial = gen.generate(config, SEED, tmp_path, formats=["solo"], progress=False, stop_after=2)
        assert not partial.complete
        gen.generate(config, SEED, tmp_path, formats=["solo"], progress=False)
    finally:
        gen.scene_for = original
    assert _hashes(tmp_path) == _hashes(runs["photometric"])


def test_randomizers_do_not_change_the_composed_scene(composed):
    """They return new descriptions; the composed scene they got is left as it was."""
    from synth.randomizers import randomize_scene

    before = {eid: [p.material for p in parts] for eid, parts in composed.geometry.items()}
    changed, draws = randomize_scene(_config(PHOTOMETRIC).randomizers, composed, SEED)
    assert {eid: [p.material for p in parts] for eid, parts in composed.geometry.items()} == before
    assert composed.lighting is None and changed.lighting is not None
    assert set(draws) == {"lighting", "materials", "people"}
    # Adding a randomizer leaves another's draws alone: each has its own stream.
    _, alone_draws = randomize_scene(_config([PHOTOMETRIC[0]]).randomizers, composed, SEED)
    assert alone_draws["lighting"] == draws["lighting"]


def test_camera_randomizer_changes_intrinsics_and_height(composed, tmp_path):
    import synth.generation.generate as gen
    from s3dsg.camera import Trajectory
    from s3dsg.io import read_model

    original = gen.scene_for
    gen.scene_for = lambda *args: composed
    try:
        entry = {"kind": "camera", "hfov_deg": [85.0, 89.0], "robot_height_m": [0.7, 0.8]}
        gen.generate(_config([entry]), SEED, tmp_path, formats=[], progress=False, stop_after=0)
    finally:
        gen.scene_for = original
    trajectory = read_model(tmp_path / "camera/trajectory.json", Trajectory)
    k = trajectory.intrinsics
    hfov = np.degrees(2 * np.arctan(k.width / 2 / k.fx))
    assert 85.0 <= hfov <= 89.0
    heights = trajectory.matrices("opencv")[:, 2, 3]
    assert np.all((heights > 0.69) & (heights < 0.81))


def test_body_shapes_are_drawn_inside_the_people_stage(composed):
    """Shapes within the asked ranges, bodies placed and checked as usual, the home unchanged."""
    from synth.home.compose import compose

    entry = {"kind": "people", "weight": [0.9, 0.95], "proportions": [0.1, 0.15]}
    shaped = compose(_config([entry]), SEED)
    assert shaped.record.rooms == composed.record.rooms
    assert [o.box for o in shaped.record.objects][:10] == [o.box for o in composed.record.objects][:10]
    for person in shaped.record.humans:
        phenotype = person.state.body.phenotype
        assert 0.9 <= phenotype["weight"] <= 0.95 and 0.1 <= phenotype["proportions"] <= 0.15
    assert all(p.state.body.phenotype["proportions"] >= 0.25 for p in composed.record.humans)


def test_the_pipeline_may_not_read_the_exact_depth(runs):
    from pipeline.inputs.robot_dataset import RobotDataset
    from s3dsg.dataset import DEPTH_CLEAN

    robot = RobotDataset(runs["photometric"])
    with pytest.raises(PermissionError, match="ground truth"):
        robot.path(DEPTH_CLEAN.format(frame=0))
    noisy = robot.depth(0)  # what it reads is the sensor's
    assert (noisy == 0).any() and robot.path("frames/depth/000000.exr").is_file()


# --- clothing patterns (the people randomizer) ------------------------------------------------


def _dressed(composed, patterns: list[str]):
    from synth.randomizers import randomize_scene

    entry = {"kind": "people", "clothing_patterns": patterns}
    return randomize_scene(_config([entry]).randomizers, composed, SEED)[0]


def _looking_at(target: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """An OpenCV camera-to-world pose at `eye` looking at `target` (Z up)."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, np.cross(z, x), z, eye
    return pose


def _render_person(scene, person_id: str):
    from s3dsg.camera import CameraIntrinsics
    from synth.render import FrameRenderer, id_tables, semantic_lookup

    k = CameraIntrinsics(width=128, height=96, fx=110.0, fy=110.0, cx=64.0, cy=48.0)
    body = scene.bodies[person_id]
    ahead = np.array([*body.gaze_direction[:2], 0.0])
    target = body.head_position - (0.0, 0.0, 0.5)
    pose = _looking_at(target, target + 1.6 * ahead / np.linalg.norm(ahead))
    lookup = semantic_lookup(id_tables(scene.record)[0])
    renderer = FrameRenderer(scene.record, scene.geometry, scene.textures, k, lookup, scene.bodies)
    return renderer.render_frame(0, pose)


def test_a_pattern_changes_the_clothing_pixels_and_nothing_else(composed):
    """Solid and striped clothes (same colours: the patterns are drawn after them): the same masks and
    depth, other RGB inside the people's masks, the same RGB everywhere else."""
    from scipy.ndimage import binary_dilation

    solid, striped = _dressed(composed, ["solid"]), _dressed(composed, ["stripes"])
    person = sorted(composed.bodies)[0]
    assert [p.material.base_color for p in solid.geometry[person]] == [
        p.material.base_color for p in striped.geometry[person]
    ]
    a, b = _render_person(solid, person), _render_person(striped, person)
    assert np.array_equal(a.instance, b.instance) and np.array_equal(a.depth, b.depth)
    people = np.isin(a.instance, [h.instance_id for h in composed.record.humans])
    mine = a.instance == composed.record.entity(person).instance_id
    assert mine.sum() > 500  # the person fills a good share of the view
    changed = np.abs(a.rgb.astype(int) - b.rgb.astype(int)).max(axis=-1) > 8
    assert changed[mine].mean() > 0.2
    # Edge pixels outside a mask blend the person in (multisampling: a sliver of a garment may
    # cover a pixel's samples but no pixel centre nearby; seen 1 px out at 1 px of margin): 2 px.
    away = ~binary_dilation(people, iterations=2)
    assert np.array_equal(a.rgb[away], b.rgb[away])


def test_garment_uvs_are_the_same_in_every_pose(composed):
    """A re-posed face and the body at rest carry the composed mesh's UVs, faces and texture."""
    from synth.people import body as bm
    from synth.people.appearance import body_meshes, part_split
    from synth.people.clothing import garment_axis
    from synth.people.face import face_parts

    dressed = _dressed(composed, ["checks"])
    for person, body in sorted(dressed.bodies.items()):
        shown = {p.name: p for p in dressed.geometry[person]}
        talking = face_parts(body, {"jawOpen": 0.6, "mouthClose": 0.0})
        _, rest = body_meshes(bm.forward(body.phenotype).vertices, body.appearance, person)
        for garment in ("top", "bottom"):
            name = f"{person}_{garment}"
            composed_part = shown[name]
            assert composed_part.material.texture.startswith("textures/checks_")
            for other in ({p.name: p for p in talking}[name], {p.name: p for p in rest}[name]):
                assert np.array_equal(other.uvs, composed_part.uvs)
                assert np.array_equal(other.faces, composed_part.faces)
                assert other.material == composed_part.material
            at_rest = {p.name: p for p in rest}[name].vertices
            assert not np.allclose(at_rest, composed_part.vertices, atol=0.05)  # another pose indeed
            # No triangle reaches across the back seam: each spans a small part of one repeat, but
            # at the projection's pole (the crotch: a few triangles about the axis, on the rest mesh).
            corners = at_rest[composed_part.faces]
            radius = np.hypot(*(corners[..., :2] - garment_axis(at_rest)).transpose(2, 0, 1)).min(axis=1)
            u = composed_part.uvs[composed_part.faces, 0]
            span = u.max(axis=1) - u.min(axis=1)
            assert span[radius > 0.03].max() < 0.5
            if garment == "top":  # the axis runs inside the torso: a top has no pole
                assert span.max() < 0.5
            assert len(composed_part.vertices) > len(part_split(body.appearance, garment)[0])  # seam copies
            assert composed_part.material.texture.removeprefix("textures/").removesuffix(".png") in (
                dressed.textures
            )
    assert all(not p.material.texture for p in composed.geometry[person])  # the composed scene as it was


def test_patterns_survive_the_usd_round_trip(composed, tmp_path):
    """Written and read back: each garment's texture, UVs and image; the randomizer on a read-back
    stage (no bodies) keeps UVs it finds and lays out a garment that has none."""
    from synth.generation.generate import stage_textures
    from synth.usd import read_stage, write_stage

    dressed = _dressed(composed, ["solid", "plaid"])
    stage = write_stage(tmp_path, dressed.record, dressed.geometry, dressed.textures)
    _, geometry = read_stage(stage)
    textures = stage_textures(stage, geometry)
    patterned = 0
    for person in dressed.bodies:
        for before, after in zip(dressed.geometry[person], geometry[person], strict=True):
            assert after.material.texture == before.material.texture
            if before.material.texture is None:
                continue
            patterned += 1
            assert np.array_equal(after.uvs, before.uvs.astype(np.float32))
            name = before.material.texture.removeprefix("textures/").removesuffix(".png")
            assert np.array_equal(textures[name], dressed.textures[name])
    assert patterned  # seed 3 draws plaid for some garment
    from synth.home.compose import ComposedScene

    read_back = ComposedScene(dressed.record, geometry, textures)
    again = _dressed(read_back, ["stripes"])
    kept = laid_out = 0
    for person in dressed.bodies:
        for old, new in zip(geometry[person], again.geometry[person], strict=True):
            if old.name.endswith(("_top", "_bottom")):
                assert new.material.texture.startswith("textures/stripes_") and new.uvs is not None
                if old.uvs is not None:
                    assert np.array_equal(new.uvs, old.uvs) and np.array_equal(new.faces, old.faces)
                    kept += 1
                else:  # laid out here, on the mesh as posed: the same surface, the seam's copies added
                    assert len(new.faces) == len(old.faces) and len(new.vertices) >= len(old.vertices)
                    laid_out += 1
    assert kept and laid_out


# --- the sun's shadows --------------------------------------------------------------------------


def _sunlit_frames(composed, **lighting) -> tuple[dict, object, np.ndarray]:
    """Frames of the living room's first window seen from across the room: with the shadowed
    sun, with the same beams but the colour pass's shadows off, with the unshadowed sun, and
    with the shadowed sun where the glass casts a shadow like any other mesh."""
    from dataclasses import replace
    from unittest import mock

    import synth.render.pyrender_scene as pyrender_scene
    from s3dsg.camera import CameraIntrinsics, look_at
    from synth.randomizers.lighting import LightingRandomizer
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.renderer import FrameRenderer

    window = next(o for o in composed.record.openings if o.kind == "window")
    centre, inward = np.asarray(window.center), np.asarray(window.normal)
    pose = look_at(centre + inward * 4.5 + (0, 0, 0.1), centre + inward * 1.5 - (0, 0, 1.2))
    k = CameraIntrinsics(width=160, height=120, fx=100.0, fy=100.0, cx=79.5, cy=59.5)
    lookup = semantic_lookup(id_tables(composed.record)[0])
    # The sun through this window alone: other windows' beams, blocked by walls with shadows
    # on, would darken its patch too.
    one_window = replace(composed, record=composed.record.model_copy(update={"openings": [window]}))
    frames = {}
    for name, shadows in (("on", True), ("flag_off", True), ("unshadowed", False), ("glass_casts", True)):
        randomizer = LightingRandomizer(sun_probability=1.0, sun_shadows=shadows, **lighting)
        lit, _ = randomizer.scene(one_window, np.random.default_rng(0))
        scene_lighting = lit.lighting if name != "flag_off" else replace(lit.lighting, sun_shadows=False)
        passing = frozenset() if name == "glass_casts" else pyrender_scene.LIGHT_PASSING_MATERIALS
        with mock.patch.object(pyrender_scene, "LIGHT_PASSING_MATERIALS", passing):
            renderer = FrameRenderer(
                lit.record, lit.geometry, lit.textures, k, lookup, lit.bodies, scene_lighting
            )
        frames[name] = renderer.render(pose)
        if name == "on":
            beam = lit.lighting.sun[0]
    return frames, (window, beam), pose


@pytest.fixture(scope="module")
def sunlit(composed):
    return _sunlit_frames(composed, sun_elevation_deg=(35.0, 35.0))


def test_sun_shadows_leave_masks_and_depth(sunlit):
    frames, _, _ = sunlit
    on = frames["on"]
    for other in (frames["flag_off"], frames["unshadowed"], frames["glass_casts"]):
        assert np.array_equal(on.instance, other.instance) and np.array_equal(on.semantic, other.semantic)
        assert np.array_equal(on.depth, other.depth)
    assert not np.array_equal(on.rgb, frames["unshadowed"].rgb)


def test_the_sun_shines_through_the_window_and_is_blocked_elsewhere(sunlit, composed):
    """Floor points whose line to the sun passes the window's glass stay sunlit (the pane casts
    no shadow); those behind the wall beside it lose the sun; something in the room (furniture,
    people, the frame) shades part of the window's patch. Shadows only ever take light away."""
    frames, (window, beam), pose = sunlit
    on, off = frames["on"], frames["flag_off"]
    light, light_off, light_glass = (
        np.asarray(f.rgb, dtype=np.int32).sum(-1) for f in (on, off, frames["glass_casts"])
    )
    assert (light <= light_off + 3).all()  # rounding aside, a shadow never adds light
    floor_ids = [o.instance_id for o in composed.record.objects if o.semantic_class == "floor"]
    v, u = np.nonzero(np.isin(on.instance, floor_ids) & (on.depth > 0))
    z = on.depth[v, u].astype(np.float64)
    camera = np.stack([(u - 79.5) / 100.0 * z, (v - 59.5) / 100.0 * z, z], axis=1)
    points = camera @ pose[:3, :3].T + pose[:3, 3]
    # Where each point's line to the light crosses the window's wall plane.
    sun = np.asarray(beam.position)
    centre, inward = np.asarray(window.center), np.asarray(window.normal)
    t = ((centre - points) @ inward) / ((sun - points) @ inward)
    crossing = points + t[:, None] * (sun - points) - centre
    across = np.abs(crossing @ np.cross(inward, (0.0, 0.0, 1.0)))
    up = np.abs(crossing[:, 2])
    through = (across < window.width / 2 - 0.1) & (up < window.height / 2 - 0.1)
    beside = (across > window.width / 2 + 0.15) | (up > window.height / 2 + 0.15)
    to_point = points - sun
    cos_axis = (to_point @ np.asarray(beam.direction)) / np.linalg.norm(to_point, axis=1)
    in_cone = cos_axis > np.cos(np.radians(beam.inner_cone_deg))
    through, beside = through & in_cone, beside & in_cone
    assert through.sum() > 1000 and beside.sum() > 200
    shaded = (light_off - light)[v, u] > 30  # a sum over the three channels
    assert shaded[beside].mean() > 0.95  # the wall beside the window blocks the sun
    # Through the window, the sofa and table in the beam shade part of the patch (0.59 of its
    # pixels here) and the rest is sunlit; with the glass casting a shadow, all would be dark.
    assert 0.2 < shaded[through].mean() < 0.8
    assert ((light_off - light_glass)[v, u] > 30)[through].mean() > 0.95


def test_shadow_maps_drawn_once_give_the_same_frames(composed):
    """The sun's shadow maps are drawn once per scene and reused: a frame is the same bytes
    rendered first, after other frames, and after another scene's render dropped the maps."""
    from s3dsg.camera import CameraIntrinsics, look_at
    from synth.randomizers.lighting import LightingRandomizer
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.renderer import FrameRenderer

    k = CameraIntrinsics(width=96, height=72, fx=60.0, fy=60.0, cx=47.5, cy=35.5)
    lookup = semantic_lookup(id_tables(composed.record)[0])
    lit, _ = LightingRandomizer(sun_probability=1.0).scene(composed, np.random.default_rng(1))
    assert lit.lighting.sun_shadows

    def renderer(lighting):
        return FrameRenderer(lit.record, lit.geometry, lit.textures, k, lookup, lit.bodies, lighting)

    windows = [o for o in composed.record.openings if o.kind == "window"]
    poses = [
        look_at(np.asarray(w.center) + np.asarray(w.normal) * 4.0, np.asarray(w.center) - (0, 0, 1.0))
        for w in windows[:2]
    ]
    sunny = renderer(lit.lighting)
    first = sunny.render(poses[0]).rgb
    sunny.render(poses[1])
    again = sunny.render(poses[0]).rgb
    renderer(None).render(poses[1])  # another scene: pyrender drops the first one's maps
    after_other = sunny.render(poses[0]).rgb
    fresh = renderer(lit.lighting).render(poses[0]).rgb
    assert np.array_equal(first, again) and np.array_equal(first, after_other)
    assert np.array_equal(first, fresh)


def test_beams_left_out_where_they_cannot_reach_change_no_pixel(composed):
    """Each mesh gets only the beams whose cone meets it (they cost a shadow lookup per pixel):
    some are left out, and the frames are the same bytes as with every beam on every mesh."""
    from s3dsg.camera import CameraIntrinsics, look_at
    from synth.randomizers.lighting import LightingRandomizer
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.renderer import FrameRenderer

    k = CameraIntrinsics(width=96, height=72, fx=60.0, fy=60.0, cx=47.5, cy=35.5)
    lit, _ = LightingRandomizer(sun_probability=1.0).scene(composed, np.random.default_rng(1))
    lookup = semantic_lookup(id_tables(composed.record)[0])
    renderer = FrameRenderer(lit.record, lit.geometry, lit.textures, k, lookup, lit.bodies, lit.lighting)
    scene = renderer.scene.scene
    reach, beams = scene.beams_reaching, len(scene._spot_light_nodes)
    assert beams >= 2 and any(len(r) < beams for r in reach.values()) and any(reach.values())
    for window in (o for o in composed.record.openings if o.kind == "window"):
        centre, inward = np.asarray(window.center), np.asarray(window.normal)
        pose = look_at(centre + inward * 4.0, centre - (0, 0, 1.0))
        filtered = renderer.render(pose).rgb
        scene.beams_reaching = {}
        every_beam = renderer.render(pose).rgb
        scene.beams_reaching = reach
        assert np.array_equal(filtered, every_beam), window.id
