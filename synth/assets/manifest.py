"""The asset manifest: every asset the scene generator may place, validated on load.

`assets_manifest/assets.toml` holds `[[asset]]` tables; see `assets_manifest/README.md`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PositiveFloat,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

import synth
from s3dsg.errors import InputError
from s3dsg.io import describe_validation_error
from s3dsg.scene import AnchorKind, AssetCategory
from synth.assets.procedural import GENERATOR_PARAMS, GENERATORS

Affordance = Literal[
    "sittable", "lieable", "screen", "readable", "usable", "cookable", "support_surface", "graspable"
]
Placement = Literal["floor", "wall", "on_surface"]
Size = tuple[PositiveFloat, PositiveFloat, PositiveFloat]
MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".usd", ".usda", ".usdc")


def default_manifest_path() -> Path:
    """`assets_manifest/assets.toml` at the repository root."""
    return Path(synth.__file__).resolve().parent.parent / "assets_manifest" / "assets.toml"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AnchorSpec(_Strict):
    """An interaction anchor in normalised box coordinates (fractions of the asset's size)."""

    kind: AnchorKind
    position: tuple[float, float, float] = Field(
        description="x, y: fractions of width / depth from the centre (|v| <= 2, 0.5 is the side); "
        "z: fraction of height in [0, 1]"
    )
    facing: tuple[float, float, float] = Field(description="local direction a person there faces; normalised")

    @field_validator("position")
    @classmethod
    def _in_range(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not (-2.0 <= v[0] <= 2.0 and -2.0 <= v[1] <= 2.0):
            raise ValueError("x and y are fractions of width and depth and must lie in [-2, 2]")
        if not 0.0 <= v[2] <= 1.0:
            raise ValueError("z is a fraction of height and must lie in [0, 1]")
        return v

    @field_validator("facing")
    @classmethod
    def _unit(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = float(np.linalg.norm(v))
        if norm < 1e-9:
            raise ValueError("facing must be a non-zero direction")
        return (v[0] / norm, v[1] / norm, v[2] / norm)


class ProceduralSource(_Strict):
    """Built by a registered generator; a 2-list parameter is a [min, max] range sampled uniformly."""

    kind: Literal["procedural"]
    generator: str
    params: dict[str, float | str | list[float]] = Field(default_factory=dict)

    @field_validator("generator")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in GENERATORS:
            raise ValueError(f"unknown generator '{v}' (known: {', '.join(sorted(GENERATORS))})")
        return v

    @field_validator("params")
    @classmethod
    def _params(cls, v: dict[str, float | str | list[float]], info: ValidationInfo) -> dict:
        generator = info.data.get("generator")
        if generator is None:  # already reported as an unknown generator
            return v
        known = GENERATOR_PARAMS[generator]
        for key, value in v.items():
            if key not in known:
                names = ", ".join(sorted(known)) or "none"
                raise ValueError(f"unknown parameter '{key}' for generator '{generator}' (known: {names})")
            _check_param(key, value, known[key])
        return v


def _check_param(
    key: str, value: float | str | list[float], default: float | str | tuple[float, float]
) -> None:
    if isinstance(default, str) != isinstance(value, str):
        raise ValueError(
            f"parameter '{key}' must be {'a string' if isinstance(default, str) else 'a number or a range'}"
        )
    if isinstance(value, list) and (len(value) != 2 or value[0] > value[1]):
        raise ValueError(f"parameter '{key}': a range is [min, max] with min <= max, got {value}")


class FileSource(_Strict):
    """A mesh file (GLB, glTF, OBJ or USD) next to the manifest, checked by its sha256."""

    kind: Literal["file"]
    path: str = Field(description="relative to the manifest file's folder")
    sha256: str = Field(pattern=r"^[0-9a-fA-F]{64}$")
    up_axis: Literal["Y", "Z"] = Field(
        default="Z", description="Z: already Z-up, front +Y. Y: glTF-style Y-up, front +Z"
    )
    _base_dir: Path | None = PrivateAttr(default=None)

    @field_validator("path")
    @classmethod
    def _suffix(cls, v: str) -> str:
        if not v.lower().endswith(MESH_SUFFIXES):
            raise ValueError(f"unsupported mesh file '{v}' (use {', '.join(MESH_SUFFIXES)})")
        return v

    def resolved_path(self) -> Path:
        """The file's path: relative to the manifest's folder when loaded from one."""
        path = Path(self.path)
        return path if path.is_absolute() or self._base_dir is None else self._base_dir / path


Source = Annotated[ProceduralSource | FileSource, Field(discriminator="kind")]


class AssetEntry(_Strict):
    """One placeable asset: what it is, where its geometry comes from, how people use it."""

    id: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    class_name: str = Field(min_length=1, description="display name")
    semantic_class: str = Field(min_length=1, description="taxonomy label, e.g. chair, tv, sofa")
    category: AssetCategory
    source: Source
    licence: str = Field(min_length=1)
    size_min: Size = Field(description="(width X, depth Y, height Z) m")
    size_max: Size
    affordances: list[Affordance] = Field(default_factory=list)
    anchors: list[AnchorSpec] = Field(default_factory=list)
    placement: Placement

    @field_validator("size_max")
    @classmethod
    def _ordered(cls, v: tuple[float, float, float], info: ValidationInfo) -> tuple[float, float, float]:
        low = info.data.get("size_min")
        if low is not None:
            for i, axis in enumerate(("width", "depth", "height")):
                if v[i] < low[i]:
                    raise ValueError(f"{axis} {v[i]} is below size_min.{i} = {low[i]}")
        return v


class AssetManifest(_Strict):
    """The asset entries, ids unique."""

    assets: list[AssetEntry]

    @model_validator(mode="after")
    def _unique(self) -> AssetManifest:
        seen: set[str] = set()
        for entry in self.assets:
            if entry.id in seen:
                raise ValueError(f"duplicate asset id '{entry.id}'")
            seen.add(entry.id)
        return self

    @property
    def entries(self) -> list[AssetEntry]:
        """The entries (an alias of `assets`)."""
        return self.assets

    def get(self, asset_id: str) -> AssetEntry:
        """The entry with this id; an unknown id is an InputError."""
        for entry in self.assets:
            if entry.id == asset_id:
                return entry
        raise InputError(f"unknown asset id '{asset_id}'")

    def ids(self) -> list[str]:
        return [e.id for e in self.assets]

    def by_class(self, semantic_class: str) -> list[AssetEntry]:
        return [e for e in self.assets if e.semantic_class == semantic_class]

    def by_affordance(self, affordance: Affordance) -> list[AssetEntry]:
        return [e for e in self.assets if affordance in e.affordances]

    def merged(self, other: AssetManifest) -> AssetManifest:
        """This manifest with another's entries appended (a user's own assets); ids stay unique."""
        clash = sorted(set(self.ids()) & set(other.ids()))
        if clash:
            raise InputError(f"asset ids defined twice: {', '.join(clash)}")
        return AssetManifest.model_construct(assets=[*self.assets, *other.assets])


def load_manifest(path: str | Path | None = None) -> AssetManifest:
    """Read and validate a manifest; errors name the file, the asset and the field."""
    path = default_manifest_path() if path is None else Path(path)
    raw = _read_toml(path)
    entries: list[AssetEntry] = []
    where: dict[str, int] = {}
    for index, item in enumerate(raw):
        label = _label(item, index)
        try:
            entry = AssetEntry.model_validate(item)
        except ValidationError as exc:
            raise InputError(f"{path}: {label}: {describe_validation_error(exc)}") from None
        if entry.id in where:
            raise InputError(f"{path}: {label}: id: duplicate of asset #{where[entry.id] + 1}")
        where[entry.id] = index
        if isinstance(entry.source, FileSource):
            entry.source._base_dir = path.resolve().parent
        entries.append(entry)
    return AssetManifest(assets=entries)


def _label(item: object, index: int) -> str:
    name = item.get("id") if isinstance(item, dict) else None
    return f"asset '{name}'" if isinstance(name, str) and name else f"asset #{index + 1} (no id)"


def _read_toml(path: Path) -> list:
    """The list of `[[asset]]` tables of a manifest file."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such manifest file") from None
    except (IsADirectoryError, UnicodeDecodeError):
        raise InputError(f"{path}: not a UTF-8 TOML manifest file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML: {exc}") from None
    extra = sorted(set(data) - {"asset"})
    if extra:
        raise InputError(
            f"{path}: unknown top-level key(s) {', '.join(extra)}; a manifest holds [[asset]] tables"
        )
    raw = data.get("asset")
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{path}: no [[asset]] tables")
    return raw
