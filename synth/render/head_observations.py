"""Oracle head observations: `frames/heads/%06d.json` for every person whose head is in view.

Each head comes from the person's track in the scene record (`head_position`, the point between
the eyes, and `gaze_direction`, where the head faces; world, Z up) and is written in the camera
frame of that frame's pose (OpenCV axes), in the format of `s3dsg.heads`:

- `center`: the point between the eyes; the head frame's origin.
- `rotation`: head-to-camera. The head frame is a camera at the eyes: +Z = gaze, +X = the
  person's right = normalise(gaze x world up), +Y = Z x X (down for a level gaze), so the frame
  is right-handed. A gaze straight up or down takes world +Y in place of world up.
- `box`: the image box of a head sphere (`HEAD_RADIUS_M`, centred `HEAD_BEHIND_EYES_M` behind
  the eyes along the gaze), exact for a sphere under a pinhole camera, clipped to the image;
  pixel coordinates with pixel i's centre at i, inclusive (x0 <= u <= x1 for the pixels inside).
- `visible_fraction`: among the pixel centres inside that sphere's silhouette (the image border
  does not clip the count), the share that lie in the image and show the head: the instance mask
  is that person's, or the rendered surface is no nearer than the sphere's front (depth 0, no
  surface, counts as not in front). A head whose fraction is 0, or whose sphere is not wholly in
  front of the camera, is not written.
"""

from __future__ import annotations

import math

import numpy as np

from s3dsg.camera import CameraIntrinsics
from s3dsg.heads import HeadObservation, HeadObservationsFile
from s3dsg.scene import SceneRecord

HEAD_RADIUS_M = 0.11  # a sphere about an adult head's size (~20 cm wide, ~23 cm tall)
HEAD_BEHIND_EYES_M = 0.08  # the head's centre lies this far behind the eyes
DEPTH_SLACK_M = 0.01  # a surface this much nearer than the sphere's front still counts as the head
WORLD_UP = np.array([0.0, 0.0, 1.0])
DIGITS = 6  # decimals kept in the file (micrometres, micro-radians)


def head_frame_world(gaze: np.ndarray) -> np.ndarray:
    """3x3 head-to-world rotation: columns right, down, gaze (see the module docstring)."""
    z = np.asarray(gaze, dtype=np.float64)
    z = z / np.linalg.norm(z)
    x = np.cross(z, WORLD_UP)
    if np.linalg.norm(x) < 1e-9:  # looking straight up or down
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def sphere_box(center: np.ndarray, radius: float, k: CameraIntrinsics) -> tuple[float, float, float, float]:
    """The exact image bounds of a sphere wholly in front of the camera (camera frame, metres)."""

    def extent(a: float, f: float, c: float) -> tuple[float, float]:
        # In the plane of the optical axis and this image axis, the two tangent rays.
        d = math.hypot(a, center[2])
        mid, half = math.atan2(a, center[2]), math.asin(min(1.0, radius / d))
        return c + f * math.tan(mid - half), c + f * math.tan(mid + half)

    x0, x1 = extent(float(center[0]), k.fx, k.cx)
    y0, y1 = extent(float(center[1]), k.fy, k.cy)
    return x0, y0, x1, y1


def sphere_visibility(
    center: np.ndarray,
    radius: float,
    k: CameraIntrinsics,
    box: tuple[float, float, float, float],
    shows_person: np.ndarray,
    depth: np.ndarray,
) -> float:
    """The visible fraction of a sphere's silhouette (see the module docstring)."""
    us = np.arange(math.ceil(box[0]), math.floor(box[2]) + 1)
    vs = np.arange(math.ceil(box[1]), math.floor(box[3]) + 1)
    if us.size == 0 or vs.size == 0:
        return 0.0
    u, v = np.meshgrid(us, vs)
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)  # z = 1
    # Ray-sphere: |t r - c|^2 = radius^2; t is the z-depth of the hit since r_z = 1.
    a = (rays * rays).sum(-1)
    b = rays @ center
    disc = b * b - a * (float(center @ center) - radius * radius)
    inside = disc >= 0
    total = int(inside.sum())
    if total == 0:
        return 0.0
    front = (b - np.sqrt(np.where(inside, disc, 0.0))) / a
    h, w = depth.shape
    in_image = inside & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    uu, vv = u[in_image], v[in_image]
    d = depth[vv, uu]
    seen = shows_person[vv, uu] | (d <= 0) | (d >= front[in_image] - DEPTH_SLACK_M)
    return float(seen.sum()) / total


class HeadObserver:
    """Writes the oracle head file of each frame of one scene (tracks indexed once)."""

    def __init__(self, record: SceneRecord, intrinsics: CameraIntrinsics) -> None:
        self.intrinsics = intrinsics
        self.people = []  # (instance id, {frame: (head, gaze)}, still (head, gaze))
        for person in record.humans:
            track = {f.frame: (f.head_position, f.gaze_direction) for f in person.track}
            still = (person.state.head_position, person.state.gaze_direction)
            self.people.append((person.instance_id, track, still))

    def observe(
        self, frame: int, camera_to_world: np.ndarray, instance: np.ndarray, depth: np.ndarray
    ) -> HeadObservationsFile:
        """The heads in view in one frame; `instance` and `depth` are that frame's images."""
        k = self.intrinsics
        pose = np.asarray(camera_to_world, dtype=np.float64)
        to_camera, origin = pose[:3, :3].T, pose[:3, 3]
        heads = []
        for instance_id, track, still in self.people:
            eyes, gaze = (np.asarray(x, dtype=np.float64) for x in track.get(frame, still))
            rotation = to_camera @ head_frame_world(gaze)
            eyes_cam = to_camera @ (eyes - origin)
            centre = eyes_cam - HEAD_BEHIND_EYES_M * rotation[:, 2]
            if centre[2] <= HEAD_RADIUS_M:
                continue  # not wholly in front of the camera
            box = sphere_box(centre, HEAD_RADIUS_M, k)
            if box[2] < 0 or box[3] < 0 or box[0] > k.width - 1 or box[1] > k.height - 1:
                continue
            fraction = sphere_visibility(centre, HEAD_RADIUS_M, k, box, instance == instance_id, depth)
            if fraction <= 0:
                continue
            clipped = (
                max(box[0], 0.0),
                max(box[1], 0.0),
                min(box[2], k.width - 1.0),
                min(box[3], k.height - 1.0),
            )
            heads.append(
                HeadObservation(
                    center=_rounded(eyes_cam),
                    rotation=tuple(_rounded(row) for row in rotation),
                    box=_rounded(clipped),
                    visible_fraction=round(fraction, DIGITS),
                )
            )
        return HeadObservationsFile(frame=frame, source="oracle", heads=heads)


def _rounded(values) -> tuple[float, ...]:
    # +0.0 turns -0.0 into 0.0, so equal heads give equal bytes.
    return tuple(round(float(x), DIGITS) + 0.0 for x in values)
