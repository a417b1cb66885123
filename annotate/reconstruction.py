"""Backdrops for scenes without a ground-truth cloud (an imported capture), from their RGB-D frames.

Two kinds (`serve --backdrop`):

- `fuse_frames`: every frame back-projected with its pose and fused on a voxel grid (one
  coloured point per occupied voxel, the mean of its points). Plain numpy over the core's codecs.
- `tsdf_mesh`: every (strided) frame integrated into a TSDF volume (open3d's `VoxelBlockGrid` on
  the CPU) and a triangle mesh with vertex colours extracted by marching cubes. open3d's legacy
  `ScalableTSDFVolume` integrates nothing in the installed open3d 0.20 (an empty mesh even for a
  flat wall one metre away), so the tensor API it was replaced by is used.

The same frames give the same bytes: open3d allocates blocks from a parallel hash map, so the raw
mesh's vertex and triangle order differs from run to run (and with the thread count), while the
vertices, colours and triangles themselves do not; `canonical_mesh` sorts them into one order. A
mesh is cached as a PLY named by a hash of everything it depends on, so a restart reads it back.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from s3dsg.camera import CameraIntrinsics, Trajectory
from s3dsg.dataset import frame_path
from s3dsg.errors import InputError

VOXEL = 0.03  # m
PIXELS_PER_FRAME = 20000  # a regular pixel grid this dense per frame
MESH_FORMAT = "tsdf-mesh-1"  # part of the cache key: bump when the mesh's recipe changes
BLOCK_RESOLUTION = 8  # voxels per block edge (open3d's hash-map unit)
INITIAL_BLOCKS = 10_000  # the block hash map grows past this on its own


def _depth(root: Path, frame: int) -> np.ndarray:
    from s3dsg.codecs import read_depth, read_png16

    exr, png = frame_path(root, "depth", frame), frame_path(root, "depth_mm", frame)
    try:
        if exr.is_file():
            return np.asarray(read_depth(exr), np.float32)
        return read_png16(png).astype(np.float32) / 1000.0
    except ValueError as exc:
        raise InputError(f"{root}: frame {frame}: unreadable depth ({exc})") from None


def _rgb(root: Path, frame: int) -> np.ndarray:
    from s3dsg.codecs import read_rgb

    try:
        return read_rgb(frame_path(root, "rgb", frame))
    except ValueError as exc:
        raise InputError(f"{root}: frame {frame}: unreadable colour ({exc})") from None


def fuse_frames(
    root: str | Path, trajectory: Trajectory, intrinsics: CameraIntrinsics | None = None,
    voxel: float = VOXEL, max_depth: float = 6.0,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(N, 3) float32 world points and (N, 3) uint8 colours fused from all frames."""
    root = Path(root)
    k = intrinsics or trajectory.intrinsics
    step = max(1, int(np.sqrt(k.width * k.height / PIXELS_PER_FRAME)))
    v, u = np.mgrid[0 : k.height : step, 0 : k.width : step]
    sums: dict[str, list[np.ndarray]] = {"key": [], "xyz": [], "rgb": []}
    poses = trajectory.matrices("opencv")
    for pose, entry in zip(poses, trajectory.poses, strict=True):
        depth = _depth(root, entry.frame)[v, u].astype(np.float64)
        rgb = _rgb(root, entry.frame)[v, u]
        ok = (depth > 0) & (depth < max_depth)
        z = depth[ok]
        cam = np.stack([(u[ok] - k.cx) * z / k.fx, (v[ok] - k.cy) * z / k.fy, z], axis=1)
        sums["xyz"].append(cam @ pose[:3, :3].T + pose[:3, 3])
        sums["rgb"].append(rgb[ok].astype(np.float64))
    if not sums["xyz"]:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8)
    xyz, rgb = np.concatenate(sums["xyz"]), np.concatenate(sums["rgb"])
    cells = np.floor(xyz / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    key = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    n = len(counts)

    def mean(values: np.ndarray) -> np.ndarray:
        return (
            np.stack([np.bincount(inverse, values[:, i], minlength=n) for i in range(3)], 1) / counts[:, None]
        )

    return mean(xyz).astype(np.float32), np.clip(np.rint(mean(rgb)), 0, 255).astype(np.uint8)


# -- the TSDF mesh --------------------------------------------------------------------------


class TsdfOptions(BaseModel):
    """How a TSDF backdrop is integrated (every field is part of its cache key)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    voxel: float = Field(default=VOXEL, ge=0.01, le=0.2, description="voxel edge (m)")
    truncation_voxels: float = Field(
        default=4.0, ge=1.0, le=16.0, description="the signed distance's truncation, in voxels"
    )
    stride: int = Field(default=1, ge=1, description="integrate every stride-th frame")
    max_depth: float = Field(default=6.0, gt=0, description="depth beyond this (m) is left out")
    min_weight: float = Field(
        default=3.0, ge=0, description="surfaces seen by fewer frames than this are not meshed"
    )


@dataclass(frozen=True)
class BackdropMesh:
    """A triangle mesh in the world frame: (V, 3) float32 vertices, (V, 3) uint8 colours, (F, 3)
    int32 triangles wound counter-clockwise seen from the side the cameras saw."""

    vertices: np.ndarray
    colours: np.ndarray
    triangles: np.ndarray

    def ply_bytes(self, comment: str | None = None) -> bytes:
        from s3dsg.ply import encode_mesh_ply

        return encode_mesh_ply(self.vertices, self.colours, self.triangles, comment)


def canonical_mesh(vertices: np.ndarray, colours: np.ndarray, triangles: np.ndarray) -> BackdropMesh:
    """The mesh with its vertices sorted by position and its triangles by their (rotated) indices.

    Marching cubes puts at most one vertex on a voxel edge, so positions are unique and the sort
    is a total order; rotating each triangle to start at its smallest index keeps its winding."""
    vertices = np.asarray(vertices, np.float32).reshape(-1, 3)
    order = np.lexsort((vertices[:, 2], vertices[:, 1], vertices[:, 0]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    tri = rank[np.asarray(triangles, np.int64).reshape(-1, 3)]
    start = np.argmin(tri, axis=1)
    tri = np.take_along_axis(tri, (np.arange(3)[None, :] + start[:, None]) % 3, axis=1)
    tri = tri[np.lexsort((tri[:, 2], tri[:, 1], tri[:, 0]))]
    return BackdropMesh(
        np.ascontiguousarray(vertices[order]),
        np.ascontiguousarray(np.asarray(colours, np.uint8).reshape(-1, 3)[order]),
        np.ascontiguousarray(tri.astype(np.int32)),
    )


def _depth_file(root: Path, frame: int) -> Path:
    exr = frame_path(root, "depth", frame)
    return exr if exr.is_file() else frame_path(root, "depth_mm", frame)


def _frames(trajectory: Trajectory, stride: int) -> list[tuple[int, np.ndarray]]:
    poses = trajectory.matrices("opencv")
    return [(e.frame, pose) for e, pose in zip(trajectory.poses, poses, strict=True)][::stride]


def mesh_key(root: str | Path, trajectory: Trajectory, options: TsdfOptions) -> str:
    """A hash of everything the mesh depends on: the recipe, open3d's version, the options, the
    camera, the poses and the bytes of every colour and depth file integrated."""
    import open3d

    root = Path(root)
    h = hashlib.sha256()
    h.update(f"{MESH_FORMAT} open3d {open3d.__version__}\n{options.model_dump_json()}\n".encode())
    h.update(trajectory.intrinsics.model_dump_json().encode())
    for frame, pose in _frames(trajectory, options.stride):
        h.update(f"\nframe {frame}\n".encode() + np.ascontiguousarray(pose, "<f8").tobytes())
        for path in (frame_path(root, "rgb", frame), _depth_file(root, frame)):
            try:
                h.update(path.name.encode() + path.read_bytes())
            except OSError as exc:
                raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return h.hexdigest()


def integrate_tsdf(
    root: str | Path, trajectory: Trajectory, options: TsdfOptions | None = None
) -> BackdropMesh:
    """The TSDF mesh of the frames (canonical order; see the module's note on determinism)."""
    import open3d as o3d
    import open3d.core as o3c

    root, options = Path(root), options or TsdfOptions()
    k = trajectory.intrinsics
    cpu = o3c.Device("CPU:0")
    grid = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"), attr_dtypes=(o3c.float32, o3c.float32, o3c.float32),
        attr_channels=((1), (1), (3)), voxel_size=options.voxel, block_resolution=BLOCK_RESOLUTION,
        block_count=INITIAL_BLOCKS, device=cpu,
    )  # fmt: skip
    intrinsic = o3c.Tensor(np.array([[k.fx, 0, k.cx], [0, k.fy, k.cy], [0, 0, 1]]), o3c.float64)
    trunc = options.truncation_voxels
    for frame, pose in _frames(trajectory, options.stride):
        depth, rgb = _depth(root, frame), _rgb(root, frame)
        if depth.shape != (k.height, k.width) or rgb.shape[:2] != depth.shape:
            raise InputError(
                f"{root}: frame {frame}: depth {depth.shape[1]}x{depth.shape[0]} and colour "
                f"{rgb.shape[1]}x{rgb.shape[0]} must both be the camera's {k.width}x{k.height}"
            )
        depth = np.where(np.isfinite(depth), depth, 0).astype(np.float32)
        d = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(depth)))
        # float colour pairs with float depth (open3d takes (float, float) or (uint16, uint8))
        c = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(rgb, np.float32) / 255.0))
        # our poses are camera-to-world in OpenCV axes; open3d wants world-to-camera
        extrinsic = o3c.Tensor(np.linalg.inv(pose), o3c.float64)
        if not (depth > 0).any():
            continue  # nothing seen: open3d refuses a frame that touches no block
        blocks = grid.compute_unique_block_coordinates(d, intrinsic, extrinsic, 1.0, options.max_depth, trunc)
        grid.integrate(blocks, d, c, intrinsic, extrinsic, 1.0, options.max_depth, trunc)
    if grid.hashmap().size() == 0:
        return canonical_mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    mesh = grid.extract_triangle_mesh(weight_threshold=options.min_weight)
    if mesh.vertex.positions.shape[0] == 0:
        return canonical_mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    colours = np.clip(np.rint(mesh.vertex.colors.numpy() * 255.0), 0, 255)
    return canonical_mesh(mesh.vertex.positions.numpy(), colours, mesh.triangle.indices.numpy())


