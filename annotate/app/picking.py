"""Whom and what an annotator labels: the person and target lists, the target filter, clicks in 3D."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

from annotate.annotation_scene import AnnotationScene, SceneEntity
from annotate.app import text
from annotate.app.overlay import Overlay
from annotate.app.page import put
from annotate.app.tab import Tab
from annotate.db.store import Label
from s3dsg.errors import InputError

PickMode = Literal["person", "target"]


class Choice:
    """The chosen person and target, read from the page's lists; `on_person` follows a new person."""

    def __init__(
        self, tab: Tab, scene: AnnotationScene, overlay: Overlay, on_person: Callable[[], None]
    ) -> None:
        self.tab, self.page, self.scene, self.overlay = tab, tab.page, scene, overlay
        self._on_person = on_person
        self.pick_mode: PickMode = "person"
        self.persons: dict[str, str] = {h.id: h.id for h in scene.humans}  # dropdown text -> entity id
        self.targets: dict[str, str] = {}

    @property
    def person(self) -> str | None:
        """The person being labelled: what the person list shows."""
        return self.persons.get(self.page.person.value)

    @property
    def target(self) -> str | None:
        """The chosen target: what the target list shows.

        Read from the list itself, whose value viser sets as the choice arrives, rather than
        from a callback: callbacks run on a thread pool, and an Add right after a choice may
        run before the choice's callback does.
        """
        return self.targets.get(self.page.target.value)

    def person_labels(self) -> list[Label]:
        """The annotator's labels of the chosen person."""
        return [lab for lab in self.tab.labels if lab.subject == self.person]

    def choose_person(self, entity_id: str) -> None:
        self.tab.need_login()
        person = self.scene.entity(entity_id)
        if not person.human:
            raise InputError(f"{entity_id} is not a person")
        self.page.person.value = {v: k for k, v in self.persons.items()}[entity_id]
        self.pick_mode = "target"  # the next click most likely picks what they relate to
        self.tab.show(f"Labelling {entity_id}: now choose a target.")
        self._on_person()

    def next_person(self, step: int = 1) -> None:
        ids = [h.id for h in self.scene.humans]
        i = ids.index(self.person) if self.person in ids else -1
        self.choose_person(ids[(i + step) % len(ids)])

    def choose_target(self, entity_id: str | None) -> None:
        self.tab.need_login()
        if entity_id is not None:
            entity = self.scene.entity(entity_id)
            if entity.id == self.person:
                raise InputError(f"{entity_id} is the person you are labelling: choose another target")
            if entity.class_name in ("floor", "wall", "ceiling"):
                raise InputError(f"{entity_id} is structure, not a relation target")
        if entity_id is not None and entity_id not in self.targets.values():
            self.page.filter.value = ""  # the list must be able to show the chosen target
            self.refresh_targets()
        by_id = {v: k for k, v in self.targets.items()}
        self.page.target.value = by_id.get(entity_id, self.page.target.options[0])
        self.highlight()
        self.tab.flush()

    def pick(self, entity_id: str) -> None:
        """A click on an entity in 3D: the person, or the target, as the pick mode says."""
        if self.tab.annotator is None:
            self.tab.login_note("⚠ log in first")
            return
        entity = self.scene.entity(entity_id)
        if self.pick_mode == "person" and entity.human:
            self.choose_person(entity_id)
        elif entity_id == self.person:
            raise InputError(f"{entity_id} is the person you are labelling: click the target")
        else:  # a non-person can only be a target, whatever the mode
            self.choose_target(entity_id)
            self.tab.show(f"Target: {entity_id}. Now describe the relation.")

    def set_pick_mode(self, mode: PickMode) -> None:
        if mode not in ("person", "target"):
            raise InputError(f"unknown pick mode {mode!r}")
        self.pick_mode = mode
        self.page.pick.value = mode
        self.tab.flush()

    def set_filter(self, value: str) -> None:
        self.page.filter.value = value
        self.refresh_targets(narrowing=True)
        self.tab.flush()

    def refresh_people(self) -> None:
        current, humans, done = self.person, self.scene.humans, self.tab.done
        self.persons = {text.person_option(h, h.id in done): h.id for h in humans}
        put(self.page.person, "options", list(self.persons))  # a changed ✓ resets the value: put it back
        by_id = {v: k for k, v in self.persons.items()}
        if current in by_id:
            self.page.person.value = by_id[current]
        self.page.done.value = self.person in done
        put(self.page.progress, "content", text.progress(len(done & {h.id for h in humans}), len(humans)))

    def refresh_targets(self, narrowing: bool = False) -> None:
        """The target list: what the filter matches, never the person; keeps the target if listed."""
        current, needle = self.target, self.page.filter.value.strip().lower()
        matches = [e for e in self.scene.targets if e.id != self.person and _matches(e, needle)]
        self.targets = {text.entity_option(e): e.id for e in matches}
        if needle and not matches:
            put(self.page.target, "options", [text.NO_MATCH])
            self.page.target.value = text.NO_MATCH
            return
        if narrowing and needle and len(matches) == 1:
            current = matches[0].id  # the filter found the one entity: choose it
        put(self.page.target, "options", [text.NO_TARGET, *self.targets])
        by_id = {v: k for k, v in self.targets.items()}
        self.page.target.value = by_id.get(current, text.NO_TARGET)
        if narrowing:
            self.highlight()

    def highlight(self) -> None:
        """The chosen person and target, and the person's relations, in this client's 3D view."""
        if self.tab.annotator is not None:
            self.overlay.update(self.person, self.target, tuple(lab.object for lab in self.person_labels()))


def _matches(entity: SceneEntity, needle: str) -> bool:
    return not needle or needle in entity.id.lower() or needle in entity.class_name.lower()
