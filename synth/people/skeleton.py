"""The anny body's vertex groups (by dominant bone) and landmarks (eyes, palms), and the rigid
transform and unit vector that posing, appearance and collision all use."""

from __future__ import annotations

import functools

import numpy as np

from synth.people import body as bm

FOOT = ("foot.", "toe")
SEAT = ("spine05", "pelvis.", "upperleg01.", "upperleg02.")
BACK = ("spine0", "pelvis.", "clavicle.", "shoulder01.")


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points moved by a 4x4 rigid transform, as elementwise sums: BLAS products may round
    differently with the thread count, and outputs must be bit-identical."""
    r, t = matrix[:3, :3], matrix[:3, 3]
    p = np.asarray(points, dtype=np.float64)
    return p[..., 0:1] * r[:, 0] + p[..., 1:2] * r[:, 1] + p[..., 2:3] * r[:, 2] + t


def unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError("direction must be non-zero")
    return np.asarray(v, dtype=np.float64) / n


@functools.cache
def vertex_group(prefixes: tuple[str, ...]) -> np.ndarray:
    """Vertex mask: vertices whose dominant bone's name starts with one of the prefixes."""
    names = bm.bone_names()
    bones = np.array([any(n.startswith(p) for p in prefixes) for n in names])
    mask = bones[bm.dominant_bone()]
    mask.flags.writeable = False
    return mask


@functools.cache
def side_mask(side: str) -> np.ndarray:
    """Vertices whose dominant bone is on one side ('.L' or '.R')."""
    bones = np.array([n.endswith("." + side) for n in bm.bone_names()])
    return bones[bm.dominant_bone()]


def eyes_centre(out: bm.BodyOutput) -> np.ndarray:
    return 0.5 * (out.bone_position("eye.L") + out.bone_position("eye.R"))


def palm(out: bm.BodyOutput, side: str) -> np.ndarray:
    return 0.5 * (out.bone_position(f"wrist.{side}") + out.bone_position(f"finger3-1.{side}"))