def default_cache_dir() -> Path:
    """Where `serve` keeps TSDF meshes: $XDG_CACHE_HOME/s3dsg/backdrops (~/.cache/... by default)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "s3dsg" / "backdrops"


def tsdf_mesh(
    root: str | Path, trajectory: Trajectory, options: TsdfOptions | None = None,
    cache_dir: str | Path | None = None, log: Callable[[str], None] | None = None,
) -> BackdropMesh:  # fmt: skip
    """`integrate_tsdf`, read from `cache_dir` when it already holds this mesh, else written there
    (atomically) once integrated; no cache_dir: always integrated. `log` hears of an integration."""
    from s3dsg.io import atomic_write_bytes
    from s3dsg.ply import decode_mesh_ply

    options = options or TsdfOptions()
    frames = len(_frames(trajectory, options.stride))
    if cache_dir is None:
        if log:
            log(f"integrating a TSDF backdrop from {frames} frames")
        return integrate_tsdf(root, trajectory, options)
    key = mesh_key(root, trajectory, options)
    path = Path(cache_dir) / f"{key[:32]}.ply"
    try:  # before integrating, so an unusable cache folder costs no integration
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{cache_dir}: cannot make the backdrop cache ({exc.strerror or exc})") from None
    if path.is_file():
        try:
            return BackdropMesh(*decode_mesh_ply(path.read_bytes()))
        except (OSError, ValueError):
            pass  # not a mesh we wrote (a damaged cache): integrate again and replace it
    if log:
        log(f"integrating a TSDF backdrop from {frames} frames (kept in {path} for the next start)")
    mesh = integrate_tsdf(root, trajectory, options)
    try:
        atomic_write_bytes(path, mesh.ply_bytes(comment=f"s3dsg TSDF backdrop {MESH_FORMAT} {key}"))
    except OSError as exc:
        raise InputError(f"{path}: cannot write the backdrop cache ({exc.strerror or exc})") from None
    return mesh
