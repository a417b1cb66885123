"""The browser annotator without a browser: real websocket clients (viser's protocol) and direct calls."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest
from dataset_fixture import make_dataset
from serve_fixture import free_port, serve_fixture_scene, wait_until
from viser_probe import BackgroundLoop, ProbeClient

from annotate.annotation_scene import AnnotationScene, SceneEntity, load_scene
from annotate.app import AnnotatorServer, Session, serve_annotator
from annotate.app.login import STORAGE_KEY
from annotate.app.shared_scene import ceiling_mask
from annotate.db.store import LabelStore
from s3dsg.dataset import frame_path
from s3dsg.frames.canonicalize import MAX_PHRASE_CHARS
from s3dsg.geometry import Box3D


def entity(entity_id: str, centre, extent, head=None) -> SceneEntity:
    box = Box3D(center=centre, extent=extent)
    return SceneEntity(id=entity_id, class_name=entity_id.split("_")[0], human=head is not None, box=box,
                       point=head or centre)  # fmt: skip


class App:
    """A served scene, its store, two annotators' tokens, and a way to open pages."""

    def __init__(self, server: AnnotatorServer, store: LabelStore, tokens: dict[str, str]) -> None:
        self.server, self.store, self.tokens = server, store, tokens
        self.loop = BackgroundLoop()
        self.clients: list[ProbeClient] = []

    def open(self, storage: dict[str, str] | None = None) -> tuple[ProbeClient, Session]:
        known = set(self.server.sessions)
        client = ProbeClient(self.server.url, storage=storage)
        self.loop.run(client.connect())
        self.clients.append(client)
        wait_until(lambda: set(self.server.sessions) - known)
        (client_id,) = set(self.server.sessions) - known
        session = self.server.sessions[client_id]
        wait_until(session.ready.is_set)
        return client, session

    def login(self, name: str) -> tuple[ProbeClient, Session]:
        client, session = self.open()
        assert session.login(name, self.tokens[name]) is True
        return client, session

    def close(self) -> None:
        for c in self.clients:
            self.loop.run(c.close())
        self.loop.stop()


@pytest.fixture
def app(tmp_path: Path):
    server, store, tokens = serve_fixture_scene(tmp_path)
    a = App(server, store, tokens)
    yield a
    a.close()
    server.stop()


def test_binds_loopback_and_registers_the_scene(app: App) -> None:
    assert app.server.host == "127.0.0.1"
    assert app.store.scene_ids() == ["fixture_room"]


def test_wrong_token_shows_a_message_and_writes_nothing(app: App) -> None:
    client, session = app.open()
    assert session.login("alice", "not-her-token") is False
    assert session.annotator is None and "wrong name or token" in session.message
    assert session.login("nobody", "x") is False
    assert app.store.events() == [] and client.storage == {}
    app.loop.run(client.wait_for(lambda: client.has_text("wrong name or token")))
    assert session.add() is None and "log in first" in session.message  # no write without a login
    assert app.store.events() == []


def test_login_through_the_page_keeps_the_login_in_the_browser(app: App) -> None:
    client, session = app.open()
    app.loop.run(client.set_value("name", "alice"))
    app.loop.run(client.set_value("token", app.tokens["alice"]))
    wait_until(lambda: session.page.token.value == app.tokens["alice"])
    app.loop.run(client.click("Log in"))
    app.loop.run(client.wait_for(lambda: client.has_text("logged in as **alice**")))
    key = client.storage[STORAGE_KEY]
    assert app.store.resume_session(key).name == "alice"
    assert session.page.token.value == ""  # the token does not stay on the page

    # A reload (a new client with the same browser storage) logs in by itself.
    again, resumed = app.open(storage=client.storage)
    assert resumed.annotator is not None and resumed.annotator.name == "alice"
    resumed.logout()
    app.loop.run(again.wait_for(lambda: STORAGE_KEY not in again.storage))
    assert app.store.resume_session(key) is None
    assert resumed.annotator is None and "Logged out" in resumed.message
    _, third = app.open(storage={STORAGE_KEY: key})  # an ended login is not taken back
    assert third.annotator is None


