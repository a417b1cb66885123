"""The whole dataset job (`s3dsg synth generate`): compose, plan the camera, render every frame,
then point clouds, queries, exports, a contact sheet and, last, the manifest.

Random streams, all derived from the run seed: the composer's own (`synth.home.compose`), the
trajectory `SeedSequence([seed, 1])`, the queries `[seed, 2]`, point clouds `[seed, 3, instance
id]`, contact-sheet colours `[seed, 4]`. Rendering draws nothing at random.

Frames are rendered on the main thread while two threads encode and write them, with at most
`MAX_QUEUED` frames waiting, so memory stays flat. A run resumes: frames whose five images and
head file all exist are skipped, and since a frame depends only on its number, the result equals an
uninterrupted run byte for byte.
"""

from __future__ import annotations

import itertools
import json
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from s3dsg.camera import CameraIntrinsics, Trajectory
from s3dsg.dataset import (
    FRAME_FILES,
    HEADS,
    INSTANCE_CLOUD,
    INSTANCES,
    INTRINSICS,
    MANIFEST,
    QUERIES,
    SCENE_CLOUD,
    SEMANTIC_CLASSES,
    TRAJECTORY,
    DatasetManifest,
    FileEntry,
    frame_path,
    heads_path,
)
from s3dsg.errors import InputError
from s3dsg.io import atomic_write_bytes, model_text, write_model
from s3dsg.scene import SceneRecord
from synth.config import SynthConfig
from synth.home.compose import ComposedScene
from synth.home.output import COMPOSE_FILES, config_document, write_composed

if TYPE_CHECKING:
    from synth.render.head_observations import HeadObserver
    from synth.render.renderer import FrameImages, FrameRenderer

TRAJECTORY_STREAM = 1
QUERIES_STREAM = 2
ENCODE_THREADS = 2
MAX_QUEUED = 4  # rendered frames waiting for the writer threads

Tick = Callable[[], None]
# `GenerateResult.paths` keys of the compose outputs (the others: intrinsics, trajectory,
# instances, semantic_classes, pointclouds, queries, contact_sheet, exports/<name>, manifest).
COMPOSE_KEYS = {
    "scene.usda": "scene",
    "scene.json": "record",
    "relationships.json": "relationships",
    "config.json": "config",
    "plan.png": "plan",
}


@dataclass
class GenerateResult:
    """What a run wrote and how long it took (seconds)."""

    out: Path
    frames: int  # frames in the dataset
    rendered: int  # frames this run rendered (the others were there already)
    complete: bool  # False when the run stopped early (`stop_after`): no clouds, no manifest
    paths: dict[str, Path] = field(default_factory=dict)  # short name -> path, see COMPOSE_KEYS
    timings: dict[str, float] = field(default_factory=dict)


# --- checks --------------------------------------------------------------------------------


def exporters_for(formats: list[str]) -> dict[str, Callable[[Path, Path], None]]:
    """The exporters of the requested formats, in order; InputError naming the known ones."""
    wanted = list(dict.fromkeys(formats))
    if not wanted:
        return {}
    from synth.exports import EXPORTERS

    unknown = [f for f in wanted if f not in EXPORTERS]
    if unknown:
        raise InputError(
            f"unknown export format {', '.join(map(repr, unknown))}; known: {', '.join(sorted(EXPORTERS))}"
        )
    return {name: EXPORTERS[name] for name in wanted}


