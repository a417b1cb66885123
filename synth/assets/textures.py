"""Materials, palettes and tileable procedural textures for the asset library.

Textures are detail maps near white (wood grain, fabric weave, tile grout, stone speckle);
the colour lives in the material's `base_color`, which the texture multiplies. A renderer
that ignores textures still draws every part in the right colour, and one image serves
every colour, so assets of a home share few texture files.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from s3dsg.mesh import Material

RGB = tuple[float, float, float]
TextureKind = Literal["wood", "fabric", "tiles", "stone", "planks", "stripes", "checks", "plaid"]
CLOTHING_KINDS = ("stripes", "checks", "plaid")  # garment patterns (synth/people/clothing.py)
GARMENT_TILE_M = 0.25  # one repeat of every clothing pattern, so a garment's UVs serve each
TEXTURE_SIZE = 256
TEXTURE_VARIANTS = 16  # texture seeds per kind: enough variety, and homes share files
# metres covered by one repeat of each texture, so grain and weave have a physical size
TILE_METRES: dict[str, float] = {
    "wood": 0.7, "fabric": 0.25, "tiles": 1.2, "stone": 0.8, "planks": 1.0,
    **dict.fromkeys(CLOTHING_KINDS, GARMENT_TILE_M),
}  # fmt: skip


@dataclass(frozen=True)
class Finish:
    """A colour with its surface response."""

    color: RGB
    roughness: float = 0.6
    metallic: float = 0.0


@dataclass(frozen=True, eq=False)
class Surface:
    """A material and, when textured, its image and the metres one repeat covers."""

    material: Material
    texture: np.ndarray | None = None
    tile_m: float = 1.0

    @property
    def texture_name(self) -> str | None:
        """The image's name: `Material.texture` is `textures/{name}.png`."""
        if self.material.texture is None:
            return None
        return self.material.texture.removeprefix("textures/").removesuffix(".png")


def _as_finish(finish: Finish | RGB) -> Finish:
    return finish if isinstance(finish, Finish) else Finish(tuple(float(c) for c in finish))


def plain(name: str, finish: Finish | RGB) -> Surface:
    """An untextured surface."""
    f = _as_finish(finish)
    return Surface(Material(name=name, base_color=f.color, roughness=f.roughness, metallic=f.metallic))


def textured(
    name: str, finish: Finish | RGB, kind: TextureKind, seed: int, tile_m: float | None = None
) -> Surface:
    """A surface whose colour is modulated by a procedural texture of `kind`."""
    f = _as_finish(finish)
    image = texture_image(kind, seed)
    material = Material(
        name=name,
        base_color=f.color,
        roughness=f.roughness,
        metallic=f.metallic,
        texture=f"textures/{texture_name(kind, image)}.png",
    )
    return Surface(material, image, TILE_METRES[kind] if tile_m is None else tile_m)


def texture_name(kind: str, image: np.ndarray) -> str:
    """`kind_<hash of the pixels>`: equal names exactly when the images are equal."""
    digest = hashlib.sha256(np.ascontiguousarray(image).tobytes()).hexdigest()[:10]
    return f"{kind}_{digest}"


# --- textures -------------------------------------------------------------------------


@lru_cache(maxsize=128)
def texture_image(kind: TextureKind, seed: int, size: int = TEXTURE_SIZE) -> np.ndarray:
    """A tileable (size, size, 3) uint8 detail map; read-only (it is cached and shared)."""
    rng = np.random.default_rng([seed, _KIND_SALT[kind]])
    lum = _MAKERS[kind](rng, size)
    image = _tint(lum, _TINTS[kind])
    image.flags.writeable = False
    return image


def _periodic_noise(rng: np.random.Generator, size: int, cycles_u: float, cycles_v: float) -> np.ndarray:
    """Smooth tileable noise in [0, 1]: white noise low-passed in the frequency domain.

    `cycles_u` / `cycles_v` set the feature frequency (cycles per tile) along columns / rows.
    """
    white = rng.standard_normal((size, size))
    fu = np.fft.fftfreq(size)[None, :] * size
    fv = np.fft.fftfreq(size)[:, None] * size
    filt = np.exp(-0.5 * ((fu / cycles_u) ** 2 + (fv / cycles_v) ** 2))
    return _normalise(np.fft.ifft2(np.fft.fft2(white) * filt).real)


def _normalise(a: np.ndarray) -> np.ndarray:
    lo, hi = float(a.min()), float(a.max())
    return (a - lo) / (hi - lo) if hi > lo else np.zeros_like(a)


