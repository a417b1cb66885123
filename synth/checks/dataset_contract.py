"""Check a rendered dataset against its contract (docs/dataset-format.md, "The rendered dataset").

`validate_dataset(root)` returns one line per problem, `<file>: <what is wrong>`; an empty
list means the dataset is valid. Each frame's five files are decoded once, frames in a
thread pool (OpenCV's decoders and most NumPy work release the GIL); the depth-versus-pose
check reprojects a pixel grid for a few neighbouring frame pairs only. A 300-frame 640x480
dataset takes about 5 s on one core.
"""

from __future__ import annotations

import os
import re
import string
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ValidationError

from s3dsg.camera import CameraIntrinsics, Trajectory
from s3dsg.codecs import decode_exr, decode_image
from s3dsg.dataset import (
    FRAME_FILES,
    INSTANCE_CLOUD,
    INSTANCES,
    INTRINSICS,
    MANIFEST,
    QUERIES,
    RELATIONSHIPS,
    SEMANTIC_CLASSES,
    TRAJECTORY,
    DatasetManifest,
    InstanceTable,
    SemanticClasses,
)
from s3dsg.graph import SocialSceneGraph
from s3dsg.io import describe_validation_error
from s3dsg.ply import decode_ply
from s3dsg.queries import QueriesFile
from s3dsg.relations import RelationshipsFile
from s3dsg.scene import SceneRecord

MAX_DEPTH_M = 20.0
MM_TOLERANCE = 1.0  # EXR and millimetre PNG agree within 1 mm (rounding gives at most 0.5)
REPROJECTION_LIMIT_M = 0.02  # median |depth difference| between neighbours, over shared pixels
DEPTH_PAIRS = 6  # neighbouring frame pairs reprojected
REPROJECTION_SAMPLES = 20000  # pixels sampled per pair (a regular grid)
MIN_SHARED = 0.05  # a pair sharing fewer sampled pixels than this fraction sees nothing in common
OCCLUDED_M = 0.05  # a point this far behind the surface the other frame sees there is hidden

MODELS: dict[str, type[BaseModel]] = {
    MANIFEST: DatasetManifest,
    "scene.json": SceneRecord,
    RELATIONSHIPS: RelationshipsFile,
    QUERIES: QueriesFile,
    TRAJECTORY: Trajectory,
    INTRINSICS: CameraIntrinsics,
    INSTANCES: InstanceTable,
    SEMANTIC_CLASSES: SemanticClasses,
    "graph.json": SocialSceneGraph,
}
PNG_END = b"IEND\xaeB`\x82"
JPEG_END = b"\xff\xd9"


def validate_dataset(root: Path) -> list[str]:
    """Every problem found in the dataset at `root`, one clear line each; empty = valid."""
    return _Validator(Path(root)).run()


def figure_lines(root: Path) -> list[str]:
    """What `s3dsg synth validate` reports of a valid dataset besides its validity: the camera
    figures of `synth.checks.camera_stats` (frames with a person, bare-structure and near frames) and
    the scenario coverage of `synth.checks.coverage` (frames, relations per person, remote relations)."""
    from synth.checks.camera_stats import camera_stats
    from synth.checks.coverage import coverage_stats

    return [f"camera: {line}" for line in camera_stats(root).lines()] + coverage_stats(root).lines()


# -- decoding any listed file ------------------------------------------------------------


def decode_file(path: Path) -> Any:
    """Decode a file by its extension; raises ValueError (or OSError) with what is wrong."""
    data = path.read_bytes()
    suffix = "".join(path.suffixes[-2:]) if path.name.endswith(".pkl.gz") else path.suffix.lower()
    if suffix == ".png":
        if not data.endswith(PNG_END):
            raise ValueError("truncated or corrupt PNG (no IEND chunk at the end)")
        return decode_image(data, "PNG", rgb=False)
    if suffix in (".jpg", ".jpeg"):
        if not data.rstrip(b"\0").endswith(JPEG_END):
            raise ValueError("truncated or corrupt JPEG (no end-of-image marker)")
        return decode_image(data, "JPEG", rgb=False)
    if suffix == ".exr":
        return decode_exr(data, channel=None)
    if suffix == ".ply":
        return decode_ply(data)
    if suffix == ".json":
        import json

        try:
            return json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"malformed JSON: {exc}") from None
    if suffix in (".yaml", ".yml"):
        import yaml

        try:
            return yaml.safe_load(data)
        except yaml.YAMLError as exc:
            raise ValueError(f"malformed YAML: {exc}") from None
    if suffix == ".pkl.gz":
        import gzip

        try:
            return gzip.decompress(data)
        except (OSError, EOFError) as exc:
            raise ValueError(f"corrupt gzip: {exc}") from None
    return data  # other kinds (text, USD): existence is the check


