"""The 5-of-9 rule turning standardised labels into relationships files."""

from __future__ import annotations

import pytest

from annotate.analysis.aggregate import aggregate, most_common_phrase
from annotate.analysis.labels import RawLabel
from annotate.annotation_scene import SceneEntities, SceneEntity
from s3dsg.errors import InputError
from s3dsg.geometry import Box3D
from s3dsg.relations import RelationshipsFile

NINE = [f"a{i}" for i in range(1, 10)]


def entity(entity_id: str, point: tuple[float, float, float], human: bool = False) -> SceneEntity:
    lower = (point[0] - 0.3, point[1] - 0.3, 0.0)
    upper = (point[0] + 0.3, point[1] + 0.3, point[2] + 0.1)
    return SceneEntity(
        id=entity_id,
        class_name="person" if human else entity_id.split("_")[0],
        human=human,
        box=Box3D.from_bounds(lower, upper),
        point=point,
    )


# person_2 is 1 m from person_1's head (local); the tv 5 m away (remote); the sofa is far
# too, but SIT is a support frame and always local.
TABLE = SceneEntities(
    scene_id="s",
    entities=[
        entity("person_1", (0.0, 0.0, 1.6), human=True),
        entity("person_2", (1.0, 0.0, 1.6), human=True),
        entity("tv_1", (5.0, 0.0, 1.0)),
        entity("sofa_1", (4.0, 0.0, 0.4)),
    ],
)
TABLES = {"s": TABLE, "empty": SceneEntities(scene_id="empty", entities=TABLE.entities)}


def label(annotator: str, subject: str, target: str, phrase: str, scene: str = "s") -> RawLabel:
    return RawLabel(annotator=annotator, scene=scene, subject=subject, object=target, phrase=phrase)


def votes(n: int, subject: str, target: str, phrase: str, first: int = 0) -> list[RawLabel]:
    """The same label from n distinct annotators."""
    return [label(a, subject, target, phrase) for a in NINE[first : first + n]]


def test_five_of_nine_kept_four_dropped() -> None:
    labels = votes(5, "person_1", "person_2", "talking to") + votes(4, "person_1", "tv_1", "watching")
    result = aggregate(labels, TABLES)
    (relation,) = result.files["s"].relationships
    assert (relation.subject, relation.frame, relation.object) == ("person_1", "SPEAK", "person_2")
    assert relation.count == 5
    assert result.votes[("s", "person_1", "tv_1", "SEE")] == 4
    assert aggregate(labels, TABLES, min_agree=4).kept(4) == 2


def test_every_table_scene_has_a_file() -> None:
    result = aggregate(votes(5, "person_1", "person_2", "talking to"), TABLES)
    assert list(result.files) == ["empty", "s"]
    assert isinstance(result.files["empty"], RelationshipsFile)
    assert result.files["empty"].relationships == []
    assert result.files["empty"].scene_id == "empty"


def test_same_annotator_twice_counts_once() -> None:
    # a1 says it twice in different words (both SEE): still one vote, so 4 of 9
    labels = [*votes(4, "person_1", "tv_1", "watching"), label("a1", "person_1", "tv_1", "looking at")]
    result = aggregate(labels, TABLES)
    assert result.votes == {("s", "person_1", "tv_1", "SEE"): 4}
    assert result.files["s"].relationships == []


def test_kind_from_geometry() -> None:
    labels = (
        votes(5, "person_1", "person_2", "talking to")
        + votes(6, "person_1", "tv_1", "watching")
        + votes(5, "person_2", "sofa_1", "sitting on")
    )
    kinds = {
        (r.subject, r.frame, r.object): r.kind for r in aggregate(labels, TABLES).files["s"].relationships
    }
    assert kinds == {
        ("person_1", "SPEAK", "person_2"): "local",
        ("person_1", "SEE", "tv_1"): "remote",
        ("person_2", "SIT", "sofa_1"): "local",
    }


def test_order_is_subject_object_frame() -> None:
    labels = (
        votes(5, "person_2", "sofa_1", "sitting on")
        + votes(5, "person_1", "tv_1", "watching")
        + votes(5, "person_1", "tv_1", "reading")
        + votes(5, "person_1", "person_2", "talking to")
    )
    relations = aggregate(labels, TABLES).files["s"].relationships
    assert [r.key for r in relations] == [
        ("person_1", "person_2", "SPEAK"),
        ("person_1", "tv_1", "READ"),
        ("person_1", "tv_1", "SEE"),
        ("person_2", "sofa_1", "SIT"),
    ]


