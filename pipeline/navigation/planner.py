"""OMPL planning in the plane: the shortest path and the socially aware one.

The state space is R^2 over the occupancy grid's extent. A state is valid when the robot
fits there (`OccupancyGrid.free`, robot radius included); a motion is checked at points
`motion_step` cells apart, finer than the grid, so no straight edge jumps a thin wall.

Objectives: OMPL's path length for the shortest path; for the social path, length plus
`weight` times the line integral of the social cost, written as an `ob.OptimizationObjective`
subclass that overrides `motionCost` (OMPL 2.0's Python bindings ignore a `stateCost`
override, docs/pipeline.md). Its `motionCostHeuristic` is the straight-line length, a lower
bound since the social cost is never negative, so BIT*'s informed search stays admissible.

Reproducibility: `ompl.util.RNG.setSeed(seed)` runs before each search creates its planner
and samplers. OMPL logs an error when the seed is set a second time in one process, yet
re-seeds its seed generator all the same (ompl/util/src/RandomNumbers.cpp), and every
generator a search uses is made after the call, so the same seed gives the same path (a
test checks it); the message is silenced. The search stops after `max_batches` BIT* batches
once it has a path (a count, not a clock); `time_limit` only caps a slow machine, and a search
it stops reports `stopped_by: "time"` (then the path may differ between runs).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from pipeline.navigation.occupancy import OccupancyGrid
from pipeline.navigation.social_cost import SocialCostField
from s3dsg.errors import InputError


class PlannerConfig(BaseModel):
    """OMPL settings shared by both searches."""

    model_config = ConfigDict(extra="forbid")

    # BIT* (Gammell et al., 2015) only: the bindings' one batch planner (the stopping rule counts
    # batches), and with Python costs it converged near the optimum where RRT* did not.
    planner: Literal["bitstar"] = "bitstar"
    seed: int = Field(default=0, ge=0, le=2**31 - 1, description="OMPL's seed (0 becomes 1, as OMPL does)")
    time_limit: float = Field(default=1.0, gt=0, le=600, description="cap on each search (s)")
    max_batches: int = Field(
        default=6, ge=1, le=10_000, description="BIT* batches per search, once a path is found"
    )
    samples_per_batch: int = Field(default=150, ge=10, le=100_000)
    social_weight: float = Field(
        default=4.0, ge=0, description="weight of the social cost integral against path length (m per m)"
    )
    motion_step: float = Field(default=0.25, gt=0, le=1.0, description="motion check spacing, in grid cells")
    cost_step: float = Field(default=0.5, gt=0, le=2.0, description="cost integration spacing, in grid cells")
    simplify: bool = Field(default=True, description="shortcut and tighten the path (deterministic)")
    interpolate: float = Field(
        default=0.05, gt=0, le=1.0, description="spacing of the reported dense path (m)"
    )


@dataclass
class PlannedPath:
    """One search's result: waypoints, a dense resampling, its cost and timings."""

    objective: str
    waypoints: np.ndarray  # (K, 2)
    dense: np.ndarray  # (M, 2), at most `interpolate` apart
    cost: float  # the objective's cost of the waypoints
    first_solution_s: float
    last_improvement_s: float
    planning_s: float
    reported_s: float
    batches: int
    stopped_by: Literal["batches", "time", "optimal"]
    improvements: list[tuple[float, float]] = field(default_factory=list)


class MotionChecker:
    """Straight motions against the inflated grid, sampled finer than a cell."""

    def __init__(self, grid: OccupancyGrid, step_cells: float) -> None:
        self.step = step_cells * grid.resolution
        self.blocked = grid.inflated
        self.origin = np.asarray(grid.origin, float)
        self.scale = 1.0 / grid.resolution
        self.limit = np.asarray(grid.shape) - 1

    def __call__(self, a: np.ndarray, b: np.ndarray) -> bool:
        # The planner's hot spot: cell indices of evenly spaced points, then one gather.
        n = max(math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / self.step) + 1, 2)
        t = np.linspace(0.0, 1.0, n)[:, None]
        ij = np.floor((a + t * (b - a) - self.origin) * self.scale).astype(np.intp)
        if ij.min() < 0 or (ij > self.limit).any():
            return False
        return not self.blocked[ij[:, 0], ij[:, 1]].any()