def check_resumable(out: Path, config: SynthConfig, seed: int) -> None:
    """Refuse a folder that holds another run's output (another seed or config)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    path = out / "config.json"
    if not path.is_file():
        return
    try:
        found = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError(f"{path}: unreadable; this folder holds something else, use another --out") from None
    if found == config_document(config, seed):
        return
    what = f"seed {found.get('seed')}" if found.get("seed") != seed else "a different config"
    raise InputError(f"{out} holds a dataset made with {what}; use another --out or delete it to start over")


def check_same_render(out: Path, record: SceneRecord, trajectory: Trajectory) -> None:
    """Once frames were rendered into `out`, the scene and the camera path must not change."""
    if not (out / TRAJECTORY).is_file():
        return
    scene = out / "scene.json"
    if scene.is_file() and scene.read_text(encoding="utf-8") != model_text(record):
        raise InputError(f"{out}: rendered from another scene; use another --out or delete it to start over")
    if (out / TRAJECTORY).read_text(encoding="utf-8") != model_text(trajectory):
        raise InputError(f"{out}: rendered along another camera path; use another --out or delete it")


def frame_complete(out: Path, frame: int) -> bool:
    """All five images and the head file of a frame are there and not empty (writes are atomic)."""
    paths = [frame_path(out, kind, frame) for kind in FRAME_FILES]  # type: ignore[arg-type]
    for path in [*paths, heads_path(out, frame)]:
        try:
            if path.stat().st_size == 0:
                return False
        except FileNotFoundError:
            return False
    return True


# --- the scene -----------------------------------------------------------------------------


def stage_textures(stage: Path, geometry) -> dict[str, np.ndarray]:
    """The texture images a read-back stage's materials name, loaded from beside the stage."""
    from s3dsg.codecs import read_rgb
    from synth.render.pyrender_scene import texture_name

    textures = {}
    for parts in geometry.values():
        for part in parts:
            name = texture_name(part.material)
            if name is None or name in textures:
                continue
            try:
                textures[name] = read_rgb(stage.parent / part.material.texture)
            except ValueError:
                missing = f"{stage}: texture {part.material.texture} is missing or unreadable"
                raise InputError(missing) from None
    return textures


def scene_for(config: SynthConfig, seed: int, scene_path: Path | None) -> ComposedScene:
    """Compose the scene, or read an (edited) stage, whose faces then stay still."""
    if scene_path is None:
        from synth.home.compose import compose
        from synth.layout import InvalidDraw

        try:
            return compose(config, seed)
        except InvalidDraw as exc:
            raise InputError(f"cannot compose a valid home with this config: {exc}") from None
    from synth.usd.read import read_stage

    record, geometry = read_stage(Path(scene_path))
    return ComposedScene(record, geometry, stage_textures(Path(scene_path), geometry))


def plan_camera(record: SceneRecord, config: SynthConfig, seed: int) -> Trajectory:
    """The camera path, from its own stream of the run seed."""
    from synth.camera_path.trajectory import plan_trajectory
    from synth.layout import InvalidDraw

    rng = np.random.default_rng(np.random.SeedSequence([seed, TRAJECTORY_STREAM]))
    try:
        return plan_trajectory(record, config, rng)
    except InvalidDraw as exc:
        raise InputError(f"cannot plan a camera path with this config: {exc}") from None


def write_camera_and_ids(out: Path, record: SceneRecord, trajectory: Trajectory) -> dict[str, Path]:
    from synth.render.ids import id_tables

    instances, classes = id_tables(record)
    return {
        "intrinsics": write_model(out / INTRINSICS, trajectory.intrinsics),
        "trajectory": write_model(out / TRAJECTORY, trajectory),
        "instances": write_model(out / INSTANCES, instances),
        "semantic_classes": write_model(out / SEMANTIC_CLASSES, classes),
    }


# --- frames --------------------------------------------------------------------------------


def write_frame(
    out: Path,
    frame: int,
    images: FrameImages,
    heads: HeadObserver | None = None,
    camera_to_world: np.ndarray | None = None,
) -> float:
    """Encode and write one frame's five images and, given `heads` and the pose, its head file
    (written first, so the images, which `frame_complete` checks too, come last); returns the
    seconds it took."""
    from s3dsg.codecs import depth_to_mm, encode_exr, encode_jpeg, encode_png

    start = time.perf_counter()
    if heads is not None and camera_to_world is not None:
        observed = heads.observe(frame, camera_to_world, images.instance, images.depth)
        write_model(heads_path(out, frame), observed)
    encoded = {
        "depth": encode_exr({"Z": images.depth}),
        "depth_mm": encode_png(depth_to_mm(images.depth)),
        "instance": encode_png(images.instance),
        "semantic": encode_png(images.semantic),
        "rgb": encode_jpeg(images.rgb),
    }
    for kind, data in encoded.items():
        atomic_write_bytes(frame_path(out, kind, frame), data)  # type: ignore[arg-type]
    return time.perf_counter() - start


