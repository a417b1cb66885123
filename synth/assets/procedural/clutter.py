"""The small things a lived-in home is full of: vessels, flat things, food, soft things, toys.

Each generator draws in the asset's size box (the build fits it exactly), so one generator
with a `shape` parameter serves several classes (a `vessel` is a bottle, glass, bowl, vase,
jar, candle, bin or basket by its profile); the manifest names the class.
"""

from __future__ import annotations

import numpy as np

from synth.assets.procedural.base import AssetGeometry, GenParams, anchor, choose, register
from synth.assets.procedural.shapes import Parts, box, cylinder, ellipsoid, lathe, rod, rounded_box, torus_xz
from synth.assets.textures import GLASS, PAGES, PLASTIC_DARK, SCREEN, Finish, fabric, plain

# Profiles as (radius, height) fractions of the half-width and the height, bottom to top;
# an open vessel goes down its inside wall to the inner floor.
_PROFILES: dict[str, list[tuple[float, float]]] = {
    "bottle": [(0, 0), (1, 0), (1, 0.62), (0.38, 0.8), (0.3, 0.82), (0.3, 1), (0, 1)],
    "glass": [(0, 0), (0.85, 0), (1, 1), (0.93, 1), (0.78, 0.06), (0, 0.06)],
    "bowl": [(0, 0), (0.5, 0), (0.88, 0.55), (1, 1), (0.92, 1), (0.8, 0.55), (0.45, 0.12), (0, 0.12)],
    "vase": [(0, 0), (0.6, 0), (1, 0.35), (0.55, 0.85), (0.7, 1), (0.6, 1), (0.45, 0.85), (0, 0.8)],
    "jar": [(0, 0), (1, 0), (1, 0.82), (0.85, 0.86), (0.85, 1), (0, 1)],
    "candle": [(0, 0), (1, 0), (1, 0.93), (0.2, 0.93), (0.08, 1), (0, 1)],
    "bin": [(0, 0), (0.86, 0), (1, 1), (0.95, 1), (0.82, 0.04), (0, 0.04)],
    "basket": [(0, 0), (0.9, 0), (1, 1), (0.93, 1), (0.83, 0.06), (0, 0.06)],
    "pot": [(0, 0), (0.8, 0), (1, 1), (0.9, 1), (0.72, 0.1), (0, 0.1)],
}
_FINISHES: dict[str, list[Finish]] = {
    "glass": [GLASS, Finish((0.55, 0.72, 0.6), 0.08), Finish((0.45, 0.3, 0.15), 0.1)],
    "ceramic": [
        Finish((0.93, 0.92, 0.88), 0.25),
        Finish((0.3, 0.45, 0.6), 0.3),
        Finish((0.75, 0.4, 0.3), 0.35),
    ],
    "plastic": [Finish((0.85, 0.2, 0.2), 0.45), Finish((0.2, 0.5, 0.8), 0.45), Finish((0.9, 0.9, 0.9), 0.4)],
    "metal": [Finish((0.7, 0.7, 0.72), 0.3, 1.0), Finish((0.25, 0.25, 0.27), 0.4, 0.8)],
    "wax": [Finish((0.95, 0.93, 0.85), 0.6), Finish((0.85, 0.3, 0.25), 0.6)],
    "wicker": [Finish((0.62, 0.47, 0.28), 0.9), Finish((0.45, 0.32, 0.2), 0.9)],
}


def _finish(p: GenParams, key: str, rng: np.random.Generator) -> Finish:
    options = _FINISHES[p.text(key)]
    return choose(rng, options)


