"""Inter-annotator agreement on relation labels, after standardisation to frames.

Relation annotation is multi-label: an annotator says which relations hold, not one value
per item. We measure it the usual way, by turning it into binary decisions:

- the **units** are the candidates (scene, subject, object, frame) that any annotator gave;
- an annotator who labelled anything in a scene has, for each unit of that scene, the value
  1 if they gave that candidate and 0 if not;
- an annotator with no labels in a scene is *missing* (np.nan) for its units: they did not
  see it, which is not the same as saying no relation holds.

Krippendorff's alpha (nominal) handles missing values; Fleiss' kappa needs the same number
of raters on every unit and is reported only then.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from annotate.analysis.aggregate import DEFAULT_MIN_AGREE, Candidate, LabelLike, Tally, tally
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import Canonicalizer
from s3dsg.io import atomic_write_bytes

MAX_NAME = 12  # characters of an annotator name in the text table


@dataclass
class AgreementReport:
    """Agreement numbers; None (or nan in arrays) where a measure is undefined."""

    alpha: float | None
    alpha_per_frame: dict[str, float | None]
    fleiss_kappa: float | None
    fleiss_note: str | None  # why Fleiss' kappa is None
    annotators: list[str]
    pairwise: np.ndarray  # (A, A): share of shared units with the same value; nan: none shared
    consensus: dict[str, tuple[float, float, float]]  # annotator -> (precision, recall, f1)
    min_agree: int = DEFAULT_MIN_AGREE
    n_units: int = 0
    units_per_frame: dict[str, int] = field(default_factory=dict)

    def table(self) -> str:
        """A plain-text table of every number in the report."""
        lines = [
            f"{len(self.annotators)} annotators, {self.n_units} units (scene, subject, object, frame)",
            f"Krippendorff's alpha (nominal): {_fmt(self.alpha)}",
            f"Fleiss' kappa: {_fmt(self.fleiss_kappa)}"
            + (f"  ({self.fleiss_note})" if self.fleiss_note else ""),
            "alpha per frame:",
        ]
        width = max((len(f) for f in self.alpha_per_frame), default=0)
        for frame, value in self.alpha_per_frame.items():
            n = self.units_per_frame.get(frame, 0)
            lines.append(f"  {frame:<{width}}  {_fmt(value):>6}  ({n} unit{'' if n == 1 else 's'})")
        lines += ["pairwise agreement (share of shared units with the same value):", *self._pairwise_lines()]
        lines.append(f"against the consensus (candidates with at least {self.min_agree} votes):")
        names = [n[:MAX_NAME] for n in self.annotators]
        width = max(len(n) for n in [*names, "annotator"])
        lines.append(f"  {'annotator':<{width}}  precision  recall      f1")
        for name, short in zip(self.annotators, names, strict=True):
            p, r, f = self.consensus[name]
            lines.append(f"  {short:<{width}}  {_fmt(p):>9}  {_fmt(r):>6}  {_fmt(f):>6}")
        return "\n".join(lines)

    def _pairwise_lines(self) -> list[str]:
        names = [n[:MAX_NAME] for n in self.annotators]
        width = max(5, *(len(n) for n in names))
        out = ["  " + " " * width + "".join(f"  {n:>{width}}" for n in names)]
        for name, row in zip(names, self.pairwise, strict=True):
            out.append(f"  {name:<{width}}" + "".join(f"  {_fmt(v, 2):>{width}}" for v in row))
        return out


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def agreement(
    labels: Iterable[LabelLike],
    min_agree: int = DEFAULT_MIN_AGREE,
    canonicalizer: Canonicalizer | None = None,
) -> AgreementReport:
    """Krippendorff's alpha, Fleiss' kappa, pairwise and consensus agreement of the labels."""
    if min_agree < 1:
        raise InputError(f"min_agree must be at least 1, got {min_agree}")
    counted = tally(labels, canonicalizer)
    if not counted.voters:
        raise InputError("no labels to measure agreement on")
    annotators = counted.annotators
    if len(annotators) < 2:
        raise InputError(f"agreement needs at least 2 annotators; the labels have one ({annotators[0]})")
    units = sorted(counted.voters)
    matrix = reliability_matrix(counted, annotators, units)
    frames = np.array([u[3] for u in units])
    per_frame = {f: alpha_or_none(matrix[:, frames == f]) for f in sorted(set(frames.tolist()))}
    kappa, note = fleiss_or_none(matrix)
    return AgreementReport(
        alpha=alpha_or_none(matrix),
        alpha_per_frame=per_frame,
        fleiss_kappa=kappa,
        fleiss_note=note,
        annotators=annotators,
        pairwise=pairwise_agreement(matrix),
        consensus=consensus_scores(counted, annotators, min_agree),
        min_agree=min_agree,
        n_units=len(units),
        units_per_frame={f: int((frames == f).sum()) for f in per_frame},
    )


def reliability_matrix(counted: Tally, annotators: list[str], units: list[Candidate]) -> np.ndarray:
    """(annotators, units): 1 gave it, 0 saw the scene but did not, nan never labelled the scene."""
    row = {a: i for i, a in enumerate(annotators)}
    matrix = np.full((len(annotators), len(units)), np.nan)
    columns_of: dict[str, list[int]] = {}
    for j, unit in enumerate(units):
        columns_of.setdefault(unit[0], []).append(j)
    for scene, columns in columns_of.items():
        rows = [row[a] for a in counted.scene_annotators[scene]]
        matrix[np.ix_(rows, columns)] = 0.0
    for j, unit in enumerate(units):
        matrix[[row[a] for a in counted.voters[unit]], j] = 1.0
    return matrix


def alpha_or_none(matrix: np.ndarray) -> float | None:
    """Nominal Krippendorff's alpha; None where undefined (one value, or no unit with two raters)."""
    import krippendorff

    values = matrix[~np.isnan(matrix)]
    pairable = (~np.isnan(matrix)).sum(axis=0) >= 2
    # all-equal values leave no expected disagreement: alpha is 0/0, not perfect agreement
    if len(np.unique(values)) < 2 or not pairable.any():
        return None
    value = float(krippendorff.alpha(reliability_data=matrix, level_of_measurement="nominal"))
    return value if math.isfinite(value) else None


