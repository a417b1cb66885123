"""Household things that are not furniture: wall decor (clocks, pictures, mirrors, curtains)
and small appliances and tools (kettle, toaster, microwave, coffee maker, paper towels,
monitor, mouse, speaker, console, headphones, alarm clock, kitchen tools, pen holder)."""

from __future__ import annotations

import numpy as np

from synth.assets.procedural.base import AssetGeometry, GenParams, anchor, choose, register
from synth.assets.procedural.shapes import Parts, box, cylinder, ellipsoid, lathe, rod, rounded_box, torus_xz
from synth.assets.textures import CHROME, GLASS, PLASTIC_DARK, SCREEN, Finish, fabric, plain


def _pick(rng: np.random.Generator, options: list) -> Finish:
    c = choose(rng, options)
    return c if isinstance(c, Finish) else Finish(c, 0.5)


@register("wall_clock")
def wall_clock(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A round clock hung on a wall, its face toward +Y, hands at a random time."""
    w, d, h = size
    r = min(w, h) / 2
    parts = Parts()
    rim = lathe([(0, 0), (r, 0), (r, d), (0, d)], sections=28)
    rim.apply_transform(_face_forward(h / 2))
    parts.add(plain("rim", _pick(rng, [PLASTIC_DARK, p.palette.frame, CHROME])), rim)
    face = cylinder((0, 0), 0, 0.002, 0.9 * r, 28)
    face.apply_transform(_face_forward(h / 2, y=d / 2))
    parts.add(plain("dial", Finish((0.95, 0.95, 0.93), 0.4)), face)
    hand = plain("hands", PLASTIC_DARK)
    for length, angle in ((0.55 * r, rng.uniform(0, 2 * np.pi)), (0.8 * r, rng.uniform(0, 2 * np.pi))):
        tip = (length * np.sin(angle), d / 2 + 0.004, h / 2 + length * np.cos(angle))
        parts.add(hand, rod((0, d / 2 + 0.004, h / 2), tip, 0.004, 6))
    return parts.geometry(size, [])


def _face_forward(z: float, y: float = 0.0) -> np.ndarray:
    """Turn a solid built along +Z to lie along +Y, centred at height z."""
    m = np.array([[1.0, 0, 0, 0], [0, 0, 1, y], [0, -1, 0, z], [0, 0, 0, 1]])
    m[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]).T
    return m


@register("wall_picture", kind="painting")
def wall_picture(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A framed painting (blocks of colour), a poster, or a mirror, hung flat on a wall, facing +Y."""
    w, d, h = size
    kind = p.text("kind")
    parts = Parts()
    f = 0.04 * min(w, h)
    frame = plain("frame", p.palette.frame if kind != "poster" else Finish((0.9, 0.9, 0.9), 0.4))
    parts.add(frame, box((-w / 2, -d / 2, 0), (w / 2, d / 2 - 0.003, h)))
    if kind == "mirror":
        parts.add(
            plain("mirror", Finish((0.8, 0.82, 0.85), 0.03, 1.0)),
            box((-w / 2 + f, d / 2 - 0.004, f), (w / 2 - f, d / 2, h - f)),
        )
        return parts.geometry(size, [])
    base = Finish(tuple(float(c) for c in rng.uniform(0.2, 0.9, 3)), 0.6)
    parts.add(plain("canvas", base), box((-w / 2 + f, d / 2 - 0.004, f), (w / 2 - f, d / 2 - 0.001, h - f)))
    for k in range(4):
        x0, x1 = sorted(rng.uniform(-w / 2 + f, w / 2 - f, 2))
        z0, z1 = sorted(rng.uniform(f, h - f, 2))
        colour = Finish(tuple(float(c) for c in rng.uniform(0.05, 0.95, 3)), 0.6)
        parts.add(
            plain(f"paint_{k}", colour), box((x0, d / 2 - 0.001, z0), (x1, d / 2 - 0.0005 + 0.0001 * k, z1))
        )
    return parts.geometry(size, [])


@register("curtain", folds=(5.0, 8.0))
def curtain(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A drawn-back curtain hanging from a rail: vertical folds of fabric, its room side +Y."""
    w, d, h = size
    colour = _pick(
        rng, [(0.8, 0.75, 0.65), (0.35, 0.4, 0.5), (0.6, 0.25, 0.2), (0.9, 0.9, 0.88), (0.3, 0.45, 0.35)]
    )
    cloth = fabric("curtain", Finish(colour.color, 0.9), p.palette)
    parts = Parts()
    folds = max(3, p.count("folds"))
    r = w / (2 * folds)
    for k in range(folds):
        x = -w / 2 + r + 2 * r * k
        m = cylinder((x, 0), 0.0, 0.97 * h, r, 10)
        m.vertices[:, 1] *= (d / 2) / r
        parts.add(cloth, m)
    parts.add(plain("rail", CHROME), rod((-w / 2, 0, 0.985 * h), (w / 2, 0, 0.985 * h), 0.012, 8))
    return parts.geometry(size, [])


@register("appliance_small", kind="kettle")
def appliance_small(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A countertop appliance by `kind`: kettle, toaster, microwave, coffee maker, paper towels."""
    w, d, h = size
    kind = p.text("kind")
    shell = plain(
        "shell",
        _pick(
            rng, [(0.9, 0.9, 0.9), (0.12, 0.12, 0.13), Finish((0.7, 0.7, 0.72), 0.25, 1.0), (0.7, 0.15, 0.12)]
        ),
    )
    dark = plain("dark", PLASTIC_DARK)
    parts = Parts()
    if kind == "kettle":
        r = 0.35 * min(w / 0.8, d)
        parts.add(
            shell,
            lathe([(0, 0), (r, 0), (0.9 * r, 0.8 * h), (0.4 * r, 0.9 * h), (0, 0.9 * h)], (-0.1 * w, 0), 20),
        )
        parts.add(dark, cylinder((-0.1 * w, 0), 0, 0.06 * h, 1.05 * r, 20))
        parts.add(dark, torus_xz((-0.1 * w - r - 0.02, 0, 0.5 * h), 0.3 * h, 0.012))
        parts.add(shell, rod((-0.1 * w + 0.8 * r, 0, 0.4 * h), (w / 2, 0, 0.75 * h), 0.015, 8))
    elif kind == "toaster":
        parts.add(shell, rounded_box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), 0.03))
        for sy in (-0.18 * d, 0.18 * d):
            parts.add(dark, box((-0.35 * w, sy - 0.015, h - 0.002), (0.35 * w, sy + 0.015, h + 0.001)))
        parts.add(dark, box((w / 2 - 0.001, -0.05 * d, 0.5 * h), (w / 2 + 0.01, 0.05 * d, 0.7 * h)))
    elif kind == "microwave":
        parts.add(shell, box((-w / 2, -d / 2, 0), (w / 2, d / 2 - 0.005, h)))
        parts.add(
            plain("window", SCREEN), box((-0.45 * w, d / 2 - 0.005, 0.15 * h), (0.2 * w, d / 2, 0.85 * h))
        )
        parts.add(dark, box((0.25 * w, d / 2 - 0.005, 0.2 * h), (0.45 * w, d / 2, 0.8 * h)))
    elif kind == "coffee_maker":
        parts.add(shell, box((-w / 2, -d / 2, 0), (w / 2, -0.1 * d, h)))
        parts.add(shell, box((-w / 2, -0.1 * d, 0.75 * h), (w / 2, d / 2, h)))
        parts.add(shell, box((-w / 2, -0.1 * d, 0), (w / 2, d / 2, 0.08 * h)))
        parts.add(plain("jug", GLASS), cylinder((0, 0.2 * d), 0.08 * h, 0.55 * h, 0.3 * min(w, d), 16))
    else:  # paper_towels: a roll on a stand
        parts.add(
            plain("paper", Finish((0.97, 0.97, 0.96), 0.9)),
            cylinder((0, 0), 0.03 * h, h * 0.97, min(w, d) / 2, 20),
        )
        parts.add(
            plain("stand", CHROME),
            cylinder((0, 0), 0, 0.03 * h, 0.5 * min(w, d), 16),
            rod((0, 0, 0), (0, 0, h), 0.006, 6),
        )
    return parts.geometry(size, [])


