"""Realism reports side by side: `s3dsg synth realism` outputs (folders or realism.json files)
grouped by a label, each group pooled over its scenes (counts summed), as one Markdown table.

    .venv/bin/python bench/compare_realism.py before=R/before_0,R/before_1 after=R/after_0,R/after_1
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

SHARES = (
    ("pose_found", "pose found"),
    ("oks_at_least_half", "OKS >= 0.5"),
    ("pck_torso", "PCK@0.2 torso"),
    ("faces_should_show", "faces found where they should show"),
)


def pooled(paths: list[Path]) -> dict[str, tuple[int, int]]:
    sums = {key: [0, 0] for key, _ in SHARES}
    views = [0, 0]
    for path in paths:
        file = path / "realism.json" if path.is_dir() else path
        summary = json.loads(file.read_text())["summary"]
        for key, _ in SHARES:
            sums[key][0] += summary[key]["count"]
            sums[key][1] += summary[key]["of"]
        views[0] += summary["eligible"]
        views[1] += summary["person_views"]
    return {"eligible": tuple(views), **{k: tuple(v) for k, v in sums.items()}}


def main(args: list[str]) -> None:
    groups = {}
    for arg in args:
        label, _, paths = arg.partition("=")
        groups[label] = pooled([Path(p) for p in paths.split(",")])
    print("| run | eligible person-views (of all) | " + " | ".join(name for _, name in SHARES) + " |")
    print("|---|---|" + "---|" * len(SHARES))
    for label, figures in groups.items():
        eligible, views = figures["eligible"]
        cells = [f"{100 * c / n:.1f} % ({c}/{n})" if n else "-" for c, n in (figures[k] for k, _ in SHARES)]
        print(f"| {label} | {eligible} ({views}) | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