@register("vessel", shape="bottle", finish="glass", contents="none")
def vessel(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A solid of revolution by its `shape` profile; `contents` "flowers" or "fruit" fill it."""
    w, d, h = size
    r = min(w, d) / 2
    profile = [(a * r, b * h) for a, b in _PROFILES[p.text("shape")]]
    parts = Parts()
    parts.add(plain("body", _finish(p, "finish", rng)), lathe(profile, sections=20))
    contents = p.text("contents")
    if contents == "fruit":
        for k in range(5):
            a = 2.4 * k
            c = (0.45 * r * np.cos(a), 0.45 * r * np.sin(a), h * 0.55)
            colour = [(0.75, 0.1, 0.08), (0.95, 0.55, 0.1), (0.5, 0.7, 0.15)][k % 3]
            parts.add(plain(f"fruit_{k % 3}", Finish(colour, 0.5)), ellipsoid(c, (0.3 * r,) * 3))
    elif contents == "flowers":
        stem = plain("stems", Finish((0.25, 0.45, 0.15), 0.8))
        bloom = plain(
            "blooms",
            Finish(choose(rng, [(0.9, 0.3, 0.4), (0.95, 0.85, 0.3), (0.95, 0.95, 0.95)]), 0.7),
        )
        for k in range(5):
            a = 2.4 * k + rng.uniform(-0.3, 0.3)
            top = np.array([0.35 * r * np.cos(a), 0.35 * r * np.sin(a), h * rng.uniform(1.35, 1.6)])
            parts.add(stem, rod((0, 0, 0.6 * h), top, 0.004, 6))
            parts.add(bloom, ellipsoid(top, (0.25 * r, 0.25 * r, 0.15 * r)))
    return parts.geometry(size, [anchor("use", (0.0, 0.0, h), (0, 0, 1))])


_SLABS = (
    "remote",
    "tablet",
    "magazine",
    "notebook",
    "board",
    "keyboard",
    "tray",
    "box",
    "tissues",
    "controller",
)


@register("slab", shape="box", colour=(0.0, 1.0))
def slab(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A flat or boxy thing lying on its back: by `shape`, its top carries buttons, a screen,
    a cover print, keys, a rim or a tissue."""
    w, d, h = size
    shape = p.text("shape")
    if shape not in _SLABS:
        raise ValueError(f"slab shape {shape!r}; known: {', '.join(_SLABS)}")
    hue = p.num("colour")
    colour = Finish(
        tuple(float(c) for c in 0.25 + 0.6 * np.abs(np.sin(hue * 6.0 + np.array([0.0, 2.1, 4.2])))), 0.6
    )
    parts = Parts()
    if shape in ("remote", "controller", "keyboard"):
        parts.add(
            plain("shell", PLASTIC_DARK), rounded_box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.8 * h), 0.006)
        )
        keys = plain("keys", Finish((0.35, 0.35, 0.37), 0.5))
        rows, cols = (6, 2) if shape == "remote" else (4, 12) if shape == "keyboard" else (2, 4)
        for i in range(rows):
            for j in range(cols):
                x = -w / 2 + (j + 0.5) * w / cols
                y = -d / 2 + (i + 0.5) * d / rows
                s = 0.3 * min(w / cols, d / rows)
                parts.add(keys, box((x - s, y - s, 0.8 * h), (x + s, y + s, h)))
    elif shape == "tablet":
        parts.add(
            plain("shell", Finish((0.2, 0.2, 0.22), 0.3, 0.6)),
            rounded_box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.9 * h), 0.008),
        )
        parts.add(plain("screen", SCREEN), box((-0.45 * w, -0.43 * d, 0.9 * h), (0.45 * w, 0.43 * d, h)))
    elif shape in ("magazine", "notebook"):
        parts.add(
            plain("pages", PAGES),
            box((-w / 2 + 0.002, -d / 2 + 0.002, 0.001), (w / 2 - 0.002, d / 2 - 0.002, h - 0.001)),
        )
        cover = plain("cover", colour)
        parts.add(
            cover,
            box((-w / 2, -d / 2, h - 0.001), (w / 2, d / 2, h)),
            box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.001)),
        )
        if shape == "magazine":
            parts.add(
                plain("print", Finish((0.95, 0.95, 0.95), 0.4)),
                box((-0.4 * w, 0.2 * d, h), (0.4 * w, 0.4 * d, h + 0.0005)),
            )
    elif shape == "tray":
        rim = plain("tray", colour)
        t = 0.008
        parts.add(rim, box((-w / 2, -d / 2, 0), (w / 2, d / 2, t)))
        for lo, hi in (
            ((-w / 2, -d / 2), (w / 2, -d / 2 + t)),
            ((-w / 2, d / 2 - t), (w / 2, d / 2)),
            ((-w / 2, -d / 2), (-w / 2 + t, d / 2)),
            ((w / 2 - t, -d / 2), (w / 2, d / 2)),
        ):
            parts.add(rim, box((*lo, t), (*hi, h)))
    elif shape == "tissues":
        parts.add(plain("box", colour), box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.8 * h)))
        parts.add(
            plain("tissue", Finish((0.97, 0.97, 0.97), 0.9)),
            ellipsoid((0, 0, 0.8 * h), (0.2 * w, 0.2 * d, 0.2 * h)),
        )
    else:  # board, box
        parts.add(
            plain("body", colour if shape == "box" else Finish((0.6, 0.45, 0.28), 0.7)),
            box((-w / 2, -d / 2, 0), (w / 2, d / 2, h)),
        )
        if shape == "box":
            parts.add(
                plain("lid", Finish(tuple(0.8 * c for c in colour.color), 0.6)),
                box((-w / 2, -d / 2, 0.85 * h), (w / 2, d / 2, h)),
            )
    return parts.geometry(size, [anchor("use", (0.0, 0.0, h), (0, 0, 1))])


