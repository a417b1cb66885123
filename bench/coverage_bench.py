"""Scenario coverage of a set of composed homes, optionally with co-visibility along the camera path.

Run:
  .venv/bin/python bench/coverage_bench.py --seeds 0 1 2 3 4 5 6 7 [--render]
  .venv/bin/python bench/coverage_bench.py --batch 8 --batch-seed 0 [--render]

`--seeds` composes the preset at those seeds with its config unchanged; `--batch` composes
`synth.batch.scene_plans.plan_batch(preset, N, seed)`, each scene with its own seed and config. With
`--render` each home's camera path (as `generate` plans it) is rendered, segmentation pass
only, to count remote relations whose subject and target never both show in one frame.
Prints per-scene lines, the summed `CoverageStats` and the targets it misses.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--preset", default="benchmark")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--seeds", type=int, nargs="+")
    group.add_argument("--batch", type=int, help="scenes of a plan_batch batch")
    parser.add_argument("--batch-seed", type=int, default=0)
    parser.add_argument("--render", action="store_true", help="measure co-visibility (seg pass)")
    parser.add_argument("--frames", type=int, help="override camera.frames")
    args = parser.parse_args()

    from s3dsg.errors import InputError
    from synth.checks.coverage import coverage_stats, scene_visibility
    from synth.config import load_config
    from synth.home.compose import compose

    config = load_config(args.preset)
    if args.frames:
        camera = config.camera.model_copy(update={"frames": args.frames})
        config = config.model_copy(update={"camera": camera})
    if args.batch:
        from synth.batch.scene_plans import plan_batch

        plans = [(p.seed, p.config) for p in plan_batch(config, args.batch, args.batch_seed)]
    else:
        plans = [(s, config) for s in (args.seeds or list(range(8)))]
    sources = []
    for seed, cfg in plans:
        start = time.perf_counter()
        scene = compose(cfg, seed)
        mid = time.perf_counter()
        visible = None
        if args.render:
            try:
                visible = scene_visibility(scene, cfg, seed)
            except InputError as exc:  # no camera path: the scene counts, unrendered
                print(f"seed {seed}: not rendered: {exc}")
        end = time.perf_counter()
        one = coverage_stats((scene.record, visible))
        scenarios = sorted({h.scenario for h in scene.record.humans})
        never = "" if one.never_covisible is None else f", never co-visible {one.never_covisible}"
        print(
            f"seed {seed}: {one.people} people, {one.relations} relations, remote {one.remote}{never};"
            f" compose {mid - start:.1f} s, render {end - mid:.1f} s; {', '.join(scenarios)}",
            flush=True,
        )
        sources.append((scene.record, visible))
    stats = coverage_stats(sources)
    print("\n".join(stats.lines()))
    missed = stats.shortfalls()
    print("targets: all met" if not missed else "targets missed: " + "; ".join(missed))


if __name__ == "__main__":
    main()
