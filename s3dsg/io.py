"""Atomic file writes and validated model reads shared by every writer."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from s3dsg.errors import InputError

M = TypeVar("M", bound=BaseModel)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to `path` through a temporary file in the same folder, then rename.

    A reader sees either the old file or the whole new one, never a partial write.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 text atomically (see `atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def model_text(model: BaseModel) -> str:
    """A model as our files hold it: indented JSON with a final newline."""
    return model.model_dump_json(indent=2) + "\n"


def write_model(path: str | os.PathLike[str], model: BaseModel) -> Path:
    """Write a pydantic model as `model_text`, atomically."""
    return atomic_write_text(path, model_text(model))


def describe_validation_error(error: ValidationError) -> str:
    """One line naming each offending field, e.g. `humans.0.state.gaze_direction: ...`."""
    parts = []
    for item in error.errors():
        where = ".".join(str(p) for p in item["loc"]) or "(top level)"
        # our own validators' messages read better without pydantic's "Value error, " prefix
        msg = str(item["ctx"]["error"]) if item["type"] == "value_error" and "ctx" in item else item["msg"]
        parts.append(f"{where}: {msg}")
    return "; ".join(parts)


def read_json(path: str | os.PathLike[str]) -> object:
    """Read a JSON file, raising `InputError` naming the file for a missing or corrupt one."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a JSON file") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: malformed JSON at line {exc.lineno}: {exc.msg}") from None


def read_model(path: str | os.PathLike[str], cls: type[M]) -> M:
    """Read and validate a JSON file as `cls`; errors name the file and the field."""
    data = read_json(path)
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise InputError(f"{path}: invalid {cls.__name__}: {describe_validation_error(exc)}") from None


def read_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A TOML (.toml) or YAML (.yaml, .yml) file as a dict; errors name the file."""
    import tomllib

    import yaml

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such config file")
    text = path.read_text(encoding="utf-8")
    try:
        if path.suffix == ".toml":
            data = tomllib.loads(text)
        elif path.suffix in (".yaml", ".yml"):
            data = yaml.safe_load(text) or {}
        else:
            raise InputError(f"{path}: config must be .toml, .yaml or .yml")
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as exc:
        raise InputError(
            f"{path}: malformed {path.suffix[1:].upper()}: {' '.join(str(exc).split())}"
        ) from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: config must be a table of settings, not {type(data).__name__}")
    return data
