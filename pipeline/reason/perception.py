"""Per-frame perception shared by the submodules: entities marked in the frame, grounded in
the object map or the reconstructed people, and each visible person's head and face.

Everything here comes from the robot's inputs: detections, depth, poses, head observations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.reason.context import HeadPose

MOUTH_SHARE = 0.45  # lower part of the head box where the mouth moves
BROW_SHARE = 0.35  # upper part: still in every face, the registration noise reference
BROW_MAX = 1.0  # grey levels: a brow band that changed more than this was not registered well


@dataclass
class Mark:
    """An entity drawn with a number on this frame's image."""

    mark: int
    node: str  # map node id or reconstructed person id
    class_name: str
    is_person: bool
    xyxy: tuple[float, float, float, float]
    centroid: np.ndarray  # world


@dataclass
class PersonInFrame:
    node: str
    mark: int
    head: HeadPose | None = None
    head_box: tuple[float, float, float, float] | None = None
    mouth_motion: float | None = None  # facial motion beyond registration noise (grey levels)


@dataclass
class FramePerception:
    frame: int
    marks: list[Mark]
    people: list[PersonInFrame]
    image_people: bytes = b""  # JPEG: people outlined and numbered
    image_all: bytes = b""  # JPEG: every entity outlined and numbered
    ungrounded: list[str] = field(default_factory=list)  # classes of detections with no map node
    seconds: dict[str, float] = field(default_factory=dict)

    def trace(self) -> list[dict]:
        """The `detect` record of trace.jsonl (frames without people: none)."""
        if not self.people:
            return []
        marks = [{"mark": m.mark, "node": m.node, "class": m.class_name} for m in self.marks]
        heads = {
            p.node: None
            if p.head is None
            else {
                "position": [round(float(v), 3) for v in p.head.position],
                "gaze": [round(float(v), 3) for v in p.head.gaze],
                "mouth_motion": None if p.mouth_motion is None else round(p.mouth_motion, 3),
            }
            for p in self.people
        }
        return [
            {
                "frame": self.frame,
                "stage": "detect",
                "marks": marks,
                "heads": heads,
                "ungrounded": self.ungrounded,
            }
        ]

    def mark_of(self, node: str) -> Mark | None:
        return next((m for m in self.marks if m.node == node), None)

    def node_of(self, mark: int) -> Mark | None:
        return next((m for m in self.marks if m.mark == mark), None)


def match_heads(heads: list, person_masks: list[np.ndarray]) -> list[int | None]:
    """For each head observation, the index of the person mask its box overlaps most (or None)."""
    out: list[int | None] = []
    for head in heads:
        x0, y0, x1, y1 = (round(v) for v in head.box)
        x1, y1 = x1 + 1, y1 + 1  # head boxes are inclusive
        best, best_n = None, 0
        for i, mask in enumerate(person_masks):
            n = int(mask[max(0, y0) : max(0, y1), max(0, x0) : max(0, x1)].sum())
            if n > best_n:
                best, best_n = i, n
        out.append(best)
    return out


def mouth_motion(
    rgb: np.ndarray,
    depth: np.ndarray,
    prev_rgb: np.ndarray,
    intrinsics,
    pose: np.ndarray,
    prev_pose: np.ndarray,
    box,
    mask: np.ndarray,
) -> float | None:
    """How much the lower face changed since the previous frame, after warping that frame into
    this one with depth and both poses (the residual in the mouth band minus the brow band's)."""
    h, w = depth.shape
    x0, y0, x1, y1 = (round(v) for v in box)
    x1, y1 = x1 + 1, y1 + 1  # head boxes are inclusive
    x0, x1, y0, y1 = max(0, x0), min(w, x1), max(0, y0), min(h, y1)
    if x1 - x0 < 3 or y1 - y0 < 4:
        return None
    height = y1 - y0
    bands = {
        "mouth": (y1 - round(height * MOUTH_SHARE), y1),
        "brow": (y0, y0 + max(1, round(height * BROW_SHARE))),
    }
    residual = {}
    to_prev = np.linalg.inv(prev_pose) @ pose
    for name, (b0, b1) in bands.items():
        vs, us = np.nonzero(mask[b0:b1, x0:x1] & (depth[b0:b1, x0:x1] > 0))
        if len(vs) < 3:
            return None
        vs, us = vs + b0, us + x0
        z = depth[vs, us].astype(np.float64)
        cam = np.stack(
            [(us - intrinsics.cx) * z / intrinsics.fx, (vs - intrinsics.cy) * z / intrinsics.fy, z], 1
        )
        p = cam @ to_prev[:3, :3].T + to_prev[:3, 3]
        ok = p[:, 2] > 0.05
        pu = np.rint(intrinsics.fx * p[ok, 0] / p[ok, 2] + intrinsics.cx).astype(int)
        pv = np.rint(intrinsics.fy * p[ok, 1] / p[ok, 2] + intrinsics.cy).astype(int)
        inside = (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
        if inside.sum() < 3:
            return None
        cur = rgb[vs[ok][inside], us[ok][inside]].astype(np.float64).mean(axis=1)  # grey levels
        before = prev_rgb[pv[inside], pu[inside]].astype(np.float64).mean(axis=1)
        residual[name] = float(np.mean(np.abs(cur - before)))
    # Warping a moving camera's frame leaves resampling and occlusion residue everywhere; where
    # the still brow shows it, the mouth band cannot be read (None), rather than read as speech.
    if residual["brow"] > BROW_MAX:
        return None
    return residual["mouth"] - residual["brow"]
