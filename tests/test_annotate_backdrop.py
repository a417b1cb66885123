"""The annotator's TSDF backdrop (`serve --backdrop tsdf`): a mesh integrated from a capture's RGB-D
that lies on the scene, faces the cameras, has the same bytes from the same frames, is cached,
and is what the app sends; bad options are one line, exit 2."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from capture_fixture import Fixture, surface_distance, write_scannet
from dataset_fixture import BOXES, make_dataset
from serve_fixture import free_port
from viser_probe import BackgroundLoop, ProbeClient

import annotate.reconstruction as reconstruction
from annotate.annotation_scene import load_scene
from annotate.reconstruction import TsdfOptions, fuse_frames, integrate_tsdf, mesh_key, tsdf_mesh
from s3dsg.camera import Trajectory
from s3dsg.cli import run
from s3dsg.dataset import TRAJECTORY, frame_path
from s3dsg.errors import InputError
from s3dsg.io import read_model
from s3dsg.ply import decode_mesh_ply, encode_mesh_ply

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Fixture:
    return Fixture(make_dataset(tmp_path_factory.mktemp("backdrop_scene"), frames=6, width=160, height=120))


@pytest.fixture(scope="module")
def capture(scene, tmp_path_factory) -> Path:
    """The fixture room as a ScanNet capture (depth noise, 2% lost pixels) in the scene's own
    world, imported: a folder with frames and poses and no ground truth."""
    from pipeline.inputs.captures.cli import data

    where = tmp_path_factory.mktemp("backdrop_capture")
    write_scannet(scene, where / "sn", np.random.default_rng(0), source=np.eye(4))
    args = ["import", "scannet", str(where / "sn"), "--out", str(where / "capture")]
    data.main(args, standalone_mode=False)
    return where / "capture"


def trajectory(root: Path) -> Trajectory:
    return read_model(root / TRAJECTORY, Trajectory)


def face_normals(mesh) -> np.ndarray:
    a, b, c = (mesh.vertices[mesh.triangles[:, i]].astype(np.float64) for i in range(3))
    n = np.cross(b - a, c - a)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def test_the_tsdf_mesh_of_a_capture_lies_on_the_scene(scene, capture) -> None:
    mesh = integrate_tsdf(capture, trajectory(capture))
    assert len(mesh.triangles) > 5000 and mesh.vertices.dtype == np.float32
    # on the surfaces the ground-truth cloud samples (the fixture's cloud is a 10 cm grid, too
    # sparse for a nearest-point distance; measured 99.6%)
    assert (surface_distance(mesh.vertices) < 0.03).mean() >= 0.90
    # and it covers what the cameras saw: the fused cloud of the same frames lies near the mesh
    from scipy.spatial import cKDTree

    points, _ = fuse_frames(capture, trajectory(capture))
    near, _ = cKDTree(mesh.vertices).query(points)
    assert (near < 0.03).mean() >= 0.90
    # vertex colours are the surfaces' colours: the floor's vertices have the floor's colour
    floor = next(b for b in BOXES if b.entity_id == "floor_1")
    on_floor = (np.abs(mesh.vertices[:, 2]) < 0.01) & (mesh.vertices[:, 1] < 2.5)
    assert on_floor.sum() > 100
    assert np.abs(np.median(mesh.colours[on_floor], axis=0) - floor.color).max() < 25
    # triangles are wound to face the side the cameras saw (glTF then culls the floor's
    # underside, the ceiling seen from above and the walls' outsides); the depth noise tilts them
    normals = face_normals(mesh)
    flat = np.all(np.abs(mesh.vertices[mesh.triangles][:, :, 2]) < 0.01, axis=1)
    assert flat.sum() > 100 and (normals[flat, 2] > 0.5).mean() > 0.95
    on_wall = np.all(mesh.vertices[mesh.triangles][:, :, 1] > 3.99, axis=1)  # the y = 4 wall
    assert on_wall.sum() > 100 and (normals[on_wall, 1] < -0.5).mean() > 0.95


def test_the_same_frames_give_the_same_bytes(capture, tmp_path) -> None:
    """Twice in this process, and once more in a single-threaded process (open3d's own output
    order differs between runs; the canonical order does not)."""
    first = integrate_tsdf(capture, trajectory(capture)).ply_bytes()
    assert integrate_tsdf(capture, trajectory(capture)).ply_bytes() == first
    code = (
        "import sys; from pathlib import Path; from annotate.reconstruction import integrate_tsdf; "
        "from s3dsg.camera import Trajectory; from s3dsg.io import read_model; root = Path(sys.argv[1]); "
        "t = read_model(root / 'camera/trajectory.json', Trajectory); "
        "Path(sys.argv[2]).write_bytes(integrate_tsdf(root, t).ply_bytes())"
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    out = tmp_path / "single.ply"
    subprocess.run([sys.executable, "-c", code, str(capture), str(out)], env=env, check=True, timeout=300)
    assert out.read_bytes() == first
    other = integrate_tsdf(capture, trajectory(capture), TsdfOptions(voxel=0.05)).ply_bytes()
    assert other != first


def test_the_mesh_is_cached_and_a_restart_reads_it(capture, tmp_path, monkeypatch) -> None:
    import trimesh

    cache, said = tmp_path / "cache", []
    mesh = tsdf_mesh(capture, trajectory(capture), cache_dir=cache, log=said.append)
    (file,) = cache.glob("*.ply")
    assert len(said) == 1 and "from 6 frames" in said[0] and str(file) in said[0]
    assert not list(cache.glob(".*"))  # no temporary file left beside it
    read = trimesh.load(file, process=False)  # a standard PLY: another reader agrees
    assert len(read.vertices) == len(mesh.vertices) and len(read.faces) == len(mesh.triangles)
    assert np.array_equal(np.asarray(read.faces), mesh.triangles)

    def no_integration(*args, **kwargs):
        raise AssertionError("integrated again")

    monkeypatch.setattr(reconstruction, "integrate_tsdf", no_integration)
    again = tsdf_mesh(capture, trajectory(capture), cache_dir=cache, log=said.append)
    assert len(said) == 1 and again.ply_bytes() == mesh.ply_bytes()
    monkeypatch.undo()
    # a damaged cache file is integrated again and replaced
    file.write_bytes(file.read_bytes()[:-7])
    assert tsdf_mesh(capture, trajectory(capture), cache_dir=cache).ply_bytes() == mesh.ply_bytes()
    assert decode_mesh_ply(file.read_bytes())[0].shape == mesh.vertices.shape
    # the key follows the frames' bytes and the options
    changed = tmp_path / "changed"
    shutil.copytree(capture, changed)
    rgb = frame_path(changed, "rgb", 3)
    rgb.write_bytes(rgb.read_bytes() + b"\0")
    key = mesh_key(capture, trajectory(capture), TsdfOptions())
    assert mesh_key(changed, trajectory(changed), TsdfOptions()) != key
    assert mesh_key(capture, trajectory(capture), TsdfOptions(stride=2)) != key


def test_the_mesh_ply_codec_round_trips_and_refuses_other_files() -> None:
    rng = np.random.default_rng(3)
    v, c = rng.random((5, 3)).astype(np.float32), rng.integers(0, 256, (5, 3), dtype=np.uint8)
    f = np.array([[0, 1, 2], [2, 3, 4]], np.int32)
    data = encode_mesh_ply(v, c, f, comment="a test")
    back = decode_mesh_ply(data)
    assert all(np.array_equal(a, b) for a, b in zip(back, (v, c, f), strict=True))
    with pytest.raises(ValueError, match="body"):
        decode_mesh_ply(data[:-1])
    with pytest.raises(ValueError, match="triangles"):
        decode_mesh_ply(encode_mesh_ply(v, c, np.array([[0, 1, 5]])))
    with pytest.raises(ValueError):
        decode_mesh_ply(b"ply\nformat ascii 1.0\nend_header\n")


def test_the_app_serves_the_mesh_in_place_of_the_points(scene, tmp_path) -> None:
    """`tsdf` on a generated dataset (it has a ground-truth cloud too): the page gets the mesh as
    a GLB with the mesh's vertices and colours, and no point cloud."""
    import trimesh

    from annotate.app import serve_annotator
    from annotate.db.store import LabelStore

    annotated = load_scene(scene.root, backdrop="tsdf", cache_dir=tmp_path / "cache")
    assert annotated.mesh is not None and annotated.points is None
    store = LabelStore(tmp_path / "labels.sqlite")
    store.add_annotators(["alice"])
    server = serve_annotator(annotated, store, port=free_port(), block=False)
    loop, client, seen = BackgroundLoop(), ProbeClient(server.url), {}
    client.watch(lambda m: seen.setdefault(m.get("name"), m))
    try:
        loop.run(client.connect())
        loop.run(client.wait_for(lambda: "/backdrop" in seen and "/entities/sofa_1/box" in seen, 30))
        assert seen["/backdrop"]["type"] == "GlbMessage" and "/cloud" not in seen
        glb = trimesh.load(io.BytesIO(seen["/backdrop"]["props"]["glb_data"]), file_type="glb", force="mesh",
                           process=False)  # fmt: skip
        assert np.allclose(glb.vertices, annotated.mesh.vertices)
        assert np.array_equal(glb.faces, annotated.mesh.triangles)
        assert np.array_equal(np.asarray(glb.visual.vertex_colors)[:, :3], annotated.mesh.colours)
    finally:
        loop.run(client.close())
        loop.stop()
        server.stop()
    # auto keeps the ground-truth cloud where there is one
    default = load_scene(scene.root, cache_dir=tmp_path / "cache")
    assert default.mesh is None and default.points is not None


