"""One browser tab's annotator: a `Session` composes the parts of its page (`client.gui`, `client.scene`).

The parts: `Login` (name and token, the kept login), `Choice` (the person and target, clicks in
3D), `LabelList` (add, edit, delete, undo, done), `Playback` (the video), `controls` (inputs and
shortcuts); they share a `Tab` (the client, the page, who is logged in, their labels).

Every public method is an action: it runs under the session's lock (the page's clicks run
on the server's `ActionQueue`, but tests, the video player and other tabs' syncs call from
threads of their own), writes straight to the store, and never raises: bad input
(`InputError`) becomes a message on the page and writes nothing; a bug is logged and
reported on the page, and the session lives on. GUI callbacks call these methods, and tests
call them directly.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Any, Protocol, TypeVar

import viser

from annotate.annotation_scene import AnnotationScene
from annotate.app.controls import Shortcuts, wire
from annotate.app.dispatch import ActionQueue
from annotate.app.guard import Guard
from annotate.app.labelling import LabelList
from annotate.app.login import Login
from annotate.app.overlay import Overlay
from annotate.app.page import Page
from annotate.app.picking import Choice, PickMode
from annotate.app.playback import Playback
from annotate.app.tab import Tab
from annotate.app.video import Player, Video
from annotate.db.store import Annotator, Label, LabelStore
from s3dsg.frames.canonicalize import Canonical, Canonicalizer

T = TypeVar("T")


class SessionHost(Protocol):
    """What a session needs of its server (`AnnotatorServer`)."""

    store: LabelStore
    scene: AnnotationScene
    video: Video | None
    canonicalizer: Canonicalizer  # the preview shows what the store will save
    actions: ActionQueue  # where the page's clicks run, in arrival order

    def sync_other_tabs(self, session: Session) -> None: ...


def action(fn: Callable[..., T]) -> Callable[..., T | None]:
    """Run `fn` under the session lock; turn errors into a message on the page, never an exception."""

    @functools.wraps(fn)
    def wrapped(self: Session, *args: Any, **kwargs: Any) -> T | None:
        return self.guard(fn, self, *args, **kwargs)

    return wrapped


class Session:
    """The state and page of one connected client; `annotator` is None until login."""

    def __init__(self, app: SessionHost, client: viser.ClientHandle) -> None:
        self.app, self.client = app, client
        self.store, self.scene, self.video = app.store, app.scene, app.video
        self.scene_id = app.scene.scene_id
        self.ready = threading.Event()  # set once the kept login has been tried
        self.page = Page(client.gui, self.scene_id, [h.id for h in self.scene.humans], self.video)
        self.overlay = Overlay(client.scene, self.scene, self.video)
        self.tab = Tab(client, self.page, self.store, self.scene_id)
        self.guard = Guard(self.tab)
        self.auth = Login(self.tab, entered=self._entered, left=self._left)
        self.choice = Choice(self.tab, self.scene, self.overlay, on_person=self._person_chosen)
        self.label_list = LabelList(self.tab, self.choice, self.scene, app.canonicalizer, saved=self._saved)
        self.playback = Playback(self.tab, self.video, self.overlay, self.guard)
        run, video = app.actions.submit, self.video is not None
        self.shortcuts = Shortcuts(client, self, video=video, run=run)
        wire(self.page, self, self.choice, self.label_list, video=video, run=run)

    # --- what the page shows ----------------------------------------------------------------

    @property
    def annotator(self) -> Annotator | None:
        return self.tab.annotator

    @property
    def person(self) -> str | None:
        return self.choice.person

    @property
    def target(self) -> str | None:
        return self.choice.target

    @property
    def pick_mode(self) -> PickMode:
        return self.choice.pick_mode

    @property
    def frame(self) -> int:
        return self.playback.frame

    @property
    def player(self) -> Player | None:
        return self.playback.player

    @property
    def message(self) -> str:
        return self.tab.message

    @property
    def save_state(self) -> str:
        return self.tab.save_state

    def labels(self) -> list[Label]:
        """This annotator's live labels in the scene (all people)."""
        with self.guard.lock:
            return list(self.tab.labels)

    def canonical(self, phrase: str) -> tuple[Canonical | None, str | None]:
        """The phrase's frame, or the reason it has none."""
        return self.label_list.canonical(phrase)

    # --- lifecycle --------------------------------------------------------------------------

    def start(self) -> None:
        """Log in from the key the browser kept, if it has one and the store still knows it."""
        try:
            key = self.auth.kept_key()
            if key:
                self.resume(key)
            else:
                self.tab.login_note("Log in with your name and token.")
        finally:
            self.ready.set()

    def close(self) -> None:
        """The client left: stop its player; its labels are already in the store."""
        self.guard.closed = True
        self.playback.close()

    # --- actions ----------------------------------------------------------------------------

    @action
    def login(self, name: str | None = None, token: str | None = None) -> bool:
        return self.auth.login(name, token)

    @action
    def resume(self, key: str) -> bool:
        return self.auth.resume(key)

    @action
    def logout(self) -> None:
        self.auth.logout()

    @action
    def choose_person(self, entity_id: str) -> None:
        self.choice.choose_person(entity_id)

    @action
    def next_person(self, step: int = 1) -> None:
        self.choice.next_person(step)

    @action
    def choose_target(self, entity_id: str | None) -> None:
        self.choice.choose_target(entity_id)

    @action
    def pick(self, entity_id: str) -> None:
        self.choice.pick(entity_id)

    @action
    def set_pick_mode(self, mode: PickMode) -> None:
        self.choice.set_pick_mode(mode)

    @action
    def set_filter(self, value: str) -> None:
        self.choice.set_filter(value)

    @action
    def set_phrase(self, phrase: str) -> None:
        self.label_list.set_phrase(phrase)

    @action
    def add(self) -> Label:
        return self.label_list.add()

    @action
    def select_label(self, uid: str | None) -> None:
        self.label_list.select_label(uid)

    @action
    def edit(self, phrase: str | None = None, target: str | None = None) -> Label:
        return self.label_list.edit(phrase, target)

    @action
    def delete(self) -> None:
        self.label_list.delete()

    @action
    def undo(self) -> str | None:
        return self.label_list.undo()

    @action
    def set_done(self, done: bool | None = None) -> None:
        self.label_list.set_done(done)

    @action
    def sync(self) -> None:
        """Show what the store now holds: the same annotator saved something in another tab."""
        if self.tab.annotator is not None:
            self.tab.reload()
            self.tab.set_save_state()
            self._refresh_all()

    @action
    def show_frame(self, index: int) -> None:
        self.playback.show_frame(index)

    @action
    def step_frame(self, step: int) -> None:
        self.playback.step_frame(step)

    @action
    def play(self, playing: bool | None = None) -> None:
        self.playback.play(playing)

    # --- what one part's change does to the others ------------------------------------------

    def _entered(self) -> None:
        self.shortcuts.add()
        self.overlay.prepare()
        self.tab.reload()
        self.tab.show(f"Welcome, {self.tab.need_login().name}.")
        self.tab.set_save_state()
        self._refresh_all()

    def _left(self) -> None:
        self.label_list.selected = None
        self.page.target.value = self.page.target.options[0]
        self.playback.pause()
        self.shortcuts.remove()
        self.overlay.clear()

    def _person_chosen(self) -> None:
        self.label_list.selected = None
        self._refresh_all()

    def _saved(self) -> None:
        self._refresh_all()
        self.app.sync_other_tabs(self)

    def _refresh_all(self) -> None:
        self.choice.refresh_people()
        self.choice.refresh_targets()
        self.label_list.refresh()
        self.label_list.refresh_preview()
        self.choice.highlight()
        self.page.pick.value = self.choice.pick_mode
        self.tab.flush()
