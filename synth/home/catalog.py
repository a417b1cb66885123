"""The composer's view of the asset manifest: build an asset by the template's name for it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.layout import InvalidDraw


@dataclass
class Built:
    """A manifest entry and the geometry built from it, in the asset's local frame."""

    entry: object  # synth.assets.manifest.AssetEntry
    geom: object  # synth.assets.build.AssetGeometry

    @property
    def size(self) -> np.ndarray:
        return np.asarray(self.geom.size, float)

    @property
    def anchors(self):
        return self.geom.anchors

    @property
    def support_height(self) -> float | None:
        return self.geom.support_height

    @property
    def parts(self):
        return self.geom.parts

    @property
    def textures(self) -> dict[str, np.ndarray]:
        return self.geom.textures


class Catalog:
    """Maps template kinds ("sofa", "tv_wall") to manifest entries and builds them."""

    def __init__(self, manifest, palette=None) -> None:
        self.manifest = manifest
        self.palette = palette  # one palette for every asset of a home, so colours match
        self._by_kind: dict[str, list] = {}
        ids = {e.id for e in manifest.entries}
        for entry in manifest.entries:
            self._by_kind.setdefault(entry.id, []).append(entry)
            # Variants "sofa_3seat", "sofa_2seat" all answer to "sofa".
            base = entry.id.rsplit("_", 1)[0]
            if base not in ids:
                self._by_kind.setdefault(base, []).append(entry)

    def has(self, kind: str) -> bool:
        return kind in self._by_kind

    def entries(self, kind: str) -> list:
        if kind not in self._by_kind:
            raise InvalidDraw(f"the asset manifest has no {kind}")
        return self._by_kind[kind]

    def build(self, kind: str, rng: np.random.Generator, size=None) -> Built:
        from synth.assets.build import build_asset

        options = self.entries(kind)
        entry = options[int(rng.integers(len(options)))] if len(options) > 1 else options[0]
        return Built(entry, build_asset(entry, size, rng, palette=self.palette))
