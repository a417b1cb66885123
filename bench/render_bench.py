"""Rendering benchmark: the whole generate job against the bare pyrender calls, and memory.

    .venv/bin/python bench/render_bench.py [--preset tiny] [--seed 2] [--frames 120]
        [--memory-frames 1000] [--workers 1]

1. bare: the same scene and camera path, only the two render passes per frame (colour, segmentation);
2. job: `synth.generation.generate.generate` at 640x480 into a temporary folder (everything: compose, frames,
   point clouds, queries, contact sheet, manifest); figures per frame and the ratio to (1);
3. memory: the job at 160x120 over `--memory-frames` frames, RSS after frame 100 and at the end;
4. labelers (`--labeler-frames N`, 0 skips): the job's frame stage over N frames at 640x480 with
   every labeler off (today's frame loop), every one but normals, and all (synth/labelers/), the
   scene composed once; per labeler its compute on the render thread (`label_<name>_s`); with
   `--repeats R`, R alternating rounds of bare calls and the three runs, medians reported;
5. with `--randomizer-costs`: the frame stage (render, sensor stage, encode, write) of one composed
   scene without randomizers, with each randomizer alone (its default parameters), with a sun
   always drawn (shadowed, the default, and unshadowed) and with all, per frame, and the sensor
   stage's own time per frame (it runs on the writer threads);
6. with `--sensor-costs DATASET`: only the per-frame randomizers (camera exposure, rgb_noise,
   depth_noise, all three) on a rendered dataset's frames and poses, on this thread: wall and
   this thread's CPU time per frame (the CPU time is what a loaded machine inflates least).
"""

from __future__ import annotations

import contextlib
import os
import platform
import tempfile
import time
from pathlib import Path

import click
import numpy as np


def rss_mib() -> float:
    """This process's resident set size (MiB)."""
    with open("/proc/self/status", encoding="ascii") as handle:
        for line in handle:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def machine() -> str:
    cpu = platform.processor() or "?"
    with contextlib.suppress(OSError), open("/proc/cpuinfo", encoding="ascii") as handle:
        cpu = next((ln.split(":", 1)[1].strip() for ln in handle if ln.startswith("model name")), cpu)
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def gl_renderer() -> str:
    from OpenGL.GL import GL_RENDERER, GL_VERSION, glGetString

    return f"{glGetString(GL_RENDERER).decode()} ({glGetString(GL_VERSION).decode()})"


def sized(config, width: int, height: int, frames: int):
    camera = config.camera.model_copy(update={"width": width, "height": height, "frames": frames})
    return config.model_copy(update={"camera": camera})


def bare_render(config, seed: int, scene=None) -> tuple[float, int, int]:
    """Seconds of bare render calls over the planned path (of `scene`, composed if None);
    frames; triangles."""
    from synth.generation.generate import plan_camera
    from synth.home.compose import compose
    from synth.render.ids import id_tables, semantic_lookup
    from synth.render.pyrender_scene import triangle_count
    from synth.render.renderer import FrameRenderer

    scene = scene if scene is not None else compose(config, seed)
    trajectory = plan_camera(scene.record, config, seed)
    instances, _ = id_tables(scene.record)
    renderer = FrameRenderer(
        scene.record, scene.geometry, scene.textures, trajectory.intrinsics, semantic_lookup(instances)
    )
    renderer.render(trajectory.poses[0].matrix())  # uploads meshes and compiles shaders
    renderer.render_seconds = 0.0
    for pose in trajectory.poses:
        renderer.render(pose.matrix())
    return renderer.render_seconds, len(trajectory.poses), triangle_count(renderer.scene)


def memory_run(config, seed: int, workers: int) -> dict[int, float]:
    """RSS (MiB) after 100 frames and after the last, over a whole job."""
    import synth.generation.generate as gen

    marks: dict[int, float] = {}
    frames = config.camera.frames

    @contextlib.contextmanager
    def measuring(total: int, done: int, show: bool):
        count = 0

        def tick() -> None:
            nonlocal count
            count += 1
            if count in (100, frames):
                marks[count] = rss_mib()

        yield tick

    original = gen.frame_progress
    gen.frame_progress = measuring
    try:
        with tempfile.TemporaryDirectory() as tmp:
            gen.generate(config, seed, Path(tmp), formats=[], workers=workers, progress=False)
    finally:
        gen.frame_progress = original
    return marks