# -- per-frame results ---------------------------------------------------------------------


@dataclass
class _FrameResult:
    problems: list[str] = field(default_factory=list)
    instance_ids: set[int] = field(default_factory=set)
    depth: np.ndarray | None = None


@dataclass
class _Tables:
    """What the per-frame checks compare against (None where the file was unusable)."""

    intrinsics: CameraIntrinsics | None
    instance_semantic: np.ndarray | None  # lookup: instance id -> semantic index (0 = unknown id)
    known_instances: np.ndarray | None  # lookup: instance id -> listed
    known_semantic: np.ndarray | None  # lookup: semantic index -> listed


class _Validator:
    def __init__(self, root: Path) -> None:
        self.root = root
        self.problems: list[str] = []
        self.models: dict[str, Any] = {}

    def run(self) -> list[str]:
        if not self.root.is_dir():
            return [f"{self.root}: not a folder"]
        for rel in MODELS:
            if rel != "graph.json" or (self.root / rel).exists():
                self.models[rel] = self._model(rel)
        self._check_manifest_files()
        frames = self._frames()
        self._check_cameras()
        self._check_ids()
        results = self._check_frames(frames)
        self._check_series_counts(frames)
        self._check_mask_ids(frames, results)
        self._check_depth_vs_poses(frames, results)
        self._check_relations()
        self._check_queries()
        return self.problems

    def add(self, rel: str, message: str) -> None:
        self.problems.append(f"{rel}: {message}")

    def _model(self, rel: str) -> Any:
        path = self.root / rel
        if not path.is_file():
            self.add(rel, "missing")
            return None
        try:
            data = decode_file(path)
            return MODELS[rel].model_validate(data)
        except (ValueError, OSError) as exc:
            message = describe_validation_error(exc) if isinstance(exc, ValidationError) else str(exc)
            self.add(rel, f"invalid {MODELS[rel].__name__}: {message}")
        return None

    # -- the manifest ------------------------------------------------------------------

    def _check_manifest_files(self) -> None:
        """Every listed file exists and decodes; series (`{frame:06d}`, `{entity_id}`, ...) and
        folders (`exports/<format>/`) are expanded. Native frame files are left to the frame pass."""
        manifest: DatasetManifest | None = self.models.get(MANIFEST)
        if manifest is None:
            return
        rels: list[str] = []
        for entry in manifest.files:
            if entry.path.endswith("/"):
                self._check_folder(entry.path)
            elif "{" in entry.path:
                rels += self._expand_series(entry.path, entry.count)
            elif entry.path not in self.models:
                rels.append(entry.path)
        self._decode_all(rels)

    def _expand_series(self, pattern: str, count: int) -> list[str]:
        """The files of a listed series, with a problem when their number is not `count`."""
        fields = {name for _, name, _, _ in string.Formatter().parse(pattern) if name}
        if fields == {"frame"}:
            frames = self._frames()
            if count != len(frames):
                self.add(MANIFEST, f"series {pattern} lists {count} files, the trajectory has {len(frames)}")
            native = pattern in FRAME_FILES.values()  # decoded once, in the frame pass
            return [] if native else [pattern.format(frame=f) for f in frames]
        entities = self._entities()
        if fields == {"entity_id"} and entities is not None:
            found = [pattern.format(entity_id=e) for e in entities]
        else:
            found = sorted(
                str(p.relative_to(self.root)) for p in self.root.glob(re.sub(r"\{[^}]*\}", "*", pattern))
            )
        if len(found) != count:
            self.add(MANIFEST, f"series {pattern} lists {count} files, the dataset has {len(found)}")
        return found

    def _check_folder(self, rel: str) -> None:
        folder = self.root / rel
        if not folder.is_dir():
            self.add(rel, f"missing folder (listed in {MANIFEST})")
        elif not any(p.is_file() for p in folder.rglob("*")):
            self.add(rel, "empty folder")

    def _decode_all(self, rels: list[str]) -> None:
        def check(rel: str) -> str | None:
            path = self.root / rel
            if not path.is_file():
                return f"{rel}: missing (listed in {MANIFEST})"
            try:
                decode_file(path)
            except (ValueError, OSError) as exc:
                return f"{rel}: does not decode: {exc}"
            return None

        self.problems.extend(p for p in _parallel(check, rels) if p)

    # -- cameras and id tables ---------------------------------------------------------

    @property
    def trajectory(self) -> Trajectory | None:
        return self.models.get(TRAJECTORY)

    def _frames(self) -> list[int]:
        if self.trajectory is not None:
            return [p.frame for p in self.trajectory.poses]
        manifest = self.models.get(MANIFEST)
        return list(range(manifest.frames)) if manifest else []

    def _check_cameras(self) -> None:
        intrinsics, trajectory, manifest = (
            self.models.get(INTRINSICS),
            self.trajectory,
            self.models.get(MANIFEST),
        )
        if intrinsics and trajectory and intrinsics != trajectory.intrinsics:
            self.add(INTRINSICS, f"differs from the intrinsics in {TRAJECTORY}")
        k = intrinsics or (trajectory.intrinsics if trajectory else None)
        if manifest and k and (manifest.width, manifest.height) != (k.width, k.height):
            self.add(
                MANIFEST,
                f"image size {manifest.width}x{manifest.height} but intrinsics say {k.width}x{k.height}",
            )
        if manifest and trajectory and manifest.frames != len(trajectory.poses):
            self.add(
                MANIFEST, f"frame count {manifest.frames} but {TRAJECTORY} has {len(trajectory.poses)} poses"
            )

    def _check_ids(self) -> None:
        table: InstanceTable | None = self.models.get(INSTANCES)
        classes: SemanticClasses | None = self.models.get(SEMANTIC_CLASSES)
        scene: SceneRecord | None = self.models.get("scene.json")
        if table and classes:
            names = {c.index: c.name for c in classes.classes}
            for e in table.instances:
                name = names.get(e.semantic_index, f"not in {SEMANTIC_CLASSES}")
                if name != e.semantic_class:
                    self.add(
                        INSTANCES,
                        f"instance {e.instance_id}: semantic index {e.semantic_index} is {name!r}, "
                        f"not {e.semantic_class!r}",
                    )
        if table and scene:
            entities = {e.id: e for e in (*scene.objects, *scene.humans)}
            for e in table.instances:
                entity = entities.get(e.entity_id)
                if entity is None:
                    self.add(
                        INSTANCES, f"instance {e.instance_id}: entity {e.entity_id} is not in scene.json"
                    )
                elif entity.instance_id != e.instance_id or entity.kind != e.kind:
                    self.add(
                        INSTANCES,
                        f"instance {e.instance_id}: scene.json gives {e.entity_id} instance id "
                        f"{entity.instance_id} ({entity.kind})",
                    )

    def _tables(self) -> _Tables:
        table: InstanceTable | None = self.models.get(INSTANCES)
        classes: SemanticClasses | None = self.models.get(SEMANTIC_CLASSES)
        k = self.models.get(INTRINSICS) or (self.trajectory.intrinsics if self.trajectory else None)
        sem = known = known_sem = None
        if table:
            sem, known = np.zeros(65536, np.uint16), np.zeros(65536, bool)
            known[0] = True
            for e in table.instances:
                sem[e.instance_id], known[e.instance_id] = e.semantic_index, True
        if classes:
            known_sem = np.zeros(65536, bool)
            known_sem[[c.index for c in classes.classes]] = True
        return _Tables(k, sem, known, known_sem)

    # -- frames ------------------------------------------------------------------------

    def _check_frames(self, frames: list[int]) -> dict[int, _FrameResult]:
        tables = self._tables()
        keep = {f for pair in self._depth_pairs(frames) for f in pair}
        results = _parallel(lambda f: _check_frame(self.root, f, tables, f in keep), frames)
        for result in results:
            self.problems.extend(result.problems)
        return dict(zip(frames, results, strict=True))

    def _check_series_counts(self, frames: list[int]) -> None:
        expected = {f"{f:06d}" for f in frames}
        for kind, pattern in FRAME_FILES.items():
            folder = self.root / Path(pattern).parent
            present = {p.stem for p in folder.glob(f"*{Path(pattern).suffix}")} if folder.is_dir() else set()
            if present == expected:
                continue
            message = (
                f"frame count disagrees: {len(present)} {kind} files, {len(frames)} poses in {TRAJECTORY}"
            )
            extra, missing = sorted(present - expected), sorted(expected - present)
            if extra:
                message += f"; files without a pose: {', '.join(extra[:5])}{' ...' if len(extra) > 5 else ''}"
            if missing:
                message += (
                    f"; poses without a file: {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"
                )
            self.add(str(Path(pattern).parent), message)

    def _check_mask_ids(self, frames: list[int], results: dict[int, _FrameResult]) -> None:
        table: InstanceTable | None = self.models.get(INSTANCES)
        scene: SceneRecord | None = self.models.get("scene.json")
        first_seen: dict[int, int] = {}
        for f in frames:
            for iid in results[f].instance_ids:
                first_seen.setdefault(iid, f)
        listed = {e.instance_id for e in table.instances} if table else None
        in_scene = {e.instance_id for e in (*scene.objects, *scene.humans)} if scene else None
        for iid, f in sorted(first_seen.items()):
            where = FRAME_FILES["instance"].format(frame=f)
            if listed is not None and iid not in listed:
                self.add(where, f"instance id {iid} is not in {INSTANCES}")
            if in_scene is not None and iid not in in_scene:
                self.add(where, f"instance id {iid} belongs to no entity in scene.json")

    # -- depth against the poses -------------------------------------------------------

    def _depth_pairs(self, frames: list[int]) -> list[tuple[int, int]]:
        """A few neighbouring pairs spread over the sequence (far-apart frames may share nothing)."""
        if len(frames) < 2 or self.trajectory is None:
            return []
        starts = np.unique(
            np.linspace(0, len(frames) - 2, min(DEPTH_PAIRS, len(frames) - 1)).round().astype(int)
        )
        return [(frames[i], frames[i + 1]) for i in starts]

    def _check_depth_vs_poses(self, frames: list[int], results: dict[int, _FrameResult]) -> None:
        if self.trajectory is None:
            return
        poses = dict(zip(frames, self.trajectory.matrices("opencv"), strict=True))
        k = self.trajectory.intrinsics
        for a, b in self._depth_pairs(frames):
            da, db = results[a].depth, results[b].depth
            if da is None or db is None or da.shape != (k.height, k.width) or db.shape != da.shape:
                continue
            error, shared, sampled = reprojection_error(da, db, poses[a], poses[b], k)
            if shared >= max(10, MIN_SHARED * sampled) and error > REPROJECTION_LIMIT_M:
                names = " and ".join(FRAME_FILES["depth"].format(frame=f) for f in (a, b))
                self.add(
                    names,
                    f"depth disagrees with the camera poses: reprojecting frame {a} into {b} gives a median "
                    f"|difference| of {error:.3f} m over {shared} pixels (limit {REPROJECTION_LIMIT_M} m)",
                )

    # -- ground truth ------------------------------------------------------------------

    def _entities(self) -> dict[str, Any] | None:
        scene: SceneRecord | None = self.models.get("scene.json")
        return {e.id: e for e in (*scene.objects, *scene.humans)} if scene else None

    def _check_relations(self) -> None:
        relations: RelationshipsFile | None = self.models.get(RELATIONSHIPS)
        if relations is None:
            return
        entities = self._entities()
        checked: dict[str, str | None] = {}
        for rel in relations.relationships:
            for role, entity_id in (("subject", rel.subject), ("object", rel.object)):
                if entities is not None and entity_id not in entities:
                    self.add(
                        RELATIONSHIPS,
                        f"relation {rel.subject} {rel.frame} {rel.object}: {role} {entity_id} "
                        "is not in scene.json",
                    )
                    continue
                if entity_id not in checked:
                    checked[entity_id] = self._point_cloud_problem(entity_id, entities)
                if checked[entity_id]:
                    self.add(
                        RELATIONSHIPS,
                        f"relation {rel.subject} {rel.frame} {rel.object}: {role} {entity_id} "
                        f"has no point cloud ({checked[entity_id]})",
                    )

    def _point_cloud_problem(self, entity_id: str, entities: dict[str, Any] | None) -> str | None:
        entity = entities.get(entity_id) if entities else None
        rel = (entity.point_cloud if entity is not None else None) or INSTANCE_CLOUD.format(
            entity_id=entity_id
        )
        path = self.root / rel
        if not path.is_file():
            return f"{rel} is missing"
        try:
            points = decode_file(path)
        except (ValueError, OSError) as exc:
            return f"{rel} does not decode: {exc}"
        return f"{rel} has no points" if len(points) == 0 else None

    def _check_queries(self) -> None:
        queries: QueriesFile | None = self.models.get(QUERIES)
        entities = self._entities()
        if queries is None or entities is None:
            return
        for query in queries.queries:
            for answer in query.answers:
                if answer not in entities:
                    self.add(QUERIES, f"query {query.id}: answer {answer} does not exist in scene.json")
                elif entities[answer].kind != "human":
                    self.add(QUERIES, f"query {query.id}: answer {answer} is not a human (it is an object)")


