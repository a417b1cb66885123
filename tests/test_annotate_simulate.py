"""Simulated annotators: noise-free panels aggregate to the ground truth, noise gives each error type."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from dataset_fixture import make_dataset

from annotate.analysis.aggregate import aggregate
from annotate.annotation_scene import AnnotationScene, load_scene
from annotate.db import store as store_module
from annotate.db.store import LabelStore
from annotate.simulate import ERROR_TYPES, annotator_names, paraphrases, simulate
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import canonicalize
from s3dsg.frames.inventory import BENCHMARK_FRAMES, default_inventory
from s3dsg.io import write_model
from synth.config import load_config
from synth.home.compose import compose

NAMES = [f"sim0{i}" for i in range(1, 10)]


@pytest.fixture(scope="module", autouse=True)
def cheap_token_hashing():
    """Every simulated login costs the store's deliberately slow scrypt (about 40 ms) twice."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(store_module, "SCRYPT", {"n": 2**4, "r": 8, "p": 1})
        yield


@pytest.fixture(scope="module")
def fixture_scene(tmp_path_factory) -> AnnotationScene:
    root = make_dataset(tmp_path_factory.mktemp("fixture") / "room", frames=1, width=16, height=12)
    return load_scene(root, with_points=False)


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory) -> AnnotationScene:
    """A composed tiny home (seed 7: people talking, so people are targets too); scene files only."""
    record = compose(load_config("tiny"), 7).record
    root = tmp_path_factory.mktemp("tiny")
    write_model(root / "scene.json", record)
    write_model(root / "relationships.json", record.relationships_file())
    return load_scene(root, with_points=False)


@pytest.fixture
def store(tmp_path: Path) -> LabelStore:
    return LabelStore(tmp_path / "labels.db")


def edges(relations, scene: AnnotationScene) -> set[tuple[str, str, str, str]]:
    return {(r.subject, r.frame, r.object, r.kind) for r in relations}


def kept(store: LabelStore, scene: AnnotationScene, min_agree: int = 5) -> set[tuple[str, str, str, str]]:
    result = aggregate(store.all_labels(), {scene.scene_id: scene.table()}, min_agree=min_agree)
    return edges(result.files[scene.scene_id].relationships, scene)


def written(store: LabelStore) -> list[tuple[str, str, str, str]]:
    return [(lb.annotator, lb.subject, lb.object, lb.phrase) for lb in store.all_labels()]


def test_noise_free_composed_scene_aggregates_to_the_ground_truth(tiny_scene, store) -> None:
    report = simulate(store, tiny_scene)
    assert kept(store, tiny_scene) == edges(tiny_scene.ground_truth, tiny_scene)
    n = len(tiny_scene.ground_truth)
    assert report.labels_written == report.correct == 9 * n
    assert report.errors == dict.fromkeys(ERROR_TYPES, 0) and report.duplicates_skipped == 0
    assert any(r.object.startswith("person") for r in tiny_scene.ground_truth)


def test_noise_free_fixture_dataset_aggregates_to_the_ground_truth(fixture_scene, store) -> None:
    simulate(store, fixture_scene)
    assert kept(store, fixture_scene) == edges(fixture_scene.ground_truth, fixture_scene)


def test_labels_go_through_the_store_with_varied_phrases(tiny_scene, store) -> None:
    simulate(store, tiny_scene)
    labels = store.all_labels(tiny_scene.scene_id)
    assert {lb.annotator for lb in labels} == set(NAMES) == set(store.annotator_names())
    assert store.scene_ids() == [tiny_scene.scene_id]
    for lb in labels:
        assert lb.known_frame and canonicalize(lb.phrase).frame == lb.frame
    per_relation = {}
    for lb in labels:
        per_relation.setdefault((lb.subject, lb.object), set()).add(lb.phrase)
    assert all(len(p) >= 3 for p in per_relation.values())  # nine annotators do not all say the same


def test_same_seed_same_labels_another_seed_other_phrases(tiny_scene, tmp_path) -> None:
    runs = {}
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        store = LabelStore(tmp_path / f"{name}.db")
        simulate(store, tiny_scene, seed=seed, noise=0.2)
        runs[name] = written(store)
    assert runs["a"] == runs["b"]
    assert [p for *_, p in runs["a"]] != [p for *_, p in runs["c"]]


def test_noise_produces_every_error_type(tiny_scene, store) -> None:
    report = simulate(store, tiny_scene, seed=1, noise=0.6)
    n = 9 * len(tiny_scene.ground_truth)
    assert all(report.errors[e] > 0 for e in ERROR_TYPES), report.errors
    assert sum(report.errors.values()) + report.correct - report.errors["spurious"] == n
    extra = report.errors["wrong_target"] + report.errors["wrong_frame"] + 2 * report.errors["spurious"]
    assert (
        report.labels_written + report.duplicates_skipped
        == report.correct - report.errors["spurious"] + extra
    )
    truth = {(r.subject, r.object, r.frame) for r in tiny_scene.ground_truth}
    wrong = [lb for lb in store.all_labels() if (lb.subject, lb.object, lb.frame) not in truth]
    assert wrong and all(lb.subject != lb.object for lb in wrong)
    assert {lb.frame for lb in wrong} <= set(BENCHMARK_FRAMES)


def test_a_refused_duplicate_is_skipped_and_counted(tiny_scene, store) -> None:
    first = simulate(store, tiny_scene)
    again = simulate(store, tiny_scene)  # the accounts exist now: they get fresh tokens
    assert again.labels_written == 0 and again.duplicates_skipped == first.labels_written
    assert len(store.all_labels()) == first.labels_written


def test_paraphrases_canonicalise_to_their_frames() -> None:
    for frame in default_inventory():
        found = paraphrases(frame.name)
        assert found, frame.name
        assert all(canonicalize(p).frame == frame.name for p in found), frame.name
    for frame in BENCHMARK_FRAMES:
        assert len(paraphrases(frame)) >= 10, frame
    assert {"talking to", "is chatting with", "speaks to"} <= set(paraphrases("SPEAK"))
    assert "sat on" in paraphrases("SIT")


def test_annotator_names_sort() -> None:
    assert annotator_names(9) == NAMES
    assert annotator_names(12)[-1] == "sim12" and annotator_names(100)[0] == "sim001"


def test_no_ground_truth_is_an_input_error(fixture_scene, tmp_path, store) -> None:
    root = tmp_path / "no_truth"
    root.mkdir()
    shutil.copy(fixture_scene.root / "scene.json", root / "scene.json")
    scene = load_scene(root, with_points=False)
    with pytest.raises(InputError, match=r"relationships\.json"):
        simulate(store, scene)
    assert store.annotator_names() == [] and store.scene_ids() == []


@pytest.mark.parametrize("bad", [{"annotators": 0}, {"noise": 1.5}, {"noise": -0.1}])
def test_bad_arguments_are_input_errors(tiny_scene, store, bad) -> None:
    with pytest.raises(InputError):
        simulate(store, tiny_scene, **bad)
