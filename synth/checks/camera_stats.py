"""How well a dataset's camera watches the people: frames with a person, bare and near frames.

Per frame, from the instance mask and the depth image:
- **person**: some person covers at least `PERSON_PIXELS` pixels (at 640x480; the same share of
  the image at other sizes, `min_pixels`);
- **bare**: more than `BARE_FRACTION` of the pixels are structure (wall, floor, ceiling, door,
  window) or nothing at all (the black beyond a window);
- **near**: more than `NEAR_FRACTION` of the pixels lie nearer than `NEAR_M` (depth 0, no
  surface, is not near).

Per dataset also: of its remote relations, how many show their target (`min_pixels` or more)
in some frame where the subject is not shown (under `min_pixels`).

The thresholds are issue 11's (at 640x480); `camera_stats(dataset)` reads a rendered dataset,
`frame_figures` works on arrays so the trajectory benchmark can use it on bare render passes.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from pydantic import Field

from s3dsg.dataset import INSTANCES, InstanceTable, frame_path
from s3dsg.io import read_model
from s3dsg.schema import Versioned

PERSON_PIXELS = 300
REFERENCE_PIXELS = 640 * 480  # the image size PERSON_PIXELS is given for
BARE_FRACTION = 0.9
NEAR_M = 0.4
NEAR_FRACTION = 0.5
STRUCTURE_CLASSES = frozenset({"wall", "floor", "ceiling", "door", "window"})
# Issue 11's targets for the benchmark preset.
TARGET_PERSON = 0.6
TARGET_BARE = 0.1


class FrameFigures(Versioned):
    """One frame's figures."""

    frame: int
    largest_person_px: int = Field(ge=0)
    min_px: int = Field(default=PERSON_PIXELS, ge=1, description="pixels that count as shown")
    structure_fraction: float = Field(ge=0.0, le=1.0)
    near_fraction: float = Field(ge=0.0, le=1.0)
    shown: list[int] = Field(default_factory=list, description="instance ids with min_px or more")

    @property
    def person(self) -> bool:
        return self.largest_person_px >= self.min_px

    @property
    def bare(self) -> bool:
        return self.structure_fraction > BARE_FRACTION

    @property
    def near(self) -> bool:
        return self.near_fraction > NEAR_FRACTION


class CameraStats(Versioned):
    """A dataset's (or a batch's) camera figures."""

    frames: int = Field(ge=0)
    person_frames: int = Field(ge=0)
    bare_frames: int = Field(ge=0)
    near_frames: int = Field(ge=0)
    max_near_fraction: float = Field(ge=0.0, le=1.0)
    remote_relations: int = Field(default=0, ge=0)
    remote_apart: int = Field(default=0, ge=0, description="remote targets shown without their subject")

    @property
    def person_share(self) -> float:
        return self.person_frames / self.frames if self.frames else 0.0

    @property
    def bare_share(self) -> float:
        return self.bare_frames / self.frames if self.frames else 0.0

    def meets_targets(self) -> bool:
        """Issue 11's targets: >= 60% person frames, <= 10% bare, no near frame."""
        return self.person_share >= TARGET_PERSON and self.bare_share <= TARGET_BARE and self.near_frames == 0

    def lines(self) -> list[str]:
        """Human-readable lines, as `s3dsg synth validate` prints them."""
        n = max(self.frames, 1)
        return [
            f"frames with a person ({PERSON_PIXELS}+ px at 640x480): {self.person_frames}/{self.frames}"
            f" ({100 * self.person_frames / n:.0f}%)",
            f"bare-structure frames (>{BARE_FRACTION:.0%} structure): {self.bare_frames}/{self.frames}"
            f" ({100 * self.bare_frames / n:.0f}%)",
            f"near frames (>{NEAR_FRACTION:.0%} of pixels under {NEAR_M} m): {self.near_frames}/{self.frames}"
            f" (worst {100 * self.max_near_fraction:.0f}%)",
            f"remote targets shown without their subject: {self.remote_apart}/{self.remote_relations}",
        ]


def min_pixels(shape: tuple[int, ...]) -> int:
    """Pixels that count as shown in an image of `shape` (PERSON_PIXELS at 640x480)."""
    return max(1, math.ceil(PERSON_PIXELS * shape[0] * shape[1] / REFERENCE_PIXELS))