def test_tsdf_without_a_camera_path_says_so(scene, tmp_path) -> None:
    bare = tmp_path / "bare"
    shutil.copytree(scene.root, bare)
    (bare / TRAJECTORY).unlink()
    with pytest.raises(InputError, match=r"no camera/trajectory\.json to integrate"):
        load_scene(bare, backdrop="tsdf")
    assert load_scene(bare).mesh is None  # auto: no frames to integrate, no backdrop, as before


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--backdrop", "mesh"], "'mesh' is not one of"),
        (["--tsdf-voxel", "0"], "--tsdf-voxel"),
        (["--tsdf-voxel", "abc"], "--tsdf-voxel"),
        (["--tsdf-voxel", "0.5"], "--tsdf-voxel"),
        (["--tsdf-stride", "0"], "--tsdf-stride"),
        (["--backdrop", "cloud", "--tsdf-voxel", "0.05"], "TSDF options (--tsdf-voxel, --tsdf-stride) were"),
        (["--tsdf-stride", "2"], "the backdrop is the ground-truth cloud"),  # auto on a generated dataset
        (["--backdrop", "tsdf", "--backdrop-cache", "FILE/sub"], "cannot make the backdrop cache"),
    ],
)
def test_bad_backdrop_options_are_one_line(flags, named, scene, tmp_path, capsys) -> None:
    db = tmp_path / "labels.db"
    assert run(["annotate", "add-annotators", "--db", str(db), "alice"]) == 0
    (tmp_path / "FILE").write_text("not a folder")
    flags = [f.replace("FILE", str(tmp_path / "FILE")) for f in flags]
    capsys.readouterr()
    code = run(["annotate", "serve", str(scene.root), "--db", str(db), "--port", str(free_port()), *flags])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and named in err, err


def test_the_default_cache_is_under_the_user_cache_folder(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert reconstruction.default_cache_dir() == tmp_path / "s3dsg" / "backdrops"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert reconstruction.default_cache_dir() == tmp_path / "home" / ".cache" / "s3dsg" / "backdrops"