def test_add_edit_delete_undo(app: App) -> None:
    _, s = app.login("alice")
    assert s.person == "person_1"
    s.choose_target("sofa_1")
    s.set_phrase("sitting on")
    assert "SIT" in s.page.preview.content
    label = s.add()
    assert label is not None and (label.object, label.frame) == ("sofa_1", "SIT")
    assert s.target is None and s.page.phrase.value == ""  # ready for the next one
    assert "saved ✓" in s.save_state and "1 label" in s.save_state
    assert "| 1 | sofa_1 | sitting on | SIT |" in s.page.table.content

    s.select_label(label.uid)
    assert s.page.edit_phrase.value == "sitting on"
    edited = s.edit(target="table_1")
    assert (edited.object, edited.phrase) == ("table_1", "sitting on")
    edited = s.edit(phrase="juggling for")
    assert (edited.frame, edited.known_frame) == ("JUGGLE", False)  # unplaced phrases are kept
    assert "unplaced" in s.page.table.content
    s.delete()
    assert s.labels() == [] and app.store.all_labels() == []
    assert (s.undo() or "").startswith("delete")  # undo brings the label back
    assert [lab.phrase for lab in app.store.all_labels()] == ["juggling for"]
    assert (s.undo() or "").startswith("edit")  # then takes back the phrase's edit
    assert [(lab.object, lab.phrase) for lab in app.store.all_labels()] == [("table_1", "sitting on")]
    assert "undone" in s.message


def test_bad_input_shows_the_message_and_writes_nothing(app: App) -> None:
    _, s = app.login("alice")
    before = len(app.store.events())
    assert s.add() is None and "choose a target" in s.message
    s.choose_target("sofa_1")
    s.set_phrase("   ")
    assert s.add() is None and "phrase: is empty" in s.message
    assert "last action not saved" in s.save_state
    s.set_phrase("x" * (MAX_PHRASE_CHARS + 1))
    assert "⚠" in s.page.preview.content
    assert s.add() is None and "longer than" in s.message
    s.choose_target("no_such_thing")
    assert "no entity 'no_such_thing'" in s.message and s.target == "sofa_1"
    s.choose_target("person_1")
    assert "person you are labelling" in s.message
    s.set_phrase("sitting on")
    assert s.add() is not None
    s.choose_target("sofa_1")
    s.set_phrase("sits on")
    assert s.add() is None and "already labelled" in s.message
    assert len(app.store.events()) == before + 1


def test_two_annotators_see_only_their_own_labels(app: App) -> None:
    a_page, a = app.login("alice")
    b_page, b = app.login("bob")
    a.choose_target("sofa_1")
    a.set_phrase("sitting on")
    a.add()
    b.choose_target("table_1")
    b.set_phrase("looking at")
    b.add()
    assert [lab.phrase for lab in a.labels()] == ["sitting on"]
    assert [lab.phrase for lab in b.labels()] == ["looking at"]
    app.loop.run(a_page.wait_for(lambda: a_page.has_text("sitting on |")))
    app.loop.run(b_page.wait_for(lambda: b_page.has_text("looking at |")))
    assert not a_page.has_text("looking at |") and not b_page.has_text("sitting on |")
    assert b.undo() is not None and [lab.phrase for lab in a.labels()] == [
        "sitting on"
    ]  # undo is per annotator
    assert {(lab.annotator, lab.phrase) for lab in app.store.all_labels()} == {("alice", "sitting on")}


def test_clicks_in_3d_pick_person_then_target(app: App) -> None:
    _, s = app.login("alice")
    assert s.pick_mode == "person"
    s.pick("person_1")
    assert s.person == "person_1" and s.pick_mode == "target"
    s.pick("person_1")
    assert "person you are labelling" in s.message and s.target is None
    s.pick("table_1")
    assert s.target == "table_1" and s.overlay.shown["target"] == "table_1"
    s.set_pick_mode("person")
    s.pick("sofa_1")  # not a person: it can only be the target
    assert s.target == "sofa_1"


def test_target_filter_narrows_the_list(app: App) -> None:
    _, s = app.login("alice")
    s.set_filter("tab")
    assert s.target == "table_1" and s.page.target.options == ("(none chosen)", "table_1")
    s.set_filter("zzz")
    assert s.target is None and s.page.target.options == ("(no match)",)
    s.set_filter("")
    # no structure, and not the person being labelled
    assert set(s.page.target.options) == {"(none chosen)", "sofa_1", "table_1"}


def test_gui_messages_drive_the_session(app: App) -> None:
    """The page's own path: inputs and buttons over the websocket."""
    page, s = app.login("alice")
    app.loop.run(page.wait_for(lambda: "sofa_1" in page.element("target").props.get("options", ())))
    app.loop.run(page.set_value("target", "sofa_1"))
    app.loop.run(page.set_value("phrase", "sitting on"))
    wait_until(lambda: s.target == "sofa_1" and s.page.phrase.value == "sitting on")
    app.loop.run(page.click("Add"))
    app.loop.run(page.wait_for(lambda: page.has_text("| sitting on | SIT |")))
    app.loop.run(page.click("Undo"))
    wait_until(lambda: app.store.all_labels() == [])
    app.loop.run(page.set_value("done", True))
    wait_until(lambda: app.store.done(s.annotator, "fixture_room") == {"person_1"})
    app.loop.run(page.wait_for(lambda: page.has_text("people done **1 of 1**")))
    assert s.page.person.value == "person_1 ✓"


