"""One browser tab's annotator: its login, choices and GUI (`client.gui`, `client.scene`).

Every public method is an action: it runs under the session's lock (viser runs plain
callbacks on a thread pool, so two clicks can arrive at once), writes straight to the
store, and never raises: bad input (`InputError`) becomes a message on the page and
writes nothing; a bug is logged and reported on the page, and the session lives on.
GUI callbacks call these methods, and tests call them directly.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import viser

from annotate.annotation_scene import SceneEntity
from annotate.app import text
from annotate.app.overlay import Overlay
from annotate.app.page import Page
from annotate.app.video import Player
from annotate.db.store import Annotator, AuthError, Label
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import Canonical

if TYPE_CHECKING:
    from annotate.app.server import AnnotatorServer

log = logging.getLogger(__name__)

STORAGE_KEY = "s3dsg-annotate-login"  # the browser's localStorage key for the kept login
RESUME_TIMEOUT_S = 5.0
PickMode = Literal["person", "target"]
T = TypeVar("T")


def action(fn: Callable[..., T]) -> Callable[..., T | None]:
    """Run `fn` under the session lock; turn errors into a message on the page, never an exception."""

    @functools.wraps(fn)
    def wrapped(self: Session, *args: Any, **kwargs: Any) -> T | None:
        try:
            with self._lock:
                if self.closed:
                    return None
                return fn(self, *args, **kwargs)
        except InputError as exc:
            self._show(f"⚠ {exc}", error=True)
        except Exception as exc:
            log.exception("annotator session %s: %s failed", self.client.client_id, fn.__name__)
            self._show(f"⚠ internal error ({type(exc).__name__}); reload the page to see what was saved",
                       error=True)  # fmt: skip
        return None

    return wrapped


class Session:
    """The state and page of one connected client; `annotator` is None until login."""

    def __init__(self, app: AnnotatorServer, client: viser.ClientHandle) -> None:
        self.app, self.client = app, client
        self.store, self.scene, self.video = app.store, app.scene, app.video
        self.scene_id = app.scene.scene_id
        self._lock = threading.RLock()
        self.ready = threading.Event()  # set once the kept login has been tried
        self.closed = False
        self.annotator: Annotator | None = None
        self._key: str | None = None
        self.pick_mode: PickMode = "person"
        self.selected: str | None = None  # uid of the relation chosen for editing
        self.frame = 0
        self.message = ""
        self.save_state = ""
        self._labels: list[Label] = []  # this annotator's live labels in the scene
        self._done: set[str] = set()
        self._last_saved: str | None = None
        self._commands: list = []
        self._targets: dict[str, str] = {}  # dropdown text -> entity id
        self._persons: dict[str, str] = {}
        self._label_options: dict[str, str] = {}  # dropdown text -> label uid
        self.player = Player(self._advance) if self.video is not None else None
        self._build_gui()
        self.overlay = Overlay(self.client.scene, self.scene, self.video)

    @property
    def person(self) -> str | None:
        """The person being labelled: what the person list shows."""
        return self._persons.get(self.page.person.value)

    @property
    def target(self) -> str | None:
        """The chosen target: what the target list shows.

        Read from the list itself, whose value viser sets as the choice arrives, rather than
        from a callback: callbacks run on a thread pool, and an Add right after a choice may
        run before the choice's callback does.
        """
        return self._targets.get(self.page.target.value)

    # --- lifecycle --------------------------------------------------------------------------

    def start(self) -> None:
        """Log in from the key the browser kept, if it has one and the store still knows it."""
        try:
            try:
                key = self.client.local_storage.get_item(STORAGE_KEY, timeout=RESUME_TIMEOUT_S)
            except (TimeoutError, RuntimeError) as exc:  # a browser that blocks storage, or left
                log.info("client %s: no kept login (%s)", self.client.client_id, exc)
                key = None
            if key:
                self.resume(key)
            else:
                self._login_note("Log in with your name and token.")
        finally:
            self.ready.set()

    def close(self) -> None:
        """The client left: stop its player; its labels are already in the store."""
        self.closed = True
        if self.player is not None:
            self.player.close()

    # --- login ------------------------------------------------------------------------------

    @action
    def login(self, name: str | None = None, token: str | None = None) -> bool:
        """Name and token (default: what the page's boxes hold); a wrong pair writes nothing."""
        if self.annotator is not None:
            return True  # a second click on "Log in" before the page changed
        name = (self.page.name.value if name is None else name).strip()
        token = (self.page.token.value if token is None else token).strip()
        if not name or not token:
            self._login_note("⚠ enter your name and token")
            return False
        try:
            who = self.store.authenticate(name, token)
        except AuthError as exc:
            self._login_note(f"⚠ {exc}")
            return False
        key = self.store.open_session(who)
        self.client.local_storage.set_item(STORAGE_KEY, key)  # a reload, or a restart, keeps the login
        self._enter(who, key)
        return True

    @action
    def resume(self, key: str) -> bool:
        if self.annotator is not None:
            return True  # logged in by hand while the browser's answer was on its way
        who = self.store.resume_session(key)
        if who is None:
            self.client.local_storage.remove_item(STORAGE_KEY)
            self._login_note("Your kept login has ended: log in again.")
            return False
        self._enter(who, key)
        return True

    @action
    def logout(self) -> None:
        if self._key is not None:
            self.store.end_session(self._key)
        self.client.local_storage.remove_item(STORAGE_KEY)
        name = self.annotator.name if self.annotator else ""
        self.annotator, self._key = None, None
        self.selected = None
        self.page.target.value = self.page.target.options[0]
        if self.player is not None:
            self.player.pause()
        for command in self._commands:
            command.remove()
        self._commands = []
        self.overlay.clear()
        self.page.main.visible = False
        self.page.login_folder.visible = True
        self._login_note(f"Logged out{' ' + name if name else ''}.")
        self._flush()

    def _enter(self, who: Annotator, key: str) -> None:
        self.annotator, self._key = who, key
        self.page.token.value = ""  # no token left on the page
        self.page.login_folder.visible = False
        self.page.main.visible = True
        self.page.who.content = f"logged in as **{who.name}** · scene `{self.scene_id}`"
        self._add_commands()
        self._reload()
        self._show(f"Welcome, {who.name}.")
        self._set_save_state()
        self._refresh_all()

    # --- choosing ---------------------------------------------------------------------------

    @action
    def choose_person(self, entity_id: str) -> None:
        self._choose_person(entity_id)

    def _choose_person(self, entity_id: str) -> None:
        self._need_login()
        person = self.scene.entity(entity_id)
        if not person.human:
            raise InputError(f"{entity_id} is not a person")
        self.page.person.value = {v: k for k, v in self._persons.items()}[entity_id]
        self.selected = None
        self.pick_mode = "target"  # the next click most likely picks what they relate to
        self._show(f"Labelling {entity_id}: now choose a target.")
        self._refresh_all()

    @action
    def next_person(self, step: int = 1) -> None:
        ids = [h.id for h in self.scene.humans]
        i = ids.index(self.person) if self.person in ids else -1
        self._choose_person(ids[(i + step) % len(ids)])

    @action
    def choose_target(self, entity_id: str | None) -> None:
        self._choose_target(entity_id)

    def _choose_target(self, entity_id: str | None) -> None:
        self._need_login()
        if entity_id is not None:
            entity = self.scene.entity(entity_id)
            if entity.id == self.person:
                raise InputError(f"{entity_id} is the person you are labelling: choose another target")
            if entity.class_name in ("floor", "wall", "ceiling"):
                raise InputError(f"{entity_id} is structure, not a relation target")
        if entity_id is not None and entity_id not in self._targets.values():
            self.page.filter.value = ""  # the list must be able to show the chosen target
            self._refresh_targets()
        by_id = {v: k for k, v in self._targets.items()}
        self.page.target.value = by_id.get(entity_id, self.page.target.options[0])
        self._refresh_highlights()
        self._flush()

    @action
    def pick(self, entity_id: str) -> None:
        """A click on an entity in 3D: the person, or the target, as the pick mode says."""
        if self.annotator is None:
            self._login_note("⚠ log in first")
            return
        entity = self.scene.entity(entity_id)
        if self.pick_mode == "person" and entity.human:
            self._choose_person(entity_id)
        elif entity_id == self.person:
            raise InputError(f"{entity_id} is the person you are labelling: click the target")
        else:  # a non-person can only be a target, whatever the mode
            self._choose_target(entity_id)
            self._show(f"Target: {entity_id}. Now describe the relation.")

    @action
    def set_pick_mode(self, mode: PickMode) -> None:
        if mode not in ("person", "target"):
            raise InputError(f"unknown pick mode {mode!r}")
        self.pick_mode = mode
        self.page.pick.value = mode
        self._flush()

    @action
    def set_filter(self, value: str) -> None:
        self.page.filter.value = value
        self._refresh_targets(narrowing=True)
        self._flush()

    @action
    def set_phrase(self, phrase: str) -> None:
        """The phrase as typed; its frame is shown beside it at once."""
        self.page.phrase.value = phrase
        self._refresh_preview()
        self._flush()

    def canonical(self, phrase: str) -> tuple[Canonical | None, str | None]:
        """The phrase's frame, or the reason it has none."""
        if not phrase.strip():
            return None, None
        try:
            return self.app.canonicalizer(" ".join(phrase.split())), None
        except InputError as exc:
            return None, str(exc)

    # --- labels -----------------------------------------------------------------------------

    @action
    def add(self) -> Label | None:
        """Add the chosen person's relation to the chosen target with the typed phrase."""
        who = self._need_login()
        if self.person is None:
            raise InputError("choose a person first")
        if self.target is None:
            raise InputError("choose a target: click it in 3D or pick it from the list")
        phrase = self.page.phrase.value
        label = self.store.add_label(who, self.scene_id, self.person, self.target, phrase)
        self.page.target.value = self.page.target.options[0]
        self.page.phrase.value = ""
        self._saved(f"✓ added: {text.describe(label)}")
        return label

    @action
    def select_label(self, uid: str | None) -> None:
        self._need_login()
        if uid is not None and uid not in {lab.uid for lab in self._person_labels()}:
            raise InputError("no such relation of yours for this person")
        self.selected = uid
        self._refresh_labels()
        self._flush()

    @action
    def edit(self, phrase: str | None = None, target: str | None = None) -> Label | None:
        """Change the chosen relation's phrase and/or target (default: the edit boxes' values)."""
        who = self._need_login()
        old = self._selected_label()
        phrase = self.page.edit_phrase.value if phrase is None else phrase
        target = self._edit_targets.get(self.page.edit_target.value, old.object) if target is None else target
        new_phrase = None if phrase == old.phrase else phrase
        new_target = None if target == old.object else target
        if new_phrase is None and new_target is None:
            raise InputError("nothing to change: edit the phrase or the target first")
        label = self.store.edit_label(who, old.uid, object=new_target, phrase=new_phrase)
        self._saved(f"✓ edited: {text.describe(label)}")
        return label

    @action
    def delete(self) -> None:
        who = self._need_login()
        old = self._selected_label()
        self.store.delete_label(who, old.uid)
        self.selected = None
        self._saved(f"✓ deleted: {text.describe(old)}")

    @action
    def undo(self) -> str | None:
        who = self._need_login()
        what = self.store.undo(who, self.scene_id)
        if what is None:
            self._show("Nothing to undo.")
            return None
        self._saved(f"✓ undone: {what}")
        return what

    @action
    def set_done(self, done: bool | None = None) -> None:
        """Mark the chosen person done (or not); None toggles."""
        who = self._need_login()
        if self.person is None:
            raise InputError("choose a person first")
        done = self.person not in self._done if done is None else done
        self.store.set_done(who, self.scene_id, self.person, done)
        self._saved(f"✓ {self.person} marked {'done' if done else 'not done'}")

    @action
    def sync(self) -> None:
        """Show what the store now holds: the same annotator saved something in another tab."""
        if self.annotator is not None:
            self._reload()
            self._set_save_state()
            self._refresh_all()

    def labels(self) -> list[Label]:
        """This annotator's live labels in the scene (all people)."""
        with self._lock:
            return list(self._labels)

    # --- the video --------------------------------------------------------------------------

    @action
    def show_frame(self, index: int) -> None:
        if self.video is None:
            return
        index = self.video.clamp(int(index))
        self.frame = index
        self.page.image.image = self.video.image(index)
        self.page.slider.value = index
        wxyz, position = self.video.pose(index)
        self.overlay.show_camera(wxyz, position)
        self.page.frame.content = text.frame_caption(self.video.frames[index], index, len(self.video))
        self._flush()

    @action
    def step_frame(self, step: int) -> None:
        if self.video is not None:
            self.show_frame(self.frame + step)

    @action
    def play(self, playing: bool | None = None) -> None:
        """Start or stop the player (None toggles); at the last frame it starts from the first."""
        if self.player is None:
            return
        playing = not self.player.playing if playing is None else playing
        if playing:
            if self.frame >= len(self.video) - 1:
                self.show_frame(0)
            self.player.play()
        else:
            self.player.pause()
        self.page.play.label = "Pause" if playing else "Play"
        self._flush()

    def _advance(self) -> bool:
        """One player tick: the next frame; False (stop) at the end or once the client has left."""
        with self._lock:
            if self.closed or self.video is None:
                return False
            if self.frame >= len(self.video) - 1:
                self.page.play.label = "Play"
                self._flush()
                return False
            self.show_frame(self.frame + 1)
            return True

    # --- refreshing the page ----------------------------------------------------------------

    def _need_login(self) -> Annotator:
        if self.annotator is None:
            raise InputError("log in first")
        return self.annotator

    def _selected_label(self) -> Label:
        found = [lab for lab in self._labels if lab.uid == self.selected]
        if not found:
            raise InputError("choose one of your relations in the list first")
        return found[0]

    def _person_labels(self) -> list[Label]:
        return [lab for lab in self._labels if lab.subject == self.person]

    def _reload(self) -> None:
        who = self._need_login()
        self._labels = self.store.labels(who, self.scene_id)
        self._done = self.store.done(who, self.scene_id)

    def _saved(self, message: str) -> None:
        """After a write: re-read from the store (the record), then show what it now holds."""
        self._reload()
        self._last_saved = time.strftime("%H:%M:%S")
        self._set_save_state()
        self._show(message)
        self._refresh_all()
        self.app.sync_other_tabs(self)

    def _show(self, message: str, error: bool = False) -> None:
        self.message = message
        try:
            put(self.page.message, "content", text.escape(message))  # plain text: it may quote a phrase
            if error and self.annotator is not None:
                self._set_save_state(" · last action not saved")
            if self.annotator is None:
                put(self.page.login_note, "content", text.escape(message))
            self._flush()
        except Exception:  # showing a message must never be what kills the session
            log.exception("annotator session %s: could not show a message", self.client.client_id)

    def _set_save_state(self, note: str = "") -> None:
        """What the store holds of this annotator's work: the page's save indicator."""
        saved = f"saved ✓ {self._last_saved}" if self._last_saved else "all saved ✓"
        self.save_state = f"{saved} — {text.count(len(self._labels), 'label')}{note}"
        put(self.page.save, "content", self.save_state)

    def _login_note(self, message: str) -> None:
        self.message = message
        put(self.page.login_note, "content", text.escape(message))
        self._flush()

    def _flush(self) -> None:
        self.client.flush()  # send now rather than at the next 1/60 s window: lower latency

    def _refresh_all(self) -> None:
        self._refresh_people()
        self._refresh_targets()
        self._refresh_labels()
        self._refresh_preview()
        self._refresh_highlights()
        self.page.pick.value = self.pick_mode
        self._flush()

    def _refresh_people(self) -> None:
        current, humans = self.person, self.scene.humans
        self._persons = {text.person_option(h, h.id in self._done): h.id for h in humans}
        put(self.page.person, "options", list(self._persons))  # a changed ✓ resets the value: put it back
        by_id = {v: k for k, v in self._persons.items()}
        if current in by_id:
            self.page.person.value = by_id[current]
        self.page.done.value = self.person in self._done
        done = len(self._done & {h.id for h in humans})
        put(self.page.progress, "content", text.progress(done, len(humans)))

    def _refresh_targets(self, narrowing: bool = False) -> None:
        """The target list: what the filter matches, never the person; keeps the target if listed."""
        current, needle = self.target, self.page.filter.value.strip().lower()
        matches = [e for e in self.scene.targets if e.id != self.person and _matches(e, needle)]
        self._targets = {text.entity_option(e): e.id for e in matches}
        if needle and not matches:
            put(self.page.target, "options", [text.NO_MATCH])
            self.page.target.value = text.NO_MATCH
            return
        if narrowing and needle and len(matches) == 1:
            current = matches[0].id  # the filter found the one entity: choose it
        put(self.page.target, "options", [text.NO_TARGET, *self._targets])
        by_id = {v: k for k, v in self._targets.items()}
        self.page.target.value = by_id.get(current, text.NO_TARGET)
        if narrowing:
            self._refresh_highlights()

    def _refresh_labels(self) -> None:
        mine = self._person_labels()
        put(self.page.table, "content", text.relation_table(mine, self.person))
        self._label_options = {text.label_option(i, lab): lab.uid for i, lab in enumerate(mine, 1)}
        if self.selected not in self._label_options.values():
            self.selected = None
        put(self.page.relation, "options", [text.NO_LABEL, *self._label_options])
        by_uid = {v: k for k, v in self._label_options.items()}
        self.page.relation.value = by_uid.get(self.selected, text.NO_LABEL)
        others = [e for e in self.scene.targets if e.id != self.person]
        self._edit_targets = {text.entity_option(e): e.id for e in others}
        if others:
            put(self.page.edit_target, "options", list(self._edit_targets))
        chosen = next((lab for lab in mine if lab.uid == self.selected), None)
        for handle in (self.page.edit_phrase, self.page.edit_target, self.page.save_edit, self.page.delete):
            put(handle, "disabled", chosen is None)
        if chosen is not None:
            self.page.edit_phrase.value = chosen.phrase
            by_id = {v: k for k, v in self._edit_targets.items()}
            if chosen.object in by_id:
                self.page.edit_target.value = by_id[chosen.object]
        else:
            self.page.edit_phrase.value = ""

    def _refresh_preview(self) -> None:
        result, error = self.canonical(self.page.phrase.value)
        frame = self.app.canonicalizer.inventory.get(result.frame) if result and result.known else None
        put(self.page.preview, "content", text.preview(result, error, frame.description if frame else None))

    def _refresh_highlights(self) -> None:
        if self.annotator is not None:
            self.overlay.update(self.person, self.target, tuple(lab.object for lab in self._person_labels()))

    # --- the GUI ----------------------------------------------------------------------------

    def _build_gui(self) -> None:
        self._persons = {h.id: h.id for h in self.scene.humans}
        self._edit_targets: dict[str, str] = {}
        self.page = Page(self.client.gui, self.scene_id, list(self._persons), self.video)
        self._wire()

    def _wire(self) -> None:
        """Connect inputs to actions; updates we make ourselves (event.client None) are ignored."""

        def on_update(handle, fn: Callable[[Any], Any]) -> None:
            handle.on_update(lambda event: None if event.client is None else fn(event.target.value))

        def on_click(handle, fn: Callable[[], Any]) -> None:
            handle.on_click(lambda _event: fn())

        on_click(self.page.login_button, self.login)
        on_click(self.page.logout, self.logout)
        on_update(self.page.person, lambda v: self.choose_person(self._persons.get(v, v)))
        on_update(self.page.done, lambda v: self.set_done(bool(v)))
        on_click(self.page.next_person, self.next_person)
        on_update(self.page.pick, self.set_pick_mode)
        on_update(self.page.filter, self.set_filter)
        on_update(self.page.target, lambda v: self.choose_target(self._targets.get(v)))
        on_update(self.page.phrase, self.set_phrase)
        on_click(self.page.add, self.add)
        on_update(self.page.relation, lambda v: self.select_label(self._label_options.get(v)))
        on_click(self.page.save_edit, self.edit)
        on_click(self.page.delete, self.delete)
        on_click(self.page.undo, self.undo)
        if self.video is not None:
            on_update(self.page.slider, self.show_frame)
            on_click(self.page.play, self.play)

    def _add_commands(self) -> None:
        """Keyboard shortcuts through viser's command palette (client-scoped: this tab only)."""
        do = {
            "Add relation": self.add,
            "Undo": self.undo,
            "Next person": self.next_person,
            "Previous person": lambda: self.next_person(-1),
            "Mark person done": self.set_done,
            "Pick person in 3D": lambda: self.set_pick_mode("person"),
            "Pick target in 3D": lambda: self.set_pick_mode("target"),
            "Previous frame": lambda: self.step_frame(-1),
            "Play / pause": self.play,
            "Next frame": lambda: self.step_frame(1),
        }
        for label, key, modifier, what in text.SHORTCUTS:
            if self.video is None and text.is_video_command(label):
                continue
            command = self.client.gui.add_command(label, description=what, hotkey=key, modifier=modifier)
            command.on_trigger(lambda _event, fn=do[label]: fn())
            self._commands.append(command)


def put(handle: Any, name: str, value: Any) -> None:
    """Set a GUI property only if it changes: each set is a message to the browser."""
    value = tuple(value) if isinstance(value, list) else value
    if getattr(handle, name) != value:
        setattr(handle, name, value)


def _matches(entity: SceneEntity, needle: str) -> bool:
    return not needle or needle in entity.id.lower() or needle in entity.class_name.lower()