def fleiss_or_none(matrix: np.ndarray) -> tuple[float | None, str | None]:
    """Fleiss' kappa with the reason where it is not defined."""
    from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa

    raters = (~np.isnan(matrix)).sum(axis=0)
    if raters.min() != raters.max():
        return None, f"units have {raters.min()} to {raters.max()} raters; Fleiss' kappa needs equal numbers"
    n = int(raters[0])
    if n < 2:
        return None, "every unit has fewer than 2 raters"
    # column-major walk of the non-missing values: each unit's n ratings in a row
    ratings = matrix.T[~np.isnan(matrix.T)].reshape(-1, n).astype(int)
    if len(np.unique(ratings)) < 2:
        return None, "every rating is the same value; kappa is undefined"
    table, _ = aggregate_raters(ratings)
    return float(fleiss_kappa(table, method="fleiss")), None


def pairwise_agreement(matrix: np.ndarray) -> np.ndarray:
    """(A, A) share of units both annotators rated where they gave the same value."""
    rated = (~np.isnan(matrix)).astype(float)
    ones, zeros = (matrix == 1).astype(float), (matrix == 0).astype(float)
    shared = rated @ rated.T
    same = ones @ ones.T + zeros @ zeros.T
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(shared > 0, same / shared, np.nan)
    np.fill_diagonal(out, 1.0)
    return out


def consensus_scores(
    counted: Tally, annotators: list[str], min_agree: int
) -> dict[str, tuple[float, float, float]]:
    """Each annotator's candidates against the consensus, over the scenes they labelled.

    Recall counts only consensus candidates in scenes the annotator labelled (elsewhere they
    are missing, as in alpha); it is nan where those scenes have no consensus candidate.
    """
    consensus = {c for c, v in counted.voters.items() if len(v) >= min_agree}
    out = {}
    for a in annotators:
        given = {c for c, v in counted.voters.items() if a in v}
        reachable = {c for c in consensus if a in counted.scene_annotators[c[0]]}
        hits = len(given & consensus)
        precision = hits / len(given)
        recall = hits / len(reachable) if reachable else math.nan
        out[a] = (precision, recall, _f1(precision, recall))
    return out


def _f1(precision: float, recall: float) -> float:
    if math.isnan(recall):
        return math.nan
    return 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)


def save_heatmap(report: AgreementReport, path: str | Path) -> Path:
    """A PNG heat map of the pairwise agreement matrix, written atomically."""
    import matplotlib

    matplotlib.use("Agg")  # no display: render off-screen
    from matplotlib.figure import Figure

    n = len(report.annotators)
    size = 1.5 + 0.55 * n
    figure = Figure(figsize=(size + 1.2, size))
    axes = figure.add_subplot()
    image = axes.imshow(np.ma.masked_invalid(report.pairwise), vmin=0.0, vmax=1.0, cmap="viridis")
    axes.set_xticks(range(n), report.annotators, rotation=45, ha="right")
    axes.set_yticks(range(n), report.annotators)
    axes.set_title("pairwise agreement")
    if n <= 16:  # values stay legible up to about this many annotators
        for i in range(n):
            for j in range(n):
                value = report.pairwise[i, j]
                colour = "white" if not math.isnan(value) and value < 0.6 else "black"  # dark cells
                axes.text(j, i, _fmt(value, 2), ha="center", va="center", fontsize=7, color=colour)
    figure.colorbar(image, ax=axes)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    return atomic_write_bytes(path, buffer.getvalue())
