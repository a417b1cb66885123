"""Click options that several pipeline commands declare: one declaration each, one help text.

Defaults may differ by command (a benchmark's flags override its config only when given), so
each is a function taking them. `--seed` is the core's `s3dsg.cli.options.seed_option`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]


def detections_option() -> Decorator:
    """`--detections`: a key of `DETECTORS`."""
    from pipeline.inputs.detections import DETECTORS

    return click.option(
        "--detections",
        type=click.Choice(sorted(DETECTORS)),
        default="oracle",
        show_default=True,
        help="Detection source: the renderer's masks, or ConceptGraphs' gsa_detections pickles.",
    )


def detections_dir_option() -> Decorator:
    return click.option(
        "--detections-dir",
        type=click.Path(path_type=Path),
        help="Folder holding gsa_detections_<variant>/ (conceptgraphs) [default: found in the dataset].",
    )


def variant_option() -> Decorator:
    return click.option(
        "--variant",
        "detections_variant",
        default="gt",
        show_default=True,
        help="ConceptGraphs' detection variant: read gsa_detections_<variant>/ (conceptgraphs).",
    )


def voxel_option(default: float) -> Decorator:
    return click.option(
        "--voxel",
        type=click.FloatRange(min=0.001, max=1.0),
        default=default,
        show_default=True,
        help="Voxel size (m): of the map's clouds when fusing, of the IoU's occupancy grids when scoring.",
    )


def frame_stride_option(**kwargs: Any) -> Decorator:
    return click.option("--frame-stride", type=click.IntRange(1), help="Process every k-th frame.", **kwargs)
