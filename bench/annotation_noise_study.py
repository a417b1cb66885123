"""How annotator noise and the agreement threshold trade precision for recall.

Nine simulated annotators (`annotate.simulate`) label composed homes (or the dataset folders
given) at noise 0, 0.05, ..., 0.5, a few seeds each; their labels are aggregated at 4, 5 and 6
of 9, and the kept relations are scored against the ground truth on (subject, frame, object),
pooled over scenes and seeds. Prints a table and saves a plot.

Run: .venv/bin/python bench/annotation_noise_study.py [DATASET ...] [--scenes 3] [--seeds 3]
     [--out annotation_noise_study.png]
Label databases live in a temporary folder and are removed afterwards.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

NOISE_LEVELS = tuple(round(0.05 * i, 2) for i in range(11))
THRESHOLDS = (4, 5, 6)
ANNOTATORS = 9

Key = tuple[str, str, str, str]  # (scene, subject, frame, object)


@dataclass
class Counts:
    """Kept, true and correctly kept relations, summed over scenes (and seeds)."""

    hits: int = 0
    kept: int = 0
    truth: int = 0

    def __iadd__(self, other: Counts) -> Counts:
        self.hits += other.hits
        self.kept += other.kept
        self.truth += other.truth
        return self

    @property
    def precision(self) -> float:
        return self.hits / self.kept if self.kept else float("nan")

    @property
    def recall(self) -> float:
        return self.hits / self.truth if self.truth else float("nan")


# --- scenes ----------------------------------------------------------------------------------


def compose_scenes(out: Path, n: int, preset: str) -> list[Path]:
    """`n` composed homes (seeds 0, 1, ...), each a folder with scene.json and relationships.json."""
    from s3dsg.io import write_model
    from synth.config import load_config
    from synth.home.compose import compose
    from synth.layout import InvalidDraw

    config, folders, seed = load_config(preset), [], 0
    while len(folders) < n:
        try:
            record = compose(config, seed).record
        except InvalidDraw:  # a seed whose home does not fit: take the next one, as a batch would
            seed += 1
            continue
        folder = out / f"{preset}_seed{seed}"
        # the study needs only the record and its relations, not the USD stage or the plan
        write_model(folder / "scene.json", record)
        write_model(folder / "relationships.json", record.relationships_file())
        folders.append(folder)
        seed += 1
    return folders


# --- one run: a noise level and a seed, every scene --------------------------------------------


def run_one(folders: list[Path], noise: float, seed: int, db: Path) -> dict[int, Counts]:
    """Simulate and aggregate every scene in one database; counts per threshold."""
    from annotate.analysis.aggregate import aggregate
    from annotate.annotation_scene import load_scene
    from annotate.db.store import LabelStore
    from annotate.simulate import simulate

    scenes = [load_scene(f, with_points=False) for f in folders]
    store = LabelStore(db)
    for i, scene in enumerate(scenes):
        simulate(store, scene, annotators=ANNOTATORS, seed=1000 * seed + i, noise=noise)
    labels, tables = store.all_labels(), {s.scene_id: s.table() for s in scenes}
    truth = {(s.scene_id, r.subject, r.frame, r.object) for s in scenes for r in s.ground_truth or []}
    counts = {}
    for k in THRESHOLDS:
        files = aggregate(labels, tables, min_agree=k).files
        kept = {(sid, r.subject, r.frame, r.object) for sid, f in files.items() for r in f.relationships}
        counts[k] = Counts(len(kept & truth), len(kept), len(truth))
    store.close()
    return counts


def run_study(folders: list[Path], seeds: int, workers: int, tmp: Path) -> dict[float, dict[int, Counts]]:
    """Counts per noise level and threshold, pooled over seeds."""
    tasks = [(noise, seed) for noise in NOISE_LEVELS for seed in range(seeds)]
    dbs = [tmp / f"labels_{noise:.2f}_{seed}.db" for noise, seed in tasks]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = pool.map(run_one, [folders] * len(tasks), [n for n, _ in tasks], [s for _, s in tasks], dbs)
        pooled = {noise: {k: Counts() for k in THRESHOLDS} for noise in NOISE_LEVELS}
        for (noise, _), counts in zip(tasks, results, strict=True):
            for k, c in counts.items():
                pooled[noise][k] += c
    return pooled


# --- output ----------------------------------------------------------------------------------


def table(pooled: dict[float, dict[int, Counts]]) -> str:
    head = "noise  " + "  ".join(f"P@{k}of{ANNOTATORS}  R@{k}of{ANNOTATORS}" for k in THRESHOLDS)
    lines = [head, "-" * len(head)]
    for noise, by_k in pooled.items():
        cells = "  ".join(f"{by_k[k].precision:7.3f}  {by_k[k].recall:7.3f}" for k in THRESHOLDS)
        lines.append(f"{noise:5.2f}  {cells}")
    return "\n".join(lines)


def plot(pooled: dict[float, dict[int, Counts]], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    noises = list(pooled)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, metric in zip(axes, ("precision", "recall"), strict=True):
        for k in THRESHOLDS:
            ax.plot(noises, [getattr(pooled[n][k], metric) for n in noises], marker="o", label=f"{k} of 9")
        ax.set(xlabel="noise p (per relation and annotator)", title=metric, ylim=(0, 1.02))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("against the ground truth")
    axes[1].legend(title="kept when at least")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("datasets", nargs="*", type=Path, help="dataset folders (default: compose homes)")
    parser.add_argument("--out", type=Path, default=Path("annotation_noise_study.png"), help="plot PNG")
    parser.add_argument("--scenes", type=int, default=3, help="homes to compose when no folders are given")
    parser.add_argument("--seeds", type=int, default=3, help="simulation seeds per noise level")
    parser.add_argument("--preset", default="benchmark", help="compose preset")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="processes")
    args = parser.parse_args(argv)
    if args.scenes < 1 or args.seeds < 1 or args.workers < 1:
        parser.error("--scenes, --seeds and --workers must be at least 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="annotation_noise_study_") as tmp:
        tmp = Path(tmp)
        folders = args.datasets or compose_scenes(tmp / "scenes", args.scenes, args.preset)
        composed = time.perf_counter()
        pooled = run_study(folders, args.seeds, args.workers, tmp)
    n_truth = pooled[0.0][THRESHOLDS[0]].truth // args.seeds
    title = (
        f"{ANNOTATORS} simulated annotators, {len(folders)} scenes ({n_truth} relations), {args.seeds} seeds"
    )
    print(title)
    print(table(pooled))
    plot(pooled, args.out, title)
    end = time.perf_counter()
    print(f"scenes in {composed - start:.1f} s, study in {end - composed:.1f} s; plot: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