# -- one frame -------------------------------------------------------------------------------


def _check_frame(root: Path, frame: int, tables: _Tables, keep_depth: bool) -> _FrameResult:
    """Decode the frame's five files once and check each against the tables."""
    result = _FrameResult()
    images: dict[str, np.ndarray] = {}
    for kind, pattern in FRAME_FILES.items():
        rel = pattern.format(frame=frame)
        path = root / rel
        if not path.is_file():
            result.problems.append(f"{rel}: missing frame file (frame {frame} is in {TRAJECTORY})")
            continue
        try:
            images[kind] = decode_file(path) if kind != "depth" else decode_exr(path.read_bytes())
        except (ValueError, OSError) as exc:
            result.problems.append(f"{rel}: does not decode: {exc}")
            continue
        problem = _image_problem(kind, images[kind], tables.intrinsics)
        if problem:
            result.problems.append(f"{rel}: {problem}")
            del images[kind]
    _check_depth(frame, images, result)
    _check_masks(frame, images, tables, result)
    if keep_depth and "depth" in images:
        result.depth = images["depth"]
    return result


_EXPECTED = {
    "rgb": (np.uint8, 3),
    "depth": (np.float32, 2),
    "depth_mm": (np.uint16, 2),
    "instance": (np.uint16, 2),
    "semantic": (np.uint16, 2),
}


