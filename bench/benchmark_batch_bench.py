"""Wall time of a `synth benchmark` batch with each executor, and Ray's overhead per scene.

    .venv/bin/python bench/benchmark_batch_bench.py --scenes 8 --frames 10 --workers 2 \
        --executors local ray --out /tmp/bb [--json /tmp/bb/timing.json]

Each executor makes the same batch into its own fresh folder (`OUT/<executor>`), so nothing
is skipped. Printed per executor: the batch's wall time, the part spent running scenes,
the summary, Ray's start-up and shut-down, and the mean time a scene spent inside its
worker. Ray's overhead per scene is (wall time with ray - with local) / scenes: both run
`workers` scenes at once in long-lived processes, so the difference is what Ray adds
(scheduling, object transfer, its own processes), start-up included. Scenes that fail
(a path that cannot be planned) fail alike under both executors: the batch is still timed,
without its summary.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import statistics
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="benchmark")
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=None, help="frames per scene (default: the preset's)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executors", nargs="*", default=["local", "ray"])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--ray-tasks", type=int, default=0, help="also time this many no-op Ray tasks")
    args = parser.parse_args()

    from s3dsg.errors import InputError
    from synth.batch.runner import run_benchmark, with_frames
    from synth.config import load_config

    config = with_frames(load_config(args.preset), args.frames)
    figures: dict[str, dict[str, float]] = {}
    for name in args.executors:
        out = args.out / name
        shutil.rmtree(out, ignore_errors=True)
        outcomes = []
        start = time.perf_counter()
        try:
            result = run_benchmark(config, args.scenes, args.seed, out, executor=name, workers=args.workers,
                                   report=lambda o, *_, got=outcomes, ex=name: _log(ex, o, got))  # fmt: skip
            timings, failed = result.timings, ""
        except InputError as exc:  # failed scenes: the same ones with either executor, so still comparable
            timings, failed = {}, str(exc)
        wall = time.perf_counter() - start
        inside = [o.seconds for o in outcomes]
        figures[name] = {
            "wall_s": wall,
            **timings,
            "scene_mean_s": statistics.mean(inside),
            "scene_sum_s": sum(inside),
            "frames_rendered": float(sum(o.rendered for o in outcomes)),
            "scenes_failed": float(sum(bool(o.error) for o in outcomes)),
        }
        print(f"{name}: " + ", ".join(f"{k} {v:.2f}" for k, v in figures[name].items()), flush=True)
        if failed:
            print(f"{name}: {failed}", flush=True)
    if "local" in figures and "ray" in figures:
        # wall time, not scenes_s: a batch with failed scenes raises before its timings come back
        overhead = (figures["ray"]["wall_s"] - figures["local"]["wall_s"]) / args.scenes
        figures["ray_overhead_per_scene_s"] = {"value": overhead}
        print(f"ray overhead per scene: {overhead:.2f} s (start-up included)")
    if args.ray_tasks:
        figures["ray_noop"] = ray_noop(config, args.ray_tasks, args.workers)
        print("ray no-op tasks: " + ", ".join(f"{k} {v:.3f}" for k, v in figures["ray_noop"].items()))
    meta = {"scenes": args.scenes, "frames": config.camera.frames, "workers": args.workers,
            "preset": args.preset, "machine": platform.processor() or platform.machine()}  # fmt: skip
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"meta": meta, "figures": figures}, indent=2) + "\n"
        args.json.write_text(text, encoding="utf-8")


def _log(executor: str, outcome, outcomes: list) -> None:
    """Keep the outcome and print it, so an interrupted long run still tells what it did."""
    outcomes.append(outcome)
    what = outcome.error.splitlines()[0] if outcome.error else f"{outcome.rendered} frames"
    print(f"  {executor} {outcome.name}: {outcome.seconds:.1f} s in its worker, {what}", flush=True)


def _noop(job) -> int:
    return job.index


def ray_noop(config, tasks: int, workers: int) -> dict[str, float]:
    """Ray's own cost, free of rendering noise: start-up, a round of no-op tasks that take a
    scene's job (the first wave starts the worker processes) and shut-down."""
    import ray

    from synth.batch.executors.base import SceneJob

    out = Path("/nonexistent")
    jobs = [SceneJob(index=i, name=f"s{i}", seed=i, config=config, out=out) for i in range(tasks)]
    start = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False)
    init = time.perf_counter() - start
    task = ray.remote(num_cpus=1, max_retries=3)(_noop)
    start = time.perf_counter()
    ray.get([task.remote(j) for j in jobs])
    first = time.perf_counter() - start
    start = time.perf_counter()
    ray.get([task.remote(j) for j in jobs])
    warm = time.perf_counter() - start
    start = time.perf_counter()
    ray.shutdown()
    return {"init_s": init, "first_round_per_task_s": first / tasks, "warm_per_task_s": warm / tasks,
            "shutdown_s": time.perf_counter() - start}  # fmt: skip


if __name__ == "__main__":
    main()