def render_frames(
    scene: ComposedScene,
    intrinsics: CameraIntrinsics,
    poses: list[tuple[int, np.ndarray]],
    out: Path,
    tick: Tick | None = None,
) -> dict[str, float]:
    """Render and write frames in this process: render here, encode and write on two threads."""
    from synth.render.head_observations import HeadObserver
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.renderer import FrameRenderer

    instances, _ = id_tables(scene.record)
    renderer = FrameRenderer(
        scene.record, scene.geometry, scene.textures, intrinsics, semantic_lookup(instances), scene.bodies
    )
    write_s = _render_and_write(renderer, poses, out, tick, HeadObserver(scene.record, intrinsics))
    return {
        "render_s": renderer.render_seconds,
        "faces_s": renderer.face_seconds,
        "encode_write_s": write_s,
    }


def _render_and_write(
    renderer: FrameRenderer,
    poses: list[tuple[int, np.ndarray]],
    out: Path,
    tick,
    heads: HeadObserver | None = None,
) -> float:
    """The frame loop; a bounded queue of frames waits for the writers. Returns writer seconds."""
    queued: deque[Future[float]] = deque()
    write_s = 0.0
    with ThreadPoolExecutor(ENCODE_THREADS, thread_name_prefix="encode") as pool:
        for frame, matrix in poses:
            images = renderer.render_frame(frame, matrix)
            queued.append(pool.submit(write_frame, out, frame, images, heads, matrix))
            while len(queued) > MAX_QUEUED or (queued and queued[0].done()):
                write_s += queued.popleft().result()
                if tick:
                    tick()
        while queued:
            write_s += queued.popleft().result()
            if tick:
                tick()
    return write_s


def _worker(scene: ComposedScene, intrinsics, poses, out: Path, messages) -> None:
    """One rendering process: its own renderer, its chunk of frames; reports over `messages`."""
    try:
        stats = render_frames(scene, intrinsics, poses, out, tick=lambda: messages.put(("frame", None)))
        messages.put(("done", stats))
    except BaseException:
        messages.put(("error", traceback.format_exc()))


def contiguous_chunks(items: list, n: int) -> list[list]:
    """`items` split into up to `n` contiguous, nearly equal runs (none empty)."""
    n = max(1, min(n, len(items)))
    bounds = np.linspace(0, len(items), n + 1).round().astype(int)
    return [items[a:b] for a, b in itertools.pairwise(bounds) if b > a]


def render_in_processes(
    scene: ComposedScene,
    intrinsics: CameraIntrinsics,
    poses: list[tuple[int, np.ndarray]],
    out: Path,
    workers: int,
    tick: Tick | None = None,
) -> dict[str, float]:
    """Render contiguous chunks of frames in `workers` spawned processes; stats summed."""
    import multiprocessing as mp
    import queue as queue_module

    ctx = mp.get_context("spawn")
    messages = ctx.Queue()
    chunks = contiguous_chunks(poses, workers)
    procs = [ctx.Process(target=_worker, args=(scene, intrinsics, c, out, messages)) for c in chunks]
    totals: dict[str, float] = {}
    try:
        for p in procs:
            p.start()
        done = 0
        while done < len(procs):
            try:
                kind, payload = messages.get(timeout=1.0)
            except queue_module.Empty:
                if any(p.exitcode not in (None, 0) for p in procs):
                    raise RuntimeError("a rendering process died") from None
                continue
            if kind == "frame" and tick:
                tick()
            elif kind == "done":
                done += 1
                for key, value in payload.items():
                    totals[key] = totals.get(key, 0.0) + value
            elif kind == "error":
                raise RuntimeError(f"a rendering process failed:\n{payload}")
        for p in procs:
            p.join()
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
                p.join()
    return totals


@contextmanager
def frame_progress(total: int, done: int, show: bool) -> Iterator[Tick | None]:
    """A rich progress bar (frames/s, ETA) on stderr; yields its tick, or None when hidden."""
    if not show:
        yield None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("rendering"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[fps]} frames/s"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task("frames", total=total, completed=done, fps="-")
        start, count = time.perf_counter(), 0

        def tick() -> None:
            nonlocal count
            count += 1
            fps = count / max(time.perf_counter() - start, 1e-9)
            bar.update(task, advance=1, fps=f"{fps:.2f}")

        yield tick


