"""The library call: both paths between one start and goal, with their metrics."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from pipeline.navigation.metrics import PathMetrics, path_metrics
from pipeline.navigation.occupancy import OccupancyConfig, OccupancyGrid
from pipeline.navigation.planner import PlannedPath, PlannerConfig, plan_path
from pipeline.navigation.social_cost import SocialCostConfig, SocialCostField
from s3dsg.errors import InputError
from s3dsg.graph import SocialSceneGraph
from s3dsg.io import describe_validation_error, read_config_file
from s3dsg.schema import Versioned

Point2 = tuple[float, float]


class NavigationConfig(Versioned):
    """Everything a navigation run depends on; every section may be left out of a file."""

    occupancy: OccupancyConfig = Field(default_factory=OccupancyConfig)
    social: SocialCostConfig = Field(default_factory=SocialCostConfig)
    planner: PlannerConfig = Field(default_factory=PlannerConfig)


def load_navigation_config(path: str | Path) -> NavigationConfig:
    """A NavigationConfig from TOML or YAML; errors name the file and the field."""
    try:
        return NavigationConfig.model_validate(read_config_file(path))
    except ValidationError as exc:
        raise InputError(f"{path}: invalid navigation config: {describe_validation_error(exc)}") from None


class Timing(BaseModel):
    model_config = ConfigDict(extra="forbid")

    first_solution_s: float = Field(description="from the start of the search to its first path")
    last_improvement_s: float = Field(description="to the search's last better path")
    planning_s: float = Field(description="the whole search")
    reported_s: float = Field(description="search plus simplification: when the reported path was ready")
    batches: int
    stopped_by: Literal["batches", "time", "optimal"]


class PathResult(BaseModel):
    model_config = ConfigDict(extra="forbid")

    objective: str
    objective_cost: float = Field(description="the cost the planner minimised, of the reported path")
    waypoints: list[Point2]
    interpolated: list[Point2] = Field(description="the path resampled at planner.interpolate spacing")
    metrics: PathMetrics
    timing: Timing


class SegmentRecord(BaseModel):
    model_config = ConfigDict(extra="forbid")

    subject: str
    object: str
    frame: str
    a: Point2
    b: Point2
    c_rel: float
    radius: float


class GridRecord(BaseModel):
    model_config = ConfigDict(extra="forbid")

    source: str
    origin: Point2
    resolution: float
    shape: tuple[int, int]
    free_fraction: float = Field(description="share of cells where the robot fits")


class Comparison(BaseModel):
    model_config = ConfigDict(extra="forbid")

    extra_length: float = Field(description="social path length minus shortest (m)")
    extra_length_ratio: float
    social_cost_avoided: float = Field(description="shortest path's social cost minus the social path's")
    total_reported_s: float = Field(description="both searches, to their reported paths")


class NavigationResult(Versioned):
    """navigation.json: world frame (metres, right-handed, Z up); paths in its x-y plane."""

    world: Literal["z_up_right_handed_m"] = "z_up_right_handed_m"
    scene_id: str
    start: Point2
    goal: Point2
    grid: GridRecord
    segments: list[SegmentRecord]
    shortest: PathResult
    social: PathResult
    comparison: Comparison
    config: NavigationConfig


def _result(path: PlannedPath, field: SocialCostField, step: float) -> PathResult:
    def pts(a: np.ndarray) -> list[Point2]:
        return [(round(float(x), 6), round(float(y), 6)) for x, y in a]

    return PathResult(
        objective=path.objective,
        objective_cost=path.cost,
        waypoints=pts(path.waypoints),
        interpolated=pts(path.dense),
        metrics=path_metrics(path.waypoints, field, step),
        timing=Timing(
            first_solution_s=path.first_solution_s,
            last_improvement_s=path.last_improvement_s,
            planning_s=path.planning_s,
            reported_s=path.reported_s,
            batches=path.batches,
            stopped_by=path.stopped_by,
        ),
    )


def plan_social_paths(
    graph: SocialSceneGraph,
    occupancy: OccupancyGrid,
    start: Point2,
    goal: Point2,
    config: NavigationConfig | None = None,
) -> NavigationResult:
    """The shortest and the socially aware path from `start` to `goal` (world x, y in metres).

    Raises InputError when start or goal is in an obstacle or off the map, or when no path
    is found within the planner's time limit.
    """
    config = config or NavigationConfig()
    field = SocialCostField.of(graph, config.social)
    start = (float(start[0]), float(start[1]))
    goal = (float(goal[0]), float(goal[1]))
    shortest = plan_path(occupancy, start, goal, config.planner, social=None)
    social = plan_path(occupancy, start, goal, config.planner, social=field)
    step = config.planner.cost_step * occupancy.resolution
    short_r, social_r = _result(shortest, field, step), _result(social, field, step)
    length = short_r.metrics.length
    return NavigationResult(
        scene_id=graph.scene_id,
        start=start,
        goal=goal,
        grid=GridRecord(
            source=occupancy.source,
            origin=occupancy.origin,
            resolution=occupancy.resolution,
            shape=occupancy.shape,
            free_fraction=float((~occupancy.inflated).mean()),
        ),
        segments=[SegmentRecord(**s.as_dict()) for s in field.segments],
        shortest=short_r,
        social=social_r,
        comparison=Comparison(
            extra_length=social_r.metrics.length - length,
            extra_length_ratio=(social_r.metrics.length - length) / length if length > 0 else 0.0,
            social_cost_avoided=short_r.metrics.social_cost - social_r.metrics.social_cost,
            total_reported_s=shortest.reported_s + social.reported_s,
        ),
        config=config,
    )