def _image_problem(kind: str, image: np.ndarray, k: CameraIntrinsics | None) -> str | None:
    dtype, ndim = _EXPECTED[kind]
    if image.dtype != dtype or image.ndim != ndim:
        return f"expected {np.dtype(dtype).name} with {ndim} dimensions, got {image.dtype.name} {image.shape}"
    if k is not None and image.shape[:2] != (k.height, k.width):
        return f"size {image.shape[1]}x{image.shape[0]} differs from the intrinsics' {k.width}x{k.height}"
    return None


def _check_depth(frame: int, images: dict[str, np.ndarray], result: _FrameResult) -> None:
    depth_rel = FRAME_FILES["depth"].format(frame=frame)
    depth = images.get("depth")
    if depth is None:
        return
    finite = np.isfinite(depth)
    if not finite.all():
        result.problems.append(f"{depth_rel}: {int((~finite).sum())} depth values are not finite")
        images.pop("depth")
        return
    low, high = float(depth.min()), float(depth.max())
    if low < 0 or high > MAX_DEPTH_M:
        result.problems.append(
            f"{depth_rel}: depth outside [0, {MAX_DEPTH_M:g}] m (min {low:.3f}, max {high:.3f})"
        )
    mm = images.get("depth_mm")
    if mm is not None:
        metric = depth * np.float32(1000.0)  # float32 resolves 0.01 mm up to 65 m
        if high > 65.535:  # beyond 65.535 m the PNG holds 0
            metric = np.where(metric <= 65535.5, metric, np.float32(0))
        diff = np.abs(mm.astype(np.float32) - metric)
        worst = float(diff.max())
        if worst > MM_TOLERANCE:
            result.problems.append(
                f"{FRAME_FILES['depth_mm'].format(frame=frame)}: disagrees with {depth_rel} by more than "
                f"1 mm at {int((diff > MM_TOLERANCE).sum())} pixels (max {worst:.1f} mm)"
            )


