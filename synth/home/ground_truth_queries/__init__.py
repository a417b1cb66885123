"""Social scene understanding queries of a composed scene, answered from its ground truth.

Three types, as in the paper's SocialGraph3D benchmark: spatial (people and objects by
position), activity (the ground-truth relations, with spatial context) and functional (what
the activities imply, by commonsense). Every answer is one or two human ids, and a question
is only asked when its answer is exactly determined:

- spatial: a person's position is the centre of their body box, an object's the nearest
  point of its box; the best answer must beat the runner-up by `MARGIN_M` metres *and* by the
  factor `MARGIN_RATIO` (both in `facts.py`); an object is named only when its noun is unique
  in the scene or in its room ("the lamp in the bedroom");
- activity and functional: the answer is everyone satisfying the rule; kinds with no or
  more than two such people are skipped.

The package: `candidates.py` (a candidate question, its wording and the selection),
`facts.py` (what the rules read), `spatial.py`, `activity.py` and `functional.py` (each type's
rules and wordings); `make_queries` here ties them together.
"""

from __future__ import annotations

import numpy as np

from s3dsg.queries import QueriesFile, Query, QueryType
from s3dsg.scene import SceneRecord
from synth.home.ground_truth_queries.activity import activity_candidates
from synth.home.ground_truth_queries.candidates import Candidate, select
from synth.home.ground_truth_queries.facts import Facts
from synth.home.ground_truth_queries.functional import functional_candidates
from synth.home.ground_truth_queries.spatial import spatial_candidates

TYPES: tuple[QueryType, ...] = ("spatial", "activity", "functional")


def make_queries(record: SceneRecord, rng: np.random.Generator, max_per_type: int = 4) -> QueriesFile:
    """Up to `max_per_type` spatial, activity and functional queries, varied in kind and wording."""
    candidates = candidate_queries(record, rng)
    chosen = [c for t in TYPES for c in select([c for c in candidates if c.type == t], rng, max_per_type)]
    queries = [
        Query(id=f"q{i:03d}", type=c.type, text=c.text, answers=list(c.answers)) for i, c in enumerate(chosen)
    ]
    return QueriesFile(scene_id=record.scene_id, queries=queries)


def candidate_queries(record: SceneRecord, rng: np.random.Generator) -> list[Candidate]:
    """Every question the scene supports, one wording each (drawn with `rng`), texts distinct."""
    facts = Facts(record)
    out: list[Candidate] = []
    for make in (spatial_candidates, activity_candidates, functional_candidates):
        out += make(facts, rng)
    seen: set[str] = set()
    unique = []
    for c in out:
        if c.text.lower() not in seen and 1 <= len(c.answers) <= 2:
            seen.add(c.text.lower())
            unique.append(c)
    return unique
