"""Renderer-agnostic triangle meshes with materials: what composers hand to writers.

Plain numpy arrays, so the core needs no mesh library; trimesh, pyrender and USD code
convert at their own boundaries.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class Material(BaseModel):
    """A physically based material in the UsdPreviewSurface sense."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    base_color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    roughness: float = Field(default=0.6, ge=0.0, le=1.0)
    metallic: float = Field(default=0.0, ge=0.0, le=1.0)
    texture: str | None = Field(
        default=None, description="texture image (PNG) path relative to the scene root; multiplies base_color"
    )


@dataclass
class MeshData:
    """One triangle mesh in a local frame, with one material.

    vertices (N, 3) float64 metres; faces (M, 3) int64; uvs (N, 2) when textured.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    material: Material
    uvs: np.ndarray | None = None
    normals: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        if self.uvs is not None:
            self.uvs = np.asarray(self.uvs, dtype=np.float64).reshape(-1, 2)
            if len(self.uvs) != len(self.vertices):
                raise ValueError(f"mesh {self.name}: {len(self.uvs)} uvs for {len(self.vertices)} vertices")
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise ValueError(f"mesh {self.name}: face index out of range")

    def transformed(self, matrix: np.ndarray) -> MeshData:
        """A copy with vertices (and normals) moved by a 4x4 rigid transform."""
        m = np.asarray(matrix, dtype=np.float64)
        vertices = self.vertices @ m[:3, :3].T + m[:3, 3]
        normals = None if self.normals is None else self.normals @ m[:3, :3].T
        return MeshData(self.name, vertices, self.faces.copy(), self.material, self.uvs, normals)

    def bounds(self) -> np.ndarray:
        """(2, 3): lower and upper corners."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit; zero for unused vertices)."""
    tri = vertices[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros_like(vertices)
    flat = faces.reshape(-1)
    for axis in range(3):
        normals[:, axis] = np.bincount(flat, weights=np.repeat(face_n[:, axis], 3), minlength=len(vertices))
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