@register("gadget", kind="monitor")
def gadget(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """Desk and shelf electronics by `kind`: monitor, mouse, speaker, console, headphones, alarm clock."""
    w, d, h = size
    kind = p.text("kind")
    dark = plain("shell", PLASTIC_DARK)
    parts = Parts()
    anchors = []
    if kind == "monitor":
        parts.add(dark, box((-w / 2, -0.1 * d, 0.25 * h), (w / 2, 0.1 * d, h)))
        parts.add(
            plain("screen", SCREEN),
            box((-0.48 * w, 0.1 * d, 0.27 * h), (0.48 * w, 0.1 * d + 0.002, 0.98 * h)),
        )
        parts.add(
            dark,
            box((-0.2 * w, -d / 2, 0), (0.2 * w, d / 2, 0.02)),
            box((-0.03, -0.2 * d, 0.02), (0.03, -0.1 * d, 0.5 * h)),
        )
        anchors.append(anchor("screen", (0.0, 0.1 * d, 0.62 * h), (0, 1, 0)))
    elif kind == "mouse":
        parts.add(dark, ellipsoid((0, 0, 0), (w / 2, d / 2, h), subdivisions=2))
    elif kind == "speaker":
        parts.add(
            plain("cabinet", _pick(rng, [(0.12, 0.12, 0.13), p.palette.wood_dark])),
            box((-w / 2, -d / 2, 0), (w / 2, d / 2 - 0.004, h)),
        )
        for z, r in ((0.3 * h, 0.38 * w), (0.78 * h, 0.18 * w)):
            cone = cylinder((0, 0), 0, 0.004, r, 16)
            cone.apply_transform(
                np.array([[1.0, 0, 0, 0], [0, 0, 1, d / 2 - 0.004], [0, -1, 0, z], [0, 0, 0, 1]])
            )
            parts.add(plain("cone", Finish((0.05, 0.05, 0.05), 0.7)), cone)
    elif kind == "console":
        parts.add(
            plain("body", _pick(rng, [(0.92, 0.92, 0.92), (0.08, 0.08, 0.09)])),
            rounded_box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), 0.01),
        )
        parts.add(
            plain("light", Finish((0.2, 0.5, 1.0), 0.2)),
            box((-0.4 * w, d / 2 - 0.001, 0.8 * h), (0.4 * w, d / 2, 0.85 * h)),
        )
    elif kind == "headphones":
        band = torus_xz((0, 0, h / 2), min(w, h) / 2 - 0.02, 0.01)
        parts.add(dark, band)
        for sx in (-w / 2 + 0.02, w / 2 - 0.02):
            parts.add(
                plain("pads", Finish((0.2, 0.2, 0.2), 0.8)),
                ellipsoid((sx, 0, 0.25 * h), (0.02, d / 2, 0.2 * h)),
            )
    else:  # alarm_clock
        parts.add(
            plain("body", _pick(rng, [(0.9, 0.9, 0.88), (0.15, 0.15, 0.16), (0.75, 0.2, 0.15)])),
            rounded_box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), 0.01),
        )
        parts.add(
            plain("display", Finish((0.9, 0.3, 0.1), 0.2)),
            box((-0.35 * w, d / 2 - 0.001, 0.3 * h), (0.35 * w, d / 2, 0.7 * h)),
        )
    return parts.geometry(size, anchors)