def _wood(rng: np.random.Generator, size: int) -> np.ndarray:
    """Growth rings as stripes along u, warped by low-frequency noise, plus long fibres."""
    v = np.arange(size)[:, None] / size
    rings = int(rng.integers(12, 20))  # whole cycles per tile keep it tileable
    warp = _periodic_noise(rng, size, 1.2, 3.0)
    phase = rings * v + 0.7 * warp
    ring = (0.5 + 0.5 * np.sin(2 * np.pi * phase)) ** 4
    fibre = _periodic_noise(rng, size, 2.5, 90.0)
    blotch = _periodic_noise(rng, size, 2.0, 2.0)
    return np.clip(0.97 - 0.14 * ring - 0.10 * fibre - 0.04 * blotch, 0.6, 1.0)


def _fabric(rng: np.random.Generator, size: int) -> np.ndarray:
    """A plain weave: threads alternately over and under, with slubs."""
    threads = 32
    pitch = size / threads
    u = np.arange(size)[None, :] / pitch
    v = np.arange(size)[:, None] / pitch
    over = (np.floor(u) + np.floor(v)) % 2
    across_u = np.sin(np.pi * (u % 1.0))  # the round profile of a vertical thread
    across_v = np.sin(np.pi * (v % 1.0))
    weave = np.where(over == 0, across_u, across_v)
    slub = _periodic_noise(rng, size, 6.0, 6.0)
    fuzz = rng.random((size, size))
    return np.clip(0.74 + 0.16 * weave + 0.07 * slub + 0.03 * fuzz, 0.6, 1.0)


def _tiles(rng: np.random.Generator, size: int) -> np.ndarray:
    """4 x 4 square tiles with darker grout, each tile a slightly different shade."""
    count, grout = 4, 3
    cell = size // count
    idx = np.arange(size)
    within = idx % cell
    edge = np.minimum(within, cell - 1 - within)
    edge2 = np.minimum(edge[:, None], edge[None, :])
    shade = 0.93 + 0.05 * rng.random((count, count))
    lum = np.kron(shade, np.ones((cell, cell)))[:size, :size]
    lum = lum - 0.04 * np.clip(1.0 - (edge2 - grout) / 4.0, 0.0, 1.0)  # soft bevel by the grout
    lum = lum + 0.02 * _periodic_noise(rng, size, 20.0, 20.0)
    return np.where(edge2 < grout, 0.62, np.clip(lum, 0.0, 1.0))


def _stone(rng: np.random.Generator, size: int) -> np.ndarray:
    """Speckled stone: clouds at two scales and dark grains."""
    clouds = 0.6 * _periodic_noise(rng, size, 3.0, 3.0) + 0.4 * _periodic_noise(rng, size, 12.0, 12.0)
    grains = (rng.random((size, size)) > 0.985).astype(float)
    return np.clip(0.96 - 0.14 * clouds - 0.3 * grains, 0.5, 1.0)


def _planks(rng: np.random.Generator, size: int) -> np.ndarray:
    """Floor boards: 8 rows along u, each with its own shade and staggered end joints."""
    rows = 8
    pitch = size // rows
    grain = _wood(rng, size)
    lum = np.empty_like(grain)
    for r in range(rows):
        band = slice(r * pitch, (r + 1) * pitch)
        joints = np.sort(rng.integers(0, size, int(rng.integers(1, 3))))
        # each board between joints gets its own shade, and its grain from another place
        board = np.searchsorted(joints, np.arange(size)) % len(joints)
        shade = 0.9 + 0.1 * rng.random(len(joints))
        lum[band] = np.roll(grain, int(rng.integers(size)), axis=0)[band] * shade[board][None, :]
        lum[band, joints] = 0.5
    lum[(np.arange(size) % pitch) < 2] = 0.5  # the seams between rows
    return lum


def _bands(size: int, count: int, duty: float) -> np.ndarray:
    """(size,) 1 inside `count` evenly spaced bands covering `duty` of the tile, 0 between,
    with edges softened over a pixel and a half (whole bands per tile keep it tileable)."""
    pitch = size / count
    phase = (np.arange(size) + 0.5) / pitch % 1.0
    distance = np.abs((phase - duty / 2 + 0.5) % 1.0 - 0.5)  # from the band's centre, in pitches
    return np.clip((duty / 2 - distance) * pitch / 1.5 + 0.5, 0.0, 1.0)


