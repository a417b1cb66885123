"""Procedural asset generators, registered by name in `GENERATORS`.

Each generator takes (size (w, d, h) m, `GenParams`, rng) and returns an `AssetGeometry`
in the asset's local frame: origin at the footprint centre on the floor, +Z up, front +Y.
"""

from synth.assets.procedural import (
    clutter,
    decor,
    electronics,
    household,
    kitchen,
    seating,
    storage,
    structure,
)
from synth.assets.procedural.base import (
    GENERATOR_PARAMS,
    GENERATORS,
    AssetGeometry,
    Generator,
    GenParams,
    register,
)

__all__ = [
    "GENERATORS",
    "GENERATOR_PARAMS",
    "AssetGeometry",
    "GenParams",
    "Generator",
    "clutter",
    "decor",
    "electronics",
    "household",
    "kitchen",
    "register",
    "seating",
    "storage",
    "structure",
]