def _check_masks(frame: int, images: dict[str, np.ndarray], tables: _Tables, result: _FrameResult) -> None:
    instance, semantic = images.get("instance"), images.get("semantic")
    if instance is not None:
        result.instance_ids = set(np.flatnonzero(np.bincount(instance.ravel())).tolist()) - {0}
    if semantic is None:
        return
    sem_rel = FRAME_FILES["semantic"].format(frame=frame)
    values = np.flatnonzero(np.bincount(semantic.ravel()))
    if tables.known_semantic is not None:
        unknown = values[~tables.known_semantic[values]]
        if unknown.size:
            result.problems.append(f"{sem_rel}: values {unknown.tolist()[:10]} are not in {SEMANTIC_CLASSES}")
    if instance is not None and tables.instance_semantic is not None:
        mismatch = tables.instance_semantic[instance] != semantic
        if mismatch.any():  # rare: only now pay for excluding background and unlisted ids
            wrong = mismatch & (instance > 0) & tables.known_instances[instance]
            if wrong.any():
                ids = np.unique(instance[wrong]).tolist()
                result.problems.append(
                    f"{sem_rel}: {int(wrong.sum())} pixels disagree with the semantic class of their "
                    f"instance (instances {ids[:10]}, as {INSTANCES})"
                )


