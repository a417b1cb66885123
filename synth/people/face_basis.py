"""Faces re-posed per frame without the body model.

anny's facial actions are blendshapes added to the rest surface before skinning, so with the
pose, shape and placement fixed every posed vertex is an affine function of the action
weights (checked to 1e-9 m against the model in tests/test_faces.py). One forward pass per
action and model build gives the basis; each frame's face is then a weighted sum over the few
thousand vertices an action moves, instead of a ~26 ms forward pass per person per frame.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from synth.people import body as bm
from synth.people.skeleton import transform_points

MOVED_M = 1e-12  # a vertex an action moves by less than this at weight 1 counts as unmoved
CACHED = 32  # bases kept per process (~0.6 MB each): every person a renderer re-poses


@dataclass(frozen=True)
class FaceBasis:
    """World vertices of one placed body with no facial action, and what each action adds."""

    still: np.ndarray  # (V, 3) world
    moves: dict[str, tuple[np.ndarray, np.ndarray]]  # action -> (vertex rows, (k, 3) world offsets at 1)

    def vertices(self, facial: Mapping[str, float]) -> np.ndarray:
        """(V, 3) world vertices with these action weights."""
        out = self.still.copy()
        for action, weight in sorted(facial.items()):
            if weight != 0.0:
                rows, offsets = self.moves[action]
                out[rows] += float(weight) * offsets
        return out


def face_basis(phenotype, rotations, root_transform: np.ndarray, idle_build: bool) -> FaceBasis:
    """The basis of one posed body under one model build (the idle one has every action)."""
    actions = bm.ALL_FACIAL_ACTIONS if idle_build else bm.FACIAL_ACTIONS
    still = bm.forward(phenotype, rotations, {}, idle_build=idle_build).vertices
    linear = np.eye(4)
    linear[:3, :3] = np.asarray(root_transform, dtype=np.float64)[:3, :3]
    # The still face from `forward` itself (a face with no action is the placed body, bit for bit);
    # the offsets from one batched pass, each against that pass's own still row.
    batch = bm.forward_vertices(phenotype, rotations, [{}] + [{a: 1.0} for a in actions], idle_build)
    moves = {}
    for action, posed in zip(actions, batch[1:], strict=True):
        offset = posed - batch[0]
        rows = np.flatnonzero(np.abs(offset).max(axis=1) > MOVED_M)
        moves[action] = (rows, transform_points(linear, offset[rows]))
    return FaceBasis(transform_points(root_transform, still), moves)


_BASES: OrderedDict[tuple, FaceBasis] = OrderedDict()


def cached_face_basis(phenotype, rotations, root_transform: np.ndarray, idle_build: bool) -> FaceBasis:
    """`face_basis`, kept for the last `CACHED` bodies (keyed by everything it depends on)."""
    key = (
        idle_build,
        np.asarray(root_transform, dtype=np.float64).tobytes(),
        tuple(sorted(phenotype.items())),
        tuple((b, np.asarray(m, dtype=np.float64).tobytes()) for b, m in sorted(rotations.items())),
    )
    if key in _BASES:
        _BASES.move_to_end(key)
        return _BASES[key]
    basis = _BASES[key] = face_basis(phenotype, rotations, root_transform, idle_build)
    while len(_BASES) > CACHED:
        _BASES.popitem(last=False)
    return basis


def posed_vertices(
    phenotype, rotations, root_transform: np.ndarray, facial: Mapping[str, float]
) -> np.ndarray:
    """World vertices of a posed body with these facial actions, from its (cached) basis; the
    model build is the one `body.forward` would pick for them."""
    facial = {k: float(v) for k, v in facial.items()}
    if set(facial) - set(bm.ALL_FACIAL_ACTIONS):
        raise ValueError(f"facial actions must be among {bm.ALL_FACIAL_ACTIONS}, got {sorted(facial)}")
    idle = any(facial.get(k, 0.0) != 0.0 for k in bm.IDLE_ACTIONS)
    if not idle:
        facial = {k: v for k, v in facial.items() if k in bm.FACIAL_ACTIONS}
    return cached_face_basis(phenotype, rotations, root_transform, idle).vertices(facial)
