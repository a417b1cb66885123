"""Rendering: depth units and pixel convention on a synthetic scene, encoders, ids, speakers' faces."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import trimesh

from s3dsg.camera import CameraIntrinsics, look_at
from s3dsg.geometry import Box3D
from s3dsg.mesh import Material, MeshData
from s3dsg.scene import Room, SceneObject, SceneRecord

EYE_HEIGHT = 1.2


def _box_object(eid: str, instance_id: int, semantic: str, center, size) -> tuple[SceneObject, MeshData]:
    pose = np.eye(4)
    pose[:3, 3] = center
    mesh = trimesh.creation.box(extents=size)
    obj = SceneObject(
        id=eid,
        instance_id=instance_id,
        class_name=semantic,
        semantic_class=semantic,
        box=Box3D(center=tuple(center), extent=tuple(size)),
        asset_id=f"test_{semantic}",
        category="furniture",
        pose=tuple(tuple(float(v) for v in row) for row in pose),
        size=tuple(size),
    )
    return obj, MeshData(eid, mesh.vertices, mesh.faces, Material(name=f"m_{semantic}"))


def box_scene() -> tuple[SceneRecord, dict[str, list[MeshData]]]:
    """A floor (top at z = 0) and a box whose front face is 2 m in front of a camera at the origin
    looking along +Y; the face is 1.012 m square, centred at eye height."""
    floor, floor_mesh = _box_object("floor_0", 1, "floor", (0.0, 5.0, -0.05), (20.0, 20.0, 0.1))
    box, box_mesh = _box_object("box_0", 2, "box", (0.0, 2.5, EYE_HEIGHT), (1.012, 1.0, 1.012))
    record = SceneRecord(
        scene_id="box_test",
        seed=0,
        config={},
        rooms=[
            Room(id="room_0", type="living_room", lower=(-5.0, -1.0), upper=(5.0, 9.0), ceiling_height=2.6)
        ],
        objects=[floor, box],
    )
    return record, {"floor_0": [floor_mesh], "box_0": [box_mesh]}


@pytest.fixture(scope="module")
def box_frame():
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.renderer import FrameRenderer

    record, geometry = box_scene()
    instances, classes = id_tables(record)
    intrinsics = CameraIntrinsics(width=160, height=120, fx=100.0, fy=100.0, cx=80.0, cy=60.0)
    renderer = FrameRenderer(record, geometry, {}, intrinsics, semantic_lookup(instances))
    images = renderer.render(look_at((0, 0, EYE_HEIGHT), (0, 1, EYE_HEIGHT)))
    return images, intrinsics, classes


def test_depth_is_metres_along_the_optical_axis(box_frame):
    images, _, _ = box_frame
    assert images.depth.dtype == np.float32
    assert images.depth[60, 80] == pytest.approx(2.0, abs=1e-4)
    # the whole front face reads 2 m: depth is z, not the ray length
    face = images.instance == 2
    assert np.abs(images.depth[face] - 2.0).max() < 1e-3


def test_pixel_centres_follow_opencv(box_frame):
    """Pixel (u, v) sees the ray through u = fx x / z + cx: the face's edges at u = 80 -+ 25.3
    cover columns 55..105, and the floor's depth in row v is h fy / (v - cy)."""
    images, intrinsics, _ = box_frame
    columns = np.flatnonzero((images.instance == 2).any(axis=0))
    assert (columns.min(), columns.max()) == (55, 105)
    rows = np.flatnonzero((images.instance == 2).any(axis=1))
    assert (rows.min(), rows.max()) == (35, 85)  # v = 60 -+ 25.3
    v = np.arange(90, 120)
    expected = EYE_HEIGHT * intrinsics.fy / (v - intrinsics.cy)
    np.testing.assert_allclose(images.depth[v, 10], expected, rtol=2e-4)


def test_masks_and_semantic_classes(box_frame):
    images, _, classes = box_frame
    assert [c.name for c in classes.classes] == ["none", "box", "floor"]
    assert set(np.unique(images.instance)) == {0, 1, 2}
    box = classes.classes[1].index
    assert (images.semantic[images.instance == 2] == box).all()
    assert (images.semantic[images.instance == 0] == 0).all()
    assert (images.depth[images.instance == 0] == 0).all() and (images.depth[images.instance > 0] > 0).all()
    assert images.rgb.dtype == np.uint8 and images.rgb[60, 80].max() > 30  # lit


