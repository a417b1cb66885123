"""Per scene: how people look. Skin tone along the body model's tone scale, clothing
colours from a hue, saturation and value range, shoe shade, a pattern per garment (top and
bottom: solid, stripes, checks or plaid); and, when asked, body shape.

The colours and patterns are drawn after the people are placed and only change their parts'
look: a recolour keeps vertices and triangles; a pattern gives its garment UVs (a cylinder
about the body's vertical axis, laid out once on that body's rest mesh, `synth.people.clothing`)
with copies of the vertices on its back seam, at the same positions, and a texture in the
scene's textures. So placement and its collision checks stay exactly as validated, and masks,
depth and the clouds' points are the same with and without them. The posed bodies get the new
appearance too, so speakers' faces, re-posed per frame, keep colours, UVs and texture. On a
stage read back from USD (no bodies) a garment keeps the UVs it was written with, or, without
any, is laid out on its mesh as posed (its faces do not move there).

Body shape (`weight`, `muscle`, `proportions`: anny's phenotype values, within its [0, 1]) is
drawn instead inside the people stage, for each body before it is posed, placed and checked
for collisions (`shape`, called by `synth.home.people_stage`), so a body that no longer fits
is drawn again like any other. It changes the people's meshes and so the masks: off (None)
unless a range is given.
"""

from __future__ import annotations

import colorsys
from dataclasses import replace
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from s3dsg.mesh import MeshData
from synth.people.appearance import part_split
from synth.people.clothing import Garment, GarmentLayout, cylinder_layout, rest_vertices, textured_part
from synth.randomizers.base import RGB, FloatRange, Randomizer, uniform

Pattern = Literal["solid", "stripes", "checks", "plaid"]
PATTERNS: tuple[str, ...] = ("solid", "stripes", "checks", "plaid")
GARMENTS = ("top", "bottom")

SKIN_SCALE: tuple[RGB, ...] = (
    (0.95, 0.80, 0.70),
    (0.87, 0.68, 0.56),
    (0.78, 0.58, 0.45),
    (0.65, 0.46, 0.34),
    (0.50, 0.34, 0.24),
    (0.30, 0.20, 0.14),
)  # light to dark, spanning the appearance module's tones a little past each end