@register("fruit", kind="apple")
def fruit(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """An apple or orange (a round fruit with a stalk or dimple), a banana (a curved chain) or bread."""
    w, d, h = size
    kind = p.text("kind")
    parts = Parts()
    if kind == "banana":
        skin = plain("skin", Finish((0.92, 0.8, 0.2), 0.55))
        for k in range(6):
            t = (k - 2.5) / 2.5
            c = (0.42 * w * t, 0.35 * d * (1 - t * t) - 0.1 * d, h / 2)
            parts.add(skin, ellipsoid(c, (0.12 * w, 0.22 * d, 0.45 * h)))
    elif kind == "bread":
        parts.add(
            plain("crust", Finish((0.68, 0.45, 0.2), 0.85)),
            ellipsoid((0, 0, h / 2), (w / 2, d / 2, h / 2), subdivisions=2),
        )
    else:
        colours = {"apple": [(0.7, 0.08, 0.06), (0.45, 0.65, 0.12)], "orange": [(0.95, 0.5, 0.05)]}[kind]
        colour = choose(rng, colours)
        parts.add(
            plain("skin", Finish(colour, 0.45)),
            ellipsoid((0, 0, 0.45 * h), (w / 2, d / 2, 0.45 * h), subdivisions=2),
        )
        parts.add(plain("stalk", Finish((0.3, 0.2, 0.1), 0.8)), cylinder((0, 0), 0.85 * h, h, 0.004, 6))
    return parts.geometry(size, [])


@register("soft", shape="cushion")
def soft(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A cushion, a folded blanket or towel, or a heap of clothes: rounded fabric with a seam."""
    w, d, h = size
    shape = p.text("shape")
    tones = [(0.75, 0.3, 0.25), (0.3, 0.45, 0.6), (0.85, 0.8, 0.65), (0.35, 0.55, 0.35), (0.55, 0.4, 0.6)]
    colour = Finish(choose(rng, tones), 0.9)
    parts = Parts()
    cloth = fabric("cloth", colour, p.palette)
    if shape == "cushion":
        parts.add(cloth, rounded_box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), 0.45 * h, segments=3))
    elif shape == "clothes":
        for k in range(3):
            lo = (-w / 2 + 0.05 * k * w, -d / 2 + 0.04 * k * d, k * h / 3)
            hi = (w / 2 - 0.07 * k * w, d / 2 - 0.05 * k * d, (k + 1) * h / 3)
            parts.add(
                cloth if k % 2 == 0 else fabric("cloth_2", Finish(tones[(k + 2) % 5], 0.9), p.palette),
                rounded_box(lo, hi, 0.4 * h / 3),
            )
    else:  # blanket, towel: folded layers
        layers = 3 if shape == "blanket" else 2
        for k in range(layers):
            parts.add(
                cloth,
                rounded_box(
                    (-w / 2, -d / 2, k * h / layers), (w / 2, d / 2, (k + 1) * h / layers), 0.45 * h / layers
                ),
            )
    return parts.geometry(size, [])


@register("shoes", style="sneaker")
def shoes(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A pair of shoes side by side, toes toward +Y: a sole, an upper and an opening."""
    w, d, h = size
    upper_colour = choose(rng, [(0.9, 0.9, 0.9), (0.1, 0.1, 0.12), (0.4, 0.25, 0.15), (0.2, 0.3, 0.55)])
    sole = plain(
        "sole", Finish((0.92, 0.92, 0.9) if p.text("style") == "sneaker" else (0.15, 0.12, 0.1), 0.7)
    )
    upper = plain("upper", Finish(upper_colour, 0.6))
    parts = Parts()
    foot_w = 0.45 * w
    for sx in (-w / 2 + foot_w / 2, w / 2 - foot_w / 2):
        parts.add(sole, rounded_box((sx - foot_w / 2, -d / 2, 0), (sx + foot_w / 2, d / 2, 0.2 * h), 0.01))
        parts.add(upper, ellipsoid((sx, 0.05 * d, 0.2 * h), (0.48 * foot_w, 0.45 * d, 0.8 * h)))
    return parts.geometry(size, [])


@register("bag", style="backpack")
def bag(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A backpack (rounded body, front pocket, straps at the back) or a handbag (body and handles)."""
    w, d, h = size
    colour = Finish(
        choose(rng, [(0.15, 0.2, 0.35), (0.5, 0.15, 0.12), (0.25, 0.25, 0.25), (0.55, 0.4, 0.25)]),
        0.7,
    )
    body = plain("body", colour)
    parts = Parts()
    if p.text("style") == "backpack":
        parts.add(body, rounded_box((-w / 2, -0.3 * d, 0), (w / 2, d / 2, 0.92 * h), 0.05))
        parts.add(body, rounded_box((-0.35 * w, 0.2 * d, 0.1 * h), (0.35 * w, d / 2, 0.5 * h), 0.03))
        strap = plain("straps", PLASTIC_DARK)
        for sx in (-0.25 * w, 0.25 * w):
            parts.add(strap, box((sx - 0.02, -d / 2, 0.15 * h), (sx + 0.02, -0.3 * d, 0.85 * h)))
        parts.add(strap, torus_xz((0, 0, 0.92 * h), 0.04, 0.008))
    else:
        parts.add(body, rounded_box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.6 * h), 0.03))
        for sx in (-0.25 * w, 0.25 * w):
            parts.add(
                body, rod((sx, 0, 0.6 * h), (sx, 0, h), 0.006, 6), rod((sx, 0, h), (-sx, 0, h), 0.006, 6)
            )
    return parts.geometry(size, [])


@register("toy", kind="ball")
def toy(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A ball, a teddy bear sitting up, or a heap of building blocks."""
    w, d, h = size
    kind = p.text("kind")
    parts = Parts()
    if kind == "ball":
        colour = choose(rng, [(0.85, 0.15, 0.1), (0.1, 0.4, 0.85), (0.95, 0.8, 0.1)])
        parts.add(
            plain("ball", Finish(colour, 0.4)),
            ellipsoid((0, 0, h / 2), (w / 2, d / 2, h / 2), subdivisions=2),
        )
    elif kind == "teddy":
        fur = plain("fur", Finish((0.55, 0.38, 0.22), 0.95))
        parts.add(fur, ellipsoid((0, 0, 0.3 * h), (0.4 * w, 0.4 * d, 0.3 * h)))
        parts.add(fur, ellipsoid((0, 0, 0.72 * h), (0.3 * w, 0.3 * d, 0.2 * h)))
        for sx in (-0.22 * w, 0.22 * w):
            parts.add(fur, ellipsoid((sx, 0, 0.9 * h), (0.09 * w, 0.06 * d, 0.08 * h)))
            parts.add(fur, ellipsoid((sx * 1.6, 0.15 * d, 0.38 * h), (0.1 * w, 0.1 * d, 0.16 * h)))
            parts.add(fur, ellipsoid((sx, 0.3 * d, 0.08 * h), (0.12 * w, 0.18 * d, 0.08 * h)))
        parts.add(
            plain("nose", PLASTIC_DARK), ellipsoid((0, 0.3 * d, 0.72 * h), (0.04 * w, 0.03 * d, 0.03 * h))
        )
    else:  # blocks
        for k in range(7):
            colour = [(0.85, 0.15, 0.1), (0.1, 0.4, 0.85), (0.95, 0.8, 0.1), (0.2, 0.65, 0.25)][k % 4]
            s = 0.3 * min(w, d)
            x, y = rng.uniform(-w / 2 + s / 2, w / 2 - s / 2), rng.uniform(-d / 2 + s / 2, d / 2 - s / 2)
            z = 0.0 if k < 5 else s
            parts.add(
                plain(f"block_{k % 4}", Finish(colour, 0.4)),
                box((x - s / 2, y - s / 2, z), (x + s / 2, y + s / 2, z + s)),
            )
    return parts.geometry(size, [])


@register("frame_standing")
def frame_standing(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A photo frame standing on its back leg, the picture facing +Y."""
    w, d, h = size
    parts = Parts()
    t = min(0.015, d / 3)
    parts.add(plain("frame", p.palette.frame), box((-w / 2, -t / 2, 0), (w / 2, t / 2, h)))
    photo = choose(rng, [(0.6, 0.7, 0.85), (0.8, 0.65, 0.5), (0.5, 0.7, 0.5)])
    parts.add(
        plain("photo", Finish(photo, 0.3)), box((-0.4 * w, t / 2, 0.1 * h), (0.4 * w, t / 2 + 0.001, 0.9 * h))
    )
    parts.add(plain("leg", PLASTIC_DARK), rod((0, -t / 2, 0.6 * h), (0, -d / 2, 0), 0.004, 6))
    return parts.geometry(size, [])
