"""`file` head observations: the `HeadObservationsFile` format read from any folder.

An external estimator (a head detector, then e.g. 6DRepNet360) writes `heads_dir/%06d.json`
per frame, as docs/dataset-format.md ("Head observations") describes. A missing file means no
heads in that frame; a malformed one is an InputError naming it.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.heads.base import HeadObservation, HeadObservationsFile
from s3dsg.errors import InputError
from s3dsg.io import read_model

FILE_NAME = "{frame:06d}.json"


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
