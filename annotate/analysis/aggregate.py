"""The 5-of-9 rule: annotators' labels, standardised to frames, become `relationships.json` files.

A candidate relation is one (scene, subject, object, frame). Every label's phrase is
standardised with the core canonicaliser; a candidate is kept when at least `min_agree`
DISTINCT annotators gave it (one annotator labelling it twice counts once).

Open frames (a head verb no frame claims, e.g. JUGGLE) are aggregated like known ones: if
five annotators all wrote "juggling", that is a relation. Negated phrases give NOT_<FRAME>
(e.g. NOT_SEE) and are kept as they come, as their own candidates: they never count towards
the positive frame, and a kept NOT_ relation records that annotators agreed on an absence.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

from pydantic import ValidationError

from annotate.annotation_scene import SceneEntities, SceneEntity, kind_of
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import Canonicalizer, default_canonicalizer
from s3dsg.io import describe_validation_error
from s3dsg.relations import Relation, RelationshipsFile

DEFAULT_MIN_AGREE = 5
NOMINAL_ANNOTATORS = 9  # the study's panel size: histograms always reach at least this far
BAR_WIDTH = 40  # characters of the longest histogram bar in `report()`

Candidate = tuple[str, str, str, str]  # (scene, subject, object, frame)


class LabelLike(Protocol):
    """Anything with a label's five fields, e.g. `annotate.analysis.labels.RawLabel`."""

    @property
    def annotator(self) -> str: ...
    @property
    def scene(self) -> str: ...
    @property
    def subject(self) -> str: ...
    @property
    def object(self) -> str: ...
    @property
    def phrase(self) -> str: ...


@dataclass
class Tally:
    """Who gave which candidate, and in which words; shared by aggregation and agreement."""

    voters: dict[Candidate, set[str]] = field(default_factory=dict)
    # distinct (annotator, phrase) pairs per candidate: a repeated label does not sway the phrase
    phrases: dict[Candidate, set[tuple[str, str]]] = field(default_factory=dict)
    scene_annotators: dict[str, set[str]] = field(default_factory=dict)

    @property
    def annotators(self) -> list[str]:
        return sorted(set().union(*self.scene_annotators.values()))

    def votes(self) -> dict[Candidate, int]:
        return {c: len(v) for c, v in sorted(self.voters.items())}


def tally(labels: Iterable[LabelLike], canonicalizer: Canonicalizer | None = None) -> Tally:
    """Standardise each label's phrase (once per distinct phrase) and group labels by candidate."""
    canonicalizer = canonicalizer or default_canonicalizer()
    frames: dict[str, str] = {}  # our own cache: cheaper than the canonicaliser's checks
    voters: defaultdict[Candidate, set[str]] = defaultdict(set)
    phrases: defaultdict[Candidate, set[tuple[str, str]]] = defaultdict(set)
    scene_annotators: defaultdict[str, set[str]] = defaultdict(set)
    for label in labels:
        phrase = label.phrase.strip()
        frame = frames.get(phrase)
        if frame is None:
            frame = frames[phrase] = _frame_of(canonicalizer, label)
        candidate = (label.scene, label.subject, label.object, frame)
        voters[candidate].add(label.annotator)
        phrases[candidate].add((label.annotator, phrase))
        scene_annotators[label.scene].add(label.annotator)
    return Tally(dict(voters), dict(phrases), dict(scene_annotators))


def _frame_of(canonicalizer: Canonicalizer, label: LabelLike) -> str:
    try:
        return canonicalizer(label.phrase).frame
    except InputError as exc:
        raise InputError(f"scene {label.scene}, annotator {label.annotator}: {exc}") from None


