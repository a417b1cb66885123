"""Simulated annotators: labels derived from a scene's ground truth, with a controlled noise model.

Protocol studies (how many annotators, which agreement threshold) and tests need labels whose
truth is known. `simulate` logs accounts `sim01`..`simNN` into a `LabelStore` and writes, for
each one, a label per ground-truth relation through the same store API the web app uses, in
varied wordings, with errors drawn at a given rate.

The noise model, for noise p, independently per ground-truth relation and annotator:

    correct       prob 1 - p      the relation, in a paraphrase of its frame
    missed        prob p / 4      nothing written
    wrong_target  prob p / 4      the frame, but another target of the scene (a person included)
    wrong_frame   prob p / 4      the target, but a phrase of another benchmark frame: half
                                  the time one people confuse it with (SPEAK for LISTEN,
                                  REST for SIT, ...), else any other
    spurious      prob p / 4      the relation as when correct, plus one extra label of the same
                                  subject: a random target and a random benchmark frame

So a relation is labelled right with prob 1 - 3p/4, wrong labels come at 3p/4 per relation, and
the expected number of labels per relation is exactly 1 at any p. A label the store refuses as
a duplicate (same subject, target and frame as one the annotator already has) is skipped and
counted, e.g. a wrong frame that happens to be another true relation's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import Literal

import numpy as np
from lemminflect import getInflection

from annotate.annotation_scene import AnnotationScene, SceneEntity
from annotate.db.store import Annotator, DuplicateLabel, LabelStore
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import canonicalize
from s3dsg.frames.inventory import BENCHMARK_FRAMES, Frame, default_inventory
from s3dsg.relations import Relation

ErrorType = Literal["missed", "wrong_target", "wrong_frame", "spurious"]
ERROR_TYPES: tuple[ErrorType, ...] = ("missed", "wrong_target", "wrong_frame", "spurious")
NAME_PREFIX = "sim"
CONFUSION_SHARE = 0.5  # of wrong frames, the share drawn from the frame's usual confusions
CONFUSIONS: dict[str, tuple[str, ...]] = {
    "SPEAK": ("LISTEN",), "LISTEN": ("SPEAK",), "SEE": ("READ", "USE"), "READ": ("SEE",),
    "USE": ("SEE", "INTERACT"), "INTERACT": ("SPEAK", "USE"), "SIT": ("REST",), "REST": ("SIT", "LIE"),
    "LIE": ("REST",), "COOK": ("USE",), "STAND": ("INTERACT",),
}  # fmt: skip
MAX_LEMMAS = 8  # the inventory lists common verbs first; rarer ones make odd paraphrases

# The preposition a frame's verbs usually take before their target ("" for none) ...
FRAME_PREPOSITIONS: dict[str, tuple[str, ...]] = {
    "COOK": ("at", "on"), "INTERACT": ("with",), "LIE": ("on",), "LISTEN": ("to",), "READ": ("",),
    "REST": ("on",), "SEE": ("",), "SIT": ("on",), "SPEAK": ("to", "with"), "STAND": ("by", "next to"),
    "USE": ("",),
}  # fmt: skip
# ... and the verbs that differ from their frame's rule.
LEMMA_PREPOSITIONS: dict[str, tuple[str, ...]] = {
    "look": ("at",), "gaze": ("at",), "stare": ("at",), "glance": ("at",), "peer": ("at",),
    "peek": ("at",), "chat": ("with",), "converse": ("with",), "discuss": ("with",), "argue": ("with",),
    "tell": ("",), "address": ("",), "hug": ("",), "greet": ("",), "kiss": ("",),
    "help": ("",), "comfort": ("",), "embrace": ("",), "wave": ("at", "to"), "cook": ("at", "on", ""),
    "hear": ("",), "overhear": ("",), "eavesdrop": ("on",),
}  # fmt: skip
SKIP_LEMMAS = {"seat", "say", "eye"}  # "is seating on", "is saying": no annotator writes them
# Inventory phrases are lemmas with articles dropped; a few read badly when only inflected.
PHRASE_SURFACES = {
    "shake hand": "shaking hands",
    "hold hand": "holding hands",
    "put foot up": "putting feet up",
}
PHRASE_PREPOSITIONS = {"SPEAK": "with"}  # "having a chat with", not "... to"
# A phrase ending in one of these needs no preposition of its frame ("looking after", "playing with").
PHRASE_ENDINGS = {"with", "to", "at", "on", "for", "by", "through", "over", "after"}
LIGHT_VERBS = {"have", "take", "hold", "grab"}  # "having a chat with": they want an article
VERB_TEMPLATES = (
    "{ing}{p}",
    "is {ing}{p}",
    "{s}{p}",
    "keeps {ing}{p}",
    "has been {ing}{p}",
    "is quietly {ing}{p}",
)
POSTURE_TEMPLATES = ("{past}{p}", "is {ing}{p}")  # "sat on", for SIT, STAND and LIE
POSTURE_FRAMES = {"SIT", "STAND", "LIE"}


@dataclass
class SimulationReport:
    """What one `simulate` call did."""

    scene_id: str
    annotators: list[str]
    relations: int  # ground-truth relations each annotator saw
    labels_written: int = 0
    correct: int = 0  # ground-truth relations labelled right (spurious cases included)
    errors: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ERROR_TYPES, 0))
    duplicates_skipped: int = 0

    def summary(self) -> str:
        """Lines for the CLI."""
        errors = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in self.errors.items())
        return (
            f"{len(self.annotators)} simulated annotators ({self.annotators[0]}..{self.annotators[-1]}) "
            f"labelled {self.relations} ground-truth relations of {self.scene_id}\n"
            f"  labels written {self.labels_written}, right {self.correct}, {errors}, "
            f"duplicates skipped {self.duplicates_skipped}"
        )


@dataclass(frozen=True)
class Draft:
    """A label an annotator means to write."""

    subject: str
    object: str
    phrase: str


# --- paraphrases -----------------------------------------------------------------------------


@cache
def paraphrases(frame: str) -> tuple[str, ...]:
    """Varied wordings of `frame` that the canonicaliser maps back to it; () if none."""
    entry = default_inventory().get(frame)
    candidates = _candidate_phrases(entry) if entry is not None else [frame.lower().replace("_", " ")]
    kept = [p for p in dict.fromkeys(candidates) if _maps_to(p, frame)]  # dict: dedupe, keep order
    return tuple(kept)


def _maps_to(phrase: str, frame: str) -> bool:
    try:
        return canonicalize(phrase).frame == frame
    except InputError:
        return False


def _candidate_phrases(frame: Frame) -> list[str]:
    """Verb lemmas through the templates, then the inventory's multi-word phrases."""
    out: list[str] = []
    templates = POSTURE_TEMPLATES + VERB_TEMPLATES[:3] if frame.name in POSTURE_FRAMES else VERB_TEMPLATES
    for lemma in frame.lemmas[:MAX_LEMMAS]:
        forms = None if lemma in SKIP_LEMMAS else _inflections(lemma)
        if forms is None:
            continue
        for prep in LEMMA_PREPOSITIONS.get(lemma, FRAME_PREPOSITIONS.get(frame.name, ("",))):
            out += [t.format(**forms, p=f" {prep}" if prep else "") for t in templates]
    for phrase in frame.phrases:
        out += _phrase_wordings(frame.name, phrase)
    return out


