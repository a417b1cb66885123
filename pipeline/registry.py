"""Back-end tables: name -> "module:Class", imported only when chosen."""

from __future__ import annotations

from importlib import import_module

from s3dsg.errors import InputError


def load_backend(table: dict[str, str], name: str, what: str):
    """The class registered as `name` in `table`; InputError naming the known ones."""
    if name not in table:
        raise InputError(f"unknown {what} {name!r}; known: {', '.join(sorted(table))}")
    module, _, attr = table[name].partition(":")
    return getattr(import_module(module), attr)
