"""How long `s3dsg annotate aggregate` takes for nine annotators over a benchmark scene.

Composes one benchmark-preset home, has nine simulated annotators label it (noise 0.2), and
times reading the live labels from the database plus aggregating them, in this process and
as the whole CLI command (Python start-up and imports included). A dense case then has each
annotator label every (person, target) pair of the home, far more than a real session.

    .venv/bin/python bench/annotate_aggregate_bench.py [--seed 0] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def compose_home(out: Path, seed: int) -> Path:
    from s3dsg.io import write_model
    from synth.config import load_config
    from synth.home.compose import compose

    record = compose(load_config("benchmark"), seed).record
    write_model(out / "scene.json", record)
    write_model(out / "relationships.json", record.relationships_file())
    return out


def time_in_process(db: Path, repeats: int) -> list[float]:
    from annotate.analysis.aggregate import aggregate
    from annotate.db.store import LabelStore

    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        store = LabelStore(db)
        scene = store.scene_ids()[0]
        aggregate(store.all_labels(scene), {scene: store.scene_table(scene)})
        times.append(time.perf_counter() - start)
        store.close()
    return times


def time_cli(db: Path, out: Path, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        cmd = [sys.executable, "-m", "s3dsg", "annotate", "aggregate", "--db", str(db), "--out", str(out)]
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return times


def label_densely(db: Path, folder: Path, seed: int) -> int:
    """Every annotator labels every (person, target) pair with a random benchmark phrase."""
    from annotate.annotation_scene import load_scene
    from annotate.db.store import LabelStore
    from annotate.simulate import paraphrases

    store, scene = LabelStore(db), load_scene(folder, with_points=False)
    store.register_scene(scene)
    rng = np.random.Generator(np.random.PCG64(seed))
    frames = ["SIT", "SEE", "SPEAK", "LISTEN", "USE", "HOLD", "READ", "TOUCH"]
    names = [f"dense{i:02d}" for i in range(1, 10)]
    tokens = store.add_annotators(names)
    n = 0
    for name in names:
        who = store.authenticate(name, tokens[name])
        for person in scene.humans:
            for target in scene.targets:
                if target.id != person.id:
                    words = paraphrases(frames[int(rng.integers(len(frames)))])
                    store.add_label(
                        who, scene.scene_id, person.id, target.id, words[int(rng.integers(len(words)))]
                    )
                    n += 1
    return n


def cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").is_file() else []:
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.machine()


def summary(times: list[float]) -> str:
    return f"median {statistics.median(times) * 1000:.0f} ms, max {max(times) * 1000:.0f} ms"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    from annotate.annotation_scene import load_scene
    from annotate.db.store import LabelStore
    from annotate.simulate import simulate

    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs, Python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        folder = compose_home(tmp / "home", args.seed)
        db = tmp / "labels.db"
        report = simulate(LabelStore(db), load_scene(folder, with_points=False), seed=args.seed, noise=0.2)
        print(
            f"benchmark home seed {args.seed}: {report.relations} relations, {report.labels_written} labels"
        )
        print(f"  read + aggregate in process: {summary(time_in_process(db, args.repeats))}")
        print(f"  whole CLI command:           {summary(time_cli(db, tmp / 'r.json', args.repeats))}")
        dense_db = tmp / "dense.db"
        n = label_densely(dense_db, folder, args.seed)
        print(f"dense: 9 annotators x every (person, target) pair = {n} labels")
        print(f"  read + aggregate in process: {summary(time_in_process(dense_db, args.repeats))}")
        print(f"  whole CLI command:           {summary(time_cli(dense_db, tmp / 'r.json', args.repeats))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
