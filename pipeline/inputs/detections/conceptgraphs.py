"""`conceptgraphs` detections: the `gsa_detections_<variant>` pickles of ConceptGraphs' detection
scripts (Grounded-SAM, YOLO-World + SAM, ...; `../shared/reference/conventions.md`).

Each frame is `<folder>/gsa_detections_<variant>/<frame stem>.pkl.gz`, a gzip'd pickle of a
dict with `xyxy` (N,4), `confidence` (N), `class_id` (N, index into `classes`), `mask`
(N,H,W bool) and `classes` (that frame's class names; `gsa_classes_<variant>.json` beside the
folder is the fallback). The files are read with the restricted unpickler
(`pipeline.inputs.safe_pickle`). `<folder>` is `detections_dir`, else the dataset root, else our
own Replica export (`exports/replica/<scene id>/`, whose `gsa_detections_gt` holds the ground
truth).

Frames map to files by the number ending each stem (`frame000012`, `12`), when every dataset
frame has one; otherwise, with as many files as frames, by natural sort order, as
ConceptGraphs pairs them with its natsorted colour images.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from pipeline.inputs.detections.base import Detection
from pipeline.inputs.detections.oracle import BACKGROUND_CLASSES
from pipeline.inputs.safe_pickle import load_pickle_gz
from s3dsg.errors import InputError

SUFFIX = ".pkl.gz"
_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> list:
    """Natural sort key: digit runs compare as numbers (`frame2` before `frame10`)."""
    return [int(t) if t.isdigit() else t.lower() for t in _DIGITS.split(name)]


def frame_files(folder: Path, frames: list[int]) -> dict[int, Path]:
    """Dataset frame -> detection file (see the module docstring); InputError when they do not pair."""
    files = sorted((p for p in folder.glob(f"*{SUFFIX}") if p.is_file()), key=lambda p: natural_key(p.name))
    if not files:
        raise InputError(f"{folder}: no {SUFFIX} detection files")
    numbered: dict[int, Path] = {}
    for path in files:
        match = re.search(r"(\d+)$", path.name[: -len(SUFFIX)])
        if match:
            numbered.setdefault(int(match.group(1)), path)
    if all(f in numbered for f in frames):
        return {f: numbered[f] for f in frames}
    if len(files) == len(frames):
        return dict(zip(frames, files, strict=True))
    raise InputError(
        f"{folder}: {len(files)} detection files for {len(frames)} frames, and their numbers do not "
        "match the frame numbers"
    )


class ConceptGraphsDetector:
    name = "conceptgraphs"

    def __init__(
        self,
        dataset,
        detections_dir: str | Path | None = None,
        variant: str = "gt",
        min_pixels: int = 30,
        include_background: bool = False,
    ) -> None:
        self.dataset = dataset
        self.variant = variant
        self.min_pixels = min_pixels
        self.include_background = include_background
        self.base = self._base(detections_dir)
        self.folder = self.base / f"gsa_detections_{variant}"
        self.files = frame_files(self.folder, dataset.frames)
        self._classes_file: list[str] | None = None

    def _base(self, detections_dir: str | Path | None) -> Path:
        folder = f"gsa_detections_{self.variant}"
        if detections_dir is not None:
            base = Path(detections_dir)
            if not (base / folder).is_dir():
                raise InputError(f"{base}: no {folder} folder")
            return base
        candidates = [self.dataset.root, self.dataset.path(f"exports/replica/{self.dataset.scene_id}")]
        for base in candidates:
            if (base / folder).is_dir():
                return base
        raise InputError(f"no {folder} folder in {' or '.join(str(c) for c in candidates)}")

    def classes_file(self) -> list[str]:
        """`gsa_classes_<variant>.json`: the fallback class list for files without `classes`."""
        if self._classes_file is None:
            path = self.base / f"gsa_classes_{self.variant}.json"
            try:
                names = json.loads(path.read_text(encoding="utf-8"))
            except FileNotFoundError:
                raise InputError(f"{path}: no such file (and a detection file has no 'classes')") from None
            except (OSError, ValueError) as exc:
                raise InputError(f"{path}: unreadable class list: {exc}") from None
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                raise InputError(f"{path}: expected a JSON list of class names")
            self._classes_file = names
        return self._classes_file

    def detect(self, frame: int) -> list[Detection]:
        if frame not in self.files:
            raise InputError(f"{self.folder}: no detection file for frame {frame}")
        path = self.files[frame]
        data = load_pickle_gz(path)
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a dict of detections, found {type(data).__name__}")
        missing = [k for k in ("xyxy", "class_id", "mask") if k not in data]
        if missing:
            raise InputError(f"{path}: no {', '.join(missing)} in the detections")
        class_id = np.asarray(
            data["class_id"] if data["class_id"] is not None else [], dtype=np.int64
        ).ravel()
        n = len(class_id)
        if n == 0:
            return []
        classes = data.get("classes")
        if not isinstance(classes, list | tuple) or not classes:
            classes = self.classes_file()
        if data["mask"] is None:
            raise InputError(f"{path}: detections without masks (run the detector with SAM)")
        masks = np.asarray(data["mask"]).astype(bool, copy=False)
        xyxy = np.asarray(data["xyxy"], dtype=np.float64).reshape(-1, 4)
        conf = data.get("confidence")
        confidence = np.ones(n) if conf is None else np.asarray(conf, dtype=np.float64).ravel()
        k = self.dataset.intrinsics
        if masks.shape != (n, k.height, k.width) or len(xyxy) != n or len(confidence) != n:
            raise InputError(
                f"{path}: {n} detections with masks {masks.shape}, boxes {xyxy.shape}, "
                f"{len(confidence)} confidences; expected masks ({n}, {k.height}, {k.width})"
            )
        out = []
        for i in range(n):
            if not 0 <= class_id[i] < len(classes):
                continue  # ConceptGraphs drops class_id -1 too
            name = str(classes[class_id[i]])
            if not self.include_background and name.strip().lower() in BACKGROUND_CLASSES:
                continue
            if int(masks[i].sum()) < self.min_pixels:
                continue
            box = tuple(float(v) for v in xyxy[i])
            out.append(Detection(name, masks[i], box, float(confidence[i])))  # type: ignore[arg-type]
        return out
