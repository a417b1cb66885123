"""The anny body model: loading it once, sampling adult phenotypes, one forward pass.

torch and anny are imported inside the functions that need them, so importing this module
stays cheap. The model works in its own frame: Z up, the body facing -Y, its left at +X, the
root (pelvis) at the origin.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

# The facial actions the model is built with. The build is cached on disk under a key that
# includes this list (order too): changing it rebuilds the model (minutes).
FACIAL_ACTIONS: tuple[str, ...] = ("jawOpen", "mouthClose")
# The idle face's further actions (blinks, smiles), in a second build of the model used only
# for a face that sets one of them: a model with more blend shapes sums them in another order
# and moves every vertex by ~1e-13 m, so the first build keeps every other mesh's bytes.
IDLE_ACTIONS: tuple[str, ...] = ("eyeBlinkLeft", "eyeBlinkRight", "mouthSmileLeft", "mouthSmileRight")
ALL_FACIAL_ACTIONS: tuple[str, ...] = FACIAL_ACTIONS + IDLE_ACTIONS
PHENOTYPE_KEYS: tuple[str, ...] = ("gender", "age", "muscle", "weight", "height", "proportions")

# anny's age anchors: newborn -1/3, baby (1 y) 0, child (11 y) 1/3, young (25 y) 2/3, old (90 y) 1.
_AGE_YEARS = np.array([1.0, 11.0, 25.0, 90.0])
_AGE_ANNY = np.array([0.0, 1 / 3, 2 / 3, 1.0])
# From 25: below it the model blends in its child shape (shorter, smaller head-to-body ratio).
ADULT_YEARS = (25.0, 75.0)

BODY_FORWARD = np.array([0.0, -1.0, 0.0])  # the face looks along -Y in the model frame
BODY_LEFT = np.array([1.0, 0.0, 0.0])
BODY_UP = np.array([0.0, 0.0, 1.0])


def age_to_anny(years: float) -> float:
    """anny's age parameter for an age in years (piecewise linear between its anchors)."""
    return float(np.interp(years, _AGE_YEARS, _AGE_ANNY))


def anny_to_age(value: float) -> float:
    """Age in years for anny's age parameter."""
    return float(np.interp(value, _AGE_ANNY, _AGE_YEARS))


def stature(phenotype: Mapping[str, float]) -> float:
    """Approximate standing height (m), fitted to the model: it depends on gender, height
    and age only (weight, muscle and proportions change it by under 1 cm)."""
    p = check_phenotype(phenotype)
    years = anny_to_age(p["age"])
    return 1.368 - 0.137 * p["gender"] + 1.09 * p["height"] - 0.0004 * max(years - 25.0, 0.0)


def _height_for(stature_m: float, gender: float, years: float) -> float:
    """anny's height parameter giving a stature (the inverse of `stature`)."""
    return (stature_m - 1.368 + 0.137 * gender + 0.0004 * max(years - 25.0, 0.0)) / 1.09


# Adult statures (m): mean and spread for men and women.
STATURE = {"male": (1.76, 0.07), "female": (1.63, 0.065)}


def sample_phenotype(rng: np.random.Generator) -> dict[str, float]:
    """A varied adult: 25 to 75 years old, realistic stature, every value in anny's [0, 1]."""
    female = bool(rng.uniform() < 0.5)
    # Mostly clearly male (0) or female (1), with a little blending for variety.
    gender = float(rng.uniform(0.85, 1.0) if female else rng.uniform(0.0, 0.15))
    years = float(rng.uniform(*ADULT_YEARS))
    mean, sd = STATURE["female" if female else "male"]
    height_m = float(np.clip(rng.normal(mean, sd), mean - 2.5 * sd, mean + 2.5 * sd))
    return {
        "gender": gender,
        "age": age_to_anny(years),
        "muscle": float(np.clip(rng.normal(0.5, 0.12), 0.2, 0.85)),
        "weight": float(np.clip(rng.normal(0.5, 0.15), 0.15, 0.9)),
        "height": float(np.clip(_height_for(height_m, gender, years), 0.0, 1.0)),
        "proportions": float(rng.uniform(0.25, 0.75)),
    }


def check_phenotype(phenotype: Mapping[str, float]) -> dict[str, float]:
    """The phenotype with defaults (0.5) filled in; raises on unknown keys or values outside [0, 1]."""
    unknown = set(phenotype) - set(PHENOTYPE_KEYS)
    if unknown:
        raise ValueError(f"unknown phenotype keys {sorted(unknown)}; expected {PHENOTYPE_KEYS}")
    out = {k: float(phenotype.get(k, 0.5)) for k in PHENOTYPE_KEYS}
    bad = {k: v for k, v in out.items() if not 0.0 <= v <= 1.0}
    if bad:
        raise ValueError(f"phenotype values outside [0, 1]: {bad}")
    return out


@functools.cache
def get_model(idle: bool = False):
    """The anny model, built once per process (from ~/.cache/anny after the first build);
    `idle` the build with `IDLE_ACTIONS` too."""
    import anny

    # Dense linear blend skinning in torch instead of anny's default warp kernel: nothing to
    # JIT-compile on a fresh machine, no warp banner on stdout, ~10 ms either way.
    actions = ALL_FACIAL_ACTIONS if idle else FACIAL_ACTIONS
    model = anny.Anny(facial_actions=list(actions), skinning_method="lbs")
    model.eval()
    return model


@functools.cache
def bone_names() -> tuple[str, ...]:
    """The model's bone labels, in its order."""
    return tuple(get_model().bone_labels)


