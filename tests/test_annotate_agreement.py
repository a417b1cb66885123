"""Inter-annotator agreement, checked against the reference packages and by hand."""

from __future__ import annotations

import math

import krippendorff
import numpy as np
import pytest
from PIL import Image
from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa

from annotate.analysis.agreement import agreement, save_heatmap
from annotate.analysis.labels import RawLabel
from s3dsg.errors import InputError

nan = np.nan


def label(annotator: str, target: str, phrase: str, scene: str = "s") -> RawLabel:
    return RawLabel(annotator=annotator, scene=scene, subject="person_1", object=target, phrase=phrase)


# Units, in sorted order: (s, person_1, person_2, SPEAK), (s, person_1, tv_1, READ),
# (s, person_1, tv_1, SEE). a gives SPEAK and READ, b SPEAK, c SPEAK and SEE.
TINY = [
    label("a", "person_2", "talking to"),
    label("a", "tv_1", "reading"),
    label("b", "person_2", "chatting with"),
    label("c", "person_2", "talks to"),
    label("c", "tv_1", "watching"),
]
TINY_MATRIX = np.array([[1, 1, 0], [1, 0, 0], [1, 0, 1]], dtype=float)


def test_alpha_and_kappa_match_the_packages_and_hand_values() -> None:
    report = agreement(TINY, min_agree=2)
    assert report.annotators == ["a", "b", "c"]
    assert report.n_units == 3
    expected = krippendorff.alpha(reliability_data=TINY_MATRIX, level_of_measurement="nominal")
    assert report.alpha == pytest.approx(expected)
    # by hand: coincidences o11 = 3, o10 = o01 = 2, o00 = 2; n1 = 5, n0 = 4, n = 9;
    # D_o = 4/9, D_e = 2 * 5 * 4 / (9 * 8) = 5/9, alpha = 1 - 0.8
    assert report.alpha == pytest.approx(0.2)
    table, _ = aggregate_raters(TINY_MATRIX.T.astype(int))
    assert report.fleiss_kappa == pytest.approx(fleiss_kappa(table, method="fleiss"))
    # by hand: P_i = 1, 1/3, 1/3 so P = 5/9; P_e = (4/9)^2 + (5/9)^2 = 41/81; kappa = 4/40
    assert report.fleiss_kappa == pytest.approx(0.1)
    assert report.fleiss_note is None


def test_per_frame_alpha() -> None:
    report = agreement(TINY, min_agree=2)
    # SPEAK: all three gave it, a single value: undefined; READ and SEE have one unit each
    assert report.alpha_per_frame["SPEAK"] is None
    for frame, column in (("READ", 1), ("SEE", 2)):
        expected = krippendorff.alpha(
            reliability_data=TINY_MATRIX[:, [column]], level_of_measurement="nominal"
        )
        assert report.alpha_per_frame[frame] == pytest.approx(expected)
        assert report.alpha_per_frame[frame] == pytest.approx(0.0)  # D_o = D_e = 2/3 by hand
    assert list(report.alpha_per_frame) == ["READ", "SEE", "SPEAK"]


def test_perfect_agreement_has_no_disagreement_anywhere() -> None:
    labels = [label(a, "person_2", "talking to") for a in "abc"]
    labels += [label(a, "tv_1", "watching") for a in "abc"]
    report = agreement(labels)
    # every value is 1: no expected disagreement, so alpha and kappa are 0/0, not 1
    assert report.alpha is None
    assert report.fleiss_kappa is None
    assert "same value" in (report.fleiss_note or "")
    assert np.array_equal(report.pairwise, np.ones((3, 3)))
    assert agreement(labels, min_agree=3).consensus["a"] == (1.0, 1.0, 1.0)
    # min_agree 5 > 3 annotators: no consensus, nothing given is in it, recall is undefined
    precision, recall, f1 = report.consensus["a"]
    assert precision == 0.0 and math.isnan(recall) and math.isnan(f1)


def test_pairwise_and_consensus_by_hand() -> None:
    report = agreement(TINY, min_agree=2)
    third, two_thirds = 1 / 3, 2 / 3
    expected = np.array([[1, two_thirds, third], [two_thirds, 1, two_thirds], [third, two_thirds, 1]])
    np.testing.assert_allclose(report.pairwise, expected)
    # consensus with min_agree 2 is SPEAK only (3 votes); READ and SEE have one each
    assert report.consensus["a"] == pytest.approx((0.5, 1.0, 2 / 3))
    assert report.consensus["b"] == pytest.approx((1.0, 1.0, 1.0))
    assert report.consensus["c"] == pytest.approx((0.5, 1.0, 2 / 3))


def test_missing_annotator_is_nan_and_fleiss_needs_equal_raters() -> None:
    # scene t: a and b only; c never labelled t, so c is missing there, not "no relation"
    labels = [
        *TINY,
        label("a", "person_2", "talking to", scene="t"),
        label("b", "tv_1", "reading", scene="t"),
    ]
    report = agreement(labels, min_agree=2)
    # units sorted: s SPEAK, s READ, s SEE, t SPEAK (person_2), t READ (tv_1)
    matrix = np.array(
        [
            [1, 1, 0, 1, 0],
            [1, 0, 0, 0, 1],
            [1, 0, 1, nan, nan],
        ]
    )
    assert report.alpha == pytest.approx(
        krippendorff.alpha(reliability_data=matrix, level_of_measurement="nominal")
    )
    assert report.fleiss_kappa is None
    assert "2 to 3 raters" in (report.fleiss_note or "")
    # pairwise over shared units only: a-c share the 3 units of scene s
    assert report.pairwise[0, 2] == pytest.approx(1 / 3)
    assert report.pairwise[0, 1] == pytest.approx(2 / 5)
    # c's recall counts only the consensus of scene s (SPEAK), where c labelled
    assert report.consensus["c"] == pytest.approx((0.5, 1.0, 2 / 3))
    assert report.consensus["a"][0] == pytest.approx(1 / 3)


def test_no_shared_units_is_nan() -> None:
    labels = [label("a", "tv_1", "watching"), label("b", "tv_1", "reading", scene="t")]
    report = agreement(labels)
    assert math.isnan(report.pairwise[0, 1])
    assert report.pairwise[0, 0] == 1.0
    assert report.alpha is None  # no unit has two raters
    assert math.isnan(report.consensus["a"][1])  # no consensus to recall
    assert "n/a" in report.table()


def test_table_lists_everything() -> None:
    text = agreement(TINY, min_agree=2).table()
    assert "Krippendorff's alpha (nominal): 0.200" in text
    assert "Fleiss' kappa: 0.100" in text
    assert "  SPEAK     n/a  (1 unit)" in text
    assert "  a       1.00   0.67   0.33" in text
    assert "  b              1.000   1.000   1.000" in text


def test_no_labels_or_one_annotator_is_input_error() -> None:
    with pytest.raises(InputError, match="no labels to measure agreement on"):
        agreement([])
    with pytest.raises(InputError, match="at least 2 annotators"):
        agreement([label("a", "tv_1", "watching")])
    with pytest.raises(InputError, match="min_agree"):
        agreement(TINY, min_agree=0)


def test_heatmap_is_a_png(tmp_path) -> None:
    path = save_heatmap(agreement(TINY, min_agree=2), tmp_path / "plots" / "pairwise.png")
    assert path == tmp_path / "plots" / "pairwise.png"
    with Image.open(path) as image:
        assert image.format == "PNG"
        image.verify()
    assert [p.name for p in path.parent.iterdir()] == ["pairwise.png"]  # no temporary left
