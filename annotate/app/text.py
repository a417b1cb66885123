"""The page's words: markdown for the relation table, the phrase preview, progress and help."""

from __future__ import annotations

from annotate.annotation_scene import SceneEntity
from annotate.db.store import Label
from s3dsg.frames.canonicalize import Canonical

NO_TARGET = "(none chosen)"
NO_MATCH = "(no match)"
NO_LABEL = "(no relation chosen)"
DONE_MARK = " ✓"

# (label, hotkey, modifier, what it does): the command palette's shortcuts, and the help text
SHORTCUTS: tuple[tuple[str, str, str | None, str], ...] = (
    ("Add relation", "enter", "cmd/ctrl", "add the relation (Ctrl/Cmd+Enter)"),
    ("Undo", "Z", "cmd/ctrl", "undo your last add, edit or delete (Ctrl/Cmd+Z)"),
    ("Next person", "N", None, "next person (N)"),
    ("Previous person", "B", None, "previous person (B)"),
    ("Mark person done", "M", None, "mark the person done / not done (M)"),
    ("Pick person in 3D", "1", None, "a click in 3D picks the person (1)"),
    ("Pick target in 3D", "2", None, "a click in 3D picks the target (2)"),
    ("Previous frame", "J", None, "previous video frame (J)"),
    ("Play / pause", "K", None, "play or pause the video (K)"),
    ("Next frame", "L", None, "next video frame (L)"),
)


def entity_option(entity: SceneEntity) -> str:
    """A dropdown entry: the id, then the class where the id does not already say it."""
    if entity.id.startswith(entity.class_name):
        return entity.id
    return f"{entity.id} ({entity.class_name})"


def person_option(entity: SceneEntity, done: bool) -> str:
    return entity.id + (DONE_MARK if done else "")


def label_option(index: int, label: Label) -> str:
    return f"{index}. {label.frame} → {label.object}: {label.phrase}"


def describe(label: Label) -> str:
    return f"{label.subject} {label.frame} {label.object} ('{label.phrase}')"


def frame_text(frame: str, known: bool) -> str:
    return f"**{frame}**" if known else f"**{frame}** *(unplaced: no frame in the inventory)*"


def preview(result: Canonical | None, error: str | None, description: str | None) -> str:
    """What the phrase standardises to, shown beside the phrase box as one types."""
    if error:
        return f"⚠ {error}"
    if result is None:
        return "frame: *type a phrase, e.g. 'talking to'*"
    # the phrase as the server has it: what Add will save, whatever the box shows
    text = f"'{escape(result.phrase)}' → frame {frame_text(result.frame, result.known)}"
    if result.rule == "negated":
        text += " *(negated)*"
    if description:
        text += f" — {description}"
    return text


def relation_table(labels: list[Label], person: str | None) -> str:
    if person is None:
        return "*Choose a person to see your relations.*"
    if not labels:
        return f"*No relations yet for **{person}**.*"
    rows = [f"Your relations for **{person}** ({len(labels)}):", "", "| # | target | phrase | frame |",
            "|---|---|---|---|"]  # fmt: skip
    for i, label in enumerate(labels, 1):
        frame = label.frame if label.known_frame else f"{label.frame} (unplaced)"
        rows.append(f"| {i} | {label.object} | {escape(label.phrase)} | {frame} |")
    return "\n".join(rows)


def frame_caption(frame: int, index: int, count: int) -> str:
    return f"frame **{frame:06d}** ({index + 1} of {count})"


def progress(done: int, total: int) -> str:
    return f"people done **{done} of {total}**"


def escape(text: str) -> str:
    """Markdown-safe text: annotators' phrases must not break the table or inject markup."""
    for ch in "\\`*_{}[]<>()#+-!|~":
        text = text.replace(ch, "\\" + ch)
    return text


def help_text(video: bool) -> str:
    lines = [
        "**How to label**",
        "1. Choose a person (dropdown, or click them in 3D while *click in 3D picks* is *person*).",
        "2. Choose the target: click it in 3D, or pick it from the list (type in *filter* to narrow it).",
        "3. Describe the relation in your own words (*phrase*), e.g. 'talking to', 'sitting on'.",
        "4. **Add**. Every action is saved at once. Mark the person *done* when finished.",
        "",
        "**Shortcuts** (when not typing in a box; Ctrl/Cmd+K lists them)",
    ]
    lines += [f"- {what}" for label, _, _, what in SHORTCUTS if video or not is_video_command(label)]
    return "\n".join(lines)


def is_video_command(label: str) -> bool:
    return "frame" in label.lower() or "play" in label.lower()


def count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")
