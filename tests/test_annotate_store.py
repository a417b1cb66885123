"""The label database: accounts, append-only labels, undo, isolation, concurrency, restarts."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest
from dataset_fixture import make_dataset

from annotate.annotation_scene import load_scene
from annotate.db.store import Annotator, AuthError, LabelStore
from s3dsg.errors import InputError

SCENE = "fixture_room"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("ds") / "scene", frames=2, width=32, height=24)


@pytest.fixture
def store(tmp_path, dataset) -> LabelStore:
    s = LabelStore(tmp_path / "labels.db")
    s.register_scene(load_scene(dataset, with_points=False))
    return s


def login(store: LabelStore, *names: str) -> list[Annotator]:
    tokens = store.add_annotators(list(names))
    return [store.authenticate(n, tokens[n]) for n in names]


def test_tokens_are_checked_and_stored_only_hashed(store):
    tokens = store.add_annotators(["ana", "ben"])
    assert store.authenticate("ana", tokens["ana"]).name == "ana"
    with pytest.raises(AuthError):
        store.authenticate("ana", tokens["ben"])
    with pytest.raises(AuthError):
        store.authenticate("nobody", tokens["ana"])
    with pytest.raises(InputError, match="already exists"):
        store.add_annotators(["ana"])
    raw = store.path.read_bytes() + Path(str(store.path) + "-wal").read_bytes()
    assert tokens["ana"].encode() not in raw and tokens["ben"].encode() not in raw


def test_bad_names_are_refused(store):
    for bad in ["", "a b", "x" * 65, "semi;colon"]:
        with pytest.raises(InputError, match="annotator name"):
            store.add_annotators([bad])


def test_add_edit_delete_undo_keep_an_audit_trail(store):
    (ana,) = login(store, "ana")
    label = store.add_label(ana, SCENE, "person_1", "sofa_1", "  is   sitting on ")
    assert (label.phrase, label.frame, label.known_frame) == ("is sitting on", "SIT", True)
    edited = store.edit_label(ana, label.uid, object="table_1", phrase="looking at")
    assert (edited.object, edited.frame, edited.created) == ("table_1", "SEE", label.created)
    store.delete_label(ana, label.uid)
    assert store.labels(ana, SCENE) == []
    assert [e.action for e in store.events()] == ["add", "edit", "delete"]  # soft delete: nothing lost
    assert "delete" in store.undo(ana, SCENE)
    assert [(x.object, x.frame) for x in store.labels(ana, SCENE)] == [("table_1", "SEE")]
    assert "edit" in store.undo(ana, SCENE)
    assert [(x.object, x.frame) for x in store.labels(ana, SCENE)] == [("sofa_1", "SIT")]
    assert "add" in store.undo(ana, SCENE)
    assert store.labels(ana, SCENE) == []
    assert store.undo(ana, SCENE) is None
    assert len(store.events()) == 6 and [e.undoes for e in store.events()][3:] == [3, 2, 1]


def test_unplaced_and_negated_phrases_are_kept(store):
    (ana,) = login(store, "ana")
    assert store.add_label(ana, SCENE, "person_1", "sofa_1", "admiring").known_frame is False
    assert store.add_label(ana, SCENE, "person_1", "table_1", "not looking at").frame == "NOT_SEE"


@pytest.mark.parametrize(
    ("subject", "target", "phrase", "message"),
    [
        ("sofa_1", "table_1", "sitting on", "no person 'sofa_1'"),
        ("person_1", "lamp_9", "sitting on", "no entity 'lamp_9'"),
        ("person_1", "person_1", "talking to", "other than the person"),
        ("person_1", "sofa_1", "   ", "phrase: is empty"),
        ("person_1", "sofa_1", "x" * 500, "phrase: is longer than"),
        ("person_1", "../etc", "sitting on", "object: String should match"),
        ("person_1", "sofa_1", "sit\x00ting", "control characters"),
    ],
)
def test_bad_input_writes_nothing(store, subject, target, phrase, message):
    (ana,) = login(store, "ana")
    with pytest.raises(InputError, match=message):
        store.add_label(ana, SCENE, subject, target, phrase)
    with pytest.raises(InputError, match="not in the label database"):
        store.add_label(ana, "other_scene", "person_1", "sofa_1", "sitting on")
    assert store.events() == []


def test_a_duplicate_is_refused(store):
    (ana,) = login(store, "ana")
    store.add_label(ana, SCENE, "person_1", "sofa_1", "sitting on")
    with pytest.raises(InputError, match="already labelled"):
        store.add_label(ana, SCENE, "person_1", "sofa_1", "is seated on")
    assert len(store.all_labels()) == 1


def test_annotators_see_and_change_only_their_own(store):
    ana, ben = login(store, "ana", "ben")
    mine = store.add_label(ana, SCENE, "person_1", "sofa_1", "sitting on")
    store.add_label(ben, SCENE, "person_1", "table_1", "looking at")
    assert [x.annotator for x in store.labels(ana, SCENE)] == ["ana"]
    assert [x.annotator for x in store.labels(ben, SCENE)] == ["ben"]
    with pytest.raises(InputError, match="no label"):
        store.edit_label(ben, mine.uid, phrase="lying on")
    with pytest.raises(InputError, match="no label"):
        store.delete_label(ben, mine.uid)
    store.undo(ben, SCENE)  # ben's undo takes back ben's add only
    assert [x.annotator for x in store.all_labels()] == ["ana"]
    with pytest.raises(AuthError):
        store.add_label(Annotator(99, "forged"), SCENE, "person_1", "sofa_1", "lying on")


def test_people_done_and_sessions(store):
    (ana,) = login(store, "ana")
    store.set_done(ana, SCENE, "person_1")
    assert store.done(ana, SCENE) == {"person_1"}
    store.set_done(ana, SCENE, "person_1", done=False)
    assert store.done(ana, SCENE) == set()
    key = store.open_session(ana)
    assert store.resume_session(key) == ana
    assert store.resume_session("not-a-key") is None
    store.reset_token("ana")
    assert store.resume_session(key) is None  # a new token ends the old logins


def test_nine_writers_at_once_lose_and_double_nothing(store):
    people = login(store, *[f"a{i}" for i in range(9)])
    phrases = ["sitting on", "looking at", "lying on", "touching", "cleaning", "holding", "using", "reading"]
    errors: list[Exception] = []

    def write(who: Annotator) -> None:
        try:
            for phrase in phrases:
                for target in ("sofa_1", "table_1"):
                    store.add_label(who, SCENE, "person_1", target, phrase)
                    store.labels(who, SCENE)  # reads interleaved with the writes
        except Exception as exc:  # collected and reported below
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(p,)) for p in people]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    labels = store.all_labels()
    assert len(labels) == 9 * len(phrases) * 2
    assert len({(x.annotator, x.object, x.frame) for x in labels}) == len(labels)


def test_one_label_raced_from_nine_threads_is_written_once(store):
    (ana,) = login(store, "ana")
    outcomes: list[str] = []

    def add() -> None:
        try:
            store.add_label(ana, SCENE, "person_1", "sofa_1", "sitting on")
            outcomes.append("added")
        except InputError:
            outcomes.append("refused")

    threads = [threading.Thread(target=add) for _ in range(9)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(outcomes) == ["added"] + ["refused"] * 8
    assert len(store.all_labels()) == 1


KILLED_WRITER = """
import os, sys
from annotate.db.store import LabelStore
store = LabelStore(sys.argv[1])
who = store.authenticate("ana", sys.argv[2])
for i, target in enumerate(["sofa_1", "table_1"]):
    store.add_label(who, "fixture_room", "person_1", target, "touching")
    print("acknowledged", i, flush=True)