@functools.cache
def bone_index() -> dict[str, int]:
    """Bone label -> index into `bone_poses`."""
    return {name: i for i, name in enumerate(bone_names())}


@functools.cache
def triangles() -> np.ndarray:
    """(F, 3) int64 triangle indices, shared by every body."""
    faces = get_model().get_triangular_faces().cpu().numpy().astype(np.int64)
    faces.flags.writeable = False
    return faces


@functools.cache
def dominant_bone() -> np.ndarray:
    """(V,) index of the bone with the largest skinning weight at each vertex."""
    model = get_model()
    weights = model.vertex_bone_weights.cpu().numpy()
    indices = model.vertex_bone_indices.cpu().numpy()
    out = indices[np.arange(len(indices)), np.argmax(weights, axis=1)].astype(np.int64)
    out.flags.writeable = False
    return out


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Run torch on one thread: its reductions round differently with the thread count."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@dataclass(frozen=True)
class BodyOutput:
    """One posed body in the model frame (numpy, float64)."""

    vertices: np.ndarray  # (V, 3)
    bone_poses: np.ndarray  # (104, 4, 4) posed bone frames
    rest_bone_poses: np.ndarray  # (104, 4, 4) rest bone frames

    def bone_position(self, name: str) -> np.ndarray:
        """The posed head (origin) of a bone."""
        return self.bone_poses[bone_index()[name], :3, 3].copy()

    def bone_rotation(self, name: str) -> np.ndarray:
        """A bone's posed rotation relative to its rest orientation (model frame)."""
        i = bone_index()[name]
        return self.bone_poses[i, :3, :3] @ self.rest_bone_poses[i, :3, :3].T


def _as_homogeneous(rotation: np.ndarray) -> np.ndarray:
    m = np.asarray(rotation, dtype=np.float64)
    if m.shape == (4, 4):
        return m
    if m.shape != (3, 3):
        raise ValueError(f"a bone rotation must be 3x3 or 4x4, got {m.shape}")
    out = np.eye(4)
    out[:3, :3] = m
    return out


def _model_pass(
    idle_build: bool,
    phenotype: Mapping[str, float],
    pose: Mapping[str, np.ndarray] | None,
    facial: Mapping[str, list[float]],
    batch: int,
) -> dict:
    """One batched anny pass: the same shape and pose in every row, `facial[action]` one weight
    per row (actions not named are not passed: the model's default)."""
    import torch

    pose = dict(pose or {})
    unknown = set(pose) - set(bone_names())
    if unknown:
        raise ValueError(f"unknown bones {sorted(unknown)}")
    pheno = check_phenotype(phenotype)
    with torch.no_grad(), _one_thread():
        return get_model(idle_build)(
            pose_parameters={
                b: torch.from_numpy(_as_homogeneous(m))[None].repeat(batch, 1, 1)
                for b, m in sorted(pose.items())
            }
            or None,
            phenotype_kwargs={k: torch.full((batch,), v, dtype=torch.float64) for k, v in pheno.items()},
            facial_actions={k: torch.tensor(v, dtype=torch.float64) for k, v in facial.items()} or None,
        )


def forward(
    phenotype: Mapping[str, float],
    pose: Mapping[str, np.ndarray] | None = None,
    facial: Mapping[str, float] | None = None,
    idle_build: bool | None = None,
) -> BodyOutput:
    """Pose and shape the body: `pose` maps bone -> local rotation (3x3 or 4x4) in anny's
    default 'local-ref' parameterisation (world-aligned axes: a bone's rotation in the model
    frame is the product of its ancestors' deltas and its own). The model build follows the
    actions (the idle build where an idle action is set) unless `idle_build` names it."""
    facial = dict(facial or {})
    if set(facial) - set(ALL_FACIAL_ACTIONS):
        raise ValueError(f"facial actions must be among {ALL_FACIAL_ACTIONS}, got {sorted(facial)}")
    idle = any(facial.get(k, 0.0) != 0.0 for k in IDLE_ACTIONS)
    if idle_build is not None:
        if idle and not idle_build:
            raise ValueError(f"idle actions {IDLE_ACTIONS} need the idle build")
        idle = idle_build
    if not idle:  # the first build, as every face had before the idle actions
        facial = {k: v for k, v in facial.items() if k in FACIAL_ACTIONS}
    out = _model_pass(idle, phenotype, pose, {k: [float(v)] for k, v in facial.items()}, 1)
    return BodyOutput(
        vertices=out["vertices"][0].numpy().copy(),
        bone_poses=out["bone_poses"][0].numpy().copy(),
        rest_bone_poses=out["rest_bone_poses"][0].numpy().copy(),
    )


def forward_vertices(
    phenotype: Mapping[str, float],
    pose: Mapping[str, np.ndarray] | None,
    facial_rows: list[Mapping[str, float]],
    idle_build: bool,
) -> np.ndarray:
    """(B, V, 3) model-frame vertices of one posed body under B sets of facial actions, in one
    batched pass of the named build (~4x faster than B calls of `forward`; each row may differ
    from `forward`'s in the last bits)."""
    actions = ALL_FACIAL_ACTIONS if idle_build else FACIAL_ACTIONS
    for row in facial_rows:
        if set(row) - set(actions):
            raise ValueError(f"facial actions must be among {actions}, got {sorted(row)}")
    columns = {a: [float(row.get(a, 0.0)) for row in facial_rows] for a in actions}
    return _model_pass(idle_build, phenotype, pose, columns, len(facial_rows))["vertices"].numpy().copy()
