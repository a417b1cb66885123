"""`s3dsg pipeline map`: fuse a dataset's detections into the object map (map.json + clouds)."""

from __future__ import annotations

from pathlib import Path

import click

from pipeline.cli_options import (
    detections_dir_option,
    detections_option,
    frame_stride_option,
    variant_option,
    voxel_option,
)


@click.command("map")
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option(
    "--out",
    type=click.Path(path_type=Path, dir_okay=False),
    required=True,
    help="map.json to write; node clouds go to map_clouds/ beside it.",
)
@detections_option()
@detections_dir_option()
@variant_option()
@click.option(
    "--import-conceptgraphs",
    "cg_map",
    type=click.Path(path_type=Path, dir_okay=False),
    help="Import this ConceptGraphs map (pcd_saves/full_pcd_*.pkl.gz) instead of fusing detections.",
)
@voxel_option(default=0.025)
@frame_stride_option(default=1, show_default=True)
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar on stderr.")
def map_command(
    dataset: Path,
    out: Path,
    detections: str,
    detections_dir: Path | None,
    detections_variant: str,
    cg_map: Path | None,
    voxel: float,
    frame_stride: int,
    progress: bool,
) -> None:
    """Fuse DATASET's per-frame detections into an object map, people excluded (ConceptGraphs-style),
    or import a ConceptGraphs map."""
    from pipeline.config import RunConfig
    from pipeline.inputs.dataset import RobotDataset
    from pipeline.inputs.detections import detector_for
    from pipeline.mapping.fuse import summary_line, timed_build

    robot = RobotDataset(dataset)
    if cg_map is not None:
        from pipeline.mapping.conceptgraphs_import import import_conceptgraphs_map

        imported = import_conceptgraphs_map(cg_map, out, robot.scene_id)
        click.echo(f"imported {len(imported.nodes)} nodes from {cg_map}; wrote {out}")
        return
    # the same detector a run with these flags would use (options a detector has no use for
    # are left out, as `pipeline run` does)
    chosen = RunConfig(
        detections=detections,
        detections_dir=str(detections_dir) if detections_dir is not None else None,
        detections_variant=detections_variant,
    )
    detector = detector_for(chosen, robot)
    result, seconds = timed_build(
        robot, detector, out, voxel=voxel, frame_stride=frame_stride, progress=progress
    )
    frames = len(robot.frames[::frame_stride])
    click.echo(f"{summary_line(result, seconds, frames)}; wrote {out}")
