"""Activity Consolidation: phrases to frames, counts over all frames, then pruning.

An edge e = (person, entity, frame) is kept iff N(e) >= max(tau * M, N_min), with M the
largest count among the same person's edges (the paper's equation 1; tau = 0.4, N_min = 2).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

from pydantic import BaseModel, ConfigDict

from s3dsg.frames.canonicalize import default_canonicalizer


@dataclass(frozen=True)
class Observation:
    """One activity seen in one frame: a person, an entity, a phrase, and how it was found."""

    frame: int
    subject: str
    object: str
    phrase: str
    source: str  # "local" (confirmed in the image), "solver" (remote, chosen by call 3), "relate"


class ConsolidatedEdge(BaseModel):
    model_config = ConfigDict(extra="forbid")

    subject: str
    object: str
    frame: str
    count: int
    phrases: dict[str, int]
    sources: dict[str, int]
    frames_seen: list[int]
    kept: bool
    threshold: float

    @property
    def phrase(self) -> str:
        """The most common wording (ties: alphabetical, so the choice is stable)."""
        return min(self.phrases.items(), key=lambda kv: (-kv[1], kv[0]))[0]


@dataclass
class Consolidator:
    tau: float = 0.4
    n_min: int = 2
    _phrases: dict[tuple[str, str, str], Counter] = field(default_factory=lambda: defaultdict(Counter))
    _sources: dict[tuple[str, str, str], Counter] = field(default_factory=lambda: defaultdict(Counter))
    _frames: dict[tuple[str, str, str], set[int]] = field(default_factory=lambda: defaultdict(set))

    def add(self, observations: Iterable[Observation]) -> None:
        canon = default_canonicalizer()
        for ob in observations:
            key = (ob.subject, ob.object, canon(ob.phrase).frame)
            self._phrases[key][ob.phrase] += 1
            self._sources[key][ob.source] += 1
            self._frames[key].add(ob.frame)

    def edges(self, prune: bool = True) -> list[ConsolidatedEdge]:
        """Every candidate edge, `kept` set by the pruning rule (or True when not pruning)."""
        counts = {key: sum(c.values()) for key, c in self._phrases.items()}
        best: dict[str, int] = defaultdict(int)
        for (subject, _, _), n in counts.items():
            best[subject] = max(best[subject], n)
        out = []
        for key in sorted(counts):
            n = counts[key]
            threshold = keep_threshold(best[key[0]], self.tau, self.n_min) if prune else 0.0
            out.append(
                ConsolidatedEdge(
                    subject=key[0],
                    object=key[1],
                    frame=key[2],
                    count=n,
                    phrases=dict(sorted(self._phrases[key].items())),
                    sources=dict(sorted(self._sources[key].items())),
                    frames_seen=sorted(self._frames[key]),
                    kept=n >= threshold,
                    threshold=threshold,
                )
            )
        return out


def keep_threshold(m: int, tau: float, n_min: int) -> float:
    """max(tau * M, N_min)."""
    return max(tau * m, float(n_min))


def sequence_speakers(outcomes: Iterable) -> frozenset[str]:
    """People described as speaking in more than half the frames whose descriptions name them.

    The solver's view of who speaks beyond the subject's own frame: a listener in one room
    and the speaker in the next never share an image. A majority rather than any one frame,
    so one misread face does not make a speaker.
    """
    said, described = Counter(), Counter()
    for o in outcomes:
        for person, speaking in o.speaking.items():
            described[person] += 1
            said[person] += speaking
    return frozenset(p for p, n in described.items() if 2 * said[p] > n)