def test_encoders_round_trip(tmp_path, box_frame):
    from s3dsg.codecs import (
        depth_to_mm,
        encode_exr,
        encode_jpeg,
        encode_png,
        read_depth,
        read_png16,
        read_rgb,
    )

    images, _, _ = box_frame
    (tmp_path / "d.exr").write_bytes(encode_exr({"Z": images.depth}))
    (tmp_path / "d.png").write_bytes(encode_png(depth_to_mm(images.depth)))
    (tmp_path / "i.png").write_bytes(encode_png(images.instance))
    (tmp_path / "c.jpg").write_bytes(encode_jpeg(images.rgb))
    depth = read_depth(tmp_path / "d.exr")
    np.testing.assert_array_equal(depth, images.depth)
    mm = read_png16(tmp_path / "d.png")
    assert mm[60, 80] == 2000
    assert np.abs(mm.astype(float) - depth * 1000.0).max() <= 0.5
    np.testing.assert_array_equal(read_png16(tmp_path / "i.png"), images.instance)
    assert np.abs(read_rgb(tmp_path / "c.jpg").astype(int) - images.rgb).mean() < 3
    assert encode_exr({"Z": images.depth}) == encode_exr({"Z": images.depth.copy()})


def test_depth_mm_clips_far_and_keeps_no_surface():
    from s3dsg.codecs import depth_to_mm

    mm = depth_to_mm(np.array([[0.0, 1.2344, 65.535, 70.0]], np.float32))
    assert mm.dtype == np.uint16
    assert mm.tolist() == [[0, 1234, 65535, 0]]


def test_instance_colours_round_trip():
    from synth.render.pyrender_scene import decode_instance, instance_color

    ids = np.array([1, 255, 256, 4097, 65535])
    rgb = np.array([instance_color(int(i)) for i in ids], np.uint8).reshape(1, -1, 3)
    np.testing.assert_array_equal(decode_instance(rgb)[0], ids)


# --- speakers' faces -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def talking_scene():
    from synth.config import SynthConfig, load_config
    from synth.home.compose import compose

    # the scene asks for a conversation by name, so scenario drawing elsewhere cannot take it away
    data = load_config("tiny").model_dump()
    data["people"]["required_scenarios"] = ["conversation"]
    composed = compose(SynthConfig.model_validate(data), 3)
    speakers = [h for h in composed.record.humans if h.speaking]
    assert speakers, "the scene has a conversation"
    return composed


def _face_camera(person) -> np.ndarray:
    """Half a metre in front of the face, looking at it."""
    head = np.asarray(person.track[0].head_position)
    gaze = np.asarray(person.track[0].gaze_direction)
    return look_at(head + 0.5 * gaze, head)


def test_speaker_face_moves_and_listener_stays(talking_scene):
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.renderer import FrameRenderer

    record = talking_scene.record
    instances, _ = id_tables(record)
    intrinsics = CameraIntrinsics.from_fov(160, 120, 60.0)
    renderer = FrameRenderer(
        record,
        talking_scene.geometry,
        talking_scene.textures,
        intrinsics,
        semantic_lookup(instances),
        talking_scene.bodies,
    )
    speaker = next(h for h in record.humans if h.speaking)
    listener = next(h for h in record.humans if not h.speaking)
    assert list(renderer.speakers) == [speaker.id]
    jaw = [f.facial_actions.get("jawOpen", 0.0) for f in speaker.track]
    closed, opened = int(np.argmin(jaw)), int(np.argmax(jaw))
    assert jaw[opened] - jaw[closed] > 0.2

    renderer.set_frame(closed)
    before = [p.vertices.copy() for p in renderer.scene.parts[speaker.id]]
    still = [p.vertices.copy() for p in renderer.scene.parts[listener.id]]
    renderer.set_frame(opened)
    after = renderer.scene.parts[speaker.id]
    assert any(not np.array_equal(a, b.vertices) for a, b in zip(before, after, strict=True))
    assert all(
        np.array_equal(a, b.vertices) for a, b in zip(still, renderer.scene.parts[listener.id], strict=True)
    )

    def face_view(person, frame: int) -> tuple[np.ndarray, np.ndarray]:
        images = renderer.render_frame(frame, _face_camera(person))
        mask = images.instance == person.instance_id
        assert mask.sum() > 500, "the face fills the view"
        return images.rgb, mask

    rgb_a, mask_a = face_view(speaker, closed)
    nodes = list(renderer.scene.nodes[speaker.id])
    rgb_b, mask_b = face_view(speaker, opened)
    assert renderer.scene.nodes[speaker.id] == nodes  # once uploaded, vertex buffers are rewritten in place
    assert ((rgb_a != rgb_b).any(axis=2) & (mask_a | mask_b)).sum() > 20
    (rgb_a, mask_a), (rgb_b, mask_b) = face_view(listener, closed), face_view(listener, opened)
    np.testing.assert_array_equal(mask_a, mask_b)
    np.testing.assert_array_equal(rgb_a[mask_a], rgb_b[mask_b])
    # frames render the same whatever was rendered before
    first = renderer.render_frame(closed, _face_camera(speaker)).rgb
    renderer.render_frame(opened, _face_camera(speaker))
    np.testing.assert_array_equal(renderer.render_frame(closed, _face_camera(speaker)).rgb, first)


