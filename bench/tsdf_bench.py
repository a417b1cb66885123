"""The annotator's TSDF backdrop (`annotate serve --backdrop tsdf`): integration time, mesh size,
what the page is sent, the cached restart, and how close the mesh lies to a ground-truth cloud.

Run:
  .venv/bin/python bench/tsdf_bench.py DATASET [--voxel 0.03] [--stride 1] [--work DIR]

DATASET is any folder with `camera/trajectory.json` and RGB-D frames (a capture, or a generated
dataset, which it only reads); without DATASET the test fixture's room (6 frames, 160x120, as a
ScanNet capture with depth noise) is written under --work and measured. The cache goes under
--work (a temporary folder by default), never into DATASET.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from annotate.reconstruction import TsdfOptions, integrate_tsdf, mesh_key, tsdf_mesh  # noqa: E402
from s3dsg.camera import Trajectory  # noqa: E402
from s3dsg.dataset import SCENE_CLOUD, TRAJECTORY  # noqa: E402
from s3dsg.io import read_model  # noqa: E402


def fixture_capture(work: Path) -> Path:
    from capture_fixture import Fixture, write_scannet
    from dataset_fixture import make_dataset

    from pipeline.inputs.captures.cli import data

    scene = Fixture(make_dataset(work / "scene", frames=6, width=160, height=120))
    write_scannet(scene, work / "sn", np.random.default_rng(0), source=np.eye(4))
    data.main(["import", "scannet", str(work / "sn"), "--out", str(work / "capture")], standalone_mode=False)
    return work / "capture"


def glb_bytes(mesh) -> int:
    import trimesh

    tm = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.triangles, vertex_colors=mesh.colours,
                         process=False)  # fmt: skip
    return len(tm.export(file_type="glb"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", nargs="?", type=Path)
    parser.add_argument("--voxel", type=float, default=0.03)
    parser.add_argument("--stride", type=int, default=1)
    parser.add_argument("--work", type=Path)
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="tsdf_bench_"))
    root = args.dataset or fixture_capture(work)
    trajectory = read_model(root / TRAJECTORY, Trajectory)
    options = TsdfOptions(voxel=args.voxel, stride=args.stride)
    k = trajectory.intrinsics

    t0 = time.perf_counter()
    import open3d  # noqa: F401 - timed apart: a one-off cost of the first integration in a process

    import_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    mesh = integrate_tsdf(root, trajectory, options)
    integrate_s = time.perf_counter() - t0
    cache = work / "cache"
    tsdf_mesh(root, trajectory, options, cache)  # first start: integrates again and writes the cache
    t0 = time.perf_counter()
    mesh_key(root, trajectory, options)
    key_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    cached = tsdf_mesh(root, trajectory, options, cache)  # a restart: hash the frames, read the PLY
    restart_s = time.perf_counter() - t0
    assert cached.ply_bytes() == mesh.ply_bytes()
    report = {
        "dataset": str(root),
        "frames": len(trajectory.poses[:: options.stride]),
        "size": f"{k.width}x{k.height}",
        "voxel_m": options.voxel,
        "open3d_import_s": round(import_s, 2),
        "integrate_s": round(integrate_s, 2),
        "per_frame_ms": round(1000 * integrate_s / max(1, len(trajectory.poses[:: options.stride])), 1),
        "restart_s": round(restart_s, 2),
        "key_s": round(key_s, 2),
        "vertices": len(mesh.vertices),
        "triangles": len(mesh.triangles),
        "ply_bytes": len(mesh.ply_bytes()),
        "glb_bytes": glb_bytes(mesh),
        "machine": f"{platform.machine()}, {__import__('os').cpu_count()} CPUs",
    }
    if (root / SCENE_CLOUD).is_file():
        from scipy.spatial import cKDTree

        from s3dsg.ply import read_ply

        cloud = read_ply(root / SCENE_CLOUD)
        tree = cKDTree(np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1))
        distance, _ = tree.query(mesh.vertices)
        report["within_3cm_of_gt_cloud"] = round(float((distance < 0.03).mean()), 4)
        report["median_to_gt_cloud_m"] = round(float(np.median(distance)), 4)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
