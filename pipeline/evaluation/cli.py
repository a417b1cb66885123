"""`s3dsg pipeline evaluate | benchmark | query`: the paper's tables II-IV from run folders.

Only click is imported here; the scoring modules load when a command runs, so `s3dsg --help`
stays fast.
"""

from __future__ import annotations

from pathlib import Path

import click

VOXEL = click.option(
    "--voxel",
    type=click.FloatRange(min=0.001, max=1.0),
    default=0.05,
    show_default=True,
    help="Voxel size (m) of the IoU's occupancy grids.",
)
IOU = click.option(
    "--iou",
    "iou_threshold",
    type=click.FloatRange(min=0.0, max=1.0, min_open=True),
    default=0.1,
    show_default=True,
    help="IoU a node needs with a ground-truth entity to match it.",
)


@click.command("evaluate")
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--gt",
    "datasets",
    multiple=True,
    required=True,
    type=click.Path(path_type=Path),
    help="Ground-truth dataset (one per RUN, in order; or one for all).",
)
@click.option(
    "--relationships",
    multiple=True,
    type=click.Path(path_type=Path, dir_okay=False),
    help="Ground-truth relationships.json in place of DATASET's (e.g. `s3dsg annotate aggregate`'s).",
)
@click.option(
    "--out", type=click.Path(path_type=Path, file_okay=False), help="Report folder [default: RUN/report]."
)
@VOXEL
@IOU
def evaluate(
    runs: tuple[Path, ...],
    datasets: tuple[Path, ...],
    relationships: tuple[Path, ...],
    out: Path | None,
    voxel: float,
    iou_threshold: float,
) -> None:
    """Score RUN's activity relations against DATASET's: P/R/F1, splits, confusion, misses with reasons."""
    from pipeline.evaluation.relations import evaluate_scene
    from pipeline.evaluation.report import make_report, write_report
    from pipeline.evaluation.runfolder import load_gt
    from s3dsg.errors import InputError

    pairs = _pair(runs, datasets, "--gt")
    files = _pair(runs, relationships, "--relationships") if relationships else [(r, None) for r in runs]
    scenes = [
        evaluate_scene(run, load_gt(gt, rel), voxel, iou_threshold)
        for (run, gt), (_, rel) in zip(pairs, files, strict=True)
    ]
    ids = [s.scene_id for s in scenes]
    if len(set(ids)) != len(ids):
        raise InputError(f"scene ids repeat across the runs ({', '.join(ids)}): give each scene once")
    report = make_report(scenes)
    out = out or runs[0] / "report"
    written = write_report(report, out)
    for s in scenes:
        m = s.overall
        click.echo(
            f"{s.scene_id}: P {100 * m.precision:.1f} R {100 * m.recall:.1f} F1 {100 * m.f1:.1f} "
            f"({m.tp_pred} TP, {m.n_pred - m.tp_pred} FP, {m.n_gt - m.tp_gt} FN; {s.seconds:.2f} s)"
        )
    if len(scenes) > 1:
        t = report.totals
        click.echo(
            f"total (mean of scenes): P {100 * t.paper.precision:.1f} R {100 * t.paper.recall:.1f} "
            f"F1 {100 * t.paper.f1:.1f}; pooled: P {100 * t.pooled.precision:.1f} "
            f"R {100 * t.pooled.recall:.1f} F1 {100 * t.pooled.f1:.1f}"
        )
    click.echo("wrote " + ", ".join(str(p) for p in written))


def _pair(runs: tuple[Path, ...], values: tuple, flag: str) -> list[tuple[Path, object]]:
    from s3dsg.errors import InputError

    if len(values) == 1:
        return [(r, values[0]) for r in runs]
    if len(values) != len(runs):
        raise InputError(f"{len(runs)} runs but {len(values)} {flag} values: give one, or one per run")
    return list(zip(runs, values, strict=True))
