"""Decoding any file a dataset lists (by its extension), and doing it for many files at once."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

from s3dsg.codecs import decode_exr, decode_image
from s3dsg.ply import decode_ply

PNG_END = b"IEND\xaeB`\x82"
JPEG_END = b"\xff\xd9"


def decode_file(path: Path) -> Any:
    """Decode a file by its extension; raises ValueError (or OSError) with what is wrong."""
    data = path.read_bytes()
    suffix = "".join(path.suffixes[-2:]) if path.name.endswith(".pkl.gz") else path.suffix.lower()
    if suffix == ".png":
        if not data.endswith(PNG_END):
            raise ValueError("truncated or corrupt PNG (no IEND chunk at the end)")
        return decode_image(data, "PNG", rgb=False)
    if suffix in (".jpg", ".jpeg"):
        if not data.rstrip(b"\0").endswith(JPEG_END):
            raise ValueError("truncated or corrupt JPEG (no end-of-image marker)")
        return decode_image(data, "JPEG", rgb=False)
    if suffix == ".exr":
        return decode_exr(data, channel=None)
    if suffix == ".ply":
        return decode_ply(data)
    if suffix == ".json":
        import json

        try:
            return json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"malformed JSON: {exc}") from None
    if suffix in (".yaml", ".yml"):
        import yaml

        try:
            return yaml.safe_load(data)
        except yaml.YAMLError as exc:
            raise ValueError(f"malformed YAML: {exc}") from None
    if suffix == ".pkl.gz":
        import gzip

        try:
            return gzip.decompress(data)
        except (OSError, EOFError) as exc:
            raise ValueError(f"corrupt gzip: {exc}") from None
    return data  # other kinds (text, USD): existence is the check


T = TypeVar("T")
R = TypeVar("R")


def parallel(func: Callable[[T], R], items: list[T]) -> list[R]:
    """`[func(x) for x in items]`, in a thread pool when there are several."""
    if len(items) < 4:
        return [func(x) for x in items]
    with ThreadPoolExecutor(max_workers=min(16, os.cpu_count() or 1)) as pool:
        return list(pool.map(func, items))
