"""Build an asset's geometry from its manifest entry: procedural, or a mesh file fitted to size."""

from __future__ import annotations

import copy
import hashlib
import re
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from s3dsg.errors import InputError
from s3dsg.mesh import MeshData
from synth.assets.manifest import AssetEntry, FileSource, ProceduralSource
from synth.assets.procedural import GENERATOR_PARAMS, GENERATORS, AssetGeometry, GenParams
from synth.assets.procedural.base import Anchor, ParamValue, anchor
from synth.assets.procedural.shapes import mesh_data
from synth.assets.textures import Finish, Palette, Surface, plain, sample_palette, texture_name

FIT_TOLERANCE_M = 1e-4


def sample_size(entry: AssetEntry, rng: np.random.Generator) -> np.ndarray:
    """(w, d, h) m drawn uniformly within the entry's [size_min, size_max].

    Each axis is drawn alone, except that a square footprint range (the same bounds for
    width and depth: round tables, lamps, plates) gives a square footprint.
    """
    low, high = np.asarray(entry.size_min, float), np.asarray(entry.size_max, float)
    u = rng.random(3)
    if low[0] == low[1] and high[0] == high[1]:
        u[1] = u[0]
    return low + u * (high - low)


def resolve_params(source: ProceduralSource, rng: np.random.Generator) -> dict[str, ParamValue]:
    """The generator's defaults overlaid by the entry's params, ranges sampled in name order."""
    merged = {**GENERATOR_PARAMS[source.generator], **source.params}
    values: dict[str, ParamValue] = {}
    for key in sorted(merged):
        value = merged[key]
        if isinstance(value, list | tuple):
            values[key] = float(rng.uniform(value[0], value[1]))
        else:
            values[key] = value if isinstance(value, str) else float(value)
    return values


def build_asset(
    entry: AssetEntry,
    size: Sequence[float] | np.ndarray | None,
    rng: np.random.Generator,
    *,
    palette: Palette | None = None,
) -> AssetGeometry:
    """The asset's geometry at `size` (sampled when None), fitted exactly to that box.

    Random draws, in order: size (when None), parameter ranges, palette (when None), then
    the generator's own. Pass one `palette` to every asset of a home for matching colours.
    Anchors: the generator's, plus the entry's (scaled to size) of every kind the generator
    gave none of.
    """
    size = sample_size(entry, rng) if size is None else _check_size(entry, size)
    if isinstance(entry.source, ProceduralSource):
        values = resolve_params(entry.source, rng)
        palette = sample_palette(rng) if palette is None else palette
        geometry = GENERATORS[entry.source.generator](size.copy(), GenParams(values, palette), rng)
    else:
        geometry = _file_geometry(entry, entry.source, size)
    geometry = fit_to_size(geometry, size)
    geometry.anchors = _merge_anchors(entry, geometry.anchors, size)
    return geometry


def _check_size(entry: AssetEntry, size: Sequence[float] | np.ndarray) -> np.ndarray:
    out = np.asarray(size, dtype=np.float64).reshape(-1)
    if out.shape != (3,) or not np.all(np.isfinite(out)) or np.any(out <= 0):
        raise InputError(
            f"asset '{entry.id}': size must be three positive numbers (w, d, h), got {list(size)}"
        )
    return out


def _merge_anchors(entry: AssetEntry, built: list[Anchor], size: np.ndarray) -> list[Anchor]:
    """The generator's anchors replace the entry's of the same kind; the rest are scaled to size."""
    given = {kind for kind, _, _ in built}
    scaled = [
        anchor(a.kind, tuple(np.asarray(a.position) * size), a.facing)
        for a in entry.anchors
        if a.kind not in given
    ]
    return [*built, *scaled]