# -- geometry --------------------------------------------------------------------------------


def reprojection_error(
    depth_a: np.ndarray, depth_b: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray, k: CameraIntrinsics
) -> tuple[float, int, int]:
    """(median depth disagreement in m, pixels compared, pixels sampled), the worse of the two
    directions a->b and b->a (`one_way_error`)."""
    forward = one_way_error(depth_a, depth_b, pose_a, pose_b, k)
    backward = one_way_error(depth_b, depth_a, pose_b, pose_a, k)
    return max(forward, backward)


def one_way_error(
    depth_a: np.ndarray, depth_b: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray, k: CameraIntrinsics
) -> tuple[float, int, int]:
    """(median disagreement in m, pixels compared, pixels sampled) of frame a's depth moved into b.

    A regular grid of frame a's pixels is lifted with its depth, moved into frame b's camera
    and compared with the range of frame b's depth around the pixel it lands on (3x3, so that
    a coarse image's steep surfaces and edges are not read as errors). A point that lands
    behind what b sees is occluded there and not compared: frames far apart (a short sequence
    crossing a home) hide much of each other. A wrong pose or depth still shows, in this
    direction or the other, as surfaces one frame sees through."""
    h, w = depth_a.shape
    step = max(1, int(np.sqrt(h * w / REPROJECTION_SAMPLES)))
    v, u = np.mgrid[0:h:step, 0:w:step]
    z = depth_a[v, u].astype(np.float64)
    valid = z > 0
    u, v, z = u[valid], v[valid], z[valid]
    points = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z, np.ones_like(z)])
    in_b = np.linalg.inv(pose_b) @ pose_a @ points
    zb = in_b[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ub = np.rint(k.fx * in_b[0] / zb + k.cx)
        vb = np.rint(k.fy * in_b[1] / zb + k.cy)
    inside = (zb > 1e-6) & (ub >= 0) & (ub < w) & (vb >= 0) & (vb < h)
    rows, cols, predicted = vb[inside].astype(int), ub[inside].astype(int), zb[inside]
    window = _depth_windows(depth_b.astype(np.float64), rows, cols)  # (n, 9), 0 where unseen
    seen = window > 0
    lowest = np.where(seen, window, np.inf).min(1)
    highest = np.where(seen, window, -np.inf).max(1)
    compared = seen.any(1) & (predicted <= highest + OCCLUDED_M)
    if not compared.any():
        return 0.0, 0, int(valid.sum())
    gap = np.maximum(lowest - predicted, 0.0) + np.maximum(predicted - highest, 0.0)
    return float(np.median(gap[compared])), int(compared.sum()), int(valid.sum())


def _depth_windows(depth: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(n, 9) depths of the 3x3 neighbourhood of each (row, col), clipped at the image edge."""
    h, w = depth.shape
    offsets = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    r = np.clip(rows[:, None] + offsets[:, 0], 0, h - 1)
    c = np.clip(cols[:, None] + offsets[:, 1], 0, w - 1)
    return depth[r, c]


T = TypeVar("T")
R = TypeVar("R")


def _parallel(func: Callable[[T], R], items: list[T]) -> list[R]:
    """`[func(x) for x in items]`, in a thread pool when there are several."""
    if len(items) < 4:
        return [func(x) for x in items]
    with ThreadPoolExecutor(max_workers=min(16, os.cpu_count() or 1)) as pool:
        return list(pool.map(func, items))