# --- after the frames ----------------------------------------------------------------------


def write_queries(out: Path, record: SceneRecord, seed: int) -> Path:
    from synth.home.ground_truth_queries import make_queries

    rng = np.random.default_rng(np.random.SeedSequence([seed, QUERIES_STREAM]))
    return write_model(out / QUERIES, make_queries(record, rng))


_FRAME_ENTRIES = {
    "rgb": ("rgb", "colour, 8-bit sRGB, JPEG quality 95", None, None),
    "depth": ("depth", "depth, one float32 channel `Z`", "metres", "along the camera's +z; 0 = no surface"),
    "depth_mm": ("depth", "depth, uint16", "millimetres", "0 = no surface or beyond 65.535 m"),
    "instance": ("instance_mask", "instance mask, uint16", None, "entity `instance_id`; 0 = none"),
    "semantic": (
        "semantic_mask",
        "semantic mask, uint16",
        None,
        "index into `ids/semantic_classes.json`; 0 = none",
    ),
}


def manifest_files(out: Path, record: SceneRecord, frames: int, formats: list[str]) -> list[FileEntry]:
    """Every file and per-frame series of the dataset, as docs/dataset-format.md lists them."""
    from synth.generation.contact_sheet import CONTACT_SHEET

    cloud = "binary PLY: x, y, z float32; red, green, blue uint8; instance uint16"
    entities = len(record.objects) + len(record.humans)
    textures = len(list((out / "textures").glob("*.png")))
    files = [
        FileEntry(path=MANIFEST, kind="manifest", meaning="DatasetManifest: every file of the dataset"),
        *(FileEntry(path=path, kind="compose", meaning=meaning) for path, meaning in COMPOSE_FILES.items()),
        FileEntry(path="textures/{name}.png", kind="texture", meaning="images the stage's materials use",
                  count=textures),
        FileEntry(path=INTRINSICS, kind="camera", meaning="CameraIntrinsics", units="pixels",
                  convention="OpenCV pinhole"),
        FileEntry(path=TRAJECTORY, kind="camera", meaning="Trajectory: one camera-to-world pose per frame",
                  units="metres", convention="world Z-up, OpenCV camera axes (x right, y down, z forward)"),
        *(
            FileEntry(path=FRAME_FILES[k], kind=kind, meaning=meaning, units=units, convention=conv,
                      count=frames)
            for k, (kind, meaning, units, conv) in _FRAME_ENTRIES.items()
        ),
        FileEntry(path=HEADS, kind="heads", meaning="HeadObservationsFile: oracle head observations of "
                  "the people whose head is in view (centre, rotation, head box, visible fraction)",
                  units="metres, pixels", convention="camera frame, OpenCV axes; head frame: x right, "
                  "y down, z = gaze", count=frames),
        FileEntry(path=INSTANCES, kind="ids", meaning="per instance id: entity id, class name, semantic "
                  "class, semantic index, kind (object/human)"),
        FileEntry(path=SEMANTIC_CLASSES, kind="ids", meaning="index, name and display colour of each "
                  "semantic class; index 0 is `none`"),
        FileEntry(path=SCENE_CLOUD, kind="pointcloud", meaning=f"ground-truth cloud of the scene ({cloud})",
                  units="metres", convention="world"),
        FileEntry(path=INSTANCE_CLOUD, kind="pointcloud", units="metres", convention="world",
                  meaning=f"one entity's ground-truth cloud ({cloud})", count=entities),
        FileEntry(path=QUERIES, kind="queries", meaning="QueriesFile: spatial, activity and functional "
                  "queries with one or two human answers"),
        *(FileEntry(path=f"exports/{name}/", kind="export", meaning=f"the dataset in {name}'s layout",
                    convention="see its README.md") for name in formats),
        FileEntry(path=CONTACT_SHEET, kind="preview", meaning="RGB, depth and instance thumbnails of a "
                  "few frames"),
    ]  # fmt: skip
    return files