def test_an_add_reaches_the_page_in_one_message_window(app: App) -> None:
    """Every update an add makes (list, message, save state, 3D lines) leaves in one websocket frame.

    One window per action is what keeps nine back-to-back annotators fast: each window is one
    wake-up of viser's event loop, one compression and one send, not one per property set.
    """
    page, s = app.login("alice")
    s.choose_target("sofa_1")
    s.set_phrase("sitting on")
    app.loop.run(page.wait_for(lambda: page.has_text("SIT")))
    arrivals: list[tuple[int, dict]] = []
    unwatch = page.watch(lambda m: arrivals.append((page.frames, m)))
    assert s.add() is not None
    app.loop.run(page.wait_for(lambda: page.has_text("| sofa_1 | sitting on | SIT |")))
    app.loop.run(asyncio.sleep(0.3))  # anything sent late would arrive meanwhile
    unwatch()
    frames = {frame for frame, _ in arrivals}
    assert len(frames) == 1, f"the add's updates came in {len(frames)} frames"
    texts = " ".join(str(m.get("updates", {}).get("_markdown", "")) for _, m in arrivals)
    assert "✓ added" in texts and "saved ✓" in texts and "| sofa_1 |" in texts
    assert any(m.get("type") == "LineSegmentsMessage" for _, m in arrivals)


def test_the_3d_highlights_are_made_once_then_shown_or_hidden(app: App) -> None:
    """Choosing and adding update the client's overlay nodes; none is removed and made again."""
    page, s = app.login("alice")
    made: list[str] = []
    removed: list[str] = []
    unwatch = page.watch(lambda m: (made if m.get("type") in ("BoxMessage", "LineSegmentsMessage") else
                                    removed if m.get("type") == "RemoveSceneNodeMessage" else []).append(
                                        m.get("name", "")))  # fmt: skip
    for target, phrase in [("sofa_1", "sitting on"), ("table_1", "looking at")]:
        s.choose_target(target)
        assert s.overlay.handles["target"].position == pytest.approx(s.scene.entity(target).box.center)
        s.set_phrase(phrase)
        assert s.add() is not None
    s.choose_target("sofa_1")
    app.loop.run(page.wait_for(lambda: page.has_text("| table_1 | looking at |")))
    app.loop.run(asyncio.sleep(0.3))
    unwatch()
    # the boxes are made at login, hidden (their messages may still arrive after the watch
    # starts), the relation lines on the first add; each once, none removed: choosing sofa_1
    # again shows its box again
    assert {"target/sofa_1", "target/table_1", "person/person_1"} <= set(s.overlay._boxes)
    assert removed == [] and len(made) == len(set(made)) and "/annotate/relations" in made
    assert set(made) <= {"/annotate/relations"} | {f"/annotate/{key}" for key in s.overlay._boxes}
    assert s.overlay.handles["target"].visible and s.overlay.handles["target"].name.endswith("sofa_1")
    assert not s.overlay._boxes["target/table_1"].visible  # one target box shows at a time
    assert s.overlay.shown == {"person": "person_1", "target": "sofa_1",
                               "relations": ("person_1", ("sofa_1", "table_1"))}  # fmt: skip
    # a line to each related target, none to the others (a zero-length segment at the head)
    points = s.overlay.handles["relations"].points
    lengths = {e.id: float(np.linalg.norm(p[1] - p[0])) for e, p in zip(s.scene.targets, points, strict=True)}
    assert {eid for eid, length in lengths.items() if length > 0} == {"sofa_1", "table_1"}
    s.logout()
    assert s.overlay.shown == {} and not s.overlay.handles["relations"].visible


def test_done_toggle_and_progress(app: App) -> None:
    _, s = app.login("alice")
    s.set_done()
    assert "1 of 1" in s.page.progress.content and s.page.done.value is True
    s.set_done()
    assert "0 of 1" in s.page.progress.content


def test_a_failing_store_does_not_kill_the_session(app: App, monkeypatch) -> None:
    _, s = app.login("alice")
    s.choose_target("sofa_1")
    s.set_phrase("sitting on")
    monkeypatch.setattr(app.store, "add_label", lambda *a, **k: 1 / 0)
    assert s.add() is None and "internal error" in s.message
    monkeypatch.undo()
    assert s.add() is not None and len(app.store.all_labels()) == 1


def test_video_frames_and_player(app: App) -> None:
    _, s = app.login("alice")
    video = s.video
    assert video is not None and len(video) == 4
    s.show_frame(2)
    assert s.frame == 2 and s.page.slider.value == 2
    np.testing.assert_allclose(s.overlay.frustum.position, video.poses[2][:3, 3])
    s.step_frame(10)
    assert s.frame == 3  # clamped
    s.play()  # at the end: starts from the first frame
    wait_until(lambda: s.frame == 3 and not s.player.playing, timeout=5)
    assert s.page.play.label == "Play"