def fit_to_size(geometry: AssetGeometry, size: np.ndarray) -> AssetGeometry:
    """Scale and move parts, anchors and support height so the bounds are exactly the size box.

    Generators aim for the box already; this absorbs what they cannot place exactly (leaves,
    handles) and makes the frame convention (footprint centred, bottom at z = 0) hold always.
    """
    target_lo = np.array([-size[0] / 2, -size[1] / 2, 0.0])
    target_hi = np.array([size[0] / 2, size[1] / 2, size[2]])
    lo, hi = geometry.bounds()
    if np.all(np.abs(lo - target_lo) < FIT_TOLERANCE_M) and np.all(np.abs(hi - target_hi) < FIT_TOLERANCE_M):
        geometry.size = np.asarray(size, float)
        return geometry
    extent = hi - lo
    scale = np.where(extent > 1e-9, (target_hi - target_lo) / np.maximum(extent, 1e-9), 1.0)
    offset = target_lo - lo * scale
    parts = [_scaled_part(p, scale, offset) for p in geometry.parts]
    anchors = [(k, pos * scale + offset, f) for k, pos, f in geometry.anchors]
    support = (
        None if geometry.support_height is None else float(geometry.support_height * scale[2] + offset[2])
    )
    return AssetGeometry(
        parts, anchors, np.asarray(size, float), geometry.textures, support, geometry.outside
    )


def _scaled_part(part: MeshData, scale: np.ndarray, offset: np.ndarray) -> MeshData:
    normals = None
    if part.normals is not None:  # normals take the inverse transpose of a scale
        n = part.normals / scale
        normals = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return MeshData(part.name, part.vertices * scale + offset, part.faces, part.material, part.uvs, normals)


# --- mesh files ------------------------------------------------------------------------


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _file_geometry(entry: AssetEntry, source: FileSource, size: np.ndarray) -> AssetGeometry:
    path = source.resolved_path()
    if not path.is_file():
        raise InputError(f"asset '{entry.id}': {path}: no such mesh file")
    digest = file_sha256(path)
    if digest != source.sha256.lower():
        raise InputError(
            f"asset '{entry.id}': {path}: sha256 mismatch (manifest {source.sha256.lower()}, file {digest})"
        )
    up = source.up_axis
    if path.suffix.lower() in (".usd", ".usda", ".usdc") and "up_axis" not in source.model_fields_set:
        up = None  # the stage's own upAxis decides
    try:
        parts, textures = _load_mesh_file(str(path), digest, up)
    except InputError:
        raise
    except Exception as exc:  # a corrupt file is bad input, whatever the loader raises
        raise InputError(f"asset '{entry.id}': {path}: cannot read mesh: {exc}") from None
    if not parts:
        raise InputError(f"asset '{entry.id}': {path}: no triangles in the file")
    # copies: the cached parts must not be shared with (and changed through) a caller
    return AssetGeometry(copy.deepcopy(list(parts)), [], np.asarray(size, float), dict(textures), None)


# Y-up files follow glTF (+Y up, front +Z); this turn makes +Z up and the front +Y.
_Y_UP_TO_Z_UP = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


@lru_cache(maxsize=32)
def _load_mesh_file(
    path: str, digest: str, up: str | None
) -> tuple[tuple[MeshData, ...], tuple[tuple[str, np.ndarray], ...]]:
    """Parts in the Z-up, front +Y frame (not yet scaled), cached by content hash."""
    suffix = Path(path).suffix.lower()
    if suffix in (".usd", ".usda", ".usdc"):
        meshes, stage_up = _read_usd(path)
        up = up or stage_up
    else:
        meshes = _read_trimesh(path)
    turn = _Y_UP_TO_Z_UP if up == "Y" else np.eye(3)
    parts, textures, names = [], {}, set()
    for mesh, finish, image, uvs, label in meshes:
        mesh = trimesh.Trimesh(mesh.vertices @ turn.T, mesh.faces, process=False)
        name = _unique_name(label, names)
        surface = _file_surface(name, finish, image)
        parts.append(mesh_data(name, mesh, surface, uvs if image is not None else None))
        if image is not None:
            textures[surface.texture_name] = image
    return tuple(parts), tuple(textures.items())


def _unique_name(label: str, taken: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_]", "_", label) or "part"
    base = base if re.match(r"^[A-Za-z_]", base) else f"m_{base}"
    name, i = base, 1
    while name in taken:
        name, i = f"{base}_{i}", i + 1
    taken.add(name)
    return name


def _file_surface(name: str, finish: Finish, image: np.ndarray | None) -> Surface:
    surface = plain(name, finish)
    if image is None:
        return surface
    material = surface.material.model_copy(update={"texture": f"textures/{texture_name('file', image)}.png"})
    return Surface(material, image, 1.0)


