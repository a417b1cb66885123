"""A candidate question: its kind, its wording drawn from templates, and the selection of a few."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from s3dsg.queries import QueryType


@dataclass(frozen=True)
class Candidate:
    """A question that could be asked, with the kind of rule and what it is about."""

    type: QueryType
    kind: str
    text: str
    answers: tuple[str, ...]
    about: tuple[str, ...] = ()  # ids or names the rule refers to: object, posture, room, person


def select(cands: list[Candidate], rng: np.random.Generator, k: int) -> list[Candidate]:
    """A random choice of `k`, one per kind before any kind repeats."""
    order = [cands[i] for i in rng.permutation(len(cands))]
    picked: list[Candidate] = []
    for repeat in (False, True):
        for c in order:
            if len(picked) == k:
                return picked
            if c not in picked and (repeat or c.kind not in {p.kind for p in picked}):
                picked.append(c)
    return picked


def pick(rng: np.random.Generator, options: tuple[str, ...] | list[str]) -> str:
    return options[int(rng.integers(len(options)))]


def ask(
    qtype: QueryType, kind: str, rng, templates, answers: tuple[str, ...], about=(), **names: str
) -> Candidate:
    """A candidate worded by one of `templates` (drawn with `rng`), filled in with `names`."""
    return Candidate(qtype, kind, pick(rng, templates).format(**names), answers, tuple(about))
