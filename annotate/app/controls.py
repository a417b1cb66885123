"""The page's inputs and keyboard shortcuts, connected to the session's actions."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import viser

from annotate.app import text
from annotate.app.labelling import LabelList
from annotate.app.page import Page
from annotate.app.picking import Choice, PickMode


class Actions(Protocol):
    """What the inputs and shortcuts call: `Session`'s actions."""

    def login(self) -> object: ...
    def logout(self) -> object: ...
    def choose_person(self, entity_id: str) -> object: ...
    def next_person(self, step: int = 1) -> object: ...
    def set_done(self, done: bool | None = None) -> object: ...
    def set_pick_mode(self, mode: PickMode) -> object: ...
    def set_filter(self, value: str) -> object: ...
    def choose_target(self, entity_id: str | None) -> object: ...
    def set_phrase(self, phrase: str) -> object: ...
    def add(self) -> object: ...
    def select_label(self, uid: str | None) -> object: ...
    def edit(self) -> object: ...
    def delete(self) -> object: ...
    def undo(self) -> object: ...
    def show_frame(self, index: int) -> object: ...
    def step_frame(self, step: int) -> object: ...
    def play(self) -> object: ...


Run = Callable[..., None]  # queues an action: `ActionQueue.submit`


def queued(run: Run, fn: Callable[[], Any]) -> Callable[[Any], Any]:
    """A click or command callback that queues `fn` with `run` (a coroutine: viser awaits it on
    its event loop, which only queues the action; a plain function would go to viser's pool)."""

    async def queue(_event) -> None:
        run(fn)

    return queue


def wire(page: Page, act: Actions, choice: Choice, labels: LabelList, video: bool, run: Run) -> None:
    """Connect inputs to actions, queued with `run`; our own updates (event.client None) are ignored.

    The callbacks are coroutines so that viser calls them on its event loop, which only
    queues the action: a plain function would go to viser's thread pool first.
    """

    def on_update(handle, fn: Callable[[Any], Any]) -> None:
        async def queue(event) -> None:
            if event.client is not None:
                run(fn, event.target.value)

        handle.on_update(queue)

    def on_click(handle, fn: Callable[[], Any]) -> None:
        handle.on_click(queued(run, fn))

    page.login_button.on_click(lambda _event: act.login())  # not queued: its token check takes ~50 ms
    on_click(page.logout, act.logout)
    on_update(page.person, lambda v: act.choose_person(choice.persons.get(v, v)))
    on_update(page.done, lambda v: act.set_done(bool(v)))
    on_click(page.next_person, act.next_person)
    on_update(page.pick, act.set_pick_mode)
    on_update(page.filter, act.set_filter)
    on_update(page.target, lambda v: act.choose_target(choice.targets.get(v)))
    on_update(page.phrase, act.set_phrase)
    on_click(page.add, act.add)
    on_update(page.relation, lambda v: act.select_label(labels.options.get(v)))
    on_click(page.save_edit, act.edit)
    on_click(page.delete, act.delete)
    on_click(page.undo, act.undo)
    if video:
        on_update(page.slider, act.show_frame)
        on_click(page.play, act.play)


class Shortcuts:
    """Keyboard shortcuts through viser's command palette (client-scoped: this tab only), while logged in."""

    def __init__(self, client: viser.ClientHandle, act: Actions, video: bool, run: Run) -> None:
        self.client, self.video, self.run = client, video, run
        self.do: dict[str, Callable[[], Any]] = {
            "Add relation": act.add,
            "Undo": act.undo,
            "Next person": act.next_person,
            "Previous person": lambda: act.next_person(-1),
            "Mark person done": act.set_done,
            "Pick person in 3D": lambda: act.set_pick_mode("person"),
            "Pick target in 3D": lambda: act.set_pick_mode("target"),
            "Previous frame": lambda: act.step_frame(-1),
            "Play / pause": act.play,
            "Next frame": lambda: act.step_frame(1),
        }
        self._commands: list = []

    def add(self) -> None:
        for label, key, modifier, what in text.SHORTCUTS:
            if not self.video and text.is_video_command(label):
                continue
            command = self.client.gui.add_command(label, description=what, hotkey=key, modifier=modifier)
            command.on_trigger(queued(self.run, self.do[label]))
            self._commands.append(command)

    def remove(self) -> None:
        for command in self._commands:
            command.remove()
        self._commands = []