os.kill(os.getpid(), 9)  # dies without closing anything
"""


def test_acknowledged_labels_survive_a_killed_server(store, tmp_path):
    token = store.add_annotators(["ana"])["ana"]
    run = subprocess.run(
        [sys.executable, "-c", KILLED_WRITER, str(store.path), token], capture_output=True, text=True
    )
    assert run.returncode == -9 and run.stdout.count("acknowledged") == 2, run.stderr
    reopened = LabelStore(store.path)
    assert sorted(x.object for x in reopened.all_labels()) == ["sofa_1", "table_1"]
    assert reopened.scene_table(SCENE).scene_id == SCENE  # the scene's entity table is kept too


def test_not_a_database_is_named(tmp_path):
    bad = tmp_path / "labels.db"
    bad.write_text("hello, I am not SQLite " * 100)
    with pytest.raises(InputError, match="not a label database"):
        LabelStore(bad)
    with pytest.raises(InputError, match="no such folder"):
        LabelStore(tmp_path / "missing" / "labels.db")


def test_the_kept_view_of_labels_matches_the_whole_log(store):
    """`labels` replays only new events; through random adds, edits, deletes and undos, some
    written by a second store on the same file (another process), it must equal a full read."""
    import numpy as np

    from annotate.db.store import DuplicateLabel

    tokens = store.add_annotators(["ana", "ben"])
    other = LabelStore(store.path)
    ana = [s.authenticate("ana", tokens["ana"]) for s in (store, other)]
    ben = store.authenticate("ben", tokens["ben"])
    targets = ["sofa_1", "table_1"]  # the fixture's one person, person_1, is the subject
    phrases = ["sitting on", "looking at", "touching", "holding", "pointing at", "leaning on"]
    rng = np.random.default_rng(7)

    def full(s: LabelStore, who: Annotator):
        return s._current(s._conn(), "e.annotator_id=? AND e.scene=?", (who.id, SCENE))

    for step in range(120):
        k = int(rng.integers(2))  # which store writes
        s, who = (store, other)[k], ana[k]
        live = s.labels(who, SCENE)
        op = rng.choice(["add", "add", "edit", "delete", "undo", "ben"])
        try:
            if op == "add" or (op in ("edit", "delete") and not live):
                target, phrase = str(rng.choice(targets)), str(rng.choice(phrases))
                s.add_label(who, SCENE, "person_1", target, phrase)
            elif op == "edit":
                label = live[int(rng.integers(len(live)))]
                s.edit_label(who, label.uid, phrase=str(rng.choice(phrases)))
            elif op == "delete":
                s.delete_label(who, live[int(rng.integers(len(live)))].uid)
            elif op == "undo":
                s.undo(who, SCENE)
            else:  # another annotator's work must not show in ana's view
                target, phrase = str(rng.choice(targets)), str(rng.choice(phrases))
                store.add_label(ben, SCENE, "person_1", target, phrase)
        except DuplicateLabel:
            pass
        for view, who_there in ((store, ana[0]), (other, ana[1]), (store, ben)):
            assert [x.model_dump() for x in view.labels(who_there, SCENE)] == [
                x.model_dump() for x in full(view, who_there)
            ], f"step {step} ({op})"
    assert len(store.labels(ana[0], SCENE)) > 3  # the walk kept some labels alive