MeshRecord = tuple[trimesh.Trimesh, Finish, np.ndarray | None, np.ndarray | None, str]


def _read_trimesh(path: str) -> list[MeshRecord]:
    """GLB / glTF / OBJ meshes with transforms applied, with their colour and texture."""
    scene = trimesh.load(path, force="scene")
    records = []
    for node in scene.graph.nodes_geometry:
        matrix, geometry_name = scene.graph[node]
        mesh = scene.geometry[geometry_name]
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        moved = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        moved.apply_transform(matrix)
        finish, image, uvs = _trimesh_look(mesh)
        records.append((moved, finish, image, uvs, str(node)))
    return records


def _trimesh_look(mesh: trimesh.Trimesh) -> tuple[Finish, np.ndarray | None, np.ndarray | None]:
    """A mesh's base colour, roughness, metallic, and texture image with UVs if it has one."""
    visual = mesh.visual
    if isinstance(visual, trimesh.visual.TextureVisuals) and visual.material is not None:
        material = visual.material
        pbr = material if isinstance(material, trimesh.visual.material.PBRMaterial) else material.to_pbr()
        factor = np.asarray(
            pbr.baseColorFactor if pbr.baseColorFactor is not None else [255, 255, 255, 255], float
        )
        colour = tuple(float(c) for c in (factor[:3] / 255.0 if factor.max() > 1.0 else factor[:3]))
        finish = Finish(colour, float(pbr.roughnessFactor or 0.6), float(pbr.metallicFactor or 0.0))
        image = pbr.baseColorTexture
        if image is not None and visual.uv is not None:
            return finish, np.asarray(image.convert("RGB"), dtype=np.uint8), np.asarray(visual.uv, float)
        return finish, None, None
    colour = (
        np.asarray(visual.main_color, float)[:3] / 255.0 if hasattr(visual, "main_color") else np.full(3, 0.7)
    )
    return Finish(tuple(float(c) for c in colour)), None, None


def _read_usd(path: str) -> tuple[list[MeshRecord], str]:
    """UsdGeom.Mesh prims as triangles (polygon fans) in stage coordinates, with displayColor."""
    from pxr import Usd, UsdGeom  # heavy: imported only when a USD asset is built

    stage = Usd.Stage.Open(path)
    if stage is None:
        raise InputError(f"{path}: cannot open USD stage")
    records = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = UsdGeom.Mesh(prim)
        points = np.asarray(mesh.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
        indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
        faces = triangulate_fans(counts, indices)
        if len(points) == 0 or len(faces) == 0:
            continue
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            faces = faces[:, ::-1]
        matrix = np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
        world = np.c_[points, np.ones(len(points))] @ matrix  # USD matrices act on row vectors
        colour = mesh.GetDisplayColorAttr().Get()
        rgb = tuple(float(c) for c in colour[0]) if colour else (0.7, 0.7, 0.7)
        records.append(
            (trimesh.Trimesh(world[:, :3], faces, process=False), Finish(rgb), None, None, prim.GetName())
        )
    return records, str(UsdGeom.GetStageUpAxis(stage))


def triangulate_fans(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(T, 3) triangles from polygons given as vertex counts and a flat index list."""
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    tris = np.maximum(counts - 2, 0)
    owner = np.repeat(np.arange(len(counts)), tris)
    k = np.arange(int(tris.sum())) - np.repeat(np.cumsum(tris) - tris, tris)
    first = starts[owner]
    return np.stack([indices[first], indices[first + k + 1], indices[first + k + 2]], axis=1)


def to_trimesh_scene(geometry: AssetGeometry) -> trimesh.Scene:
    """A trimesh scene of the parts in their base colours (for previews and quick exports)."""
    scene = trimesh.Scene()
    for part in geometry.parts:
        rgba = np.r_[np.asarray(part.material.base_color) * 255.0, 255.0].astype(np.uint8)
        mesh = trimesh.Trimesh(part.vertices, part.faces, vertex_normals=part.normals, process=False)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.tile(rgba, (len(part.faces), 1)))
        scene.add_geometry(mesh, geom_name=part.name)
    return scene
