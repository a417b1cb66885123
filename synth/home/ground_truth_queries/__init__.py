"""Social scene understanding queries of a composed scene, answered from its ground truth (the package's
entry point; the rules move into modules by concern in the next commit)."""

from synth.home.ground_truth_queries.activity import (
    MARGIN_M,
    MARGIN_RATIO,
    NEXT_TO_M,
    Candidate,
    candidate_queries,
    clear_best,
    make_queries,
)

__all__ = [
    "MARGIN_M",
    "MARGIN_RATIO",
    "NEXT_TO_M",
    "Candidate",
    "candidate_queries",
    "clear_best",
    "make_queries",
]
