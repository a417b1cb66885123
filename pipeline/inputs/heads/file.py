"""`file` head observations: the `HeadObservationsFile` format read from any folder.

An external estimator (a head detector, then e.g. 6DRepNet360) writes `heads_dir/%06d.json`
per frame, as docs/dataset-format.md ("Head observations") describes. A missing file means no
heads in that frame; a malformed one is an InputError naming it. `rotation_from_forward` and
`sixdrepnet_forward` help an estimator's user build the `rotation` field.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from s3dsg.errors import InputError
from s3dsg.heads import HeadObservation, HeadObservationsFile
from s3dsg.io import read_model

FILE_NAME = "{frame:06d}.json"
CAMERA_UP = (0.0, -1.0, 0.0)  # OpenCV camera axes: y points down


def rotation_from_forward(forward, up=CAMERA_UP) -> tuple[tuple[float, float, float], ...]:
    """Our head-to-camera rotation (rows) from a face-forward direction in camera axes: z = forward,
    x = normalise(z x up) (the person's right), y = z x x; `up` is the camera's up unless given."""
    z = np.asarray(forward, dtype=np.float64)
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:  # facing straight up or down the image
        x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    r = np.stack([x, np.cross(z, x), z], axis=1)
    return tuple(tuple(float(v) for v in row) for row in r)


def sixdrepnet_forward(m) -> tuple[float, float, float]:
    """6DRepNet360's face-forward direction in OpenCV camera axes from its rotation `m`:
    (m[2,0], -m[2,1], -m[2,2]); a frontal face gives (0, 0, -1) (../shared/reference/conventions.md)."""
    m = np.asarray(m, dtype=np.float64)
    return float(m[2, 0]), float(-m[2, 1]), float(-m[2, 2])


def read_heads_file(path: Path, frame: int) -> list[HeadObservation]:
    """The heads of one file, [] when it does not exist; InputError for a malformed one or one
    that names another frame."""
    if not path.is_file():
        if path.exists():
            raise InputError(f"{path}: not a file")
        return []
    observed = read_model(path, HeadObservationsFile)
    if observed.frame != frame:
        raise InputError(f"{path}: holds frame {observed.frame}, expected frame {frame}")
    return list(observed.heads)


class FileHeads:
    name = "file"

    def __init__(self, dataset, heads_dir: str | Path) -> None:
        self.dataset = dataset
        self.heads_dir = Path(heads_dir)
        if not self.heads_dir.is_dir():
            raise InputError(f"{self.heads_dir}: no such folder of head observations")

    def path(self, frame: int) -> Path:
        return self.heads_dir / FILE_NAME.format(frame=frame)

    def heads(self, frame: int) -> list[HeadObservation]:
        return read_heads_file(self.path(frame), frame)
