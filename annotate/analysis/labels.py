"""Raw annotator labels and their standardisation to frames."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from s3dsg.entities import EntityId
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import MAX_PHRASE_CHARS, Canonicalizer, default_canonicalizer
from s3dsg.io import atomic_write_text, describe_validation_error


class RawLabel(BaseModel):
    """One annotator's open-vocabulary description of one human-entity relation."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    annotator: str = Field(min_length=1, max_length=64)
    scene: str = Field(min_length=1, max_length=128)
    subject: EntityId
    object: EntityId
    phrase: str = Field(min_length=1, max_length=MAX_PHRASE_CHARS)


class StandardLabel(RawLabel):
    """A raw label with the frame the core canonicaliser gives its phrase."""

    frame: str
    known_frame: bool


def read_labels(path: str | Path) -> Iterator[RawLabel]:
    """Labels from a JSON Lines file, one object per line; errors name the line."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such labels file")
    with path.open(encoding="utf-8") as handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                yield RawLabel.model_validate(json.loads(line))
            except json.JSONDecodeError as exc:
                raise InputError(f"{path}: line {number}: malformed JSON: {exc.msg}") from None
            except ValidationError as exc:
                raise InputError(f"{path}: line {number}: {describe_validation_error(exc)}") from None


def standardize(
    labels: Iterable[RawLabel], canonicalizer: Canonicalizer | None = None
) -> list[StandardLabel]:
    """Attach each label's frame."""
    canonicalizer = canonicalizer or default_canonicalizer()
    out = []
    for label in labels:
        result = canonicalizer(label.phrase)
        out.append(StandardLabel(**label.model_dump(), frame=result.frame, known_frame=result.known))
    return out


def write_labels(path: str | Path, labels: Iterable[BaseModel]) -> Path:
    """JSON Lines, written atomically."""
    return atomic_write_text(path, "".join(label.model_dump_json() + "\n" for label in labels))