def test_phrase_is_the_most_common_then_alphabetical() -> None:
    labels = (
        votes(3, "person_1", "person_2", "talking to")
        + votes(2, "person_1", "person_2", "chatting with", first=3)
        + votes(2, "person_1", "person_2", "speaking to", first=5)
    )
    (relation,) = aggregate(labels, TABLES).files["s"].relationships
    assert (relation.phrase, relation.count) == ("talking to", 7)
    # a repeated label from one annotator does not sway the phrase; ties go to a-z order
    tied = votes(2, "person_1", "person_2", "talking to") + votes(
        3, "person_1", "person_2", "chatting with", first=2
    )
    tied += [label("a1", "person_1", "person_2", "talking to")] * 3
    tied += [label("a3", "person_1", "person_2", "talking to")]
    (relation,) = aggregate(tied, TABLES).files["s"].relationships
    assert relation.phrase == "chatting with"
    assert most_common_phrase([("a", "b"), ("c", "a")]) == "a"


def test_open_and_negated_frames_are_aggregated_as_they_come() -> None:
    labels = votes(5, "person_1", "tv_1", "juggling") + votes(5, "person_1", "tv_1", "is not watching")
    frames = [r.frame for r in aggregate(labels, TABLES).files["s"].relationships]
    assert frames == ["JUGGLE", "NOT_SEE"]


def test_histogram_kept_and_per_frame() -> None:
    labels = (
        votes(9, "person_1", "person_2", "talking to")
        + votes(6, "person_1", "tv_1", "watching")
        + votes(5, "person_2", "sofa_1", "sitting on")
        + votes(4, "person_2", "tv_1", "watching")
        + votes(1, "person_2", "person_1", "talking to")
        + votes(1, "person_1", "sofa_1", "sitting on")
    )
    result = aggregate(labels, TABLES)
    assert result.histogram() == {1: 2, 2: 0, 3: 0, 4: 1, 5: 1, 6: 1, 7: 0, 8: 0, 9: 1}
    assert result.histogram(max_votes=4) == {1: 2, 2: 0, 3: 0, 4: 1}
    assert (result.kept(4), result.kept(5), result.kept(6)) == (4, 3, 2)
    assert result.per_frame() == {"SEE": 1, "SIT": 1, "SPEAK": 1}
    report = result.report()
    assert "kept 3 relations" in report
    assert "at least 4: 4, at least 5: 3 (current), at least 6: 2" in report
    assert "   9       1  " in report  # histogram row: votes, candidates, bar
    assert len(report.splitlines()) == 2 + 3 + 1 + 9 + 1


def test_unknown_scene_or_entity_is_input_error() -> None:
    with pytest.raises(InputError, match="scene s: object 'lamp_9'"):
        aggregate([label("a1", "person_1", "lamp_9", "watching")], TABLES)
    with pytest.raises(InputError, match="scene s: subject 'ghost_1'"):
        aggregate([label("a1", "ghost_1", "tv_1", "watching")], TABLES)
    with pytest.raises(InputError, match=r"scene other: .*no entity table"):
        aggregate([label("a1", "person_1", "tv_1", "watching", scene="other")], TABLES)
    with pytest.raises(InputError, match="subject 'tv_1' is not a person"):
        aggregate([label("a1", "tv_1", "person_1", "watching")], TABLES)
    with pytest.raises(InputError, match="min_agree"):
        aggregate([], TABLES, min_agree=0)


def test_bad_phrase_names_annotator() -> None:
    with pytest.raises(InputError, match="scene s, annotator a7: no words"):
        aggregate([label("a7", "person_1", "tv_1", "---")], TABLES)


def test_labels_may_be_any_object_with_the_fields() -> None:
    class Plain:
        def __init__(self, annotator: str) -> None:
            self.annotator, self.scene, self.subject = annotator, "s", "person_1"
            self.object, self.phrase = "person_2", "talking to"

    result = aggregate((Plain(a) for a in NINE[:5]), TABLES)  # a generator, read once
    assert result.kept(5) == 1
    assert result.n_annotators == 5
