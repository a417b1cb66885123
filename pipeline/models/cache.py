"""A disk cache of reasoner answers, so a rerun (or an interrupted run resumed) costs no calls.

One file per answer, `DIR/<key[:2]>/<key>.json`, written atomically (temporary file, then
rename): a run killed mid-way leaves whole entries or none, several threads (or processes)
may read and write at once, and two writers of one key write the same answer. Only validated
answers are stored; failed calls are not, so a rerun tries them again.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from s3dsg.io import atomic_write_text, model_text
from s3dsg.schema import Versioned

log = logging.getLogger(__name__)


class CacheEntry(Versioned):
    key: str
    model: str
    task: str
    value: dict[str, Any]  # the validated answer, as JSON
    prompt_tokens: int = 0  # what the answer cost when it was made
    completion_tokens: int = 0


def cache_key(
    model: str, task: str, messages: Sequence[str], images: Sequence[bytes], schema: dict[str, Any]
) -> str:
    """sha256 over the model, the task, the rendered prompt texts, the image bytes and the schema."""
    document = {
        "model": model,
        "task": task,
        "messages": list(messages),
        "images": [hashlib.sha256(image).hexdigest() for image in images],
        "schema": schema,
    }
    text = json.dumps(document, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class RunCache:
    def __init__(self, directory: str | Path):
        self.directory = Path(directory)

    def path(self, key: str) -> Path:
        return self.directory / key[:2] / f"{key}.json"

    def get(self, key: str) -> CacheEntry | None:
        """The stored entry, or None when absent or unreadable (it is then made again)."""
        path = self.path(key)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        try:
            entry = CacheEntry.model_validate_json(text)
        except ValidationError as exc:
            log.warning("%s: unreadable cache entry, asking again (%s)", path, exc.errors()[0]["msg"])
            return None
        return entry if entry.key == key else None

    def put(self, entry: CacheEntry) -> Path:
        return atomic_write_text(self.path(entry.key), model_text(entry))
