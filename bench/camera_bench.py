"""Camera benchmark: how well the planned path watches the people (issue 11, point 1).

    .venv/bin/python bench/camera_bench.py [--preset benchmark] [--seeds 0,1,2,3,4,5,6,7]
        [--frames 300] [--width 640 --height 480] [--every 1] [--json out.json]

For every seed: compose the home, plan the camera path exactly as `s3dsg synth generate` does
(`synth.generation.generate.plan_camera`, the same random stream), then render only the flat segmentation
pass with its depth (no colour pass, no files) for every `--every`-th frame and measure, with
`synth.checks.camera_stats`: frames showing a person (300+ px), bare-structure frames (over 90% wall,
floor, ceiling, door, window) and near frames (over half the pixels nearer than 0.4 m).
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import click

# Imported up front, so a run measures the code as it was when it started.
from synth.checks.camera_stats import FrameFigures, combine, frame_figures, lookups, remote_pairs, summarize
from synth.config import load_config
from synth.generation.generate import plan_camera
from synth.home.compose import compose
from synth.render.ids import id_tables, semantic_lookup


def seg_figures(scene, trajectory, every: int) -> list[FrameFigures]:
    """Figures of every `every`-th frame, from the segmentation pass alone."""
    import pyrender

    from s3dsg.camera import convert_camera_axes
    from synth.render.pyrender_scene import decode_instance
    from synth.render.renderer import FrameRenderer

    instances, _ = id_tables(scene.record)
    person, structure = lookups(instances)
    renderer = FrameRenderer(
        scene.record, scene.geometry, scene.textures, trajectory.intrinsics, semantic_lookup(instances)
    )
    rs = renderer.scene
    out = []
    for pose in trajectory.poses[::every]:
        rs.scene.set_pose(rs.camera_node, convert_camera_axes(pose.matrix(), "opencv", "opengl"))
        seg, depth = renderer.renderer.render(rs.scene, pyrender.RenderFlags.SEG, rs.seg_colors)
        out.append(frame_figures(pose.frame, decode_instance(seg), depth, person, structure))
    return out


def head() -> str:
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "synth/camera_path/", "synth/assets/procedural/structure.py"],
            capture_output=True,
            text=True,
            check=True,
        )
        return rev.stdout.strip() + (" (trajectory/door edited)" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "?"


@click.command()
@click.option("--preset", default="benchmark", show_default=True)
@click.option("--seeds", default="0,1,2,3,4,5,6,7", show_default=True, help="Comma-separated seeds.")
@click.option("--frames", type=int, default=None, help="Frames per scene (default: the preset's).")
@click.option("--width", type=int, default=640, show_default=True)
@click.option("--height", type=int, default=480, show_default=True)
@click.option("--every", type=int, default=1, show_default=True, help="Render every N-th frame.")
@click.option("--json", "json_out", type=click.Path(path_type=Path), default=None)
def main(preset, seeds, frames, width, height, every, json_out) -> None:
    seeds = [int(s) for s in seeds.split(",") if s.strip()]
    config = load_config(preset)
    camera = config.camera.model_copy(
        update={"width": width, "height": height, "frames": frames or config.camera.frames}
    )
    config = config.model_copy(update={"camera": camera})
    click.echo(f"code {head()}; {preset}, {camera.frames} frames at {width}x{height}, every {every}")
    per_seed, report = [], {}
    for seed in seeds:
        start = time.perf_counter()
        scene = compose(config, seed)
        composed = time.perf_counter()
        trajectory = plan_camera(scene.record, config, seed)
        planned = time.perf_counter()
        figures = seg_figures(scene, trajectory, every)
        ids = {e.id: e.instance_id for e in (*scene.record.objects, *scene.record.humans)}
        stats = summarize(figures, remote_pairs(scene.record.relationships, ids))
        per_seed.append(stats)
        near = [f.frame for f in figures if f.near]
        click.echo(
            f"seed {seed}: {len(scene.record.humans)} people; person {stats.person_frames}/{stats.frames}"
            f" ({100 * stats.person_share:.0f}%), bare {stats.bare_frames} ({100 * stats.bare_share:.0f}%),"
            f" near {stats.near_frames} {near[:12]}, worst near {100 * stats.max_near_fraction:.0f}%;"
            f" remote apart {stats.remote_apart}/{stats.remote_relations};"
            f" compose {composed - start:.1f} s, plan {planned - composed:.2f} s,"
            f" render {time.perf_counter() - planned:.1f} s"
        )
        report[str(seed)] = {
            "stats": stats.model_dump(),
            "frames": [f.model_dump(exclude={"schema_version"}) for f in figures],
        }
    total = combine(per_seed)
    click.echo(
        f"all: person {total.person_frames}/{total.frames} ({100 * total.person_share:.1f}%),"
        f" bare {total.bare_frames} ({100 * total.bare_share:.1f}%), near {total.near_frames},"
        f" worst near {100 * total.max_near_fraction:.0f}%;"
        f" remote targets shown without their subject {total.remote_apart}/{total.remote_relations};"
        f" per-seed person share min {100 * min(s.person_share for s in per_seed):.0f}%;"
        f" targets {'met' if total.meets_targets() else 'NOT met'}"
    )
    if json_out:
        from s3dsg.io import atomic_write_text

        report["all"] = {"stats": total.model_dump(), "code": head()}
        atomic_write_text(json_out, json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
