"""What a change costs the generator: `s3dsg synth generate` run from two checkouts of this
repository (before and after), taking turns on the same seeds, one at a time, and the job's
own stage timings compared: compose, the frame stage per frame (render, labels, encode and
write) and the render alone per frame.

    .venv/bin/python bench/stage_cost_bench.py BEFORE_TREE AFTER_TREE [--preset benchmark]
        [--seeds 3 11] [--frames 30] [--rounds 2]

Each tree runs with PYTHONPATH set to it and this interpreter, so both use the same packages.
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import click

TIMES = ("compose_s", "per_frame_s", "render_per_frame_s", "frames_s")
LAUNCH = "import sys; from s3dsg.cli import main; sys.argv[0] = 's3dsg'; sys.exit(main())"


def run(tree: Path, preset: str, seed: int, frames: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        args = ["synth", "generate", "--preset", preset, "--seed", str(seed), "--frames", str(frames)]
        args += ["--out", str(Path(tmp) / "ds"), "--no-progress"]
        env = {**os.environ, "PYTHONPATH": str(tree)}
        done = subprocess.run(
            [sys.executable, "-c", LAUNCH, *args], env=env, capture_output=True, text=True, cwd=tree
        )
        if done.returncode:
            raise SystemExit(f"{tree}: generate failed: {done.stderr[-500:]}")
    found = dict(re.findall(r"time (\w+)\s+([\d.]+) s", done.stdout + done.stderr))
    return {k: float(found[k]) for k in TIMES}


@click.command()
@click.argument("before", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("after", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--preset", default="benchmark", show_default=True)
@click.option("--seeds", default="3,11", show_default=True, help="comma-separated")
@click.option("--frames", default=30, show_default=True, type=int)
@click.option("--rounds", default=2, show_default=True, type=int)
def main(before: Path, after: Path, preset: str, seeds: str, frames: int, rounds: int) -> None:
    results: dict[str, dict[str, list[float]]] = {
        "before": {k: [] for k in TIMES},
        "after": {k: [] for k in TIMES},
    }
    for _ in range(rounds):
        for seed in (int(s) for s in seeds.split(",")):
            for name, tree in (("before", before), ("after", after)):
                times = run(tree, preset, seed, frames)
                for k, v in times.items():
                    results[name][k].append(v)
                print(
                    f"seed {seed} {name}: " + ", ".join(f"{k} {v:.2f}" for k, v in times.items()), flush=True
                )
    for k in TIMES:
        b, a = statistics.median(results["before"][k]), statistics.median(results["after"][k])
        print(f"{k}: before {b:.3f}, after {a:.3f} (median), after / before {a / b:.2f}")


if __name__ == "__main__":
    main()