def write_manifest(
    out: Path, record: SceneRecord, trajectory: Trajectory, seed: int, formats: list[str]
) -> Path:
    intr = trajectory.intrinsics
    manifest = DatasetManifest(
        scene_id=record.scene_id,
        seed=seed,
        frames=len(trajectory.poses),
        width=intr.width,
        height=intr.height,
        formats=formats,
        files=manifest_files(out, record, len(trajectory.poses), formats),
    )
    return write_model(out / MANIFEST, manifest)


def finish(
    out: Path, scene: ComposedScene, trajectory: Trajectory, seed: int, exporters: dict, timings: dict
) -> dict[str, Path]:
    """Point clouds (unless complete), queries, exports, the contact sheet, then the manifest."""
    from synth.generation.contact_sheet import CONTACT_SHEET, write_contact_sheet
    from synth.render.pointclouds import clouds_complete, write_pointclouds

    record = scene.record
    with _timed(timings, "pointclouds_s"):
        if not clouds_complete(out, record):
            write_pointclouds(out, record, scene.geometry, scene.textures, seed)
    with _timed(timings, "queries_s"):
        write_queries(out, record, seed)
    with _timed(timings, "exports_s"):
        for name, exporter in exporters.items():
            exporter(out, out / "exports" / name)
    with _timed(timings, "contact_sheet_s"):
        write_contact_sheet(out, [p.frame for p in trajectory.poses], seed)
    write_manifest(out, record, trajectory, seed, list(exporters))
    paths = {"pointclouds": out / SCENE_CLOUD, "queries": out / QUERIES, "contact_sheet": out / CONTACT_SHEET}
    paths |= {f"exports/{name}": out / "exports" / name for name in exporters}
    return paths | {"manifest": out / MANIFEST}


@contextmanager
def _timed(timings: dict[str, float], key: str) -> Iterator[None]:
    start = time.perf_counter()
    yield
    timings[key] = timings.get(key, 0.0) + time.perf_counter() - start


# --- the job -------------------------------------------------------------------------------


def generate(
    config: SynthConfig,
    seed: int,
    out: Path,
    formats: list[str],
    workers: int = 1,
    progress: bool = True,
    scene_path: Path | None = None,
    *,
    stop_after: int | None = None,
) -> GenerateResult:
    """Generate (or finish) the dataset of `config` and `seed` under `out`.

    `scene_path` renders an (edited) USD stage instead of composing. `stop_after` renders at
    most that many of the missing frames and stops before the later steps, leaving what an
    interrupted run leaves (tests use it)."""
    start = time.perf_counter()
    out = Path(out)
    if seed < 0:
        raise InputError("the seed must be a non-negative integer")
    if workers < 1:
        raise InputError("workers must be at least 1")
    exporters = exporters_for(formats)
    check_resumable(out, config, seed)
    timings: dict[str, float] = {}
    with _timed(timings, "compose_s"):
        scene = scene_for(config, seed, scene_path)
    trajectory = plan_camera(scene.record, config, seed)
    check_same_render(out, scene.record, trajectory)
    with _timed(timings, "write_scene_s"):
        composed = write_composed(out, scene, config, seed)
        paths = {COMPOSE_KEYS.get(name, name): path for name, path in composed.items()}
        paths |= write_camera_and_ids(out, scene.record, trajectory)
    poses = [(p.frame, p.matrix()) for p in trajectory.poses]
    missing = [(f, m) for f, m in poses if not frame_complete(out, f)]
    todo = missing if stop_after is None else missing[: max(0, stop_after)]
    with _timed(timings, "frames_s"), frame_progress(len(poses), len(poses) - len(missing), progress) as tick:
        if workers > 1 and len(todo) > 1:
            timings |= render_in_processes(scene, trajectory.intrinsics, todo, out, workers, tick)
        elif todo:
            timings |= render_frames(scene, trajectory.intrinsics, todo, out, tick)
    complete = len(todo) == len(missing)
    if complete:
        paths |= finish(out, scene, trajectory, seed, exporters, timings)
    timings["total_s"] = time.perf_counter() - start
    if todo:
        timings["per_frame_s"] = timings["frames_s"] / len(todo)
        timings["render_per_frame_s"] = timings.get("render_s", 0.0) / len(todo)
    return GenerateResult(out, len(poses), len(todo), complete, paths, timings)
