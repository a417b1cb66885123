"""One annotator's widgets, made in that client's own `client.gui` (server.gui is shared by all)."""

from __future__ import annotations

from typing import Any

import viser

from annotate.app import text
from annotate.app.video import Video


class Page:
    """The handles of one client's page: a login form, then the annotation panel (hidden until login)."""

    def __init__(self, gui: viser.GuiApi, scene_id: str, people: list[str], video: Video | None) -> None:
        gui.add_markdown(f"### Social relations · `{scene_id}`")
        with gui.add_folder("Log in") as self.login_folder:
            self.name = gui.add_text("name", "")
            # viser has no password input: the token shows as typed, and is cleared at login
            self.token = gui.add_text("token", "", hint="the token you were given with your name")
            self.login_button = gui.add_button("Log in")
            self.login_note = gui.add_markdown("checking for a kept login…")
        with gui.add_folder("Annotate", visible=False) as self.main:
            self.who = gui.add_markdown("")
            self.logout = gui.add_button("Log out", color="gray")
            self.save = gui.add_markdown("")
            self.message = gui.add_markdown("")
            self.progress = gui.add_markdown("")
            self.person = gui.add_dropdown("person", people or ["(no people)"])
            self.done = gui.add_checkbox("done", False, hint="mark this person done (M)")
            self.next_person = gui.add_button("Next person")
            self.pick = gui.add_dropdown(
                "click in 3D picks", ["person", "target"], hint="what a click on a box in 3D chooses (1 / 2)"
            )
            with gui.add_folder("New relation"):
                self.filter = gui.add_text("filter", "", hint="narrow the target list, e.g. 'sofa'")
                self.target = gui.add_dropdown("target", [text.NO_TARGET])
                self.phrase = gui.add_text("phrase", "", hint="in your own words, e.g. 'talking to'")
                self.preview = gui.add_markdown("")
                self.add = gui.add_button("Add", hint="Ctrl/Cmd+Enter")
            with gui.add_folder("Your relations"):
                self.table = gui.add_markdown("")
                self.relation = gui.add_dropdown("relation", [text.NO_LABEL])
                self.edit_target = gui.add_dropdown("new target", [text.NO_TARGET], disabled=True)
                self.edit_phrase = gui.add_text("new phrase", "", disabled=True)
                self.save_edit = gui.add_button("Save edit", disabled=True)
                self.delete = gui.add_button("Delete", color="red", disabled=True)
                self.undo = gui.add_button("Undo", color="gray", hint="Ctrl/Cmd+Z")
            if video is not None:
                with gui.add_folder("Robot's video"):
                    self.image = gui.add_image(video.image(0), format="jpeg")
                    last = len(video) - 1
                    self.slider = gui.add_slider(
                        "frame", min=0, max=max(last, 1), step=1, initial_value=0, disabled=last == 0
                    )
                    self.play = gui.add_button("Play", disabled=last == 0)
                    self.frame = gui.add_markdown(text.frame_caption(video.frames[0], 0, len(video)))
            else:
                gui.add_markdown("*This scene has no camera path or frames: label from the 3D view.*")
            with gui.add_folder("Help", expand_by_default=False):
                gui.add_markdown(text.help_text(video is not None))


def put(handle: Any, name: str, value: Any) -> None:
    """Set a GUI property only if it changes: each set is a message to the browser."""
    value = tuple(value) if isinstance(value, list) else value
    if getattr(handle, name) != value:
        setattr(handle, name, value)
