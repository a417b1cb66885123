"""What a generator returns, what it is handed, and the registry of generators."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from s3dsg.mesh import MeshData
from s3dsg.scene import AnchorKind
from synth.assets.textures import Palette

ParamValue = float | str
ParamDefault = float | str | tuple[float, float]
Anchor = tuple[AnchorKind, np.ndarray, np.ndarray]


@dataclass
class AssetGeometry:
    """A built asset in its local frame (origin at the footprint centre on the floor, front +Y).

    parts: one MeshData per material; anchors: (kind, position m, unit facing) in the local
    frame; size: (w, d, h) m; textures: name -> (H, W, 3) uint8 image, which a part's
    `Material.texture` names as `textures/{name}.png`; support_height: the height of the top
    surface things are placed on, or None; outside: names of parts that may reach beyond the
    size box (an open door's leaf), left out of `bounds` and so of the fit to size.
    """

    parts: list[MeshData]
    anchors: list[Anchor]
    size: np.ndarray
    textures: dict[str, np.ndarray] = field(default_factory=dict)
    support_height: float | None = None
    outside: frozenset[str] = frozenset()

    def bounds(self) -> np.ndarray:
        """(2, 3): lower and upper corners of the parts that fill the size box."""
        corners = np.concatenate([p.bounds() for p in self.parts if p.name not in self.outside])
        return np.stack([corners.min(0), corners.max(0)])

    def triangle_count(self) -> int:
        return int(sum(len(p.faces) for p in self.parts))


@dataclass(frozen=True)
class GenParams:
    """A generator's resolved parameters (ranges already sampled) and the home's palette."""

    values: Mapping[str, ParamValue]
    palette: Palette

    def num(self, key: str) -> float:
        return float(self.values[key])

    def count(self, key: str) -> int:
        """A parameter rounded to a whole number (half rounds up)."""
        return int(np.floor(float(self.values[key]) + 0.5))

    def text(self, key: str) -> str:
        return str(self.values[key])


Generator = Callable[[np.ndarray, GenParams, np.random.Generator], AssetGeometry]
GENERATORS: dict[str, Generator] = {}
# each generator's parameters and defaults (a 2-tuple default is a [min, max] range)
GENERATOR_PARAMS: dict[str, dict[str, ParamDefault]] = {}


def register(name: str, **defaults: ParamDefault) -> Callable[[Generator], Generator]:
    """Add a generator to the registry under `name`, with its parameters' defaults."""

    def add(fn: Generator) -> Generator:
        if name in GENERATORS:
            raise ValueError(f"generator '{name}' registered twice")
        GENERATORS[name] = fn
        GENERATOR_PARAMS[name] = dict(defaults)
        return fn

    return add


def choose(rng: np.random.Generator, options):
    """One of `options`, drawn alike (one integer from the stream)."""
    return options[int(rng.integers(len(options)))]


def anchor(
    kind: AnchorKind, position: tuple[float, float, float], facing: tuple[float, float, float]
) -> Anchor:
    """An anchor with float64 arrays and a unit facing."""
    f = np.asarray(facing, dtype=np.float64)
    return kind, np.asarray(position, dtype=np.float64), f / np.linalg.norm(f)
