"""How a person looks: skin, hair and clothing colours drawn per person, and the body's surface
split into coloured parts (skin, hair, eyes, top, bottom, shoes), of which the garments may carry
a pattern (a texture and its UV layout, `synth.people.clothing`)."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from s3dsg.mesh import Material, MeshData
from synth.people import body as bm
from synth.people.clothing import Garment, textured_part
from synth.people.skeleton import FOOT, eyes_centre, vertex_group


@dataclass(frozen=True)
class Appearance:
    """Colours (part name -> linear RGB), clothing cut and patterned garments of one person."""

    colours: dict[str, tuple[float, float, float]]
    long_sleeves: bool
    hair: bool
    garments: dict[str, Garment] = field(default_factory=dict)  # part name -> pattern; none: plain
    long_hair: bool = False  # down the back of the neck, and fuller


# Metres the hair stands off the scalp (short, long) and a shoe off the foot: a volume, not
# paint on a bald head. The offset fades to nothing over RIM_RINGS rings of vertices at the
# part's edge, so the part meets the skin without a step.
HAIR_THICKNESS = (0.012, 0.022)
SHOE_THICKNESS = 0.007
RIM_RINGS = 3


_SKIN_TONES = (
    (0.93, 0.78, 0.67),
    (0.87, 0.68, 0.56),
    (0.78, 0.58, 0.45),
    (0.65, 0.46, 0.34),
    (0.50, 0.34, 0.24),
    (0.36, 0.24, 0.17),
)
_HAIR = ((0.05, 0.04, 0.04), (0.17, 0.1, 0.06), (0.33, 0.2, 0.1), (0.65, 0.5, 0.3), (0.45, 0.2, 0.08))
_GREY_HAIR = (0.62, 0.6, 0.58)
_CLOTH = (
    (0.15, 0.2, 0.35),
    (0.55, 0.1, 0.12),
    (0.2, 0.4, 0.25),
    (0.75, 0.72, 0.65),
    (0.3, 0.3, 0.32),
    (0.85, 0.55, 0.2),
    (0.45, 0.3, 0.5),
    (0.9, 0.9, 0.88),
    (0.1, 0.1, 0.12),
    (0.35, 0.55, 0.7),
)
PART_NAMES = ("skin", "hair", "eyes", "top", "bottom", "shoes")
_ROUGHNESS = {"skin": 0.55, "hair": 0.8, "eyes": 0.2, "top": 0.85, "bottom": 0.85, "shoes": 0.5}


def _rgb(c) -> tuple[float, float, float]:
    return (float(c[0]), float(c[1]), float(c[2]))


def sample_appearance(phenotype: Mapping[str, float], rng: np.random.Generator) -> Appearance:
    """Skin tone, hair, clothing colours and sleeves; hair greys and skin darkens a little with age."""
    pheno = bm.check_phenotype(phenotype)
    base = np.array(_SKIN_TONES[int(rng.integers(len(_SKIN_TONES)))])
    skin = np.clip(base * (1.0 - 0.04 * pheno["age"]) + rng.uniform(-0.03, 0.03, 3), 0.05, 1.0)
    hair = np.array(_HAIR[int(rng.integers(len(_HAIR)))])
    grey = float(np.clip((bm.anny_to_age(pheno["age"]) - 45.0) / 25.0, 0.0, 1.0)) * rng.uniform(0.5, 1.0)
    hair = (1.0 - grey) * hair + grey * np.array(_GREY_HAIR)
    top, bottom = rng.choice(len(_CLOTH), size=2, replace=False)
    shoes = np.clip(np.full(3, rng.uniform(0.05, 0.35)) + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0)
    colours = {
        "skin": _rgb(skin),
        "hair": _rgb(hair),
        "eyes": (0.28, 0.22, 0.19),
        "top": _CLOTH[int(top)],
        "bottom": _CLOTH[int(bottom)],
        "shoes": _rgb(shoes),
    }
    # Bald heads more often on older men.
    bald = rng.uniform() < 0.05 + 0.3 * (pheno["gender"] < 0.5) * (bm.anny_to_age(pheno["age"]) > 50)
    long_sleeves = bool(rng.uniform() < 0.5)
    # Long hair more often on women (anny's gender 1 is female).
    long_hair = not bald and bool(rng.uniform() < 0.15 + 0.55 * pheno["gender"])
    return Appearance(colours, long_sleeves=long_sleeves, hair=not bald, long_hair=long_hair)


@functools.cache
def _rest() -> bm.BodyOutput:
    """The default body at rest (model frame), to draw part borders on once."""
    return bm.forward({})


def _hair_mask(long_hair: bool = False) -> np.ndarray:
    """The scalp: head vertices above the forehead and at the back of the head; long hair
    also covers the back of the neck behind the ears."""
    eyes = eyes_centre(_rest())
    v = _rest().vertices
    head = vertex_group(("head",))
    hairline = v[:, 2] > eyes[2] + 0.065
    temples = (v[:, 1] > eyes[1] + 0.035) & (v[:, 2] > eyes[2] + 0.035)
    back = (v[:, 1] > eyes[1] + 0.1) & (v[:, 2] > eyes[2] - 0.06)
    mask = head & (hairline | temples | back)
    if long_hair:
        neck = vertex_group(("head", "neck"))
        mask |= neck & (v[:, 1] > eyes[1] + 0.085) & (v[:, 2] > eyes[2] - 0.16)
    return mask


def part_split(looks: Appearance, part: str) -> tuple[np.ndarray, np.ndarray]:
    """One of PART_NAMES for this cut: its vertex indices into the body and its faces."""
    return _part_split(looks.long_sleeves, looks.hair, looks.long_hair)[PART_NAMES.index(part)]


@functools.cache
def _rim_weight(long_sleeves: bool, hair: bool, long_hair: bool, part: str) -> np.ndarray:
    """(len(part vertices),) 0 on the part's edge rising to 1 RIM_RINGS rings inside it."""
    verts, faces = _part_split(long_sleeves, hair, long_hair)[PART_NAMES.index(part)]
    n = len(verts)
    if not n:
        return np.zeros(0)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    _, index, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    border = np.zeros(n, bool)
    border[key[index[counts == 1]].ravel()] = True  # an edge of one face lies on the part's rim
    weight = np.where(border, 0.0, 1.0)
    ring = border
    for k in range(1, RIM_RINGS):
        touching = np.zeros(n, bool)
        touching[edges[ring[edges[:, 0]], 1]] = True
        touching[edges[ring[edges[:, 1]], 0]] = True
        ring = touching & (weight == 1.0)
        weight[ring] = k / RIM_RINGS
    weight.flags.writeable = False
    return weight