def _cloth(rng: np.random.Generator, size: int) -> np.ndarray:
    """A faint fine weave under a print, so a garment is not a flat sheet of colour."""
    threads = 64
    u = np.arange(size)[None, :] * threads / size
    v = np.arange(size)[:, None] * threads / size
    over = (np.floor(u) + np.floor(v)) % 2
    weave = np.where(over == 0, np.sin(np.pi * (u % 1.0)), np.sin(np.pi * (v % 1.0)))
    return 0.92 + 0.05 * weave + 0.03 * _periodic_noise(rng, size, 8.0, 8.0)


def _stripes(rng: np.random.Generator, size: int) -> np.ndarray:
    """Bands across v (around a body, v runs up it): 3 to 6 a tile, darker by 35-60%."""
    band = _bands(size, int(rng.integers(3, 7)), float(rng.uniform(0.3, 0.6)))
    dark = float(rng.uniform(0.35, 0.6))
    return np.clip((1.0 - dark * band)[:, None] * _cloth(rng, size), 0.0, 1.0)


def _checks(rng: np.random.Generator, size: int) -> np.ndarray:
    """Gingham: equal bands along u and v, darkest where they cross."""
    count, dark = int(rng.integers(3, 7)), float(rng.uniform(0.3, 0.45))
    band = _bands(size, count, 0.5)
    lum = (1.0 - dark * band)[:, None] * (1.0 - dark * band)[None, :]
    return np.clip(lum * _cloth(rng, size), 0.0, 1.0)


def _plaid(rng: np.random.Generator, size: int) -> np.ndarray:
    """Tartan-like: wide bands and thin lines, both along u and v."""
    wide = int(rng.integers(2, 4))
    bands = _bands(size, wide, float(rng.uniform(0.3, 0.45)))
    lines = np.roll(_bands(size, wide * 2, 0.08), int(size / wide / 4))  # between the wide bands
    a, b = float(rng.uniform(0.25, 0.4)), float(rng.uniform(0.3, 0.5))
    across = (1.0 - a * bands) * (1.0 - b * lines)
    return np.clip(across[:, None] * across[None, :] * _cloth(rng, size), 0.3, 1.0)


_MAKERS = {
    "wood": _wood, "fabric": _fabric, "tiles": _tiles, "stone": _stone, "planks": _planks,
    "stripes": _stripes, "checks": _checks, "plaid": _plaid,
}  # fmt: skip
_KIND_SALT = {
    "wood": 11, "fabric": 23, "tiles": 37, "stone": 41, "planks": 53,
    "stripes": 61, "checks": 67, "plaid": 71,
}  # fmt: skip
# per-channel exponents: dark wood grain turns warmer, the others stay neutral
_TINTS = {
    "wood": (1.0, 1.15, 1.4),
    "planks": (1.0, 1.15, 1.4),
    "fabric": (1.0, 1.0, 1.0),
    "tiles": (1.0, 1.0, 1.0),
    "stone": (1.0, 1.0, 1.02),
    **dict.fromkeys(CLOTHING_KINDS, (1.0, 1.0, 1.0)),
}


def _tint(lum: np.ndarray, exponents: tuple[float, float, float]) -> np.ndarray:
    rgb = np.stack([lum**e for e in exponents], axis=-1)
    return np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


# --- UVs -----------------------------------------------------------------------------