class PeopleRandomizer(Randomizer):
    """Skin tone and clothing colours per person."""

    kind: Literal["people"] = "people"
    skin_tone: FloatRange = Field(default=(0.0, 1.0), description="0 lightest to 1 darkest")
    clothing_saturation: FloatRange = Field(default=(0.1, 0.8))
    clothing_value: FloatRange = Field(default=(0.15, 0.9))
    shoe_value: FloatRange = Field(default=(0.05, 0.5))
    clothing_patterns: list[Pattern] = Field(
        default_factory=lambda: list(PATTERNS),
        min_length=1,
        description="drawn per garment, each entry alike (list one twice to weight it)",
    )
    weight: FloatRange | None = Field(default=None, description="anny's weight, e.g. [0.1, 0.95]")
    muscle: FloatRange | None = Field(default=None, description="anny's muscle, e.g. [0.1, 0.9]")
    proportions: FloatRange | None = Field(default=None, description="anny's proportions, e.g. [0.1, 0.9]")

    @field_validator(
        "skin_tone", "clothing_saturation", "clothing_value", "shoe_value", "weight", "muscle", "proportions"
    )
    @classmethod
    def _unit(cls, v: tuple[float, float] | None) -> tuple[float, float] | None:
        if v is not None and (v[0] < 0.0 or v[1] > 1.0):
            raise ValueError("must lie within [0, 1]")
        return v

    def shapes(self) -> bool:
        return any(v is not None for v in (self.weight, self.muscle, self.proportions))

    def shape(self, phenotype: dict[str, float], rng: np.random.Generator) -> dict[str, float]:
        """The phenotype with the asked shape values drawn anew (gender, age, height kept)."""
        out = dict(phenotype)
        for key in ("weight", "muscle", "proportions"):
            span = getattr(self, key)
            if span is not None:
                out[key] = round(uniform(rng, span), 6)
        return out

    def draw_colours(self, rng: np.random.Generator) -> dict[str, RGB]:
        """One person's skin, top, bottom and shoe colours."""
        t = uniform(rng, self.skin_tone) * (len(SKIN_SCALE) - 1)
        i = min(int(t), len(SKIN_SCALE) - 2)
        skin = (1 - (t - i)) * np.array(SKIN_SCALE[i]) + (t - i) * np.array(SKIN_SCALE[i + 1])
        clothes = []
        for _ in range(2):
            h = float(rng.uniform())
            s, v = uniform(rng, self.clothing_saturation), uniform(rng, self.clothing_value)
            clothes.append(colorsys.hsv_to_rgb(h, s, v))
        shoe = uniform(rng, self.shoe_value)
        return {
            "skin": _rgb(skin),
            "top": _rgb(clothes[0]),
            "bottom": _rgb(clothes[1]),
            "shoes": (round(shoe, 4), round(shoe, 4), round(shoe * 0.95, 4)),
        }

    def draw_patterns(self, rng: np.random.Generator) -> dict[str, tuple[str, int]]:
        """One person's pattern and texture variant per garment (no draw where only one is listed)."""
        from synth.assets.textures import TEXTURE_VARIANTS

        out = {}
        for garment in GARMENTS:
            n = len(self.clothing_patterns)
            kind = self.clothing_patterns[int(rng.integers(n)) if n > 1 else 0]
            out[garment] = (kind, 0 if kind == "solid" else int(rng.integers(TEXTURE_VARIANTS)))
        return out

    def scene(self, scene, rng: np.random.Generator):
        humans = sorted(scene.record.humans, key=lambda h: h.id)
        # Colours first, patterns after, each in id order: the colours are drawn as before patterns existed.
        colours = {person.id: self.draw_colours(rng) for person in humans}
        patterns = {person.id: self.draw_patterns(rng) for person in humans}
        geometry = dict(scene.geometry)
        bodies = dict(scene.bodies)
        textures = dict(scene.textures)
        drawn: dict[str, Any] = {}
        for person in humans:
            looks = colours[person.id]
            drawn[person.id] = {"skin": list(looks["skin"])} | {
                g: patterns[person.id][g][0] for g in GARMENTS
            }
            parts = [_recolour(p, person.id, looks) for p in geometry.get(person.id, [])]
            body = bodies.get(person.id)
            garments = {}
            for garment in GARMENTS:
                kind, variant = patterns[person.id][garment]
                index = _part_index(parts, person.id, garment)
                if kind == "solid" or index is None:
                    continue
                part = parts[index]
                surface = _surface(part.material.name, part.material.base_color, kind, variant)
                textures[surface.texture_name] = surface.texture
                material = part.material.model_copy(update={"texture": surface.material.texture})
                if body is not None:
                    layout = _rest_layout(body, garment)
                    garments[garment] = Garment(surface.material.texture, layout)
                    parts[index] = textured_part(part, layout, material)
                elif part.uvs is not None:  # read back with the UVs it was written with
                    parts[index] = MeshData(
                        part.name, part.vertices, part.faces, material, part.uvs, part.normals
                    )
                else:
                    parts[index] = textured_part(part, cylinder_layout(part.vertices, part.faces), material)
            geometry[person.id] = parts
            if body is not None:
                merged = {**body.appearance.colours, **looks}
                appearance = replace(body.appearance, colours=merged, garments=garments)
                bodies[person.id] = replace(body, appearance=appearance, parts=parts)
        return replace(scene, geometry=geometry, bodies=bodies, textures=textures), drawn


def _surface(name: str, colour: RGB, kind: str, variant: int):
    from synth.assets.textures import textured

    return textured(name, colour, kind, variant)


def _part_index(parts: list[MeshData], person_id: str, garment: str) -> int | None:
    """Where a person's garment is among their parts (None: not shown, e.g. no faces)."""
    for i, part in enumerate(parts):
        if part.material.name.startswith(f"{person_id}_{garment}"):
            return i
    return None


def _rest_layout(body, garment: str) -> GarmentLayout:
    """The garment's UVs on this body's rest mesh (its shape, no pose): the same in every pose."""
    verts, faces = part_split(body.appearance, garment)
    return cylinder_layout(rest_vertices(body.phenotype)[verts], faces)


def _recolour(part: MeshData, person_id: str, colours: dict[str, RGB]) -> MeshData:
    """The part with its colour replaced, when its material is one of the person's parts."""
    for name, colour in colours.items():
        if part.material.name.startswith(f"{person_id}_{name}"):
            material = part.material.model_copy(update={"base_color": colour})
            return MeshData(part.name, part.vertices, part.faces, material, part.uvs, part.normals)
    return part


def _rgb(c) -> RGB:
    return (round(float(c[0]), 4), round(float(c[1]), 4), round(float(c[2]), 4))
