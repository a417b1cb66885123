"""Raw labels (or the whole audit trail) out of the label database as JSON Lines or CSV."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from pydantic import BaseModel

from s3dsg.errors import InputError
from s3dsg.io import atomic_write_text

ExportFormat = Literal["jsonl", "csv"]
FORMATS: tuple[ExportFormat, ...] = ("jsonl", "csv")


def export_rows(
    rows: Sequence[BaseModel], model: type[BaseModel], path: str | Path, fmt: ExportFormat
) -> Path:
    """Write `rows` (labels or events, instances of `model`) to `path`, atomically."""
    if fmt == "jsonl":
        return atomic_write_text(path, "".join(r.model_dump_json() + "\n" for r in rows))
    if fmt == "csv":
        return atomic_write_text(path, to_csv(rows, model))
    raise InputError(f"unknown export format '{fmt}': one of {', '.join(FORMATS)}")


def to_csv(rows: Sequence[BaseModel], model: type[BaseModel]) -> str:
    """A header of the model's fields and one row each (the csv module does the quoting)."""
    fields = list(model.model_fields)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(row.model_dump(mode="json"))
    return buffer.getvalue()