@register("utensil", kind="knife")
def utensil(size: np.ndarray, p: GenParams, rng: np.random.Generator) -> AssetGeometry:
    """A long tool lying along +X: a knife, a spatula, a wooden spoon; or a pen holder with pens."""
    w, d, h = size
    kind = p.text("kind")
    parts = Parts()
    if kind == "pen_holder":
        r = min(w, d) / 2
        parts.add(
            plain("holder", _pick(rng, [(0.2, 0.2, 0.22), (0.8, 0.8, 0.8), (0.3, 0.45, 0.6)])),
            lathe(
                [(0, 0), (r, 0), (r, 0.7 * h), (0.9 * r, 0.7 * h), (0.9 * r, 0.05 * h), (0, 0.05 * h)],
                sections=16,
            ),
        )
        for k in range(4):
            a = 1.6 * k
            colour = [(0.1, 0.2, 0.7), (0.8, 0.1, 0.1), (0.1, 0.1, 0.1), (0.95, 0.8, 0.1)][k]
            parts.add(
                plain(f"pen_{k}", Finish(colour, 0.4)),
                rod(
                    (0.4 * r * np.cos(a), 0.4 * r * np.sin(a), 0.05 * h),
                    (0.6 * r * np.cos(a), 0.6 * r * np.sin(a), h),
                    0.004,
                    6,
                ),
            )
        return parts.geometry(size, [])
    handle = plain("handle", PLASTIC_DARK if kind == "knife" else p.palette.wood)
    parts.add(handle, rounded_box((-w / 2, -0.3 * d, 0), (-w / 2 + 0.4 * w, 0.3 * d, h), 0.004))
    head = plain(
        "blade",
        CHROME
        if kind == "knife"
        else Finish((0.15, 0.15, 0.15), 0.5)
        if kind == "spatula"
        else p.palette.wood,
    )
    if kind == "knife":
        parts.add(head, box((-w / 2 + 0.4 * w, -0.4 * d, 0.3 * h), (w / 2, 0.4 * d, 0.6 * h)))
    elif kind == "spatula":
        parts.add(head, box((-w / 2 + 0.4 * w, -0.12 * d, 0.3 * h), (w / 2 - 0.3 * w, 0.12 * d, 0.6 * h)))
        parts.add(head, box((w / 2 - 0.3 * w, -d / 2, 0.2 * h), (w / 2, d / 2, 0.5 * h)))
    else:
        parts.add(head, rod((-w / 2 + 0.4 * w, 0, 0.5 * h), (w / 2 - 0.15 * w, 0, 0.5 * h), 0.3 * d, 6))
        parts.add(head, ellipsoid((w / 2 - 0.08 * w, 0, 0.5 * h), (0.08 * w, d / 2, 0.5 * h)))
    return parts.geometry(size, [anchor("use", (-w / 2 + 0.2 * w, 0.0, h), (0, 0, 1))])