def _inflections(lemma: str) -> dict[str, str] | None:
    forms = {tag: getInflection(lemma, tag=tag) for tag in ("VBG", "VBZ", "VBD")}
    if not all(forms.values()):
        return None
    return {"ing": forms["VBG"][0], "s": forms["VBZ"][0], "past": forms["VBD"][0]}


def _phrase_wordings(frame: str, phrase: str) -> list[str]:
    """'have chat' -> 'having a chat with', 'is having a chat with'."""
    words = phrase.split()
    forms = _inflections(words[0])
    if forms is None or words[0] == "be":  # "being on phone" reads badly
        return []
    rest = words[1:]
    if words[0] in LIGHT_VERBS and len(rest) == 1:
        rest = ["a", *rest]
    body = PHRASE_SURFACES.get(phrase, " ".join([forms["ing"], *rest]))
    prep = PHRASE_PREPOSITIONS.get(frame, FRAME_PREPOSITIONS.get(frame, ("",))[0])
    if prep and words[-1] not in PHRASE_ENDINGS:
        body += f" {prep}"
    return [body, f"is {body}"]


# --- accounts --------------------------------------------------------------------------------


def annotator_names(n: int) -> list[str]:
    """sim01, sim02, ...: zero-padded to at least two digits so they sort."""
    width = max(2, len(str(n)))
    return [f"{NAME_PREFIX}{i:0{width}d}" for i in range(1, n + 1)]


def log_in(store: LabelStore, names: list[str]) -> list[Annotator]:
    """Create missing accounts, give existing ones a fresh token, and log every one in."""
    existing = set(store.annotator_names())
    tokens = store.add_annotators([n for n in names if n not in existing]) if set(names) - existing else {}
    tokens |= {n: store.reset_token(n) for n in names if n in existing}
    return [store.authenticate(n, tokens[n]) for n in names]


