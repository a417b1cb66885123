"""Whether bodies pass into furniture or each other: obstacle meshes split once into convex
parts and closed solids, penetration depth by plane distance or winding number, and
person-against-person tests against each body segment's hull."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from s3dsg.mesh import MeshData
from synth.people import body as bm
from synth.people.place import PlacedBody
from synth.people.skeleton import side_mask, vertex_group

_SOLID_POINTS = 600  # body points tested against one non-convex obstacle part


@dataclass(frozen=True)
class _Convex:
    planes: np.ndarray  # (F, 4): n.x + d <= 0 inside, n outward unit
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class _Solid:
    """A closed but non-convex component: inside by winding number, depth by surface distance."""

    triangles: np.ndarray  # (F, 3, 3)
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class Obstacle:
    """An obstacle mesh prepared for penetration tests: its parts, convex or closed."""

    parts: tuple[Any, ...]
    lower: np.ndarray
    upper: np.ndarray


def _weld(vertices: np.ndarray, faces: np.ndarray, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident vertices, so unwelded (flat-shaded) primitives stay one component."""
    keys = np.round(vertices / tol).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return vertices[first], inverse.reshape(-1)[faces]


def _components(n_vertices: int, faces: np.ndarray) -> list[np.ndarray]:
    """Face index arrays of the mesh's connected components."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(graph, directed=False)
    face_labels = labels[faces[:, 0]]
    order = np.argsort(face_labels, kind="stable")
    splits = np.flatnonzero(np.diff(face_labels[order])) + 1
    return np.split(order, splits)


def _closed(faces: np.ndarray) -> bool:
    """Every edge shared by an even number of faces: one closed surface, or closed pieces
    welded where they touch (two boxes sharing an edge give it four faces)."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts % 2 == 0))


def _on_hull(vertices: np.ndarray, faces: np.ndarray, planes: np.ndarray, tol: float = 1e-4) -> bool:
    """Whether every face's centroid lies on the hull's surface: a closed mesh is then convex.

    (Comparing volumes instead miscounts pieces that overlap, and a union of boxes can have
    every vertex on its hull while not being convex.)"""
    centroids = vertices[faces].mean(axis=1)
    gap = np.abs(np.einsum("pi,fi->pf", centroids, planes[:, :3]) + planes[:, 3]).min(axis=1)
    return bool(gap.max() <= tol)


def _part(vertices: np.ndarray, faces: np.ndarray):
    """A convex part (its hull) or, for a closed non-convex component, the solid itself."""
    from scipy.spatial import ConvexHull, QhullError

    used = np.unique(faces)
    points = vertices[used]
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None  # flat or degenerate: nothing to be inside of
    lower, upper = points.min(axis=0), points.max(axis=0)
    if _closed(faces) and not _on_hull(vertices, faces, hull.equations):
        return _Solid(vertices[faces], lower, upper)
    # Not convex but open too: the hull is the conservative stand-in.
    return _Convex(hull.equations.copy(), lower, upper)


def prepare_obstacle(mesh: MeshData) -> Obstacle:
    """Split an obstacle mesh into parts once, to test many bodies against it."""
    vertices, faces = _weld(mesh.vertices, mesh.faces)
    parts = tuple(p for comp in _components(len(vertices), faces) if (p := _part(vertices, faces[comp])))
    if not parts:
        return Obstacle((), np.full(3, np.inf), np.full(3, -np.inf))
    return Obstacle(parts, np.min([p.lower for p in parts], 0), np.max([p.upper for p in parts], 0))


