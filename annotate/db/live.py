"""Each annotator's live labels in a scene, kept by replaying only the events not yet seen.

The event log is append-only and its `seq` order is its commit order (SQLite lets one writer
at a time, in this process or another), so a view that has applied every event up to some
`seq` stays exact by reading the rows after it: usually the one event the annotator just
wrote, instead of every label they have (the query that re-read them all was a fifth of an
add's CPU in the browser annotator, and grows with the labels).
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

L = TypeVar("L")
# (event row, the label's first seq) -> the label as that event leaves it
MakeLabel = Callable[[sqlite3.Row, int], L]

NEW_EVENTS = (
    "SELECT e.*, a.name AS annotator FROM events e JOIN annotators a ON a.id = e.annotator_id "
    "WHERE e.annotator_id=? AND e.scene=? AND e.seq>? AND e.label_uid IS NOT NULL ORDER BY e.seq"
)


@dataclass
class _View(Generic[L]):
    seq: int = 0  # every event up to here is applied
    created: dict[str, int] = field(default_factory=dict)  # uid -> its first event's seq
    live: dict[str, L] = field(default_factory=dict)  # uid -> label, deleted ones left out


class LiveLabels(Generic[L]):
    """`labels(conn, annotator_id, scene)`: what `LabelStore` would read from the whole log."""

    def __init__(self, make_label: MakeLabel) -> None:
        self._make_label = make_label
        self._views: dict[tuple[int, str], _View] = {}
        self._lock = threading.Lock()  # query and apply as one step: two readers never interleave

    def labels(self, c: sqlite3.Connection, annotator_id: int, scene: str) -> list[L]:
        """Live labels, oldest first (by their first event, as the log orders them)."""
        with self._lock:
            view = self._views.setdefault((annotator_id, scene), _View())
            for row in c.execute(NEW_EVENTS, (annotator_id, scene, view.seq)):
                uid = row["label_uid"]
                created = view.created.setdefault(uid, row["seq"])
                if row["action"] == "delete":
                    view.live.pop(uid, None)
                else:  # add, edit, restore: the label is now as this event leaves it
                    view.live[uid] = self._make_label(row, created)
                view.seq = row["seq"]
            return sorted(view.live.values(), key=lambda label: view.created[label.uid])