def lookups(instances: InstanceTable) -> tuple[np.ndarray, np.ndarray]:
    """Tables over instance ids: which are people, which are structure (id 0, nothing, counts as such)."""
    top = max((e.instance_id for e in instances.instances), default=0)
    person = np.zeros(top + 1, bool)
    structure = np.zeros(top + 1, bool)
    structure[0] = True
    for e in instances.instances:
        person[e.instance_id] = e.kind == "human"
        structure[e.instance_id] = e.semantic_class in STRUCTURE_CLASSES
    return person, structure


def frame_figures(
    frame: int, instance: np.ndarray, depth: np.ndarray, person: np.ndarray, structure: np.ndarray
) -> FrameFigures:
    """The figures of one frame's instance mask and depth (metres, 0 = no surface)."""
    ids = np.where(instance < len(person), instance, 0)
    counts = np.bincount(ids.reshape(-1), minlength=len(person))
    total = max(ids.size, 1)
    people = counts[person]
    least = min_pixels(instance.shape)
    return FrameFigures(
        min_px=least,
        shown=[int(i) for i in np.flatnonzero(counts[1:] >= least) + 1],
        frame=frame,
        largest_person_px=int(people.max()) if people.size else 0,
        structure_fraction=round(float(counts[structure].sum()) / total, 6),
        near_fraction=round(float(np.count_nonzero((depth > 0) & (depth < NEAR_M))) / total, 6),
    )


def summarize(figures: list[FrameFigures], remote: list[tuple[int, int]] = ()) -> CameraStats:
    """The counts over one dataset's frames; `remote`: (subject, target) instance ids of its
    remote relations."""
    shown = [set(f.shown) for f in figures]
    apart = sum(any(t in s and subject not in s for s in shown) for subject, t in remote)
    return CameraStats(
        remote_relations=len(remote),
        remote_apart=apart,
        frames=len(figures),
        person_frames=sum(f.person for f in figures),
        bare_frames=sum(f.bare for f in figures),
        near_frames=sum(f.near for f in figures),
        max_near_fraction=max((f.near_fraction for f in figures), default=0.0),
    )


def combine(stats: list[CameraStats]) -> CameraStats:
    """A batch's figures from its datasets'."""
    return CameraStats(
        frames=sum(s.frames for s in stats),
        person_frames=sum(s.person_frames for s in stats),
        bare_frames=sum(s.bare_frames for s in stats),
        near_frames=sum(s.near_frames for s in stats),
        max_near_fraction=max((s.max_near_fraction for s in stats), default=0.0),
        remote_relations=sum(s.remote_relations for s in stats),
        remote_apart=sum(s.remote_apart for s in stats),
    )


def remote_pairs(record_relations, instance_of: dict[str, int]) -> list[tuple[int, int]]:
    """(subject, target) instance ids of the remote relations among `record_relations`."""
    return [
        (instance_of[r.subject], instance_of[r.object])
        for r in record_relations
        if r.kind == "remote" and r.subject in instance_of and r.object in instance_of
    ]


def dataset_figures(dataset_dir: str | Path) -> list[FrameFigures]:
    """Per-frame figures of a rendered dataset (its instance masks and EXR depth)."""
    from s3dsg.codecs import decode_exr, decode_image

    root = Path(dataset_dir)
    person, structure = lookups(read_model(root / INSTANCES, InstanceTable))
    frames = sorted(int(p.stem) for p in (root / "frames" / "instance").glob("*.png"))

    def one(frame: int) -> FrameFigures:
        instance = decode_image(frame_path(root, "instance", frame).read_bytes(), "PNG", rgb=False)
        depth = decode_exr(frame_path(root, "depth", frame).read_bytes())
        return frame_figures(frame, instance, depth, person, structure)

    with ThreadPoolExecutor(min(4, max(1, len(frames)))) as pool:
        return list(pool.map(one, frames))


def camera_stats(dataset_dir: str | Path) -> CameraStats:
    """The camera figures of one rendered dataset (its frames, instances and relationships.json)."""
    from s3dsg.dataset import RELATIONSHIPS
    from s3dsg.relations import RelationshipsFile

    root = Path(dataset_dir)
    instances = read_model(root / INSTANCES, InstanceTable)
    relations = read_model(root / RELATIONSHIPS, RelationshipsFile).relationships
    pairs = remote_pairs(relations, {e.entity_id: e.instance_id for e in instances.instances})
    return summarize(dataset_figures(root), pairs)