def labeler_costs(config, seed: int, repeats: int = 1) -> None:
    """Frame stage per frame with the labelers off, all but normals, and all, against the bare
    render calls; one composed scene. With `repeats` > 1 the four runs alternate that many
    rounds and each figure is the median over the rounds, each run's ratio taken to the bare
    calls of its own round (this machine's speed drifts by 20-50% over minutes)."""
    import statistics

    import synth.generation.generate as gen
    from synth.home.compose import compose
    from synth.labelers import LABELERS

    scene = compose(config, seed)
    n = config.camera.frames
    runs = {
        "off": dict.fromkeys(LABELERS, False),
        "all but normals": {name: name != "normals" for name in LABELERS},
        "all": dict.fromkeys(LABELERS, True),
    }
    bare: list[float] = []
    stats: dict[str, list[dict[str, float]]] = {name: [] for name in runs}
    original = gen.scene_for
    gen.scene_for = lambda *args: scene
    try:
        for _ in range(repeats):
            bare.append(bare_render(config, seed, scene)[0])
            for name, switches in runs.items():
                cfg = config.model_copy(update={"labelers": config.labelers.model_copy(update=switches)})
                with tempfile.TemporaryDirectory() as tmp:
                    t = gen.generate(cfg, seed, Path(tmp), formats=[], progress=False).timings
                stats[name].append({**t, "ratio": t["frames_s"] / bare[-1]})
    finally:
        gen.scene_for = original

    def ms(name: str, key: str) -> float:
        return statistics.median(t.get(key, 0.0) for t in stats[name]) / n * 1000

    print(f"  bare render calls: {statistics.median(bare) / n * 1000:.0f} ms/frame "
          f"(rounds: {', '.join(f'{b / n * 1000:.0f}' for b in bare)})")  # fmt: skip
    for name in runs:
        ratios = [t["ratio"] for t in stats[name]]
        extra = "".join(
            f", {k[6:-2]} {ms(name, k):.0f} ms" for k in sorted(stats[name][0]) if k.startswith("label_")
        )
        print(
            f"  labelers {name}: frame stage {ms(name, 'frames_s'):.0f} ms/frame, "
            f"{statistics.median(ratios):.2f}x the bare calls "
            f"(rounds: {', '.join(f'{r:.2f}' for r in ratios)}); "
            f"faces {ms(name, 'faces_s'):.0f} ms, render calls {ms(name, 'render_s'):.0f} ms, "
            f"encode+write {ms(name, 'encode_write_s'):.0f} ms{extra}"
        )


def frame_costs(config, seed: int) -> None:
    """Frame-stage ms/frame without randomizers, with each alone and with all (one composed scene)."""
    from synth.generation.frames import render_frames
    from synth.generation.generate import plan_camera
    from synth.home.compose import compose
    from synth.randomizers import RANDOMIZERS, frame_sensor, randomize_camera, randomize_scene

    composed = compose(config, seed)
    variants = (
        [("none", [])]
        + [(k, [{"kind": k}]) for k in RANDOMIZERS]
        # The default lighting draws a sun on half the scenes: these two always have one.
        + [("sun", [{"kind": "lighting", "sun_probability": 1.0}])]
        + [("sun_no_shadow", [{"kind": "lighting", "sun_probability": 1.0, "sun_shadows": False}])]
        + [("all", [{"kind": k} for k in RANDOMIZERS])]
    )
    baseline = None
    print(f"randomizer costs: {config.camera.frames} frames at {config.camera.width}x{config.camera.height}")
    for name, entries in variants:
        cfg = type(config).model_validate({**config.model_dump(mode="json"), "randomizers": entries})
        scene, draws = randomize_scene(cfg.randomizers, composed, seed)
        camera, camera_draws = randomize_camera(cfg.randomizers, cfg.camera, seed)
        trajectory = plan_camera(scene.record, cfg.model_copy(update={"camera": camera}), seed)
        sensor = frame_sensor(cfg.randomizers, seed, trajectory, draws | camera_draws)
        sensor_s = [0.0]  # both writer threads add to it
        if sensor is not None:
            sensor.apply = _timed(sensor.apply, sensor_s)
        poses = [(p.frame, p.matrix()) for p in trajectory.poses]
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            stats = render_frames(scene, trajectory.intrinsics, poses, Path(tmp), sensor=sensor)
            wall = (time.perf_counter() - start) / len(poses) * 1000
        baseline = wall if baseline is None else baseline
        render_ms, sensor_ms = stats["render_s"] / len(poses) * 1000, sensor_s[0] / len(poses) * 1000
        print(
            f"  {name:12s} frame stage {wall:6.0f} ms/frame ({wall - baseline:+5.0f} vs none), "
            f"render calls {render_ms:4.0f} ms, sensor stage {sensor_ms:4.0f} ms"
        )