class SocialCost:
    """Length plus `weight` times the social cost integral of a straight motion."""

    def __init__(self, field_: SocialCostField | None, weight: float, step: float) -> None:
        self.field, self.weight, self.step = field_, weight, step

    def __call__(self, a: np.ndarray, b: np.ndarray) -> float:
        length = float(np.hypot(*(b - a)))
        if self.field is None or self.weight == 0:
            return length
        return length + self.weight * self.field.integral(a, b, self.step)


def _xy(state) -> np.ndarray:
    return np.array([state[0], state[1]])


def _setup(grid: OccupancyGrid, checker: MotionChecker):
    from ompl import base as ob

    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    x_min, x_max, y_min, y_max = grid.extent
    bounds.setLow(0, x_min)
    bounds.setHigh(0, x_max)
    bounds.setLow(1, y_min)
    bounds.setHigh(1, y_max)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    inflated, (x0, y0), r = grid.inflated, grid.origin, grid.resolution
    nx, ny = inflated.shape

    def valid(state) -> bool:
        i, j = math.floor((state[0] - x0) / r), math.floor((state[1] - y0) / r)
        return 0 <= i < nx and 0 <= j < ny and not inflated[i, j]

    class Motions(ob.MotionValidator):
        def checkMotion(self, s1, s2) -> bool:
            return checker(_xy(s1), _xy(s2))

    si.setStateValidityChecker(valid)
    validator = Motions(si)
    si.setMotionValidator(validator)
    si.setup()
    return space, si, validator


def _social_objective(si, cost: SocialCost):
    from ompl import base as ob

    class SocialObjective(ob.OptimizationObjective):
        def motionCost(self, s1, s2):
            return ob.Cost(cost(_xy(s1), _xy(s2)))

        def motionCostHeuristic(self, s1, s2):
            return ob.Cost(math.hypot(s1[0] - s2[0], s1[1] - s2[1]))

    objective = SocialObjective(si)
    objective.setCostThreshold(ob.Cost(0.0))  # never "good enough": stop on batches or time
    return objective


def _seed(seed: int) -> None:
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # the "seed set again" message (see the module doc)
    ou.RNG.setSeed(max(seed, 1))
    ou.setLogLevel(level)


def shortcut(points: np.ndarray, checker: MotionChecker, cost: SocialCost) -> np.ndarray:
    """Greedy, deterministic: from each kept waypoint jump to the farthest later one whose
    straight motion is valid and costs no more than the path it replaces.
    """
    kept = [0]
    seg = [cost(points[k], points[k + 1]) for k in range(len(points) - 1)]
    i = 0
    while i < len(points) - 1:
        for j in range(len(points) - 1, i, -1):
            along = sum(seg[i:j])
            if j == i + 1 or (checker(points[i], points[j]) and cost(points[i], points[j]) <= along + 1e-9):
                kept.append(j)
                i = j
                break
    return points[kept]


