"""Click options that commands of several jobs declare: one declaration each, one help text."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click


def seed_option(
    help: str = "The run's one seed.", *, maximum: int | None = None, **kwargs: Any
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """`--seed`: a non-negative integer (every random choice of the command derives from it).

    No upper bound by default: numpy's SeedSequence takes any; a library with a narrower seed
    (OMPL's is a 32-bit signed int) passes its `maximum`.
    """
    return click.option("--seed", type=click.IntRange(0, maximum), help=help, **kwargs)