def per_frame_costs(root: Path, seed: int) -> None:
    """ms per frame of each per-frame randomizer on a dataset's exact frames, one thread."""
    from s3dsg.camera import Trajectory
    from s3dsg.codecs import read_depth, read_rgb
    from s3dsg.dataset import TRAJECTORY, frame_path
    from s3dsg.io import read_model
    from synth.randomizers import FrameSensor
    from synth.randomizers.camera import CameraRandomizer
    from synth.randomizers.depth_noise import DepthNoise
    from synth.randomizers.rgb_noise import RgbNoise
    from synth.render.renderer import FrameImages

    trajectory = read_model(root / TRAJECTORY, Trajectory)
    poses = trajectory.matrices("opencv")
    frames = []
    for p in trajectory.poses:
        depth = np.asarray(read_depth(frame_path(root, "depth", p.frame)), dtype=np.float32)
        instance = np.zeros(depth.shape, dtype=np.uint16)
        frames.append(FrameImages(read_rgb(frame_path(root, "rgb", p.frame)), depth, instance, instance))
    k = trajectory.intrinsics
    print(f"sensor costs: {root}, {len(frames)} frames at {k.width}x{k.height}")
    camera = CameraRandomizer()
    variants = {
        "camera (exposure)": [camera],
        "rgb_noise": [RgbNoise()],
        "depth_noise": [DepthNoise()],
        "all three": [camera, RgbNoise(), DepthNoise()],
    }
    draws = {"camera": {"exposure_ev": 0.5}}
    for name, randomizers in variants.items():
        sensor = FrameSensor(randomizers, seed, trajectory, draws)
        wall, cpu = time.perf_counter(), time.thread_time()
        for p, matrix, images in zip(trajectory.poses, poses, frames, strict=True):
            sensor.apply(p.frame, images, matrix)
        wall, cpu = time.perf_counter() - wall, time.thread_time() - cpu
        n = len(frames)
        print(f"  {name:18s} {wall / n * 1000:6.1f} ms/frame wall, {cpu / n * 1000:6.1f} ms/frame CPU")


def _timed(apply, total: list[float]):
    def timed(*args):
        start = time.perf_counter()
        out = apply(*args)
        total[0] += time.perf_counter() - start
        return out

    return timed


@click.command()
@click.option("--preset", default="tiny", show_default=True)
@click.option("--seed", default=2, show_default=True, type=int)
@click.option("--frames", default=120, show_default=True, type=int, help="frames of the 640x480 runs")
@click.option("--memory-frames", default=1000, show_default=True, type=int, help="0 skips the memory run")
@click.option("--workers", default=1, show_default=True, type=int)
@click.option("--labeler-frames", default=0, show_default=True, type=int, help="0 skips the labeler runs")
@click.option("--labelers-only", is_flag=True, help="only the labeler runs")
@click.option("--repeats", default=1, show_default=True, type=int, help="rounds of the labeler runs")
@click.option(
    "--randomizer-costs", is_flag=True, help="only the frame stage with and without each randomizer"
)
@click.option(
    "--sensor-costs",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    help="only the per-frame randomizers on this dataset's frames",
)
def main(
    preset: str,
    seed: int,
    frames: int,
    memory_frames: int,
    workers: int,
    labeler_frames: int,
    labelers_only: bool,
    repeats: int,
    randomizer_costs: bool,
    sensor_costs: Path | None,
) -> None:
    from synth.config import load_config
    from synth.generation.generate import generate

    if sensor_costs is not None:
        print(f"machine: {machine()}")
        per_frame_costs(sensor_costs, seed)
        return
    base = load_config(preset)
    if labeler_frames:
        print(f"machine: {machine()}")
        print(f"labelers: {preset} seed {seed}, {labeler_frames} frames at 640x480")
        labeler_costs(sized(base, 640, 480, labeler_frames), seed, repeats)
        if labelers_only:
            return
    config = sized(base, 640, 480, frames)
    if randomizer_costs:
        print(f"machine: {machine()}")
        frame_costs(config, seed)
        return
    bare_s, n, triangles = bare_render(config, seed)
    print(f"machine: {machine()}")
    print(f"GL: {gl_renderer()}")
    print(f"scene: {preset} seed {seed}, {triangles} triangles, {n} frames at 640x480")
    print(f"bare render calls: {bare_s / n * 1000:.0f} ms/frame (colour + segmentation pass)")

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = generate(config, seed, Path(tmp), formats=[], workers=workers, progress=False)
        total = time.perf_counter() - start
    t = result.timings
    print(f"job ({workers} worker(s)): {total:.1f} s, {n / total:.2f} frames/s overall")
    ms = {k: t.get(k, 0.0) / n * 1000 for k in ("render_s", "faces_s", "encode_write_s")}
    print(
        f"  frame stage {t['frames_s']:.1f} s = {t['per_frame_s'] * 1000:.0f} ms/frame "
        f"({n / t['frames_s']:.2f} frames/s); in it: render calls {ms['render_s']:.0f} ms, "
        f"faces {ms['faces_s']:.0f} ms, encode+write {ms['encode_write_s']:.0f} ms on the writer threads"
    )
    fixed = {k: round(v, 1) for k, v in t.items() if k.endswith("_s") and k not in ("frames_s", "render_s")}
    print(f"  other steps (s): {fixed}")
    print(f"ratio, frame stage per frame / bare render: {t['frames_s'] / bare_s:.2f}")
    print(f"ratio, whole job per frame / bare render:   {total / bare_s:.2f}")

    if memory_frames:
        marks = memory_run(sized(base, 160, 120, memory_frames), seed, 1)  # RSS of this process
        figures = ", ".join(f"after frame {k}: {v:.0f} MiB" for k, v in sorted(marks.items()))
        print(f"memory over {memory_frames} frames at 160x120 (RSS): {figures}")
    print(f"numpy {np.__version__}")


if __name__ == "__main__":
    main()
