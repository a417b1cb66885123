"""An annotator's relations: add, edit, delete, undo, done; the chosen person's list; the phrase's frame."""

from __future__ import annotations

import time
from collections.abc import Callable

from annotate.annotation_scene import AnnotationScene
from annotate.app import text
from annotate.app.page import put
from annotate.app.picking import Choice
from annotate.app.tab import Tab
from annotate.db.store import Label
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import Canonical, Canonicalizer


class LabelList:
    """Writes go straight to the store, then `saved` refreshes the page from what the store holds."""

    def __init__(self, tab: Tab, choice: Choice, scene: AnnotationScene, canonicalizer: Canonicalizer,
                 saved: Callable[[], None]) -> None:  # fmt: skip
        self.tab, self.page, self.store, self.scene_id = tab, tab.page, tab.store, tab.scene_id
        self.choice, self.scene, self.canonicalizer = choice, scene, canonicalizer
        self._after_save = saved
        self.selected: str | None = None  # uid of the relation chosen for editing
        self.options: dict[str, str] = {}  # dropdown text -> label uid
        self.edit_targets: dict[str, str] = {}  # dropdown text -> entity id

    def set_phrase(self, phrase: str) -> None:
        """The phrase as typed; its frame is shown beside it at once."""
        self.page.phrase.value = phrase
        self.refresh_preview()
        self.tab.flush()

    def canonical(self, phrase: str) -> tuple[Canonical | None, str | None]:
        """The phrase's frame, or the reason it has none."""
        if not phrase.strip():
            return None, None
        try:
            return self.canonicalizer(" ".join(phrase.split())), None
        except InputError as exc:
            return None, str(exc)

    def add(self) -> Label:
        """Add the chosen person's relation to the chosen target with the typed phrase."""
        who = self.tab.need_login()
        person, target = self.choice.person, self.choice.target
        if person is None:
            raise InputError("choose a person first")
        if target is None:
            raise InputError("choose a target: click it in 3D or pick it from the list")
        label = self.store.add_label(who, self.scene_id, person, target, self.page.phrase.value)
        self.page.target.value = self.page.target.options[0]
        self.page.phrase.value = ""
        self._saved(f"✓ added: {text.describe(label)}")
        return label

    def select_label(self, uid: str | None) -> None:
        self.tab.need_login()
        if uid is not None and uid not in {lab.uid for lab in self.choice.person_labels()}:
            raise InputError("no such relation of yours for this person")
        self.selected = uid
        self.refresh()
        self.tab.flush()

    def edit(self, phrase: str | None = None, target: str | None = None) -> Label:
        """Change the chosen relation's phrase and/or target (default: the edit boxes' values)."""
        who = self.tab.need_login()
        old = self._selected_label()
        phrase = self.page.edit_phrase.value if phrase is None else phrase
        target = self.edit_targets.get(self.page.edit_target.value, old.object) if target is None else target
        new_phrase = None if phrase == old.phrase else phrase
        new_target = None if target == old.object else target
        if new_phrase is None and new_target is None:
            raise InputError("nothing to change: edit the phrase or the target first")
        label = self.store.edit_label(who, old.uid, object=new_target, phrase=new_phrase)
        self._saved(f"✓ edited: {text.describe(label)}")
        return label

    def delete(self) -> None:
        who = self.tab.need_login()
        old = self._selected_label()
        self.store.delete_label(who, old.uid)
        self.selected = None
        self._saved(f"✓ deleted: {text.describe(old)}")

    def undo(self) -> str | None:
        """Take back the annotator's last add, edit or delete in the scene; what it undid, or None."""
        who = self.tab.need_login()
        what = self.store.undo(who, self.scene_id)
        if what is None:
            self.tab.show("Nothing to undo.")
            return None
        self._saved(f"✓ undone: {what}")
        return what

    def set_done(self, done: bool | None = None) -> None:
        """Mark the chosen person done (or not); None toggles."""
        who = self.tab.need_login()
        person = self.choice.person
        if person is None:
            raise InputError("choose a person first")
        done = person not in self.tab.done if done is None else done
        self.store.set_done(who, self.scene_id, person, done)
        self._saved(f"✓ {person} marked {'done' if done else 'not done'}")

    def refresh(self) -> None:
        """The chosen person's relations, the one chosen for editing, and the edit boxes."""
        mine, person = self.choice.person_labels(), self.choice.person
        put(self.page.table, "content", text.relation_table(mine, person))
        self.options = {text.label_option(i, lab): lab.uid for i, lab in enumerate(mine, 1)}
        if self.selected not in self.options.values():
            self.selected = None
        put(self.page.relation, "options", [text.NO_LABEL, *self.options])
        by_uid = {v: k for k, v in self.options.items()}
        self.page.relation.value = by_uid.get(self.selected, text.NO_LABEL)
        others = [e for e in self.scene.targets if e.id != person]
        self.edit_targets = {text.entity_option(e): e.id for e in others}
        if others:
            put(self.page.edit_target, "options", list(self.edit_targets))
        chosen = next((lab for lab in mine if lab.uid == self.selected), None)
        for handle in (self.page.edit_phrase, self.page.edit_target, self.page.save_edit, self.page.delete):
            put(handle, "disabled", chosen is None)
        if chosen is not None:
            self.page.edit_phrase.value = chosen.phrase
            by_id = {v: k for k, v in self.edit_targets.items()}
            if chosen.object in by_id:
                self.page.edit_target.value = by_id[chosen.object]
        else:
            self.page.edit_phrase.value = ""

    def refresh_preview(self) -> None:
        result, error = self.canonical(self.page.phrase.value)
        frame = self.canonicalizer.inventory.get(result.frame) if result and result.known else None
        put(self.page.preview, "content", text.preview(result, error, frame.description if frame else None))

    def _selected_label(self) -> Label:
        found = [lab for lab in self.tab.labels if lab.uid == self.selected]
        if not found:
            raise InputError("choose one of your relations in the list first")
        return found[0]

    def _saved(self, message: str) -> None:
        """After a write: re-read from the store (the record), then show what it now holds."""
        self.tab.reload()
        self.tab.last_saved = time.strftime("%H:%M:%S")
        self.tab.set_save_state()
        self.tab.show(message)
        self._after_save()