def box_uvs(
    vertices: np.ndarray, faces: np.ndarray, tile_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Box-projected (tri-planar) UVs, one projection per face.

    Unmerges the mesh so each face owns its three corners, projects each face along the
    axis its normal is closest to, and scales metres by 1 / tile_m. Returns (vertices,
    faces, uvs) of the unmerged mesh. The texture's u runs along X on tops and fronts and
    along Y on sides, so wood grain follows the width of a table or a shelf.
    """
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    uvs = corner_uvs(corners, normals, tile_m)
    return corners.reshape(-1, 3), np.arange(len(corners) * 3).reshape(-1, 3), uvs


def corner_uvs(
    corners: np.ndarray, face_normals: np.ndarray, tile_m: float, grain_axis: int | None = None
) -> np.ndarray:
    """(M * 3, 2) UVs for (M, 3, 3) face corners, projected along each face's main axis.

    With `grain_axis` (0, 1, 2), u follows that axis on every face it lies in, so the
    grain runs along a leg or a board's length.
    """
    axis = np.argmax(np.abs(face_normals), axis=1)
    # projection planes: X-facing -> (y, z), Y-facing -> (x, z), Z-facing -> (x, y)
    u_axis = np.array([1, 0, 0])[axis]
    v_axis = np.array([2, 2, 1])[axis]
    if grain_axis is not None:
        swap = v_axis == grain_axis
        u_axis, v_axis = np.where(swap, v_axis, u_axis), np.where(swap, u_axis, v_axis)
    rows = np.arange(len(corners))[:, None]
    u = corners[rows, np.arange(3)[None, :], u_axis[:, None]]
    v = corners[rows, np.arange(3)[None, :], v_axis[:, None]]
    return np.stack([u, v], axis=-1).reshape(-1, 2) / tile_m


# --- palettes ------------------------------------------------------------------------

_WOODS: list[RGB] = [
    (0.72, 0.55, 0.36),  # oak
    (0.43, 0.29, 0.19),  # walnut
    (0.82, 0.67, 0.47),  # pine
    (0.58, 0.33, 0.22),  # cherry
    (0.86, 0.80, 0.71),  # white-washed
    (0.78, 0.62, 0.45),  # beech
    (0.30, 0.21, 0.16),  # dark stained
]
_FABRICS: list[RGB] = [
    (0.50, 0.50, 0.52),  # grey
    (0.18, 0.24, 0.40),  # navy
    (0.16, 0.42, 0.44),  # teal
    (0.78, 0.60, 0.22),  # mustard
    (0.70, 0.37, 0.27),  # terracotta
    (0.42, 0.45, 0.27),  # olive
    (0.78, 0.72, 0.62),  # beige
    (0.24, 0.24, 0.26),  # charcoal
    (0.74, 0.55, 0.55),  # dusty pink
    (0.21, 0.36, 0.27),  # forest green
    (0.46, 0.15, 0.19),  # burgundy
]
_BEDDING: list[RGB] = [
    (0.93, 0.93, 0.91),
    (0.66, 0.76, 0.88),
    (0.70, 0.78, 0.68),
    (0.80, 0.80, 0.82),
    (0.92, 0.86, 0.74),
    (0.86, 0.70, 0.68),
    (0.40, 0.46, 0.58),
]
_APPLIANCES: list[Finish] = [
    Finish((0.92, 0.92, 0.90), 0.3, 0.0),  # white enamel
    Finish((0.74, 0.75, 0.77), 0.35, 0.85),  # stainless steel
    Finish((0.10, 0.10, 0.11), 0.3, 0.2),  # black
]
_CABINETS: list[RGB] = [
    (0.93, 0.93, 0.91),  # white
    (0.55, 0.63, 0.55),  # sage
    (0.20, 0.26, 0.38),  # navy
    (0.78, 0.78, 0.77),  # light grey
    (0.36, 0.37, 0.38),  # graphite
    (0.84, 0.78, 0.66),  # cream
]
_WORKTOPS: list[Finish] = [
    Finish((0.90, 0.89, 0.86), 0.25),  # white quartz
    Finish((0.25, 0.25, 0.26), 0.2),  # black granite
    Finish((0.62, 0.60, 0.57), 0.3),  # grey stone
    Finish((0.78, 0.70, 0.58), 0.35),  # sandstone
]
_METALS: list[Finish] = [
    Finish((0.75, 0.75, 0.77), 0.3, 0.9),  # brushed steel
    Finish((0.08, 0.08, 0.08), 0.45, 0.6),  # black metal
    Finish((0.78, 0.61, 0.32), 0.3, 0.9),  # brass
]
_CERAMICS: list[RGB] = [(0.94, 0.94, 0.92), (0.33, 0.46, 0.66), (0.62, 0.72, 0.62), (0.80, 0.46, 0.34)]
_POTS: list[RGB] = [(0.72, 0.40, 0.27), (0.92, 0.92, 0.90), (0.55, 0.55, 0.54), (0.14, 0.14, 0.15)]
_GREENS: list[RGB] = [(0.20, 0.42, 0.16), (0.28, 0.50, 0.20), (0.14, 0.33, 0.15), (0.35, 0.52, 0.25)]
_RUGS: list[RGB] = [
    (0.62, 0.20, 0.18),
    (0.22, 0.30, 0.48),
    (0.80, 0.74, 0.62),
    (0.45, 0.45, 0.47),
    (0.30, 0.45, 0.40),
    (0.72, 0.55, 0.30),
]
_BOOKS: list[RGB] = [
    (0.60, 0.12, 0.12),
    (0.12, 0.22, 0.45),
    (0.15, 0.40, 0.22),
    (0.85, 0.75, 0.45),
    (0.10, 0.10, 0.12),
    (0.92, 0.90, 0.85),
    (0.55, 0.30, 0.15),
    (0.45, 0.20, 0.45),
    (0.85, 0.45, 0.15),
    (0.30, 0.55, 0.65),
    (0.70, 0.70, 0.68),
    (0.80, 0.20, 0.30),
]
_FRAMES: list[RGB] = [(0.94, 0.94, 0.93), (0.94, 0.94, 0.93), (0.25, 0.25, 0.26), (0.62, 0.45, 0.30)]


@dataclass(frozen=True)
class Palette:
    """The colours of one home's furnishings; pass one to every `build_asset` of a home."""

    wood: Finish
    wood_dark: Finish
    fabric: Finish
    fabric_accent: Finish
    bedding: Finish
    sheet: Finish
    appliance: Finish
    cabinet: Finish
    worktop: Finish
    metal: Finish
    ceramic: Finish
    plant_pot: Finish
    leaves: tuple[Finish, Finish]
    rug: Finish
    rug_border: Finish
    frame: Finish
    door: Finish
    door_is_wood: bool
    books: tuple[Finish, ...]
    texture_seed: int


def _pick(rng: np.random.Generator, options: list, jitter: float = 0.04) -> Finish:
    """One option with its colour jittered a little, so two homes rarely match exactly."""
    choice = options[int(rng.integers(len(options)))]
    f = _as_finish(choice)
    scale = 1.0 + rng.normal(0.0, jitter, 3)
    color = tuple(float(c) for c in np.clip(np.asarray(f.color) * scale, 0.02, 0.98))
    return Finish(color, f.roughness, f.metallic)


def sample_palette(rng: np.random.Generator) -> Palette:
    """A coherent random palette: one wood, one fabric, one metal... for a whole home."""
    wood = _pick(rng, _WOODS)
    dark = Finish(tuple(c * 0.55 for c in _pick(rng, _WOODS).color), 0.5)
    fabric = Finish(_pick(rng, _FABRICS).color, 0.85)
    accent = Finish(_pick(rng, _FABRICS, 0.06).color, 0.85)
    books = tuple(Finish(_pick(rng, _BOOKS, 0.08).color, 0.7) for _ in range(8))
    door_wood = rng.random() < 0.4
    return Palette(
        wood=Finish(wood.color, 0.55),
        wood_dark=dark,
        fabric=fabric,
        fabric_accent=accent,
        bedding=Finish(_pick(rng, _BEDDING, 0.02).color, 0.9),
        sheet=Finish((0.93, 0.93, 0.91), 0.9),
        appliance=_pick(rng, _APPLIANCES, 0.01),
        cabinet=Finish(_pick(rng, _CABINETS, 0.02).color, 0.45),
        worktop=_pick(rng, _WORKTOPS, 0.02),
        metal=_pick(rng, _METALS, 0.01),
        ceramic=Finish(_pick(rng, _CERAMICS, 0.03).color, 0.25),
        plant_pot=Finish(_pick(rng, _POTS, 0.03).color, 0.7),
        leaves=(Finish(_pick(rng, _GREENS).color, 0.7), Finish(_pick(rng, _GREENS).color, 0.7)),
        rug=Finish(_pick(rng, _RUGS).color, 0.95),
        rug_border=Finish(_pick(rng, _RUGS).color, 0.95),
        frame=Finish(_pick(rng, _FRAMES, 0.01).color, 0.4),
        door=Finish(wood.color, 0.5) if door_wood else Finish(_pick(rng, _FRAMES, 0.01).color, 0.4),
        door_is_wood=bool(door_wood),
        books=books,
        texture_seed=int(rng.integers(TEXTURE_VARIANTS)),
    )


def wood(name: str, finish: Finish, palette: Palette) -> Surface:
    return textured(name, finish, "wood", palette.texture_seed)


def fabric(name: str, finish: Finish, palette: Palette) -> Surface:
    return textured(name, finish, "fabric", palette.texture_seed)


def stone(name: str, finish: Finish, palette: Palette) -> Surface:
    return textured(name, finish, "stone", palette.texture_seed)


# Fixed finishes that do not vary between homes.
SCREEN = Finish((0.015, 0.018, 0.025), 0.12, 0.0)
PLASTIC_DARK = Finish((0.06, 0.06, 0.065), 0.5, 0.0)
GLASS = Finish((0.72, 0.85, 0.95), 0.05, 0.0)
CHROME = Finish((0.85, 0.86, 0.88), 0.15, 1.0)
PAGES = Finish((0.93, 0.90, 0.80), 0.8, 0.0)
SOIL = Finish((0.23, 0.16, 0.11), 0.95, 0.0)
SHADE = Finish((0.93, 0.89, 0.80), 0.9, 0.0)
