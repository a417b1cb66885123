"""The robot's egocentric video: frame images, camera poses, and a per-client player thread."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from s3dsg.camera import Trajectory
from s3dsg.dataset import frame_path

FPS = 5.0  # the paper's annotators scrub a short clip: 5 fps keeps nine players cheap
CACHE_FRAMES = 48  # decoded frames kept in memory, shared by every client
CACHE_JPEGS = 512  # frame files' bytes kept, shared by every client (tens of kB each)
JPEG_MAGIC = b"\xff\xd8\xff"
GREY = 96


@dataclass(frozen=True)
class Video:
    """One scene's camera path: frame numbers, camera-to-world poses (OpenCV axes) and image size."""

    root: Path
    frames: tuple[int, ...]
    poses: np.ndarray  # (N, 4, 4) camera-to-world, OpenCV camera axes
    width: int
    height: int
    fov: float  # vertical field of view, radians (what viser's frustums take)
    wxyz: np.ndarray  # (N, 4) each pose's rotation as a quaternion: converted once, not per frame shown

    @classmethod
    def from_trajectory(cls, root: Path, trajectory: Trajectory | None) -> Video | None:
        """None for scenes without a camera path (compose-only folders, bare scans)."""
        if trajectory is None or not trajectory.poses:
            return None
        import viser.transforms as vtf

        k = trajectory.intrinsics
        poses = trajectory.matrices("opencv")  # viser frustums use OpenCV axes too
        return cls(
            root=Path(root),
            frames=tuple(p.frame for p in trajectory.poses),
            poses=poses,
            width=k.width,
            height=k.height,
            fov=math.radians(k.vfov_deg),
            wxyz=vtf.SO3.from_matrix(poses[:, :3, :3]).wxyz,
        )

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def aspect(self) -> float:
        return self.width / self.height

    def clamp(self, index: int) -> int:
        return int(min(max(index, 0), len(self.frames) - 1))

    def image(self, index: int) -> np.ndarray:
        """Frame `index`'s RGB image, grey where the file is missing or unreadable."""
        return _read_rgb(str(frame_path(self.root, "rgb", self.frames[index])), self.width, self.height)

    def jpeg(self, index: int) -> bytes | None:
        """Frame `index`'s file as it is on disk, when it is a JPEG: what the page shows, with no
        decoding or re-encoding (5-8 ms of CPU per frame and player here); None otherwise."""
        return _read_jpeg(str(frame_path(self.root, "rgb", self.frames[index])))

    def pose(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """(wxyz, position) of frame `index`'s camera, for a viser frustum."""
        return self.wxyz[index], self.poses[index][:3, 3]


@lru_cache(maxsize=CACHE_FRAMES)
def _read_rgb(path: str, width: int, height: int) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except (FileNotFoundError, UnidentifiedImageError, OSError):
        return np.full((height, width, 3), GREY, np.uint8)


@lru_cache(maxsize=CACHE_JPEGS)
def _read_jpeg(path: str) -> bytes | None:
    try:
        data = Path(path).read_bytes()
    except OSError:
        return None
    return data if data.startswith(JPEG_MAGIC) else None


class Player:
    """Calls `step()` at `fps` on its own thread while playing; `step` returns False to stop."""

    def __init__(self, step: Callable[[], bool], fps: float = FPS) -> None:
        self._step = step
        self._period = 1.0 / fps
        self._wake = threading.Event()
        self._playing = False
        self._closed = False
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    @property
    def playing(self) -> bool:
        return self._playing

    def play(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._playing = True
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="annotate-player", daemon=True)
                self._thread.start()
            self._wake.set()

    def pause(self) -> None:
        self._playing = False

    def close(self) -> None:
        """Stop for good (the client left); the thread ends within one period."""
        with self._lock:
            self._closed, self._playing = True, False
            self._wake.set()

    def _run(self) -> None:
        while not self._closed:
            if not self._playing:
                self._wake.wait()  # idle players cost nothing
                self._wake.clear()
                continue
            try:
                keep = self._step()
            except Exception:  # a failing step must not leave a zombie thread spinning
                keep = False
            if not keep:
                self._playing = False
                continue
            self._wake.wait(self._period)
            self._wake.clear()
