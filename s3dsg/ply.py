"""Binary PLY: point clouds (the vertex element with any scalar properties) and coloured triangle meshes.

The one PLY codec of the project: the generator writes clouds with it, the validator, the
viewer and the annotator read them. (open3d and trimesh read PLY too, but drop extra
properties such as our per-point instance id.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from s3dsg.errors import InputError

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
END_HEADER = b"end_header\n"
# The native dataset's point layout (docs/dataset-format.md): position, colour, instance id.
CLOUD_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
     ("instance", "<u2")]
)  # fmt: skip


def decode_ply(data: bytes) -> np.ndarray:
    """A binary PLY's vertices as a structured array; ValueError names what is wrong."""
    end = data.find(END_HEADER)
    if not data.startswith(b"ply\n") or end < 0:
        raise ValueError("not a PLY file (no ply/end_header)")
    lines = data[:end].decode("ascii", "replace").splitlines()
    words = next((line.split() for line in lines if line.startswith("format ")), [])
    fmt = words[1] if len(words) > 1 else ""
    if fmt not in ("binary_little_endian", "binary_big_endian"):
        raise ValueError(f"PLY format '{fmt}' is not supported (binary only)")
    try:
        count, dtype = _vertex_layout(lines, "<" if fmt == "binary_little_endian" else ">")
    except (IndexError, TypeError, ValueError) as exc:
        raise ValueError(f"malformed PLY header: {exc}") from None
    body = end + len(END_HEADER)
    if len(data) - body < count * dtype.itemsize:
        size = f"{len(data) - body} bytes for {count} vertices of {dtype.itemsize}"
        raise ValueError(f"PLY is truncated: {size}")
    return np.frombuffer(data, dtype=dtype, count=count, offset=body)


def read_ply(path: str | Path) -> np.ndarray:
    """`decode_ply` of a file; InputError names the file."""
    path = Path(path)
    try:
        return decode_ply(path.read_bytes())
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: {exc}") from None


def encode_ply(points: np.ndarray, comment: str | None = None) -> bytes:
    """Binary little-endian PLY bytes of a structured vertex array, with an optional comment line."""
    names = {np.dtype(v).str.lstrip("<|"): k for k, v in PLY_TYPES.items() if not k[-1].isdigit()}
    points = np.ascontiguousarray(points, dtype=points.dtype.newbyteorder("<"))
    props = "".join(f"property {names[points.dtype[n].str.lstrip('<|')]} {n}\n" for n in points.dtype.names)
    remark = f"comment {comment}\n" if comment else ""
    header = f"ply\nformat binary_little_endian 1.0\n{remark}element vertex {len(points)}\n{props}"
    return header.encode("ascii") + END_HEADER + points.tobytes()


def _vertex_layout(lines: list[str], order: str) -> tuple[int, np.dtype]:
    """Vertex count and dtype from a PLY header (other elements must come after the vertices)."""
    count, fields, in_vertex = None, [], False
    for line in lines:
        words = line.split()
        if words[:1] == ["element"]:
            in_vertex = words[1] == "vertex"
            count = int(words[2]) if in_vertex else count
        elif words[:1] == ["property"] and in_vertex:
            if words[1] == "list" or words[1] not in PLY_TYPES:
                raise ValueError(f"unsupported PLY property {line!r}")
            fields.append((words[2], order + PLY_TYPES[words[1]]))
    if count is None:
        raise ValueError("no vertex element")
    return count, np.dtype(fields)


# A coloured triangle mesh (the annotator's TSDF backdrop): float32 positions, uint8 colours, and
# faces as PLY's usual `list uchar int vertex_indices` (13 bytes each, packed).
MESH_VERTEX_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
)
MESH_FACE_DTYPE = np.dtype([("count", "u1"), ("indices", "<i4", (3,))])
_MESH_HEADER = (
    "element vertex {v}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
    "property uchar green\nproperty uchar blue\nelement face {f}\nproperty list uchar int vertex_indices\n"
)


def encode_mesh_ply(
    vertices: np.ndarray, colours: np.ndarray, faces: np.ndarray, comment: str | None = None
) -> bytes:
    """Binary little-endian PLY bytes of a triangle mesh: (V, 3) positions, (V, 3) uint8 colours,
    (F, 3) vertex indices."""
    vertices, colours, faces = np.asarray(vertices), np.asarray(colours), np.asarray(faces)
    if vertices.shape != colours.shape or vertices.ndim != 2 or vertices.shape[1:] != (3,):
        raise ValueError(f"vertices {vertices.shape} and colours {colours.shape} must both be (V, 3)")
    if faces.ndim != 2 or faces.shape[1:] != (3,):
        raise ValueError(f"faces must be (F, 3), not {faces.shape}")
    v = np.empty(len(vertices), MESH_VERTEX_DTYPE)
    for i, name in enumerate("xyz"):
        v[name] = vertices[:, i]
    for i, name in enumerate(("red", "green", "blue")):
        v[name] = colours[:, i]
    f = np.empty(len(faces), MESH_FACE_DTYPE)
    f["count"], f["indices"] = 3, faces
    remark = f"comment {comment}\n" if comment else ""
    header = f"ply\nformat binary_little_endian 1.0\n{remark}" + _MESH_HEADER.format(v=len(v), f=len(f))
    return header.encode("ascii") + END_HEADER + v.tobytes() + f.tobytes()


def decode_mesh_ply(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices float32, colours uint8, faces int32) of a mesh `encode_mesh_ply` wrote (this
    exact layout only); ValueError says what is wrong."""
    end = data.find(END_HEADER)
    if not data.startswith(b"ply\nformat binary_little_endian 1.0\n") or end < 0:
        raise ValueError("not a binary little-endian PLY file")
    lines = [line for line in data[:end].decode("ascii", "replace").splitlines()[2:] if line.strip()]
    lines = [line for line in lines if not line.startswith("comment ")]
    try:
        nv, nf = int(lines[0].split()[2]), int(lines[7].split()[2])
    except (IndexError, ValueError):
        raise ValueError("malformed PLY mesh header") from None
    if "\n".join(lines) + "\n" != _MESH_HEADER.format(v=nv, f=nf):
        raise ValueError("not the mesh layout (x y z red green blue, triangle faces)")
    body = end + len(END_HEADER)
    if len(data) - body != nv * MESH_VERTEX_DTYPE.itemsize + nf * MESH_FACE_DTYPE.itemsize:
        raise ValueError(f"PLY mesh body is {len(data) - body} bytes, not {nv} vertices and {nf} faces")
    v = np.frombuffer(data, MESH_VERTEX_DTYPE, count=nv, offset=body)
    f = np.frombuffer(data, MESH_FACE_DTYPE, count=nf, offset=body + nv * MESH_VERTEX_DTYPE.itemsize)
    faces = f["indices"].astype(np.int32)
    if (f["count"] != 3).any() or (nf and (faces.min() < 0 or faces.max() >= nv)):
        raise ValueError("PLY mesh faces are not triangles of its vertices")
    vertices = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float32)
    colours = np.stack([v["red"], v["green"], v["blue"]], axis=1).astype(np.uint8)
    return vertices, colours, faces