# --- one annotator's labels ------------------------------------------------------------------


def plan_labels(
    scene: AnnotationScene, rng: np.random.Generator, noise: float, report: SimulationReport
) -> list[Draft]:
    """One annotator's labels for every ground-truth relation, errors counted in `report`."""
    drafts: list[Draft] = []
    for relation in scene.ground_truth or []:
        error = ERROR_TYPES[rng.integers(len(ERROR_TYPES))] if rng.random() < noise else None
        if error is None or error == "spurious":
            drafts.append(Draft(relation.subject, relation.object, _pick(rng, _wordings(relation))))
            report.correct += 1
        if error is not None:
            report.errors[error] += 1
            drafts += _erroneous(scene, relation, error, rng)
    return drafts


def _erroneous(scene: AnnotationScene, relation: Relation, error: ErrorType, rng) -> list[Draft]:
    """The label an error gives instead of, or (spurious) besides, the true one."""
    subject = relation.subject
    if error == "missed":
        return []
    if error == "wrong_target":
        others = _targets(scene, subject, exclude=relation.object)
        target = others[rng.integers(len(others))].id if others else relation.object
        frame = (
            relation.frame if others else _other_frame(relation.frame, rng)
        )  # no other target: err on frame
        return [Draft(subject, target, _pick(rng, paraphrases(frame)))]
    if error == "wrong_frame":
        return [Draft(subject, relation.object, _pick(rng, paraphrases(_other_frame(relation.frame, rng))))]
    targets = _targets(scene, subject)
    target = targets[rng.integers(len(targets))].id
    frame = BENCHMARK_FRAMES[rng.integers(len(BENCHMARK_FRAMES))]
    return [Draft(subject, target, _pick(rng, paraphrases(frame)))]


def _targets(scene: AnnotationScene, subject: str, exclude: str | None = None) -> list[SceneEntity]:
    return [e for e in scene.targets if e.id not in (subject, exclude)]


def _other_frame(frame: str, rng: np.random.Generator) -> str:
    """A frame people mistake for `frame` (half the time), else any other benchmark frame.

    Shared confusions (talking or listening, sitting or resting) are what make real panels
    agree on a wrong frame; errors spread evenly over all frames would never reach a quorum.
    """
    confusable = CONFUSIONS.get(frame, ())
    if confusable and rng.random() < CONFUSION_SHARE:
        return confusable[rng.integers(len(confusable))]
    choices = [f for f in BENCHMARK_FRAMES if f != frame]
    return choices[rng.integers(len(choices))]


def _wordings(relation: Relation) -> tuple[str, ...]:
    """Paraphrases of the relation's frame; for an open frame, its own phrase if that maps back."""
    found = paraphrases(relation.frame)
    if not found and relation.phrase and _maps_to(relation.phrase, relation.frame):
        found = (relation.phrase,)
    if not found:
        raise InputError(f"no phrase maps to frame {relation.frame}: cannot simulate its labels")
    return found


def _pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    return options[rng.integers(len(options))]


# --- the whole panel -------------------------------------------------------------------------


def simulate(
    store: LabelStore, scene: AnnotationScene, annotators: int = 9, seed: int = 0, noise: float = 0.0
) -> SimulationReport:
    """Label `scene` as `annotators` simulated annotators would; see the module doc for the noise model.

    Every random draw comes from one PCG64 generator seeded with `seed` (a child per annotator),
    so the same seed, scene and noise give the same labels.
    """
    if scene.ground_truth is None:
        raise InputError(f"{scene.root}: no relationships.json, so no ground truth to simulate from")
    if annotators < 1:
        raise InputError(f"annotators must be at least 1, got {annotators}")
    if not 0.0 <= noise <= 1.0:
        raise InputError(f"noise must be between 0 and 1, got {noise}")
    for relation in scene.ground_truth:
        _wordings(relation)  # fail before writing anything
    store.register_scene(scene)
    names = annotator_names(annotators)
    report = SimulationReport(scene.scene_id, names, len(scene.ground_truth))
    rng = np.random.Generator(np.random.PCG64(seed))
    for who, child in zip(log_in(store, names), rng.spawn(annotators), strict=True):
        for draft in plan_labels(scene, child, noise, report):
            _write(store, who, scene.scene_id, draft, report)
    return report


def _write(store: LabelStore, who: Annotator, scene_id: str, draft: Draft, report: SimulationReport) -> None:
    try:
        store.add_label(who, scene_id, draft.subject, draft.object, draft.phrase)
    except DuplicateLabel:  # a spurious label may repeat one the annotator already gave
        report.duplicates_skipped += 1
        return
    report.labels_written += 1
