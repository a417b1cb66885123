"""Readers of the native dataset layout (docs/dataset-format.md) and writers the exporters share.

The frame codecs are the core's (`s3dsg.codecs`).

Everything written here is atomic (`s3dsg.io.atomic_write_bytes`) and byte-deterministic:
JSON with sorted keys, no timestamps, gzip without a modification time. OpenCV and OpenEXR
are imported inside the functions that use them, so importing the registry stays cheap.
"""

from __future__ import annotations

import gzip
import io
import json
import pickle
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from s3dsg.camera import CameraIntrinsics, Trajectory
from s3dsg.dataset import (
    INSTANCES,
    SEMANTIC_CLASSES,
    TRAJECTORY,
    FrameKind,
    InstanceEntry,
    InstanceTable,
    SemanticClasses,
    frame_path,
)
from s3dsg.errors import InputError
from s3dsg.io import atomic_write_bytes, atomic_write_text, read_json, read_model

# -- the native dataset ------------------------------------------------------------------


@dataclass(frozen=True)
class Dataset:
    """The parts of a rendered dataset every exporter needs: cameras, id tables, frame files."""

    root: Path
    scene_id: str
    seed: int
    trajectory: Trajectory
    instances: InstanceTable
    classes: SemanticClasses

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self.trajectory.intrinsics

    @property
    def frames(self) -> list[int]:
        """Frame numbers in trajectory order (file numbers of every per-frame folder)."""
        return [p.frame for p in self.trajectory.poses]

    @cached_property
    def poses(self) -> np.ndarray:
        """(N, 4, 4) camera-to-world, OpenCV camera axes, world Z-up, metres."""
        return self.trajectory.matrices("opencv")

    @cached_property
    def by_instance(self) -> dict[int, InstanceEntry]:
        return {e.instance_id: e for e in self.instances.instances}

    def path(self, kind: FrameKind, frame: int) -> Path:
        return frame_path(self.root, kind, frame)

    def class_indices(self) -> list[int]:
        """Semantic class indices, ascending, without index 0 (`none`)."""
        return sorted(c.index for c in self.classes.classes if c.index != 0)

    def class_names(self) -> list[str]:
        """Semantic class names in `class_indices` order."""
        names = {c.index: c.name for c in self.classes.classes}
        return [names[i] for i in self.class_indices()]


def load_dataset(root: str | Path) -> Dataset:
    """Read the trajectory, id tables and scene id of a rendered dataset."""
    root = Path(root)
    scene = read_json(root / "scene.json")
    if not isinstance(scene, dict) or "scene_id" not in scene:
        raise InputError(f"{root / 'scene.json'}: no scene_id")
    return Dataset(
        root=root,
        scene_id=str(scene["scene_id"]),
        seed=int(scene.get("seed", 0)),
        trajectory=read_model(root / TRAJECTORY, Trajectory),
        instances=read_model(root / INSTANCES, InstanceTable),
        classes=read_model(root / SEMANTIC_CLASSES, SemanticClasses),
    )


def instance_masks(instance: np.ndarray) -> Iterator[tuple[int, np.ndarray]]:
    """(instance id, boolean mask) for every instance visible in a mask, by ascending id."""
    counts = np.bincount(instance.ravel(), minlength=1)
    for iid in np.flatnonzero(counts[1:]) + 1:
        yield int(iid), instance == iid


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Inclusive pixel bounds (x_min, y_min, x_max, y_max) of a non-empty mask."""
    cols, rows = np.flatnonzero(mask.any(axis=0)), np.flatnonzero(mask.any(axis=1))
    return int(cols[0]), int(rows[0]), int(cols[-1]), int(rows[-1])


def json_text(data: Any, compact: bool = False) -> str:
    """Deterministic JSON: sorted keys, final newline; two-space indent unless `compact`."""
    if compact:  # large files (RLE counts): one line, no spaces
        return json.dumps(data, separators=(",", ":"), sort_keys=True, ensure_ascii=False) + "\n"
    return json.dumps(data, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


class Writer:
    """Writes an export's files atomically under `out` and remembers what it wrote."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.written: set[Path] = set()

    def bytes(self, rel: str, data: bytes) -> Path:
        path = atomic_write_bytes(self.out / rel, data)
        self.written.add(path)
        return path

    def text(self, rel: str, text: str) -> Path:
        path = atomic_write_text(self.out / rel, text)
        self.written.add(path)
        return path

    def json(self, rel: str, data: Any, compact: bool = False) -> Path:
        return self.text(rel, json_text(data, compact))

    def copy(self, rel: str, src: Path) -> Path:
        return self.bytes(rel, Path(src).read_bytes())

    def prune(self, patterns: Iterable[str]) -> None:
        """Remove files matching our own naming patterns that this run did not write.

        An earlier export of a longer sequence would otherwise leave frames that a
        globbing reader (ConceptGraphs, ScanNet tools) picks up.
        """
        for pattern in patterns:
            for path in self.out.glob(pattern):
                if path.is_file() and path not in self.written:
                    path.unlink()


# -- pickles that NumPy 1.x can read -------------------------------------------------------


def _reduce_array(array: np.ndarray) -> tuple[Any, tuple[Any, ...]]:
    # NumPy 2 pickles arrays through `numpy._core`, which NumPy 1.x cannot import; rebuild
    # instead with public names present in both: np.reshape(np.array(np.frombuffer(...))).
    flat = (np.frombuffer, (np.ascontiguousarray(array).tobytes(), array.dtype.str))
    return np.reshape, (_Call(np.array, (_Call(*flat),)), array.shape)


class _Call:
    """A pickled call `func(*args)`, so a reduction can nest calls."""

    def __init__(self, func: Any, args: tuple[Any, ...]) -> None:
        self.func, self.args = func, args


class _PortablePickler(pickle.Pickler):
    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, np.ndarray) and obj.dtype.kind in "biuf":
            return _reduce_array(obj)
        if isinstance(obj, _Call):
            return obj.func, obj.args
        if isinstance(obj, np.generic):
            return type(obj.item()), (obj.item(),)
        return NotImplemented


def portable_pickle(obj: Any) -> bytes:
    """Pickle (protocol 4) that NumPy 1.x and 2.x both load; arrays come back writeable."""
    stream = io.BytesIO()
    _PortablePickler(stream, protocol=4).dump(obj)
    return stream.getvalue()


def gzip_bytes(data: bytes) -> bytes:
    """gzip without a modification time or file name, so equal data gives equal bytes."""
    return gzip.compress(data, compresslevel=6, mtime=0)
