"""Activity Solver: a remote activity's target from the partial 3DSG the person can see.

Call 3 gets the entities in the person's frustum (compact [id, class, centre] plus their
visibility (SOI), distance and bearing from the gaze, and for people whether the sequence's
descriptions call them speaking) and the behaviour description, and picks the target or none.
"""

from __future__ import annotations

import json

from pipeline.reason.answers import SolverChoice
from pipeline.reason.calls import ReasonerCall
from pipeline.reason.context import Visible
from pipeline.reason.observations import SolveContext


def partial_graph(
    visible: list[Visible], centres: dict, min_visibility: float, speaking: frozenset[str] = frozenset()
) -> list[dict]:
    """The visible entities as the solver reads them; a person who speaks says so."""
    return [
        {
            "id": v.entity,
            "class": v.class_name,
            "center": [round(float(c), 2) for c in centres[v.entity]],
            "visibility": round(v.visibility, 2),
            "distance_m": round(v.distance, 2),
            "bearing_deg": round(v.bearing_deg, 1),
        }
        | ({"speaking": True} if v.is_person and v.entity in speaking else {})
        for v in visible
        if v.visibility >= min_visibility
    ]


def solve_call(ctx: SolveContext, description, glossary: str, min_visibility: float) -> ReasonerCall:
    nodes = partial_graph(list(ctx.visible), ctx.centres, min_visibility, ctx.speaking)
    variables = {
        "person": ctx.person.node,
        "phrase": ctx.phrase,
        "description": description.model_dump_json() if description is not None else "{}",
        "partial_graph": json.dumps(nodes, separators=(",", ":")),
        "glossary": glossary,
    }
    return ReasonerCall("solve", SolverChoice, variables, (), ctx)


def accept(choice: SolverChoice, ctx: SolveContext) -> str | None:
    """The chosen id if it is one the person can see, else None (a hallucinated id is refused)."""
    seen = {v.entity for v in ctx.visible}
    return choice.target if choice.target in seen and choice.target != ctx.person.node else None