def _thickened(vertices: np.ndarray, looks: Appearance, part: str, verts: np.ndarray) -> np.ndarray:
    """The part's vertices pushed out along the body's normals (hair, shoes), faded at its rim;
    a shoe's sole stays where it was (the body stands on it)."""
    if part == "hair":
        thickness = HAIR_THICKNESS[int(looks.long_hair)]
    elif part == "shoes":
        thickness = SHOE_THICKNESS
    else:
        return vertices[verts]
    normals = _body_normals(vertices)[verts]
    weight = _rim_weight(looks.long_sleeves, looks.hair, looks.long_hair, part)
    points = vertices[verts]
    if part == "shoes":
        weight = weight * (normals[:, 2] > -0.5)
        points = _smoothed(points, part_split(looks, part)[1], weight)  # toes become a toe cap
    return points + (thickness * weight)[:, None] * normals


def _smoothed(points: np.ndarray, faces: np.ndarray, weight: np.ndarray, rounds: int = 12) -> np.ndarray:
    """Laplacian smoothing of a part (each vertex toward its neighbours' mean, by `weight`)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.concatenate([edges, edges[:, ::-1]])
    degree = np.bincount(edges[:, 0], minlength=len(points)).astype(float)
    out = points.copy()
    for _ in range(rounds):
        mean = np.stack(
            [np.bincount(edges[:, 0], weights=out[edges[:, 1], k], minlength=len(points)) for k in range(3)],
            1,
        )
        mean /= np.maximum(degree, 1.0)[:, None]
        out = out + (0.6 * weight)[:, None] * (mean - out)
    return out


def _body_normals(vertices: np.ndarray) -> np.ndarray:
    from s3dsg.mesh import vertex_normals

    return vertex_normals(vertices, bm.triangles())


@functools.cache
def _part_split(
    long_sleeves: bool, hair: bool, long_hair: bool = False
) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """For each of PART_NAMES: its vertex indices and re-indexed faces."""
    top = ["spine04", "spine03", "spine02", "spine01", "clavicle.", "shoulder01.", "upperarm"]
    if long_sleeves:
        top.append("lowerarm")
    labels = np.zeros(len(bm.dominant_bone()), dtype=np.int64)
    if hair:
        labels[_hair_mask(long_hair)] = 1
    labels[vertex_group(("eye.",))] = 2
    labels[vertex_group(tuple(top))] = 3
    labels[vertex_group(("spine05", "pelvis.", "upperleg", "lowerleg"))] = 4
    labels[vertex_group(FOOT)] = 5
    faces = bm.triangles()
    face_labels = labels[faces].max(axis=1)  # a face on a border goes to the later part
    out = []
    for part in range(len(PART_NAMES)):
        f = faces[face_labels == part]
        verts, inverse = np.unique(f, return_inverse=True)
        out.append((verts, inverse.reshape(-1, 3)))
    return tuple(out)


def _material_name(name: str, part: str) -> str:
    safe = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return f"{safe if safe and not safe[0].isdigit() else '_' + safe}_{part}"


def body_meshes(vertices: np.ndarray, looks: Appearance, name: str) -> tuple[MeshData, list[MeshData]]:
    """The whole body (skin) and its coloured parts, from world vertices; patterned garments
    as their layout says (the same UVs whatever the pose)."""
    mats = {
        p: Material(
            name=_material_name(name, p),
            base_color=looks.colours[p],
            roughness=_ROUGHNESS[p],
            texture=looks.garments[p].texture if p in looks.garments else None,
        )
        for p in PART_NAMES
    }
    whole = MeshData(f"{name}_body", vertices, bm.triangles(), mats["skin"])
    parts = []
    for p, (verts, faces) in zip(
        PART_NAMES, _part_split(looks.long_sleeves, looks.hair, looks.long_hair), strict=True
    ):
        if not len(faces):
            continue
        part = MeshData(f"{name}_{p}", _thickened(vertices, looks, p, verts), faces, mats[p])
        parts.append(textured_part(part, looks.garments[p].layout, mats[p]) if p in looks.garments else part)
    return whole, parts
