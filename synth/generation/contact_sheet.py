"""A contact sheet of a rendered dataset: RGB, depth and instance thumbnails of a few frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from s3dsg.dataset import frame_path
from s3dsg.io import atomic_write_bytes

SHEET_FRAMES = 6
THUMB_WIDTH = 213  # three columns make a sheet about 640 pixels wide
CONTACT_SHEET = "contact_sheet.png"
PALETTE_STREAM = 4  # SeedSequence([seed, 4]) draws the instance colours


def sampled_frames(frames: list[int], count: int = SHEET_FRAMES) -> list[int]:
    """Up to `count` frames spread evenly from the first to the last."""
    if len(frames) <= count:
        return list(frames)
    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    return [frames[i] for i in sorted(set(picks.tolist()))]


def instance_palette(seed: int) -> np.ndarray:
    """(65536, 3) uint8 colours, one per instance id (black for 0), the same for every frame."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, PALETTE_STREAM]))
    palette = rng.integers(40, 256, size=(65536, 3), dtype=np.uint8)
    palette[0] = 0
    return palette


def depth_colors(depth: np.ndarray, far: float) -> np.ndarray:
    """Depth as RGB with the turbo colour map from 0 to `far` metres; no surface is black."""
    import cv2

    scaled = np.clip(depth / max(far, 1e-6), 0.0, 1.0)
    bgr = cv2.applyColorMap(np.rint(scaled * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    bgr[depth <= 0] = 0
    return bgr[..., ::-1]


def thumbnail(image: np.ndarray, width: int, nearest: bool = False) -> np.ndarray:
    """`image` resized to `width` pixels wide (nearest-neighbour for id images)."""
    import cv2

    h, w = image.shape[:2]
    size = (width, max(1, round(h * width / w)))
    return cv2.resize(image, size, interpolation=cv2.INTER_NEAREST if nearest else cv2.INTER_AREA)


def labelled(image: np.ndarray, text: str) -> np.ndarray:
    """`image` with `text` in its top-left corner, white on a darkened patch."""
    import cv2

    out = np.ascontiguousarray(image)
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)
    out[: h + 8, : w + 8] //= 3  # darken behind the label so it reads on white walls
    cv2.putText(out, text, (4, h + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def contact_sheet(root: Path, frames: list[int], seed: int, width: int = THUMB_WIDTH) -> np.ndarray:
    """The sheet as an RGB image: one row per sampled frame, columns RGB, depth, instance."""
    from s3dsg.codecs import read_depth, read_png16, read_rgb

    picks = sampled_frames(frames)
    depths = [read_depth(frame_path(root, "depth", f)) for f in picks]
    valid = np.concatenate([d[d > 0] for d in depths]) if depths else np.zeros(0)
    far = float(np.percentile(valid, 99)) if len(valid) else 1.0
    palette = instance_palette(seed)
    rows = []
    for frame, depth in zip(picks, depths, strict=True):
        rgb = labelled(thumbnail(read_rgb(frame_path(root, "rgb", frame)), width), f"frame {frame}")
        dep = thumbnail(depth_colors(depth, far), width)
        ins = thumbnail(palette[read_png16(frame_path(root, "instance", frame))], width, nearest=True)
        rows.append(np.hstack([rgb, dep, ins]))
    return np.vstack(rows) if rows else np.zeros((1, 3 * width, 3), np.uint8)


def write_contact_sheet(root: Path, frames: list[int], seed: int) -> Path:
    """Write `root/contact_sheet.png` (atomically) and return its path."""
    from s3dsg.codecs import encode_png

    return atomic_write_bytes(Path(root) / CONTACT_SHEET, encode_png(contact_sheet(root, frames, seed)))