def test_a_frame_is_sent_as_its_jpeg_file(app: App) -> None:
    """The player sends each frame's file bytes as they are: no decoding and re-encoding per frame."""
    page, s = app.login("alice")
    assert s.video is not None
    s.show_frame(2)
    wanted = frame_path(s.video.root, "rgb", s.video.frames[2]).read_bytes()
    assert wanted.startswith(b"\xff\xd8")

    def shown() -> bytes | None:
        images = [e for e in page.elements.values() if e.type == "GuiImageMessage"]
        return images[0].props.get("_data") if images else None

    app.loop.run(page.wait_for(lambda: shown() == wanted))
    assert s.page.image._format == "jpeg"


def test_scene_without_video_or_points(tmp_path: Path) -> None:
    """Compose-only folders and bare scans: no camera path, frames or points."""
    person = entity("person_1", (0, 0, 0.9), (0.5, 0.4, 1.8), (0, 0, 1.6))
    chair = entity("chair_1", (1, 0, 0.4), (0.5, 0.5, 0.8))
    scene = AnnotationScene("bare", tmp_path, [person, chair])
    store = LabelStore(tmp_path / "labels.sqlite")
    tokens = store.add_annotators(["alice"])
    server = serve_annotator(scene, store, port=free_port(), block=False)
    app = App(server, store, tokens)
    try:
        _, s = app.login("alice")
        assert s.video is None and s.player is None
        s.pick("chair_1")
        s.set_phrase("sitting on")
        assert s.add() is not None
        s.show_frame(3)  # nothing to show, and no error
        assert "⚠" not in s.message
    finally:
        app.close()
        server.stop()


def test_ceiling_points_are_hidden(tmp_path: Path) -> None:
    person = entity("person_1", (0, 0, 0.9), (0.5, 0.4, 1.8), (0, 0, 1.6))
    ceiling = entity("ceiling_1", (0, 0, 2.6), (4, 4, 0.02))
    scene = AnnotationScene("c", tmp_path, [person, ceiling])
    scene.points = np.array([[0, 0, 2.6], [1, 1, 2.61], [0, 0, 1.0]], np.float32)
    assert ceiling_mask(scene).tolist() == [True, True, False]


def test_phrases_are_shown_as_plain_text(app: App) -> None:
    _, s = app.login("alice")
    s.choose_target("sofa_1")
    s.set_phrase("sitting on <b>it</b> | **really**")
    assert s.add() is not None
    assert "<b>" not in s.page.table.content and "\\<b\\>" in s.page.table.content
    assert "\\|" in s.page.table.content and "\\*\\*really" in s.page.table.content


def test_a_server_restart_keeps_the_login_and_the_labels(tmp_path: Path) -> None:
    scene = load_scene(make_dataset(tmp_path / "dataset", frames=2, width=32, height=24))
    db = tmp_path / "labels.sqlite"
    store = LabelStore(db)
    tokens = store.add_annotators(["alice"])
    first = App(serve_annotator(scene, store, port=free_port(), block=False), store, tokens)
    client, session = first.login("alice")
    session.choose_person("person_1")
    session.choose_target("sofa_1")
    session.page.phrase.value = "sitting on"
    assert session.add() is not None
    # The browser's copy of the login arrives as a websocket message: copy it once it is there.
    wait_until(lambda: STORAGE_KEY in client.storage)
    app_storage = dict(client.storage)
    first.close()
    first.server.stop()
    store.close()

    reopened = LabelStore(db)  # a new process would open the file the same way
    second = App(serve_annotator(scene, reopened, port=free_port(), block=False), reopened, {})
    try:
        _, resumed = second.open(storage=app_storage)
        assert resumed.annotator is not None and resumed.annotator.name == "alice"
        assert [(x.object, x.frame) for x in resumed.labels()] == [("sofa_1", "SIT")]
    finally:
        second.close()
        second.server.stop()


def test_a_second_tab_of_the_same_annotator_follows_the_first(app: App) -> None:
    _, first = app.login("alice")
    second_client, second = app.login("alice")
    _, bob = app.login("bob")
    for s in (first, second, bob):
        s.choose_person("person_1")
    first.choose_target("sofa_1")
    first.page.phrase.value = "sitting on"
    assert first.add() is not None
    wait_until(lambda: [x.frame for x in second.labels()] == ["SIT"])
    app.loop.run(second_client.wait_for(lambda: second_client.has_text("sitting on")))
    assert bob.labels() == []  # another annotator's page is not touched
