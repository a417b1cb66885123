"""Socially aware navigation in benchmark homes: planning time and what the social path costs.

Run: .venv/bin/python bench/navigation_bench.py [--homes 3] [--pairs 20] [--across 5] [--seed 0]
     [--batches N] [--scenes DIR] [--json out.json]

Composes benchmark homes (`synth.home.compose.compose(load_config('benchmark'), seed)` for seeds
0, 1, 2, ..., no rendering) and keeps the first `--homes` with a conversation (a
person-to-person SPEAK, LISTEN or INTERACT edge). In each it plans both paths with the
default NavigationConfig on the ground-truth graph and the scene's occupancy, for `--pairs`
random start/goal pairs (free cells of the largest free region, at least 3 m apart) and
`--across` pairs placed on opposite sides of a conversation (0.8 to 3 m from its midpoint).
Prints one row per pair and a summary: time to the first solution and to the reported one,
and the social path's extra length against the social cost it avoids.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

CONVERSATION = {"SPEAK", "LISTEN", "INTERACT"}


def conversation_homes(count: int, cache: Path | None):
    """(seed, record) of the first `count` benchmark homes with a person-to-person conversation.

    With `cache`, each composed record is kept there as scene_<seed>.json and read back on
    the next run, so runs with other settings plan in the very same homes.
    """
    from s3dsg.io import read_model, write_model
    from s3dsg.scene import SceneRecord
    from synth.config import load_config
    from synth.home.compose import compose

    config = load_config("benchmark")
    seed = 0
    while count:
        t0 = time.perf_counter()
        kept = cache / f"scene_{seed}.json" if cache else None
        if kept and kept.is_file():
            record, how = read_model(kept, SceneRecord), "read"
        else:
            record, how = compose(config, seed).record, "composed"
            if kept:
                write_model(kept, record)
        humans = {h.id for h in record.humans}
        talks = [r for r in record.relationships if r.frame in CONVERSATION and r.object in humans]
        print(
            f"home seed {seed}: {how} in {time.perf_counter() - t0:.1f} s, {len(record.humans)} people, "
            f"{len(talks)} conversation edges{'' if talks else ' (skipped)'}"
        )
        if talks:
            count -= 1
            yield seed, record
        seed += 1


def free_region(grid) -> np.ndarray:
    """Cell-centre coordinates (N, 2) of the largest 8-connected free region."""
    from scipy import ndimage

    labels, _ = ndimage.label(~grid.inflated, structure=np.ones((3, 3), bool))
    sizes = np.bincount(labels.ravel())[1:]
    i, j = np.nonzero(labels == 1 + int(np.argmax(sizes)))
    xs, ys = grid.centres()
    return np.stack([xs[i], ys[j]], axis=1)


def random_pairs(free: np.ndarray, count: int, rng: np.random.Generator) -> list[tuple]:
    pairs = []
    while len(pairs) < count:
        a, b = free[rng.integers(len(free), size=2)]
        if np.hypot(*(b - a)) >= 3.0:
            pairs.append((tuple(np.round(a, 3)), tuple(np.round(b, 3)), "random"))
    return pairs


def across_pairs(grid, segments, count: int, rng: np.random.Generator) -> list[tuple]:
    """Start and goal on opposite sides of a person-to-person segment, near its midpoint, in
    the same free region (the summary looks apart at those whose shortest path cuts through)."""
    talks = [s for s in segments if s.frame in CONVERSATION]
    pairs, tries = [], 0
    while talks and len(pairs) < count and tries < 5000:
        tries += 1
        seg = talks[int(rng.integers(len(talks)))]
        a, b = np.asarray(seg.a), np.asarray(seg.b)
        mid, along = (a + b) / 2, (b - a) / max(np.hypot(*(b - a)), 1e-9)
        normal = np.array([-along[1], along[0]])
        offset = rng.uniform(-0.4, 0.4) * np.hypot(*(b - a)) * along
        p = mid + offset + normal * rng.uniform(0.8, 3.0)
        q = mid - offset - normal * rng.uniform(0.8, 3.0)
        if grid.free(np.stack([p, q])).all() and grid.connected(tuple(p), tuple(q)):
            pairs.append((tuple(np.round(p, 3)), tuple(np.round(q, 3)), "across"))
    return pairs


def must_cross(grid, segments, start, goal) -> bool:
    """Whether every free route from start to goal meets some interaction segment: with the
    segments drawn into the grid as walls, the two fall apart."""
    from scipy import ndimage

    walls = grid.inflated.copy()
    for seg in segments:
        a, b = np.asarray(seg.a), np.asarray(seg.b)
        n = int(np.hypot(*(b - a)) / (grid.resolution / 4)) + 2
        i, j, inside = grid.cells(a + np.linspace(0, 1, n)[:, None] * (b - a))
        walls[i[inside], j[inside]] = True
    labels, _ = ndimage.label(~walls, structure=np.ones((3, 3), bool))
    i, j, _ = grid.cells(np.asarray([start, goal], float))
    return bool(labels[i[0], j[0]] == 0 or labels[i[0], j[0]] != labels[i[1], j[1]])


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def summarise(rows: list[dict], label: str) -> None:
    if not rows:
        print(f"{label}: no pairs")
        return
    total = [r["total_reported_s"] for r in rows]
    print(f"\n{label}: {len(rows)} pairs")
    for key in (
        "shortest_first_s",
        "shortest_reported_s",
        "social_first_s",
        "social_reported_s",
        "total_reported_s",
    ):
        vals = [r[key] for r in rows]
        print(
            f"  {key:22s} median {statistics.median(vals):6.3f}  p90 {percentile(vals, 90):6.3f}"
            f"  max {max(vals):6.3f}"
        )
    print(f"  both paths within 2 s: {sum(t <= 2.0 for t in total)}/{len(rows)}")
    extra = [r["social_length"] - r["shortest_length"] for r in rows]
    ratio = [r["social_length"] / r["shortest_length"] - 1 for r in rows]
    avoided = [r["shortest_cost"] - r["social_cost"] for r in rows]
    met = [r for r in rows if r["shortest_cost"] > 1e-9]
    print(
        f"  extra length: mean {np.mean(extra):.3f} m, median {statistics.median(extra):.3f} m, "
        f"mean {100 * np.mean(ratio):.1f} %"
    )
    print(
        f"  social cost: shortest mean {np.mean([r['shortest_cost'] for r in rows]):.3f}, social mean "
        f"{np.mean([r['social_cost'] for r in rows]):.3f}, avoided mean {np.mean(avoided):.3f}"
    )
    print(
        f"  shortest crosses a segment: {sum(r['shortest_crosses'] for r in rows)}/{len(rows)}; "
        f"social crosses: {sum(r['social_crosses'] for r in rows)}/{len(rows)}; "
        f"shortest meets social cost: {len(met)}/{len(rows)}; "
        f"no route avoids every segment: {sum(r['must_cross'] for r in rows)}/{len(rows)}"
    )
    cut = [r for r in rows if r["shortest_crosses"]]
    if cut:
        print(
            f"  where the shortest crosses a segment ({len(cut)}): the social path avoids it in "
            f"{sum(not r['social_crosses'] for r in cut)}, extra length mean "
            f"{np.mean([r['social_length'] - r['shortest_length'] for r in cut]):.3f} m, cost avoided mean "
            f"{np.mean([r['shortest_cost'] - r['social_cost'] for r in cut]):.3f}"
        )
    if met:
        extra_m = [r["social_length"] - r["shortest_length"] for r in met]
        avoided_m = [r["shortest_cost"] - r["social_cost"] for r in met]
        share = [(r["shortest_cost"] - r["social_cost"]) / r["shortest_cost"] for r in met]
        print(
            f"  where the shortest meets cost: extra length mean {np.mean(extra_m):.3f} m, cost avoided mean "
            f"{np.mean(avoided_m):.3f} ({100 * np.mean(share):.0f} % of the shortest path's)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--homes", type=int, default=3)
    parser.add_argument("--pairs", type=int, default=20, help="random pairs per home")
    parser.add_argument("--across", type=int, default=5, help="pairs across a conversation per home")
    parser.add_argument("--seed", type=int, default=0, help="seed of the pair sampling")
    parser.add_argument("--scenes", type=Path, help="keep composed homes here and reuse them")
    parser.add_argument("--batches", type=int, help="planner.max_batches (default: the config's)")
    parser.add_argument("--json", help="write every row here")
    args = parser.parse_args()

    from pipeline.navigation import NavigationConfig, SocialCostField, from_scene, plan_social_paths

    config = NavigationConfig()
    if args.batches:
        config.planner.max_batches = args.batches
    rows: list[dict] = []
    for home_seed, record in conversation_homes(args.homes, args.scenes):
        graph = record.to_graph()
        t0 = time.perf_counter()
        grid = from_scene(record, config.occupancy)
        print(f"  occupancy {grid.shape} in {time.perf_counter() - t0:.2f} s")
        rng = np.random.default_rng([args.seed, home_seed])
        segments = SocialCostField.of(graph, config.social).segments
        pairs = random_pairs(free_region(grid), args.pairs, rng) + across_pairs(
            grid, segments, args.across, rng
        )
        for start, goal, kind in pairs:
            res = plan_social_paths(graph, grid, start, goal, config)
            s, o = res.shortest, res.social
            row = {
                "home_seed": home_seed,
                "kind": kind,
                "start": start,
                "goal": goal,
                "shortest_length": s.metrics.length,
                "social_length": o.metrics.length,
                "shortest_cost": s.metrics.social_cost,
                "social_cost": o.metrics.social_cost,
                "shortest_crosses": s.metrics.crosses_any_segment,
                "social_crosses": o.metrics.crosses_any_segment,
                "shortest_first_s": s.timing.first_solution_s,
                "shortest_reported_s": s.timing.reported_s,
                "social_first_s": o.timing.first_solution_s,
                "social_reported_s": o.timing.reported_s,
                "total_reported_s": res.comparison.total_reported_s,
                "stopped_by": [s.timing.stopped_by, o.timing.stopped_by],
                "must_cross": must_cross(grid, segments, start, goal),
            }
            rows.append(row)
            print(
                f"  {kind:6s} ({start[0]:5.2f},{start[1]:5.2f})->({goal[0]:5.2f},{goal[1]:5.2f}) "
                f"len {row['shortest_length']:5.2f}/{row['social_length']:5.2f} m  "
                f"cost {row['shortest_cost']:5.3f}/{row['social_cost']:5.3f}  "
                f"cross {int(row['shortest_crosses'])}/{int(row['social_crosses'])}"
                f"{'!' if row['must_cross'] else ' '} "
                f"first {row['shortest_first_s']:.3f}/{row['social_first_s']:.3f} s  "
                f"reported {row['shortest_reported_s']:.3f}/{row['social_reported_s']:.3f} s  "
                f"{'/'.join(row['stopped_by'])}"
            )
    summarise([r for r in rows if r["kind"] == "random"], "random pairs")
    summarise([r for r in rows if r["kind"] == "across"], "pairs across a conversation")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"config": config.model_dump(), "rows": rows}, handle, indent=1)


if __name__ == "__main__":
    main()
