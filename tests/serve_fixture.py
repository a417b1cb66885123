"""Helpers for tests that run a viser server in the test's process."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the viewer's tests use this module too, without the annotation job
    from annotate.app import AnnotatorServer
    from annotate.db.store import LabelStore


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(condition: Callable[[], object], timeout: float = 30.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def serve_fixture_scene(tmp_path: Path) -> tuple[AnnotatorServer, LabelStore, dict[str, str]]:
    """The fixture dataset served to two annotators, alice and bob; returns their tokens."""
    from dataset_fixture import make_dataset

    from annotate.annotation_scene import load_scene
    from annotate.app import serve_annotator
    from annotate.db.store import LabelStore

    scene = load_scene(make_dataset(tmp_path / "dataset"))
    store = LabelStore(tmp_path / "labels.sqlite")
    tokens = store.add_annotators(["alice", "bob"])
    return serve_annotator(scene, store, port=free_port(), block=False), store, tokens