@dataclass
class Aggregation:
    """Kept relations per scene, and the votes behind every candidate."""

    files: dict[str, RelationshipsFile]
    votes: dict[Candidate, int]
    min_agree: int
    n_annotators: int = 0  # distinct annotators seen in the labels

    def histogram(self, max_votes: int | None = None) -> dict[int, int]:
        """Candidates with exactly k votes, k = 1..max_votes (default: max(annotators, 9))."""
        top = max_votes if max_votes is not None else max(self.n_annotators, NOMINAL_ANNOTATORS)
        counts = Counter(self.votes.values())
        return {k: counts.get(k, 0) for k in range(1, top + 1)}

    def kept(self, k: int) -> int:
        """Candidates with at least k votes: what the rule `min_agree = k` would keep."""
        return sum(1 for n in self.votes.values() if n >= k)

    def per_frame(self) -> dict[str, int]:
        """Kept relations per frame, by frame name."""
        counts = Counter(r.frame for f in self.files.values() for r in f.relationships)
        return dict(sorted(counts.items()))

    def report(self) -> str:
        """Plain-text summary for the CLI: kept per frame, vote histogram, neighbouring rules."""
        total, scenes = self.kept(self.min_agree), len(self.files)
        lines = [
            f"kept {total} relation{'s' * (total != 1)} in {scenes} scene{'s' * (scenes != 1)} "
            f"(at least {self.min_agree} of {self.n_annotators} annotators agree; "
            f"{len(self.votes)} candidates)",
            "per frame:",
        ]
        frames = self.per_frame()
        width = max((len(f) for f in frames), default=0)
        lines += [f"  {frame:<{width}}  {n}" for frame, n in frames.items()] or ["  (none)"]
        lines.append("candidates by number of agreeing annotators:")
        histogram = self.histogram()
        biggest = max(histogram.values(), default=0) or 1
        for k, n in histogram.items():
            bar = "#" * round(BAR_WIDTH * n / biggest)
            lines.append(f"  {k:>2}  {n:>6}  {bar}".rstrip())
        rules = [
            f"at least {k}: {self.kept(k)}" + (" (current)" if k == self.min_agree else "")
            for k in sorted({4, self.min_agree, 6})
        ]
        lines.append("kept under other rules: " + ", ".join(rules))
        return "\n".join(lines)


def aggregate(
    labels: Iterable[LabelLike],
    tables: Mapping[str, SceneEntities],
    min_agree: int = DEFAULT_MIN_AGREE,
    canonicalizer: Canonicalizer | None = None,
) -> Aggregation:
    """Apply the agreement rule; every scene in `tables` gets a file, empty if nothing is kept."""
    if min_agree < 1:
        raise InputError(f"min_agree must be at least 1, got {min_agree}")
    counted = tally(labels, canonicalizer)
    index = {scene: {e.id: e for e in table.entities} for scene, table in tables.items()}
    _check_entities(counted, index)
    kept: defaultdict[str, list[Relation]] = defaultdict(list)
    for candidate, voters in counted.voters.items():
        if len(voters) >= min_agree:
            kept[candidate[0]].append(_relation(candidate, voters, counted.phrases[candidate], index))
    files = {
        scene: RelationshipsFile(
            scene_id=scene, relationships=sorted(kept.get(scene, []), key=lambda r: r.key)
        )
        for scene in sorted(tables)
    }
    return Aggregation(files, counted.votes(), min_agree, len(counted.annotators))


def _check_entities(counted: Tally, index: Mapping[str, Mapping[str, SceneEntity]]) -> None:
    """Every label must name a scene with a table, and entities in it; the subject a person."""
    for scene, subject, target, _ in sorted(counted.voters):
        if scene not in index:
            raise InputError(f"scene {scene}: labelled, but there is no entity table for it")
        for role, entity_id in (("subject", subject), ("object", target)):
            if entity_id not in index[scene]:
                raise InputError(f"scene {scene}: {role} '{entity_id}' is not in the scene's entity table")
        if not index[scene][subject].human:
            raise InputError(f"scene {scene}: subject '{subject}' is not a person")


def _relation(
    candidate: Candidate,
    voters: set[str],
    phrases: set[tuple[str, str]],
    index: Mapping[str, Mapping[str, SceneEntity]],
) -> Relation:
    scene, subject, target, frame = candidate
    entities = index[scene]
    try:
        return Relation(
            subject=subject,
            frame=frame,
            object=target,
            kind=kind_of(entities[subject], entities[target], frame),
            phrase=most_common_phrase(phrases),
            count=len(voters),
        )
    except ValidationError as exc:  # e.g. an open frame named after a 70-letter word
        raise InputError(
            f"scene {scene}: {subject} {frame} {target}: {describe_validation_error(exc)}"
        ) from None


def most_common_phrase(phrases: Iterable[tuple[str, str]]) -> str:
    """The phrase the most annotators used; ties go to the alphabetically first."""
    counts = Counter(phrase for _, phrase in phrases)
    return min(counts, key=lambda p: (-counts[p], p))