def test_importing_the_package_loads_no_renderer():
    import subprocess
    import sys

    code = (
        "import sys, synth.render, synth.generation.generate, synth.generation.contact_sheet; "
        "print(sorted(m for m in ('pyrender', 'cv2', 'OpenEXR', 'OpenGL') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_frustum_test_is_conservative():
    from synth.render.renderer import box_may_be_visible

    k = CameraIntrinsics(width=160, height=120, fx=100.0, fy=100.0, cx=80.0, cy=60.0)
    camera = look_at((0, 0, EYE_HEIGHT), (0, 1, EYE_HEIGHT))  # looking along +Y

    def box(center, half=0.2) -> np.ndarray:
        offsets = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
        return np.asarray(center, float) + offsets

    assert box_may_be_visible(box((0, 3, EYE_HEIGHT)), camera, k)
    assert not box_may_be_visible(box((0, -3, EYE_HEIGHT)), camera, k)  # behind
    assert not box_may_be_visible(box((-5, 3, EYE_HEIGHT)), camera, k)  # far to the left
    assert not box_may_be_visible(box((0, 3, EYE_HEIGHT + 4)), camera, k)  # above the view
    # a box whose corner just reaches into the image counts as visible (u = 80 - 100 * 2.3 / 3 ~ 3)
    assert box_may_be_visible(box((-2.5, 3, EYE_HEIGHT)), camera, k)


def test_idle_faces_move_less_than_speakers_in_the_image(talking_scene):
    """With `faces.idle`, a listener's lower face changes between frames, less than a speaker's."""
    from synth.config import FacesConfig
    from synth.people.face import timed_faces
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.renderer import FrameRenderer

    n = len(talking_scene.record.humans[0].track)
    record = timed_faces(talking_scene.record, [0.8 * i for i in range(n)], FacesConfig(), seed=2)
    instances, _ = id_tables(record)
    renderer = FrameRenderer(
        record,
        talking_scene.geometry,
        talking_scene.textures,
        CameraIntrinsics.from_fov(160, 120, 60.0),
        semantic_lookup(instances),
        talking_scene.bodies,
    )
    assert set(renderer.speakers) == {h.id for h in record.humans}  # every face moves now

    def lower_face_motion(person) -> float:
        """Mean |grey change| between consecutive frames around the mouth: the camera looks at
        the eyes from 0.5 m, so the mouth is some 7 cm (about 20 px) below the image centre."""
        camera, views = _face_camera(person), []
        for frame in range(min(n, 12)):
            images = renderer.render_frame(frame, camera)
            views.append((images.rgb.astype(float).mean(axis=2), images.instance == person.instance_id))
        band = np.zeros((120, 160), dtype=bool)
        band[68:92, 60:100] = True
        pairs = itertools.pairwise(views)
        return float(np.mean([np.abs(b - a)[band & ma & mb].mean() for (a, ma), (b, mb) in pairs]))

    speaker = next(h for h in record.humans if h.speaking)
    listener = next(h for h in record.humans if not h.speaking)
    talk, quiet = lower_face_motion(speaker), lower_face_motion(listener)
    assert 0.0 < quiet < 0.5 * talk, (quiet, talk)