def _convex_depth(planes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Depth of each point inside a convex part (negative outside)."""
    signed = np.einsum("pi,fi->pf", points, planes[:, :3]) + planes[:, 3]  # einsum: no BLAS threads
    return -signed.max(axis=1)


# Vectors below are tuples of three same-shaped component arrays: for (points x triangles)
# blocks this is several times faster in numpy than (..., 3) arrays.


def _sub(u, v):
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _blocks(triangles: np.ndarray, points: np.ndarray, size: int = 64):
    """Per block of triangles: the points (P, 1) and the triangle corners (1, F), as components."""
    p = tuple(points[:, k, None] for k in range(3))
    for start in range(0, len(triangles), size):
        tri = triangles[start : start + size]
        yield p, [tuple(tri[None, :, corner, k] for k in range(3)) for corner in range(3)]


def _winding(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of each point w.r.t. a closed triangle soup (~1 inside),
    from the triangles' solid angles (Van Oosterom and Strackee)."""
    total = np.zeros(len(points))
    for p, (ta, tb, tc) in _blocks(triangles, points):
        a, b, c = _sub(ta, p), _sub(tb, p), _sub(tc, p)
        la, lb, lc = np.sqrt(_dot(a, a)), np.sqrt(_dot(b, b)), np.sqrt(_dot(c, c))
        det = _dot(a, _cross(b, c))
        dot = la * lb * lc + _dot(a, b) * lc + _dot(b, c) * la + _dot(c, a) * lb
        total += np.arctan2(det, dot).sum(axis=1)
    return np.abs(total) / (2.0 * np.pi)


def _segment_distance2(p, e0, e1):
    """Squared distance from points to segments e0-e1."""
    e = _sub(e1, e0)
    t = np.clip(_dot(_sub(p, e0), e) / np.maximum(_dot(e, e), 1e-30), 0.0, 1.0)
    d = _sub(p, (e0[0] + t * e[0], e0[1] + t * e[1], e0[2] + t * e[2]))
    return _dot(d, d)


def _surface_distance(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest triangle: to its plane where the point projects
    inside the triangle, else to its nearest edge."""
    best = np.full(len(points), np.inf)
    for p, (a, b, c) in _blocks(triangles, points):
        ab, ac, ap = _sub(b, a), _sub(c, a), _sub(p, a)
        n = _cross(ab, ac)
        nn = np.maximum(_dot(n, n), 1e-30)
        # Barycentric coordinates of the projection of p onto the plane.
        u = _dot(_cross(ap, ac), n) / nn
        v = _dot(_cross(ab, ap), n) / nn
        plane2 = _dot(ap, n) ** 2 / nn
        inside = (u >= 0) & (v >= 0) & (u + v <= 1)
        edges = np.minimum(_segment_distance2(p, a, b), _segment_distance2(p, b, c))
        edges = np.minimum(edges, _segment_distance2(p, c, a))
        best = np.minimum(best, np.where(inside, plane2, edges).min(axis=1))
    return np.sqrt(best)


def _part_depth(part, points: np.ndarray) -> float:
    near = np.all((points >= part.lower) & (points <= part.upper), axis=1)
    if not near.any():
        return 0.0
    pts = points[near]
    if isinstance(part, _Convex):
        return max(0.0, float(_convex_depth(part.planes, pts).max()))
    pts = _sample(pts, _SOLID_POINTS)  # the exact test is slower: fewer points
    inside = _winding(part.triangles, pts) > 0.5
    if not inside.any():
        return 0.0
    return float(_surface_distance(part.triangles, pts[inside]).max())


def _sample(points: np.ndarray, max_points: int) -> np.ndarray:
    step = max(1, int(np.ceil(len(points) / max_points)))
    return points[::step]


def penetration_depth(
    body: MeshData | PlacedBody,
    obstacles: Sequence[MeshData | Obstacle],
    support: MeshData | Obstacle | None = None,
    support_allowance: float = 0.03,
    max_points: int = 2000,
) -> float:
    """How deep (m) the body's vertices (a fixed subsample) reach inside the obstacles.

    The support (the seat, bed or sofa the body rests on, which may also be among the
    obstacles: pass the same object) is allowed `support_allowance` of sinking, as a cushion
    would give."""
    mesh = body.mesh if isinstance(body, PlacedBody) else body
    points = _sample(mesh.vertices, max_points)
    lower, upper = points.min(axis=0), points.max(axis=0)
    prepared_support = prepare_obstacle(support) if isinstance(support, MeshData) else support
    deepest = 0.0
    for item in obstacles:
        if item is support:
            continue
        ob = prepare_obstacle(item) if isinstance(item, MeshData) else item
        deepest = max(deepest, _obstacle_depth(ob, points, lower, upper))
    if prepared_support is not None:
        sunk = _obstacle_depth(prepared_support, points, lower, upper)
        deepest = max(deepest, sunk - support_allowance)
    return deepest


def _obstacle_depth(ob: Obstacle, points: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    if np.any(ob.lower > upper) or np.any(ob.upper < lower):
        return 0.0
    return max((_part_depth(p, points) for p in ob.parts), default=0.0)


def penetrates(
    body: MeshData | PlacedBody,
    obstacles: Sequence[MeshData | Obstacle],
    tolerance: float = 0.02,
    support: MeshData | Obstacle | None = None,
) -> bool:
    """Whether the body reaches more than `tolerance` into any obstacle."""
    return penetration_depth(body, obstacles, support=support) > tolerance


# Body segments for person-person tests, each close to convex: (bone prefixes, side or None).
_SEGMENTS: tuple[tuple[tuple[str, ...], str | None], ...] = (
    (("head", "neck", "eye."), None),
    (("spine01", "spine02", "spine03", "clavicle.", "shoulder01."), None),
    (("spine04", "spine05", "pelvis."), None),
    *(
        (prefixes, side)
        for side in "LR"
        for prefixes in (
            ("upperarm",),
            ("lowerarm",),
            ("wrist", "finger", "metacarpal"),
            ("upperleg",),
            ("lowerleg",),
            ("foot", "toe"),
        )
    ),
)


@functools.cache
def _segment_masks() -> tuple[np.ndarray, ...]:
    """Vertex masks of the body segments."""
    return tuple(
        vertex_group(prefixes) if side is None else vertex_group(prefixes) & side_mask(side)
        for prefixes, side in _SEGMENTS
    )


def _segment_hulls(vertices: np.ndarray) -> list[_Convex]:
    from scipy.spatial import ConvexHull

    hulls = []
    for mask in _segment_masks():
        pts = vertices[mask]
        hulls.append(_Convex(ConvexHull(pts).equations.copy(), pts.min(axis=0), pts.max(axis=0)))
    return hulls


def _body_vertices(body: MeshData | PlacedBody) -> np.ndarray:
    vertices = body.mesh.vertices if isinstance(body, PlacedBody) else body.vertices
    if len(vertices) != len(bm.dominant_bone()):
        raise ValueError("bodies_overlap needs whole body meshes from place_person")
    return vertices


def bodies_overlap(a: MeshData | PlacedBody, b: MeshData | PlacedBody, tolerance: float = 0.02) -> bool:
    """Whether two people's bodies interpenetrate by more than `tolerance` (m): each body's
    vertices (a subsample) against the other's segment hulls (head, chest, limbs ...)."""
    va, vb = _body_vertices(a), _body_vertices(b)
    if np.any(va.min(0) > vb.max(0) + tolerance) or np.any(vb.min(0) > va.max(0) + tolerance):
        return False
    for points, other in ((va, vb), (vb, va)):
        pts = _sample(points, 2000)
        for hull in _segment_hulls(other):
            if _part_depth(hull, pts) > tolerance:
                return True
    return False
