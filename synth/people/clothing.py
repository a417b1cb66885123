"""Garment UVs: a cylindrical projection about the body's vertical axis, one per garment, laid
out once on a body's rest mesh so every pose of that body (a speaker's face re-posed per frame
included) carries the same UVs.

u runs around the garment, a whole number of pattern repeats per turn so a tileable texture
meets itself at the seam; v runs up it, in repeats of `GARMENT_TILE_M` (synth/assets/textures.py).
The seam lies at the back. Triangles straddling it get copies of their vertices on one side
(same positions, u one turn further), so no triangle interpolates across the whole turn; the
copies take the unsplit mesh's normals, so shading, masks and depth are those of the
untextured garment.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from s3dsg.mesh import Material, MeshData, vertex_normals
from synth.people import body as bm


@dataclass(frozen=True, eq=False)
class GarmentLayout:
    """How a garment part becomes a textured mesh: its vertices with seam copies, faces, UVs."""

    source: np.ndarray  # (N',) index into the part's vertices of each textured vertex
    faces: np.ndarray  # (M, 3) into the textured vertices
    uvs: np.ndarray  # (N', 2)


@dataclass(frozen=True, eq=False)
class Garment:
    """A patterned garment: its texture (`textures/<name>.png`) and UV layout."""

    texture: str
    layout: GarmentLayout


def garment_axis(vertices: np.ndarray) -> np.ndarray:
    """(2,) XY of the vertical axis a garment's UVs turn about: the centre of the XY bounds of
    its middle third in height (a top's chest, trousers' thighs), so sleeves held out or
    forward do not pull it off the torso, where it would pierce the front of the neck."""
    v = np.asarray(vertices, dtype=np.float64)
    low, high = float(v[:, 2].min()), float(v[:, 2].max())
    middle = v[(v[:, 2] >= low + (high - low) / 3) & (v[:, 2] <= high - (high - low) / 3), :2]
    middle = middle if len(middle) else v[:, :2]
    return 0.5 * (middle.min(axis=0) + middle.max(axis=0))


def cylinder_layout(vertices: np.ndarray, faces: np.ndarray, tile_m: float | None = None) -> GarmentLayout:
    """UVs about `garment_axis` (`tile_m` metres a repeat, default `GARMENT_TILE_M`).

    In the model frame (the face looks along -Y) u is 0 at the front and the seam at the back;
    for world vertices the seam falls where +Y points, still with no triangle across it. Where
    the axis meets the surface (the crotch of trousers) u turns fast: a pole of the projection,
    a few triangles within centimetres of it."""
    from synth.assets.textures import GARMENT_TILE_M  # here: the asset library loads trimesh

    tile_m = GARMENT_TILE_M if tile_m is None else tile_m
    v3 = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    d = v3[:, :2] - garment_axis(v3)
    theta = np.arctan2(d[:, 0], -d[:, 1])  # 0 along -Y, +-pi along +Y
    radius = float(np.median(np.hypot(d[:, 0], d[:, 1])))
    repeats = max(1, round(2 * np.pi * radius / tile_m))  # whole repeats per turn: no seam in the print
    u = theta / (2 * np.pi) * repeats
    v = v3[:, 2] / tile_m
    corner = theta[f]
    # A triangle crosses the seam when it has corners on both back quarters and spans over half a turn.
    seam = (corner > np.pi / 2).any(axis=1) & (corner < -np.pi / 2).any(axis=1)
    seam &= corner.max(axis=1) - corner.min(axis=1) > np.pi
    moved = seam[:, None] & (corner < 0)
    copied = np.unique(f[moved])
    index = np.full(len(v3), -1, dtype=np.int64)
    index[copied] = len(v3) + np.arange(len(copied))
    out_faces = f.copy()
    out_faces[moved] = index[f[moved]]
    source = np.concatenate([np.arange(len(v3)), copied])
    uvs = np.concatenate([np.stack([u, v], axis=1), np.stack([u[copied] + repeats, v[copied]], axis=1)])
    for a in (source, out_faces, uvs):
        a.flags.writeable = False
    return GarmentLayout(source, out_faces, uvs)


def textured_part(part: MeshData, layout: GarmentLayout, material: Material) -> MeshData:
    """The part as laid out: seam copies, UVs, the unsplit part's normals, the given material."""
    normals = vertex_normals(part.vertices, part.faces)[layout.source]
    return MeshData(part.name, part.vertices[layout.source], layout.faces, material, layout.uvs, normals)


def _key(phenotype: Mapping[str, float]) -> tuple[tuple[str, float], ...]:
    return tuple(sorted(bm.check_phenotype(phenotype).items()))


@functools.lru_cache(maxsize=64)
def _rest(key: tuple[tuple[str, float], ...]) -> np.ndarray:
    vertices = bm.forward(dict(key)).vertices
    vertices.flags.writeable = False
    return vertices


def rest_vertices(phenotype: Mapping[str, float]) -> np.ndarray:
    """(V, 3) the body of this shape at rest, in the model frame; read-only (cached)."""
    return _rest(_key(phenotype))
