"""Click options that commands of several jobs declare: one declaration each, one help text."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

# numpy's SeedSequence takes any non-negative integer; OMPL's seed is a 32-bit signed int.
MAX_SEED = 2**63 - 1


def seed_option(
    help: str = "The run's one seed.", *, maximum: int = MAX_SEED, **kwargs: Any
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """`--seed`: a non-negative integer (every random choice of the command derives from it)."""
    return click.option("--seed", type=click.IntRange(0, maximum), help=help, **kwargs)