def tighten(points: np.ndarray, checker: MotionChecker, cost: SocialCost, passes: int = 20) -> np.ndarray:
    """Deterministic local refinement: pull each interior waypoint toward the midpoint of its
    neighbours (halving the step until the move is valid and lowers the cost), pass after pass.
    Sampling-based paths keep the sampled corners' slack; this takes most of it out.
    """
    pts = points.copy()
    for _ in range(passes):
        moved = False
        for k in range(1, len(pts) - 1):
            prev, cur, nxt = pts[k - 1], pts[k], pts[k + 1]
            old = cost(prev, cur) + cost(cur, nxt)
            target = (prev + nxt) / 2
            for t in (0.5, 0.25, 0.125, 0.0625):
                cand = cur + t * (target - cur)
                if (
                    cost(prev, cand) + cost(cand, nxt) < old - 1e-6
                    and checker(prev, cand)
                    and checker(cand, nxt)
                ):
                    pts[k] = cand
                    moved = True
                    break
        if not moved:
            break
    return pts


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline resampled so consecutive points are at most `spacing` apart (corners kept)."""
    out = [points[:1]]
    for a, b in itertools.pairwise(points):
        n = max(math.ceil(float(np.hypot(*(b - a))) / spacing), 1)
        t = (np.arange(1, n + 1) / n)[:, None]
        out.append(a * (1 - t) + b * t)
    return np.concatenate(out)


def plan_path(
    grid: OccupancyGrid,
    start: tuple[float, float],
    goal: tuple[float, float],
    config: PlannerConfig,
    social: SocialCostField | None = None,
) -> PlannedPath:
    """One BIT* search from start to goal: shortest when `social` is None, else socially aware.

    Raises InputError when start or goal is not free or no path is found in time.
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    for name, point in (("start", start), ("goal", goal)):
        why = grid.why_not_free(point)
        if why:
            raise InputError(f"{name} ({point[0]:g}, {point[1]:g}) {why}")
    if float(np.hypot(goal[0] - start[0], goal[1] - start[1])) < 1e-9:
        raise InputError("start and goal are the same point")
    if not grid.connected(start, goal):
        raise InputError(
            f"no path from ({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, {goal[1]:g}): "
            "the goal's free space is not connected to the start's"
        )
    checker = MotionChecker(grid, config.motion_step)
    cost = SocialCost(
        social, config.social_weight if social is not None else 0.0, config.cost_step * grid.resolution
    )
    # Errors only: BIT* warns that a Python objective has no C++ cost-to-go heuristic, which
    # is expected (motionCostHeuristic stands in) and would break the CLI's one-line output.
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    try:
        _seed(config.seed)
        space, si, _validator = _setup(grid, checker)
        pdef = ob.ProblemDefinition(si)
        s, g = space.allocState(), space.allocState()
        s[0], s[1] = start
        g[0], g[1] = goal
        pdef.setStartAndGoalStates(s, g)
        objective = ob.PathLengthOptimizationObjective(si) if social is None else _social_objective(si, cost)
        pdef.setOptimizationObjective(objective)
        planner = og.BITstar(si)
        planner.setSamplesPerBatch(config.samples_per_batch)
        planner.setProblemDefinition(pdef)
        planner.setup()

        improvements: list[tuple[float, float]] = []
        t0 = time.perf_counter()
        timed_out = [False]

        def stop() -> bool:
            now = time.perf_counter() - t0
            best = planner.bestCost().value()
            if math.isfinite(best) and (not improvements or best < improvements[-1][1]):
                improvements.append((now, best))
            if now > config.time_limit:
                timed_out[0] = True
                return True
            # Batches count only once a path exists: a narrow door may need a few more samples.
            return bool(improvements) and planner.numBatches() >= config.max_batches

        planner.solve(ob.PlannerTerminationCondition(stop))
        planning = time.perf_counter() - t0
        if not pdef.hasExactSolution():
            kind = "shortest" if social is None else "social"
            raise InputError(
                f"no path from ({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, {goal[1]:g}) found by the "
                f"{kind} search in {planning:.2f} s ({planner.numBatches()} batches; --time caps it "
                f"at {config.time_limit:g} s)"
            )
        best = planner.bestCost().value()
        if not improvements or best < improvements[-1][1]:
            improvements.append((planning, best))
        path = pdef.getSolutionPath()
        points = np.array([_xy(path.getState(k)) for k in range(path.getStateCount())])
        if config.simplify:
            coarse = densify(shortcut(points, checker, cost), 0.5)
            points = shortcut(tighten(coarse, checker, cost), checker, cost)
        dense = densify(points, config.interpolate)
        reported = time.perf_counter() - t0
        stopped_by = (
            "time"
            if timed_out[0]
            else ("batches" if planner.numBatches() >= config.max_batches else "optimal")
        )
    finally:
        ou.setLogLevel(level)
    return PlannedPath(
        objective="path_length" if social is None else "path_length+social",
        waypoints=points,
        dense=dense,
        cost=float(sum(cost(a, b) for a, b in itertools.pairwise(points))),
        first_solution_s=improvements[0][0],
        last_improvement_s=improvements[-1][0],
        planning_s=planning,
        reported_s=reported,
        batches=int(planner.numBatches()),
        stopped_by=stopped_by,
        improvements=improvements,
    )
