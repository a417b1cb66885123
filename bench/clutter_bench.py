"""How lived-in homes are: the scenes of a benchmark batch composed as `s3dsg synth benchmark`
plans them (nothing rendered), counted like the real scans the issue compares with: objects
per room without walls, floors, ceilings, doors and windows; classes over the batch; the share
a hand holds (the `graspable` affordance); and the compose time with and without the clutter
stage (density 0: the homes as they were).

    .venv/bin/python bench/clutter_bench.py --seed 2828 --scenes 8 [--preset benchmark]
        [--out report.json]
"""

from __future__ import annotations

import collections
import json
import sys
import time
from pathlib import Path

import click

sys.path[:0] = [str(Path(__file__).resolve().parent.parent)]

STRUCTURE = {"wall", "floor", "ceiling", "door", "window"}


def count(record) -> dict:
    objects = [o for o in record.objects if o.semantic_class not in STRUCTURE]
    per_room = collections.Counter(o.room for o in objects if o.room is not None)
    return {
        "rooms": {r.id: per_room.get(r.id, 0) for r in record.rooms},
        "room_types": {r.id: r.type for r in record.rooms},
        "objects": len(objects),
        "held_by_people": sum(1 for o in objects if o.room is None),
        "graspable": sum("graspable" in o.affordances for o in objects),
        "classes": sorted({o.semantic_class for o in objects}),
        "on": collections.Counter(e.predicate for e in record.spatial_relations),
    }


@click.command()
@click.option("--seed", required=True, type=int, help="the batch seed")
@click.option("--scenes", default=8, show_default=True, type=int)
@click.option("--preset", default="benchmark", show_default=True)
@click.option("--out", type=click.Path(path_type=Path), default=None)
@click.option("--no-bare", is_flag=True, help="skip the density-0 compose (its time)")
def main(seed: int, scenes: int, preset: str, out: Path | None, no_bare: bool) -> None:
    from synth.batch.scene_plans import plan_batch
    from synth.config import load_config
    from synth.home.compose import compose

    rows = []
    for plan in plan_batch(load_config(preset), scenes, seed):
        start = time.perf_counter()
        scene = compose(plan.config, plan.seed)
        took = time.perf_counter() - start
        row = {"index": plan.index, "seed": plan.seed, "compose_s": round(took, 2), **count(scene.record)}
        if not no_bare:
            bare_config = plan.config.model_copy(
                update={"home": plan.config.home.model_copy(update={"clutter": 0.0})}
            )
            start = time.perf_counter()
            bare = compose(bare_config, plan.seed)
            row["bare_compose_s"] = round(time.perf_counter() - start, 2)
            row["bare_objects"] = sum(count(bare.record)["rooms"].values())
        rows.append(row)
        per = list(row["rooms"].values())
        bare_note = (
            "" if no_bare else f" (bare {row['bare_compose_s']:.1f} s, {row['bare_objects']} in rooms)"
        )
        print(
            f"scene {plan.index} (seed {plan.seed}): {row['objects']} objects, {sum(per) / len(per):.1f} "
            f"per room, {len(row['classes'])} classes, compose {took:.1f} s{bare_note}"
        )
    rooms = [n for r in rows for n in r["rooms"].values()]
    by_type = collections.defaultdict(list)
    for r in rows:
        for rid, n in r["rooms"].items():
            by_type[r["room_types"][rid]].append(n)
    classes = sorted({c for r in rows for c in r["classes"]})
    total = sum(r["objects"] for r in rows)
    summary = {
        "batch_seed": seed,
        "scenes": scenes,
        "preset": preset,
        "objects_per_room_mean": round(sum(rooms) / len(rooms), 2),
        "objects_per_room_min": min(rooms),
        "per_room_type_mean": {k: round(sum(v) / len(v), 1) for k, v in sorted(by_type.items())},
        "classes": len(classes),
        "class_names": classes,
        "graspable_share": round(sum(r["graspable"] for r in rows) / total, 3),
        "compose_s_mean": round(sum(r["compose_s"] for r in rows) / len(rows), 2),
    }
    if not no_bare:
        summary["bare_compose_s_mean"] = round(sum(r["bare_compose_s"] for r in rows) / len(rows), 2)
        summary["bare_objects_per_room_mean"] = round(sum(r["bare_objects"] for r in rows) / len(rooms), 2)
    print(json.dumps({k: v for k, v in summary.items() if k != "class_names"}, indent=1))
    if out is not None:
        out.write_text(json.dumps({"summary": summary, "scenes": rows}, indent=1, default=dict) + "\n")


if __name__ == "__main__":
    main()
